"""No text cut off (issue 27): every figure of the analyse, fidelity, compensate, compare and
diagnose reports, and of the figures command, keeps all its drawn text inside the figure --
with the demo's own long titles.  After ``fig.canvas.draw()``, each text artist's window
extent (tick labels: each axis's drawn extent) lies within the figure's bounding box."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from stewart_emulator.analysis import compensate as C  # noqa: E402
from stewart_emulator.analysis.compare import compare, make_run, measure  # noqa: E402
from stewart_emulator.analysis.compare_report import (  # noqa: E402
    plot_residuals, plot_time_residuals)
from stewart_emulator.analysis.criterion import load_criterion  # noqa: E402
from stewart_emulator.analysis.report import run_analysis  # noqa: E402
from stewart_emulator.cli.figures import DEFAULT_MODEL, figure_signals, motion_response  # noqa
from stewart_emulator.core.imu import PROFILES  # noqa: E402
from stewart_emulator.core.model import Model  # noqa: E402
from test.analysis.test_compensate import host, record, TARGET  # noqa: E402

SENSOR = PROFILES["mpi_imu"].model()
PX = 1.0  # tolerance (pixels)


def texts_outside(fig) -> list[str]:
    """The drawn texts of ``fig`` not wholly inside it (with their extents)."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    box, ticks, extents = fig.bbox, set(), []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):  # tick labels off the view exist but are not drawn
            for tk in axis.get_major_ticks() + axis.get_minor_ticks():
                ticks |= {id(tk.label1), id(tk.label2)}
            extents.append((f"{axis.axis_name} axis", axis.get_tightbbox(r)))
    for t in fig.findobj(Text):
        if id(t) not in ticks and t.get_visible() and t.get_text().strip():
            extents.append((t.get_text(), t.get_window_extent(r)))
    return [f"{name!r} {e.extents} outside {box.extents}" for name, e in extents
            if e is not None and (e.x0 < box.x0 - PX or e.x1 > box.x1 + PX
                                  or e.y0 < box.y0 - PX or e.y1 > box.y1 + PX)]


@pytest.fixture(scope="module")
def recording():
    return record(TARGET, host(), SENSOR, dofs=("heave",), rate_hz=200.0, noise=0.03, seed=4)


def _figures(recording) -> dict:
    sp, _, imu = recording
    f = C.fidelity(sp, imu, "heave", TARGET, SENSOR, "before")
    labels = list(C.BEFORE_AFTER)
    figs = {"fidelity bode": C.plot_fidelity_bode([f.df, f.df], labels, TARGET),
            "fidelity nichols": C.plot_fidelity_nichols([f.df, f.df], labels, TARGET)}
    res = run_analysis((sp.t_s, sp.values[:, 2]), (imu.t_s, imu.values[:, 2]), "heave",
                       "position", "acceleration", fb_hz=5.0, model=TARGET,
                       criterion=load_criterion(),
                       title="heave: /stewart/imu/data over /stewart/setpoint")
    figs.update({"analyse bode": res.plot_bode(), "analyse nichols": res.plot_nichols(),
                 "analyse time": res.plot_time()})
    cmp = compare(measure([make_run(sp, imu, "heave", label="bag")], "heave"),
                  [("mpi_reduced_fb5", TARGET), ("model_fixed_heave_1", TARGET),
                   ("model_fixed_heave_2", TARGET)])
    figs.update({"compare residuals": plot_residuals(cmp),
                 "compare time residuals": plot_time_residuals(cmp)})
    full = Model.load(DEFAULT_MODEL)
    for name, title, sig in figure_signals(4.0):
        figs[f"figures {name}"] = motion_response(full, name, title, sig, 50.0).plot()
    return figs


def test_no_text_is_cut_off_in_any_report_figure(recording):
    figs = _figures(recording)
    try:
        bad = {name: texts_outside(fig) for name, fig in figs.items()}
        assert not any(bad.values()), {k: v for k, v in bad.items() if v}
    finally:
        for fig in figs.values():
            plt.close(fig)


def test_the_nichols_explanation_is_wider_than_its_figure_unwrapped(recording):
    """The case the issue saw, so the test above can fail: unwrapped, the Nichols title runs
    past both edges of its figure (it did, by 44 px a side at 100 dpi)."""
    sp, _, imu = recording
    f = C.fidelity(sp, imu, "heave", TARGET, SENSOR, "before")
    fig = C.plot_fidelity_nichols([f.df], ["before"], TARGET)
    try:
        assert not texts_outside(fig)
        fig.axes[0].title.set_wrap(False)
        assert any("Nichols plot" in b for b in texts_outside(fig))
    finally:
        plt.close(fig)


def test_no_point_label_covers_another_on_the_nichols_plot(recording):
    """Curves that meet (two identical cabins and the target here) and a curve's crowded low
    lines printed their ω labels over one another; now each label sits where it covers none,
    and every curve keeps labels of its own."""
    sp, _, imu = recording
    f = C.fidelity(sp, imu, "heave", TARGET, SENSOR, "before")
    fig = C.plot_fidelity_nichols([f.df, f.df], list(C.BEFORE_AFTER), TARGET)
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        labels = fig.axes[0].texts
        boxes = [t.get_window_extent(r) for t in labels]
        covered = [(labels[i].get_text(), labels[j].get_text())
                   for i in range(len(boxes)) for j in range(i) if boxes[i].overlaps(boxes[j])]
        assert not covered
        assert {t.get_color() for t in labels} == {"C0", "C1", "C2"}
        assert len(labels) >= len(f.df.freq_hz)
    finally:
        plt.close(fig)
