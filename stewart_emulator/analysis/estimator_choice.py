"""Which estimator a recording's input supports, on evidence, and why.

The line estimator (:mod:`stewart_emulator.analysis.describing`) is exact for a periodic
input whose power sits on the lines of its period, and its noise comes from the spread of
the line values from one period to the next.  Both conditions are checked on the input
alone before it is used (:func:`choose_estimator`):

1. **A period and at least two whole steady periods** (:data:`MIN_PERIODS`).  With one
   period there is no period-to-period spread: the noise can only be guessed from the
   non-excited harmonics, which a chirp or a sweep also excites.
2. **The input's power on the lines** (:data:`MIN_LINE_POWER`).  Over the whole steady
   window (``n`` periods, one FFT: bins ``n k`` are the period's harmonics, every other bin
   is power that does not repeat), weighted to the acceleration domain (where the test
   signals are flat) and up to 1.5 times the highest line, at least this fraction of the
   input's power must lie on the lines the estimator uses.  A multisine puts 0.9999 or more
   there; a chirp played three times, whose "period" the search finds with one steady
   period and 50 of its 260 harmonics as lines, puts 0.13.  Power between the lines drives
   the output at frequencies the line estimate treats as noise.

Anything else -- a sweep, a chirp (linear or exponential), a step, band-limited noise, an
ordinary run -- goes to the estimator for any input (:mod:`stewart_emulator.analysis.
spectral`, ``fir``).  An estimator asked for by name is used as asked; the evidence is still
stated.  :class:`EstimatorChoice` carries the choice, the reason in words and the figures
behind it; ``analyse``, ``compare``, ``diagnose`` and ``compensate`` print it and put it in
their JSON (``estimator_choice``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stewart_emulator.analysis.domains import domain_order
from stewart_emulator.analysis.excitation import Excitation, _as_pair, find_excitation
from stewart_emulator.errors import AnalysisError

#: Whole steady periods a periodic (line) estimate needs.
MIN_PERIODS = 2
#: Least fraction of the input's power (acceleration-weighted) on the lines.
MIN_LINE_POWER = 0.9
#: The power fraction is taken up to this multiple of the highest line.
LINE_POWER_BAND = 1.5
#: Estimator names the commands accept.
REQUESTS = ("auto", "lines", "fir")


@dataclass(frozen=True)
class EstimatorChoice:
    """The estimator used for a recording and why.

    Attributes
    ----------
    estimator : ``"lines"`` or ``"fir"``.
    requested : ``"auto"``, ``"lines"`` or ``"fir"`` (what the user asked for).
    reason : the evidence in words (one sentence, no newline).
    excitation : the periodic excitation found (None when there is none or fir was asked).
    period_s : period of that excitation (s), or None.
    n_periods : whole steady periods found, or None.
    n_lines : lines found, or None.
    line_power_fraction : fraction of the input's acceleration-weighted power on the lines
        over the steady window, or None.
    """

    estimator: str
    requested: str
    reason: str
    excitation: Excitation | None = None
    period_s: float | None = None
    n_periods: int | None = None
    n_lines: int | None = None
    line_power_fraction: float | None = None

    def text(self) -> str:
        """``estimator fir (auto): <reason>``."""
        return f"estimator {self.estimator} ({self.requested}): {self.reason}"

    def to_json(self) -> dict:
        """``{"estimator", "requested", "reason", "period_s", "n_periods", "n_lines",
        "line_power_fraction", "rule": {"min_periods", "min_line_power"}}``."""
        frac = self.line_power_fraction
        return {"estimator": self.estimator, "requested": self.requested,
                "reason": self.reason, "period_s": self.period_s,
                "n_periods": self.n_periods, "n_lines": self.n_lines,
                "line_power_fraction": None if frac is None else round(frac, 6),
                "rule": {"min_periods": MIN_PERIODS, "min_line_power": MIN_LINE_POWER}}


def line_power_fraction(t_s: np.ndarray, x: np.ndarray, exc: Excitation,
                        input_domain: str = "position") -> float:
    """Fraction of the input's power on the lines of ``exc`` over its steady window.

    The window's ``n`` whole periods are resampled uniformly (a whole number of samples per
    period), the line joining its two ends is taken out (a drift; a periodic signal's ends
    agree, so it only removes the mean), and one FFT over the window gives bins ``1 / (n T)``
    apart, the lines at bins ``n k``.  The power is weighted to the acceleration domain and
    summed from the first bin to :data:`LINE_POWER_BAND` times the highest line.
    """
    t, x = _as_pair((t_s, x), "input")
    period, n = exc.period_s, exc.n_periods
    dt = float(np.median(np.diff(t)))
    m = max(int(round(period / dt)), 4)
    grid = exc.t0_s + period * (np.arange(n * m + 1) / m)
    xs = np.interp(grid, t, x)
    ramp = xs[0] + (xs[-1] - xs[0]) * np.arange(n * m + 1) / (n * m)
    xs = (xs - ramp)[:-1]
    spec = np.abs(np.fft.rfft(xs)) ** 2
    bins = np.arange(spec.shape[0])
    spec = spec * (bins / (n * period)) ** (2 * (2 - domain_order(input_domain)))
    top = int(min(spec.shape[0] - 1, math.floor(LINE_POWER_BAND * n * int(exc.harmonic.max()))))
    total = float(np.sum(spec[1:top + 1]))
    lines = n * np.asarray(exc.harmonic, dtype=int)
    on = float(np.sum(spec[lines[lines <= top]]))
    return on / total if total > 0 else 0.0


def choose_estimator(t_s: np.ndarray, x: np.ndarray, input_domain: str = "position", *,
                     requested: str = "auto", period_s: float | None = None,
                     skip_periods: int = 0, max_freq_hz: float | None = None
                     ) -> EstimatorChoice:
    """The estimator the input ``(t_s, x)`` supports (module docstring), or the one asked.

    Parameters
    ----------
    t_s, x : the driven DOF of the input (s, and m or rad in ``input_domain``).
    requested : ``"auto"`` (on evidence), ``"lines"`` or ``"fir"``.
    period_s, skip_periods, max_freq_hz : passed to :func:`find_excitation`.

    Raises
    ------
    AnalysisError
        ``requested`` is unknown, or ``"lines"`` was asked and the input has no periodic
        excitation.
    """
    if requested not in REQUESTS:
        raise AnalysisError(f"estimator must be one of {', '.join(REQUESTS)}, got "
                            f"{requested!r}")
    if requested == "fir":
        return EstimatorChoice("fir", "fir", "asked for (--estimator fir)")
    try:
        exc = find_excitation(t_s, x, input_domain, period_s=period_s,
                              skip_periods=skip_periods, max_freq_hz=max_freq_hz)
    except AnalysisError as err:
        if requested == "lines":
            raise
        return EstimatorChoice("fir", "auto", f"the input is not a periodic test signal "
                               f"({_sentence(err)}): a sweep, chirp, step or ordinary run")
    frac = line_power_fraction(t_s, x, exc, input_domain)
    figures = dict(excitation=exc, period_s=float(exc.period_s), n_periods=int(exc.n_periods),
                   n_lines=int(exc.harmonic.size), line_power_fraction=frac)
    found = (f"{_periods(exc.n_periods)} of {exc.period_s:.4g} s, {100 * frac:.1f} % of the "
             f"input's power on its {exc.harmonic.size} lines")
    if requested == "lines":
        return EstimatorChoice("lines", "lines", f"asked for (--estimator lines); {found}",
                               **figures)
    if exc.n_periods < MIN_PERIODS:
        return EstimatorChoice("fir", "auto", f"{found}: a periodic estimate needs at least "
                               f"{MIN_PERIODS} whole periods (its noise is the spread from "
                               "period to period)", **figures)
    if frac < MIN_LINE_POWER:
        return EstimatorChoice("fir", "auto", f"{found}: a periodic estimate needs at least "
                               f"{100 * MIN_LINE_POWER:.0f} % there (a sweep or chirp spreads "
                               "its power between the lines)", **figures)
    return EstimatorChoice("lines", "auto", f"periodic: {found}", **figures)


def _periods(n: int) -> str:
    return f"{n} whole period{'' if n == 1 else 's'}"


def _sentence(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text[:-1] if text.endswith(".") else text


__all__ = ["EstimatorChoice", "choose_estimator", "line_power_fraction", "MIN_PERIODS",
           "MIN_LINE_POWER", "REQUESTS"]
