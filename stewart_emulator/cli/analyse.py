"""``stewart-emulator analyse BAG``: describing functions with uncertainty, fits and plots.

Defaults: input ``/stewart/setpoint``; output ``/stewart/imu/data`` when the bag has it, else
``/stewart/platform/pose``; DOF = the one most excited in the input.  The output is converted
to a derivative domain by its message type (IMU: acceleration less gravity in the neutral
frame for translations, Euler-angle rates for rotations; pose: position), and each line is
referred back to the input's domain analytically.
"""

from __future__ import annotations

import argparse
import math
import sys

from stewart_emulator.cli.integrity import add_strict_option, announce
from stewart_emulator.cli.paths import write_json
from stewart_emulator.core.dofs import DOFS

COMMAND = "analyse"
HELP = ("describing functions of a recorded test with 95% intervals, delay and first-order "
        "fits, Bode and Nichols plots")

# Loading lives with the measurement, below the CLI (re-exported for callers).
from stewart_emulator.io.measurement import (  # noqa: E402,F401
    DEFAULT_INPUT, DEFAULT_OUTPUTS, resolve_topics)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="rosbag2 directory or .mcap file")
    p.add_argument("--input-topic", default=None, help=f"default {DEFAULT_INPUT}")
    p.add_argument("--output-topic", default=None, help="default /stewart/imu/data if "
                   "recorded, else /stewart/platform/pose")
    p.add_argument("--dof", choices=DOFS, help="default: the DOF most excited in the input")
    p.add_argument("--json", metavar="OUT", help="write the results as JSON ('-': stdout)")
    p.add_argument("--report", metavar="DIR", help="write an HTML report with plots to DIR")
    p.add_argument("--fb-hz", type=float, default=None, help="break frequency held in the "
                   "delay fit (default: from --model, else fitted)")
    p.add_argument("--model", metavar="M", help="model YAML: overlay, and fb for the delay fit")
    p.add_argument("--period-s", type=float, default=None, help="test-signal period (default: "
                   "found from the input spectrum)")
    p.add_argument("--skip-periods", type=int, default=0, help="whole periods to drop at the "
                   "start (default 0; a start-up transient is dropped automatically)")
    p.add_argument("--estimator", choices=("auto", "lines", "fir"), default="auto",
                   help="lines: a periodic test signal's lines; fir: any input (sweep, chirp, "
                   "step, ordinary run); auto (default): lines when the input holds at least "
                   "two whole periods with 90%% of its power on the lines, else fir (the "
                   "choice and its reason are printed and in the JSON)")
    p.add_argument("--criterion", metavar="YAML", help="motion-fidelity criterion (default: "
                   "config/criteria/advani_hosman.yaml)")
    add_strict_option(p)


def load_signals(bag: str, input_topic: str | None, output_topic: str | None,
                 dof: str | None):
    """Read the bag and return ``(inp, out, dof, in_domain, out_domain, meta)``."""
    return load_signals_checked(bag, input_topic, output_topic, dof)[0]


def load_signals_checked(bag: str, input_topic: str | None, output_topic: str | None,
                         dof: str | None):
    """:func:`load_signals` and the bag's :class:`~stewart_emulator.io.truncation.
    Truncation` (None when whole; also in ``meta["truncated"]`` as JSON)."""
    from stewart_emulator.cli.integrity import truncation_json
    from stewart_emulator.io.bag import read_series

    in_topic, out_topic = resolve_topics(bag, input_topic, output_topic)
    got = read_series(bag, [in_topic, out_topic])
    meta = {"bag": str(bag), "truncated": truncation_json(got.truncation)}
    return signals_from_series(got.series[in_topic], got.series[out_topic], dof,
                               meta), got.truncation


