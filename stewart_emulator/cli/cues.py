"""``stewart-emulator cues BAG [--json OUT] [--report DIR]``: the cue fidelity of a recording
with a vehicle input: per channel the vehicle's cue against the cabin's IMU, false cues,
tilt rate, the Table 1 envelope used, the clipping (``analysis/cues.py``)."""

from __future__ import annotations

import argparse
import sys

COMMAND = "cues"
HELP = ("cue fidelity of a recording with a vehicle input (vehicle/imu against the cabin's "
        "stewart/imu/data): traces, rms error, correlation, gain/phase/coherence over the "
        "excited band, false cues, tilt rate, Table 1 envelope, clipping; HTML and JSON")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="a recording with the vehicle's and the cabin's IMU streams "
                   "(stewart-emulator fly writes one)")
    p.add_argument("--json", metavar="OUT.json", help="write every figure as JSON")
    p.add_argument("--report", metavar="DIR", help="write DIR/index.html and its PNG plots")
    p.add_argument("--preset", metavar="PRESET", default=None, help="the washout preset the "
                   "run used, for the tilt (a path or a name in config/cueing/; default: the "
                   "one the cueing node reported)")
    p.add_argument("--window", nargs=2, type=float, metavar=("START", "END"), default=None,
                   help="the window (stamps, s; default: the flight's, from vehicle/flight, "
                   "else where both IMU streams overlap)")
    p.add_argument("--vehicle-topic", default="/vehicle/imu")
    p.add_argument("--cabin-topic", default="/stewart/imu/data")
    p.add_argument("--grid-hz", type=float, default=50.0, help="the common grid both streams "
                   "are averaged onto (Hz; default 50)")
    p.add_argument("--sf-thresholds", nargs=3, type=float, metavar=("X", "Y", "Z"),
                   default=None, help="specific-force thresholds surge, sway, heave (m/s^2; "
                   "default 0.17 0.17 0.28)")
    p.add_argument("--rate-thresholds", nargs=3, type=float, metavar=("P", "Q", "R"),
                   default=None, help="rate thresholds roll, pitch, yaw (deg/s; default "
                   "3.0 3.6 2.6)")
    p.add_argument("--tilt-rate", type=float, default=3.0, help="tilt-rate threshold (deg/s; "
                   "default 3)")


def thresholds_of(args):
    from stewart_emulator.analysis.cues import Thresholds

    d = Thresholds()
    return Thresholds(tuple(args.sf_thresholds or d.specific_force_m_s2),
                      tuple(args.rate_thresholds or d.rate_deg_s), float(args.tilt_rate))


def cue_result(bag, *, preset=None, window=None, vehicle_topic="/vehicle/imu",
               cabin_topic="/stewart/imu/data", grid_hz: float = 50.0, thresholds=None):
    """The :class:`~stewart_emulator.analysis.cues.CueResult` of a bag."""
    from stewart_emulator.analysis.cues import Thresholds, cue_fidelity
    from stewart_emulator.io.cue_inputs import load_cue_inputs

    kw = load_cue_inputs(bag, vehicle_topic=vehicle_topic, cabin_topic=cabin_topic,
                         window=tuple(window) if window else None, preset=preset)
    return cue_fidelity(kw.pop("vehicle"), kw.pop("cabin"), kw.pop("window"), **kw,
                        thresholds=thresholds or Thresholds(), grid_hz=grid_hz)


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.cues_report import write_cue_report
    from stewart_emulator.cli.paths import write_json

    res = cue_result(args.bag, preset=args.preset, window=args.window,
                     vehicle_topic=args.vehicle_topic, cabin_topic=args.cabin_topic,
                     grid_hz=args.grid_hz, thresholds=thresholds_of(args))
    for line in res.summary_lines():
        print(line, file=sys.stderr)
    if args.json:
        write_json(res.to_json(), args.json)
        print(args.json)
    if args.report:
        print(write_cue_report(res, args.report))
    return 0
