"""The campaign's statistics: the pooled reference against its closed form, departures as the
definition says, and results that survive their JSON (the cache's form)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_emulator.analysis.campaign import (Z95, Estimate, RecordingResult, date_order,
                                                failed, pooled, trends)

DAY_NS = 86_400 * 10 ** 9


def est(x: float, se: float) -> Estimate:
    return Estimate(x, x - Z95 * se, x + Z95 * se)


def test_pooled_is_the_inverse_variance_mean_with_its_standard_error():
    xs, ses = np.array([1.0, 1.4, 0.8]), np.array([0.1, 0.2, 0.1])
    ref = pooled("p", [est(x, s) for x, s in zip(xs, ses)], ["a", "b", "c"])
    w = 1.0 / ses ** 2
    mean = np.sum(w * xs) / np.sum(w)
    chi2 = np.sum(w * (xs - mean) ** 2)
    assert ref.value == pytest.approx(mean, rel=1e-12)
    assert ref.birge_ratio == pytest.approx(math.sqrt(chi2 / 2), rel=1e-12)
    # these scatter more than their intervals say (Birge ratio > 1): the error is widened
    assert ref.birge_ratio > 1
    assert ref.se == pytest.approx(ref.birge_ratio / math.sqrt(np.sum(w)), rel=1e-12)
    assert (ref.lo, ref.hi) == pytest.approx((mean - Z95 * ref.se, mean + Z95 * ref.se))


def test_pooled_never_narrows_below_the_intervals():
    """Recordings that agree better than their intervals (Birge ratio < 1) keep the
    statistical error 1 / sqrt(sum w)."""
    ref = pooled("p", [est(1.0, 0.1), est(1.001, 0.1)], ["a", "b"])
    assert ref.birge_ratio < 1
    assert ref.se == pytest.approx(0.1 / math.sqrt(2), rel=1e-12)


def _rec(name, day, tau, se=0.0002, ok=True, effects=()):
    if not ok:
        return failed(name, name, "BagFormatError: bad", start_ns=day * DAY_NS)
    return RecordingResult(name, name, "h" + name, day * DAY_NS, "ok", "", "heave",
                           {"delay_tau_s": est(tau, se)}, " ".join(f"refit {e}" for e in
                                                                   effects), tuple(effects))


def test_the_first_recording_outside_the_reference_is_flagged_in_date_order():
    # given out of date order; a failed recording among the references is skipped
    recs = [_rec("d5", 5, 0.0345, effects=("delay",)), _rec("d0", 0, 0.0300),
            _rec("d1", 1, 0.0301), _rec("d2", 2, 0.0, ok=False), _rec("d3", 3, 0.0299),
            _rec("d4", 4, 0.0303), _rec("d6", 6, 0.0400, effects=("delay", "resonance"))]
    tr = trends(recs, k_reference=3)
    assert [recs[i].name for i in tr.order] == ["d0", "d1", "d2", "d3", "d4", "d5", "d6"]
    ref = tr.references["delay_tau_s"]
    assert ref.recordings == ("d0", "d1", "d3") and ref.n == 3
    dep = tr.departures["delay_tau_s"]
    assert dep.recording == "d5" and dep.verdict == "refit delay"
    # d4 (0.3 ms above, its interval +-0.39 ms) overlaps the reference: inside
    assert tr.outside["delay_tau_s"] == [None, None, None, None, False, True, True]
    assert [(e.effect, e.recording) for e in tr.events] == [("delay", "d5"),
                                                             ("resonance", "d6")]


def test_no_departure_when_every_recording_is_inside():
    recs = [_rec(f"d{i}", i, 0.030 + 1e-5 * (-1) ** i) for i in range(6)]
    tr = trends(recs, k_reference=3)
    assert tr.departures["delay_tau_s"] is None and tr.events == ()


def test_undated_recordings_come_last():
    recs = [failed("x", "x", "no bag"), _rec("b", 2, 0.03), _rec("a", 1, 0.03)]
    assert [recs[i].name for i in date_order(recs)] == ["a", "b", "x"]


def test_result_survives_its_json():
    r = RecordingResult("p/d0", "d0", "abc", 5 * DAY_NS, "ok", "", "heave",
                        {"delay_tau_s": est(0.03, 1e-4),
                         "first_order_t_b_s": Estimate(0.05, math.nan, math.inf)},
                        "refit delay", ("delay",), {"refit delay": {"params": {"tau_s": 0.034}}},
                        "text", 0.08, 3.5, False, 4, 0.01)
    back = RecordingResult.from_json(r.to_json())
    assert back.to_json() == r.to_json()
    assert back.estimates["delay_tau_s"] == r.estimates["delay_tau_s"]
    assert not back.estimates["first_order_t_b_s"].finite
    row = back.row()
    assert row["date_utc"] == "1970-01-06T00:00:00Z" and row["delay_tau_s"] == 0.03


def test_a_limited_recording_is_named_in_the_lines_the_row_and_its_departure():
    """The emulator's limiting (``io/limiting.py``'s counters) rides with the row: its JSON,
    the table's columns, the terminal's ``limited:`` line, and the mark on a departure found
    on that recording; a recording without counters (an imported log) is not counted."""
    from dataclasses import replace

    from stewart_emulator.analysis.campaign_report import summary_lines

    recs = [_rec("d0", 0, 0.0300), _rec("d1", 1, 0.0301), _rec("d2", 2, 0.0299),
            _rec("d3", 3, 0.0400, effects=("delay",)), _rec("d4", 4, 0.0301)]
    recs[3] = replace(recs[3], limited_ticks=318, limited_of=500,
                      limited_reasons={"acc": 16, "rejoin": 274})
    recs[:3] = [replace(r, limited_ticks=0, limited_of=500) for r in recs[:3]]
    back = RecordingResult.from_json(recs[3].to_json())
    assert back == recs[3] and back.limited and not recs[0].limited and not recs[4].limited
    assert back.limited_text() == "318 of 500 ticks (63.6 %: acc 16, rejoin 274)"
    row = back.row()
    assert (row["limited_ticks"], row["limited_of"]) == (318, 500)
    assert row["limited_reasons"] == "acc=16 rejoin=274"
    assert recs[4].row()["limited_ticks"] is None  # no counters: unknown, not zero
    lines = summary_lines(recs, trends(recs, k_reference=3))
    said = [x for x in lines if x.startswith("limited: ")]
    assert said == [said[0]] and "in 1 of 4 recording(s) with its counters: d3 (318 of 500" \
        in said[0]
    dep = next(x for x in lines if x.startswith("delay_tau_s"))
    assert "first left by d3" in dep and dep.endswith("(its motion limited: see 'limited')")
    free = [replace(r, limited_ticks=0, limited_of=500) for r in recs]
    assert not any(x.startswith("limited") for x in summary_lines(free, trends(free, 3)))


# --- the report: every row, provenance, the label inside its plot, redrawn only on a change ---


T0_NS = 1_793_604_600 * 10 ** 9  # 2026-11-02 07:30 UTC, the shipped example's first day
PROV = {"source_file": "/logs/day{i}.csv", "source_sha256": "ab{i}" + "0" * 60,
        "source_ends_early": "", "import_map": "/maps/rig.yaml",
        "import_map_sha256": "cd" + "1" * 62, "import_start_from": "the file name",
        "import_tool": "stewart-emulator 0.1.0"}


def _campaign(n=12, jump_last=True):
    """n daily recordings of one delay; the last one (when ``jump_last``) 12 ms up, at the top
    right of its plot -- where the departure's label ran into the title -- and imported."""
    from dataclasses import replace

    recs = []
    for i in range(n):
        tau = 0.030 + (0.012 if jump_last and i == n - 1 else 1e-5 * (-1) ** i)
        r = _rec(f"day_{i:02d}", 0, tau, effects=("delay",) if tau > 0.04 else ())
        recs.append(replace(r, start_ns=T0_NS + i * DAY_NS,
                            provenance={k: v.format(i=i) for k, v in PROV.items()}))
    return recs


