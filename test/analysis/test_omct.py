"""The OMCT: its reduction against known answers, the chain's prediction against the chain
simulated, and the test on the real pipeline (real nodes, recorded MCAP bags) against the
prediction -- within 0.5 dB and 3 deg, beyond each line's interval, on every checked line
(predicted gain at least -20 dB)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from stewart_emulator.analysis.omct import (
    DISC95, GROUPS, OMCT_OMEGA_RAD_S, QUICK_TIMING, TESTS, CueingChain, OmctLine,
    OmctResult, disc_and_z, fit_line, plan_omct, reduce_run, simulate_chain)
from stewart_emulator.cli.main import main as cli
from stewart_emulator.core.cueing import load_washout
from stewart_emulator.core.imu import host_model, profile
from stewart_emulator.core.model import Model
from stewart_emulator.core.safety import MPI_AXIS_LIMITS
from stewart_emulator.core.scenario import load_scenario
from stewart_emulator.io.bag import topic_counts
from stewart_emulator.resources import config_path


def chain(sensor: str = "mpi_imu") -> CueingChain:
    return CueingChain(load_washout("mpi_table1"),
                       Model.load(config_path("models", "mpi_reduced_fb5.yaml")),
                       host_model("srs"), profile(sensor))


def test_omct_frequencies():
    w = np.array(OMCT_OMEGA_RAD_S)
    assert w.shape == (12,) and w[0] == pytest.approx(0.1) and w[-1] == pytest.approx(15.85,
                                                                                      rel=1e-3)
    assert np.allclose(np.diff(np.log10(w)), 0.2)


def test_fit_line_intervals_cover_the_truth():
    """The residual-based standard error is right: the 95 % disc holds a known amplitude in
    95 % of noisy realisations (binomial 3-sigma band over 400 draws)."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 8.0, 0.01)
    w, c_true, sd = 3.0, 0.2 * np.exp(-0.7j), 0.05
    inside = 0
    for _ in range(400):
        x = np.real(c_true * np.exp(1j * w * t)) + 0.3 + 0.01 * t + sd * rng.standard_normal(
            t.shape)
        c, se, n = fit_line(t, x, w, 0.0, 2 * math.pi / w * 3)
        inside += abs(c - c_true) <= DISC95 * se
        assert se == pytest.approx(sd * math.sqrt(2 / n), rel=0.15)
    assert abs(inside / 400 - 0.95) <= 3 * math.sqrt(0.95 * 0.05 / 400)


def test_levels():
    assert disc_and_z(0.05) == pytest.approx((DISC95, 1.959963984540054))
    assert disc_and_z(0.01)[1] == pytest.approx(2.5758293035489)
    for bad in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(Exception, match="level"):
            disc_and_z(bad)


def test_line_checks():
    ok = OmctLine(1.0, 0.1, 1.05 * np.exp(0.04j), 1e-4, 1.0 + 0j, 500)
    assert ok.checked and ok.agrees  # 0.42 dB, 2.3 deg
    off = OmctLine(1.0, 0.1, 1.08 + 0j, 1e-4, 1.0 + 0j, 500)
    assert not off.agrees  # 0.67 dB with a tight interval
    noisy = OmctLine(1.0, 0.1, 1.08 + 0j, 0.02, 1.0 + 0j, 500)
    assert noisy.agrees  # the same, with an interval that covers it
    small = OmctLine(1.0, 0.1, 0.02 + 0.01j, 0.01, 0.03 + 0j, 500)
    assert not small.checked and small.agrees


def test_acceptance_is_family_wise_and_still_finds_a_gain_error():
    """A right chain under the sensor's white noise (the pipeline test's plan, 32 checked
    lines): the acceptance fails in at most its 5 % of realisations (binomial 3-sigma
    band over 100 draws), though lines miss their own 95 % check; the same chain
    with the cabin's lateral specific force 1 dB high fails it (on the direct sway lines)
    nearly every time."""
    from stewart_emulator.core.series import TimeSeries

    c = CueingChain(load_washout("mpi_table1"),
                    Model.load(config_path("models", "mpi_reduced_fb5.yaml")),
                    host_model("srs"), profile("mpi_imu"))
    plan = plan_omct(c, PIPE_OMEGAS, QUICK_TIMING)
    clean = {g: simulate_chain(c, plan.motion(g), 100.0) for g in GROUPS}
    sd = np.array([c.sensor.accel_noise_m_s2] * 3 + [c.sensor.gyro_noise_rad_s] * 3)
    rng = np.random.default_rng(5)
    runs, fails, biased_fails, line_misses, lines_checked = 100, 0, 0, 0, 0
    for k in range(runs):
        for scale in (1.0, 10 ** (1 / 20)):
            lines = {}
            for g, (veh, cab) in clean.items():
                v = cab.values.copy()
                v[:, :6] += sd * rng.standard_normal((v.shape[0], 6))
                v[:, 1] *= scale
                lines.update(reduce_run(veh, TimeSeries(cab.t_s, v, cab.fields), plan, g,
                                        0.0, c))
            res = OmctResult(lines, c)
            if scale == 1.0:
                fails += not res.all_agree
                checked = [ln for ls in lines.values() for ln in ls if ln.checked]
                line_misses += sum(not ln.agrees for ln in checked)
                lines_checked += len(checked)
            else:
                biased_fails += not res.all_agree and "sway at" in res.verdict()
    assert res.n_checked == 32 and res.line_level() == pytest.approx(0.05 / 32)
    assert fails <= runs * 0.05 + 3 * math.sqrt(runs * 0.05 * 0.95)
    assert biased_fails >= 0.95 * runs  # its power: 4 sway lines, 3 about 2 sd beyond
    assert line_misses > 0 and lines_checked == 32 * runs


