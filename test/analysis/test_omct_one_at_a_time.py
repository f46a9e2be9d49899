"""``omct --one-at-a-time`` (issue 26): each test driven alone, at the amplitudes of the
user's file where it gives them (``--amplitudes``), else the project's, labelled; the
report, the terminal and the JSON name the drive and the departures that remain for it.

The roll cross-coupling of the grouped drive is checked against theory: driven alone, the
only nonlinearity left in test 2 is the tilt coordination's ``asin(K LP(g sin roll) / g)``,
whose describing function at amplitude ``A`` scales the tilt path by
``1 - (A^2 / 8) (1 - |K LP|^2)`` (``sin`` takes ``A^2 / 8`` off the fundamental, ``asin``
gives back ``|K LP|^2`` of it); the cabin's roll over the vehicle's is then the linear
prediction times ``1 - eps K LP / W_roll,roll``."""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from stewart_emulator.analysis.omct import (
    FULL_TIMING, ICAO_DEPARTURES, OMCT_OMEGA_RAD_S, QUICK_TIMING, TESTS, CueingChain,
    _tilt_response, plan_omct)
from stewart_emulator.analysis.omct import test_by_name as by_name
from stewart_emulator.analysis.omct_plan import (
    DEPARTURE_TITLES, load_amplitudes, plan_one_at_a_time, run_length_s)
from stewart_emulator.cli.main import main as cli
from stewart_emulator.core.cueing import load_washout
from stewart_emulator.core.scenario import load_scenario
from stewart_emulator.errors import ConfigError
from stewart_emulator.resources import config_path

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cueing.md"
#: The demo chain with an ideal sensor (no noise, no sensor dynamics), at 100 Hz.
IDEAL = """name: ideal
model: {model}
rate_hz: 100
command_rate_hz: 100
host: srs
imu: {{profile: ideal, rate_hz: 100, seed: 1}}
signals:
  - {{type: multisine, dof: pitch, period_s: 10.0, n_periods: 4, fade_s: 2.0}}
"""


def _demo_chain() -> CueingChain:
    sc = load_scenario(config_path("scenarios", "default.yaml"))
    return CueingChain(load_washout("mpi_table1"), sc.model, sc.host, sc.imu)


def _dry(tmp_path, name, *argv, capsys=None):
    out = tmp_path / name
    rc = cli(["omct", "--dry-run", "--out", str(out), "--json", str(out / "r.json"), *argv])
    err = capsys.readouterr().err if capsys else ""
    return rc, out, err


@pytest.fixture(scope="module")
def roll_low(tmp_path_factory):
    """Roll at 0.1-0.63 rad/s, full timing, noise-free: grouped and one at a time."""
    d = tmp_path_factory.mktemp("omct_oat")
    sc = d / "ideal.yaml"
    sc.write_text(IDEAL.format(model=config_path("models", "mpi_reduced_fb5.yaml")))
    out = {}
    for mode, extra in (("grouped", []), ("one", ["--one-at-a-time"])):
        o = d / mode
        assert cli(["omct", str(sc), "--dry-run", "--omega-max", "0.7", "--tests", "roll",
                    "--out", str(o), "--json", str(o / "r.json"), *extra]) == 0
        out[mode] = (json.loads((o / "r.json").read_text()),
                     (o / "report" / "index.html").read_text())
    return out


def _theory(omega: float, amplitude: float) -> complex:
    """Roll driven alone: the measured over the linear prediction (the module docstring)."""
    wo = load_washout("mpi_table1")
    f = np.array([omega / (2 * np.pi)])
    lt = _tilt_response(wo, f)[0][1, 3]  # K LP(s), vehicle roll -> tilt roll
    w_rr = wo.frequency_response(f)[0][3, 3]
    eps = amplitude**2 / 8 * (1 - abs(lt) ** 2)
    return complex(1 - eps * lt / w_rr)


