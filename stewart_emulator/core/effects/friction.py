"""Coulomb plus viscous friction on an actuator-like second-order plant."""

from __future__ import annotations

import math

import numpy as np

from stewart_emulator.core.effects.jit import njit
from stewart_emulator.core.blocks import Block, BlockState, ParamSpec

#: Integration sub-steps per tick (semi-implicit Euler with a stick-slip test).
SUBSTEPS = 4


def friction_tick(
    state: tuple[float, float], x0: float, x1: float, dt_s: float, wn: float, zeta: float,
    coulomb: float,
) -> tuple[float, float]:
    """Advance ``(y, v)`` over one tick while the input ramps from ``x0`` to ``x1``.

    ``y'' = wn^2 (x - y) - 2 zeta wn y' - coulomb sign(y')``, sticking while the drive is
    within the Coulomb level.
    """
    y, v = state
    h = dt_s / SUBSTEPS
    k2, c1 = wn * wn, 2.0 * zeta * wn
    for i in range(1, SUBSTEPS + 1):
        x = x0 + (x1 - x0) * i / SUBSTEPS
        drive = k2 * (x - y) - c1 * v
        if v == 0.0:
            if abs(drive) <= coulomb:
                continue
            v = h * (drive - math.copysign(coulomb, drive))
        else:
            v_new = v + h * (drive - math.copysign(coulomb, v))
            v = 0.0 if v_new * v < 0.0 else v_new
        y += h * v
    return y, v


class FrictionState(BlockState):
    """Per-DOF ``(y, v)`` of the plant; acceleration from the velocity change over the tick."""

    def __init__(self, block: "Friction", dt_s: float, pos0: np.ndarray) -> None:
        self.block, self.dt_s = block, dt_s
        self.y = np.asarray(pos0, dtype=float).copy()
        self.v = np.zeros_like(self.y)
        self.x = self.y.copy()

    def step(self, pos, vel, acc):
        b = self.block
        wn = 2 * math.pi * b.freq_hz
        v_old = self.v.copy()
        for j in range(pos.shape[0]):
            self.y[j], self.v[j] = friction_tick((self.y[j], self.v[j]), self.x[j], pos[j],
                                                 self.dt_s, wn, b.damping, b.coulomb)
        self.x = pos.copy()
        return self.y.copy(), self.v.copy(), (self.v - v_old) / self.dt_s

    def output(self):
        return self.y.copy()

    def adopt(self, other):
        if isinstance(other, FrictionState) and other.y.shape == self.y.shape:
            self.y, self.v, self.x = other.y.copy(), other.v.copy(), other.x.copy()


class Friction(Block):
    """A position servo ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` (``wn = 2 pi freq_hz``, viscous
    damping ratio ``damping``) whose moving mass also feels Coulomb friction of ``coulomb``
    (m/s^2 or rad/s^2: friction force over mass).  With ``coulomb = 0`` it is a resonance.

    Analytic describing function by equivalent linearisation: the Coulomb term acts on an
    output sinusoid of amplitude ``Y`` like an extra viscous damping ``4 coulomb / (pi w Y)``,
    and ``Y = A |N|`` is solved by bisection (:func:`friction_df`).  It holds while the plant
    never sticks; the numerical fallback covers stick-slip.
    """

    effect = "friction"
    linear = False
    summary = "Coulomb + viscous friction on a second-order actuator plant"
    PARAMS = {
        "freq_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=200.0, log=True, guess=10.0,
                             doc="servo natural frequency"),
        "damping": ParamSpec("-", lo=0.0, lo_open=True, hi=10.0, log=True, guess=0.7,
                             doc="viscous damping ratio"),
        "coulomb": ParamSpec("m/s^2 or rad/s^2", lo=0.0, hi=100.0, guess=0.05,
                             doc="Coulomb friction force over moving mass"),
    }
    DEFAULTS = {"freq_hz": 10.0, "damping": 0.7}

    offer = "nonlinear"
    CORNERS = ("freq_hz",)
    nests = "resonance"

    @classmethod
    def diagnosis_variants(cls, ctx):
        return [{"damping": 0.7}]

    @classmethod
    def diagnosis_starts(cls, ctx):
        return {"freq_hz": (6.0,),
                "coulomb": tuple(ctx.amplitude * (2 * math.pi * 6.0) ** 2
                                 * np.geomspace(0.01, 0.5, 4))}

    def evidence(self, ctx):
        return (f"small-amplitude lines stick and odd harmonics appear: Coulomb friction "
                f"{self.coulomb:.3g} on a {self.freq_hz:.2f} Hz servo")

    def new_state(self, dt_s, pos0):
        return FrictionState(self, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        wn = 2 * math.pi * self.freq_hz
        zeta, coulomb = self.damping, self.coulomb
        y = np.empty_like(pos, dtype=float)
        v = np.empty_like(y)
        for j in range(pos.shape[1]):
            y[:, j], v[:, j] = _friction_column(np.ascontiguousarray(pos[:, j], dtype=float),
                                                float(dt_s), wn, float(zeta),
                                                float(coulomb), SUBSTEPS)
        a = np.vstack([np.zeros((1, y.shape[1])), np.diff(v, axis=0) / dt_s])
        return y, v, a

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        f = np.asarray(freq_hz, dtype=float)
        amp = np.broadcast_to(np.asarray(0.0 if amplitude is None else amplitude, float), f.shape)
        fun = np.vectorize(lambda fi, ai: friction_df(fi, ai, self.freq_hz, self.damping,
                                                      self.coulomb), otypes=[complex])
        return fun(f, amp)


@njit
def _friction_column(xs, dt_s, wn, zeta, coulomb, substeps):
    """:func:`friction_tick` over a whole column (compiled; the diagnosis runs it often)."""
    n = xs.shape[0]
    ys, vs = np.empty(n), np.empty(n)
    h = dt_s / substeps
    k2, c1 = wn * wn, 2.0 * zeta * wn
    y, v, xk = xs[0], 0.0, xs[0]
    for i in range(n):
        x1 = xs[i]
        dx = x1 - xk
        for m in range(1, substeps + 1):
            drive = k2 * (xk + dx * (m / substeps) - y) - c1 * v
            if v == 0.0:
                if -coulomb <= drive <= coulomb:
                    continue
                v = h * (drive - coulomb if drive > 0 else drive + coulomb)
            else:
                v_new = v + h * (drive - coulomb if v > 0 else drive + coulomb)
                v = 0.0 if v_new * v < 0.0 else v_new
            y += h * v
        xk = x1
        ys[i] = y
        vs[i] = v
    return ys, vs


def friction_df(freq_hz: float, amplitude: float, fn_hz: float, damping: float,
                coulomb: float) -> complex:
    """Equivalent-linearisation describing function at ``freq_hz`` for input ``amplitude``."""
    wn, w = 2 * math.pi * fn_hz, 2 * math.pi * freq_hz

    def response(y_amp: float) -> complex:
        extra = 4 * coulomb / (math.pi * w * y_amp) if y_amp > 0 else math.inf
        if not math.isfinite(extra):
            return 0j
        return wn * wn / (wn * wn - w * w + 1j * w * (2 * damping * wn + extra))

    linear = wn * wn / (wn * wn - w * w + 2j * damping * wn * w)
    if coulomb <= 0 or amplitude <= 0 or w <= 0:
        return linear
    lo, hi = 0.0, amplitude * abs(linear)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if amplitude * abs(response(mid)) > mid:
            lo = mid
        else:
            hi = mid
    return response(0.5 * (lo + hi))