def test_plan_keeps_the_platform_inside_a_fraction_of_table1():
    c = chain()
    plan = plan_omct(c, OMCT_OMEGA_RAD_S, QUICK_TIMING, envelope_fraction=0.15)
    rng = np.minimum(-np.asarray(MPI_AXIS_LIMITS.pos_lo), MPI_AXIS_LIMITS.pos_hi)
    for g, drives in GROUPS.items():
        for d in drives:
            j = ["surge", "sway", "heave", "roll", "pitch", "yaw"].index(d)
            for w, a in zip(plan.omegas, plan.amplitudes[g][d]):
                pos = a / w**2 if j < 3 else a
                p = np.abs(c.platform_response([w / (2 * np.pi)])[0][:, j]) * pos
                assert np.all(p <= 0.15 * rng * (1 + 1e-9))
                assert np.all(w * w * p <= 0.15 * np.asarray(MPI_AXIS_LIMITS.acc_max) * 1.000001)


def test_prediction_equals_the_chain_simulated_at_every_omct_frequency():
    """All 10 tests at all 12 frequencies: the washout stepper, the platform and host models'
    batch simulation and the IMU's measurement equation (ideal sensor, no noise) reduced by
    the OMCT's own reduction agree with the closed-form chain within 0.15 dB and 1 deg
    on every checked line (the residue: the products of three simultaneous 0.1 rad
    rotations, the slowest washout mode's transient after the
    quick timing's short settling, and the 100 Hz discretisation)."""
    c = chain("ideal")
    plan = plan_omct(c, OMCT_OMEGA_RAD_S, QUICK_TIMING)
    worst_db = worst_deg = 0.0
    for g in GROUPS:
        veh, cab = simulate_chain(c, plan.motion(g), 100.0)
        for name, lines in reduce_run(veh, cab, plan, g, 0.0, c).items():
            assert len(lines) == 12
            for ln in lines:
                if ln.checked:
                    worst_db = max(worst_db, abs(ln.d_gain_db))
                    worst_deg = max(worst_deg, abs(ln.d_phase_deg))
    assert worst_db < 0.15 and worst_deg < 1.0, (worst_db, worst_deg)


def test_tilt_coordination_appears_in_the_measured_specific_force():
    """At the lowest OMCT frequency the surge cue is the tilt's: the cabin feels the washout's
    tilt gain of the vehicle's specific force (translation washed out), and pitches with the
    tilt that sustains it (test 9 gain -> the tilt gain)."""
    c = chain("ideal")
    w = np.array([OMCT_OMEGA_RAD_S[0]])
    k = c.washout.tilt["surge"].gain
    assert abs(c.predict(TESTS[3], w)[0]) == pytest.approx(k, rel=0.02)  # surge SF
    assert abs(c.predict(TESTS[8], w)[0]) == pytest.approx(k, rel=0.02)  # surge SF -> pitch
    # pitch -> surge SF: the tilt path reproduces the vehicle's own gravity tilt (the pitch
    # high-pass adds its |K s^2 / (s^2 + 2 z w s + w^2)| = 0.019 at 0.1 rad/s)
    assert abs(c.predict(TESTS[6], w)[0]) == pytest.approx(k, abs=0.03)


# --- the real pipeline ------------------------------------------------------------------------

PIPE_RATE_HZ = 100.0  # emulator, cueing, vehicle and IMU (Nyquist 50 Hz: 20x the top line)
PIPE_OMEGAS = OMCT_OMEGA_RAD_S[8:]  # 3.98 .. 15.85 rad/s: 40 s of real time per group