def signals_from_series(inp, out, dof: str | None, meta: dict | None = None):
    """``(inp, out, dof, in_domain, out_domain, meta)`` from two TimeSeries (see
    :func:`~stewart_emulator.analysis.describing.dof_signal` for the domains)."""
    from stewart_emulator.analysis.describing import dof_signal, most_excited_dof

    dof = dof or most_excited_dof(inp)
    if len(inp):  # the output before the first input is no part of the measurement
        out = out.since(float(inp.t_s[0]))
    t_in, x_in, d_in = dof_signal(inp, dof)
    t_out, x_out, d_out = dof_signal(out, dof)
    meta = {**(meta or {}), "input_topic": inp.topic, "output_topic": out.topic,
            "input_domain": d_in, "output_domain": d_out}
    return (t_in, x_in), (t_out, x_out), dof, d_in, d_out, meta


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.criterion import load_criterion
    from stewart_emulator.analysis.report import run_analysis, write_report
    from stewart_emulator.core.model import Model
    from stewart_emulator.errors import ConfigError
    from stewart_emulator.io.bag import reading_once
    from stewart_emulator.io.limiting import DIAGNOSTICS_TOPIC

    if args.fb_hz is not None and not (args.fb_hz > 0 and math.isfinite(args.fb_hz)):
        raise ConfigError(f"--fb-hz must be a positive number, got {args.fb_hz}")
    model = Model.load(args.model) if args.model else None
    crit = load_criterion(args.criterion)
    with reading_once(also=[DIAGNOSTICS_TOPIC]):  # the bag's files read once for both
        signals, truncation = load_signals_checked(args.bag, args.input_topic,
                                                   args.output_topic, args.dof)
        announce(truncation, args.strict)
        inp, out, dof, d_in, d_out, meta = signals
        limiting = limiting_announced(args.bag, meta["input_topic"])
    res = run_analysis(inp, out, dof, d_in, d_out, fb_hz=args.fb_hz, model=model,
                       criterion=crit, meta=meta, period_s=args.period_s,
                       skip_periods=args.skip_periods, estimator=args.estimator,
                       title=f"{dof}: {meta['output_topic']} over {meta['input_topic']}")
    doc = res.to_json()
    doc["limited"] = None if limiting is None else limiting.to_json()
    print_summary(doc)
    write_json(doc, args.json)
    if args.report:
        path = write_report(res, args.report, notes=[
            f"Warning: {limiting.text()}"] if limiting and limiting.limited_ticks else [])
        print(f"report {path}", file=sys.stderr)
    return 0


def limiting_announced(bag, setpoint_topic: str):
    """The bag's :class:`~stewart_emulator.io.limiting.Limiting` over ``setpoint_topic``
    (None: no emulator diagnostics in it), its warning printed when the emulator limited."""
    from stewart_emulator.io.limiting import recording_limiting

    lim = recording_limiting(bag, setpoint_topic)
    if lim is not None and lim.limited_ticks > 0:
        print(f"warning: {lim.text()}", file=sys.stderr)
    return lim


def print_summary(doc: dict) -> None:
    """A readable table of the lines and fits on stderr."""
    w = sys.stderr
    choice = doc.get("estimator_choice")
    if choice:
        print(f"{doc['dof']}: estimator {choice['estimator']} ({choice['requested']}): "
              f"{choice['reason']}", file=w)
    if doc.get("estimator", "lines") == "lines":
        print(f"{doc['dof']}: {doc['n_periods']} periods of {doc['period_s']:.3g} s, "
              f"noise ratio {doc['noise_ratio']:.3g}", file=w)
    else:
        print(f"{doc['dof']}: {doc['estimate']['note']}; noise ratio "
              f"{doc['noise_ratio']:.3g}", file=w)
    print(f"{'f (Hz)':>8} {'gain':>8} {'95% CI':>18} {'phase':>8} {'95% CI (deg)':>18} "
          f"{'coh':>6}", file=w)
    for ln in doc["lines"]:
        g, p = ln["gain_ci95"], ln["phase_ci95_deg"]
        print(f"{ln['freq_hz']:8.3f} {ln['gain']:8.4f} [{g[0]:7.4f}, {g[1]:7.4f}] "
              f"{ln['phase_deg']:8.2f} [{p[0]:7.2f}, {p[1]:7.2f}] {ln['coherence']:6.3f}",
              file=w)
    from stewart_emulator.analysis.report import headline

    for line in headline(doc):  # the report heads with the same lines
        print(line, file=w)
