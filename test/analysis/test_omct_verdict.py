"""The OMCT's verdict (issue 26): boundaries decide with the acceptance -- the verdict line,
the summary, the JSON and the exit code -- and the exit code follows the acceptance without
them.  A recorded run is made without ROS (the chain simulated, its IMU series written to
MCAP bags as the pipeline records them, ``save_run``) and reduced by ``omct --reduce``, once
as recorded and once with the cabin's roll rate 1.4 times too large (a wrong chain)."""

from __future__ import annotations

import json
import math
import types
from pathlib import Path

import numpy as np
import pytest
import yaml

from stewart_emulator.analysis.omct import (
    GROUPS, OMCT_OMEGA_RAD_S, QUICK_TIMING, TESTS, CueingChain, load_boundaries, plan_omct,
    simulate_chain)
from stewart_emulator.cli.main import main as cli
from stewart_emulator.cli.omct import EXIT_FAILS
from stewart_emulator.core.cueing import load_washout
from stewart_emulator.core.imu import host_model, profile
from stewart_emulator.core.model import Model
from stewart_emulator.errors import ConfigError
from stewart_emulator.resources import config_path

RATE_HZ = 100.0
OMEGAS = OMCT_OMEGA_RAD_S[8:]  # 3.98 .. 15.85 rad/s (the pipeline test's cut)
T0_S = 1.7e9  # the recording's clock (the motion's t = 0)


def _chain() -> CueingChain:
    return CueingChain(load_washout("mpi_table1"),
                       Model.load(config_path("models", "mpi_reduced_fb5.yaml")),
                       host_model("srs"), profile("mpi_imu"))


def _record(out, roll_scale: float = 1.0):
    """A run directory as ``omct`` records one: bags per group and ``omct_run.json``."""
    from stewart_emulator.io.bag import BagWriter
    from stewart_emulator.io.omct import save_run

    c = _chain()
    plan = plan_omct(c, OMEGAS, QUICK_TIMING)
    groups = []
    for k, g in enumerate(GROUPS):
        veh, cab = simulate_chain(c, plan.motion(g), RATE_HZ, seed=11 + k)
        cab_v = cab.values.copy()
        cab_v[:, 3] *= roll_scale  # the cabin IMU's roll rate
        ns, bag = f"/omct_{g}", out / f"bag_{g}"
        with BagWriter(bag) as w:
            for topic, t, v in ((f"{ns}/vehicle/imu", veh.t_s, veh.values),
                                (f"{ns}/stewart/imu/data", cab.t_s, cab_v)):
                stamps = np.round((t + T0_S) * 1e9).astype(np.int64)
                w.write_series(topic, "sensor_msgs/msg/Imu", stamps, v, "imu")
        groups.append(types.SimpleNamespace(group=g, bag=bag, namespace=ns, start_s=T0_S,
                                            wall_s=0.0, counters={}))
    save_run(out, c, plan, groups, {"test": "recorded without ROS (test_omct_verdict)"})
    return out


@pytest.fixture(scope="module")
def right_run(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("omct_right"))


@pytest.fixture(scope="module")
def wrong_run(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("omct_wrong"), roll_scale=1.4)


@pytest.fixture(scope="module")
def right_result(right_run):
    from stewart_emulator.io.omct import reduce_recording

    return reduce_recording(right_run)


def _bounds_around(result, path, names=None, gain_db=1.0, phase_deg=10.0, shift=None):
    """A boundary file around the prediction of ``result`` (unwrapped phase), ``shift``
    ``{test: (d gain dB, d phase deg)}`` moving a test's band off it."""
    tests = {}
    for name, lines in result.lines.items():
        if names is not None and name not in names:
            continue
        w = [ln.omega_rad_s for ln in lines]
        g = [20 * math.log10(abs(ln.predicted)) for ln in lines]
        ph = [ln.predicted_phase_deg for ln in lines]
        dg, dp = (shift or {}).get(name, (0.0, 0.0))
        # the band: the width asked for beyond 3 times each line's own 95 % interval
        wg = [gain_db + min(3 * ln.gain_half_width_db, 40.0) for ln in lines]
        wp = [phase_deg + min(3 * ln.phase_half_width_deg, 90.0) for ln in lines]
        tests[name] = {"omega_rad_s": [round(x, 3) for x in w],
                       "gain_lo_db": [x + dg - d for x, d in zip(g, wg)],
                       "gain_hi_db": [x + dg + d for x, d in zip(g, wg)],
                       "phase_lo_deg": [x + dp - d for x, d in zip(ph, wp)],
                       "phase_hi_deg": [x + dp + d for x, d in zip(ph, wp)]}
    path.write_text(yaml.safe_dump({"name": "test band", "source": "the prediction +-",
                                    "tests": tests}))
    return path


