"""ament_python package: installs with pip into a venv, or with colcon in a ROS 2 workspace."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "stewart_emulator"

# In a sourced ROS 2 environment (colcon build) rclpy and the messages come from the ROS
# install; in a plain venv they come from PyPI's Jazzy wheels.
ROS_WHEELS = [] if os.environ.get("AMENT_PREFIX_PATH") else [
    "ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"]


def tree(src):
    """data_files entries that mirror ``src`` under share/stewart_emulator."""
    out = {}
    for path in glob(f"{src}/**/*", recursive=True):
        if os.path.isfile(path):
            out.setdefault(os.path.join("share", PACKAGE, os.path.dirname(path)), []).append(path)
    return sorted(out.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        *tree("config"),
        *tree("msg_schemas"),
    ],
    python_requires=">=3.10",
    install_requires=["setuptools", "numpy", "scipy", "numba", "pyyaml", "matplotlib", "mcap",
                      "lz4", "zstandard", "rosbags", "pandas", "pyarrow", "h5py",
                      "dask[distributed]", "threadpoolctl", *ROS_WHEELS],
    # "test": pytest, and colcon with ament_index_python for the workspace test
    # (test/test_workspace.py builds the package with colcon and runs it via the ament index)
    extras_require={"test": ["pytest", "pytest-xdist", "pytest-rerunfailures", "colcon-core",
                             "colcon-ros",
                             "colcon-python-setup-py",
                             "colcon-package-information", "colcon-recursive-crawl",
                             "colcon-parallel-executor", "ros-jazzy-ament-index-python"],
                    # "flight": JSBSim for flight_node and `stewart-emulator fly`
                    "flight": ["jsbsim"]},
    zip_safe=False,
    maintainer="stewart_emulator maintainers",
    maintainer_email="stewart-emulator@example.org",
    description="Emulate the MPI Stewart platform on a larger motion system (ROS 2).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "command_node = stewart_emulator.ros.command_node:main",
            "emulator_node = stewart_emulator.ros.emulator_node:main",
            "imu_node = stewart_emulator.ros.imu_node:main",
            "analyser_node = stewart_emulator.ros.analyser_node:main",
            "recorder_node = stewart_emulator.ros.recorder_node:main",
            "player_node = stewart_emulator.ros.player_node:main",
            "cueing_node = stewart_emulator.ros.cueing_node:main",
            "flight_node = stewart_emulator.ros.flight_node:main",
            # the interface's name for it (INTERFACE.md, "Being added"): the same node
            "jsbsim_node = stewart_emulator.ros.flight_node:main",
            "stewart-emulator = stewart_emulator.cli.main:entry",
        ],
    },
)
