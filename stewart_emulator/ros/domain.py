"""The ROS domain id, checked before any DDS participant is made (no rclpy import here).

Fast DDS (the RMW this package ships with) maps a domain to UDP ports
``7400 + 250 * domain + offset`` (offsets up to ``11 + 2 * participant``); above domain 232
the ports pass 65535 and it refuses to make the participant ("port number is too high"),
after which a run would die with no report.  So a domain id outside 0..232 is refused at
start with one line.  (ROS 2's documentation also advises 0..101 on Linux, whose ephemeral
ports begin at 32768: that is advice, not a refusal, and is not enforced.)
"""

from __future__ import annotations

import os
from typing import Mapping

from stewart_emulator.errors import ConfigError

#: The largest domain id Fast DDS accepts.
MAX_DOMAIN_ID = 232


def check_domain_id(value, what: str = "ROS domain id") -> int:
    """``value`` (an int, or a string of one, e.g. ``ROS_DOMAIN_ID``) as a domain id.

    Parameters
    ----------
    value : int or str
        The domain id to check.
    what : str
        How the one line names it (``--domain-id``, ``ROS_DOMAIN_ID``).

    Returns
    -------
    int
        The domain id, 0..232.

    Raises
    ------
    ConfigError
        Not a whole number, or outside 0..232 (one line, saying what Fast DDS accepts).
    """
    if isinstance(value, bool):
        raise ConfigError(f"{what} must be a whole number 0..{MAX_DOMAIN_ID}, not {value!r}")
    if isinstance(value, str):
        text = value.strip()
        try:
            value = int(text, 10)
        except ValueError:
            raise ConfigError(f"{what} must be a whole number 0..{MAX_DOMAIN_ID}, not "
                              f"{text!r}") from None
    elif not isinstance(value, int):
        try:
            as_int = int(value)
        except (TypeError, ValueError, OverflowError):
            as_int = None
        if as_int is None or as_int != value:
            raise ConfigError(f"{what} must be a whole number 0..{MAX_DOMAIN_ID}, not "
                              f"{value!r}")
        value = as_int
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise ConfigError(f"{what} {value} is out of range: Fast DDS accepts 0..{MAX_DOMAIN_ID} "
                          "(above 232 the UDP ports it needs pass 65535: 'port number is too "
                          "high')")
    return value


def environment_domain_id(env: Mapping[str, str] | None = None) -> int | None:
    """``ROS_DOMAIN_ID`` of ``env`` (default: this process's) checked, None when unset or
    empty (rcl's default, 0)."""
    env = os.environ if env is None else env
    raw = env.get("ROS_DOMAIN_ID", "")
    return check_domain_id(raw, "ROS_DOMAIN_ID") if raw.strip() else None
