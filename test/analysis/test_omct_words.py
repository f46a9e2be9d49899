"""The OMCT's words say what they mean (issue 26): a line is "checked" (predicted gain at
least -20 dB) or not, never "passed by the chain"; a checked line "agrees" or not by one
criterion (the acceptance's, named in the caption) in the verdict, the summary, the tables
and the JSON; every column has a unit (tests 7/8: the drive's amplitude is an attitude in rad
while the gain is a specific force's ratio)."""

from __future__ import annotations

import dataclasses
import html
import json
import re

import pytest

from stewart_emulator.analysis.omct import (
    OMCT_OMEGA_RAD_S, QUICK_TIMING, CueingChain, plan_omct, simulate_omct)
from stewart_emulator.cli.main import main as cli
from stewart_emulator.core.cueing import load_washout
from stewart_emulator.core.scenario import load_scenario
from stewart_emulator.resources import config_path

BANNED = ("passed by the chain", "chain passes", "(passed)", "lines the chain passes")
#: Headers that are words, not quantities (their cells say yes / no / a name / a count of
#: lines, the unit in the header's own words).
WORDS = {"test", "kind", "lines", "checked lines", "checked lines that agree", "checked",
         "agrees", "inside boundaries", "counter", "criterion"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("omct_words")
    b = d / "b.yaml"
    b.write_text("name: floor\ntests:\n  7: {omega_rad_s: [1, 20], gain_lo_db: [-60, -60]}\n")
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = cli(["omct", "--dry-run", "--quick", "--rate-hz", "100", "--omega-min", "3.9",
                  "--out", str(d / "run"), "--json", str(d / "o.json"), "--boundaries", str(b)])
    assert rc == 0, err.getvalue()
    return (json.loads((d / "o.json").read_text()), (d / "run" / "report" / "index.html")
            .read_text(), err.getvalue())


@pytest.fixture(scope="module")
def result():
    sc = load_scenario(config_path("scenarios", "default.yaml"))
    c = CueingChain(load_washout("mpi_table1"), sc.model, sc.host, sc.imu)
    return simulate_omct(c, plan_omct(c, OMCT_OMEGA_RAD_S[8:], QUICK_TIMING), 100.0, seed=3)


def _tables(page: str) -> list[tuple[str, list[str]]]:
    out = []
    for t in re.findall(r"<table>(.*?)</table>", page, re.S):
        cap = re.search(r"<caption>(.*?)</caption>", t, re.S)
        out.append((html.unescape(cap.group(1)) if cap else "",
                    [html.unescape(h) for h in re.findall(r"<th>(.*?)</th>", t)]))
    return out


def test_no_word_reads_as_a_cue_passing(run):
    doc, page, err = run
    text = (page + err + json.dumps(doc)).lower()
    for w in BANNED:
        assert w not in text, w
    for lines in doc["tests"].values():
        for ln in lines:
            assert "passes" not in ln and isinstance(ln["checked"], bool)
            assert (ln["agrees"] is None) == (not ln["checked"])
    assert "no line checked" in err  # tests 9, 10 above 3.9 rad/s: below -20 dB


def test_every_column_has_a_unit(run):
    _, page, _ = run
    tables = _tables(page)
    assert len(tables) >= 12  # summary, 10 tests, Nichols (+ no counters in a dry run)
    for cap, heads in tables:
        for h in heads:
            assert h in WORDS or re.search(r"\((rad/s|rad|dB|deg|m/s²|count)[,;) ]", h), (
                cap[:30], h)
    t7 = next(heads for cap, heads in tables if cap.startswith("Test 7 "))
    assert "drive amplitude (rad, vehicle pitch attitude)" in t7
    cap7 = next(cap for cap, _ in tables if cap.startswith("Test 7 "))
    assert "m/s² per m/s²" in cap7 and "-g sin(pitch)" in cap7
    t9 = next(heads for cap, heads in tables if cap.startswith("Test 9 "))
    assert "drive amplitude (m/s², vehicle surge specific force)" in t9


def test_one_criterion_named_in_the_captions(run, result):
    doc, page, _ = run
    caps = [cap for cap, _ in _tables(page)]
    assert "One criterion: a checked line (predicted gain at least -20 dB) agrees when" in caps[0]
    assert "Bonferroni" in caps[0] and "by the summary's criterion" in caps[1]
    assert doc["tolerance"]["rule"].startswith("a checked line (predicted gain")
    # the summary counts what the verdict judges: one checked pitch line made to disagree
    # by 1.6 dB (no noise could cover it) is one line short in the summary and the verdict
    assert result.all_agree
    bad = dataclasses.replace(result.lines["pitch"][1],
                              measured=result.lines["pitch"][1].predicted * 1.2)
    res = dataclasses.replace(result, lines={**result.lines, "pitch": [
        result.lines["pitch"][0], bad, *result.lines["pitch"][2:]]})
    rows = {r["test"]: r for r in res.summary()}
    assert rows["1 pitch"]["checked lines that agree"] == rows["1 pitch"]["checked lines"] - 1
    assert all(r["checked lines that agree"] == r["checked lines"]
               for k, r in rows.items() if k != "1 pitch")
    v = res.verdict()
    assert "1 of 32 checked lines disagree" in v and "pitch at 6.31 rad/s" in v
    assert sum(ln["agrees"] is False for ls in res.to_dict()["tests"].values()
               for ln in ls) == 1
