"""IMU lever arm: an IMU away from the rotation centre feels angular acceleration as linear."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.dofs import is_rotation
from stewart_emulator.core.effects.coupling import CrossBlock
from stewart_emulator.core.blocks import ParamSpec
from stewart_emulator.errors import ConfigError


class LeverArm(CrossBlock):
    """``dofs [rotation, translation]``: the translation reads ``+ r_m * rotation``.

    An IMU at offset ``r`` measures ``a + alpha x r`` (tangential term); in a per-DOF chain
    working in positions this is the position-domain equivalent ``x_to += r_m * theta_from``
    (differentiated twice it is ``r_m * alpha``).  ``r_m`` is the signed lever (m/rad), e.g.
    pitch -> surge with the IMU ``r_m`` above the rotation centre.  The centripetal term
    ``w x (w x r)`` is second order in the rate and left out.  Only meaningful on IMU outputs.
    """

    effect = "lever_arm"
    summary = "IMU lever arm: angular acceleration read as linear (dofs [rotation, translation])"
    PARAMS = {"r_m": ParamSpec("m/rad", lo=-5.0, hi=5.0, guess=0.0, doc="signed lever arm")}

    offer = "cross"

    def evidence(self, ctx):
        return (f"{ctx.to} acceleration follows {ctx.dof} angular acceleration: IMU lever "
                f"arm {self.r_m:.3f} m")

    def _validate_kinds(self) -> None:
        if not (is_rotation(self.dofs[0]) and not is_rotation(self.dofs[1])):
            raise ConfigError("lever_arm.dofs must be [rotation, translation], got "
                              f"{list(self.dofs)}")

    def matrix(self):
        return np.array([[1.0, 0.0], [self.r_m, 1.0]])
