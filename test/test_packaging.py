"""The ament_python packaging: a real `colcon build` into a temporary directory and the installed layout.

The ros2 CLI is not installable here, so `ros2 run thermal_attitude <exe>` is reproduced the way ros2run
resolves it: source the colcon-generated ``install/setup.bash``, ask the ament index for the package
prefix, run ``<prefix>/lib/thermal_attitude/<exe>``.
"""

from __future__ import annotations

import configparser
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from procs import REPO_ROOT
from thermal_attitude.io.mcap_reader import McapReader, McapReadError

pytestmark = [pytest.mark.slow, pytest.mark.ros]

PACKAGE = "thermal_attitude"
EXECUTABLES = ("thermal-attitude", "plant", "sun_source", "pd_controller", "replay")
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", "thermal_attitude", "config", "launch")


def _build_env(tmp: Path) -> dict[str, str]:
    """colcon's environment: the venv on AMENT_PREFIX_PATH (message packages), no repo on PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "COLCON_PREFIX_PATH")}
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env["COLCON_HOME"] = str(tmp / "colcon_home")
    return env


@pytest.fixture(scope="module")
def colcon_build(tmp_path_factory) -> tuple[Path, dict[str, str], str]:
    """Copy the package sources to a temporary workspace, `colcon build` it; returns (install base, env, output)."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / PACKAGE
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in SOURCES:
        path = REPO_ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        elif path.exists():
            shutil.copy2(path, src / name)
    env = _build_env(ws)
    colcon = Path(sys.executable).parent / "colcon"
    cmd = [str(colcon), "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
           "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
           "--event-handlers", "console_direct+"]
    result = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    return ws / "install", env, result.stdout + result.stderr


@pytest.fixture(scope="module")
def colcon_install(colcon_build) -> tuple[Path, dict[str, str]]:
    """(install base, env) of the colcon build."""
    return colcon_build[:2]


def _sourced(install: Path, env: dict[str, str], command: str) -> subprocess.CompletedProcess:
    """Run a bash command after sourcing the workspace's setup.bash, as a ROS user would."""
    script = f'source "{install}/setup.bash" && {command}'
    return subprocess.run(["bash", "-c", script], cwd=install.parent, env=env, capture_output=True, text=True,
                          timeout=120)


def _ros2_run(install: Path, env: dict[str, str], exe: str, *args: str) -> subprocess.CompletedProcess:
    """What `ros2 run thermal_attitude <exe> <args>` does: ament-index prefix, then lib/<package>/<exe>."""
    locate = (f'prefix=$("{sys.executable}" -c "from ament_index_python.packages import get_package_prefix; '
              f'print(get_package_prefix(\'{PACKAGE}\'))") && exec "$prefix/lib/{PACKAGE}/{exe}"')
    return _sourced(install, env, " ".join([locate, *args]))


def test_executables_are_installed_under_lib_package(colcon_install):
    install, _ = colcon_install
    lib = install / PACKAGE / "lib" / PACKAGE
    for exe in EXECUTABLES:
        path = lib / exe
        assert path.is_file(), f"{path} missing; lib/{PACKAGE} holds {sorted(p.name for p in lib.glob('*'))}"
        assert os.access(path, os.X_OK), f"{path} is not executable"


def test_plant_script_points_at_plant_node_main(colcon_install):
    install, _ = colcon_install
    entry_points = configparser.ConfigParser()
    found = list((install / PACKAGE / "lib").glob(f"python3.11/site-packages/{PACKAGE}-*/entry_points.txt"))
    assert len(found) == 1, f"expected one installed entry_points.txt, found {found}"
    entry_points.read(found[0])
    assert entry_points["console_scripts"]["plant"] == "thermal_attitude.ros.plant_node:main"
    shebang = (install / PACKAGE / "lib" / PACKAGE / "plant").read_text().splitlines()[0]
    # the venv's bin directory, whichever path leads to it (a checkout's .venv may be a link to a shared venv)
    assert shebang.startswith("#!") and Path(shebang[2:]).parent.resolve() == Path(sys.executable).parent.resolve(), \
        shebang


