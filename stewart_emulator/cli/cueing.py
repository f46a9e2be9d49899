"""``stewart-emulator cueing tune --flight F ... --preset P --out NEW.yaml``: a classical
washout fitted on JSBSim flights inside Table 1 with a margin, judged on held-out flights
beside the preset it started from (``analysis/cue_tune.py``)."""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

COMMAND = "cueing"
HELP = ("motion cueing tools: 'tune' fits a classical washout to JSBSim flights (the cue "
        "error in perception thresholds, inside Table 1 with a margin) and judges it on "
        "held-out flights (needs the extra 'flight')")


def configure(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    t = sub.add_parser("tune", help="fit a washout on flights; judge it on held-out ones")
    t.add_argument("--flight", action="append", required=True, metavar="SCRIPT[:START:DUR]",
                   help="a JSBSim flight to tune on (repeat): a shipped script's name or a "
                   "file, from START s for DUR s")
    t.add_argument("--holdout", action="append", default=[], metavar="SCRIPT[:START:DUR]",
                   help="a flight to judge on, not tuned on (repeat)")
    t.add_argument("--preset", default="mpi_table1", help="the washout to start from (a path "
                   "or a name in config/cueing/; default mpi_table1)")
    t.add_argument("--out", required=True, metavar="NEW.yaml", help="write the tuned preset")
    t.add_argument("--name", default=None, help="the tuned preset's name (default: OUT's stem)")
    t.add_argument("--scenario", default=None, help="the chain's model, host and IMU "
                   "(default: the shipped config/scenarios/default.yaml)")
    t.add_argument("--margin", type=float, default=0.1, help="Table 1 margin: at most 1 - "
                   "MARGIN of each range, speed and acceleration (default 0.1)")
    t.add_argument("--max-evals", type=int, default=300, help="cost evaluations of the fit "
                   "(default 300)")
    t.add_argument("--hold-s", type=float, default=5.0, help="hold of each flight's first "
                   "state (s; as fly's)")
    t.add_argument("--rate-hz", type=float, default=100.0, help="the simulated chain's rate")
    t.add_argument("--json", metavar="OUT.json", help="write the fit, both judgements and the "
                   "OMCT of both chains")


def _records(specs, hold_s):
    import dataclasses

    from stewart_emulator.analysis.cue_tune import FlightSpec, record_flight

    return [record_flight(dataclasses.replace(FlightSpec.parse(s), hold_s=hold_s))
            for s in specs]


def _table(title: str, before, after) -> list[str]:
    lines = [f"{title}: cost (mean (rms error / threshold)^2 over the six channels), inside "
             "Table 1 with the margin"]
    for label in before.flights:
        b, a = before.flights[label], after.flights[label]
        lines.append(f"   {label:<32} {before.washout}: {b['cost']:8.3f} "
                     f"{'inside' if b['violation'] == 0 else 'OUTSIDE'}   {after.washout}: "
                     f"{a['cost']:8.3f} {'inside' if a['violation'] == 0 else 'OUTSIDE'}")
    lines.append(f"   {'mean':<32} {before.washout}: {before.cost:8.3f}"
                 f"{' ' * 10}{after.washout}: {after.cost:8.3f}")
    return lines


def preset_text(res, args, base) -> str:
    """The tuned preset's YAML with a header that says exactly how it was made."""
    import yaml

    from stewart_emulator import __version__
    from stewart_emulator.core.flight import jsbsim_version

    ho = res.holdout
    how = (f"stewart-emulator cueing tune (stewart_emulator {__version__}, JSBSim "
           f"{jsbsim_version()}, {datetime.date.today().isoformat()}) from {base.name} on "
           f"the JSBSim flights {', '.join(args.flight)} (SCRIPT:START_S:DURATION_S, each "
           f"held {args.hold_s:g} s first), the chain simulated at {args.rate_hz:g} Hz "
           f"({args.scenario or 'config/scenarios/default.yaml'}: model, host, IMU; no "
           f"sensor noise); cost: the mean over the flights of the mean over the six cue "
           f"channels of (rms error / perception threshold)^2, thresholds 0.17/0.17/0.28 "
           f"m/s^2 and 3.0/3.6/2.6 deg/s; inside Table 1 with a margin of {args.margin:g} "
           f"over each flight (no clipped or beyond-Table-1 tick, pose within "
           f"{1 - args.margin:g} of range, speed, acceleration); Nelder-Mead, "
           f"{res.evaluations} evaluations; train cost {res.train[0].cost:.3f} -> "
           f"{res.train[1].cost:.3f}")
    if ho is not None:
        how += (f"; held out: {', '.join(args.holdout)}, cost {ho[0].cost:.3f} -> "
                f"{ho[1].cost:.3f}, {'inside' if ho[1].inside else 'NOT inside'} Table 1")
    doc = res.washout.to_dict()
    doc["description"] = (f"classical washout tuned on JSBSim flights for the emulated MPI "
                          f"platform's Table 1 (from {base.name})")
    doc["source"] = how
    head = "\n".join("# " + line for line in _wrap(how, 95))
    return head + "\n" + yaml.safe_dump(doc, sort_keys=False, width=95)


def _wrap(text: str, width: int) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width)


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.cue_tune import omct_gains, tune
    from stewart_emulator.analysis.omct import OMCT_OMEGA_RAD_S, CueingChain
    from stewart_emulator.cli.paths import write_json
    from stewart_emulator.cli.progress import Progress
    from stewart_emulator.core.cueing import load_washout
    from stewart_emulator.core.scenario import load_scenario
    from stewart_emulator.errors import ConfigError
    from stewart_emulator.resources import config_path

    if not 0 <= args.margin < 1:
        raise ConfigError(f"--margin must be in [0, 1), got {args.margin}")
    base = load_washout(args.preset)
    sc = load_scenario(args.scenario or config_path("scenarios", "default.yaml"))
    chain = CueingChain(base, sc.model, sc.host, sc.imu)
    train, holdout = _records(args.flight, args.hold_s), _records(args.holdout, args.hold_s)
    name = args.name or Path(args.out).stem
    prog = Progress("tuning", total=1.0)
    res = tune(base, chain, train, holdout=holdout, name=name, margin=args.margin,
               rate_hz=args.rate_hz, max_evals=args.max_evals, progress=prog.fraction)
    prog.finish(f"{res.evaluations} evaluations")
    for line in _table("tuned on", *res.train):
        print(line, file=sys.stderr)
    if res.holdout is not None:
        for line in _table("held out", *res.holdout):
            print(line, file=sys.stderr)
        ok = res.holdout[1].cost < res.holdout[0].cost and res.holdout[1].inside
        print(f"on the held-out flights {name} {'beats' if ok else 'does NOT beat'} "
              f"{base.name} {'and stays' if res.holdout[1].inside else 'and does NOT stay'} "
              "inside Table 1", file=sys.stderr)
    Path(args.out).write_text(preset_text(res, args, base))
    doc = res.to_json()
    gains = omct_gains([base, res.washout], chain, OMCT_OMEGA_RAD_S)
    doc["omct"] = {"omega_rad_s": list(OMCT_OMEGA_RAD_S), **gains}
    show = (2, 5, 9)  # 0.25, 1.0, 6.31 rad/s
    print("OMCT of the two chains (closed form; gain dB / phase deg at "
          + ", ".join(f"{OMCT_OMEGA_RAD_S[i]:.2f}" for i in show) + " rad/s):", file=sys.stderr)
    for test in gains[base.name]:
        row = "   ".join(
            f"{wo}: " + " ".join(f"{g['gain_db'][i]:+.1f}/{g['phase_deg'][i]:+.0f}" for i in show)
            for wo, g in ((w, gains[w][test]) for w in gains))
        print(f"   {test:<8} {row}", file=sys.stderr)
    write_json(doc, args.json)
    print(args.out)
    return 0
