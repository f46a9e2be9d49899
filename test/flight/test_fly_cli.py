"""``stewart-emulator fly`` and ``cues`` at the edges: the shipped scripts listed, a bad
script or flight file one line and exit 2 before anything runs, ``cues`` on a bag without a
vehicle input one line and exit 2."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from stewart_emulator.cli.main import main  # noqa: E402
from stewart_emulator.io.bag import BagWriter  # noqa: E402


def test_list_names_the_shipped_scripts(capsys):
    assert main(["fly", "--list"]) == 0
    names = capsys.readouterr().out.split()
    assert {"c1723", "737_cruise_steady_turn", "rudder_kick"} <= set(names)


@pytest.mark.parametrize("argv, words", [
    (["no_such_script"], "no JSBSim script"),
    (["c1723", "--aircraft", "no_such_plane"], "no JSBSim aircraft"),
    (["rudder_kick", "--start-s", "30"], "beyond the end"),
    (["c1723", "--cueing", "no_such_preset"], "no_such_preset"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    assert main(["fly", *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert words in err[-1] and err[-1].startswith("stewart-emulator fly: error:")
    assert not (tmp_path / "out" / "bag").exists()


def test_a_flight_file_needs_its_flight_mapping(tmp_path, capsys):
    bad = tmp_path / "f.yaml"
    bad.write_text("model: models/mpi_reduced_fb5.yaml\n")
    assert main(["fly", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "flight:" in capsys.readouterr().err


def test_cues_needs_a_vehicle_input(tmp_path, capsys):
    bag = tmp_path / "bag"
    stamps = 1_700_000_000_000_000_000 + np.arange(20, dtype=np.int64) * 10_000_000
    with BagWriter(bag) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", stamps,
                       np.zeros((20, 6)), "platform_neutral")
    assert main(["cues", str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/vehicle/imu" in err[0]


def test_a_flight_file_gives_the_flight_and_the_chain(tmp_path):
    import argparse

    from stewart_emulator.cli.fly import configure, flight_from_args

    f = tmp_path / "flight.yaml"
    f.write_text("name: kick\nmodel: models/mpi_reduced_fb5.yaml\nrate_hz: 200\n"
                 "command_rate_hz: 200\nimu: {profile: ideal, rate_hz: 200}\n"
                 "cueing: mpi_jsbsim_flights\nhold_s: 2.5\n"
                 "flight: {script: rudder_kick, start_s: 0.5, duration_s: 6}\n")
    p = argparse.ArgumentParser()
    configure(p)
    cfg, hold, sc = flight_from_args(p.parse_args([str(f), "--duration-s", "4"]))
    assert (cfg.script, cfg.start_s, cfg.duration_s, hold) == ("rudder_kick", 0.5, 4.0, 2.5)
    assert sc.rate_hz == 200 and sc.imu.name == "ideal" and sc.cueing.name == "mpi_jsbsim_flights"
    cfg, hold, sc = flight_from_args(p.parse_args(["c1723", "--rate-hz", "100",
                                                   "--cueing", "mpi_table1"]))
    assert cfg.script == "c1723" and hold == 5.0 and sc.command_rate_hz == 100.0


def test_a_scenario_without_signals_and_set_properties(tmp_path, capsys):
    """``--scenario`` gives the chain alone (a flight replaces its signals); ``--set`` adds
    JSBSim properties to a flight file's own, the command line winning; a malformed one is
    one line and exit 2."""
    import argparse

    from stewart_emulator.cli.fly import configure, flight_from_args

    sc_file = tmp_path / "host15.yaml"
    sc_file.write_text("name: host15\nmodel: models/mpi_reduced_fb5.yaml\nrate_hz: 200\n"
                       "command_rate_hz: 200\nhost:\n  name: late\n  blocks:\n"
                       "    - {effect: delay, tau_s: 0.0365}\n"
                       "imu: {profile: mpi_imu, rate_hz: 200}\n")
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "mpi_reduced_fb5.yaml").write_text(
        "name: m\nblocks:\n  - {effect: delay, tau_s: 0.035}\n")
    p = argparse.ArgumentParser()
    configure(p)
    cfg, _, sc = flight_from_args(p.parse_args([
        "c1722", "--scenario", str(sc_file), "--set", "atmosphere/turb-type=3",
        "--set", "atmosphere/turbulence/milspec/severity=2"]))
    assert sc.host.name == "late" and sc.rate_hz == 200
    assert cfg.properties == (("atmosphere/turb-type", 3.0),
                              ("atmosphere/turbulence/milspec/severity", 2.0))
    f = tmp_path / "flight.yaml"
    f.write_text("flight: {script: c1722, properties: {atmosphere/turb-type: 3, "
                 "atmosphere/turbulence/milspec/severity: 4}}\n")
    cfg, _, _ = flight_from_args(p.parse_args(
        [str(f), "--set", "atmosphere/turbulence/milspec/severity=1"]))
    assert dict(cfg.properties) == {"atmosphere/turb-type": 3.0,
                                    "atmosphere/turbulence/milspec/severity": 1.0}
    for bad, words in ((["--set", "atmosphere/turb-type"], "is not NAME=VALUE"),
                       (["--set", "atmosphere/turb-type=strong"], "is not a number"),
                       (["--set", "atmosphere/no_such=1"], "no JSBSim property")):
        assert main(["fly", "c1722", *bad, "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert words in err[-1], err
    assert not (tmp_path / "out" / "bag").exists()
