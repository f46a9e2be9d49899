"""``omct``'s help and its start (issue 26): durations as measured or as the plan makes them,
the domain id checked against what Fast DDS accepts (0..232) before anything runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stewart_emulator.cli.main import main as cli
from stewart_emulator.errors import ConfigError


def _help(capsys) -> str:
    with pytest.raises(SystemExit):
        cli(["omct", "--help"])
    return " ".join(capsys.readouterr().out.split())


def test_check_domain_id_accepts_what_fast_dds_accepts():
    from stewart_emulator.ros.domain import MAX_DOMAIN_ID, check_domain_id, environment_domain_id

    assert MAX_DOMAIN_ID == 232
    assert [check_domain_id(v) for v in (0, 232, "17", " 5 ", 3.0)] == [0, 232, 17, 5, 3]
    for bad, why in ((233, "out of range"), (-1, "out of range"), ("300", "out of range"),
                     ("x", "whole number"), (1.5, "whole number"), (True, "whole number"),
                     (None, "whole number"), ("", "whole number")):
        with pytest.raises(ConfigError, match=why) as e:
            check_domain_id(bad)
        assert "\n" not in str(e.value) and "0..232" in str(e.value)
    with pytest.raises(ConfigError, match="port number is too high"):
        check_domain_id(233)
    assert environment_domain_id({}) is None
    assert environment_domain_id({"ROS_DOMAIN_ID": ""}) is None
    assert environment_domain_id({"ROS_DOMAIN_ID": "42"}) == 42
    with pytest.raises(ConfigError, match="^ROS_DOMAIN_ID 300 is out of range"):
        environment_domain_id({"ROS_DOMAIN_ID": "300"})


def test_domain_module_imports_no_rclpy():
    import subprocess
    import sys

    code = ("import sys, stewart_emulator.ros.domain\n"
            "print(any(k.split('.')[0] == 'rclpy' for k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


@pytest.fixture
def no_recording(monkeypatch):
    """A refused start must never reach the real pipeline (it would run for minutes)."""
    import stewart_emulator.cli.omct as omct_cli

    def refuse(*a, **k):
        raise AssertionError("the OMCT started recording")

    monkeypatch.setattr(omct_cli, "_record", refuse)


@pytest.mark.parametrize("argv, env, why", [
    (["--domain-id", "233"], None, "--domain-id 233 is out of range: Fast DDS accepts 0..232"),
    (["--domain-id", "-3", "--dry-run"], None, "--domain-id -3 is out of range"),
    (["--domain-id", "seven"], None, "--domain-id must be a whole number 0..232"),
    ([], "300", "ROS_DOMAIN_ID 300 is out of range"),
])
def test_a_refused_domain_id_is_one_line_before_anything_runs(argv, env, why, tmp_path,
                                                              monkeypatch, no_recording,
                                                              capsys):
    if env is not None:
        monkeypatch.setenv("ROS_DOMAIN_ID", env)
    out = tmp_path / "run"
    assert cli(["omct", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert why in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_bad_environment_domain_does_not_stop_a_dry_run(tmp_path, monkeypatch, capsys):
    """A dry run and a reduction make no DDS participant: ROS_DOMAIN_ID is not theirs."""
    monkeypatch.setenv("ROS_DOMAIN_ID", "300")
    assert cli(["omct", "--reduce", str(tmp_path)]) == 2  # for its own reason
    assert "no OMCT run" in capsys.readouterr().err


def test_help_durations_are_the_measured_and_the_planned_ones(capsys):
    """The help's figures: the full test's measured wall time (docs/cueing.md) and the
    motion lengths the plan gives (what a run lasts in real time, plus lead and tail)."""
    from stewart_emulator.analysis.omct import (
        FULL_TIMING, GROUPS, OMCT_OMEGA_RAD_S, QUICK_TIMING, CueingChain, plan_omct)
    from stewart_emulator.core.cueing import load_washout
    from stewart_emulator.core.scenario import load_scenario
    from stewart_emulator.resources import config_path

    text = _help(capsys)
    sc = load_scenario(config_path("scenarios", "default.yaml"))
    c = CueingChain(load_washout("mpi_table1"), sc.model, sc.host, sc.imu)

    def per_group_s(omegas, timing):
        p = plan_omct(c, omegas, timing)
        d = {p.duration_s(g) for g in GROUPS}
        assert len(d) == 1  # both groups equally long
        return d.pop()

    full = per_group_s(OMCT_OMEGA_RAD_S, FULL_TIMING)
    quick = per_group_s(OMCT_OMEGA_RAD_S, QUICK_TIMING)
    cut = per_group_s([w for w in OMCT_OMEGA_RAD_S if w >= 3.9], QUICK_TIMING)
    assert f"its motion {full / 60:.1f} min per group" in text
    assert f"{2 * full / 60:.0f} min with --sequential" in text
    assert f"the motion lasts {quick / 60:.1f} min over the 12 frequencies" in text
    assert f"({2 * quick / 60:.0f} min with --sequential)" in text
    assert f"{cut + sc.lead_s + sc.tail_s:.0f} s with --omega-min 3.9" in text
    measured = re.search(r"measured (\d+) min (\d+) s with the groups at once", text)
    docs = (Path(__file__).resolve().parents[2] / "docs" / "cueing.md").read_text()
    assert measured and f"{measured.group(1)} min {measured.group(2)} s" in docs
    assert "about an hour" not in text and "0..232" in text
