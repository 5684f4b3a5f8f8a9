"""The live plant against the transport floor: three goals, each beside its baseline from the same run.

1. **Fast mode** (``real_time_factor`` 0, ``publish_rate`` 100, dt 10 ms,
   every telemetry topic plus /clock): the plant's real-time factor against a
   bare rclpy loop that constructs and publishes the same ten telemetry
   messages plus /clock per sample, with no physics.  Both publish from a
   child process; the factor is read from the /clock ticks this process
   receives best effort (sim span / wall span of their arrival); every
   telemetry topic has a matched reader here too, never taken from (see
   ``live_harness.Listener.sink``), so the publisher pays for the send.  A
   third arm subscribes to /clock reliably: what fraction of the ticks it
   gets, and what that costs the plant.  A fourth runs the 3-axis plant
   (``config/two_wing.yaml``: ten telemetry topics plus /clock, the bare
   loop's message count) against the same bare loop: goal 4, both engines.
2. **Real time at 1 kHz physics, 100 Hz telemetry**: arrival lateness of
   ``imu`` in this process against a bare Python publisher of ``imu`` on
   absolute deadlines at 100 Hz (the floor: one message per sample, no
   physics).  The lateness of a sample is its arrival time minus its stamp,
   less the smallest such difference of the run (the best-case latency marks
   the schedule's phase), so both arms are measured alike.  Also missing
   samples, and from the plant's /diagnostics the steps computed and the
   physics slots it started late.
3. **Lockstep**: control round trips per second between the plant and
   ``pd_controller`` (a Python controller, reliable imu) against a bare rclpy
   ping-pong (a pinger that sends the next ``imu`` when the
   ``control_torque`` answering the last one arrives, and an echo that
   answers each ``imu``) over the same QoS.  Two more arms, the plant with
   the echo and the pinger with ``pd_controller``, split the difference
   between the plant's side and the controller's.  Round trips are counted
   from the ``control_torque`` messages this process receives.

The arms of each goal alternate (plant, baseline, plant, ...), each in a
fresh ROS domain with fresh processes; a result is the best repetition of
each arm (the least disturbed; every repetition is in the note).  Every wait
is on a condition (matched subscriptions, discovered services, received
samples); the only timed waits are the measurement windows.

``python bench/bench_live.py [--quick] [--only fast,realtime,lockstep]``
prints the rows beside their baselines; ``run(quick)`` is what
``bench/run_all.py`` calls.  The bare arms are in ``live_roles.py``, the
child processes and the listener in ``live_harness.py``.  Nothing here
asserts a limit.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(REPO))

import live_harness as H  # noqa: E402
from live_roles import FAST_DT, RATE, RT_DT  # noqa: E402
from timing import row  # noqa: E402

# --- goal 1: fast mode --------------------------------------------------------------------------------------------


def fast_arm(arm: str, domain: int, seconds: float) -> dict:
    """One fast-mode run: real-time factor from /clock arrivals; fraction of ticks received, monotone or not."""
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    config = SPACECRAFT_CONFIG if arm == "plant-3axis" else H.CONFIG
    with H.Children(domain) as children:
        listener = H.Listener(domain)
        try:
            reliable = arm == "plant+reliable-clock"
            clock = listener.arrivals(Clock, M.CLOCK_TOPIC,
                                      qos(M.TELEMETRY, "reliable", 10) if reliable else qos(M.TELEMETRY))
            for name, msg_type in telemetry_topics(config).items():
                listener.sink(msg_type, name, qos(M.TELEMETRY))
            listener.start()
            plant = arm.startswith("plant")
            if plant:
                children.node("plant_node", *H.plant_args(config, node__real_time_factor=0.0,
                                                          node__publish_rate=RATE, sim__dt=FAST_DT,
                                                          node__autostart=False))
            else:
                children.role("bare-fast")
            H.wait_until(listener.matched, H.DISCOVERY_TIMEOUT, "every telemetry topic and /clock", children)
            if plant:
                listener.call(SetBool, "/plant/run", SetBool.Request(data=True), children)
            H.measure(clock, seconds, "/clock", children)
            ticks = list(clock)
        finally:
            listener.close()
    steady = H.steady(ticks)
    (w0, s0), (w1, s1) = steady[0], steady[-1]
    stamps = [s for _, s in ticks]
    samples = (stamps[-1] - stamps[0]) / (FAST_DT * 1e9) + 1
    return {
        "rtf": (s1 - s0) * 1e-9 / (w1 - w0),
        "clock_received": len(ticks) / samples,
        "clock_monotone": bool(np.all(np.diff(stamps) > 0)),
    }


SPACECRAFT_CONFIG = REPO / "config" / "two_wing.yaml"
"""The 3-axis arm's plant: two wings, ten telemetry topics plus /clock, as many messages as the bare loop's."""


def telemetry_topics(config: Path) -> dict:
    """Telemetry topic → message class of the plant a parameter file selects."""
    from thermal_attitude.model import spacecraft
    from thermal_attitude.topics import planar as M
    from thermal_attitude.topics import spacecraft as SM

    if config == SPACECRAFT_CONFIG:
        return SM.output_topics(spacecraft.load_yaml(config)[1]["appendages.names"])
    return {name: M.TOPICS[name][0] for name in M.OUTPUT_TOPICS}


FAST_ARMS = ("plant", "bare", "plant+reliable-clock", "plant-3axis")
"""Fast-mode arms: /clock seen best effort (goal 1, both arms alike), then by a reliable subscriber, then the 3-axis
plant (goal 4) against the same bare loop."""


def fast_rows(reps: list[dict]) -> list[dict]:
    plant = [r for arm, r in reps if arm == "plant"]
    bare = [r for arm, r in reps if arm == "bare"]
    reliable = [r for arm, r in reps if arm == "plant+reliable-clock"]
    sc3_reps = [r for arm, r in reps if arm == "plant-3axis"]
    sc3, sc3_each = max(sc3_reps, key=lambda r: r["rtf"]), ", ".join(f"{r['rtf']:.3g}" for r in sc3_reps)
    slow = max(reliable, key=lambda r: r["rtf"])
    best, base = max(plant, key=lambda r: r["rtf"]), max(bare, key=lambda r: r["rtf"])
    ratio = best["rtf"] / base["rtf"]
    each = ", ".join(f"{r['rtf']:.3g}" for r in plant), ", ".join(f"{r['rtf']:.3g}" for r in bare)
    return [
        row("fast mode, 100 Hz telemetry (10 topics + /clock), dt 10 ms: real-time factor", best["rtf"], "x",
            baseline="bare rclpy loop constructing and publishing the same 11 messages per sample, no physics",
            baseline_value=base["rtf"], ratio=ratio, goal=">= 3x the bare loop", goal_met=ratio >= 3.0,
            note=f"from the arrivals of /clock (best effort) in another process; repetitions plant [{each[0]}],"
                 f" bare [{each[1]}]; /clock ticks received: plant {best['clock_received']:.3g},"
                 f" bare {base['clock_received']:.3g}" + ("" if ratio >= 3.0 else
                 f"; short of 3x by {3.0 / ratio:.2f}x: per sample the plant makes the same eleven rmw writes as"
                 " the bare loop (about half its time in the profile), plus one serialisation and the physics;"
                 " what it saves is the bare loop's message construction")),
        row("fast mode, 3-axis two_wing (10 topics + /clock), dt 10 ms: real-time factor", sc3["rtf"], "x",
            baseline="the same bare loop (11 messages per sample)", baseline_value=base["rtf"],
            ratio=sc3["rtf"] / base["rtf"], goal=">= 3x the bare loop", goal_met=sc3["rtf"] / base["rtf"] >= 3.0,
            note="the 3-axis engine (numba split step, outputs in one compiled pass); repetitions"
                 f" [{sc3_each}]; /clock ticks received {sc3['clock_received']:.3g}"),
        row("fast mode with a reliable /clock subscriber: fraction of ticks it received", slow["clock_received"], "",
            note=f"one Python subscriber, keep last 10; the plant's real-time factor then {slow['rtf']:.3g}"
                 f" (x{slow['rtf'] / best['rtf']:.2g} of the best-effort run); /clock monotone in every repetition:"
                 f" {all(r['clock_monotone'] for r in plant + reliable)}"),
    ]


# --- goal 2: real time at 1 kHz -------------------------------------------------------------------------------------


def _lateness(arrivals: list) -> np.ndarray:
    """Arrival − stamp of each sample, less the smallest such difference (the best-case latency), s."""
    d = np.array([w - s * 1e-9 for w, s in arrivals])
    return d - d.min()


def _timing_values(diagnostics: list) -> dict:
    """The key-values of the plant's last ``timing`` status (empty if none arrived)."""
    for array in reversed(diagnostics):
        for status in array.status:
            if status.name.endswith(": timing"):
                return {kv.key: kv.value for kv in status.values}
    return {}


