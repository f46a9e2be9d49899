"""The effect-block protocol shared by the emulator, the fits, the diagnosis and the report.

A model is an ordered chain of blocks, each applied per degree of freedom to the signal that
flows from setpoint to measured output.  Every block

* declares its parameters in ``PARAMS`` (name -> :class:`ParamSpec`), validated in one place;
* has a frequency response (linear blocks) or a describing function (nonlinear blocks);
* steps in time through a :class:`BlockState`, carrying position, velocity and acceleration so
  that the emulated platform's rates come from filter states, never from differencing.

What the diagnosis (:mod:`stewart_emulator.analysis.diagnosis`) knows of an effect lives on its
class too: how it is offered as a missing effect (:attr:`Block.offer`), where its fit starts
(:meth:`Block.diagnosis_starts`), when a fitted block is physically plausible
(:meth:`Block.plausible`) and the sentence of evidence it prints (:meth:`Block.evidence`).

Adding an effect = one module in :mod:`stewart_emulator.core.effects` + one registry line in
:mod:`stewart_emulator.core.registry` + tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from stewart_emulator.core.dofs import DOFS, dof_indices
from stewart_emulator.core.filters import lfilter, ss2tf
from stewart_emulator.errors import ConfigError


@dataclass(frozen=True)
class ParamSpec:
    """Bounds and meaning of one block parameter (SI units).

    ``lo``/``hi`` are inclusive unless ``lo_open``/``hi_open``; ``log`` marks parameters that a
    fit should search on a logarithmic scale; ``guess`` is a neutral starting value for fits.
    """

    unit: str
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    log: bool = False
    guess: float | None = None
    integer: bool = False
    doc: str = ""

    def check(self, name: str, value: Any, effect: str) -> float:
        """Return ``value`` as a float, or raise :class:`ConfigError` naming the bound broken."""
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ConfigError(f"{effect}.{name} must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"{effect}.{name} must be finite, got {v}")
        if self.integer and v != round(v):
            raise ConfigError(f"{effect}.{name} must be a whole number, got {v}")
        too_low = v <= self.lo if self.lo_open else v < self.lo
        too_high = v >= self.hi if self.hi_open else v > self.hi
        if too_low or too_high:
            lo = ("(" if self.lo_open else "[") + f"{self.lo:g}"
            hi = f"{self.hi:g}" + (")" if self.hi_open else "]")
            raise ConfigError(f"{effect}.{name} = {v:g} {self.unit} is outside {lo}, {hi}")
        return v


class BlockState:
    """Mutable per-run state of one block over its selected DOFs.

    Subclasses implement :meth:`step`; arrays have shape ``(k,)`` for the block's ``k`` DOFs.
    """

    def step(
        self, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance by one time step to the end of the step; inputs are values at the end."""
        raise NotImplementedError

    def output(self) -> np.ndarray:
        """Current output position, shape ``(k,)``."""
        raise NotImplementedError

    def adopt(self, other: "BlockState") -> None:
        """Take over the state of a same-kind block so that a parameter change has no jump."""


#: Corner frequencies must lie within [lowest line / BAND, highest line * BAND] to be seen.
BAND = 2.5


@dataclass(frozen=True)
class DiagnosisContext:
    """What an effect needs to know of a measurement to be proposed, started and judged.

    Attributes
    ----------
    dof : the driven DOF.
    band_hz : lowest and highest measured line (Hz).
    amplitude : RMS position amplitude of the driven input's lines (m or rad).
    peak_speed : largest speed of the driven setpoint (m/s or rad/s).
    old : the block being re-fitted (a refit), else None.
    to : the DOF a two-DOF block feeds (cross effects), else None.
    """

    dof: str
    band_hz: tuple[float, float]
    amplitude: float = 0.0
    peak_speed: float = 0.0
    old: "Block | None" = None
    to: str | None = None