def _outside(outer, inner, px=1.0) -> bool:
    return (inner.x0 < outer.x0 - px or inner.x1 > outer.x1 + px or inner.y0 < outer.y0 - px
            or inner.y1 > outer.y1 + px)


def test_the_departure_label_stays_inside_its_plot_clear_of_the_title():
    """The label of a departure at the plot's top right corner: inside the axes (so neither
    the title nor the figure's edge cuts it), not over the title; every text in the figure."""
    import matplotlib.pyplot as plt
    from matplotlib.text import Annotation, Text

    from stewart_emulator.analysis.campaign_report import plot_trend

    recs = _campaign()
    tr = trends(recs)
    assert tr.departures["delay_tau_s"].recording == "day_11"
    fig = plot_trend(recs, tr, "delay_tau_s")
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        ax = fig.axes[0]
        (label,) = [t for t in fig.findobj(Annotation) if t.get_text().startswith("left:")]
        box = label.get_window_extent(r)
        assert not _outside(ax.bbox, box), (box.extents, ax.bbox.extents)
        assert not box.overlaps(ax.title.get_window_extent(r))
        texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
        bad = [t.get_text() for t in texts if _outside(fig.bbox, t.get_window_extent(r))]
        assert not bad
    finally:
        plt.close(fig)


