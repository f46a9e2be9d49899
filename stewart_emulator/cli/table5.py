"""``stewart-emulator table5``: a virtual re-run of the paper's Table 5.

The reduced MPI model (fb 1, 5, 10 Hz, or none: the bare SRS) with tau 0 and 35 ms runs on an
SRS-like host (the preset ``srs_delay_only`` of :mod:`stewart_emulator.core.imu`: 24 ms in
heave, 23 ms in pitch; ``--host srs`` uses the ASSUMED preset whose 14 Hz mode plus shorter pure
delays read as the same 24/23 ms) and is measured with the MPI IMU and the SRS IMU (latencies
identified from the paper's SRS-IMU rows, matched by its raw output; the filtered output adds a
5 Hz Butterworth).  Each row is printed with the paper's value beside it where the paper has
one.  Each configuration is recorded to a bag (setpoint, platform pose, one IMU topic per
device) and analysed with the same code as ``stewart-emulator analyse``: the delay is fitted
to the phase with fb held at the simulated value (a pure delay for the bare SRS).

By default the bags come from a batch simulation of the same chain (``Model.simulate`` of the
platform model, then the host model and the sensor models of
:mod:`stewart_emulator.core.imu`, noise included) -- seconds instead of the ~25 minutes of
real time that ``--pipeline`` takes with the real rclpy nodes (``stewart-emulator run``).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stewart_emulator.cli.paths import write_json

COMMAND = "table5"
HELP = ("virtual re-run of the paper's Table 5: delays with fb held, for fb 1/5/10 Hz and the "
        "bare SRS, tau 0 and 35 ms, MPI and SRS IMU, from recorded bags")

CONFIGS: tuple[tuple[str, float | None], ...] = (
    ("SRS", None), ("1 Hz", 1.0), ("5 Hz", 5.0), ("10 Hz", 10.0))
TAUS_S = (0.0, 0.035)
DOFS_T5 = ("heave", "pitch")
#: (label, profile, raw output, topic)
DEVICES = (("MPI IMU", "mpi_imu", False, "/stewart/imu/data"),
           ("SRS IMU", "srs_imu", False, "/stewart/imu/srs"),
           ("SRS IMU raw", "srs_imu", True, "/stewart/imu/srs_raw"))
#: Which paper row each device row is compared with (the SRS IMU's Table 5 values are matched by
#: its raw output; see core/imu.py PROFILES["srs_imu"]).
PAPER_ROW = {"MPI IMU": "MPI IMU", "SRS IMU raw": "SRS IMU"}
#: The paper's Table 5 (s): device -> config -> (heave tau0, heave tau35, pitch tau0, pitch tau35)
PAPER: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "MPI IMU": {"SRS": (0.024, 0.059, 0.023, 0.058), "1 Hz": (0.012, 0.048, 0.014, 0.051),
                "5 Hz": (0.019, 0.053, 0.018, 0.052), "10 Hz": (0.019, 0.053, 0.018, 0.053)},
    "SRS IMU": {"SRS": (0.046, 0.081, 0.059, 0.094), "1 Hz": (0.042, 0.077, 0.054, 0.089),
                "5 Hz": (0.041, 0.076, 0.054, 0.089), "10 Hz": (0.041, 0.076, 0.054, 0.089)},
}


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out/table5", help="directory for the bags and the report "
                   "(default: out/table5)")
    p.add_argument("--json", metavar="OUT", help="write the table as JSON ('-': stdout)")
    p.add_argument("--pipeline", action="store_true", help="record with the real pipeline "
                   "(stewart-emulator run, real time: about 25 minutes) instead of simulating")
    p.add_argument("--periods", type=int, default=4, help="whole periods per multisine "
                   "(default: 4)")
    p.add_argument("--seed", type=int, default=1, help="IMU noise seed (default: 1)")
    p.add_argument("--rate", type=float, default=250.0, help="sample rate of the simulated "
                   "bags in Hz (default: 250)")
    p.add_argument("--host", default="srs_delay_only", help="host motion, a preset of "
                   "core/imu.py: 'srs_delay_only' (24 ms heave, 23 ms pitch, as the paper "
                   "measured; alias 'delays') or 'srs' (ASSUMED: adds a 14 Hz mode, damping "
                   "0.1) (default: srs_delay_only)")


@dataclass(frozen=True)
class Cell:
    device: str
    config: str
    dof: str
    tau_model_s: float
    tau_s: float
    ci95: tuple[float, float]
    bag: str


def platform_model(config: str, fb_hz: float | None, tau_s: float):
    """The emulated MPI model of one configuration (the bare SRS: only the delay)."""
    from stewart_emulator.core.model import Model

    blocks = [] if fb_hz is None else [{"effect": "platform_filter", "fb_hz": fb_hz}]
    if tau_s > 0:  # (a zero delay block is left out: Model.simulate cannot step it)
        blocks.append({"effect": "delay", "tau_s": tau_s})
    return Model.from_dict({"name": f"{config} tau {tau_s * 1e3:g} ms", "blocks": blocks})


def test_signal(n_periods: int):
    from stewart_emulator.core.signals import Sequence_, default_multisine

    return Sequence_(tuple(default_multisine(d, n_periods=n_periods) for d in DOFS_T5), 1.0)


# --- batch simulation of the pipeline --------------------------------------------------------


#: The host of Table 5: the preset of core/imu.py (the SRS's delays only).
HOST_T5 = "srs_delay_only"


def host(preset: str):
    """A :data:`stewart_emulator.core.imu.HOST_PRESETS` name (``delays``: :data:`HOST_T5`)."""
    from stewart_emulator.core.imu import host_model

    return host_model(HOST_T5 if preset == "delays" else preset)


def simulate_bag(bag: Path, model, n_periods: int, seed: int, rate_hz: float = 250.0,
                 host_preset: str = HOST_T5) -> None:
    """Setpoint, platform pose and the three IMU streams of one configuration, to a bag."""
    from stewart_emulator.core.series import s_to_stamp_ns
    from stewart_emulator.io.bag import BagWriter

    sig = test_signal(n_periods)
    t = np.arange(0.0, sig.duration_s + 1.0, 1.0 / rate_hz)
    u = sig.sample(t)
    v, a = sig.sample_rates(t)
    pos, vel, acc = model.simulate(t, u, v, a)
    hp, hv, ha = host(host_preset).simulate(t, pos, vel, acc)
    ns = (np.round(t * 1e9) + s_to_stamp_ns(1000.0)).astype(np.int64)
    with BagWriter(bag) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", ns, u,
                       "platform_neutral")
        w.write_series("/stewart/platform/pose", "geometry_msgs/msg/PoseStamped", ns, pos,
                       "platform_neutral")
        for i, (_, prof, raw, topic) in enumerate(DEVICES):
            vals = imu_measure(t, hp, hv, ha, prof, raw, seed + i)
            w.write_series(topic, "sensor_msgs/msg/Imu", ns, vals, "imu_link")


def imu_measure(t: np.ndarray, hp: np.ndarray, hv: np.ndarray, ha: np.ndarray, prof_name: str,
                raw: bool, seed: int) -> np.ndarray:
    """IMU columns (n, 10) of a device on the host cabin: specific force and body rate through
    the device's sensor model (filter, latency) plus white noise; attitude ``latency`` old."""
    from stewart_emulator.core.frames import (GRAVITY_M_S2, euler_rates_to_body,
                                              euler_to_matrix, euler_to_quat)
    from stewart_emulator.core.imu import profile
    from stewart_emulator.core.model import delay_signal

    prof = profile(prof_name)
    r = euler_to_matrix(hp[:, 3:6])
    f = np.einsum("nji,nj->ni", r, ha[:, :3] + np.array([0.0, 0.0, GRAVITY_M_S2]))
    w = euler_rates_to_body(hp[:, 3:6], hv[:, 3:6])
    meas, _, _ = prof.model(raw=raw).simulate(t, np.hstack([f, w]))
    rng = np.random.default_rng(seed)
    noise = np.array([prof.accel_noise_m_s2] * 3 + [prof.gyro_noise_rad_s] * 3)
    meas = meas + noise * rng.standard_normal(meas.shape)
    lat = prof.raw_latency_s if raw else prof.latency_s
    rpy = delay_signal(t, hp[:, 3:6], np.full(3, lat))
    return np.hstack([meas, euler_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2])])


