"""Registration point for the effect library beyond INTERFACE.md's table.

Each further effect lives in its own module under ``core/effects`` and is added to
``EFFECTS`` here with one line.
"""

from __future__ import annotations

from stewart_emulator.core import registry
from stewart_emulator.core.effects.actuator_inertia import ActuatorInertia
from stewart_emulator.core.effects.backlash import Backlash
from stewart_emulator.core.effects.bias import Bias
from stewart_emulator.core.effects.coupling import Coupling
from stewart_emulator.core.effects.friction import Friction
from stewart_emulator.core.effects.full_dynamics import FullDynamics
from stewart_emulator.core.effects.hysteresis import Hysteresis
from stewart_emulator.core.effects.lever_arm import LeverArm
from stewart_emulator.core.effects.misalignment import Misalignment
from stewart_emulator.core.effects.notch import Notch
from stewart_emulator.core.effects.sample_hold import SampleHold
from stewart_emulator.core.effects.washout import Washout

EXTRA: dict[str, type] = {}
EXTRA["actuator_inertia"] = ActuatorInertia
EXTRA["backlash"] = Backlash
EXTRA["bias"] = Bias
EXTRA["coupling"] = Coupling
EXTRA["friction"] = Friction
EXTRA["full_dynamics"] = FullDynamics
EXTRA["hysteresis"] = Hysteresis
EXTRA["lever_arm"] = LeverArm
EXTRA["misalignment"] = Misalignment
EXTRA["notch"] = Notch
EXTRA["sample_hold"] = SampleHold
EXTRA["washout"] = Washout

registry.EFFECTS.update(EXTRA)