def test_one_at_a_time_removes_the_roll_cross_coupling(roll_low):
    one, grouped = roll_low["one"][0]["tests"]["roll"], roll_low["grouped"][0]["tests"]["roll"]
    assert [ln["omega_rad_s"] for ln in one] == pytest.approx(OMCT_OMEGA_RAD_S[:5])
    for ln, lg in zip(one, grouped):
        r = _theory(ln["omega_rad_s"], ln["amplitude"])
        # alone: the describing function of the tilt's asin(sin) and nothing else
        assert ln["d_gain_db"] == pytest.approx(20 * np.log10(abs(r)), abs=0.002)
        assert ln["d_phase_deg"] == pytest.approx(np.degrees(np.angle(r)), abs=0.01)
        assert abs(ln["d_gain_db"]) < 0.011 and abs(ln["d_phase_deg"]) < 0.06  # docs
        assert lg["amplitude"] == ln["amplitude"]  # the same drive, with or without others
    # grouped: pitch and yaw driven at once move roll well beyond that (docs: -0.050 dB,
    # +0.24 deg at worst); one at a time, the departure is gone
    worst_g = min(ln["d_gain_db"] for ln in grouped)
    worst_p = max(ln["d_phase_deg"] for ln in grouped)
    assert worst_g == pytest.approx(-0.050, abs=0.006)
    assert worst_p == pytest.approx(0.24, abs=0.03)
    assert min(ln["d_gain_db"] for ln in one) > worst_g + 0.03


def test_the_json_and_the_report_name_the_drive_and_what_remains(roll_low):
    for mode, (doc, page) in roll_low.items():
        drive = doc["drive"]
        titles = [d["title"] for d in drive["departures"]]
        assert drive["one_at_a_time"] is (mode == "one")
        assert drive["mode"] == ("one at a time" if mode == "one" else "grouped")
        assert drive["amplitude_sources"] == {"roll": "project default"}
        assert drive["amplitude_file"] is None
        assert ("Drives at once" in titles) is (mode == "grouped")
        assert [t for t in DEPARTURE_TITLES if t != "Drives at once"] == [
            t for t in titles if t != "Drives at once"]
        assert "project's per-chain amplitudes" in drive["description"]
        head = page[:page.index("<img")]
        assert html.escape(drive["description"]) in head
        for d in drive["departures"]:
            assert html.escape(d["text"]) in head and f"<b>{d['title']}</b>" in head
        assert (html.escape(ICAO_DEPARTURES[1]) in head) is (mode == "grouped")
    one_head = roll_low["one"][1]
    assert "drive: one test at a time: one recording per test (1)" in one_head
    assert "Departures from ICAO 9625</b> that remain for this drive (one at a time" in one_head


def test_the_terminal_names_the_drive(tmp_path, capsys):
    rc, _, err = _dry(tmp_path, "o", "--quick", "--rate-hz", "100", "--omega-min", "10",
                      "--tests", "yaw", "--one-at-a-time", capsys=capsys)
    assert rc == 0
    lines = err.splitlines()
    drive = next(ln for ln in lines if ln.startswith("drive: "))
    assert drive.startswith("drive: one test at a time") and "for every test" in drive
    dep = next(ln for ln in lines if ln.startswith("departures from ICAO 9625 that remain"))
    assert "Amplitudes; Tolerance" in dep and "Drives at once" not in dep
    rc, _, err = _dry(tmp_path, "g", "--quick", "--rate-hz", "100", "--omega-min", "10",
                      "--tests", "yaw", capsys=capsys)
    assert rc == 0 and "drive: grouped: two recordings" in err
    assert "Amplitudes; Drives at once; Tolerance" in err


AMPS = """name: my amplitudes
source: an example (not ICAO 9625's tables)
tests:
  roll:                       # test 2: vehicle roll attitude, per frequency
    unit: deg
    omega_rad_s: [3.98, 6.31, 10.0, 15.85]
    amplitude:   [2.0, 1.5, 1.0, 0.5]
  3:                          # test 3: yaw, one value, as a rate
    unit: deg/s
    amplitude: 4.0
  sway SF -> roll:            # test 10: vehicle sway specific force
    unit: g
    amplitude: 0.05
"""


