"""The core and the analysis never import ROS or bag libraries (STYLE.md rule 1)."""

import pkgutil
import subprocess
import sys

import stewart_emulator


def _loaded_by(mods: list[str], match: str) -> str:
    """The modules ``match`` (an expression in ``k``, a loaded module's name) selects once
    ``mods`` are imported in a fresh interpreter, comma-separated."""
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            f"bad = sorted(k for k in sys.modules if {match})\n"
            "print(','.join(bad))")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip()


def test_core_and_analysis_import_no_ros_or_bag_library():
    mods = [m.name for m in pkgutil.walk_packages(stewart_emulator.__path__, "stewart_emulator.")
            if m.name.startswith(("stewart_emulator.core", "stewart_emulator.analysis"))]
    assert len(mods) > 10
    assert _loaded_by(mods, "k.split('.')[0] in ('rclpy', 'mcap', 'rosbags', 'geometry_msgs', "
                      "'sensor_msgs')") == ""


def test_the_simulation_and_the_analysis_do_not_import_scipy_signal_stats_or_pyplot():
    """scipy.signal and scipy.stats cost about a second to import, pyplot 0.3 s: every command
    and campaign worker paid them before its first line of work (pyplot: on the first
    figure)."""
    mods = ["stewart_emulator.analysis.diagnosis", "stewart_emulator.analysis.spectral",
            "stewart_emulator.analysis.report", "stewart_emulator.cli.compare",
            "stewart_emulator.core.model"]
    assert _loaded_by(mods, "k in ('scipy.signal', 'scipy.stats', 'matplotlib.pyplot')") == ""
