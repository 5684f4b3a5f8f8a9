"""ament_python build of thermal_attitude: `colcon build` installs it as a ROS 2 package.

The executables land in lib/thermal_attitude/ (see setup.cfg), so `ros2 run thermal_attitude plant`
finds them; the ament resource index marker, package.xml and the parameter files go to share/.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "thermal_attitude"


def _share(subdir: str, pattern: str) -> list[tuple[str, list[str]]]:
    """One data_files entry installing <subdir>/<pattern> to share/<package>/<subdir>, if any file matches."""
    files = sorted(glob(f"{subdir}/{pattern}"))
    return [(f"share/{PACKAGE}/{subdir}", files)] if files else []


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *_share("config", "*.yaml"),
        *_share("launch", "*.py"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="thermal_attitude maintainers",
    maintainer_email="thermal-attitude@example.org",
    description="Disturbance plant for thermally induced attitude dynamics of a spacecraft with a flexible appendage",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": [
            "thermal-attitude = thermal_attitude.cli:main",
            "plant = thermal_attitude.ros.plant_node:main",
            "sun_source = thermal_attitude.ros.sun_source:main",
            "pd_controller = thermal_attitude.ros.pd_controller:main",
            "replay = thermal_attitude.ros.replay:main",
        ],
    },
)