def test_an_amplitude_file_is_honoured(tmp_path, capsys):
    f = tmp_path / "amps.yaml"
    f.write_text(AMPS)
    rc, out, err = _dry(tmp_path, "o", "--quick", "--rate-hz", "100", "--omega-min", "3.9",
                        "--tests", "roll", "yaw", "sway", "10", "--one-at-a-time",
                        "--amplitudes", str(f), capsys=capsys)
    assert rc == 0 and "warning" not in err
    doc = json.loads((out / "r.json").read_text())
    w = np.array(OMCT_OMEGA_RAD_S[8:])
    got = {n: np.array([ln["amplitude"] for ln in doc["tests"][n]]) for n in doc["tests"]}
    assert set(got) == {"roll", "yaw", "sway", "sway SF -> roll"}
    np.testing.assert_allclose(got["roll"], np.radians([2.0, 1.5, 1.0, 0.5]), rtol=1e-12)
    np.testing.assert_allclose(got["yaw"], np.radians(4.0) / w, rtol=1e-12)
    np.testing.assert_allclose(got["sway SF -> roll"], 0.05 * 9.80665, rtol=1e-12)
    default = plan_omct(_demo_chain(), w, QUICK_TIMING).amplitudes["translation"]["sway"]
    np.testing.assert_allclose(got["sway"], default, rtol=1e-12)  # not in the file
    drive = doc["drive"]
    assert drive["amplitude_sources"] == {"roll": "file", "yaw": "file", "sway": "project default",
                                          "sway SF -> roll": "file"}
    assert drive["amplitude_file"] == {"name": "my amplitudes", "path": str(f),
                                       "source": "an example (not ICAO 9625's tables)"}
    amp = next(d["text"] for d in drive["departures"] if d["title"] == "Amplitudes")
    assert "Amplitudes of tests sway are chosen per chain" in amp
    assert "tests roll, yaw, sway SF -> roll are the user's file's" in amp
    page = (out / "report" / "index.html").read_text()
    assert "the user&#x27;s amplitude file &#x27;my amplitudes&#x27;" in page
    # the planned motion itself: one sinusoid per frequency at the file's amplitude
    plan, _ = plan_one_at_a_time(_demo_chain(), w, QUICK_TIMING, load_amplitudes(f),
                                 [by_name("roll")])
    assert list(plan.groups) == ["test2"] and plan.groups["test2"] == ("roll",)
    (track,) = plan.motion("test2").tracks
    np.testing.assert_allclose([s.amplitude for s in track], np.radians([2, 1.5, 1, 0.5]))
    assert [s.dof for s in track] == ["roll"] * 4


@pytest.mark.parametrize("text, argv, why", [
    ("tests: {roll: {unit: deg}}", [], "needs 'unit' and 'amplitude'"),
    ("tests: {roll: {unit: m/s^2, amplitude: 1}}", [], "unit 'm/s^2' is not one of rad"),
    ("tests: {surge: {unit: deg, amplitude: 1}}", [], "unit 'deg' is not one of m/s^2, g"),
    ("tests: {roll: {unit: deg, amplitude: -1}}", [], "must be a positive number"),
    ("tests: {roll: {unit: deg, amplitude: [1, 2]}}", [], "2 amplitudes without omega_rad_s"),
    ("tests: {roll: {unit: deg, amplitude: [1, 2], omega_rad_s: [1, 2, 3]}}", [],
     "2 amplitudes for 3 frequencies"),
    ("tests: {roll: {unit: deg, amplitude: 1, gain: 2}}", [], "unknown key 'gain'"),
    ("tests: {spin: {unit: deg, amplitude: 1}}", [], "unknown OMCT test 'spin'"),
    ("tests: [1, 2]", [], "need a 'tests' mapping"),
    ("tests: {roll: {unit: deg, amplitude: [1, 2], omega_rad_s: [3.98, 6.31]}}", [],
     "test 'roll' has no amplitude at 10 rad/s"),
    ("{unbalanced", [], "not valid YAML"),
    ("tests: {roll: {unit: deg, amplitude: 1}}", ["grouped"], "give --one-at-a-time too"),
])
def test_a_bad_amplitude_file_is_refused_in_one_line(text, argv, why, tmp_path, capsys):
    f = tmp_path / "amps.yaml"
    f.write_text(text)
    out = tmp_path / "o"
    mode = [] if argv == ["grouped"] else ["--one-at-a-time"]
    rc = cli(["omct", "--dry-run", "--quick", "--rate-hz", "100", "--omega-min", "3.9",
              "--out", str(out), *mode, "--amplitudes", str(f)])
    err = capsys.readouterr().err
    assert rc == 2 and why in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_load_amplitudes_units():
    t = by_name("pitch")
    from stewart_emulator.analysis.omct_plan import file_amplitude

    for unit, v, w, expect in (("rad", 0.1, 2.0, 0.1), ("deg", 3.0, 2.0, np.radians(3)),
                               ("rad/s", 0.4, 2.0, 0.2), ("deg/s^2", 8.0, 2.0,
                                                          np.radians(2.0))):
        assert file_amplitude({"unit": unit, "amplitude": np.array([v]),
                               "omega_rad_s": None}, t, w) == pytest.approx(expect)
    with pytest.raises(ConfigError, match="cannot read amplitudes"):
        load_amplitudes("/nonexistent/amps.yaml")