# --- the real pipeline -----------------------------------------------------------------------


def pipeline_bags(out: Path, model, n_periods: int, seed: int, tag: str,
                  host_preset: str = HOST_T5) -> dict[str, Path]:
    """Record one configuration with the real nodes, once per IMU profile (real time)."""
    from stewart_emulator.core.imu import profile
    from stewart_emulator.core.scenario import Scenario
    from stewart_emulator.ros.runner import run_scenario

    bags = {}
    for prof in ("mpi_imu", "srs_imu"):
        sc = Scenario(name=f"table5 {tag}", model=model, signal=test_signal(n_periods),
                      host=host(host_preset), imu=profile(prof), imu_seed=seed)
        bag = out / f"{tag}_{prof}"
        print(f"  recording {bag} ({sc.duration_s:.0f} s real time)", file=sys.stderr)
        run_scenario(sc, bag)
        bags[prof] = bag
    return bags


# --- analysis --------------------------------------------------------------------------------


def analyse_cell(series: dict, topic: str, dof: str, fb_hz: float | None, bag: str = ""):
    """The offline ``analyse`` path on one bag's series, output topic and DOF."""
    from stewart_emulator.analysis.report import run_analysis
    from stewart_emulator.cli.analyse import DEFAULT_INPUT, signals_from_series

    inp, out, dof, d_in, d_out, meta = signals_from_series(series[DEFAULT_INPUT],
                                                           series[topic], dof, {"bag": bag})
    return run_analysis(inp, out, dof, d_in, d_out,
                        fb_hz=math.inf if fb_hz is None else fb_hz, meta=meta,
                        title=f"{dof} via {topic}")


