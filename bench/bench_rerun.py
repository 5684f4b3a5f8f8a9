"""The cost of mirroring to Rerun: the plant's fast mode with and without the mirror, 100 Hz output.

1. The plant node as users run it: ``plant_node`` in fast mode
   (``node.real_time_factor = 0``, dt = 10 ms, ``node.publish_rate = 100``)
   with ``rerun.mode = off`` and ``rerun.mode = save``, alternately.  Figures:
   the node process's CPU time per second of sim time (robust to the load of
   a shared machine) and the node's own achieved real-time factor from
   /diagnostics (what a user sees, but noisy here).  Goal: <= 10 % slowdown,
   i.e. a ratio without / with >= 0.9.
2. The same loop in-process without ROS (``Plant.step`` + ``outputs`` every
   step, mirror ``log`` with a :class:`ShapeSampler` frame every 100 ms of sim time): the
   worst case, since nothing else is done per sample.
3. Where the time goes: the caller-side cost of ``log`` and the sender
   thread's CPU per row (``time.thread_time``), against one plant step.
4. The same costs for the 3-axis spacecraft (``config/two_wing.yaml``, the
   3-D layout, a :class:`ShapeSampler3D` frame every 100 ms of sim time),
   against one ``SpacecraftPlant`` step with its outputs.
"""

from __future__ import annotations

import os
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from timing import row  # noqa: E402

from thermal_attitude.model import params as P  # noqa: E402
from thermal_attitude.model.planar.plant import Plant  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM  # noqa: E402
from thermal_attitude.viz import drawing as D  # noqa: E402
from thermal_attitude.viz import mirror as mir  # noqa: E402

CONFIG = HERE.parent / "config" / "boom.yaml"
GOAL = ">= 0.9 (<= 10 % slowdown at 100 Hz output)"


def settings(quick: bool) -> dict:
    if quick:
        return {"windows": 4, "warmup": 2, "node_rounds": 1, "steps": 20000, "loop_rounds": 3}
    return {"windows": 8, "warmup": 2, "node_rounds": 2, "steps": 60000, "loop_rounds": 5}


# --- 1. the node ----------------------------------------------------------------------------------------------------


