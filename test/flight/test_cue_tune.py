"""The washout tuned on flights (analysis/cue_tune.py, ``stewart-emulator cueing tune``):
the fit lowers the cost of its flights and stays inside Table 1, the constraint catches a
washout that leaves it, the preset written reads back, and the shipped preset
(``config/cueing/mpi_jsbsim_flights.yaml``) beats ``mpi_table1`` on the flights it was not
tuned on while clipping nothing.  Real JSBSim, the chain simulated without ROS."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from stewart_emulator.analysis.cue_tune import (  # noqa: E402
    TUNED, FlightSpec, apply, current, judge, record_flight, simulate, violation)
from stewart_emulator.analysis.omct import CueingChain  # noqa: E402
from stewart_emulator.cli.main import main  # noqa: E402
from stewart_emulator.core.cueing import load_washout  # noqa: E402
from stewart_emulator.core.scenario import load_scenario  # noqa: E402
from stewart_emulator.resources import config_path  # noqa: E402

#: How the shipped preset was made (its header says so): tuned on these ...
SHIPPED_TRAIN = ("c1723:12:20", "rudder_kick:0.5:12", "T37:5:40")
#: ... and judged on these.
SHIPPED_HOLDOUT = ("c1722:5:60", "Concorde_rotate_test:0:40", "737_cruise_steady_turn:6:10")


@pytest.fixture(scope="module")
def chain():
    sc = load_scenario(config_path("scenarios", "default.yaml"))
    return CueingChain(load_washout("mpi_table1"), sc.model, sc.host, sc.imu)


def test_a_flight_record_holds_its_first_state_then_flies():
    rec = record_flight(FlightSpec("rudder_kick", 0.5, 4.0, hold_s=2.0))
    v = rec.vehicle
    assert rec.window_s[0] == pytest.approx(2.0, abs=0.01)
    assert rec.window_s[1] - rec.window_s[0] == pytest.approx(4.0, abs=0.01)
    held = v.t_s < rec.window_s[0]
    np.testing.assert_array_equal(v.values[held], np.repeat(v.values[:1], held.sum(), 0))
    assert np.ptp(v.column("accel_y_m_s2")[~held]) > 1.0  # the kick moves it sideways


def test_the_constraint_catches_a_washout_beyond_table1(chain):
    rec = record_flight(FlightSpec("rudder_kick", 0.5, 8.0, hold_s=2.0))
    wild = apply(chain.washout, {k: (1.0 if k.endswith("gain") else lo)
                                 for k, _, _, _, lo, _ in TUNED}, "wild")
    run = simulate(dataclasses.replace(chain, washout=wild), rec)
    assert violation(run, 0.1) > 0
    assert not judge(wild, chain, [rec]).inside
    assert judge(chain.washout, chain, [rec]).inside  # mpi_table1 is inside here


def test_tuning_lowers_the_cost_and_writes_a_preset_that_reads_back(tmp_path, capsys):
    out, js = tmp_path / "t.yaml", tmp_path / "t.json"
    assert main(["cueing", "tune", "--flight", "rudder_kick:0.5:6", "--holdout",
                 "c1723:12:8", "--hold-s", "2", "--max-evals", "30", "--out", str(out),
                 "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    before, after = doc["train"]["before"], doc["train"]["after"]
    assert after["cost"] < before["cost"] and after["inside"]
    assert doc["values"] != doc["start"]
    tuned = load_washout(str(out))
    assert current(tuned) == pytest.approx(doc["values"])
    assert "rudder_kick:0.5:6" in tuned.source and "c1723:12:8" in tuned.source
    assert set(doc["omct"]) == {"omega_rad_s", "mpi_table1", "t"}
    err = capsys.readouterr().err
    assert "held out" in err and "OMCT of the two chains" in err


def test_the_shipped_preset_beats_mpi_table1_where_it_was_not_tuned(chain):
    shipped = load_washout("mpi_jsbsim_flights")
    for spec in (*SHIPPED_TRAIN, *SHIPPED_HOLDOUT):
        assert spec in shipped.source  # labelled with exactly how it was made
    holdout = [record_flight(FlightSpec.parse(s)) for s in SHIPPED_HOLDOUT]
    base, tuned = judge(chain.washout, chain, holdout), judge(shipped, chain, holdout)
    assert tuned.inside  # clips nothing, inside Table 1 with the margin
    assert tuned.cost < base.cost
    for label, f in tuned.flights.items():
        assert f["clipped_ticks"] == 0 and f["beyond_table1_ticks"] == 0, label
