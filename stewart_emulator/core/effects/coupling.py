"""Cross-axis coupling: a response in an undriven DOF caused by a driven one.

:class:`CrossBlock` is the shared base of the two-DOF mixing blocks (``coupling``,
``lever_arm``, ``misalignment``): it acts on the arrays of its two DOFs ``[from, to]`` with a
constant 2x2 matrix ``M`` (``out = M @ in``).  Besides the per-DOF ``frequency_response``
(the diagonal of ``M``) it offers :meth:`CrossBlock.cross_response` for the off-diagonal path.
"""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import Block, BlockState, ParamSpec
from stewart_emulator.errors import ConfigError


class CrossState(BlockState):
    """Memoryless mixing of position, velocity and acceleration by the block's matrix."""

    def __init__(self, matrix: np.ndarray, pos0: np.ndarray) -> None:
        self.m = matrix
        self.y = np.asarray(pos0, dtype=float).copy()

    def step(self, pos, vel, acc):
        self.y = self.m @ pos
        return self.y.copy(), self.m @ vel, self.m @ acc

    def output(self):
        return self.y.copy()


class CrossBlock(Block):
    """Base of the static two-DOF mixing blocks; subclasses give :meth:`matrix`."""

    linear = True

    def _validate(self) -> None:
        if len(self.dofs) != 2 or self.dofs[0] == self.dofs[1]:
            raise ConfigError(f"{self.effect}.dofs must name two different DOFs [from, to], "
                              f"got {list(self.dofs)}")
        self._validate_kinds()

    def _validate_kinds(self) -> None:
        """Checks on the kinds (translation/rotation) of the two DOFs; raise ConfigError."""

    def to_dict(self):
        d = super().to_dict()
        d["dofs"] = list(self.dofs)
        return d

    def matrix(self) -> np.ndarray:
        """``(2, 2)`` mixing matrix over ``[from, to]``."""
        raise NotImplementedError

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        m = self.matrix()
        i = self.dofs.index(dof) if dof in self.dofs else 1
        return m[i, i] * np.ones(np.shape(freq_hz), dtype=complex)

    def cross_response(self, freq_hz, from_dof: str, to_dof: str) -> np.ndarray:
        """Response of ``to_dof``'s output to ``from_dof``'s input (0 if not this block's)."""
        if from_dof not in self.dofs or to_dof not in self.dofs or from_dof == to_dof:
            return np.zeros(np.shape(freq_hz), dtype=complex)
        m = self.matrix()
        return m[self.dofs.index(to_dof), self.dofs.index(from_dof)] * np.ones(
            np.shape(freq_hz), dtype=complex)

    def new_state(self, dt_s, pos0):
        return CrossState(self.matrix(), np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        m = self.matrix().T
        return pos @ m, vel @ m, acc @ m


class Coupling(CrossBlock):
    """``to += k * from`` (``k`` in output units per input unit, e.g. rad/m for heave to pitch):
    the driven DOF leaks into an undriven one, as in the paper's Fig. 3 undriven axes."""

    effect = "coupling"
    summary = "cross-axis coupling from a driven DOF into an undriven one (dofs [from, to])"
    PARAMS = {"k": ParamSpec("to-unit per from-unit", lo=-10.0, hi=10.0, guess=0.0,
                             doc="coupling gain")}

    offer = "cross"

    def evidence(self, ctx):
        return (f"{ctx.to} responds at the {ctx.dof} lines with {self.k:.4g} of the driven "
                f"response: cross-axis coupling")

    def matrix(self):
        return np.array([[1.0, 0.0], [self.k, 1.0]])