def test_the_report_holds_every_row_and_provenance_and_redraws_only_a_change(tmp_path):
    import pandas as pd

    from stewart_emulator.analysis.campaign_report import (KEY_FILE, report_current,
                                                           trend_png, write_campaign_report)
    from stewart_emulator.cli.campaign import write_table

    recs = _campaign()
    tr = trends(recs)
    page = write_campaign_report(recs, tr, tmp_path / "report", title="c")
    text = page.read_text()
    for i, r in enumerate(recs):  # every row, with where it came from
        assert f"<td>{r.name}</td>" in text
        for v in r.provenance.values():
            assert v in text
    # the provenance's long column names break at their underscores (at 1100 px
    # import_map_sha256 ran into the next header)
    for name in PROV:
        assert f"{name.replace('_', '_<wbr>')}</th>" in text, name
    pq, _ = write_table(recs, tr.order, tmp_path)
    table = pd.read_parquet(pq)
    table[list(PROV)] = table[list(PROV)].fillna("")
    assert list(table["recording"]) == [r.name for r in recs]
    for r, (_, row) in zip(recs, table.iterrows()):
        assert {k: row[k] for k in PROV} == r.provenance

    # the same rows again: nothing drawn or written
    assert report_current(recs, tr, tmp_path / "report", "c")
    stamp = page.stat().st_mtime_ns
    write_campaign_report(recs, tr, tmp_path / "report", title="c")
    assert page.stat().st_mtime_ns == stamp
    # a changed row (another source log) is a changed report; figures drawn elsewhere are used
    from dataclasses import replace

    moved = recs[:-1] + [replace(recs[-1], provenance={**recs[-1].provenance,
                                                       "source_file": "/moved/day11.csv"})]
    assert not report_current(moved, tr, tmp_path / "report", "c")
    png = trend_png(moved, tr, "delay_tau_s")
    write_campaign_report(moved, tr, tmp_path / "report", "c", figures={"delay_tau_s": png})
    assert "/moved/day11.csv" in page.read_text()
    assert (tmp_path / "report" / "trend_delay_tau_s.png").read_bytes() == png
    assert report_current(moved, tr, tmp_path / "report", "c")
    (tmp_path / "report" / KEY_FILE).unlink()  # no key: never taken as current
    assert not report_current(moved, tr, tmp_path / "report", "c")
