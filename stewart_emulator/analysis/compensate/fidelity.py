"""A cabin measured against a target: the delay with fb known, gain and phase per line, the
error; the Bode and Nichols plots of runs and target."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.compare import FLOOR, make_run, measure
from stewart_emulator.analysis.fits import DelayFit, fit_delay_given_fb
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.model import Model
from stewart_emulator.core.series import TimeSeries


@dataclass(frozen=True)
class LineFidelity:
    """Cabin over target at one line: gain (dB) and phase (deg) differences."""

    freq_hz: float
    gain_db: float
    phase_deg: float


def _line_fidelity(f: np.ndarray, h: np.ndarray, t: np.ndarray) -> tuple[LineFidelity, ...]:
    ratio = h / t
    ph = np.degrees(np.angle(ratio))
    return tuple(LineFidelity(float(fk), float(20 * np.log10(abs(rk))), float(pk))
                 for fk, rk, pk in zip(f, ratio, ph))


def target_error(h: np.ndarray, sigma: np.ndarray, t: np.ndarray) -> float:
    """Weighted relative RMS misfit of line values ``h`` (standard errors ``sigma``) against
    the target's ``t`` (module docstring)."""
    r = (h - t) / np.abs(t)
    s = sigma / np.maximum(np.abs(h), 1e-300)
    w = 1.0 / (s * s + FLOOR * FLOOR)
    return float(np.sqrt(np.sum(w * np.abs(r) ** 2) / np.sum(w)))


def _df_sigma(df: DescribingFunction) -> np.ndarray:
    """Standard error of each line's complex response (gain units)."""
    if df.gain_se is not None and df.phase_se_deg is not None:
        return np.hypot(df.gain_se, np.radians(df.phase_se_deg) * df.gain)
    return (df.gain_ci95[:, 1] - df.gain_ci95[:, 0]) / (2 * 1.96)


# --- measured fidelity -----------------------------------------------------------------------


def describing_function_scaled(df: DescribingFunction, factor: np.ndarray | None,
                               replace_response=None) -> DescribingFunction:
    """``df`` times ``factor`` per line (intervals scaled and shifted with it), or with its
    lines replaced by ``(freq_hz, response, sigma)`` (intervals from ``sigma``)."""
    if replace_response is not None:
        f, h, sig = replace_response
        g = np.abs(h)
        ph = np.degrees(np.unwrap(np.angle(h)))
        dph = np.degrees(np.arctan2(np.minimum(1.96 * sig, g), g))
        return dataclasses.replace(
            df, freq_hz=np.asarray(f), response=h, per_period=h[None, :],
            gain_ci95=np.stack([np.maximum(g - 1.96 * sig, 0), g + 1.96 * sig], axis=1),
            phase_ci95_deg=np.stack([ph - dph, ph + dph], axis=1),
            coherence=np.ones(g.shape), input_amplitude=np.ones(g.shape),
            gain_se=sig, phase_se_deg=np.degrees(sig / np.maximum(g, 1e-300)),
            response_se_floor=None)
    a = np.abs(factor)
    dphi = np.degrees(np.unwrap(np.angle(factor)))
    return dataclasses.replace(
        df, response=df.response * factor, per_period=df.per_period * factor[None, :],
        gain_ci95=df.gain_ci95 * a[:, None], phase_ci95_deg=df.phase_ci95_deg + dphi[:, None],
        gain_se=None if df.gain_se is None else df.gain_se * a,
        response_se_floor=None if df.response_se_floor is None else df.response_se_floor * a)


def cabin_df(setpoint: TimeSeries, imu: TimeSeries, dof: str, sensor: Model,
             period_s: float | None = None) -> DescribingFunction:
    """The cabin's describing function over the setpoint, the sensor's model divided out.

    With three whole periods or more, the first is left out: it holds the cabin's response
    to the fade-in for as long as the host and the emulator remember it (their delays, their
    modes), which the describing function's own transient test misses under an IMU's noise
    -- in the acceleration domain the lowest line is the weakest.  Offline on the compensate
    pipeline test's scenario (heave, MPI IMU noise, 40 seeds) the 0.1 Hz line read +1.6 dB
    high whenever that period was kept (half the seeds), and its 95 % interval held the
    target 58 % of the time; left out, the line is unbiased (docs/compensation.md).
    """
    run = make_run(setpoint, imu, dof, label="cabin", period_s=period_s)
    if run.exc is not None and run.exc.n_periods >= 3:
        run = dataclasses.replace(run, exc=dataclasses.replace(
            run.exc, t0_s=run.exc.t0_s + run.exc.period_s, n_periods=run.exc.n_periods - 1))
    meas = measure([run], dof)
    df = meas.dfs[0]
    return describing_function_scaled(df, 1.0 / sensor.frequency_response(df.freq_hz, dof))



