"""A recording whose motion the emulator's limits held back says so (the flight through
``mpi_table1`` that clipped 6166 of 14163 ticks was diagnosed as a 24 Hz resonance, without
a word): ``analyse``, ``compare`` and ``diagnose`` read the emulator's counters from the bag's
``/diagnostics`` over the signal and warn, in one line on stderr, in the JSON
(``"limited"``) and in the report's notes.

Recorded on the real pipeline (real nodes on real DDS, in real time, 100 Hz): a heave step
of 0.2 m through the platform filter (fb 5 Hz) asks for about 70 m/s^2, beyond the
envelope's acceleration, so the limiter holds the motion on some ticks; the bag's count is
checked against the emulator's own at the run's end (``RunResult.emulator_stats``), not
against a number of this machine.  A step of 2 mm stays inside: nothing is said."""

from __future__ import annotations

import html
import json
import os

import pytest
import yaml

pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    os.environ.get("STEWART_PIPELINE_TESTS") == "0",
    reason="STEWART_PIPELINE_TESTS=0 skips the real-pipeline cases")]

MODEL = {"name": "platform-model", "blocks": [{"effect": "platform_filter", "fb_hz": 5.0},
                                              {"effect": "delay", "tau_s": 0.035}]}


def _record(tmp_path, name, amplitude_m):
    from stewart_emulator.core.scenario import load_scenario
    from stewart_emulator.ros.runner import run_scenario

    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({
        "name": name, "model": MODEL, "rate_hz": 100, "command_rate_hz": 100,
        "host": "none", "imu": {"profile": "mpi_imu", "rate_hz": 100, "seed": 3},
        "lead_s": 0.5, "tail_s": 0.5,
        "signals": [{"type": "step", "dof": "heave", "amplitude": amplitude_m,
                     "t_step_s": 1.0, "hold_s": 2.0, "rest_s": 2.0}]}))
    res = run_scenario(load_scenario(path), tmp_path / "bags" / name)  # the campaign's row name
    assert res.problems() == [], res.problems()
    return res


def test_a_limited_recording_says_so_and_a_free_one_does_not(tmp_path, capsys):
    from stewart_emulator.cli.main import main
    from stewart_emulator.io.limiting import recording_limiting

    model = tmp_path / "model.yaml"
    model.write_text(yaml.safe_dump(MODEL))
    big, small = _record(tmp_path, "big", 0.2), _record(tmp_path, "small", 0.002)
    total = int(big.emulator_stats["limited_ticks"])
    assert total > 0  # the step asked for more than the envelope gives
    lim = recording_limiting(big.bag)
    assert lim.limited_ticks == total  # all of it while the signal ran, as the bag says
    assert 0 < lim.limited_ticks < lim.ticks and lim.reasons, lim
    assert recording_limiting(small.bag).limited_ticks == 0
    for name, res in (("big", big), ("small", small)):
        out = tmp_path / f"{name}.json"
        capsys.readouterr()
        assert main(["compare", str(res.bag), "--model", str(model), "--json", str(out),
                     "--report", str(tmp_path / f"{name}_report")]) == 0
        err = capsys.readouterr().err
        doc = json.loads(out.read_text())
        page = html.unescape((tmp_path / f"{name}_report" / "index.html").read_text())
        said = f"the emulator's motion limits held the motion back on {total} of"
        if name == "big":
            assert doc["limited"]["limited_ticks"] == total, doc["limited"]
            assert f"warning: {res.bag}: {said}" in err, err
            assert said in page
        else:
            assert doc["limited"]["limited_ticks"] == 0
            assert "motion limits" not in err and "motion limits" not in page
        # the describing function of such a recording is the limiter's too: analyse says so
        assert main(["analyse", str(res.bag), "--json", str(out), "--report",
                     str(tmp_path / f"{name}_analysis")]) == 0
        err, doc = capsys.readouterr().err, json.loads(out.read_text())
        page = html.unescape((tmp_path / f"{name}_analysis" / "index.html").read_text())
        assert doc["limited"]["limited_ticks"] == (total if name == "big" else 0)
        assert (said in err and said in page) == (name == "big"), err

    # a campaign over both: the limited recording's row, line and report say so
    capsys.readouterr()
    out_dir, doc_path = tmp_path / "campaign", tmp_path / "campaign.json"
    assert main(["campaign", str(big.bag), str(small.bag), "--model", str(model),
                 "--workers", "1", "--out", str(out_dir), "--json", str(doc_path)]) == 0
    err = capsys.readouterr().err
    rows = {r["name"]: r for r in json.loads(doc_path.read_text())["recordings"]}
    assert rows["big"]["status"] == "ok" and rows["small"]["status"] == "ok", rows
    assert rows["big"]["limited_ticks"] == total and rows["small"]["limited_ticks"] == 0
    assert rows["big"]["limited_of"] == lim.ticks and rows["big"]["limited_reasons"] == \
        lim.reasons
    line = next(x for x in err.splitlines() if x.startswith("limited: "))
    assert "held the motion back in 1 of 2 recording(s)" in line and "big (" in line
    assert "small" not in line
    import pandas as pd

    table = pd.read_csv(out_dir / "campaign.csv").set_index("recording")
    assert table.loc["big", "limited_ticks"] == total and table.loc["small",
                                                                    "limited_ticks"] == 0
    page = html.unescape((out_dir / "report" / "index.html").read_text())
    assert "held the motion back in 1 of 2 recording(s)" in page
