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
    p.add_argument("--processes", action="store_true", help="one process per node, as "
                   "ros2 run and the launch file start them (default: all nodes in this "
                   "process on one executor)")
    p.add_argument("--json", metavar="OUT.json", help="write what was sent, recorded and lost "
                   "per topic (and why the recording is unfit, if it is); exit code 3 when "
                   "it is unfit as a measurement")


def run_pipeline(scenario_path: str | None, out: str | Path, domain_id: int | None = None,
                 model_path: str | Path | None = None) -> Path:
    """Run a scenario (its model replaced by the one at ``model_path`` when given) and return
    the bag directory written."""
    return run_pipeline_result(scenario_path, out, domain_id, model_path).bag


def run_pipeline_result(scenario_path: str | None, out: str | Path,
                        domain_id: int | None = None, model_path: str | Path | None = None,
                        processes: bool = False):
    """:func:`run_pipeline`, returning the runner's ``RunResult`` (bag, counts, emulator
    statistics)."""
    from stewart_emulator.core.model import Model
    from stewart_emulator.ros.processes import run_scenario_processes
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
    runner = run_scenario_processes if processes else run_scenario
    res = runner(sc, bag, domain_id=domain_id, progress=prog.fraction)
    prog.finish(f"recorded {bag}")
    print(accounting_table(res), file=sys.stderr)
    for why in res.problems():
        print(f"warning: {why}", file=sys.stderr)
    if res.problems():
        print("warning: this recording is not a clean measurement (see docs/realtime.md)",
              file=sys.stderr)
    return res


#: Exit code of ``run`` when the recording lost messages or the emulator faded its output:
#: the bag is written, but it is not fit as a measurement.
EXIT_UNFIT = 3


def accounting_table(res) -> str:
    """Per pipeline topic: messages sent, recorded, the share inside the signal's window and
    the largest stamp gap there."""
    lines = [f"   {'topic':<26} {'sent':>7} {'recorded':>9} {'in window':>10} {'largest gap':>12}"]
    for topic, q in sorted(res.topics.items()):
        share = f"{100 * q['fraction']:.2f} %" if "fraction" in q else "-"
        gap = f"{1e3 * q['max_gap_s']:.1f} ms" if "max_gap_s" in q else "-"
        lines.append(f"   {topic:<26} {q['sent']:>7} {q['recorded']:>9} {share:>10} {gap:>12}")
    emu = res.emulator_stats
    lines.append(f"   emulator: {emu.get('ticks', 0)} ticks, {emu.get('setpoints_received', 0)} "
                 f"setpoints received, {emu.get('late_callbacks', 0)} late callbacks "
                 f"(caught up), {emu.get('watchdog_trips', 0)} watchdog trips")
    if emu.get("commander") or emu.get("motion_state"):
        lines.append(f"   motion base: {emu.get('motion_state', '?')}, obeying "
                     f"{emu.get('commander') or 'nobody yet'}; ignored from other publishers: "
                     f"{emu.get('ignored_publishers') or 'none'}")
    if res.cpu:
        lines.append("   CPU over the signal (cores): " + ", ".join(
            f"{k} {v:.2f}" for k, v in res.cpu.items()))
    if res.scheduling:
        lines.append(f"   executor threads: {res.scheduling}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.cli.paths import write_json
    from stewart_emulator.cli.progress import print_next

    res = run_pipeline_result(args.scenario, args.out, args.domain_id, args.model,
                              args.processes)
    if args.json:
        write_json(res.to_json(), args.json)
    if res.problems():
        print(f"run: the recording {res.bag} is unfit as a measurement: "
              + "; ".join(res.problems()), file=sys.stderr)
        print(res.bag)
        return EXIT_UNFIT
    model = args.model
    if model is None:  # the model the emulator ran, for the next command
        model = fresh_path(Path(args.out) / "model.yaml")
        load_scenario(Path(args.scenario) if args.scenario else
                      config_path("scenarios", "default.yaml")).model.save(model)
    print_next(next_commands(res.bag, model, args.out))
    print(res.bag)
    return 0


def next_commands(bag: Path, model, out) -> list[str]:
    """``analyse`` and ``diagnose`` for each DOF the recording drives, offered only where
    the analysis reads the recording (tried here on the bag just written): never a command
    that would fail."""
    import contextlib
    import io
    import tempfile

    from stewart_emulator.analysis.compensate import excited_dofs
    from stewart_emulator.cli.main import main
    from stewart_emulator.io.bag import read_topic

    commands = []
    for dof in excited_dofs(read_topic(bag, "/stewart/setpoint")):
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()), \
                contextlib.redirect_stdout(io.StringIO()):
            readable = main(["analyse", str(bag), "--dof", dof, "--json",
                             str(Path(tmp) / "a.json")]) == 0
        if readable:
            commands += [f"stewart-emulator analyse {bag} --dof {dof} --report {out}/report_{dof}",
                         f"stewart-emulator diagnose {bag} --model {model} --dof {dof} "
                         f"--report {out}/diagnosis_{dof}"]
    return commands
