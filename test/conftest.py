"""Test-suite set-up: the repository on sys.path, an isolated ROS 2 environment, no leftover child processes.

For the whole session, unless already set by the caller (``.ci/run`` sets
them): ``ROS_DOMAIN_ID`` is a random integer in 1..100,
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, and ``ROS_LOG_DIR`` / ``ROS_HOME``
point into the session's temporary directory.  Child processes get the same
settings through the ``ros_env`` fixture (or ``procs.ros_env()``); start them
with ``procs.spawn`` so that every one is stopped after the test that started it.
"""

from __future__ import annotations

import os
import random
import sys

import pytest

import procs

if str(procs.REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(procs.REPO_ROOT))


@pytest.fixture(scope="session", autouse=True)
def isolated_ros(tmp_path_factory):
    """Give this test session its own ROS domain, localhost-only discovery and a temporary ROS log dir."""
    ros_home = tmp_path_factory.mktemp("ros_home")
    procs.LOG_DIR = tmp_path_factory.mktemp("child_logs")
    with pytest.MonkeyPatch.context() as mp:
        if "ROS_DOMAIN_ID" not in os.environ:
            mp.setenv("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        mp.setenv("ROS_HOME", str(ros_home))
        mp.setenv("ROS_LOG_DIR", str(ros_home / "log"))
        yield os.environ["ROS_DOMAIN_ID"]


@pytest.fixture(autouse=True)
def _reap_children():
    """Stop every child that the test started with ``procs.spawn`` (its whole process group)."""
    yield
    procs.reap_all()


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment dict for child processes: isolated ROS settings, PYTHONPATH = repo root, unbuffered."""
    return procs.ros_env()


@pytest.hookimpl(trylast=True)  # after pytest-xdist's own hook (see below)
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``), the DDS and browser tests run one at a time, on one worker.

    Every test process shares one ROS domain, so two nodes of two tests must never run at once; the tests
    without DDS run on the other workers meanwhile.
    """
    for item in items:
        if item.get_closest_marker("ros") or item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.xdist_group("one_at_a_time"))

    # The ``@group`` suffix of each grouped test's node id, which ``--dist loadgroup`` schedules by.  pytest-xdist
    # 3.8 writes it to ``item._nodeid``, which pytest 9 no longer reads (the id is ``item._id``): without this every
    # group is silently ignored, and the DDS tests of two workers run at once.
    if not getattr(config.option, "loadgroup", False):
        return
    from _pytest.nodeid import coerce_node_id

    for item in items:
        names = sorted({str(m.args[0] if m.args else m.kwargs.get("name", "default"))
                        for m in item.iter_markers("xdist_group")})
        if names and "@" not in item.nodeid:
            item._id = coerce_node_id(f"{item.nodeid}@{'_'.join(names)}")
