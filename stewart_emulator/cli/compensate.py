"""``stewart-emulator compensate BAG --target T.yaml --sensor S --write-model E.yaml``.

From the recording alone (the emulated pose and the IMU), identify the host motion system's
chain per driven DOF with the named sensor's own model taken out, and write the model the
emulator must run so that the cabin moves like the target (docs/compensation.md).
"""

from __future__ import annotations

import argparse
import sys

from stewart_emulator.cli.integrity import add_strict_option, announce, truncation_json
from stewart_emulator.cli.paths import write_json
from stewart_emulator.core.dofs import DOFS

COMMAND = "compensate"
HELP = ("identify the host chain from a recording (sensor taken out) and write the emulator "
        "model that makes the cabin move like a target")

POSE_TOPIC = "/stewart/platform/pose"
SETPOINT_TOPIC = "/stewart/setpoint"
IMU_TOPIC = "/stewart/imu/data"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="rosbag2 directory or .mcap file with the pose and the IMU")
    p.add_argument("--target", required=True, metavar="TARGET.yaml",
                   help="the platform model the cabin should move like")
    p.add_argument("--sensor", required=True, metavar="{mpi_imu,srs_imu,ideal,FILE}",
                   help="the IMU that measured the cabin: a profile name or a model file "
                   "(its dynamics are taken out and never compensated)")
    p.add_argument("--write-model", required=True, metavar="EMULATOR.yaml",
                   help="where to write the compensated emulator model")
    p.add_argument("--dof", action="append", choices=DOFS, default=None,
                   help="DOF to compensate (repeatable; default: every DOF the bag excites)")
    p.add_argument("--json", metavar="OUT", help="write the results as JSON ('-': stdout)")
    p.add_argument("--report", metavar="DIR", help="write Bode and Nichols plots of target, "
                   "before and after (predicted) per DOF to DIR/<dof>/")
    p.add_argument("--gain-limit-db", type=float, default=6.0,
                   help="largest gain of a mode inverse (default 6 dB)")
    p.add_argument("--period-s", type=float, default=None, help="test-signal period (default: "
                   "found from the input spectrum)")
    add_strict_option(p)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from stewart_emulator.analysis.compensate import compensate, sensor_model
    from stewart_emulator.core.model import Model
    from stewart_emulator.errors import BagFormatError
    from stewart_emulator.io.bag import list_topics, read_series

    target = Model.load(args.target)
    sensor = sensor_model(args.sensor)
    topics = list_topics(args.bag)
    for t in (SETPOINT_TOPIC, POSE_TOPIC, IMU_TOPIC):
        if t not in topics:
            raise BagFormatError(f"{args.bag}: no topic {t} (topics: "
                                 f"{', '.join(sorted(topics)) or 'none'})")
    got = read_series(args.bag, [SETPOINT_TOPIC, POSE_TOPIC, IMU_TOPIC])
    announce(got.truncation, args.strict)
    setpoint, pose, imu = (got.series[t] for t in (SETPOINT_TOPIC, POSE_TOPIC, IMU_TOPIC))
    res = compensate(setpoint, pose, imu, target, sensor, sensor_name=args.sensor,
                     dofs=args.dof, gain_limit_db=args.gain_limit_db, period_s=args.period_s)
    print(res.summary(), file=sys.stderr)
    estimators = {d: r.before_df.extra.get("estimator", "lines") for d, r in res.dofs.items()}
    choices = {d: r.before_df.extra.get("estimator_choice") for d, r in res.dofs.items()}
    for d, r in res.dofs.items():
        if choices[d]:
            print(f"{d}: estimator {choices[d]['estimator']} ({choices[d]['requested']}): "
                  f"{choices[d]['reason']}", file=sys.stderr)
        if estimators[d] == "fir":  # not a periodic test signal: say how it was measured
            from stewart_emulator.analysis.spectral import estimator_note
            print(f"{d}: {estimator_note(r.before_df)}", file=sys.stderr)
    res.model.save(args.write_model)
    print(f"model {args.write_model}", file=sys.stderr)
    doc = res.to_json()
    doc["bag"] = str(args.bag)
    doc["written"] = str(args.write_model)
    doc["estimator"] = estimators
    doc["estimator_choice"] = choices
    doc["truncated"] = truncation_json(got.truncation)
    write_json(doc, args.json)
    if args.report:
        warn = [f"Warning: {got.truncation.text()}"] if got.truncation is not None else []
        for d, r in res.dofs.items():
            path = _report(Path(args.report) / d, d, r, target, warn)
            print(f"report {path}", file=sys.stderr)
    return 0


def _report(out_dir, dof, r, target, warn=()):
    from stewart_emulator.analysis.compensate import BEFORE_AFTER, write_fidelity_report
    from stewart_emulator.analysis.report import html_table

    rows = [{"freq_hz": b.freq_hz, "before gain dB": b.gain_db, "before phase deg": b.phase_deg,
             "after gain dB (pred.)": a.gain_db, "after phase deg (pred.)": a.phase_deg}
            for b, a in zip(r.before, r.after)]
    choice = r.before_df.extra.get("estimator_choice")
    notes = [*warn] + ([f"estimator {choice['estimator']} ({choice['requested']}): "
                        f"{choice['reason']}"] if choice else []) + [
             f"host: {r.host.describe()}",
             f"error against the target {r.error_before:.3g} -> {r.error_after:.3g} "
             "(predicted: measured host lines times the new emulator model)"]
    return write_fidelity_report(out_dir, dof, [r.before_df, r.after_df], BEFORE_AFTER,
                                 target, [html_table(rows, "cabin over target per line")],
                                 notes)
