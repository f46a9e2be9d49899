"""The one registry of effect blocks, used by model YAML, the emulator, the diagnosis and the CLI.

Adding an effect = one module in ``core/effects`` + one line here + tests.
"""

from __future__ import annotations

from typing import Any, Mapping

from stewart_emulator.core.blocks import Block
from stewart_emulator.core.effects.delay import Delay
from stewart_emulator.core.effects.gain import Gain
from stewart_emulator.core.effects.lowpass import Lowpass
from stewart_emulator.core.effects.platform_filter import PlatformFilter
from stewart_emulator.core.effects.rate_limit import RateLimit
from stewart_emulator.core.effects.resonance import Resonance
from stewart_emulator.errors import ConfigError

EFFECTS: dict[str, type[Block]] = {
    "platform_filter": PlatformFilter,
    "delay": Delay,
    "gain": Gain,
    "lowpass": Lowpass,
    "resonance": Resonance,
    "rate_limit": RateLimit,
}


def _register_optional() -> None:
    """Effects that live in their own modules and register themselves here (one line each)."""
    from stewart_emulator.core.effects import extra  # noqa: F401  (adds to EFFECTS)


def block_from_dict(spec: Mapping[str, Any]) -> Block:
    """Build a block from its YAML mapping ``{"effect": name, <params>, "dofs": [...]}``."""
    if not isinstance(spec, Mapping):
        raise ConfigError(f"a block must be a mapping with an 'effect' key, got {spec!r}")
    spec = dict(spec)
    name = spec.pop("effect", None)
    if name is None:
        raise ConfigError(f"block {spec!r} has no 'effect' key")
    cls = EFFECTS.get(name)
    if cls is None:
        raise ConfigError(f"unknown effect {name!r}; known effects: {', '.join(sorted(EFFECTS))}")
    dofs = spec.pop("dofs", None)
    if dofs is not None and (isinstance(dofs, str) or not isinstance(dofs, (list, tuple))):
        raise ConfigError(f"{name}.dofs must be a list of DOF names, got {dofs!r}")
    return cls(dofs=dofs, **spec)


_register_optional()
