"""The OMCT's phase is unwrapped everywhere (issue 26): continuous from the lowest OMCT
frequency up in the prediction, the lines, the tables, the JSON, the boundary check and the
plots.  Test 9 (surge SF -> pitch) of the demo chain passes -180 deg near 4.5 rad/s: at 6.31,
10 and 15.85 rad/s it reads about -197, -231 and -275 deg, never +163, +129, +85 alone."""

from __future__ import annotations

import html
import json
import math

import numpy as np
import pytest
import yaml

from stewart_emulator.analysis.omct import OMCT_OMEGA_RAD_S, TESTS, CueingChain, OmctLine
from stewart_emulator.cli.main import main as cli
from stewart_emulator.cli.omct import EXIT_FAILS
from stewart_emulator.core.cueing import load_washout
from stewart_emulator.core.scenario import load_scenario
from stewart_emulator.resources import config_path

TEST9 = TESTS[8]
HIGH = (6.31, 10.0, 15.85)
EXPECTED_DEG = (-196.9, -231.4, -275.3)  # the demo chain's prediction there


def _chain() -> CueingChain:
    sc = load_scenario(config_path("scenarios", "default.yaml"))
    return CueingChain(load_washout("mpi_table1"), sc.model, sc.host, sc.imu)


@pytest.fixture(scope="module")
def high_run(tmp_path_factory):
    """``omct --dry-run`` of the three frequencies above 6 rad/s (the lowest line measured
    is already past -180 deg in test 9): its JSON and its report."""
    d = tmp_path_factory.mktemp("omct_phase")
    rc = cli(["omct", "--dry-run", "--quick", "--rate-hz", "100", "--omega-min", "6",
              "--out", str(d / "run"), "--json", str(d / "o.json")])
    assert rc == 0
    return json.loads((d / "o.json").read_text()), d


def test_the_prediction_is_unwrapped_from_the_lowest_frequency_up():
    c = _chain()
    w = np.array(OMCT_OMEGA_RAD_S)
    ph = c.phase_deg(TEST9, w)
    principal = np.degrees(np.angle(c.predict(TEST9, w)))
    assert ph[0] == pytest.approx(principal[0])  # the principal branch at 0.1 rad/s
    assert np.allclose(np.mod(ph - principal + 180, 360), 180)  # the same angle, mod 360
    assert np.all(np.diff(ph) < 0) and np.all(np.abs(np.diff(ph)) < 90)  # continuous
    assert ph[9:] == pytest.approx(EXPECTED_DEG, abs=0.1)
    assert principal[9:] == pytest.approx([163.1, 128.6, 84.7], abs=0.1)  # what it said
    # whichever frequencies are asked: the same value at the same frequency
    assert c.phase_deg(TEST9, w[10:11])[0] == pytest.approx(ph[10])
    for t in TESTS:  # every test: continuous over the 12 frequencies
        assert np.all(np.abs(np.diff(c.phase_deg(t, w))) < 180), t.name


def test_a_line_reads_its_phase_on_the_predictions_branch():
    pred = np.exp(1j * math.radians(-231.4))
    meas = 1.1 * pred * np.exp(1j * math.radians(-5.0))
    ln = OmctLine(10.0, 1.0, meas, 1e-3, pred, 500, -231.4)
    assert ln.phase_deg == pytest.approx(-236.4) and ln.predicted_phase_deg == -231.4
    assert ln.d_phase_deg == pytest.approx(-5.0)
    bare = OmctLine(10.0, 1.0, meas, 1e-3, pred, 500)  # no unwrapped prediction given
    assert bare.predicted_phase_deg == pytest.approx(128.6, abs=0.01)


def test_json_and_tables_show_test9_past_minus_180(high_run):
    doc, d = high_run
    lines = doc["tests"][TEST9.name]
    assert [round(ln["omega_rad_s"], 2) for ln in lines] == list(HIGH)
    assert [ln["predicted_phase_deg"] for ln in lines] == pytest.approx(EXPECTED_DEG, abs=0.1)
    for ln, exp in zip(lines, EXPECTED_DEG):  # measured: noise-bound, on the same branch
        assert ln["phase_deg"] < -180 and abs(ln["phase_deg"] - exp) <= 3 * max(
            ln["phase_half_width_deg"], 1.0)
        assert ln["phase_deg"] == pytest.approx(ln["predicted_phase_deg"] + ln["d_phase_deg"])
    page = (d / "run" / "report" / "index.html").read_text()
    table = page[page.index(html.escape(f"Test {TEST9.label}")):]
    table = table[:table.index("</table>")]
    for ln in lines:
        assert f"<td>{ln['phase_deg']:.4g}</td>" in table
        assert f"<td>{ln['predicted_phase_deg']:.4g}</td>" in table
    for wrapped in ("163.1", "128.6", "84.7"):
        assert wrapped not in table


def _band(path, phases):
    path.write_text(yaml.safe_dump({"name": "test 9 phase", "tests": {"9": {
        "omega_rad_s": list(HIGH), "phase_lo_deg": [p - 30 for p in phases],
        "phase_hi_deg": [p + 30 for p in phases]}}}))
    return path


def test_a_boundary_in_unwrapped_phase_judges_a_right_chain_inside(high_run, tmp_path,
                                                                    capsys):
    _, d = high_run
    js = tmp_path / "b.json"
    base = ["omct", "--dry-run", "--quick", "--rate-hz", "100", "--omega-min", "6",
            "--out", str(tmp_path / "run"), "--json", str(js), "--boundaries"]
    assert cli(base + [str(_band(tmp_path / "u.yaml", EXPECTED_DEG))]) == 0
    b = json.loads(js.read_text())["boundaries"]
    assert b["inside"] and b["lines_covered"] == 3
    # the same band written wrapped (+163, +129, +85): the right chain lies outside it
    assert cli(base + [str(_band(tmp_path / "w.yaml", (163.1, 128.6, 84.7)))]) == EXIT_FAILS
    doc = json.loads(js.read_text())
    assert doc["boundaries"]["lines_outside"] == 3
    assert all(ln["boundaries"]["phase_margin_deg"] < -300
               for ln in doc["tests"][TEST9.name])
    capsys.readouterr()


def test_the_plot_draws_the_unwrapped_phase():
    from stewart_emulator.analysis.omct_report import plot_test

    c = _chain()
    lines = [OmctLine(w, 1.0, c.predict(TEST9, np.array([w]))[0], 1e-4,
                      c.predict(TEST9, np.array([w]))[0], 500, p)
             for w, p in zip(OMCT_OMEGA_RAD_S[9:], EXPECTED_DEG)]
    fig = plot_test(TEST9, lines, c)
    ax_p = fig.axes[1]
    curve = ax_p.lines[0].get_ydata()
    assert curve[-1] < -275 and np.all(np.abs(np.diff(curve)) < 10)
    points = ax_p.lines[1].get_ydata()  # the measured markers (then the bars' caps)
    assert list(points) == pytest.approx(EXPECTED_DEG, abs=0.1)