# --- the headline figure: one definition for the terminal, the JSON and the report -----------

#: A line's gain error is judged only when its 95 % gain interval is within +- this (dB).
RESOLVED_DB = 0.5
#: The highest line of the shipped multisines (Hz): the headline counts the lines up to it.
TOP_LINE_HZ = 7.1
#: A line is k / T of the period found in its own stream, 7.100012 Hz for the 7.1 Hz line of
#: a 500 Hz recording: ``up_to_hz`` holds the lines within this relative tolerance of it.
LINE_RTOL = 1e-3


def why_noisy_low_line(dof: str) -> str:
    """Why the low lines of a DOF measured by an IMU are the noisy ones."""
    if dof in ("surge", "sway", "heave"):
        return ("the accelerometer reads (2 pi f)^2 of the motion there, so its noise weighs "
                "1/(2 pi f)^2 on the line")
    return "the gyro reads 2 pi f of the motion there, so its noise weighs 1/(2 pi f) on the line"


@dataclass(frozen=True)
class LeftOutLine:
    """A line the headline leaves out: its gain over target (dB), the half-width of its 95 %
    gain interval (dB), and why, in words."""

    freq_hz: float
    gain_db: float
    ci_db: float
    why: str

    def text(self) -> str:
        return (f"{self.freq_hz:.3g} Hz line left out: it reads {self.gain_db:+.2f} dB "
                f"+-{self.ci_db:.2f} dB (95 %), {self.why}")


@dataclass(frozen=True)
class LargestGainError:
    """The largest ``|gain over target|`` (dB) over the lines up to ``up_to_hz`` known to
    ``+-known_to_db`` (None when no line is); the lines left out, each with why.

    :meth:`text` is the sentence the terminal, the JSON and the HTML report all print."""

    gain_db: float | None
    at_hz: float | None
    up_to_hz: float
    known_to_db: float
    left_out: tuple[LeftOutLine, ...]
    above_hz: tuple[float, ...] = ()

    def text(self) -> str:
        head = f"largest gain error up to {self.up_to_hz:g} Hz"
        if self.gain_db is None:
            head += f": none judged, no line known to +-{self.known_to_db:g} dB"
        else:
            head += (f" {self.gain_db:.2f} dB at {self.at_hz:.3g} Hz, over the lines known to "
                     f"+-{self.known_to_db:g} dB")
        parts = [head] + [x.text() for x in self.left_out]
        if self.above_hz:
            parts.append(f"{', '.join(f'{f:.3g}' for f in self.above_hz)} Hz not counted "
                         f"(above {self.up_to_hz:g} Hz)")
        return "; ".join(parts)

    def to_json(self) -> dict:
        return {"gain_db": self.gain_db, "at_hz": self.at_hz, "up_to_hz": self.up_to_hz,
                "known_to_db": self.known_to_db,
                "left_out": [{"freq_hz": x.freq_hz, "gain_db_vs_target": x.gain_db,
                              "gain_ci95_halfwidth_db": x.ci_db, "why": x.why}
                             for x in self.left_out],
                "above_hz": list(self.above_hz), "text": self.text()}


