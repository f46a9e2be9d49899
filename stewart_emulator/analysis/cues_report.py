"""The cue-fidelity report: the HTML page and PNG plots of a
:class:`~stewart_emulator.analysis.cues.CueResult` (which it only draws; every figure is
computed there and defined in ``docs/cueing.md``, "Cue fidelity")."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from stewart_emulator.analysis.cues import CHANNELS, CueResult
from stewart_emulator.analysis.report import html_table, plt, write_html

DOCS = "docs/cueing.md, section 'Cue fidelity'"
#: The spectra are drawn up to here (Hz): a flight's motion lies below; above, the vehicle
#: holds no power and the ratio is the cabin's noise over nothing.
SPECTRA_MAX_HZ = 5.0


def _fmt(v, digits: int = 3):
    if v is None:
        return "-"
    if isinstance(v, float):
        return float(f"{v:.{digits}g}")
    return v


def plot_traces(res: CueResult):
    """Per channel the vehicle's cue and the cabin's over the window; false cues marked."""
    fig, axes = plt.subplots(6, 1, figsize=(10, 13), sharex=True)
    t = res.t_s - res.window_s[0]
    for j, (ax, c) in enumerate(zip(axes, res.channels)):
        v, cab = res.vehicle[:, j], res.cabin[:, j]
        scale = 1.0 if j < 3 else math.degrees(1.0)
        unit = "m/s²" if j < 3 else "deg/s"
        ax.plot(t, v * scale, color="C0", lw=1.1, label="vehicle (vehicle/imu)")
        ax.plot(t, cab * scale, color="C1", lw=1.0, label="cabin (stewart/imu/data)")
        bad = (v * cab < 0) & (np.abs(cab) > c.threshold)
        if bad.any():
            ax.plot(t[bad], cab[bad] * scale, "r.", ms=3, label="false cue")
        ax.axhspan(-c.threshold * scale, c.threshold * scale, color="0.9", zorder=0)
        what = "specific force - 1 g" if c.name == "heave" else (
            "specific force" if j < 3 else "rate")
        ax.set_ylabel(f"{c.name} {what}\n({unit})", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time in the flight's window (s); grey: the perception threshold")
    fig.tight_layout()
    return fig


def plot_spectra(res: CueResult):
    """Per channel gain, phase and coherence (cabin over vehicle) against frequency; the
    excited band shaded, its band figures as a dashed line."""
    fig, axes = plt.subplots(6, 3, figsize=(11, 14), sharex=True)
    for row, c in zip(axes, res.channels):
        sp = c.spectrum
        keep = (sp.freq_hz > 0) & (sp.freq_hz <= SPECTRA_MAX_HZ)
        f = sp.freq_hz[keep]
        for ax, y, ylab in ((row[0], sp.gain[keep], "gain"),
                            (row[1], sp.phase_deg[keep], "phase (deg)"),
                            (row[2], sp.coherence[keep], "coherence")):
            ax.semilogx(f, y, ".-", color="C0", lw=0.8, ms=3)
            if sp.band_hz is not None:
                ax.axvspan(sp.band_hz[0], sp.band_hz[1], color="C2", alpha=0.15)
            ax.set_ylabel(f"{c.name}: {ylab}", fontsize=8)
            ax.grid(alpha=0.3, which="both")
        if sp.band_hz is not None:
            row[0].axhline(sp.band_gain, color="C3", ls="--", lw=1)
            row[1].axhline(sp.band_phase_deg, color="C3", ls="--", lw=1)
            row[2].axhline(sp.band_coherence, color="C3", ls="--", lw=1)
        else:
            row[0].set_title("not excited", fontsize=8)
        row[0].set_yscale("log")
        row[1].set_ylim(-180, 180)
        row[2].set_ylim(0, 1.05)
    from matplotlib.ticker import FormatStrFormatter, NullFormatter

    ticks = [f for f in (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0) if f <= SPECTRA_MAX_HZ]
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
        ax.set_xticks(ticks)
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    fig.suptitle(f"cabin over vehicle (Welch), up to {SPECTRA_MAX_HZ:g} Hz; green: the "
                 "excited band; dashed: the band's figure", fontsize=9)
    fig.tight_layout()
    return fig


def plot_tilt(res: CueResult):
    """The tilt's angle and rate against the tilt-rate threshold."""
    tl = res.tilt
    fig, (ax_a, ax_r) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    t = tl.t_s - res.window_s[0]
    for j, axis in enumerate(("pitch", "roll")):
        if tl.angle_rad.size:
            ax_a.plot(t, np.degrees(tl.angle_rad[:, j]), color=f"C{j}", label=f"{axis} tilt")
            ax_r.plot(t, tl.rate_deg_s[:, j], color=f"C{j}", label=f"{axis} tilt rate")
    for s in (1, -1):
        ax_r.axhline(s * tl.threshold_deg_s, color="C3", ls="--", lw=1)
    ax_a.set_ylabel("angle (deg)")
    ax_r.set_ylabel("rate (deg/s)")
    ax_r.set_xlabel(f"time in the flight's window (s); dashed: ±{tl.threshold_deg_s:g} deg/s")
    ax_a.legend(fontsize=8)
    ax_a.set_title(tl.source, fontsize=9)
    for ax in (ax_a, ax_r):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_envelope(res: CueResult):
    """Per DOF the share of Table 1 used: position, speed, acceleration."""
    fig, ax = plt.subplots(figsize=(10, 4))
    x = np.arange(len(res.envelope))
    for k, (attr, lab) in enumerate((("position", "position"), ("velocity", "speed"),
                                     ("acceleration", "acceleration"))):
        ax.bar(x + (k - 1) * 0.27, [100 * getattr(e, attr) for e in res.envelope], 0.25,
               label=lab, color=f"C{k}")
    ax.axhline(100, color="C3", ls="--", lw=1)
    ax.set_xticks(x, [e.dof for e in res.envelope])
    ax.set_ylabel("share of Table 1 (%)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


FLIGHT_PANELS = (("altitude_msl_m", "altitude MSL (m)"), ("airspeed_cas_m_s", "CAS (m/s)"),
                 ("load_factor_nz", "load factor Nz"))
CONTROLS = ("aileron_cmd_norm", "elevator_cmd_norm", "rudder_cmd_norm", "throttle_cmd_norm",
            "flap_cmd_norm")


def plot_flight(res: CueResult):
    """The flight's own data: altitude, airspeed, load factor, controls."""
    fl = res.flight
    panels = [(k, lab) for k, lab in FLIGHT_PANELS if k in fl.fields]
    fig, axes = plt.subplots(len(panels) + 1, 1, figsize=(10, 2.1 * (len(panels) + 1)),
                             sharex=True)
    t = fl.t_s - res.window_s[0]
    for ax, (k, lab) in zip(axes, panels):
        ax.plot(t, fl.column(k), color="C0")
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3)
    for i, k in enumerate(c for c in CONTROLS if c in fl.fields):
        axes[-1].plot(t, fl.column(k), color=f"C{i}", label=k.replace("_cmd_norm", ""))
    axes[-1].set_ylabel("controls (norm)", fontsize=8)
    axes[-1].legend(fontsize=7, ncol=5, loc="lower left", bbox_to_anchor=(0.0, 1.0))
    axes[-1].grid(alpha=0.3)
    axes[-1].set_xlabel("time in the flight's window (s)")
    fig.tight_layout()
    return fig