def realtime_arm(arm: str, domain: int, seconds: float) -> dict:
    """One real-time run: imu lateness and missing samples; the plant's own step record from /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu
    from std_srvs.srv import SetBool

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    with H.Children(domain) as children:
        listener = H.Listener(domain)
        try:
            imu = listener.arrivals(Imu, "imu", qos(M.TELEMETRY))
            diagnostics = listener.messages(DiagnosticArray, M.DIAGNOSTICS_TOPIC, qos(M.COMMAND)) \
                if arm == "plant" else []
            listener.start()
            if arm == "plant":
                children.node("plant_node", *H.plant_args(node__real_time_factor=1.0, node__publish_rate=RATE,
                                                        sim__dt=RT_DT, node__autostart=False))
            else:
                children.role("bare-rt")
            H.wait_until(listener.matched, H.DISCOVERY_TIMEOUT, "imu (and /diagnostics)", children)
            if arm == "plant":
                listener.call(SetBool, "/plant/run", SetBool.Request(data=True), children)
            H.measure(imu, seconds, "imu", children)
            samples, diag = list(imu), list(diagnostics)
        finally:
            listener.close()
    steady = H.steady(samples)
    late = _lateness(steady)
    stamps = sorted({s for _, s in steady})
    expected = round((stamps[-1] - stamps[0]) * 1e-9 * RATE) + 1
    (w0, s0), (w1, s1) = steady[0], steady[-1]
    timing = _timing_values(diag)
    return {
        "p50": float(np.percentile(late, 50)), "p99": float(np.percentile(late, 99)), "max": float(late.max()),
        "missing": expected - len(stamps), "expected": expected,
        "drift": (w1 - w0) - (s1 - s0) * 1e-9,
        "step_rate": float(timing.get("achieved_step_rate_hz", "nan")),
        "overruns": int(timing.get("overruns_total", "0")), "resyncs": int(timing.get("resyncs_total", "0")),
        "sim_time": float(timing.get("sim_time_s", "nan")),
        "own_p99": float(timing.get("lateness_p99_ms", "nan")),
        "overhead": tuple(float(timing.get(f"overhead_per_sample_{q}_us", "nan")) for q in ("p50", "p99")),
    }


def realtime_rows(reps: list[dict]) -> list[dict]:
    plant = [r for arm, r in reps if arm == "plant"]
    bare = [r for arm, r in reps if arm == "bare"]
    best, base = min(plant, key=lambda r: r["p99"]), min(bare, key=lambda r: r["p99"])
    ratio = base["p99"] / best["p99"] if best["p99"] else None
    pairs = ", ".join(f"{p['p99'] * 1e3:.3g}/{b['p99'] * 1e3:.3g}" for p, b in zip(plant, bare, strict=False))
    scen = "dt 1 ms, 100 Hz telemetry (10 topics), imu received in another process"
    return [
        row("real time 1 kHz: imu arrival lateness p99", best["p99"] * 1e3, "ms",
            baseline="bare Python imu publisher on absolute deadlines, 100 Hz", baseline_value=base["p99"] * 1e3,
            ratio=ratio, goal="<= 1.2x the bare publisher (ratio >= 0.83)",
            goal_met=ratio is not None and ratio >= 1 / 1.2,
            note=f"{scen}; ratio = baseline/plant; p99 per repetition plant/bare ms: {pairs}; p50 plant"
                 f" {best['p50'] * 1e3:.3g} ms, bare {base['p50'] * 1e3:.3g} ms" + (
                 "" if ratio is not None and ratio >= 1 / 1.2 else
                 f"; the plant's p99 is {1 / ratio:.2f}x the bare one's (goal 1.2x): its own wake lateness p99"
                 f" {best['own_p99']:.3g} ms against its overhead per sample p50 {best['overhead'][0]:.3g} us,"
                 " so the tail is the wake-up latency of a loaded machine, which varies this much between"
                 " repetitions of either arm")),
        row("real time 1 kHz: imu arrival lateness max", best["max"] * 1e3, "ms", baseline="bare publisher",
            baseline_value=base["max"] * 1e3, ratio=base["max"] / best["max"] if best["max"] else None,
            note="of the repetition with the best p99; ratio = baseline/plant"),
        row("real time 1 kHz: imu samples missing", best["missing"], "samples", baseline="bare publisher",
            baseline_value=base["missing"], goal="0", goal_met=all(r["missing"] == 0 for r in plant),
            note=f"of {best['expected']} (plant) and {base['expected']} (bare) in the window; all plant repetitions:"
                 f" {[r['missing'] for r in plant]}; sim-to-wall drift over the window plant {best['drift'] * 1e3:.3g}"
                 f" ms, bare {base['drift'] * 1e3:.3g} ms"),
        row("real time 1 kHz: physics step rate (plant diagnostics)", best["step_rate"], "Hz",
            baseline="1 kHz schedule", baseline_value=1000.0, ratio=best["step_rate"] / 1000.0,
            goal="every step computed", goal_met=all(abs(r["step_rate"] / 1000.0 - 1.0) < 0.01 for r in plant),
            note=f"last diagnostics window; steps computed more than one step late: {best['overruns']} by sim"
                 f" time {best['sim_time']:.4g} s; resyncs {best['resyncs']}; the plant's own wake lateness p99"
                 f" {best['own_p99']:.3g} ms; its overhead per sample p50 {best['overhead'][0]:.3g} us, p99"
                 f" {best['overhead'][1]:.3g} us (nan: not reported by this plant)"),
    ]


# --- goal 3: lockstep ---------------------------------------------------------------------------------------------


LOCKSTEP_ARMS = ("plant+pd", "pinger+echo", "plant+echo", "pinger+pd")
"""Lockstep arms, leader + responder: the goal compares the first two; the others split the difference."""


def lockstep_arm(arm: str, domain: int, seconds: float) -> dict:
    """One lockstep run: control round trips per second, counted from control_torque arrivals here."""
    from geometry_msgs.msg import WrenchStamped
    from std_srvs.srv import SetBool

    from thermal_attitude.ros.qos import qos
    from thermal_attitude.topics import planar as M

    leader, responder = arm.split("+")
    with H.Children(domain) as children:
        listener = H.Listener(domain)
        try:
            pongs = listener.arrivals(WrenchStamped, "control_torque", qos(M.COMMAND))
            listener.start()
            graph = listener.node
            if leader == "plant":
                children.node("plant_node", *H.plant_args(
                    node__real_time_factor=0.0, node__publish_rate=RATE, sim__dt=FAST_DT, node__autostart=False,
                    node__lockstep=True, node__lockstep_timeout=1.0, node__telemetry_reliability="reliable"))
            else:
                children.role("pinger")
            if responder == "echo":
                children.role("echo")
            else:
                children.node("pd_controller", "-p", "imu_reliability:=reliable")
            H.wait_until(lambda: listener.matched() and graph.count_subscribers("imu") >= 1
                         and graph.count_subscribers("control_torque") >= 2, H.DISCOVERY_TIMEOUT,
                         "the responder on imu and control_torque, the leader on control_torque", children)
            if leader == "plant":
                listener.call(SetBool, "/plant/run", SetBool.Request(data=True), children)
            H.measure(pongs, seconds, "control_torque", children)
            got = list(pongs)
        finally:
            listener.close()
    steady = H.steady(got)
    (w0, s0), (w1, s1) = steady[0], steady[-1]
    trips = len({s for _, s in steady}) - 1
    return {"rate": trips / (w1 - w0), "unanswered": round((s1 - s0) / (FAST_DT * 1e9)) - trips}


def lockstep_rows(reps: list[dict]) -> list[dict]:
    by = {arm: [r for a, r in reps if a == arm] for arm in LOCKSTEP_ARMS}
    best = {arm: max(rs, key=lambda r: r["rate"]) for arm, rs in by.items()}
    base = best["pinger+echo"]["rate"]
    ratio = best["plant+pd"]["rate"] / base
    each = "; ".join(f"{arm} [{', '.join(format(r['rate'], '.0f') for r in rs)}]" for arm, rs in by.items())
    qos_note = "imu reliable (keep last 5) out, control_torque reliable (keep last 10) back"
    rows = [
        row("lockstep: control round trips per second, plant + pd_controller", best["plant+pd"]["rate"], "1/s",
            baseline="bare rclpy ping-pong (pinger + echo), same QoS", baseline_value=base, ratio=ratio,
            goal=">= 0.8x the bare ping-pong", goal_met=ratio >= 0.8,
            note=f"{qos_note}; one physics step per sample (dt 10 ms, 100 Hz); samples without an answer seen here"
                 f" (this process's reader) {[r['unanswered'] for r in by['plant+pd']]}; repetitions {each}" + (
                 "" if ratio >= 0.8 else
                 f"; short of 0.8x by {0.8 / ratio:.2f}x: the plant's side alone reaches"
                 f" {best['plant+echo']['rate'] / base:.2f}x and the controller's alone"
                 f" {best['pinger+pd']['rate'] / base:.2f}x; the loop is bounded by both")),
    ]
    for arm, what in (("plant+echo", "the plant's side alone (bare responder)"),
                      ("pinger+pd", "the controller's side alone (bare leader)")):
        rows.append(row(f"lockstep: round trips per second, {arm.replace('+', ' + ')}", best[arm]["rate"], "1/s",
                        baseline="bare ping-pong", baseline_value=base, ratio=best[arm]["rate"] / base, note=what))
    return rows


# --- driver -------------------------------------------------------------------------------------------------------

GOALS = {
    "fast": (fast_arm, fast_rows, FAST_ARMS),
    "realtime": (realtime_arm, realtime_rows, ("plant", "bare")),
    "lockstep": (lockstep_arm, lockstep_rows, LOCKSTEP_ARMS),
}


def settings(quick: bool) -> dict:
    """Repetitions per arm and measurement windows (wall s) per goal."""
    if quick:
        return {"repeats": 1, "fast": 4.0, "realtime": 8.0, "lockstep": 4.0}
    return {"repeats": 3, "fast": 10.0, "realtime": 30.0, "lockstep": 10.0}


def run(quick: bool = False, only: tuple[str, ...] = tuple(GOALS)) -> dict:
    """Every goal as result rows (see run_all.py); the arms alternate within each goal."""
    cfg = settings(quick)
    domains = H.domains()
    results = []
    for goal in only:
        measure_arm, rows, arms = GOALS[goal]
        reps = [(arm, measure_arm(arm, next(domains), cfg[goal])) for _ in range(cfg["repeats"]) for arm in arms]
        results += rows(reps)
    load = os.getloadavg()
    return {"name": "live", "scenario": f"boom preset, {cfg['repeats']} repetition(s) per arm, alternating;"
                                        f" load average at the end {load[0]:.2f} (2 logical CPUs shared)",
            "results": results}


def _print(result: dict) -> None:
    for r in result["results"]:
        ratio = "" if r["ratio"] is None else f"  ratio {r['ratio']:.3g}"
        met = "" if r["goal_met"] is None else f"  goal {r['goal']}: {'met' if r['goal_met'] else 'NOT met'}"
        base = "" if r["baseline"] is None else f"   | baseline {r['baseline_value']:.4g} ({r['baseline']})"
        print(f"{r['metric']}: {r['value']:.4g} {r['unit']}{base}{ratio}{met}")
        if r["note"]:
            print(f"    {r['note']}")
    print(result["scenario"])


def markdown(result: dict, quick: bool) -> str:
    """bench/results_live.md: the rows beside their baselines, with the machine and the scenario."""
    from run_all import fmt, machine

    m = machine()
    lines = ["# Live plant against the transport floor", "",
             f"`python bench/bench_live.py{' --quick' if quick else ''} --write` on {m['date']}, {m['cpu']},"
             f" {m['nproc']} logical CPUs, load average {m['loadavg_1_5_15']}. {result['scenario']}.", "",
             "Ratio > 1 is better than the baseline measured in the same run.", "",
             "| metric | value | unit | baseline | baseline value | ratio | goal | met | note |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in result["results"]:
        lines.append("| " + " | ".join(fmt(r[k]) for k in (
            "metric", "value", "unit", "baseline", "baseline_value", "ratio", "goal", "goal_met", "note")) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one repetition per arm, short windows")
    ap.add_argument("--only", default=",".join(GOALS), help=f"comma-separated goals of {', '.join(GOALS)}")
    ap.add_argument("--json", action="store_true", help="print the result dict as JSON")
    ap.add_argument("--write", action="store_true", help="also write bench/results_live.md")
    args = ap.parse_args(argv)
    only = tuple(g.strip() for g in args.only.split(",") if g.strip())
    unknown = [g for g in only if g not in GOALS]
    if unknown:
        print(f"bench_live: unknown goal(s) {', '.join(unknown)}; have {', '.join(GOALS)}", file=sys.stderr)
        return 2
    result = run(args.quick, only)
    print(json.dumps(result, indent=1)) if args.json else _print(result)
    if args.write:
        (HERE / "results_live.md").write_text(markdown(result, args.quick))
    return 0


if __name__ == "__main__":
    sys.exit(main())