class Block:
    """Base class of all effect blocks. Instances are immutable; state lives in a BlockState."""

    effect: ClassVar[str] = ""
    linear: ClassVar[bool] = True
    PARAMS: ClassVar[Mapping[str, ParamSpec]] = {}
    DEFAULTS: ClassVar[Mapping[str, float]] = {}
    summary: ClassVar[str] = ""
    #: How the diagnosis offers the effect as a missing one: ``"linear"`` (its response
    #: multiplies the model's), ``"nonlinear"`` (run in the time domain), ``"cross"`` (a
    #: two-DOF block), ``""`` (never added: e.g. a compensation block; it may still be
    #: re-fitted where a model has it).
    offer: ClassVar[str] = ""
    #: A second block of this effect is a distinct physical effect, offered as a missing one
    #: where the chain has one already (a host's second structural mode beside its first).
    repeatable: ClassVar[bool] = False
    #: Parameters that are corner frequencies (Hz): they must lie in the measured band.
    CORNERS: ClassVar[tuple[str, ...]] = ()
    #: The effect puts power between the test lines (a sample-and-hold's images): the
    #: diagnosis refutes it where the measurement shows none.
    offline_signature: ClassVar[bool] = False
    #: Effect of a simpler candidate this one extends (it must beat that one too).
    nests: ClassVar[str | None] = None
    #: Where the diagnosis writes an added block: ``"output"`` (the chain's end) or
    #: ``"input"`` (its start: a slower stage feeding the platform, e.g. a sample-and-hold,
    #: whose images the platform's dynamics then filter, as in a real system).
    chain_position: ClassVar[str] = "output"

    def __init__(self, dofs: Sequence[str] | None = None, **params: Any) -> None:
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            known = ", ".join(self.PARAMS) or "none"
            raise ConfigError(
                f"effect {self.effect!r} has no parameter {unknown[0]!r} (parameters: {known})"
            )
        values: dict[str, float] = {}
        for name, spec in self.PARAMS.items():
            if name in params:
                values[name] = spec.check(name, params[name], self.effect)
            elif name in self.DEFAULTS:
                values[name] = float(self.DEFAULTS[name])
            else:
                raise ConfigError(f"effect {self.effect!r} needs parameter {name!r} ({spec.unit})")
        self._params = values
        self.dofs: tuple[str, ...] = tuple(dofs) if dofs is not None else DOFS
        self.dof_idx: tuple[int, ...] = dof_indices(self.dofs)
        self._validate()

    # -- parameters -----------------------------------------------------------------------
    def _validate(self) -> None:
        """Cross-parameter checks; raise ConfigError."""

    @property
    def params(self) -> dict[str, float]:
        """Parameter values (SI units), a fresh dict."""
        return dict(self._params)

    def __getattr__(self, name: str) -> float:
        params = self.__dict__.get("_params")
        if params is not None and name in params:
            return params[name]
        raise AttributeError(name)

    def with_params(self, **changes: Any) -> "Block":
        """A copy with some parameters changed (validated)."""
        return type(self)(dofs=self.dofs, **{**self._params, **changes})

    def with_dofs(self, dofs: Sequence[str] | None) -> "Block":
        """A copy that applies to other DOFs."""
        return type(self)(dofs=dofs, **self._params)

    def to_dict(self) -> dict[str, Any]:
        """YAML form: ``{"effect": ..., <params>, "dofs": [...]}`` (dofs only when not all)."""
        d: dict[str, Any] = {"effect": self.effect}
        for k, v in self._params.items():
            d[k] = int(v) if self.PARAMS[k].integer else v
        if self.dofs != DOFS:
            d["dofs"] = list(self.dofs)
        return d

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v:g}" for k, v in self._params.items())
        dofs = "" if self.dofs == DOFS else f" on {'/'.join(self.dofs)}"
        return f"{self.effect}({args}){dofs}"

    def __eq__(self, other: object) -> bool:
        return (
            type(other) is type(self)
            and other._params == self._params  # type: ignore[attr-defined]
            and other.dofs == self.dofs  # type: ignore[attr-defined]
        )

    def __hash__(self) -> int:
        return hash((self.effect, tuple(sorted(self._params.items())), self.dofs))

    # -- what the diagnosis knows -----------------------------------------------------------
    @classmethod
    def diagnosis_variants(cls, ctx: DiagnosisContext) -> list[dict[str, float]]:
        """Parameters held fixed, one mapping per candidate offered: every value of each
        integer parameter (a filter's order 1 and 2)."""
        variants: list[dict[str, float]] = [{}]
        for name, spec in cls.PARAMS.items():
            if spec.integer:
                values = range(int(spec.lo), int(spec.hi) + 1)
                variants = [{**v, name: k} for v in variants for k in values]
        return variants

    @classmethod
    def diagnosis_starts(cls, ctx: DiagnosisContext) -> dict[str, tuple[float, ...]]:
        """Start values of the fitted parameters: the spec's guess, and a quarter and four
        times it on a log scale."""
        return {n: _spec_starts(s) for n, s in cls.PARAMS.items() if not s.integer}

    @classmethod
    def diagnosis_bounds(cls, ctx: DiagnosisContext) -> dict[str, tuple[float, float]]:
        """Fit bounds narrower than the parameter specs: the physically plausible region
        (by default, corner frequencies within :data:`BAND` of the measured lines).  A fit
        that ends on one of these bounds is "at its bound"."""
        lo, hi = ctx.band_hz
        return {n: (lo / BAND, hi * BAND) for n in cls.CORNERS}

    def plausible(self, ctx: DiagnosisContext) -> bool:
        """Whether the fitted block shows its own signature in the measured band (a block
        that only mimics another one there is never the verdict): by default, every corner
        frequency lies within :data:`BAND` of the measured lines."""
        lo, hi = ctx.band_hz
        return all(lo / BAND <= getattr(self, n) <= hi * BAND for n in self.CORNERS)

    def evidence(self, ctx: DiagnosisContext) -> str:
        """One sentence of evidence for this (fitted) block."""
        vals = ", ".join(f"{k} = {v:.4g}" for k, v in self.params.items())
        return f"the residual has the shape of {self.summary or self.effect} ({vals})"

    # -- behaviour ------------------------------------------------------------------------
    @property
    def delay_s(self) -> float:
        """Pure transport delay of this block (s); only delay-like blocks are non-zero."""
        return 0.0

    def frequency_response(
        self, freq_hz: np.ndarray, amplitude: float | np.ndarray | None = None,
        dof: str | None = None,
    ) -> np.ndarray:
        """Complex response at ``freq_hz`` (shape kept).

        Linear blocks ignore ``amplitude``.  Nonlinear blocks return their describing function
        for a sinusoidal input of position amplitude ``amplitude`` (m or rad); with no amplitude
        they return their small-signal response.  ``dof`` names the DOF asked about (only
        coupled multi-DOF blocks such as ``full_dynamics`` depend on it).
        """
        raise NotImplementedError

    def new_state(self, dt_s: float, pos0: np.ndarray) -> BlockState:
        """A state at rest at output position ``pos0`` (shape ``(k,)``), stepping by ``dt_s``."""
        raise NotImplementedError

    def simulate(
        self, dt_s: float, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Batch response to uniformly sampled inputs of shape ``(n, k)``; starts at rest at
        the first sample.  The default loops over :meth:`BlockState.step`."""
        st = self.new_state(dt_s, pos[0].copy())
        out = [np.empty_like(pos) for _ in range(3)]
        for i in range(pos.shape[0]):
            p, v, a = st.step(pos[i], vel[i], acc[i])
            out[0][i], out[1][i], out[2][i] = p, v, a
        return out[0], out[1], out[2]


def _spec_starts(spec: ParamSpec, guess: float | None = None) -> tuple[float, ...]:
    g = guess if guess is not None else (spec.guess if spec.guess is not None else 1.0)
    if spec.log:
        return tuple(v for v in (g / 4, g, g * 4) if spec.lo < v < spec.hi) or (g,)
    return (g,)


# --- linear blocks -------------------------------------------------------------------------


def foh_matrices(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, ...]:
    """Exact discretisation for an input that is linear over each step (first-order hold).

    For ``x' = A x + B u`` with ``u(t) = u0 + w t`` over ``[0, dt]``:
    ``x(dt) = Phi x0 + G1 u0 + G2 w``.  Returns ``(Phi, G1, G2)``.
    """
    from scipy.linalg import expm  # here: scipy.linalg is 0.1 s of a model's import

    n = a.shape[0]
    m = np.zeros((n + 2, n + 2))
    m[:n, :n] = a
    m[:n, n] = b
    m[n, n + 1] = 1.0
    e = expm(m * dt_s)
    return e[:n, :n], e[:n, n], e[:n, n + 1]


class LinearState(BlockState):
    """State of a :class:`LinearBlock`: ``x`` of shape ``(n, k)`` plus the last input."""

    def __init__(self, block: "LinearBlock", dt_s: float, pos0: np.ndarray) -> None:
        self.block = block
        self.dt_s = dt_s
        a, b, c, d = block.state_space()
        phi, g1, g2 = foh_matrices(a, b, dt_s)
        self.phi = phi
        self.b_prev = (g1 - g2 / dt_s)[:, None]  # weight of the input at the step's start
        self.b_next = (g2 / dt_s)[:, None]  # weight of the input at the step's end
        # Output rows: position, velocity, acceleration = R @ x + r_u * u (+ rate terms).
        self.rows = np.stack([c, c @ a, c @ a @ a])
        self.r_u = np.array([d, float(c @ b), float(c @ a @ b)])[:, None]
        self.d, self.cb = d, float(c @ b)
        self.feedthrough = d != 0.0 or self.cb != 0.0
        # the step as one product: [x_next; pos, vel, acc rows] = W @ [x; u; pos]
        update = np.concatenate([phi, self.b_prev, self.b_next], axis=1)
        rows = self.rows @ update
        rows[:, -1] += self.r_u[:, 0]
        self._w = np.concatenate([update, rows])
        self._n = phi.shape[0]
        k = pos0.shape[0]
        dc = block.dc_gain()
        self.u = pos0 / dc if dc != 0 else np.zeros(k)
        self.x = np.outer(block.steady_state(), self.u)

    def step(self, pos, vel, acc):
        new = self._w @ np.concatenate((self.x, self.u[None], pos[None]))
        n = self._n
        self.x, out = new[:n], new[n:]
        self.u = pos
        if self.feedthrough:
            out[1] += self.d * vel
            out[2] += self.cb * vel + self.d * acc
        return out[0], out[1], out[2]

    def output(self):
        return self.rows[0] @ self.x + self.d * self.u

    def adopt(self, other: BlockState) -> None:
        if isinstance(other, LinearState) and other.x.shape == self.x.shape:
            self.x = other.x.copy()
            self.u = other.u.copy()


class LinearBlock(Block):
    """A linear time-invariant SISO block, applied identically to each selected DOF.

    Subclasses give ``state_space()`` in physical coordinates (output, then its derivative where
    the order is two) so that a parameter change keeps the output and its rate continuous, and
    ``transfer(s)`` written directly from the effect's formula (tests compare the two).
    """

    linear = True

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """``(A (n,n), B (n,), C (n,), D)`` of the block."""
        raise NotImplementedError

    def transfer(self, s: np.ndarray) -> np.ndarray:
        """Analytic transfer function at complex ``s`` (rad/s)."""
        raise NotImplementedError

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        return self.transfer(2j * np.pi * np.asarray(freq_hz, dtype=float))

    def dc_gain(self) -> float:
        return float(np.real(self.transfer(np.array(0j))))

    def steady_state(self) -> np.ndarray:
        """State vector (n,) at rest for unit input."""
        a, b, _, _ = self.state_space()
        return -np.linalg.solve(a, b) if a.size else np.zeros(0)

    def new_state(self, dt_s, pos0):
        return LinearState(self, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        a, b, c, d = self.state_space()
        if a.size == 0:
            return d * pos, d * vel, d * acc
        phi, g1, g2 = foh_matrices(a, b, dt_s)
        # x_{k+1} = phi x_k + (g1 - g2/h) u_k + (g2/h) u_{k+1}.  With x~ = x - (g2/h) u the
        # system is in standard form; it is run on u - u[0] from rest and the DC part added back.
        g2h = g2 / dt_s
        bt = (phi @ g2h + g1 - g2h)[:, None]
        du = pos - pos[0]
        rows = ((c, d), (c @ a, float(c @ b)), (c @ a @ a, float(c @ a @ b)))
        out = []
        for row, direct in rows:
            num, den = ss2tf(phi, bt, row, float(row @ g2h + direct))
            out.append(lfilter(num, den, du))
        y, v, acc_out = out
        y = y + self.dc_gain() * pos[0]
        v = v + d * vel
        acc_out = acc_out + float(c @ b) * vel + d * acc
        return y, v, acc_out


class DelayLike(Block):
    """A block whose only behaviour is a pure delay; the chain pulls all delays to its input."""

    linear = True

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        return np.exp(-2j * np.pi * np.asarray(freq_hz, dtype=float) * self.delay_s)
