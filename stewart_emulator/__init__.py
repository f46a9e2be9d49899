"""stewart_emulator: emulate the MPI Stewart platform on a larger motion system (ROS 2)."""

__version__ = "0.1.0"
