"""Does an rclpy executor in the plant's process delay the stepping thread's wake?  (Issue 24, goal 5.)

The plant's stepping thread sleeps until each 100 Hz sample deadline on ``threading.Event.wait`` (the runtime's
pacer), with the executor spinning in another thread of the same process and the GIL switch interval at 0.5 ms.
The hypothesis noted for the 1 kHz lateness was that the executor takes the GIL at the wake.  Three arms, each
in a fresh process, alternated: the pacer's wait alone; the same wait with a node spinning beside it (six
subscriptions, three services and ten publishers, each publishing one message per wake, as the plant's node
does); and ``time.sleep``, the bare publisher's wait.  A wake's lateness is the wall time after its deadline at
which the thread runs again.  Ratios are to the first arm of the same run; nothing here asserts a limit.

``python bench/bench_wake.py [--quick]`` prints the rows; ``run(quick)`` is what ``bench/run_all.py`` calls.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from timing import row  # noqa: E402

PERIOD = 0.01
"""The sample period of the plant's 100 Hz telemetry, s."""
ARMS = ("wait", "wait + executor", "sleep")


def _arm(arm: str, seconds: float) -> None:
    """One arm in this process: print the lateness of each wake (ms) as JSON."""
    sys.setswitchinterval(0.0005)  # the plant's (ros/plant_node.py GIL_SWITCH_INTERVAL)
    publishers = []
    if arm == "wait + executor":
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64
        from std_srvs.srv import Trigger

        rclpy.init()
        node = rclpy.create_node("bench_wake")
        for i in range(6):
            node.create_subscription(Float64, f"in{i}", lambda _msg: None, 10)
        for i in range(3):
            node.create_service(Trigger, f"srv{i}", lambda _req, res: res)
        publishers = [node.create_publisher(Float64, f"out{i}", 10) for i in range(10)]
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        message = Float64(data=1.0)
    stop = threading.Event()
    start, late = time.monotonic() + 0.5, []
    for n in range(round(seconds / PERIOD)):
        due = start + n * PERIOD
        remaining = due - time.monotonic()
        if remaining > 0.0:
            if arm == "sleep":
                time.sleep(remaining)
            else:
                stop.wait(remaining)
        late.append(time.monotonic() - due)
        for pub in publishers:
            pub.publish(message)
    print(json.dumps([x * 1e3 for x in late[50:]]))


def _measure(arm: str, seconds: float, env: dict) -> np.ndarray:
    out = subprocess.run([sys.executable, __file__, "--arm", arm, str(seconds)], env=env, check=True,
                         capture_output=True, text=True, timeout=seconds + 120).stdout
    return np.array(json.loads(out.strip().splitlines()[-1]))


def run(quick: bool = False) -> dict:
    """Benchmark entry point (see bench/run_all.py)."""
    rounds, seconds = (1, 5.0) if quick else (3, 20.0)
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(101, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    late: dict[str, list[np.ndarray]] = {arm: [] for arm in ARMS}
    for r in range(rounds):
        for arm in ARMS[r % len(ARMS):] + ARMS[:r % len(ARMS)]:
            late[arm].append(_measure(arm, seconds, env))
    stats = {arm: {q: float(np.median([np.percentile(x, q) for x in runs])) for q in (50, 99)}
             for arm, runs in late.items()}
    base = stats["wait"]
    results = []
    for arm in ARMS:
        for q in (50, 99):
            value = stats[arm][q]
            per_run = ", ".join(f"{np.percentile(x, q):.3g}" for x in late[arm])
            results.append(row(f"100 Hz wake lateness p{q}, {arm}", value, "ms", baseline="the pacer's wait alone",
                               baseline_value=base[q], ratio=base[q] / value if value else None,
                               note=f"median of {rounds} alternating runs of {seconds:g} s; per run {per_run} ms;"
                                    " ratio = baseline/arm"))
    return {"name": "wake", "results": results,
            "scenario": "one thread waking on absolute 100 Hz deadlines, GIL switch interval 0.5 ms"}


if __name__ == "__main__":
    if sys.argv[1:2] == ["--arm"]:
        _arm(sys.argv[2], float(sys.argv[3]))
    else:
        for r in run("--quick" in sys.argv)["results"]:
            print(f"{r['metric']:45s} {r['value']:8.3f} {r['unit']}  (baseline {r['baseline_value']:.3f})")