def tables(res: CueResult) -> list[str]:
    rows, false = [], []
    for c in res.channels:
        sp = c.spectrum
        rows.append({"channel": c.name, "unit": c.unit, "rms vehicle": _fmt(c.rms_vehicle),
                     "rms cabin": _fmt(c.rms_cabin), "rms error": _fmt(c.rms_error),
                     "correlation": _fmt(c.correlation),
                     "band (Hz)": "not excited" if sp.band_hz is None else
                     f"{sp.band_hz[0]:.2f}-{sp.band_hz[1]:.2f}",
                     "gain": _fmt(sp.band_gain), "phase (deg)": _fmt(sp.band_phase_deg),
                     "coherence": _fmt(sp.band_coherence)})
        false.append({"channel": c.name, "threshold": _fmt(c.threshold) if c.name in (
                          "surge", "sway", "heave") else f"{math.degrees(c.threshold):.2g} deg/s",
                      "false cues (% of time)": _fmt(100 * c.false_cue_share),
                      "total (s)": _fmt(c.false_cue_s), "longest (s)": _fmt(c.false_cue_longest_s),
                      "largest (cabin, channel unit)": _fmt(c.false_cue_peak)})
    tilt = res.tilt.figures()
    tilt_rows = [{"tilt": axis, "largest angle (deg)": _fmt(f["max_angle_deg"]),
                  "largest rate (deg/s)": _fmt(f["max_rate_deg_s"]),
                  f"time above {res.tilt.threshold_deg_s:g} deg/s (s)":
                      _fmt(f["time_above_threshold_s"]),
                  "share above (%)": _fmt(100 * f["share_above_threshold"])}
                 for axis, f in tilt.items()]
    env = [{"DOF": e.dof, "position (% of range)": _fmt(100 * e.position),
            "speed (% of limit)": _fmt(100 * e.velocity),
            "acceleration (% of limit)": _fmt(100 * e.acceleration)} for e in res.envelope]
    clip = [{"counter": k, "at the window's start": res.clipping["at_start"].get(k, "-"),
             "at its end": res.clipping["at_end"].get(k, "-"), "in the window": v}
            for k, v in res.clipping.get("in_window", {}).items()]
    out = [html_table(rows, "Agreement per channel (cabin against vehicle; gain, phase and "
                            "coherence over the excited band)"),
           html_table(false, "False cues: the cabin beyond the threshold, opposite to the "
                             "vehicle"),
           html_table(tilt_rows, f"Tilt ({res.tilt.source})"),
           html_table(env, "Table 1 envelope used by the emulated platform (over the window)"),
           html_table(clip, "Clipping: ticks counted by the emulator's envelope and the "
                            "washout (from /diagnostics, once a second)") if clip else ""]
    if res.flight is not None:
        fr = [{"figure": k, "min": _fmt(lo, 5), "max": _fmt(hi, 5)}
              for k, (lo, hi) in res.to_json()["flight"].items()
              if k in ("altitude_msl_m", "altitude_agl_m", "airspeed_cas_m_s",
                       "airspeed_true_m_s", "load_factor_nz", "phi_rad", "theta_rad")]
        out.append(html_table(fr, "The flight (vehicle/flight)"))
    return [t for t in out if t]


