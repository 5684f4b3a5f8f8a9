"""The test-side probe node: an error in its executor thread surfaces at the next wait, not as a timeout."""

from __future__ import annotations

import time

import pytest
from ros_util import wait_until
from std_msgs.msg import Float64

from thermal_attitude.ros.qos import qos
from thermal_attitude.topics import planar as M

pytest_plugins = ["ros_util"]


@pytest.mark.ros
def test_a_failing_callback_is_raised_by_the_next_wait(probe):
    def fail(msg):
        raise RuntimeError(f"callback failed on {msg.data}")

    probe.node.create_subscription(Float64, "echo", fail, qos(M.COMMAND))
    pub = probe.publisher("echo", Float64, qos(M.COMMAND))
    probe.wait_matched(pub)
    pub.publish(Float64(data=1.0))
    start = time.monotonic()
    with pytest.raises(AssertionError, match="callback failed on 1.0"):
        wait_until(lambda: False, 30, "nothing (the callback's error comes first)")
    assert time.monotonic() - start < 30, "raised before the timeout"
