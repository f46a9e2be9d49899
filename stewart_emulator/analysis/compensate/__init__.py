"""Compensate the host motion system so that the cabin moves like a target platform.

The emulator runs model ``E``; the host motion system (e.g. the SRS) turns the emulated pose
into cabin motion through its own chain ``H``; an IMU with its own dynamics ``S`` measures it.
From one recording alone (``/stewart/platform/pose`` = what the emulator commanded, the IMU
= what the cabin did) this module

1. **identifies the host** ``H`` per DOF: the measured line values of IMU over pose (the
   reduction of :mod:`stewart_emulator.analysis.compare`) divided by the named sensor's model
   ``S`` (never part of ``H``, never compensated), fitted by weighted least squares with a
   gain, a pure delay and up to two second-order modes, each kept only when an F test says it
   is needed; 95 % intervals from the Jacobian (:func:`identify_host`);
2. **designs the emulator model** so that ``H E`` is close to the target ``T``
   (:func:`design_compensation`): ``E`` = the target's blocks, a :class:`~stewart_emulator.
   core.effects.notch.Notch` per host mode (zeros on the mode, damped poles above it, gain at
   most ``gain_limit_db``), a gain when the host's is significant, and the target's delay less
   the host's and less the notch's lag -- never below zero; what cannot be removed is the
   *residual delay*, reported with the phase error it leaves at each line;
3. **checks the envelope**: the compensated model simulated on the recorded setpoint must stay
   inside Table 1 (:data:`~stewart_emulator.core.safety.MPI_AXIS_LIMITS`), else
   :class:`CompensationError`;
4. **predicts** the cabin against the target before (measured: IMU over setpoint, sensor out)
   and after (measured host lines times the new ``E``).

:func:`fidelity` measures a cabin against a target (delay with fb known, gain and phase per
line, the error); :func:`plot_fidelity_bode` and :func:`plot_fidelity_nichols` draw runs and
the target together.  See ``docs/compensation.md``.

The error against the target is the weighted relative RMS line misfit of
:mod:`~stewart_emulator.analysis.compare` with the target in the model's place:
``r_k = (M_k - T_k) / |T_k|``, weights ``1 / (s_k^2 + FLOOR^2)``, ``s_k`` the line's relative
standard error.

One concern per module: ``host`` (identification), ``design`` (the compensating model),
``envelope`` (the Table 1 check), ``fidelity`` (a cabin against a target); this package
ties them together (:func:`compensate`) and every name stays importable from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.compensate.design import (
    compensated_model, Compensation, design_compensation, MIN_NOTCH_DAMPING)
from stewart_emulator.analysis.compensate.envelope import check_envelope, EnvelopeCheck
from stewart_emulator.analysis.compensate.fidelity import (
    LineFidelity, cabin_df, describing_function_scaled, Fidelity, fidelity,
    fidelity_headlines, LargestGainError, largest_gain_error, largest_gain_error_of,
    LeftOutLine, line_errors, plot_fidelity_bode, plot_fidelity_nichols, RESOLVED_DB,
    target_error, target_fb_hz, TOP_LINE_HZ, why_noisy_low_line, write_fidelity_report,
    _df_sigma, _line_fidelity)
from stewart_emulator.analysis.compensate.host import (
    CompensationError, DAMPING_BOUNDS, excited_dofs, F_TEST_ALPHA, FREQ_BOUNDS_HZ,
    GAIN_LIMIT_DB, HostFit, identify_host, MAX_MODE_DAMPING, MIN_EXCITATION, Mode, sensor_model)
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.model import Model
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import AnalysisError, ConfigError


@dataclass(frozen=True)
class DofResult:
    """``compensate`` for one DOF: the host, the design, before/after against the target."""

    host: HostFit
    comp: Compensation
    before: tuple[LineFidelity, ...]
    after: tuple[LineFidelity, ...]
    error_before: float
    error_after: float
    before_df: DescribingFunction | None = field(default=None, repr=False)
    after_df: DescribingFunction | None = field(default=None, repr=False)

    def to_json(self) -> dict:
        se = self.host.gain_se_db(np.array([b.freq_hz for b in self.before]))
        lines = [{"freq_hz": b.freq_hz, "before_gain_db": b.gain_db,
                  "before_phase_deg": b.phase_deg, "after_gain_db": a.gain_db,
                  "after_phase_deg": a.phase_deg,
                  "after_gain_se_db": float(s),
                  "residual_delay_phase_deg": -360.0 * b.freq_hz * self.comp.residual_delay_s}
                 for b, a, s in zip(self.before, self.after, se)]
        return {"host": self.host.to_json(), "budget": self.comp.budget_json(),
                "compensated": self.comp.compensated_json(),
                "not_compensated": list(self.comp.skipped),
                "lines_vs_target": lines,
                "error_vs_target": {"before": self.error_before,
                                    "after_predicted": self.error_after,
                                    "ratio": self.error_before / max(self.error_after, 1e-12)}}



#: The two runs of a compensate report, as its legend, summary and head name them.
BEFORE_AFTER = ("before (measured, sensor out)", "after (predicted)")


@dataclass(frozen=True)
class CompensateResult:
    """Everything ``compensate`` found and wrote (the ``--json`` document)."""

    target: Model
    sensor_name: str
    sensor: Model
    dofs: dict
    model: Model
    envelope: EnvelopeCheck
    #: DOFs the recording moved but could not identify the host in (an ordinary run's quiet
    #: DOF): DOF -> why; left as the target, not compensated.  Only when no DOF was named.
    left_out: dict = field(default_factory=dict)

    def largest_gain_errors(self, dof: str) -> tuple[LargestGainError, LargestGainError]:
        """Before (measured) and after (predicted) in ``dof``: the summary's, the JSON's and
        the report's headline (:func:`largest_gain_error_of` of the report's two runs)."""
        r = self.dofs[dof]
        return (largest_gain_error_of(r.before_df, self.target),
                largest_gain_error_of(r.after_df, self.target))

    def to_json(self) -> dict:
        dofs = {d: r.to_json() for d, r in self.dofs.items()}
        for d, doc in dofs.items():
            b, a = self.largest_gain_errors(d)
            doc["largest_gain_error"] = {"before": b.to_json(), "after_predicted": a.to_json()}
        return {
            "target": self.target.to_dict(),
            "sensor": {"name": self.sensor_name, "model": self.sensor.to_dict(),
                       "taken_out": [repr(b) for b in self.sensor.blocks],
                       "compensated": False},
            "dofs": dofs,
            "envelope": self.envelope.to_json(),
            "model": self.model.to_dict(),
            "left_out": dict(self.left_out),
            "metric": "weighted relative RMS line misfit against the target (docs/"
                      "compensation.md)"}

    def summary(self) -> str:
        out = [f"sensor {self.sensor_name} ({self.sensor.describe()}): taken out, not "
               "compensated"]
        for d, r in self.dofs.items():
            c = r.comp
            out.append(f"{d}: host {r.host.describe()}")
            out.append(f"  budget: target {1e3 * c.target_delay_s:.1f} ms = host "
                       f"{1e3 * c.host_delay_s:.1f} + compensator "
                       f"{1e3 * (c.host_mode_lag_s + c.compensator_lag_s):.1f} + emulator "
                       f"{1e3 * c.emulator_delay_s:.1f} ms; residual "
                       f"{1e3 * c.residual_delay_s:.1f} ms")
            for n in c.notches:
                out.append(f"  notch {n.freq_hz:.2f} Hz/{n.damping:.3f} -> poles "
                           f"{n.pole_freq_hz:.2f} Hz/{n.pole_damping:.3f}, peak gain "
                           f"{20 * math.log10(n.peak_gain()):+.1f} dB")
            for s in c.skipped:
                out.append(f"  not compensated: {s}")
            out.append(f"  vs target: error {r.error_before:.3g} -> {r.error_after:.3g} "
                       "(predicted)")
            for lab, g in zip(BEFORE_AFTER, self.largest_gain_errors(d)):
                out.append(f"  {lab}: {g.text()}")
        for d, why in self.left_out.items():
            out.append(f"{d}: left out (the target's, not compensated): {why}")
        out.append(f"envelope: {'inside' if self.envelope.ok else 'OUTSIDE'} Table 1 "
                   f"(worst: {self.envelope.worst})")
        out.append(f"model {self.model.describe()}")
        return "\n".join(out)


def compensate(setpoint: TimeSeries, pose: TimeSeries, imu: TimeSeries, target: Model,
               sensor: Model, sensor_name: str = "sensor", dofs: Sequence[str] | None = None,
               gain_limit_db: float = GAIN_LIMIT_DB, period_s: float | None = None
               ) -> CompensateResult:
    """Identify the host, design the emulator model, check the envelope, predict.

    Parameters
    ----------
    setpoint, pose, imu : the recorded setpoint, emulated pose and IMU series.
    target : the platform the cabin should move like.
    sensor : the IMU's own model (taken out, never compensated).
    dofs : the DOFs to compensate (default: every DOF the setpoint drives).

    Raises
    ------
    CompensationError : the compensated command leaves Table 1, or a DOF has no lines.
    """
    if not target.linear:
        raise ConfigError("the target must be linear (a chain the emulator can invert into)")
    if not (gain_limit_db > 0 and math.isfinite(gain_limit_db)):
        raise ConfigError(f"gain limit must be a positive number of dB, got {gain_limit_db}")
    named = bool(dofs)
    dofs = list(dofs) if dofs else excited_dofs(setpoint)
    if len(setpoint):  # the motion base's rise before the first setpoint: not measured
        pose, imu = pose.since(float(setpoint.t_s[0])), imu.since(float(setpoint.t_s[0]))
    if not dofs:
        raise CompensationError("the setpoint drives no DOF")
    results: dict[str, DofResult] = {}
    left_out: dict[str, str] = {}
    for d in dofs:
        try:
            host = identify_host(pose, imu, d, sensor, period_s=period_s)
            comp = design_compensation(host, target, host.freq_hz, gain_limit_db)
            results[d] = _predict(setpoint, imu, d, host, comp, target, sensor, period_s)
        except (AnalysisError, CompensationError) as exc:
            # a DOF the user named must be compensated; of the DOFs an ordinary run (a
            # flight) merely moves, those too quiet to identify are said and left as the target
            if named:
                raise
            left_out[d] = str(exc)
    if not results:
        raise CompensationError("no DOF of the recording identifies the host: " + "; ".join(
            f"{d}: {why}" for d, why in left_out.items()))
    model = compensated_model(target, [r.comp for r in results.values()])
    env = check_envelope(model, setpoint)
    if not env.ok:
        raise CompensationError(f"the compensated command leaves the platform envelope for "
                                f"this test signal ({env.worst}); lower the signal's amplitude "
                                "or the gain limit")
    return CompensateResult(target, sensor_name, sensor, results, model, env, left_out)


def _predict(setpoint, imu, dof, host: HostFit, comp: Compensation, target: Model,
             sensor: Model, period_s) -> DofResult:
    cabin = cabin_df(setpoint, imu, dof, sensor, period_s)
    # The same lines, each found from its own stream's period (k / T differs in the 6th digit)
    keep = np.array([np.min(np.abs(cabin.freq_hz - fk)) < 1e-3 * fk for fk in host.freq_hz])
    if not np.any(keep):
        raise CompensationError(f"{dof}: the setpoint and the pose share no excited line")
    f = host.freq_hz[keep]
    t = target.frequency_response(f, dof)
    idx = [int(np.argmin(np.abs(cabin.freq_hz - fk))) for fk in f]
    before_h = cabin.response[idx]
    e_new = comp.response(target, f)
    after_h = host.measured[keep] * e_new
    sig_a = host.sigma[keep] * np.abs(e_new)
    err_b = target_error(before_h, _df_sigma(cabin)[idx], t)
    err_a = target_error(after_h, sig_a, t)
    after_df = describing_function_scaled(cabin, None, replace_response=(f, after_h, sig_a))
    return DofResult(host, comp, _line_fidelity(f, before_h, t), _line_fidelity(f, after_h, t),
                     err_b, err_a, cabin, after_df)


__all__ = [
    "cabin_df", "check_envelope", "compensate", "compensated_model", "CompensateResult",
    "Compensation", "CompensationError", "DAMPING_BOUNDS", "describing_function_scaled",
    "design_compensation", "DofResult", "EnvelopeCheck", "excited_dofs", "F_TEST_ALPHA",
    "Fidelity", "fidelity", "fidelity_headlines", "FREQ_BOUNDS_HZ", "LargestGainError",
    "largest_gain_error", "largest_gain_error_of", "LeftOutLine", "line_errors", "RESOLVED_DB",
    "TOP_LINE_HZ", "why_noisy_low_line", "BEFORE_AFTER", "GAIN_LIMIT_DB", "HostFit",
    "identify_host", "LineFidelity", "MAX_MODE_DAMPING", "MIN_EXCITATION", "MIN_NOTCH_DAMPING",
    "Mode", "plot_fidelity_bode", "plot_fidelity_nichols", "sensor_model", "target_error",
    "target_fb_hz", "write_fidelity_report"]
