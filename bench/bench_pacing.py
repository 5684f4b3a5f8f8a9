"""Pacing and throughput of the plant node.

1. Real time (real_time_factor 1) at 100 Hz and 1 kHz physics: lateness of
   each wake of the plant's stepping thread against its absolute deadline (it
   wakes at the 50 Hz telemetry instants and steps by events in between; p50,
   p99, max), steps computed more than one step late, and
   the final sim-to-wall lag, side by side with a plain rclpy timer of the
   same period in the same process and executor (its lateness against its
   own schedule, and the slots it skipped); once more at 1 kHz with the 3-axis two-wing config.
2. Fast mode (real_time_factor 0, unlimited) in a child process with every
   topic published and received over DDS by this process: achieved real-time
   factor (from /clock) and delivered fraction per topic, next to the batch
   :func:`simulate` of the same model (sim seconds per wall second).

Both arms of (1) run with the plant's GIL switch interval (0.5 ms, set by
its ``main``).  ``python bench/bench_pacing.py [--quick]`` prints the rows; ``run(quick)``
is what ``bench/run_all.py`` calls.  Nothing here asserts a limit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import best_of, row  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "config" / "boom.yaml"


def _percentiles(x) -> tuple[float, float, float]:
    x = np.asarray(x, dtype=float)
    return float(np.percentile(x, 50)), float(np.percentile(x, 99)), float(np.max(x))


def _timer_lateness(stamps: list[float], period: float) -> tuple[np.ndarray, int]:
    """Lateness of each timer call against its slot n·period, and the slots skipped.

    rcl timers keep an absolute schedule whose phase is not exposed; the
    earliest call is taken as on time, so the figures are lower bounds.
    """
    t0, n_prev, offset, skipped = stamps[0], 0, [0.0], 0
    for t in stamps[1:]:
        n = max(n_prev + 1, int((t - t0) / period))
        skipped += n - n_prev - 1
        offset.append(t - (t0 + n * period))
        n_prev = n
    offset = np.array(offset)
    return offset - offset.min(), skipped  # the earliest call marks the schedule's phase


def real_time(dt: float, seconds: float, config: Path = CONFIG, label: str = "") -> list[dict]:
    """PlantNode at rtf 1 and a plain rclpy timer of period dt, one executor, ``seconds`` of wall time."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from thermal_attitude.ros.plant_node import PlantNode

    args = ["--ros-args", "--params-file", str(config), "-p", f"sim.dt:={dt}", "-p", "node.publish_rate:=50.0",
            "-p", "node.diagnostics_period:=3600.0"]
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    try:
        plant = PlantNode(context=context)
        timer_node = rclpy.create_node("plain_timer", context=context)
        stamps: list[float] = []
        timer_node.create_timer(dt, lambda: stamps.append(time.monotonic()))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(plant)
        executor.add_node(timer_node)
        spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
        spinner.start()
        time.sleep(seconds)
        runtime = plant._rt  # noqa: SLF001 - the bench reads the runtime's pacer record directly
        pacer = runtime.pacer
        late = list(pacer._late)  # noqa: SLF001
        steps, overruns, lag = runtime.k, pacer.overruns, pacer.lag(runtime.k)
        plant.close()
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=5.0)
        plant.destroy_node()
        timer_node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    p50, p99, worst = _percentiles(late)
    t_late, skipped = _timer_lateness(stamps, dt)
    q50, q99, qmax = _percentiles(t_late)
    hz = f"{1 / dt:g} Hz{label}"
    scen = f"{seconds:g} s wall, dt = {dt:g} s, 50 Hz telemetry ({len(plant._pubs)} topics) from the same process"
    return [
        row(f"real time {hz}: wake lateness p50", p50 * 1e3, "ms", baseline="rclpy timer, same period",
            baseline_value=q50 * 1e3, ratio=q50 / p50 if p50 else None, note=scen),
        row(f"real time {hz}: wake lateness p99", p99 * 1e3, "ms", baseline="rclpy timer, same period",
            baseline_value=q99 * 1e3, ratio=q99 / p99 if p99 else None),
        row(f"real time {hz}: wake lateness max", worst * 1e3, "ms", baseline="rclpy timer, same period",
            baseline_value=qmax * 1e3, ratio=qmax / worst if worst else None),
        row(f"real time {hz}: steps computed late (> one period)", overruns, "steps",
            baseline="rclpy timer: skipped slots", baseline_value=skipped,
            note=f"plant {steps} steps (late ones caught up, none skipped); timer {len(stamps)} calls: a sim "
                 f"stepped by that timer would have fallen {skipped * dt:.3g} s behind wall time"),
        row(f"real time {hz}: sim-to-wall lag at the end", lag * 1e3, "ms",
            note="absolute deadlines: the lag does not grow with run time (negative = waiting for the next step)"),
    ]