def write_cue_report(res: CueResult, out_dir: str | Path, title: str | None = None) -> Path:
    """``OUT/index.html`` (tables, the plots embedded) and the plots as PNG files."""
    figs = {"traces": plot_traces(res), "spectra": plot_spectra(res), "tilt": plot_tilt(res)}
    if res.envelope:
        figs["envelope"] = plot_envelope(res)
    if res.flight is not None and len(res.flight):
        figs["flight"] = plot_flight(res)
    t0, t1 = res.window_s
    meta = res.meta
    notes = [f"Window: {t1 - t0:.2f} s ({meta.get('window_source', 'given')}); grid "
             f"{res.grid_hz:g} Hz (interval means of both streams). Vehicle: "
             f"{meta.get('vehicle_topic', '/vehicle/imu')}; cabin: "
             f"{meta.get('cabin_topic', '/stewart/imu/data')}; washout preset for the tilt: "
             f"{meta.get('preset') or 'none (the platform attitude)'}.",
             "Thresholds: specific force %s m/s²; rate %s deg/s; tilt rate %g deg/s "
             "(values commonly quoted in the motion-cueing literature; not checked against "
             "their sources here)." % (
                 "/".join(f"{v:g}" for v in res.thresholds.specific_force_m_s2),
                 "/".join(f"{v:g}" for v in res.thresholds.rate_deg_s),
                 res.thresholds.tilt_rate_deg_s),
             f"Every figure is defined in {DOCS}."]
    return write_html(out_dir, title or f"Cue fidelity: {meta.get('bag', '')}", figs,
                      tables(res), notes)


__all__ = ["CHANNELS", "write_cue_report", "plot_traces", "plot_spectra", "plot_tilt",
           "plot_envelope", "plot_flight"]
