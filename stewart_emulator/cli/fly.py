"""``stewart-emulator fly [SCRIPT | FLIGHT.yaml] [--aircraft A] --out DIR``: a JSBSim flight
through the whole chain in real time -- ``flight_node -> cueing_node -> emulator_node ->
imu_node``, recorded with the flight's own data -- then its loss table and its cue-fidelity
report (``stewart-emulator cues``).

SCRIPT is one of JSBSim's shipped scripts by name (``c1723``, ``737_cruise_steady_turn``,
``rudder_kick``; ``--list`` names them all) or a script file.  A FLIGHT.yaml is a scenario
(model, host, imu, rates, ``cueing``) with a ``flight:`` mapping (``script``, ``aircraft``,
``initialize``, ``rate_hz``, ``start_s``, ``duration_s``) and optionally ``hold_s``; the
options given on the command line win.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

COMMAND = "fly"
HELP = ("fly a JSBSim script through cueing_node -> emulator -> virtual IMU in real time, "
        "recorded (the flight's data too); the loss table and the cue-fidelity report "
        "(needs the extra 'flight': pip install '.[flight]')")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("script", nargs="?", default=None, help="a shipped JSBSim script's name "
                   "(default c1723, the C172 take-off), a script file, or a FLIGHT.yaml")
    p.add_argument("--aircraft", default=None, help="fly this aircraft instead of the "
                   "script's (a shipped name, or a directory NAME holding NAME.xml)")
    p.add_argument("--initialize", default=None, help="initial conditions: a reset file of "
                   "the aircraft (default: the script's)")
    p.add_argument("--start-s", type=float, default=None, help="model time stepped before "
                   "the flight is published (s; e.g. past a script's trim)")
    p.add_argument("--duration-s", type=float, default=None, help="fly this long from "
                   "--start-s (s; default: to the script's end)")
    p.add_argument("--flight-rate-hz", type=float, default=None, help="JSBSim's rate (Hz; "
                   "default the script's dt, 120 Hz for most)")
    p.add_argument("--hold-s", type=float, default=None, help="hold of the flight's first "
                   "state before it flies, while the washout settles on it (s; default 5)")
    p.add_argument("--scenario", metavar="SCENARIO.yaml", default=None, help="the chain's "
                   "model, host, IMU and rates from this scenario (default: the shipped "
                   "config/scenarios/default.yaml)")
    p.add_argument("--cueing", metavar="PRESET", default=None, help="washout preset (a path "
                   "or a name in config/cueing/; default mpi_table1)")
    p.add_argument("--rate-hz", type=float, default=None, help="the emulator's, the IMU's "
                   "and the cueing node's rate (Hz; default the scenario's)")
    p.add_argument("--out", default="out", help="output directory: OUT/bag (a numbered "
                   "sibling if taken), OUT/cues/ (the report), OUT/fly.json (default: out)")
    p.add_argument("--json", metavar="OUT.json", default=None, help="also write the run's "
                   "accounting, the flight's counters and the cue figures here")
    p.add_argument("--no-report", action="store_true", help="record only (no cue report)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to use")
    p.add_argument("--processes", action="store_true", help="one process per node, as ros2 "
                   "run starts them (default: all nodes in this process on one executor)")
    p.add_argument("--set", action="append", default=None, metavar="PROPERTY=VALUE",
                   dest="properties", help="set a JSBSim property once the flight is "
                   "initialised, in JSBSim's units (repeatable; e.g. turbulence: --set "
                   "atmosphere/turb-type=3 --set atmosphere/turbulence/milspec/severity=4)")
    p.add_argument("--list", action="store_true", help="list the shipped scripts and exit")


def _read_yaml(path: Path):
    import yaml

    from stewart_emulator.errors import ConfigError

    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}".splitlines()[0]) from None


def _flight_file(path: Path) -> tuple[dict, dict]:
    """A FLIGHT.yaml: ``(flight mapping with hold_s, the rest: a scenario mapping)``."""
    from stewart_emulator.errors import ConfigError

    data = _read_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("flight"), dict):
        raise ConfigError(f"{path}: a flight file needs a 'flight:' mapping (script, "
                          "aircraft, initialize, rate_hz, start_s, duration_s)")
    flight = dict(data.pop("flight"))
    if "hold_s" in data:
        flight["hold_s"] = data.pop("hold_s")
    return flight, data


def _chain(scenario: dict | None, scenario_path: str | None, base_dir: Path | None,
           source: str = "flight file"):
    """The scenario whose model, host, IMU and rates the flight runs through."""
    from stewart_emulator.core.scenario import load_scenario, scenario_from_dict
    from stewart_emulator.resources import config_path

    if scenario:
        # the chain's keys only: the scenario parser wants a signal, which a flight replaces
        rest = {k: v for k, v in scenario.items() if k not in ("signals", "vehicle", "cueing")}
        sc = scenario_from_dict({**rest, "signals": [{"type": "multisine", "dof": "heave"}]},
                                base=base_dir, source=source)
        return sc, scenario.get("cueing")
    if scenario_path:  # a scenario's chain; its signals, if any, are not flown
        from stewart_emulator.errors import ConfigError

        path = Path(scenario_path)
        data = _read_yaml(path)
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: a scenario must be a mapping")
        return _chain(data, None, path.parent, str(path))[0], None
    return load_scenario(config_path("scenarios", "default.yaml")), None


def flight_from_args(args) -> tuple:
    """``(FlightConfig, hold_s, chain Scenario)`` from the arguments (and a FLIGHT.yaml)."""
    from stewart_emulator.core.cueing import load_washout
    from stewart_emulator.core.flight import FlightConfig
    from stewart_emulator.ros.fly_runner import HOLD_S, flight_pipeline_scenario

    flight, scenario, base = {}, None, None
    if args.script and Path(args.script).suffix in (".yaml", ".yml"):
        flight, scenario = _flight_file(Path(args.script))
        base = Path(args.script).parent
    elif args.script:
        flight["script"] = args.script
    for key, value in (("aircraft", args.aircraft), ("initialize", args.initialize),
                       ("start_s", args.start_s), ("duration_s", args.duration_s),
                       ("rate_hz", args.flight_rate_hz), ("hold_s", args.hold_s)):
        if value is not None:
            flight[key] = value
    if getattr(args, "properties", None):
        from stewart_emulator.core.flight import parse_properties

        given = dict(parse_properties(flight.get("properties")))
        given.update(parse_properties(args.properties))  # the command line wins
        flight["properties"] = given
    hold_s = float(flight.pop("hold_s", HOLD_S))
    cfg = FlightConfig.from_dict(flight, source=args.script or "fly")
    sc, preset = _chain(scenario, args.scenario, base)
    if preset and base is not None and (base / str(preset)).exists():
        preset = str(base / str(preset))
    washout = load_washout(args.cueing or preset or "mpi_table1")
    return cfg, hold_s, flight_pipeline_scenario(sc, washout, args.rate_hz)


def fly(args) -> tuple:
    """Run the flight (see the module docstring); returns ``(FlightRun, out dir)``."""
    from stewart_emulator.cli.paths import fresh_path
    from stewart_emulator.cli.progress import Progress
    from stewart_emulator.cli.run import accounting_table
    from stewart_emulator.ros.fly_processes import run_flight_processes
    from stewart_emulator.ros.fly_runner import run_flight

    cfg, hold_s, sc = flight_from_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bag = fresh_path(out / "bag")
    print(f"flight {cfg.describe()}; washout {sc.cueing.name}; model {sc.model.describe()}; "
          f"host {sc.host.describe()}; IMU {sc.imu.name}; {sc.rate_hz:g} Hz", file=sys.stderr)
    prog = Progress("flying", total=1.0)
    runner = run_flight_processes if getattr(args, "processes", False) else run_flight
    run = runner(sc, cfg, bag, hold_s=hold_s, domain_id=args.domain_id, progress=prog.fraction)
    prog.finish(f"recorded {bag}")
    _write_chain(sc, bag)
    print(accounting_table(run.result), file=sys.stderr)
    sp = run.result.topics.get("/stewart/setpoint", {})
    if "sent_total" in sp:
        print(f"   setpoints counted from the flight's start (the cueing node publishes before "
              f"the emulator's process has matched it): {sp['sent']} sent, "
              f"{run.result.emulator_stats.get('setpoints_received')} received; "
              f"{sp['sent_total']} sent in all", file=sys.stderr)
    fl = run.flight
    print(f"   flight: {fl.get('aircraft')} {fl.get('script') or ''}, "
          f"{fl.get('model_time_s', 0):.2f} s of model time at {fl.get('rate_hz', 0):.4g} Hz "
          f"(ended: {fl.get('ended_by') or 'no'}); JSBSim {fl.get('step_us_mean')} us a step in "
          f"the run (alone {fl.get('jsbsim_step_us_back_to_back')} us back to back, "
          f"{fl.get('jsbsim_step_us_paced')} us paced); {fl.get('late_callbacks')} late "
          f"callbacks caught up (at most {fl.get('max_catchup_steps')} steps)", file=sys.stderr)
    print(f"   budget: {run.budget}", file=sys.stderr)
    for why in run.problems():
        print(f"warning: {why}", file=sys.stderr)
    return run, bag


def _write_chain(sc, bag: Path) -> None:
    """The chain that ran, beside the bag (``BAG.chain/``): washout, model, host."""
    import yaml

    d = bag.parent / f"{bag.name}.chain"
    d.mkdir(parents=True, exist_ok=True)
    (d / "cueing.yaml").write_text(yaml.safe_dump(sc.cueing.to_dict(), sort_keys=False))
    sc.model.save(d / "model.yaml")
    sc.host.save(d / "host.yaml")


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.cli.paths import fresh_path, write_json
    from stewart_emulator.cli.run import EXIT_UNFIT

    if args.list:
        from stewart_emulator.core.flight import shipped_scripts

        print("\n".join(shipped_scripts()))
        return 0
    res, bag = fly(args)
    doc = res.to_json()
    if not args.no_report:
        from stewart_emulator.analysis.cues_report import write_cue_report
        from stewart_emulator.cli.cues import cue_result

        cues = cue_result(bag, preset=str(bag.parent / f"{bag.name}.chain" / "cueing.yaml"))
        for line in cues.summary_lines():
            print(f"   {line}", file=sys.stderr)
        report = write_cue_report(cues, fresh_path(Path(args.out) / "cues"))
        doc["cues"] = cues.to_json()
        doc["report"] = str(report)
        print(f"cue report: {report}", file=sys.stderr)
    write_json(doc, str(fresh_path(Path(args.out) / "fly.json")))
    if args.json:
        write_json(doc, args.json)
    print(bag)
    if res.problems():
        print(f"fly: the recording {bag} is unfit as a measurement: "
              + "; ".join(res.problems()), file=sys.stderr)
        return EXIT_UNFIT
    return 0