def _node_rate(mode: str, tmp: Path, env: dict, cfg: dict, extra: tuple[str, ...] = ()) -> dict[str, float]:
    """A fast-mode plant node (rerun.mode = mode, plus the ``-p`` settings ``extra``) over cfg windows: median
    real-time factor, CPU per sim s, and the last window's diagnostics values (``last``).

    The real-time factor is the node's own (/diagnostics); the CPU is the
    node process's user + system time (all threads, Rerun's included) per
    second of sim time between the first and last window used, and its child
    processes' (the MCAP writer process) apart (``child_cpu_per_sim_s``).
    """
    import psutil
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    args = [sys.executable, "-m", "thermal_attitude.ros.plant_node", "--ros-args", "--params-file", str(CONFIG),
            "-p", "node.real_time_factor:=0.0", "-p", "node.publish_rate:=100.0", "-p", "sim.dt:=0.01",
            "-p", "node.diagnostics_period:=1.0", "-p", f"rerun.mode:={mode!r}"]  # quoted: YAML reads off as false
    if mode == "save":
        args += ["-p", f"rerun.path:={str(tmp / 'bench.rrd')!r}"]
    for setting in extra:
        args += ["-p", setting]
    last: dict[str, str] = {}
    windows: list[tuple[float, ...]] = []  # (achieved real-time factor, sim time, process CPU s, children's CPU s)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("bench_rerun_probe", context=ctx)
    proc = subprocess.Popen(args, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    ps = psutil.Process(proc.pid)
    children: dict[int, psutil.Process] = {}

    def child_cpu() -> float:
        try:
            for c in ps.children(recursive=True):
                children.setdefault(c.pid, c)
        except psutil.Error:
            pass
        total = 0.0
        for c in children.values():
            try:
                t = c.cpu_times()
                total += t.user + t.system
            except psutil.Error:
                pass
        return total

    def on_diag(msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if "achieved_real_time_factor" in values and values.get("state") == "running":
                last.update(values)
                cpu = ps.cpu_times()
                windows.append((float(values["achieved_real_time_factor"]), float(values["sim_time_s"]),
                                cpu.user + cpu.system, child_cpu()))

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    n = cfg["warmup"] + cfg["windows"]
    try:
        deadline = time.monotonic() + 60 + 3 * n
        while len(windows) <= n and time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(f"plant_node exited with status {proc.returncode} (rerun.mode = {mode})")
            time.sleep(0.1)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 2)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    if len(windows) <= n:
        raise RuntimeError(f"only {len(windows)} diagnostics windows from plant_node (rerun.mode = {mode})")
    first, final = windows[cfg["warmup"]], windows[n]
    return {"rtf": statistics.median(w[0] for w in windows[cfg["warmup"] + 1:n + 1]),
            "cpu_per_sim_s": (final[2] - first[2]) / (final[1] - first[1]),
            "child_cpu_per_sim_s": (final[3] - first[3]) / (final[1] - first[1]), "last": last}


def node_rates(cfg: dict) -> dict[str, list[dict]]:
    """Node figures, off and on alternately (load on the shared machine hits both alike)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 100)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(HERE.parent))
    out = {"off": [], "save": []}
    with tempfile.TemporaryDirectory() as tmp:
        env["ROS_LOG_DIR"] = str(Path(tmp) / "ros_log")
        for _ in range(cfg["node_rounds"]):
            for mode in out:
                out[mode].append(_node_rate(mode, Path(tmp), env, cfg))
    return out


# --- 2. and 3. in-process ---------------------------------------------------------------------------------------------


def _loop(plant: Plant, n: int, mirror=None, sampler=None, x=None) -> float:
    """Wall seconds for n steps with a sample after each (as at 100 Hz output with dt = 10 ms)."""
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step()
        out = plant.outputs()
        if mirror is not None:
            t = plant.t
            mirror.log(t, out, x, sampler(plant.z) if mirror.wants_shape(t) else None)
    return time.perf_counter() - t0


def loop_times(cfg: dict, tmp: Path) -> dict[str, list[float]]:
    """Seconds of the in-process loop, without and with a save-mode mirror, alternately."""
    p = P.validate(dict(BOOM))
    x = np.linspace(0.0, p["appendage.L"], D.SHAPE_POINTS)
    times = {"off": [], "on": []}
    for r in range(cfg["loop_rounds"]):
        plant = Plant(p)
        plant.set_flux(p["thermal.S0"])
        times["off"].append(_loop(plant, cfg["steps"]))
        plant = Plant(p)
        plant.set_flux(p["thermal.S0"])
        mirror = mir.RerunMirror("save", path=tmp / f"loop{r}.rrd", model=plant.model)
        mirror.wait_ready()
        times["on"].append(_loop(plant, cfg["steps"], mirror, D.ShapeSampler(plant.model, x), x))
        mirror.close()
    return times


def per_sample_costs(n: int, tmp: Path) -> dict[str, float]:
    """µs per sample: one plant step + outputs; the caller's log(); the sender thread's CPU per row."""
    p = P.validate(dict(BOOM))
    plant = Plant(p)
    plant.set_flux(p["thermal.S0"])
    x = np.linspace(0.0, p["appendage.L"], D.SHAPE_POINTS)
    sampler = D.ShapeSampler(plant.model, x)
    t0 = time.thread_time()
    for _ in range(n):
        plant.step()
        out = plant.outputs()
    step = (time.thread_time() - t0) / n
    mirror = mir.RerunMirror("save", path=tmp / "cost.rrd", model=plant.model, flush_period=1e6)
    mirror.wait_ready()
    t0 = time.thread_time()
    for k in range(n):
        t = k * 0.01
        mirror.log(t, out, x, sampler(plant.z) if mirror.wants_shape(t) else None)
    log = (time.thread_time() - t0) / n
    t0 = time.thread_time()
    mirror._drain()  # the sender's work, timed in this thread
    send = (time.thread_time() - t0) / n
    mirror.close()
    return {"step": step * 1e6, "log": log * 1e6, "send": send * 1e6}


def per_sample_costs_3axis(n: int, tmp: Path) -> dict[str, float]:
    """µs per sample for the 3-axis mirror: plant step + outputs; log() with the 3-D frame; the sender per row."""
    from thermal_attitude.model import spacecraft as SC
    from thermal_attitude.viz.spacecraft3d import ShapeSampler3D

    plant = SC.SpacecraftPlant(SC.validate({}, base=SC.load_yaml(HERE.parent / "config" / "two_wing.yaml")[1]))
    plant.set_illumination(1.0)
    sampler = ShapeSampler3D(plant.model)
    t0 = time.thread_time()
    for _ in range(n):
        plant.step()
        out = plant.outputs()
    step = (time.thread_time() - t0) / n
    mirror = mir.RerunMirror("save", path=tmp / "cost3.rrd", model=plant.model, flush_period=1e6)
    mirror.wait_ready()
    t0 = time.thread_time()
    for k in range(n):
        t = k * 0.01
        mirror.log(t, out, None, sampler(plant.z) if mirror.wants_shape(t) else None, sun=plant.sun_vector)
    log = (time.thread_time() - t0) / n
    t0 = time.thread_time()
    mirror._drain()
    send = (time.thread_time() - t0) / n
    mirror.close()
    return {"step": step * 1e6, "log": log * 1e6, "send": send * 1e6}


def run(quick: bool) -> dict:
    """Benchmark entry point (see bench/run_all.py)."""
    cfg = settings(quick)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        loop = loop_times(cfg, tmp)
        costs = per_sample_costs(cfg["steps"], tmp)
        costs3 = per_sample_costs_3axis(cfg["steps"] // 10, tmp)
    nodes = node_rates(cfg)
    off = statistics.median(r["rtf"] for r in nodes["off"])
    on = statistics.median(r["rtf"] for r in nodes["save"])
    cpu_off = min(r["cpu_per_sim_s"] for r in nodes["off"])
    cpu_on = min(r["cpu_per_sim_s"] for r in nodes["save"])
    loop_off, loop_on = min(loop["off"]), min(loop["on"])
    runs = "; ".join(f"{m}: " + ", ".join(f"x{r['rtf']:.0f} / {r['cpu_per_sim_s'] * 1e3:.1f} ms" for r in nodes[m])
                     for m in nodes)
    return {
        "name": "rerun",
        "scenario": "boom preset, dt = 10 ms, a sample every step (100 Hz output), rerun.mode = save",
        "results": [
            row("plant node fast mode: CPU per sim second with Rerun", cpu_on * 1e3, "ms", baseline="rerun.mode = off",
                baseline_value=cpu_off * 1e3, ratio=cpu_off / cpu_on, goal=GOAL, goal_met=cpu_off / cpu_on >= 0.9,
                note="node process CPU (all threads) per sim s, best run; ratio = without / with; runs (x RTF / "
                     "CPU): " + runs),
            row("plant node fast mode: real-time factor with Rerun", on, "x", baseline="rerun.mode = off",
                baseline_value=off, ratio=on / off, goal=GOAL, goal_met=on / off >= 0.9,
                note="wall-clock sim rate from /diagnostics, median; noisy on a shared machine"),
            row("in-process loop (no ROS): wall time with the mirror", loop_on / cfg["steps"] * 1e6, "us/sample",
                baseline="same loop without mirror", baseline_value=loop_off / cfg["steps"] * 1e6,
                ratio=loop_off / loop_on, goal=None,
                note=f"worst case: the plant step is all the loop does; best of {cfg['loop_rounds']}"),
            row("mirror cost per sample: caller (log + shape)", costs["log"], "us", baseline="one plant step",
                baseline_value=costs["step"], ratio=costs["step"] / costs["log"], goal=None,
                note=f"sender thread: {costs['send']:.2f} us/row (micro-batches, thread CPU time)"),
            row("3-axis mirror cost per sample: caller (log + 3-D frame)", costs3["log"], "us",
                baseline="one SpacecraftPlant step + outputs (two_wing)", baseline_value=costs3["step"],
                ratio=costs3["step"] / costs3["log"], goal=None,
                note=f"sender thread: {costs3['send']:.2f} us/row (micro-batches, thread CPU time)"),
        ],
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), indent=2))
