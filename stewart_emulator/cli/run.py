"""``stewart-emulator run [SCENARIO.yaml] [--model MODEL.yaml] --out DIR``: the whole pipeline,
recorded; ``--model`` overrides the scenario's model (e.g. one ``compensate`` wrote)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from stewart_emulator.cli.paths import fresh_path
from stewart_emulator.core.scenario import load_scenario
from stewart_emulator.resources import config_path

COMMAND = "run"
HELP = ("run the pipeline (command, emulator, IMU and recorder nodes on one executor) on a "
        "scenario and record it to a bag")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario YAML (default: the shipped "
                   "config/scenarios/default.yaml)")
    p.add_argument("--model", metavar="MODEL.yaml", default=None, help="emulate this model "
                   "instead of the scenario's")
    p.add_argument("--out", default="out", help="output directory; the bag is written to "
                   "OUT/bag (a numbered sibling if taken) (default: out)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to use")


def run_pipeline(scenario_path: str | None, out: str | Path, domain_id: int | None = None,
                 model_path: str | Path | None = None) -> Path:
    """Run a scenario (its model replaced by the one at ``model_path`` when given) and return
    the bag directory written."""
    return run_pipeline_result(scenario_path, out, domain_id, model_path).bag


def run_pipeline_result(scenario_path: str | None, out: str | Path,
                        domain_id: int | None = None, model_path: str | Path | None = None):
    """:func:`run_pipeline`, returning the runner's ``RunResult`` (bag, counts, emulator
    statistics)."""
    from stewart_emulator.core.model import Model
    from stewart_emulator.ros.runner import run_scenario

    sc_path = Path(scenario_path) if scenario_path else config_path("scenarios", "default.yaml")
    sc = load_scenario(sc_path)
    if model_path is not None:
        sc = dataclasses.replace(sc, model=Model.load(model_path))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag = fresh_path(out / "bag")
    print(f"scenario {sc.name}: {sc.signal.describe()}", file=sys.stderr)
    print(f"model {sc.model.describe()}; host {sc.host.describe()}; IMU {sc.imu.name}; "
          f"{sc.duration_s:.0f} s in real time", file=sys.stderr)

    from stewart_emulator.cli.progress import Progress

    prog = Progress("running", total=1.0)  # a live line on a terminal, plain lines in a log
    res = run_scenario(sc, bag, domain_id=domain_id, progress=prog.fraction)
    counts = ", ".join(f"{k} {v}" for k, v in sorted(res.recorded.items()))
    prog.finish(f"recorded {bag}: {counts}")
    why = starved(res, sc.rate_hz)
    if why:
        print(f"warning: {why}: the process was starved of CPU; this recording is not a "
              "clean measurement", file=sys.stderr)
    return res


#: A recorded stream with a gap longer than this (s), or missing more than STARVED_LOST of
#: its messages, was starved (the executor fell seconds behind and its queues overflowed).
STARVED_GAP_S = 0.1
STARVED_LOST = 0.01


def starved(res, rate_hz: float) -> str:
    """Why a run is no clean measurement ('' when it is one): the emulator's watchdog faded
    its output (setpoints late), or a recorded stream has gaps or lost messages."""
    from stewart_emulator.io.bag import read_topic

    during = res.diagnostics.get("emulator_at_finish", res.emulator_stats)
    trips = int(during.get("watchdog_trips", 0) or 0)
    if trips:
        return f"the emulator's watchdog faded the output {trips} time(s) (setpoints late)"
    for topic in ("/stewart/setpoint", "/stewart/platform/pose"):
        t = read_topic(res.bag, topic).t_s
        if t.size < 2:
            return f"{topic} is empty"
        gap = float(max(t[1:] - t[:-1]))
        lost = 1.0 - t.size / ((t[-1] - t[0]) * rate_hz + 1.0)
        if gap > STARVED_GAP_S or lost > STARVED_LOST:
            return f"{topic} lost {100 * max(lost, 0.0):.1f} % of its messages (gap {gap:.2f} s)"
    return ""


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.cli.progress import print_next

    res = run_pipeline_result(args.scenario, args.out, args.domain_id, args.model)
    model = args.model
    if model is None:  # the model the emulator ran, for the next command
        model = fresh_path(Path(args.out) / "model.yaml")
        load_scenario(Path(args.scenario) if args.scenario else
                      config_path("scenarios", "default.yaml")).model.save(model)
    print_next([f"stewart-emulator analyse {res.bag} --dof heave --report {args.out}/report",
                f"stewart-emulator diagnose {res.bag} --model {model} --dof heave "
                f"--report {args.out}/diagnosis"])
    print(res.bag)
    return 0