def _reduce(run_dir, tmp_path, *extra):
    js = tmp_path / "omct.json"
    rc = cli(["omct", "--reduce", str(run_dir), "--json", str(js), *extra])
    return rc, json.loads(js.read_text())


def test_without_boundaries_the_exit_code_follows_the_acceptance(right_run, wrong_run,
                                                                 tmp_path, capsys):
    rc, doc = _reduce(right_run, tmp_path)
    err = capsys.readouterr().err
    assert rc == 0 and doc["passes"] and doc["all_agree"] and doc["boundaries"] is None
    assert doc["failures"] == [] and "OMCT passes" in err and "no boundaries given" in err
    rc, doc = _reduce(wrong_run, tmp_path)
    err = capsys.readouterr().err
    assert rc == EXIT_FAILS == 4 and not doc["passes"] and not doc["all_agree"]
    last = err.strip().splitlines()[-1]  # the one reason line
    assert last.startswith("OMCT FAILS: acceptance FAILS") and "roll at" in last
    assert len(doc["failures"]) == 1 and "Traceback" not in err


def test_boundaries_decide_the_verdict_summary_json_and_exit_code(right_run, right_result,
                                                                   tmp_path, capsys):
    good = _bounds_around(right_result, tmp_path / "good.yaml")
    rc, doc = _reduce(right_run, tmp_path, "--boundaries", str(good))
    err = capsys.readouterr().err
    assert rc == 0 and doc["passes"], doc["failures"]
    b = doc["boundaries"]
    assert b["inside"] and b["lines_outside"] == 0 and b["lines_covered"] == 40
    assert "all 40 lines they cover inside" in err.strip().splitlines()[-1]
    line = doc["tests"]["pitch"][0]["boundaries"]
    assert line["inside"] and 0 < line["gain_margin_db"] <= 1.5
    assert 0 < line["phase_margin_deg"] <= 15.0 and line["outside"] is None
    assert all(row["inside boundaries"] == "4 of 4" for row in doc["summary"])
    assert "boundaries: 4 of 4 inside" in err

    # the pitch band 4 dB above the prediction: 4 lines outside, by 1.5 dB or more
    bad = _bounds_around(right_result, tmp_path / "bad.yaml", shift={"pitch": (4.0, 0.0)})
    rc, doc = _reduce(right_run, tmp_path, "--boundaries", str(bad))
    err = capsys.readouterr().err
    assert rc == EXIT_FAILS and not doc["passes"] and doc["all_agree"]
    b = doc["boundaries"]
    assert not b["inside"] and b["lines_outside"] == 4 and b["lines_covered"] == 40
    pitch = [ln["boundaries"] for ln in doc["tests"]["pitch"]]
    assert all(not p["inside"] and p["gain_margin_db"] < -1.5 for p in pitch)
    assert all("below its lower bound" in p["outside"] for p in pitch)
    assert [r["inside boundaries"] for r in doc["summary"]][:2] == ["0 of 4", "4 of 4"]
    last = err.strip().splitlines()[-1]
    assert last.startswith("OMCT FAILS: boundaries 'test band': 4 of the 40 lines")
    assert "pitch at 3.98 rad/s (gain" in last and "acceptance FAILS" not in last
    assert "boundaries: 0 of 4 inside" in err

    # the report says the same
    page = (right_run / "report" / "index.html").read_text()
    assert "OMCT FAILS" in page and "inside boundaries" in page


def test_a_wrong_chain_fails_with_both_reasons(wrong_run, right_result, tmp_path, capsys):
    tight = _bounds_around(right_result, tmp_path / "tight.yaml", names={"roll"}, gain_db=1.0)
    rc, doc = _reduce(wrong_run, tmp_path, "--boundaries", str(tight))
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == EXIT_FAILS and len(doc["failures"]) == 2
    assert "acceptance FAILS" in last and "boundaries 'test band': 4 of the 4" in last
    assert doc["boundaries"]["lines_covered"] == 4  # roll alone: the others not covered
    assert [r["inside boundaries"] for r in doc["summary"]][2] == "not covered"


