"""Where the shipped configuration lives, in a checkout, a venv install or a ROS 2 install."""

from __future__ import annotations

import sys
from pathlib import Path

from stewart_emulator.errors import ConfigError


def config_dir() -> Path:
    """The ``config/`` directory: the checkout's, else ``<prefix>/share/stewart_emulator``."""
    candidates = [Path(__file__).resolve().parents[1] / "config",
                  Path(sys.prefix) / "share" / "stewart_emulator" / "config"]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("stewart_emulator")) / "config")
    except Exception:  # not in a ROS 2 workspace: fine
        pass
    for c in candidates:
        if (c / "scenarios").is_dir():
            return c
    raise ConfigError("cannot find the shipped config/ directory (looked in "
                      + ", ".join(str(c) for c in candidates) + ")")


def config_path(*parts: str) -> Path:
    """A file under :func:`config_dir`; raises ConfigError if it does not exist."""
    p = config_dir().joinpath(*parts)
    if not p.exists():
        raise ConfigError(f"no shipped config file {'/'.join(parts)}")
    return p
