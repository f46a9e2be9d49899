"""The OMCT report reads as OMCT results are read (issue 26): it opens with the verdict and a
header naming the departures from ICAO 9625, then the ten tests' gain and phase plots on one
grid, the tables after.  The departures' own figures are checked here."""

from __future__ import annotations

import copy
import html
from pathlib import Path

import numpy as np
import pytest

import stewart_emulator.analysis.omct as omct
from stewart_emulator.analysis.omct import (
    FULL_TIMING, GROUPS, ICAO_DEPARTURES, OMCT_OMEGA_RAD_S, TESTS, CueingChain, OmctPlan,
    plan_omct, reduce_run, simulate_chain)
from stewart_emulator.cli.main import main as cli
from stewart_emulator.core.cueing import load_washout
from stewart_emulator.core.imu import profile
from stewart_emulator.core.scenario import load_scenario
from stewart_emulator.resources import config_path

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cueing.md"


def _chain(sensor: str | None = None) -> CueingChain:
    sc = load_scenario(config_path("scenarios", "default.yaml"))
    return CueingChain(load_washout("mpi_table1"), sc.model, sc.host,
                       profile(sensor) if sensor else sc.imu)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    d = tmp_path_factory.mktemp("omct_report")
    assert cli(["omct", "--dry-run", "--quick", "--rate-hz", "100", "--omega-min", "3.9",
                "--out", str(d)]) == 0
    return (d / "report" / "index.html").read_text(), d / "report"


def test_the_report_opens_with_the_verdict_and_the_plots(page):
    text, d = page
    first_img, first_table = text.index("<img"), text.index("<table>")
    verdict = text.index("class='verdict pass'>OMCT passes: acceptance")
    assert verdict < text.index("Departures from ICAO 9625") < first_img < first_table
    grid = text[text.index("<div class='grid'>"):]
    grid = grid[:grid.index("</div>")]
    assert grid.count("<img") == 10 and "<table" not in grid  # the ten tests, one grid
    assert text.count("<img") == 11  # and the Nichols view, before the tables
    assert text.index("nichols_direct_tests") < first_table
    for t in TESTS:  # each plot also as a file, linked from its thumbnail
        name = f"test_{t.number}_{t.name.replace(' ', '').replace('>', '')}.png"
        assert (d / name).is_file() and f"href='{name}'" in grid
    assert "repeat(5,1fr)" in text  # five columns on a wide screen
    for dep in ICAO_DEPARTURES:
        assert text.index(html.escape(dep)) < first_img


def test_the_departures_are_listed_in_the_docs():
    text = DOCS.read_text()
    sec = text[text.index("### Departures from ICAO 9625"):]
    sec = sec[:sec.index("\n### ")]
    items = [ln for ln in sec.splitlines() if ln.startswith("- **")]
    assert len(items) == len(ICAO_DEPARTURES) == 5
    for phrase in ("Amplitudes", "Drives at once", "Tolerance",
                   "Tests 7 and 8 equal tests 1 and 2", "Sensor included",
                   "−0.050 dB and +0.24°", "−0.010 dB and +0.05°"):
        assert phrase in sec, phrase


def test_the_module_docstring_puts_heave_with_the_translations():
    doc = " ".join(omct.__doc__.split())
    assert "heave" in GROUPS["translation"] and "heave" not in GROUPS["rotation"]
    assert "the rotation group (pitch, roll, yaw drives: tests 1, 2, 3, 7, 8)" in doc
    assert "the translation group (surge, sway, heave: 4, 5, 6, 9, 10)" in doc


def test_tests_7_and_8_equal_tests_1_and_2_with_the_imu_at_the_centre():
    c = _chain()
    w = np.array(OMCT_OMEGA_RAD_S)
    for a, b in ((6, 0), (7, 1)):
        r = c.predict(TESTS[a], w) / c.predict(TESTS[b], w)
        assert np.max(np.abs(r - 1)) < 3e-16, TESTS[a].name  # docs/cueing.md


@pytest.mark.slow
def test_roll_driven_beside_pitch_and_yaw_departs_by_the_documented_amount():
    """Noise-free (ideal sensor, 100 Hz, full timing): at 0.1-0.63 rad/s roll is off the
    prediction by at worst -0.050 dB and +0.24 deg driven with pitch and yaw, -0.010 dB and
    +0.05 deg alone; above 3.9 rad/s both read the same (the discretisation's own)."""
    c = _chain("ideal")
    plan = plan_omct(c, OMCT_OMEGA_RAD_S, FULL_TIMING)
    amps = copy.deepcopy(plan.amplitudes)
    for d in ("pitch", "yaw"):
        amps["rotation"][d] = [0.0] * len(plan.omegas)
    alone = OmctPlan(plan.omegas, amps, plan.timing)
    worst = {}
    for name, p in (("together", plan), ("alone", alone)):
        veh, cab = simulate_chain(c, p.motion("rotation"), 100.0)
        lines = reduce_run(veh, cab, p, "rotation", 0.0, c, [TESTS[1]])["roll"]
        low = [ln for ln in lines if ln.omega_rad_s < 0.7]
        worst[name] = (min(ln.d_gain_db for ln in low), max(ln.d_phase_deg for ln in low))
        worst[name + " high"] = [ln.d_gain_db for ln in lines if ln.omega_rad_s > 3.9]
    assert worst["together"] == pytest.approx((-0.050, 0.24), abs=0.006)
    assert worst["alone"] == pytest.approx((-0.010, 0.05), abs=0.006)
    assert worst["together high"] == pytest.approx(worst["alone high"], abs=0.005)
