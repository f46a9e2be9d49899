"""Issue 9: the diagnosis on data it never saw.

* the truth is accepted on the independent simulator's cases (``../shared/blind-cases``);
* the outside-band flag is calibrated (about 5 % of a right model's lines);
* look-alikes: a delay with a damped mode above the band as its alternative, and a test band
  above the tested one that separates them;
* nonlinear effects on IMU data (a rate limit, a play in a rotational DOF): the written model
  at least halves the error;
* two effects at once (a resonance plus a delay): both named within tolerance, the one
  that removes more alone first.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from stewart_emulator.analysis import cases as C
from stewart_emulator.analysis.compare import compare
from stewart_emulator.analysis.diagnosis import diagnose
from stewart_emulator.analysis.measurement import make_run, measure
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import block_from_dict

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "blind-cases"
CASE_DIRS = sorted(p for p in SHARED.glob("d*") if (p / "truth.json").exists()) \
    if SHARED.exists() else []


def _measure_bag(case_dir: Path):
    from stewart_emulator.io.bag import read_topic

    dof = json.loads((case_dir / "truth.json").read_text())["dof"]
    sp = read_topic(case_dir / "bag", "/stewart/setpoint")
    imu = read_topic(case_dir / "bag", "/stewart/imu/data")
    return measure([make_run(sp, imu, dof)], dof)


@pytest.mark.skipif(not CASE_DIRS, reason=f"no shared blind cases at {SHARED}")
def test_truth_is_accepted_on_the_independent_cases():
    flagged = total = 0
    for case_dir in CASE_DIRS:
        meas = _measure_bag(case_dir)
        res = compare(meas, [("truth", Model.load(case_dir / "true_model.yaml"))]).models[0]
        assert res.reduced_chi2 <= 2.0, (case_dir.name, res.reduced_chi2)
        assert len(res.outside_hz) <= 1, (case_dir.name, res.outside_hz)
        flagged += len(res.outside_hz)
        total += len(res.lines)
    assert flagged <= 0.10 * total, (flagged, total)


def _imu_case(truth: Model, dof: str, seed: int, noise_rad_s: float = 2e-4,
              kind: str = "custom") -> C.Case:
    base = Model.reduced(5.0, 0.035, name="baseline")
    return C.Case(seed, kind, dof, "imu", base, truth, None)


def _measurement(case: C.Case, noise: tuple[float, float] | None = None):
    saved = dict(C.NOISE)
    try:
        if noise is not None:
            C.NOISE["imu"] = noise
        sp, out = C.measure_case(case)
    finally:
        C.NOISE.clear()
        C.NOISE.update(saved)
    return measure([make_run(sp, out, case.dof)], case.dof)


def test_outside_flag_is_calibrated():
    """Right models on 24 noisy measurements: about 5 % of their lines are flagged."""
    flagged = total = 0
    for seed in range(24):
        base = Model.reduced(4.0 + 0.2 * seed, 0.03, name="truth")
        dof = ("heave", "pitch", "sway", "roll")[seed % 4]
        case = C.Case(9100 + seed, "none", dof, "imu", base, base, None)
        meas = _measurement(case, noise=(0.05, 0.01))
        res = compare(meas, [("truth", base)]).models[0]
        flagged += len(res.outside_hz)
        total += len(res.lines)
    rate = flagged / total
    assert 0.01 <= rate <= 0.10, (flagged, total)


def test_delay_with_a_damped_mode_as_its_look_alike():
    """A damped mode just above the band (14 Hz, damping 0.4) in pitch with a noisy gyro:
    on the 0.1-7.1 Hz lines it looks like extra delay.  The verdict is the simpler story, a
    delay refit (one parameter, a block the model has); the mode explains the data as well
    and is listed, with a test band above the tested lines that would separate the two."""
    base = Model.reduced(5.0, 0.035, name="baseline")
    truth = base.with_block(block_from_dict({"effect": "resonance", "freq_hz": 14.0,
                                             "damping": 0.4, "dofs": ["pitch"]}))
    case = C.Case(4243, "resonance", "pitch", "imu", base, truth, None)
    meas = _measurement(case, noise=(0.2, 0.02))
    d = diagnose(meas, base)
    v = d.verdict
    assert v is not None, d.summary()
    assert (v.candidate.action, v.candidate.effect) == ("refit", "delay"), d.summary()
    modes = [a for a in d.alternatives if a.candidate.effect == "resonance"]
    assert modes and 10.0 < modes[0].params["freq_hz"] < 17.75, d.summary()
    test = d.to_json()["verdict"]["discriminating_test"]
    top_line = max(float(ch.freq_hz.max()) for ch in meas.channels if ch.kind == "main")
    assert test["kind"] == "band" and test["separable"], test
    assert test["band_hz"][0] > top_line, test
    assert test["expected_difference"] > 3 * test["noise"]


@pytest.mark.parametrize("seed,kind,dof", [(1022, "rate_limit", "roll"),
                                           (1023, "backlash", "pitch")])
def test_nonlinear_effect_on_imu_data_halves_the_error(seed, kind, dof):
    case = C.make_case(seed, kind)
    truth = Model(case.truth.name, tuple(b.with_dofs([dof]) if b.effect == kind else b
                                         for b in case.truth.blocks))
    case = dataclasses.replace(case, output="imu", dof=dof, truth=truth)
    meas = _measurement(case)
    d = diagnose(meas, case.baseline)
    v = d.verdict
    assert v is not None and v.candidate.effect == kind, d.summary()
    true_value = case.true_params["max_rate" if kind == "rate_limit" else "width"]
    name = "max_rate" if kind == "rate_limit" else "width"
    assert v.params[name] == pytest.approx(true_value, rel=0.1)
    after = compare(meas, [("after", d.applied_model())]).models[0]
    assert after.error <= 0.5 * d.baseline_error, (d.baseline_error, after.error)


def test_resonance_plus_delay_both_named():
    """Two hidden effects: round 1 names one with the pair's parameters and the other as
    ``next``; round 2 names the other; both within tolerance; then nothing is left."""
    base = Model.reduced(5.0, 0.035, name="baseline")
    truth = Model("truth", (block_from_dict({"effect": "platform_filter", "fb_hz": 5.0}),
                            block_from_dict({"effect": "delay", "tau_s": 0.047}),
                            block_from_dict({"effect": "resonance", "freq_hz": 5.5,
                                             "damping": 0.25})))
    case = C.Case(5150, "pair", "roll", "imu", base, truth, None)
    meas = _measurement(case)
    d1 = diagnose(meas, base)
    assert d1.verdict is not None and d1.next is not None, d1.summary()
    # written in the order that lowers the error most at each step: the first member alone
    # (with the pair's values) leaves less than the second alone
    assert d1.verdict.error <= d1.next.error < d1.baseline_error, d1.summary()
    named = {d1.verdict.candidate.effect: d1.verdict.params}
    d2 = diagnose(meas, d1.applied_model())
    assert d2.verdict is not None, d2.summary()
    named[d2.verdict.candidate.effect] = d2.verdict.params
    assert set(named) == {"delay", "resonance"}, named
    assert named["resonance"]["freq_hz"] == pytest.approx(5.5, rel=0.05)
    assert named["resonance"]["damping"] == pytest.approx(0.25, rel=0.3)
    final = d2.applied_model()
    assert float(final.delay_s()[3]) == pytest.approx(0.047, abs=0.002)
    d3 = diagnose(meas, final)
    assert d3.verdict is None and d3.explained, d3.summary()
    assert d3.baseline_error <= d1.baseline_error / 3
    assert np.isfinite(d3.baseline_error)


@pytest.mark.parametrize("dof,tau_s,freq_hz,damping", [("heave", 0.059, 13.95, 0.1),
                                                       ("pitch", 0.052, 12.6, 0.2)])
def test_a_pair_is_written_in_the_order_that_lowers_the_error_most(dof, tau_s, freq_hz,
                                                                   damping):
    """The demo's hosts: a longer delay and a mode above the band.  The mode's own single fit
    explains a little more than the delay's, but with the pair's values it alone removes
    almost nothing ("add resonance: 0.668 -> 0.657, then refit delay" before): the delay
    goes first, and the next round names the mode within tolerance."""
    base = Model.reduced(5.0, 0.035, name="baseline")
    truth = Model("truth", (block_from_dict({"effect": "platform_filter", "fb_hz": 5.0}),
                            block_from_dict({"effect": "delay", "tau_s": tau_s}),
                            block_from_dict({"effect": "resonance", "freq_hz": freq_hz,
                                             "damping": damping})))
    meas = _measurement(C.Case(5150, "pair", dof, "imu", base, truth, None))
    d1 = diagnose(meas, base)
    assert d1.next is not None, d1.summary()
    assert (d1.verdict.candidate.effect, d1.next.candidate.effect) == ("delay", "resonance")
    assert d1.verdict.error <= d1.next.error < d1.baseline_error
    assert d1.verdict.error < 0.5 * d1.baseline_error
    d2 = diagnose(meas, d1.applied_model())
    assert d2.verdict is not None and d2.verdict.candidate.effect == "resonance", d2.summary()
    assert d2.verdict.params["freq_hz"] == pytest.approx(freq_hz, rel=0.05)
    assert d2.baseline_error == pytest.approx(d1.verdict.error, rel=0.05)
