"""``stewart-emulator compare BAG --model A.yaml [--model B.yaml ...]``: each model against
the measurement, with the one documented error (docs/diagnosis.md), the per-line residual
(measured over model) with its 95 % band, the lines outside the measurement's uncertainty and
the time-domain residual.

Topics and DOF default as in ``analyse``: input ``/stewart/setpoint``; output
``/stewart/imu/data`` when recorded, else ``/stewart/platform/pose``; the DOF most excited.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stewart_emulator.cli.analyse import DEFAULT_INPUT, resolve_topics  # noqa: F401
from stewart_emulator.io.measurement import load_measurement  # noqa: F401  (re-exported)
from stewart_emulator.cli.integrity import add_strict_option, announce, truncation_json
from stewart_emulator.cli.paths import write_json
from stewart_emulator.core.dofs import DOFS

COMMAND = "compare"
HELP = "each model against a recorded test: the error per model and where it fails"



def add_measurement_options(p: argparse.ArgumentParser, many_bags: bool = False) -> None:
    """Options shared by ``compare`` and ``diagnose``."""
    if many_bags:
        p.add_argument("bag", nargs="+", help="rosbag2 directory or .mcap file; several runs "
                       "of the same test at different amplitudes reveal amplitude dependence")
    else:
        p.add_argument("bag", help="rosbag2 directory or .mcap file")
    p.add_argument("--dof", choices=DOFS, help="default: the DOF most excited in the input")
    p.add_argument("--input-topic", default=None, help=f"default {DEFAULT_INPUT}")
    p.add_argument("--output-topic", default=None, help="default /stewart/imu/data if "
                   "recorded, else /stewart/platform/pose")
    p.add_argument("--period-s", type=float, default=None, help="test-signal period (default: "
                   "found from the input spectrum)")
    p.add_argument("--sensor-model", choices=("average", "instant"), default="average",
                   help="how a rate or acceleration output reads the motion: the mean over its "
                   "sample interval centred on the stamp (an integrating digital IMU; default) "
                   "or the value at the stamp")
    p.add_argument("--estimator", choices=("auto", "lines", "fir"), default="auto",
                   help="lines: a periodic test signal's lines; fir: any input (sweep, chirp, "
                   "step, ordinary run); auto (default): lines when the input holds at least "
                   "two whole periods with 90%% of its power on the lines, else fir (the "
                   "choice and its reason are printed and in the JSON)")
    p.add_argument("--json", metavar="OUT", help="write the result as JSON ('-': stdout)")
    p.add_argument("--report", metavar="DIR", help="write an HTML report with plots to DIR")
    add_strict_option(p)


def load_checked(args, bags):
    """The measurement of ``bags`` with each cut bag announced (or, ``--strict``, refused)
    as it is read; the report notes: the bags' truncations, the emulator's limiting, then
    the estimator choices; and per bag its :class:`~stewart_emulator.io.limiting.Limiting`
    (None: no emulator diagnostics in it), a bag whose motion was limited announced too.
    """
    from stewart_emulator.cli.analyse import limiting_announced
    from stewart_emulator.io.bag import reading_once
    from stewart_emulator.io.limiting import DIAGNOSTICS_TOPIC
    from stewart_emulator.io.measurement import DEFAULT_INPUT, load_measurement_checked

    with reading_once(also=[DIAGNOSTICS_TOPIC]):  # one bag's files read once for both
        meas, cuts = load_measurement_checked(bags, args.input_topic, args.output_topic,
                                              args.dof, args.period_s, args.sensor_model,
                                              args.estimator, strict=args.strict,
                                              on_truncation=announce)
        limits = [limiting_announced(b, args.input_topic or DEFAULT_INPUT) for b in bags]
    limited = [lim.text() for lim in limits if lim is not None and lim.limited_ticks > 0]
    choices = [f"{c['run']}: estimator {c['estimator']} ({c['requested']}): {c['reason']}"
               for c in meas.estimator_choices()]
    for line in choices:
        print(line, file=sys.stderr)
    return meas, cuts, [f"Warning: {c.text()}" for c in cuts if c is not None] \
        + [f"Warning: {line}" for line in limited] + choices, limits


def limiting_json(limits) -> dict | list | None:
    """The JSON ``"limited"``: a bag's :class:`~stewart_emulator.io.limiting.Limiting` (a list
    for several bags; None where a bag has no emulator diagnostics)."""
    docs = [None if lim is None else lim.to_json() for lim in limits]
    return docs if len(docs) > 1 else docs[0]


def configure(p: argparse.ArgumentParser) -> None:
    add_measurement_options(p)
    p.add_argument("--model", action="append", required=True, metavar="MODEL.yaml",
                   help="a model YAML (repeat to compare several)")


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.compare import compare
    from stewart_emulator.core.model import Model

    models = [(Path(p).stem, Model.load(p)) for p in args.model]
    meas, cuts, notes, limits = load_checked(args, [args.bag])
    res = compare(meas, models)
    doc = res.to_json()
    doc["estimator"] = meas.estimator
    doc["estimator_choices"] = meas.estimator_choices()
    doc["truncated"] = truncation_json(cuts[0])
    doc["limited"] = limiting_json(limits)
    for m in res.models:
        print(f"{res.dof}: {m.model:24s} error {m.error:.4f}  reduced chi2 "
              f"{m.reduced_chi2:9.3g}  lines outside {len(m.outside_hz):2d}  time RMS "
              f"residual {m.time_rms_residual:.3g}", file=sys.stderr)
    write_json(doc, args.json)
    if args.report:
        from stewart_emulator.analysis.compare_report import write_compare_report

        print(f"report {write_compare_report(res, args.report, notes)}", file=sys.stderr)
    return 0