def largest_gain_error(lines: Sequence[LineFidelity], gain_ci_db: Sequence[float], dof: str,
                       up_to_hz: float = TOP_LINE_HZ,
                       known_to_db: float = RESOLVED_DB) -> LargestGainError:
    """The headline gain error of a cabin against its target: the largest ``|gain over
    target|`` (dB) over the lines up to ``up_to_hz`` whose 95 % gain interval half-width
    ``gain_ci_db`` (dB) is at most ``known_to_db``.

    A line too noisy to judge is left out and said: what it reads, its interval, and -- when it
    lies below every judged line -- what the IMU reads there (:func:`why_noisy_low_line`).
    The one definition of the figure: the demo's and ``compensate``'s terminal lines, their
    JSON and :func:`write_fidelity_report` all call it.
    """
    within = [x.freq_hz <= up_to_hz * (1 + LINE_RTOL) for x in lines]
    band = [(x, float(c)) for x, c, w in zip(lines, gain_ci_db, within) if w]
    judged = [x for x, c in band if c <= known_to_db]
    lowest = min((x.freq_hz for x in judged), default=-math.inf)
    wide = f"wider than +-{known_to_db:g} dB"
    left = tuple(LeftOutLine(x.freq_hz, x.gain_db, c, wide + ("; " + why_noisy_low_line(dof)
                                                              if x.freq_hz < lowest else ""))
                 for x, c in band if c > known_to_db)
    above = tuple(x.freq_hz for x, w in zip(lines, within) if not w)
    if not judged:
        return LargestGainError(None, None, up_to_hz, known_to_db, left, above)
    worst = max(judged, key=lambda x: abs(x.gain_db))
    return LargestGainError(abs(worst.gain_db), worst.freq_hz, up_to_hz, known_to_db, left,
                            above)


def line_errors(df: DescribingFunction, target: Model
                ) -> tuple[tuple[LineFidelity, ...], np.ndarray]:
    """Gain and phase over ``target`` per line of ``df``, and each line's 95 % gain interval
    upper half-width (dB): the input of :func:`largest_gain_error`."""
    t = target.frequency_response(df.freq_hz, df.dof)
    g = np.maximum(df.gain, 1e-300)
    ci_db = 20 * np.log10(np.maximum(df.gain_ci95[:, 1], 1e-300) / g)
    return _line_fidelity(df.freq_hz, df.response, t), ci_db


def largest_gain_error_of(df: DescribingFunction, target: Model) -> LargestGainError:
    """:func:`largest_gain_error` of a cabin's describing function against ``target``."""
    return largest_gain_error(*line_errors(df, target), df.dof)


@dataclass(frozen=True)
class Fidelity:
    """A measured cabin against the target in one DOF.

    Attributes
    ----------
    label : name of the run.
    df : cabin over setpoint, sensor out.
    delay : the paper's delay fit with the target's fb held (Table 5 procedure).
    lines : gain (dB) and phase (deg) of cabin over target per line.
    gain_ci_db : half-width of each line's 95 % gain interval (dB).
    error : error against the target (module docstring).
    """

    label: str
    df: DescribingFunction
    delay: DelayFit
    lines: tuple[LineFidelity, ...]
    gain_ci_db: np.ndarray
    error: float

    def delay_text(self) -> str:
        """The delay with fb known and its 95 % interval, as the terminal and report say it."""
        d = self.delay
        return (f"delay (fb {d.fb_hz:g} Hz known) {1e3 * d.tau_s:.1f} ms "
                f"[{1e3 * d.ci95[0]:.1f}, {1e3 * d.ci95[1]:.1f}]")

    def largest_gain_error(self, up_to_hz: float = TOP_LINE_HZ,
                           known_to_db: float = RESOLVED_DB) -> LargestGainError:
        """The headline gain error (:func:`largest_gain_error`) of this run."""
        return largest_gain_error(self.lines, self.gain_ci_db, self.df.dof, up_to_hz,
                                  known_to_db)

    def max_gain_error_db(self, max_freq_hz: float = math.inf,
                          max_ci_db: float = math.inf) -> float:
        """Largest ``|gain over target|`` (dB) over the lines up to ``max_freq_hz`` whose 95 %
        gain interval half-width is at most ``max_ci_db`` (0 when none qualifies); the
        headline figure is :meth:`largest_gain_error`."""
        g = self.largest_gain_error(max_freq_hz, max_ci_db).gain_db
        return 0.0 if g is None else g

    def unresolved_hz(self, max_ci_db: float) -> list[float]:
        """Lines whose 95 % gain interval is wider than ``+-max_ci_db`` (too noisy to judge)."""
        return [x.freq_hz for x, c in zip(self.lines, self.gain_ci_db) if c > max_ci_db]

    def to_json(self) -> dict:
        """``max_gain_error_db`` is the headline figure, ``largest_gain_error`` says over which
        lines and which it left out (the terminal's and the report's words)."""
        head = self.largest_gain_error()
        return {"label": self.label, "delay_given_fb": {
            "fb_hz": self.delay.fb_hz, "tau_s": self.delay.tau_s,
            "ci95": list(self.delay.ci95)}, "error_vs_target": self.error,
            "max_gain_error_db": head.gain_db, "largest_gain_error": head.to_json(),
            "lines": [{"freq_hz": x.freq_hz, "gain_db_vs_target": x.gain_db,
                       "phase_deg_vs_target": x.phase_deg, "gain_ci95_halfwidth_db": float(c)}
                      for x, c in zip(self.lines, self.gain_ci_db)]}


