"""Degrees of freedom, their order and their units.

The six DOFs are always stored in this order in arrays of shape ``(..., 6)``:
surge x, sway y, heave z (m, REP-103: x forward, y left, z up) and roll, pitch, yaw (rad).
"""

from __future__ import annotations

from typing import Iterable

from stewart_emulator.errors import ConfigError

DOFS: tuple[str, ...] = ("surge", "sway", "heave", "roll", "pitch", "yaw")
TRANSLATIONS: tuple[str, ...] = DOFS[:3]
ROTATIONS: tuple[str, ...] = DOFS[3:]
DOF_INDEX: dict[str, int] = {name: i for i, name in enumerate(DOFS)}


def dof_index(name: str) -> int:
    """Index of a DOF name in :data:`DOFS`; raises :class:`ConfigError` for an unknown name."""
    try:
        return DOF_INDEX[name]
    except KeyError:
        raise ConfigError(f"unknown DOF {name!r}; expected one of {', '.join(DOFS)}") from None


def dof_indices(names: Iterable[str] | None) -> tuple[int, ...]:
    """Indices of several DOF names (all six when ``names`` is None)."""
    if names is None:
        return tuple(range(6))
    idx = tuple(dof_index(n) for n in names)
    if not idx:
        raise ConfigError("an empty 'dofs' list selects no degree of freedom")
    return idx


def is_rotation(name: str) -> bool:
    """True for roll, pitch and yaw."""
    return dof_index(name) >= 3


def position_unit(name: str) -> str:
    """SI unit of a DOF's position: 'm' or 'rad'."""
    return "rad" if is_rotation(name) else "m"
