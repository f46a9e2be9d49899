"""Diagnosis and comparison: JSON contract, no false alarms, amplitude dependence, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stewart_emulator.analysis import diagnose as D
from stewart_emulator.analysis.cases import make_case, measure_case, write_case_bag
from stewart_emulator.analysis.compare import compare
from stewart_emulator.analysis.measurement import make_run, measure
from stewart_emulator.cli.main import main
from stewart_emulator.core.model import Model

ROOT = Path(__file__).resolve().parents[2]
FB5 = str(ROOT / "config" / "models" / "mpi_reduced_fb5.yaml")


def _meas(case, scales=(1.0,)):
    runs = [make_run(*measure_case(case, scale=s), case.dof, label=f"x{s}") for s in scales]
    return measure(runs, case.dof)


@pytest.fixture(scope="module")
def resonance_case():
    case = make_case(1005, "resonance")
    return case, _meas(case)


def test_json_extends_the_interface(resonance_case):
    case, meas = resonance_case
    doc = D.diagnose(meas, case.baseline).to_json()
    assert set(doc) >= {"dof", "baseline", "verdict", "candidates", "nonlinearity"}
    assert doc["baseline"]["explained"] is False
    assert doc["dof"] == case.dof and doc["baseline"]["error"] > 0.1
    v = doc["verdict"]
    assert v["effect"] == "resonance" and v["action"] == "add"
    assert set(v["params"]) == {"freq_hz", "damping"} and v["error"] < 0.05
    c0 = doc["candidates"][0]
    assert set(c0) >= {"effect", "action", "params", "ci95", "error", "significant", "evidence"}
    assert c0["ci95"]["freq_hz"][0] <= c0["params"]["freq_hz"] <= c0["ci95"]["freq_hz"][1]
    assert "Hz" in c0["evidence"]
    errors = [c["error"] for c in doc["candidates"] if c["significant"]]
    assert errors[0] == min(errors)
    assert set(doc["nonlinearity"]) >= {"detected", "distortion_ratio"}
    json.dumps(doc, allow_nan=False)


def test_compare_error_is_the_diagnosis_error_and_falls(resonance_case):
    case, meas = resonance_case
    d = D.diagnose(meas, case.baseline)
    res = compare(meas, [("before", case.baseline), ("after", d.applied_model())])
    before, after = res.models
    assert before.error == pytest.approx(d.baseline_error)
    assert after.error == pytest.approx(d.verdict.error, rel=0.05)
    assert after.error < 0.1 * before.error
    assert len(before.outside_hz) >= 5 and len(after.outside_hz) <= 1
    assert after.time_rms_residual < 0.2 * before.time_rms_residual
    near = min(before.lines, key=lambda ln: abs(ln.freq_hz - case.true_params["freq_hz"]))
    assert near.gain_ratio > 1.1 and near.outside


@pytest.mark.parametrize("seed", [2001, 2002, 2003, 2004])
def test_no_false_alarm_on_a_right_model(seed):
    case = make_case(seed, "none")
    d = D.diagnose(_meas(case), case.baseline)
    assert d.verdict is None, d.summary()
    assert not d.nonlinearity["detected"]


def test_a_wrong_model_is_not_left_unnoticed():
    case = make_case(2001, "none")
    wrong = case.baseline.replace_block(1, case.baseline.blocks[1].with_params(
        tau_s=case.baseline.blocks[1].tau_s + 0.01))
    d = D.diagnose(_meas(case), wrong)
    assert d.verdict is not None and d.verdict.candidate.effect == "delay"
    assert d.verdict.params["tau_s"] == pytest.approx(case.baseline.blocks[1].tau_s, abs=2e-3)


@pytest.mark.slow
def test_two_amplitudes_reveal_amplitude_dependence():
    case = make_case(1014, "backlash")
    d = D.diagnose(_meas(case, (1.0, 0.4)), case.baseline)
    assert d.nonlinearity["detected"] and d.nonlinearity["amplitude_dependence"] > 0.1
    assert d.verdict.candidate.effect == "backlash"
    lin = make_case(1005, "resonance")
    assert D.diagnose(_meas(lin, (1.0, 0.4)), lin.baseline).nonlinearity["detected"] is False


def test_refit_of_a_shared_block_changes_only_the_measured_dof():
    case = make_case(1001, "refit_fb")
    d = D.diagnose(_meas(case), case.baseline)
    new = d.applied_model()
    fbs = {dof: [b.fb_hz for b in new.blocks_for(dof) if b.effect == "platform_filter"]
           for dof in ("surge", "sway", "heave", "roll", "pitch", "yaw")}
    assert fbs[case.dof][0] == pytest.approx(case.true_params["fb_hz"], rel=0.05)
    other = "yaw" if case.dof != "yaw" else "surge"
    assert fbs[other] == [case.baseline.blocks[0].fb_hz]


class _Never(D.Candidate):
    """A plug-in that always fits but explains nothing: must never become the verdict."""

    effect = "gain"

    def params(self, problem):
        return (D.Param("k", Model.reduced(5, 0).blocks[0].PARAMS["fb_hz"], (1.0,)),)

    def predict(self, problem, values):
        return list(problem.base_pred)

    def apply(self, model, values, dof):
        return model

    def evidence(self, problem, values):
        return "nothing"


def test_pluggable_candidates(resonance_case):
    case, meas = resonance_case
    d = D.diagnose(meas, case.baseline, factories=[lambda p: [_Never()]])
    assert d.verdict is None and len(d.candidates) == 1
    assert d.candidates[0].error == pytest.approx(d.baseline_error)


def test_cli_diagnose_write_model_then_compare(tmp_path, capsys):
    case = make_case(1004, "lowpass")
    bag = write_case_bag(case, tmp_path / "bag")
    case.baseline.save(tmp_path / "base.yaml")
    rc = main(["diagnose", str(bag), "--model", str(tmp_path / "base.yaml"), "--json",
               str(tmp_path / "d.json"), "--write-model", str(tmp_path / "new.yaml")])
    assert rc == 0
    doc = json.loads((tmp_path / "d.json").read_text())
    assert doc["verdict"]["effect"] == "lowpass"
    rc = main(["compare", str(bag), "--model", str(tmp_path / "base.yaml"), "--model",
               str(tmp_path / "new.yaml"), "--json", str(tmp_path / "c.json"), "--report",
               str(tmp_path / "rep")])
    assert rc == 0
    c = json.loads((tmp_path / "c.json").read_text())
    errs = {m["model"]: m["error"] for m in c["models"]}
    assert errs["new"] <= 0.5 * errs["base"] and c["best"] == "new"
    assert (tmp_path / "rep" / "index.html").exists()
    assert (tmp_path / "rep" / "residuals.png").stat().st_size > 1000
    rc = main(["diagnose", str(bag), "--model", str(tmp_path / "new.yaml"), "--json", "-"])
    assert rc == 0 and json.loads(capsys.readouterr().out)["verdict"] is None


@pytest.mark.parametrize("args", [
    ["diagnose", "/nonexistent/bag", "--model", FB5],
    ["compare", "BAG", "--model", "/nonexistent.yaml"],
    ["diagnose", "BAG", "--model", "BADMODEL"],
    ["diagnose", "BAG", "--model", FB5, "--output-topic", "/nope"],
])
def test_cli_bad_input_exits_2(args, tmp_path, capsys):
    case = make_case(1000, "none")
    bag = write_case_bag(case, tmp_path / "bag")
    (tmp_path / "bad.yaml").write_text("blocks: [{effect: nope}]\n")
    args = [str(bag) if a == "BAG" else str(tmp_path / "bad.yaml") if a == "BADMODEL" else a
            for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


def test_time_residuals_are_reported(resonance_case):
    case, meas = resonance_case
    res = compare(meas, [("base", case.baseline), ("truth", case.truth)])
    base, truth = res.models
    assert base.t_s.shape == base.measured.shape == base.simulated.shape
    assert np.all(np.diff(base.t_s) > 0)
    assert truth.time_rms_residual < base.time_rms_residual


def test_refit_of_a_nonlinear_block():
    import dataclasses

    from stewart_emulator.core.registry import block_from_dict

    base = Model.reduced(5.0, 0.035).with_block(block_from_dict(
        {"effect": "rate_limit", "max_rate": 0.06, "dofs": ["heave"]}))
    truth = base.replace_block(2, base.blocks[2].with_params(max_rate=0.035))
    case = dataclasses.replace(make_case(1, "none"), dof="heave", baseline=base, truth=truth)
    d = D.diagnose(_meas(case), base)
    v = d.verdict
    assert (v.candidate.action, v.candidate.effect) == ("refit", "rate_limit")
    assert v.params["max_rate"] == pytest.approx(0.035, rel=0.03)
    assert v.error < 0.1 * d.baseline_error


@pytest.mark.parametrize("hidden", [True, False])
def test_a_second_mode_beside_one_the_model_has(hidden):
    """A host with a mode above the test band (the SRS preset's 14 Hz) and, hidden, a second
    one in it: "add resonance" is offered although the chain has a resonance, and named with
    the hidden mode in its interval; with no second mode there is no false alarm."""
    from dataclasses import replace

    from stewart_emulator.core.effects.resonance import Resonance

    case = make_case(2001, "none")
    base = case.baseline.with_block(Resonance(freq_hz=14.0, damping=0.1))
    truth = base.with_block(Resonance(freq_hz=4.0, damping=0.2)) if hidden else base
    case = replace(case, baseline=base, truth=truth)
    d = D.diagnose(_meas(case), base)
    if not hidden:
        assert d.verdict is None, d.summary()
        return
    v = d.verdict
    assert v is not None and (v.candidate.action, v.candidate.effect) == ("add", "resonance"), \
        d.summary()
    for key, want in (("freq_hz", 4.0), ("damping", 0.2)):
        lo, hi = v.ci95[key]
        se = (hi - lo) / (2 * 1.96)
        assert abs(v.params[key] - want) <= 4 * se, (key, v.params[key], (lo, hi))