def target_fb_hz(target: Model, dof: str) -> float:
    """The target's platform-filter break frequency in ``dof`` (inf: none)."""
    i = target.find("platform_filter", dof)
    return math.inf if i is None else float(target.blocks[i].fb_hz)


def fidelity(setpoint: TimeSeries, imu: TimeSeries, dof: str, target: Model, sensor: Model,
             label: str = "cabin", period_s: float | None = None) -> Fidelity:
    """How far the cabin (IMU over setpoint, sensor out) is from ``target`` in ``dof``."""
    df = cabin_df(setpoint, imu, dof, sensor, period_s)
    t = target.frequency_response(df.freq_hz, dof)
    delay = fit_delay_given_fb(df, target_fb_hz(target, dof))
    lines, ci_db = line_errors(df, target)
    return Fidelity(label, df, delay, lines, ci_db, target_error(df.response, _df_sigma(df), t))


# --- pictures --------------------------------------------------------------------------------


def plot_fidelity_bode(dfs: Sequence[DescribingFunction], labels: Sequence[str],
                       target: Model, title: str = ""):
    """One Bode plot of several cabins (sensor out) and the target."""
    from stewart_emulator.analysis.report import Overlay, dense_freq, plot_bode

    f = dense_freq(np.concatenate([d.freq_hz for d in dfs]))
    ov = [Overlay(f"target {target.name}", f, target.frequency_response(f, dfs[0].dof))]
    return plot_bode(dfs, ov, title=title or f"{dfs[0].dof}: cabin against the target",
                     labels=list(labels))


def plot_fidelity_nichols(dfs: Sequence[DescribingFunction], labels: Sequence[str],
                          target: Model, title: str = ""):
    """One Nichols plot (motion-fidelity criterion regions) of several cabins and the target."""
    from stewart_emulator.analysis.criterion import load_criterion
    from stewart_emulator.analysis.describing import describing_function_from_response
    from stewart_emulator.analysis.report import plot_nichols

    crit = load_criterion(None)
    f = dfs[0].freq_hz
    tdf = describing_function_from_response(dfs[0].dof, f, target.frequency_response(
        f, dfs[0].dof))
    res = [crit.check(d) for d in dfs] + [crit.check(tdf)]
    ax = plot_nichols(res, title=title or f"{dfs[0].dof}: cabin against the target",
                      labels=list(labels) + [f"target {target.name}"])
    return ax.figure


def fidelity_headlines(dfs: Sequence[DescribingFunction], labels: Sequence[str],
                       target: Model) -> list[str]:
    """``"<label>: <largest gain error sentence>"`` per run: the report's head, in the words
    the terminal prints (:meth:`LargestGainError.text`)."""
    return [f"{lab}: {largest_gain_error_of(d, target).text()}" for d, lab in zip(dfs, labels)]


def write_fidelity_report(out_dir: str | Path, dof: str, dfs: Sequence[DescribingFunction],
                          labels: Sequence[str], target: Model, tables: Sequence[str] = (),
                          notes: Sequence[str] = ()) -> Path:
    """``index.html`` headed by each run's largest gain error (:func:`fidelity_headlines`),
    with one Bode and one Nichols plot of the runs and the target."""
    from stewart_emulator.analysis.report import write_html

    figs = {f"bode_{dof}": plot_fidelity_bode(dfs, labels, target),
            f"nichols_{dof}": plot_fidelity_nichols(dfs, labels, target)}
    return write_html(out_dir, f"{dof}: cabin against target {target.name}", figs, tables,
                      notes, lead=fidelity_headlines(dfs, labels, target))