def _spin(executor) -> None:
    """Spin until the executor is shut down (the shutdown may interrupt a callback in flight)."""
    try:
        executor.spin()
    except Exception:  # noqa: BLE001 - only the interrupted shutdown ends up here
        pass


def fast_mode(rate: float, seconds: float, rtf: float = 0.0) -> list[dict]:
    """Plant at ``rtf`` (0 = unlimited) in a child process, every topic received here; achieved factor, delivery."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from thermal_attitude.model import params as P
    from thermal_attitude.model.planar.simulate import simulate
    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(90 + int(rate) % 7),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    child = subprocess.Popen(
        [sys.executable, "-m", "thermal_attitude.ros.plant_node", "--ros-args", "--params-file", str(CONFIG),
         "-p", f"node.real_time_factor:={rtf}", "-p", f"node.publish_rate:={rate}", "-p", "node.autostart:=false"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("bench_listener", context=context)
        counts = dict.fromkeys(M.OUTPUT_TOPICS, 0)
        clock: list[tuple[float, int]] = []

        def counter(name):
            def cb(_msg):
                counts[name] += 1
            return cb

        for name in M.OUTPUT_TOPICS:
            node.create_subscription(M.TOPICS[name][0], name, counter(name), qos(M.TELEMETRY))
        node.create_subscription(Clock, M.CLOCK_TOPIC, lambda m: clock.append(
            (time.monotonic(), m.clock.sec * 1_000_000_000 + m.clock.nanosec)), qos(M.TELEMETRY, "reliable", 10))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
        spinner.start()
        from std_srvs.srv import SetBool

        client = node.create_client(SetBool, "/plant/run")
        deadline = time.monotonic() + 30
        while not (client.service_is_ready() and all(node.count_publishers(n) for n in M.OUTPUT_TOPICS)):
            if time.monotonic() > deadline:
                raise RuntimeError("plant not discovered")
            time.sleep(0.05)
        time.sleep(1.0)  # let every subscription match both ways before the stream starts
        client.call_async(SetBool.Request(data=True))
        time.sleep(seconds)
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=5.0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        os.killpg(child.pid, 2)
        child.wait(timeout=20)
    (w0, s0), (w1, s1) = clock[0], clock[-1]
    sim_span = (s1 - s0) * 1e-9
    achieved, target = sim_span / (w1 - w0), rtf
    expected = sim_span * rate + 1
    delivered = {n: c / expected for n, c in counts.items()}
    _, base = P.load_yaml(CONFIG)
    batch = best_of(lambda: simulate(base, duration=600.0), 3)
    batch_rtf = 600.0 / batch["min"]
    worst = min(delivered, key=delivered.get)
    mode = "unlimited" if target == 0 else f"x{target:g}"
    return [
        row(f"fast mode {mode}, {rate:g} Hz telemetry: achieved real-time factor", achieved, "x",
            baseline="batch simulate (same model, no ROS)", baseline_value=batch_rtf, ratio=achieved / batch_rtf,
            note=f"{len(M.OUTPUT_TOPICS)} topics + /clock received over DDS (best effort) in the bench process; "
                 f"{sim_span:.0f} sim s in {w1 - w0:.1f} wall s"),
        row(f"fast mode {mode}, {rate:g} Hz telemetry: delivered fraction (worst topic)", delivered[worst], "",
            note=f"worst: {worst}; mean over topics {np.mean(list(delivered.values())):.4f}; best effort"),
    ]


def run(quick: bool = False) -> dict:
    from thermal_attitude.ros.plant_node import GIL_SWITCH_INTERVAL

    sys.setswitchinterval(GIL_SWITCH_INTERVAL)  # as the plant's main() does; the rclpy timer shares it
    seconds = 10.0 if quick else 60.0
    results = real_time(0.01, seconds) + real_time(0.001, seconds)
    results += real_time(0.001, seconds, REPO / "config" / "two_wing.yaml", " (3-axis two_wing)")
    span = 5.0 if quick else 10.0
    results += fast_mode(10.0, span, rtf=20.0) + fast_mode(10.0, span) + fast_mode(100.0, span)
    load = os.getloadavg()
    return {"name": "pacing", "scenario": f"boom preset; load average at the end {load[0]:.2f}", "results": results}


if __name__ == "__main__":
    print(json.dumps(run("--quick" in sys.argv), indent=1))