def _read(bag: Path, topics: list[str]) -> dict:
    from stewart_emulator.cli.analyse import DEFAULT_INPUT
    from stewart_emulator.io.bag import read_topics

    return read_topics(bag, [DEFAULT_INPUT, *topics])


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.cli.paths import fresh_path
    from stewart_emulator.errors import ConfigError

    if args.periods < 2:
        raise ConfigError("--periods must be at least 2")
    from stewart_emulator.cli.progress import Progress

    out = fresh_path(Path(args.out))
    out.mkdir(parents=True, exist_ok=True)
    cells, results = [], {}
    prog = Progress("table5", total=len(CONFIGS) * len(TAUS_S))
    for config, fb in CONFIGS:
        for tau in TAUS_S:
            tag = f"{config.replace(' ', '').lower()}_tau{int(round(tau * 1e3))}"
            model = platform_model(config, fb, tau)
            sources = _record(out, model, args, tag)
            series = {}
            for bag in {b for b, _ in sources.values()}:
                series[bag] = _read(bag, [t for b, t in sources.values() if b == bag])
            for device, _, _, topic in DEVICES:
                bag, top = sources[device]
                for dof in DOFS_T5:
                    res = analyse_cell(series[bag], top, dof, fb, str(bag))
                    d = res.fits["delay_given_fb"]
                    cells.append(Cell(device, config, dof, tau, d.tau_s, d.ci95, str(bag)))
                    results[(device, config, dof, tau)] = res
            prog.step(note=f"{config}, tau {tau * 1e3:g} ms")
    prog.finish(f"{len(cells)} cells from {len(CONFIGS) * len(TAUS_S)} configurations")
    doc = table_json(cells, args.pipeline)
    print_table(doc)
    write_json(doc, args.json)
    path = write_table_report(out, doc, results)
    print(f"report {path}", file=sys.stderr)
    return 0