def test_help_gives_the_one_at_a_time_durations_as_planned(capsys):
    with pytest.raises(SystemExit):
        cli(["omct", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    c = _demo_chain()
    full, _ = plan_one_at_a_time(c, OMCT_OMEGA_RAD_S, FULL_TIMING)
    quick, _ = plan_one_at_a_time(c, OMCT_OMEGA_RAD_S, QUICK_TIMING)
    assert len(full.groups) == len(TESTS) == 10
    assert (f"as planned (not measured): {run_length_s(full, False) / 60:.1f} min"
            in text)
    assert f"{run_length_s(quick, False) / 60:.1f} min with --quick" in text
    assert f"{run_length_s(full, True) / 60:.1f} min with --sequential" in text


def test_the_docs_show_the_amplitude_format_and_the_drive():
    text = DOCS.read_text()
    sec = text[text.index("### The amplitude file"):]
    sec = sec[:sec.index("\n## ")]
    block = sec[sec.index("```yaml") + 7:]
    block = block[:block.index("```")]
    assert yaml.safe_load(block) == yaml.safe_load(AMPS)  # the tests' file is the docs'
    assert "--one-at-a-time" in text and "not available to this project" in text


def test_an_amplitude_beyond_table1_is_warned_of(tmp_path, capsys):
    f = tmp_path / "big.yaml"
    f.write_text("tests: {roll: {unit: deg, amplitude: 20}}")
    rc, _, err = _dry(tmp_path, "o", "--quick", "--rate-hz", "100", "--omega-min", "10",
                      "--tests", "roll", "--one-at-a-time", "--amplitudes", str(f),
                      capsys=capsys)
    assert rc in (0, 4)
    warn = [ln for ln in err.splitlines() if ln.startswith("warning: test roll at ")]
    assert len(warn) == 2 and "of Table 1: the chain limits there" in warn[0]


def test_a_recorded_one_at_a_time_run_reduces_as_it_was_planned(tmp_path, capsys):
    """The recordings (``test<N>``) and the drive come back from the run directory alone."""
    import types

    from stewart_emulator.analysis.omct import simulate_chain
    from stewart_emulator.io.bag import BagWriter
    from stewart_emulator.io.omct import save_run

    c = _demo_chain()
    plan, drive = plan_one_at_a_time(c, OMCT_OMEGA_RAD_S[9:], QUICK_TIMING,
                                     tests=[by_name("pitch"), by_name("7")])
    out, t0, groups = tmp_path / "run", 1.7e9, []
    for k, g in enumerate(plan.groups):
        veh, cab = simulate_chain(c, plan.motion(g), 100.0, seed=5 + k)
        ns, bag = f"/omct_{g}", out / f"bag_{g}"
        with BagWriter(bag) as w:
            for topic, s in ((f"{ns}/vehicle/imu", veh), (f"{ns}/stewart/imu/data", cab)):
                w.write_series(topic, "sensor_msgs/msg/Imu",
                               np.round((s.t_s + t0) * 1e9).astype(np.int64), s.values, "imu")
        groups.append(types.SimpleNamespace(group=g, bag=bag, namespace=ns, start_s=t0,
                                            wall_s=0.0, counters={}))
    save_run(out, c, plan, groups, {"drive": drive.to_dict()})
    assert cli(["omct", "--reduce", str(out), "--json", str(out / "r.json")]) == 0
    doc = json.loads((out / "r.json").read_text())
    assert list(doc["tests"]) == ["pitch", "pitch -> surge SF"]
    assert doc["drive"]["mode"] == "one at a time"
    assert "drive: one test at a time: one recording per test (2)" in capsys.readouterr().err