def test_boundaries_covering_no_line_fail(right_result, tmp_path):
    p = tmp_path / "low.yaml"
    p.write_text(yaml.safe_dump({"tests": {"pitch": {
        "omega_rad_s": [0.1, 1.0], "gain_lo_db": [-3, -3], "gain_hi_db": [3, 3]}}}))
    res = right_result.with_boundaries(load_boundaries(p))
    assert not res.ok and res.inside_boundaries is False
    assert "cover none of the measured lines" in res.verdict()


def test_the_boundary_file_is_read_or_refused_in_one_line(tmp_path):
    def load(doc):
        p = tmp_path / "b.yaml"
        p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
        return load_boundaries(p)

    b = load({"name": "n", "tests": {"9": {"omega_rad_s": [1, 2], "phase_lo_deg": [-200, -250],
                                           "phase_hi_deg": [-150, -190]}}})
    assert list(b["tests"]) == ["surge SF -> pitch"]  # a number names its test
    for doc, why in (({"tests": {"ptch": {"omega_rad_s": [1], "gain_lo_db": [0]}}}, "unknown"),
                     ({"tests": {"pitch": {"omega_rad_s": [2, 1], "gain_lo_db": [0, 0]}}},
                      "increasing"),
                     ({"tests": {"pitch": {"omega_rad_s": [1, 2]}}}, "no bound"),
                     ({"tests": {"pitch": {"omega_rad_s": [1, 2], "gain_lo_db": [0]}}},
                      "2 values"),
                     ({"tests": {"pitch": {"omega_rad_s": [1], "gain_lo_db": [1],
                                           "gain_hi_db": [0]}}}, "above"),
                     ({"tests": {"pitch": {"omega_rad_s": [1], "gain_lo": [1]}}}, "unknown key"),
                     ({"tests": {"pitch": {"omega_rad_s": [1], "gain_lo_db": ["x"]}}},
                      "numbers"),
                     ("tests: [", "YAML"), ({"name": "x"}, "'tests'")):
        with pytest.raises(ConfigError, match=why) as e:
            load(doc)
        assert "\n" not in str(e.value)


def test_cli_refuses_a_bad_boundary_file_before_running(tmp_path, capsys):
    p = tmp_path / "b.yaml"
    p.write_text(yaml.safe_dump({"tests": {"ptch": {"omega_rad_s": [1], "gain_lo_db": [0]}}}))
    assert cli(["omct", "--dry-run", "--boundaries", str(p)]) == 2
    err = capsys.readouterr().err
    assert "unknown OMCT test 'ptch'" in err and len(err.strip().splitlines()) == 1


def test_help_names_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        cli(["omct", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "4 it fails" in out and "0 the OMCT passes" in out and "docs/cueing.md" in out
    assert len(TESTS) == 10


def _doc_boundaries(tmp_path):
    """The worked example of docs/cueing.md (its YAML block under 'The boundary file')."""
    text = (Path(__file__).resolve().parents[2] / "docs" / "cueing.md").read_text()
    section = text[text.index("### The boundary file"):]
    block = section[section.index("```yaml\n") + 8:]
    p = tmp_path / "demo_band.yaml"
    p.write_text(block[:block.index("```")])
    return p


def test_the_documented_boundary_example_judges_the_demo_chain_inside(tmp_path, capsys):
    p = _doc_boundaries(tmp_path)
    js = tmp_path / "o.json"
    rc = cli(["omct", "--dry-run", "--quick", "--rate-hz", "100", "--out", str(tmp_path / "o"),
              "--boundaries", str(p), "--json", str(js)])
    doc = json.loads(js.read_text())
    assert rc == 0, doc["failures"]
    assert doc["boundaries"]["lines_covered"] == 17 and doc["boundaries"]["inside"]
    t9 = [ln["boundaries"] for ln in doc["tests"]["surge SF -> pitch"] if ln["omega_rad_s"] > 6]
    assert [b["phase_bounds_deg"][0] for b in t9] == pytest.approx([-227, -261, -305], abs=0.5)
    assert "not covered" in capsys.readouterr().err