def _record(out: Path, model, args, tag: str) -> dict[str, tuple[Path, str]]:
    """Bag and topic per device label for one configuration."""
    if not args.pipeline:
        bag = out / tag
        simulate_bag(bag, model, args.periods, args.seed, args.rate, args.host)
        return {dev: (bag, topic) for dev, _, _, topic in DEVICES}
    bags = pipeline_bags(out, model, args.periods, args.seed, tag, args.host)
    return {"MPI IMU": (bags["mpi_imu"], "/stewart/imu/data"),
            "SRS IMU": (bags["srs_imu"], "/stewart/imu/data"),
            "SRS IMU raw": (bags["srs_imu"], "/stewart/imu/raw")}


def table_json(cells: list[Cell], pipeline: bool) -> dict:
    rows: dict = {}
    for c in cells:
        key = f"{c.dof}_tau{int(round(c.tau_model_s * 1e3))}"
        rows.setdefault(c.device, {}).setdefault(c.config, {})[key] = {
            "tau_s": c.tau_s, "ci95": list(c.ci95)}
    return {"source": "pipeline (real nodes)" if pipeline else
            "batch simulation of the pipeline chain (Model.simulate + core.imu models)",
            "columns": [f"{d}_tau{t}" for d in DOFS_T5 for t in (0, 35)],
            "table": rows, "paper": {dev: {cfg: dict(zip(
                [f"{d}_tau{t}" for d in DOFS_T5 for t in (0, 35)], v))
                for cfg, v in PAPER[src].items()} for dev, src in PAPER_ROW.items()}}


def print_table(doc: dict) -> None:
    w = sys.stderr
    cols = doc["columns"]
    print(f"Table 5 (virtual, {doc['source']}): delay (s) with fb held; the paper's value in "
          "brackets beside the row it corresponds to", file=w)
    print(f"{'':14}" + "".join(f"{c:>18}" for c in cols), file=w)
    for dev, cfgs in doc["table"].items():
        src = PAPER_ROW.get(dev)
        print(dev + (f" (paper: {src} rows)" if src and src != dev else
                     "" if src else " (no paper row: the paper's SRS-IMU values match the raw "
                     "output)"), file=w)
        for cfg, vals in cfgs.items():
            paper = doc["paper"].get(dev, {}).get(cfg, {})
            cells = "".join(
                f"{vals[c]['tau_s']:>10.3f} [{paper[c]:.3f}]" if c in paper else
                f"{vals[c]['tau_s']:>10.3f}        " for c in cols)
            print(f"  {cfg:12}{cells}", file=w)


def write_table_report(out: Path, doc: dict, results: dict) -> Path:
    from stewart_emulator.analysis.criterion import load_criterion
    from stewart_emulator.analysis.report import html_table, plot_bode, plot_nichols, write_html

    rows = []
    for dev, cfgs in doc["table"].items():
        for cfg, vals in cfgs.items():
            row = {"device": dev, "config": cfg}
            paper = doc["paper"].get(dev, {}).get(cfg, {})
            for c in doc["columns"]:
                row[f"{c} (ms)"] = 1e3 * vals[c]["tau_s"]
                if c in paper:
                    row[f"{c} paper"] = 1e3 * paper[c]
            rows.append(row)
    crit = load_criterion()
    figs = {}
    for dof in DOFS_T5:
        sel = [(cfg, results[("MPI IMU", cfg, dof, 0.0)]) for cfg, _ in CONFIGS]
        figs[f"bode_{dof}_mpi_imu_tau0"] = plot_bode(
            [r.df for _, r in sel], labels=[c for c, _ in sel],
            title=f"{dof}, MPI IMU, tau 0 (paper Fig. 7)")
        figs[f"nichols_{dof}_mpi_imu_tau0"] = plot_nichols(
            [crit.check(r.df) for _, r in sel], labels=[c for c, _ in sel],
            title=f"{dof}, MPI IMU, tau 0 (paper Fig. 8)").figure
    return write_html(out, "Table 5, virtual re-run", figs,
                      [html_table(rows, "delay with fb held (ms); paper values beside")],
                      [doc["source"]])
