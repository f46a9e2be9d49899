"""Chirps of constant acceleration amplitude, for the independent simulator (numpy only).

A chirp sweeps its instantaneous frequency ``f(t)`` from ``f0_hz`` to ``f1_hz`` in ``sweep_s``
seconds, linearly (``f = f0 + (f1 - f0) t / T``, phase ``2 pi (f0 t + (f1 - f0) t^2 / 2T)``) or
exponentially (``f = f0 e^(t / L)``, ``L = T / ln(f1 / f0)``, phase ``2 pi f0 L (e^(t/L) - 1)``).
Its position is ``p = W(t) g(t) sin(phi(t))`` with ``g = -A / omega(t)^2``, so that the
acceleration amplitude is ``A`` (to the chirp rate's small correction), and ``W`` a quintic
smoothstep fade in and out over ``fade_s`` (C2 at both ends: the position starts and ends at
rest).  ``repeats`` plays the same chirp back to back (a rig averaging several sweeps):
periodic with period ``sweep_s``, with a fade at each start and end.

Calling a :class:`Chirp` gives position, velocity and acceleration from the closed form, as
``simulator.Multisine`` does, so :func:`simulator.simulate` runs it through a chain and
writes a bag.  Like the rest of ``test/physics_cases`` it never imports ``stewart_emulator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Chirp:
    """A faded chirp of acceleration amplitude ``acc_m_s2`` (or rad/s^2), ``repeats`` times."""

    f0_hz: float
    f1_hz: float
    sweep_s: float
    acc_m_s2: float
    kind: str = "linear"
    fade_s: float = 1.0
    repeats: int = 1

    def __post_init__(self):
        if self.kind not in ("linear", "exponential"):
            raise ValueError(f"kind must be linear or exponential, got {self.kind!r}")

    @property
    def duration_s(self) -> float:
        return self.sweep_s * self.repeats

    def omega(self, t):
        """Instantaneous angular frequency and its first two derivatives (rad/s, ...)."""
        T = self.sweep_s
        if self.kind == "linear":
            k = 2 * np.pi * (self.f1_hz - self.f0_hz) / T
            w = 2 * np.pi * self.f0_hz + k * t
            return w, np.full_like(t, k), np.zeros_like(t)
        L = T / np.log(self.f1_hz / self.f0_hz)
        w = 2 * np.pi * self.f0_hz * np.exp(t / L)
        return w, w / L, w / L ** 2

    def phase(self, t):
        T = self.sweep_s
        if self.kind == "linear":
            return 2 * np.pi * (self.f0_hz * t + 0.5 * (self.f1_hz - self.f0_hz) * t * t / T)
        L = T / np.log(self.f1_hz / self.f0_hz)
        return 2 * np.pi * self.f0_hz * L * (np.exp(t / L) - 1.0)

    def _window(self, t):
        """Quintic smoothstep rising over the first ``fade_s``, falling over the last."""
        F, T = self.fade_s, self.sweep_s
        rising = t < 0.5 * T
        u = np.clip(np.where(rising, t, T - t) / F, 0.0, 1.0)
        sgn = np.where(rising, 1.0, -1.0)
        inside = (u > 0) & (u < 1)
        w = u ** 3 * (10 - 15 * u + 6 * u * u)
        w1 = np.where(inside, 30 * u * u * (1 - u) ** 2 / F, 0.0) * sgn
        w2 = np.where(inside, 60 * u * (1 - u) * (1 - 2 * u) / F ** 2, 0.0)
        return w, w1, w2

    def one(self, t):
        """Position, velocity, acceleration of one chirp at ``t`` in ``[0, sweep_s]``."""
        A = self.acc_m_s2
        w, w1, w2 = self.omega(t)
        g = -A / w ** 2
        g1 = 2 * A * w1 / w ** 3
        g2 = 2 * A * (w2 * w - 3 * w1 * w1) / w ** 4
        s, c = np.sin(self.phase(t)), np.cos(self.phase(t))
        W, W1, W2 = self._window(t)
        p = W * g * s
        p1 = W1 * g * s + W * g1 * s + W * g * w * c
        p2 = (W2 * g * s + 2 * W1 * (g1 * s + g * w * c)
              + W * (g2 * s + 2 * g1 * w * c + g * w1 * c - g * w * w * s))
        return p, p1, p2

    def __call__(self, t):
        """Position, velocity, acceleration at ``t`` (0 before 0 and after the last chirp)."""
        t = np.asarray(t, dtype=float)
        inside = (t > 0) & (t < self.duration_s)
        local = np.mod(np.clip(t, 0.0, self.duration_s), self.sweep_s)
        p, p1, p2 = self.one(local)
        return (np.where(inside, p, 0.0), np.where(inside, p1, 0.0),
                np.where(inside, p2, 0.0))
