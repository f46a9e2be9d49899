"""Reports, the analyse CLI on real bags, and the layer rule of the analysis package."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from stewart_emulator.analysis.criterion import load_criterion
from stewart_emulator.analysis.report import run_analysis, write_report
from stewart_emulator.cli.main import main
from stewart_emulator.core.model import Model
from test.analysis.simdata import imu_values, simulate, write_bag

HOST = {"effect": "delay", "tau_s": 0.024}


@pytest.fixture(scope="module")
def pitch_run():
    model = Model.reduced(5.0, 0.035).with_block(
        Model.from_dict({"name": "h", "blocks": [HOST]}).blocks[0])
    return simulate(model, "pitch", rate_hz=250.0, n_periods=3)


def test_report_writes_html_with_pictures(tmp_path, pitch_run):
    r = pitch_run
    res = run_analysis((r.t_s, r.u[:, 4]), (r.t_s, r.acc[:, 4]), "pitch", "position",
                       "acceleration", fb_hz=5.0, model=Model.reduced(5.0, 0.059),
                       criterion=load_criterion(), title="pitch test")
    path = write_report(res, tmp_path / "rep")
    page = path.read_text()
    for name in ("bode", "nichols", "time_domain"):
        png = tmp_path / "rep" / f"{name}.png"
        assert png.stat().st_size > 10_000
        assert f"alt='{name}'" in page
    assert "data:image/png;base64," in page and "<table>" in page
    doc = res.to_json()
    assert doc["fits"]["delay_given_fb"]["tau_s"] == pytest.approx(0.059, abs=0.001)
    assert doc["criterion"]["approximation"] is True


def test_analyse_cli_on_a_bag_with_imu(tmp_path, pitch_run):
    bag = tmp_path / "bag"
    write_bag(bag, pitch_run, imu_values(pitch_run, accel_noise=0.046, gyro_noise=0.0105,
                                         seed=3))
    out = tmp_path / "a.json"
    assert main(["analyse", str(bag), "--fb-hz", "5", "--json", str(out),
                 "--report", str(tmp_path / "rep")]) == 0
    doc = json.loads(out.read_text())
    assert doc["dof"] == "pitch" and doc["output_topic"] == "/stewart/imu/data"
    assert doc["output_domain"] == "velocity"
    ln = doc["lines"][0]
    assert {"freq_hz", "gain", "phase_deg", "gain_ci95", "phase_ci95_deg", "coherence"} <= set(ln)
    d = doc["fits"]["delay_given_fb"]
    assert d["fb_hz"] == 5.0 and abs(d["tau_s"] - 0.059) < 0.002
    assert d["ci95"][0] < d["tau_s"] < d["ci95"][1]
    assert {"t_b_s", "tau_s"} <= set(doc["fits"]["first_order_delay"])
    assert 0.0 <= doc["noise_ratio"] < 1.0
    assert (tmp_path / "rep" / "index.html").is_file()


def test_analyse_cli_pose_fallback_model_fb_and_errors(tmp_path, pitch_run, capsys):
    bag = tmp_path / "bag"
    write_bag(bag, pitch_run)  # no IMU: the pose is the output
    model = tmp_path / "m.yaml"
    Model.reduced(5.0, 0.035).save(model)
    out = tmp_path / "a.json"
    assert main(["analyse", str(bag), "--model", str(model), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["output_topic"] == "/stewart/platform/pose"
    assert doc["fits"]["delay_given_fb"]["fb_hz"] == 5.0
    assert abs(doc["fits"]["delay_given_fb"]["tau_s"] - 0.059) < 5e-4
    assert main(["analyse", str(bag), "--output-topic", "/nope"]) == 2
    assert main(["analyse", str(tmp_path / "missing")]) == 2
    assert main(["analyse", str(bag), "--fb-hz", "-1"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "/nope" in err


def test_analysis_never_imports_ros_or_bag_libraries():
    code = ("import sys; import stewart_emulator.analysis.describing, "
            "stewart_emulator.analysis.fits, stewart_emulator.analysis.criterion, "
            "stewart_emulator.analysis.report, stewart_emulator.analysis.characterize; "
            "bad = [m for m in ('rclpy', 'mcap', 'rosbags') if m in sys.modules]; "
            "print(','.join(bad)); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_nichols_and_bode_of_several_results(pitch_run):
    from stewart_emulator.analysis.describing import describing_function_from_response
    from stewart_emulator.analysis.report import plot_bode, plot_nichols

    f = np.array([0.1, 1.0, 3.0])
    a = describing_function_from_response("heave", f, Model.reduced(1.0, 0).frequency_response(
        f, "heave"))
    c = load_criterion()
    ax = plot_nichols([c.check(a), c.check(a)], labels=["a", "b"])
    assert len(ax.get_legend().get_texts()) >= 4
    fig = plot_bode([a, a], labels=["a", "b"])
    assert len(fig.axes) == 2


# --- issue 13: labels, intervals and the diagnosis report ------------------------------------


def test_analyse_without_fb_labels_the_fit_as_fitted(pitch_run):
    """With neither --fb-hz nor a model, fb is fitted: the key says so (delay_fitted_fb), and
    the contract key delay_given_fb, which promises a known fb, is absent."""
    r = pitch_run
    res = run_analysis((r.t_s, r.u[:, 4]), (r.t_s, r.acc[:, 4]), "pitch", "position",
                       "acceleration")
    doc = res.to_json()
    assert "delay_given_fb" not in doc["fits"] and "delay_fitted_fb" in doc["fits"]
    assert doc["fits"]["delay_fitted_fb"]["fb_hz"] == pytest.approx(5.0, rel=0.05)
    assert res.delay_fit is res.fits["delay_fitted_fb"]
    held = run_analysis((r.t_s, r.u[:, 4]), (r.t_s, r.acc[:, 4]), "pitch", "position",
                        "acceleration", fb_hz=5.0)
    assert set(held.to_json()["fits"]) == {"delay_given_fb", "first_order_delay"}


def test_nichols_draws_the_intervals(pitch_run):
    from matplotlib.collections import LineCollection

    r = pitch_run
    res = run_analysis((r.t_s, r.u[:, 4]), (r.t_s, r.acc[:, 4]), "pitch", "position",
                       "acceleration", fb_hz=5.0, criterion=load_criterion())
    ax = res.plot_nichols().axes[0]
    bars = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(bars) >= 2  # phase and gain bars
    n_segments = sum(len(c.get_segments()) for c in bars)
    assert n_segments >= 2 * res.df.freq_hz.size
    assert res.criterion.phase_box_deg.shape == (res.df.freq_hz.size, 2)


@pytest.fixture(scope="module")
def diagnosis_case(tmp_path_factory):
    from stewart_emulator.analysis.cases import main as cases_main

    d = tmp_path_factory.mktemp("case")
    assert cases_main(["--seed", "1005", "--kind", "resonance", "--write", str(d)]) == 0
    return d


def test_diagnosis_report_is_a_diagnosis_in_paragraphs_with_a_legend(diagnosis_case, tmp_path):
    d = diagnosis_case
    rep = tmp_path / "rep"
    assert main(["diagnose", str(d / "bag"), "--model", str(d / "baseline.yaml"),
                 "--report", str(rep)]) == 0
    page = (rep / "index.html").read_text()
    assert "<h1>diagnosis " in page and "<h1>compare" not in page
    assert " | " not in page  # the text is in paragraphs, not joined into one line
    assert page.count("<p class='note'>") >= 3
    assert "Verdict: add resonance" in page
    assert "*: significant" in page  # the marks' legend
    assert (rep / "residuals.png").stat().st_size > 10_000


def test_outside_markers_are_exactly_the_band_drawn(diagnosis_case):
    """The figure's bottom row draws |ratio - 1| / band; it exceeds 1 exactly for the lines
    compare flags as outside (one definition, compare._line_residuals)."""
    from stewart_emulator.analysis.compare import compare
    from stewart_emulator.analysis.compare_report import band_distance, plot_residuals
    from stewart_emulator.cli.compare import load_measurement

    d = diagnosis_case
    meas = load_measurement([str(d / "bag")], None, None, None)
    res = compare(meas, [("baseline", Model.load(d / "baseline.yaml"))])
    lines = res.models[0].lines
    assert any(ln.outside for ln in lines)
    for ln in lines:
        assert (band_distance(ln) > 1.0) == ln.outside
    fig = plot_residuals(res)
    assert len(fig.axes) == 3
