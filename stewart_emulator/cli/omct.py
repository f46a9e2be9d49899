"""``stewart-emulator omct [SCENARIO.yaml] --cueing PRESET.yaml --out DIR``: the objective
motion cueing test (ICAO 9625 4th ed.) of the whole chain, on the real pipeline, recorded and
reported beside the chain's prediction."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from stewart_emulator.cli.paths import write_json
from stewart_emulator.errors import ConfigError

COMMAND = "omct"
HELP = ("objective motion cueing test of the whole chain (washout, emulated platform, host, "
        "IMU): sinusoidal vehicle motion at the 12 OMCT frequencies through cueing_node and "
        "the pipeline, recorded, reduced to gain and phase with 95% intervals beside the "
        "prediction, judged (the acceptance, and the boundaries when given) and reported")
#: Exit code of an OMCT that ran and fails: its acceptance (a checked line disagrees with the
#: prediction) or its boundaries (a line outside, or none covered).  0 passes, 2 bad input,
#: 1 internal error (``cli/main.py``); 3 is ``run``'s unfit recording.
EXIT_FAILS = 4
EPILOG = ("exit codes: 0 the OMCT passes (the acceptance holds and, with --boundaries, every "
          "line they cover is inside); 4 it fails (one line on stderr says why: the lines "
          "that disagree or lie outside, by how much); 2 bad input; 1 internal error")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario YAML giving the model, host, IMU and "
                   "rates (its signals are not used; default: config/scenarios/default.yaml)")
    p.add_argument("--cueing", metavar="PRESET.yaml", default="mpi_table1",
                   help="washout preset: a file or a name in config/cueing/ (default: "
                   "mpi_table1)")
    p.add_argument("--model", metavar="MODEL.yaml", help="emulate this model instead of the "
                   "scenario's")
    p.add_argument("--out", default="out/omct", help="run directory (default: out/omct)")
    p.add_argument("--quick", action="store_true", help="fewer and shorter periods per "
                   "frequency: the motion lasts 14.6 min over the 12 frequencies (29 min "
                   "with --sequential), 42 s with --omega-min 3.9. Default: the full test, "
                   "measured 29 min 39 s with the groups at once (its motion 29.3 min per "
                   "group; 59 min with --sequential). The command prints its estimate at "
                   "start")
    p.add_argument("--omega-min", type=float, default=0.0, metavar="W",
                   help="leave out OMCT frequencies below W rad/s (--quick --omega-min 3.9: "
                   "the four from 3.98 rad/s, the pipeline test's cut)")
    p.add_argument("--omega-max", type=float, default=1e9, metavar="W",
                   help="leave out OMCT frequencies above W rad/s")
    p.add_argument("--rate-hz", type=float, help="emulator, cueing, vehicle and IMU rate "
                   "(default: the scenario's)")
    p.add_argument("--tests", nargs="+", metavar="TEST", help="tests to reduce (names or "
                   "numbers 1-10; default: all)")
    p.add_argument("--sequential", action="store_true", help="run the test groups one after "
                   "the other, twice as long (default: at once, each in its own namespace)")
    p.add_argument("--one-at-a-time", action="store_true", help="drive each test alone, "
                   "as ICAO 9625 does: one recording per test, one DOF at one frequency, "
                   "nothing else moving (default: grouped, each group's three drives at "
                   "once); on the pipeline two recordings at a time, each on its own "
                   "pipeline. Its motion, as planned (not measured): 146.7 min (about 2 h 27 "
                   "min) over the ten tests and 12 frequencies, 72.9 min with --quick, "
                   "293.5 min with --sequential; --tests plans only those tests")
    p.add_argument("--amplitudes", metavar="FILE", help="with --one-at-a-time: the drive "
                   "amplitudes per test (YAML: a unit, one value per frequency or a single "
                   "one; format in docs/cueing.md), e.g. ICAO 9625's tables as you hold "
                   "them (none ship: not available to this project); tests the file leaves "
                   "out get the project's per-chain amplitudes, and the report says which")
    p.add_argument("--dry-run", action="store_true", help="simulate the chain without ROS "
                   "(no bags; the report says so)")
    p.add_argument("--reduce", metavar="RUN_DIR", help="reduce and report a recorded run "
                   "instead of running one")
    p.epilog = EPILOG
    p.add_argument("--boundaries", metavar="FILE", help="OMCT boundaries per test and frequency "
                   "(YAML: gain in dB, phase unwrapped in deg; format in docs/cueing.md; none "
                   "ship with the package): they decide the verdict and the exit code with "
                   "the acceptance")
    p.add_argument("--criterion", metavar="FILE", help="Nichols criterion (default: the "
                   "shipped config/criteria/advani_hosman.yaml, an approximation)")
    p.add_argument("--json", metavar="OUT", help="write the result as JSON ('-': stdout)")
    p.add_argument("--domain-id", metavar="ID", default=None, help="ROS domain id to run in, "
                   "0..232 (Fast DDS refuses above 232; default: ROS_DOMAIN_ID, checked the "
                   "same way)")


def _scenario(args):
    from stewart_emulator.core.model import Model
    from stewart_emulator.core.scenario import load_scenario
    from stewart_emulator.resources import config_path

    sc = load_scenario(Path(args.scenario) if args.scenario
                       else config_path("scenarios", "default.yaml"))
    if args.model:
        sc = dataclasses.replace(sc, model=Model.load(args.model))
    if args.rate_hz:
        if not args.rate_hz > 0:
            raise ConfigError("--rate-hz must be > 0")
        sc = dataclasses.replace(sc, rate_hz=args.rate_hz, command_rate_hz=args.rate_hz,
                                 imu_rate_hz=args.rate_hz)
    return sc


def _plan(args, chain):
    """The plan and its :class:`~stewart_emulator.analysis.omct_plan.Drive`."""
    from stewart_emulator.analysis.omct import (
        FULL_TIMING, OMCT_OMEGA_RAD_S, QUICK_TIMING, plan_omct, test_by_name)
    from stewart_emulator.analysis.omct_plan import (
        grouped_drive, over_table1, plan_one_at_a_time)

    omegas = [w for w in OMCT_OMEGA_RAD_S if args.omega_min <= w <= args.omega_max]
    if not omegas:
        raise ConfigError(f"no OMCT frequency in [{args.omega_min:g}, {args.omega_max:g}] "
                          "rad/s")
    timing = QUICK_TIMING if args.quick else FULL_TIMING
    tests = [test_by_name(t) for t in args.tests] if args.tests else None
    if not args.one_at_a_time:
        return plan_omct(chain, omegas, timing), grouped_drive(tests)
    plan, drive = plan_one_at_a_time(chain, omegas, timing, args.amplitude_file, tests)
    for name, w, share in over_table1(chain, plan):
        print(f"warning: test {name} at {w:.3g} rad/s: the emulated platform's predicted "
              f"motion takes {share:.2f} of Table 1: the chain limits there and the "
              "closed-form prediction does not hold", file=sys.stderr)
    return plan, drive


def _amplitudes(args):
    """The amplitude file, read (or refused, one line) before anything runs."""
    from stewart_emulator.analysis.omct_plan import load_amplitudes

    if args.amplitudes and not args.one_at_a_time:
        raise ConfigError("--amplitudes drives each test alone: give --one-at-a-time too")
    if args.amplitudes and args.reduce:
        raise ConfigError("--amplitudes plans a run: a reduction reads its recorded plan")
    return load_amplitudes(args.amplitudes) if args.amplitudes else None


def _print_drive(drive) -> None:
    print(drive.describe(), file=sys.stderr)
    print("departures from ICAO 9625 that remain (the report's header, docs/cueing.md): "
          + "; ".join(t for t, _ in drive.departure_items()), file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.omct import CueingChain
    from stewart_emulator.analysis.omct_report import load_boundaries, write_report
    from stewart_emulator.core.cueing import load_washout
    from stewart_emulator.io.omct import reduce_recording, save_run

    from stewart_emulator.ros.domain import check_domain_id, environment_domain_id

    if args.domain_id is not None:
        args.domain_id = check_domain_id(args.domain_id, "--domain-id")
    elif not (args.dry_run or args.reduce):
        environment_domain_id()  # what the run would take: refused now, not after discovery
    bounds = load_boundaries(args.boundaries) if args.boundaries else None
    args.amplitude_file = _amplitudes(args)
    out = Path(args.reduce or args.out)
    if args.dry_run:
        result = _dry_run(args)
    else:
        if not args.reduce:
            sc = _scenario(args)
            washout = load_washout(args.cueing)
            chain = CueingChain(washout, sc.model, sc.host, sc.imu)
            plan, drive = _plan(args, chain)
            runs = _record(args, sc, washout, plan, out)
            save_run(out, chain, plan, runs, {
                "drive": drive.to_dict(),
                "scenario": sc.name, "preset": str(args.cueing), "rate_hz": sc.rate_hz,
                "imu_rate_hz": sc.imu_rate_hz, "timing": "quick" if args.quick else "full",
                "recorded": "real nodes on DDS, MCAP bags " + ", ".join(
                    str(r.bag) for r in runs)})
        result = reduce_recording(out, args.tests)
    result = result.with_boundaries(bounds)
    report = write_report(result, out / "report", criterion_path=args.criterion)
    _print_drive(result.drive)
    for row in result.summary():
        inside = row.get("inside boundaries", "")
        extra = ("" if bounds is None else f"; boundaries: {inside}"
                 + ("" if inside == "not covered" else " inside"))
        n = row["checked lines"]
        worst = ("" if not n else f"; worst {row['worst |Δ gain|, checked (dB)']:.2f} dB, "
                 f"{row['worst |Δ phase|, checked (deg)']:.1f} deg")
        agree = (f"{row['checked lines that agree']:2d} of {n:2d} checked lines agree" if n
                 else "no line checked (predicted gain < -20 dB)")
        print(f"test {row['test']:22s} {agree} ({row['lines']} lines{worst}{extra})",
              file=sys.stderr)
    print(result.verdict(), file=sys.stderr)
    if args.json:
        write_json(json.loads(json.dumps(result.to_dict(), default=float)), args.json)
    print(report)
    return 0 if result.ok else EXIT_FAILS


def _record(args, sc, washout, plan, out: Path):
    from stewart_emulator.cli.progress import Progress
    from stewart_emulator.ros.omct_runner import run_omct

    from stewart_emulator.analysis.omct_plan import batches

    todo = batches(plan, args.sequential)
    lengths = [sc.lead_s + max(plan.duration_s(g) for g in b) + sc.tail_s for b in todo]
    total = sum(lengths)
    what = (f"{len(plan.groups)} recordings, one test each, {len(todo[0])} at a time"
            if plan.one_at_a_time else ", ".join(plan.groups) + " groups")
    print(f"OMCT: {len(plan.omegas)} frequencies, {what}, about {total:.0f} s in real time "
          f"(planned); {washout.describe()} -> {sc.model.describe()} -> host "
          f"{sc.host.describe()} -> {sc.imu.name}", file=sys.stderr)
    prog = Progress("omct", total=1.0)
    runs, done = [], 0.0
    for b, length in zip(todo, lengths):
        runs += run_omct(sc, washout, plan, out, b, concurrent=True,
                         domain_id=args.domain_id,
                         progress=lambda f, d=done, n=length: prog.fraction(
                             min(1.0, (d + f * n) / total)))
        done += length
    prog.finish(", ".join(f"{r.group}: {r.bag}" for r in runs))
    from stewart_emulator.ros.omct_runner import starved

    for r in runs:
        why = starved(r.counters)
        if why:
            print(f"warning: group {r.group}: {why}: the process was starved of CPU; this "
                  "recording is not a clean measurement", file=sys.stderr)
    return runs


def _dry_run(args):
    from stewart_emulator.analysis.omct import CueingChain, simulate_omct, test_by_name
    from stewart_emulator.core.cueing import load_washout

    sc = _scenario(args)
    chain = CueingChain(load_washout(args.cueing), sc.model, sc.host, sc.imu)
    plan, drive = _plan(args, chain)
    tests = [test_by_name(t) for t in args.tests] if args.tests else None
    return simulate_omct(chain, plan, sc.rate_hz, seed=sc.imu_seed, tests=tests, meta={
        "drive": drive.to_dict(),
        "recorded": "NO: a dry run (the chain simulated without ROS)", "preset": args.cueing})
