"""IMU misalignment: the sensor axes are rotated by a small angle against the platform's."""

from __future__ import annotations

import math

import numpy as np

from stewart_emulator.core.dofs import is_rotation
from stewart_emulator.core.effects.coupling import CrossBlock
from stewart_emulator.core.blocks import ParamSpec
from stewart_emulator.errors import ConfigError


class Misalignment(CrossBlock):
    """``dofs [a, b]`` of the same kind: the sensor's axes are turned by ``angle_rad`` in the
    a-b plane, so ``a' = cos(d) a - sin(d) b`` and ``b' = sin(d) a + cos(d) b``.

    Driving ``a`` alone shows ``sin(angle_rad)`` of it in ``b`` (a cross-coupling of a small
    angle) and ``cos(angle_rad)`` in ``a``.  Only meaningful on IMU outputs.
    """

    effect = "misalignment"
    summary = "IMU axis misalignment by a small angle (dofs [a, b] of the same kind)"
    PARAMS = {"angle_rad": ParamSpec("rad", lo=-0.5, hi=0.5, guess=0.0,
                                     doc="rotation of the sensor axes")}

    offer = "cross"

    def evidence(self, ctx):
        return (f"{ctx.to} reads {math.sin(self.angle_rad):.4f} of {ctx.dof}: sensor axes "
                f"turned by {math.degrees(self.angle_rad):.2f} deg")

    def _validate_kinds(self) -> None:
        if is_rotation(self.dofs[0]) != is_rotation(self.dofs[1]):
            raise ConfigError("misalignment.dofs must be two translations or two rotations, "
                              f"got {list(self.dofs)}")

    def matrix(self):
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        return np.array([[c, -s], [s, c]])