def test_ros2_run_thermal_attitude_help_uses_the_install_tree(colcon_install):
    install, env = colcon_install
    result = _ros2_run(install, env, "thermal-attitude", "--help")
    assert result.returncode == 0, result.stderr
    assert "usage: thermal-attitude" in result.stdout
    assert "simulate" in result.stdout
    where = _sourced(install, env, f'"{sys.executable}" -c "import {PACKAGE}; print({PACKAGE}.__file__)"')
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(install), where.stdout


def test_setup_py_installs_marker_and_manifest_itself(colcon_build):
    # colcon-ros adds both implicitly, with a warning, when setup.py's data_files lack them
    output = colcon_build[2]
    assert "doesn't explicitly" not in output, output


def test_ament_resource_index_marker_is_installed(colcon_install):
    install, env = colcon_install
    marker = install / PACKAGE / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file()
    result = _sourced(install, env, f'"{sys.executable}" -c "from ament_index_python.packages import '
                      f'get_package_share_directory as d; print(d(\'{PACKAGE}\'))"')
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == install / PACKAGE / "share" / PACKAGE


def test_package_xml_and_parameter_files_are_installed(colcon_install):
    install, _ = colcon_install
    share = install / PACKAGE / "share" / PACKAGE
    assert (share / "package.xml").read_bytes() == (REPO_ROOT / "package.xml").read_bytes()
    configs = sorted(p.name for p in (REPO_ROOT / "config").glob("*.yaml"))
    assert "boom.yaml" in configs
    for name in configs:
        assert (share / "config" / name).read_bytes() == (REPO_ROOT / "config" / name).read_bytes(), name