@pytest.fixture(scope="module")
def omct_run(tmp_path_factory):
    """The OMCT on real nodes (the two groups one after the other, each in its namespace, at
    100 Hz), recorded once: a run the machine starved (the emulator holding its input for
    want of setpoints, its watchdog fading, the cueing node without samples) is a failure."""
    from stewart_emulator.io.omct import save_run
    from stewart_emulator.ros.omct_runner import run_omct, starved

    sc = load_scenario(config_path("scenarios", "default.yaml"))
    sc = dataclasses.replace(sc, rate_hz=PIPE_RATE_HZ, command_rate_hz=PIPE_RATE_HZ,
                             imu_rate_hz=PIPE_RATE_HZ)
    washout = load_washout("mpi_table1")
    c = CueingChain(washout, sc.model, sc.host, sc.imu)
    plan = plan_omct(c, PIPE_OMEGAS, QUICK_TIMING)
    out = tmp_path_factory.mktemp("omct")
    runs = run_omct(sc, washout, plan, out, concurrent=False)
    why = [f"{r.group}: {starved(r.counters)}" for r in runs if starved(r.counters)]
    save_run(out, c, plan, runs, {"test": "pipeline", "starved": why})
    return out, runs, why


@pytest.mark.slow
@pytest.mark.pipeline
def test_omct_on_the_pipeline_equals_the_prediction(omct_run):
    from stewart_emulator.io.omct import reduce_recording

    out, runs, why = omct_run
    assert not why, f"the real-time path starved the pipeline: {why}"
    for r in runs:
        counts = topic_counts(r.bag)
        assert counts[f"{r.namespace}/vehicle/imu"] > 0 and counts[
            f"{r.namespace}/stewart/imu/data"] > 0
        assert r.counters["cueing.tilt_rate_limited"] == 0
        assert r.counters["cueing.position_clipped"] == 0
        assert r.counters["emulator.envelope_breaches"] == 0
    res = reduce_recording(out)
    assert set(res.lines) == {t.name for t in TESTS}
    p = res.line_level()  # the acceptance is family-wise (a right chain fails it < 5 %)
    bad = [(name, ln.omega_rad_s, round(ln.d_gain_db, 2), round(ln.d_phase_deg, 1))
           for name, lines in res.lines.items() for ln in lines
           if ln.checked and not ln.agrees_at(p)]
    assert not bad and res.all_agree, res.verdict()
    passed = sum(ln.checked for lines in res.lines.values() for ln in lines)
    expected = sum(abs(res.chain.predict(t, np.array([w]))[0]) >= 0.1 for t in TESTS
                   for w in PIPE_OMEGAS)
    assert passed == expected >= 25


@pytest.mark.slow
@pytest.mark.pipeline
def test_omct_cli_reduces_and_reports_a_recorded_run(omct_run, tmp_path):
    out, _, _ = omct_run
    js = tmp_path / "omct.json"
    assert cli(["omct", "--reduce", str(out), "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    assert doc["all_agree"] and len(doc["tests"]) == 10
    page = (out / "report" / "index.html").read_text()
    assert page.count("<img") == 11 and "Nichols" in page and "no OMCT boundaries" in page


def test_omct_cli_help_and_bad_input(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        cli(["omct", "--help"])
    assert e.value.code == 0
    assert cli(["omct", "--cueing", str(tmp_path / "missing.yaml"), "--dry-run"]) == 2
    assert cli(["omct", "--reduce", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no OMCT run" in err and "Traceback" not in err


def test_bench_figures_of_a_result():
    """``bench --only omct`` reads its figures off an OmctResult: the chain simulated without
    noise agrees everywhere, within the tolerances by the point."""
    from stewart_emulator.bench.omct import figures

    c = chain("ideal")
    plan = plan_omct(c, PIPE_OMEGAS, QUICK_TIMING)
    lines = {}
    for g in GROUPS:
        veh, cab = simulate_chain(c, plan.motion(g), 100.0)
        lines.update(reduce_run(veh, cab, plan, g, 0.0, c))
    fig = figures(OmctResult(lines, c), "x")
    assert fig["x_agree"] == 1.0 and fig["x_lines_passed"] == 32
    assert fig["x_lines_within_tol"] == 32 and fig["x_lines_agree_95"] == 40
    assert fig["x_median_abs_db"] < 0.15 and fig["x_median_abs_deg"] < 1.0
    lines["pitch"][0] = dataclasses.replace(lines["pitch"][0],
                                            measured=lines["pitch"][0].predicted * 1.2)
    assert figures(OmctResult(lines, c), "x")["x_agree"] == 0.0  # 1.6 dB off, no noise


def test_report_table_shows_an_interval_down_to_zero_gain_as_unbounded():
    from stewart_emulator.analysis.omct_report import test_table as table

    line = OmctLine(0.1, 0.1, 0.01 + 0j, 0.02, 0.02 + 0j, 500)  # 1.96 se > the gain
    html = table(TESTS[2], [line])
    assert line.gain_ci95[0] == 0.0 and "[-inf," in html and "-6000" not in html
