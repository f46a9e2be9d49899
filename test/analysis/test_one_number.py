"""One number, one definition (issue 27): the largest gain error of a cabin against its target
is the same figure, over the same lines, with the same words for the lines left out, in the
terminal, the JSON and the HTML report -- on recordings whose 0.1 Hz heave line is noisy and
reads far off (-1.29 dB +- 1.74 dB here, as the issue's 1.61 dB), while every judged line is
within 0.12 dB.  Counting that line, as the report and the JSON did, changes the figure."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pytest

from stewart_emulator.analysis import compensate as C
from stewart_emulator.cli.demo import _fidelity
from stewart_emulator.cli.main import main
from stewart_emulator.core.imu import PROFILES
from stewart_emulator.core.model import Model
from test.analysis.test_compensate import host, record, TARGET, write_bag

SENSOR = PROFILES["mpi_imu"].model()
NO_HOST = Model.from_dict({"name": "no-host", "blocks": []})
FIGURE = re.compile(r"largest gain error up to 7\.1 Hz ([0-9.]+) dB")


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """Before: the target through the test host (22 ms, 12 Hz); after: the target itself.
    Both measured by the MPI IMU with noise, 200 Hz, three 10 s periods per DOF."""
    d = tmp_path_factory.mktemp("one_number")
    TARGET.save(d / "target.yaml")
    out = {}
    for name, h, seed in (("before", host(), 4), ("after", NO_HOST, 3)):
        sp, pose, imu = record(TARGET, h, SENSOR, rate_hz=200.0, noise=0.03, seed=seed)
        write_bag(d / name, sp, pose, imu)
        out[name] = d / name
    return d, out


def _page_text(path: Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "\n", path.read_text()))


def test_the_noisy_low_line_is_left_out_and_said(bags):
    """The recording is what the issue describes: counting the 0.1 Hz line would change the
    figure (the old report's 'largest gain error'), so the test can fail."""
    d, b = bags
    from stewart_emulator.io.bag import read_topic

    f = C.fidelity(read_topic(b["after"], "/stewart/setpoint"),
                   read_topic(b["after"], "/stewart/imu/data"), "heave", TARGET, SENSOR)
    head = f.largest_gain_error()
    assert [x.freq_hz for x in head.left_out] == pytest.approx([0.1], rel=1e-3)
    assert abs(head.left_out[0].gain_db) > head.gain_db + 0.5  # counted, it is the figure
    assert f.max_gain_error_db() > head.gain_db + 0.5
    assert head.gain_db < 0.2
    assert "0.1 Hz line left out" in head.text() and "accelerometer" in head.text()


def test_demo_terminal_json_and_report_say_the_same(bags, capsys):
    d, b = bags
    out = d / "demo"
    out.mkdir()
    assert _fidelity(out, b["before"], b["after"], str(d / "target.yaml"), "mpi_imu") == 0
    err = capsys.readouterr().err
    doc = json.loads((out / "fidelity.json").read_text())
    for dof in ("heave", "pitch"):
        page = _page_text(out / f"fidelity_{dof}" / "index.html")
        for key, label in (("before", "before"), ("after", "after compensation")):
            js = doc["dofs"][dof][key]
            term = next(ln for ln in err.splitlines()
                        if re.match(rf"\s*{dof}\s+{label}\s*:", ln))
            sentence = js["largest_gain_error"]["text"]
            # the same sentence, the exclusions in the same words, everywhere
            assert sentence in term, (term, sentence)
            assert f"{label}: {sentence}" in page, sentence
            fig_term = float(FIGURE.search(term).group(1))
            fig_page = float(FIGURE.search(page[page.index(f"{label}: largest"):]).group(1))
            assert fig_term == fig_page == round(js["max_gain_error_db"], 2)
            assert js["largest_gain_error"]["gain_db"] == js["max_gain_error_db"]
    after = doc["dofs"]["heave"]["after"]
    assert [x["freq_hz"] for x in after["largest_gain_error"]["left_out"]] == pytest.approx(
        [0.1], rel=1e-3)
    worst_all = max(abs(x["gain_db_vs_target"]) for x in after["lines"])
    assert worst_all > after["max_gain_error_db"] + 0.5  # the figure the report used to head


def test_compensate_summary_json_and_report_say_the_same(bags, capsys):
    d, b = bags
    rep = d / "comp_report"
    assert main(["compensate", str(b["before"]), "--target", str(d / "target.yaml"),
                 "--sensor", "mpi_imu", "--write-model", str(d / "comp.yaml"),
                 "--json", str(d / "comp.json"), "--report", str(rep)]) == 0
    err = capsys.readouterr().err
    doc = json.loads((d / "comp.json").read_text())
    for dof in ("heave", "pitch"):
        page = _page_text(rep / dof / "index.html")
        for key, label in zip(("before", "after_predicted"), C.BEFORE_AFTER):
            js = doc["dofs"][dof]["largest_gain_error"][key]
            assert f"  {label}: {js['text']}" in err.splitlines()
            assert f"{label}: {js['text']}" in page
            assert float(FIGURE.search(js["text"]).group(1)) == round(js["gain_db"], 2)


def _lines(spec):
    return ([C.LineFidelity(f, g, 0.0) for f, g, _ in spec],
            np.array([c for _, _, c in spec]))


def test_the_definition_on_the_issues_numbers():
    """0.1 Hz reads 1.61 dB +- 2.1 dB: left out and said; the 7.1 Hz line of a 500 Hz
    recording (7.100012 Hz) is counted 'up to 7.1 Hz'; a line above is said not counted."""
    lines, ci = _lines([(0.1000002, 1.61, 2.1), (0.4, -0.05, 0.05), (2.5, 0.03, 0.1),
                        (7.100012, -0.07, 0.2), (9.0, 3.0, 0.1)])
    g = C.largest_gain_error(lines, ci, "heave")
    assert g.gain_db == pytest.approx(0.07) and g.at_hz == pytest.approx(7.100012)
    assert g.text().startswith("largest gain error up to 7.1 Hz 0.07 dB at 7.1 Hz, over the "
                               "lines known to +-0.5 dB; 0.1 Hz line left out: it reads "
                               "+1.61 dB +-2.10 dB (95 %), wider than +-0.5 dB; the "
                               "accelerometer reads (2 pi f)^2")
    assert g.text().endswith("; 9 Hz not counted (above 7.1 Hz)")
    assert g.to_json()["left_out"][0]["gain_db_vs_target"] == 1.61
    # a noisy line above the judged ones: its numbers, not the low line's reason
    lines, ci = _lines([(0.4, 0.1, 0.1), (7.1, 2.0, 0.8)])
    g = C.largest_gain_error(lines, ci, "pitch")
    assert g.gain_db == pytest.approx(0.1)
    assert "7.1 Hz line left out: it reads +2.00 dB +-0.80 dB (95 %), wider than +-0.5 dB" \
        in g.text() and "gyro" not in g.text()
    # no line judged: no figure, said so (null in the JSON), never 0 dB
    g = C.largest_gain_error(*_lines([(0.1, 1.0, 1.0)]), "roll")
    assert g.gain_db is None and g.to_json()["gain_db"] is None
    assert "none judged, no line known to +-0.5 dB" in g.text() and "gyro" not in g.text()


def test_analyse_terminal_and_report_head_with_the_same_lines(tmp_path, capsys):
    """analyse: the delay fits and the criterion, in the terminal's words, head the report;
    their figures are the JSON's."""
    from test.analysis.simdata import imu_values, simulate
    from test.analysis.simdata import write_bag as write_sim_bag

    run = simulate(Model.reduced(5.0, 0.059), "heave", rate_hz=200.0, n_periods=3)
    write_sim_bag(tmp_path / "bag", run, imu_values(run, accel_noise=0.03, seed=3))
    assert main(["analyse", str(tmp_path / "bag"), "--fb-hz", "5", "--json",
                 str(tmp_path / "a.json"), "--report", str(tmp_path / "rep")]) == 0
    err = capsys.readouterr().err.splitlines()
    doc = json.loads((tmp_path / "a.json").read_text())
    page = (tmp_path / "rep" / "index.html").read_text()
    heads = re.findall(r"<p class='lead'>([^<]*)</p>", page)
    assert len(heads) == 3 and all(html.unescape(h) in err for h in heads), (heads, err)
    tau = float(re.search(r"tau ([0-9.]+) ms", heads[0]).group(1))
    assert tau == round(1e3 * doc["fits"]["delay_given_fb"]["tau_s"], 1)
    omega = float(re.search(r"up to ([0-9.]+) rad/s", heads[2]).group(1))
    assert omega == float(f"{doc['criterion']['max_omega_inside_rad_s']:.3g}")