def test_ros2_run_plant_from_the_install_tree_simulates_and_records(colcon_install, tmp_path):
    """`ros2 run thermal_attitude plant` with the installed boom.yaml runs the physics and writes its MCAP."""
    install, env = colcon_install
    env = dict(env, PYTHONUNBUFFERED="1")
    config = install / PACKAGE / "share" / PACKAGE / "config" / "boom.yaml"
    bag = tmp_path / "plant.mcap"
    locate = (f'prefix=$("{sys.executable}" -c "from ament_index_python.packages import get_package_prefix; '
              f'print(get_package_prefix(\'{PACKAGE}\'))") && exec "$prefix/lib/{PACKAGE}/plant"')
    args = f"--ros-args --params-file {config} -p node.real_time_factor:=0.0 -p node.stop_time:=2.0 " \
           f"-p log.mcap_path:={bag}"
    proc = subprocess.Popen(["bash", "-c", f'source "{install}/setup.bash" && {locate} {args}'], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        stamps: list[float] = []
        # the condition, not a sleep: the file holds the sample at stop_time (its chunk is flushed within
        # log.flush_interval of wall time while the plant holds there)
        while time.monotonic() < deadline and not (stamps and stamps[-1] >= 2.0 - 1e-9):
            time.sleep(0.05)
            assert proc.poll() is None, proc.stdout.read()
            try:
                stamps = [m.log_time * 1e-9 for m in McapReader(bag).messages(topics=["/theta"])]
            except McapReadError:
                stamps = []
        os.killpg(proc.pid, signal.SIGINT)
        output = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, output
    assert "plant ready" in output, output
    stamps = [m.log_time * 1e-9 for m in McapReader(bag).messages(topics=["/theta"])]
    assert stamps[0] == 0.0 and abs(stamps[-1] - 2.0) < 1e-9, (stamps[:3], stamps[-3:])


# --- launch files and package.xml (the launch packages are not installable here: checked statically) -------------

LAUNCH_FILES = sorted((REPO_ROOT / "launch").glob("*.launch.py"))
ROSDEP_KEYS = {  # imported top-level module -> rosdep key (checked against ros/rosdistro rosdep/*.yaml), None = pip
    "rclpy": "rclpy", "std_msgs": "std_msgs", "geometry_msgs": "geometry_msgs", "sensor_msgs": "sensor_msgs",
    "std_srvs": "std_srvs", "diagnostic_msgs": "diagnostic_msgs", "rosgraph_msgs": "rosgraph_msgs",
    "rcl_interfaces": "rcl_interfaces", "builtin_interfaces": "builtin_interfaces", "rosidl_parser": "rosidl_parser",
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm", "numba": "python3-numba", "mcap_ros2": "mcap-ros2-support", "launch": "launch",
    "launch_ros": "launch_ros", "control": None, "mcap": None, "rerun": None, "rerun_cli": None, "zstandard": None,
    "lz4": None, "pyarrow": None, "dask": None,
    "distributed": None,
}
PIP_NAMES = {"control": "control", "mcap": "mcap", "rerun": "rerun-sdk", "rerun_cli": "rerun-sdk",
             "zstandard": "zstandard", "lz4": "lz4",
             "pyarrow": "pyarrow", "dask": "dask", "distributed": "dask"}


def _imports(path: Path) -> set[str]:
    """Top-level modules that a file imports (absolute imports only)."""
    import ast

    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _launch_calls(path: Path) -> tuple[set[str], set[str]]:
    """(executables of every launch_ros Node, file names of every share-relative path) named in a launch file."""
    import ast

    executables, files = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Node":
            executables.update(k.value.value for k in node.keywords if k.arg == "executable")
        if isinstance(node, ast.List) and all(isinstance(e, ast.Constant) for e in node.elts[1:]):
            parts = [e.value for e in node.elts[1:]]
            if parts and str(parts[-1]).endswith(".yaml"):
                files.add("/".join(parts))
    return executables, files


def test_launch_files_exist_and_import_only_launch_and_launch_ros():
    assert {p.name for p in LAUNCH_FILES} == {"gnc_loop.launch.py", "plant.launch.py"}
    for path in LAUNCH_FILES:
        assert _imports(path) <= {"launch", "launch_ros"}, (path.name, _imports(path))


def test_launch_files_are_installed_and_name_installed_executables_and_parameter_files(colcon_install):
    install, _ = colcon_install
    share, lib = install / PACKAGE / "share" / PACKAGE, install / PACKAGE / "lib" / PACKAGE
    for path in LAUNCH_FILES:
        assert (share / "launch" / path.name).read_bytes() == path.read_bytes(), path.name
        executables, files = _launch_calls(path)
        assert executables and files, f"{path.name}: nothing found to check"
        for exe in executables:
            assert os.access(lib / exe, os.X_OK), f"{path.name}: executable {exe} not installed"
        for name in files:
            assert (share / name).is_file(), f"{path.name}: {name} not installed"
    assert _launch_calls(REPO_ROOT / "launch" / "gnc_loop.launch.py")[0] == {"plant", "sun_source", "pd_controller"}


def test_package_xml_declares_every_runtime_dependency_by_its_rosdep_key():
    import xml.etree.ElementTree as ET

    exec_depends = {e.text for e in ET.parse(REPO_ROOT / "package.xml").getroot().iter("exec_depend")}
    stdlib = set(sys.stdlib_module_names) | {PACKAGE}
    sources = [*(REPO_ROOT / PACKAGE).rglob("*.py"), *LAUNCH_FILES]
    imported = set().union(*(_imports(p) for p in sources)) - stdlib
    assert imported <= set(ROSDEP_KEYS), f"no rosdep decision for {sorted(imported - set(ROSDEP_KEYS))}"
    missing = {ROSDEP_KEYS[m] for m in imported if ROSDEP_KEYS[m]} - exec_depends
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"
    requirements = (REPO_ROOT / "requirements.txt").read_text().lower()
    for module in imported:
        if ROSDEP_KEYS[module] is None:
            assert f"\n{PIP_NAMES[module]}" in requirements, f"{module}: no rosdep key, so requirements.txt pins it"
