"""Static bias or sag: a constant offset of the measured position."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import Block, BlockState, ParamSpec


class BiasState(BlockState):
    """Adds the offset to the position; rates pass unchanged."""

    def __init__(self, offset: float, pos0: np.ndarray) -> None:
        self.offset = offset
        self.y = np.asarray(pos0, dtype=float).copy()

    def step(self, pos, vel, acc):
        self.y = pos + self.offset
        return self.y.copy(), vel.copy(), acc.copy()

    def output(self):
        return self.y.copy()

    def adopt(self, other):
        if isinstance(other, BiasState) and other.y.shape == self.y.shape:
            self.y = other.y.copy()


class Bias(Block):
    """``y = x + offset_m``: a static sag or calibration offset (m, or rad on rotations).

    The offset is affine, not linear: it leaves every excited line untouched (frequency
    response 1 at ``f > 0``) and shows only in the mean of the output (the DC line).
    """

    effect = "bias"
    linear = True
    summary = "static bias or sag (constant output offset)"
    PARAMS = {"offset_m": ParamSpec("m or rad", lo=-1.0, hi=1.0, guess=0.0,
                                    doc="constant offset added to the output")}

    def evidence(self, ctx):
        unit = "mrad" if ctx.dof in ("roll", "pitch", "yaw") else "mm"
        return (f"the output's mean sits {1e3 * self.offset_m:+.2f} {unit} from the model's "
                f"at every period while the lines agree: a static bias or sag")

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        return np.ones(np.shape(freq_hz), dtype=complex)

    def dc_offset(self) -> float:
        """The constant added to the output (m or rad)."""
        return self.offset_m

    def new_state(self, dt_s, pos0):
        return BiasState(self.offset_m, np.asarray(pos0, dtype=float) + self.offset_m)

    def simulate(self, dt_s, pos, vel, acc):
        return pos + self.offset_m, vel.copy(), acc.copy()
