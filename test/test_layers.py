"""The core and the analysis never import ROS or bag libraries (STYLE.md rule 1)."""

import pkgutil
import subprocess
import sys

import stewart_emulator


def test_core_and_analysis_import_no_ros_or_bag_library():
    mods = [m.name for m in pkgutil.walk_packages(stewart_emulator.__path__, "stewart_emulator.")
            if m.name.startswith(("stewart_emulator.core", "stewart_emulator.analysis"))]
    assert len(mods) > 10
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            "bad = sorted(k for k in sys.modules if k.split('.')[0] in "
            "('rclpy', 'mcap', 'rosbags', 'geometry_msgs', 'sensor_msgs'))\n"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""
