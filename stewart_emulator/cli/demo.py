"""``stewart-emulator demo``: the shipped default end to end, as a new user would run it.

1. ``run`` the default scenario (reduced MPI model fb 5 Hz, tau 35 ms, SRS host, MPI IMU; a
   heave then a pitch multisine) on real rclpy nodes, recorded to ``OUT/bag``;
2. ``analyse`` heave and pitch (describing functions, delay fits, Bode and Nichols plots);
3. ``diagnose`` the measurement against the model the emulator ran — the IMU sees the SRS
   host too (its delay and its slight resonance), so the tool should find what the model
   lacks — and write the fixed model; a second round diagnoses the fixed model;
4. ``compare`` the models before and after each fix: the error falls;
5. close the loop: ``compensate`` the host from the recording (MPI IMU taken out), ``run``
   the same scenario again with the compensated model, and measure the cabin against the
   target (the reduced model) before and after: the delay fitted with fb known, the gain per
   line, the error; one Bode and one Nichols plot with both runs and the target.

Everything lands in OUT: ``bag/``, ``report_<dof>/index.html``, ``diagnosis_<dof>_<n>.json``,
``model_fixed_<dof>_<n>.yaml``, ``compare_<dof>/index.html``, ``model_compensated.yaml``,
``compensate.json``, ``compensated/bag/``, ``fidelity.json``, ``fidelity_<dof>/index.html``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

from stewart_emulator.cli.paths import fresh_path
from stewart_emulator.cli.run import run_pipeline_result
from stewart_emulator.errors import StewartError
from stewart_emulator.resources import config_path

COMMAND = "demo"
HELP = "run the shipped demo: pipeline -> bag -> describing functions -> diagnosis -> fix"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--bag", help="skip the run and use this bag")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to use")
    p.add_argument("--after-bag", help="skip the second run and use this bag (recorded with "
                   "the compensated model)")


def _have(cmd: str) -> bool:
    return importlib.util.find_spec(f"stewart_emulator.cli.{cmd}") is not None


#: Titles of the steps that failed in this demo run (printed at the end).
_FAILED: list[str] = []


def _step(title: str, argv: list[str]) -> int:
    from stewart_emulator.cli.main import main

    print(f"\n== {title}\n   stewart-emulator {' '.join(argv)}", file=sys.stderr)
    rc = main(argv)
    if rc != 0:
        print(f"   (step failed with exit code {rc})", file=sys.stderr)
        _FAILED.append(f"{title} (exit code {rc})")
    return rc


def run(args: argparse.Namespace) -> int:
    try:
        return _demo(args)
    except DemoStepFailed as exc:
        print(f"\nThe demo stopped: {exc}", file=sys.stderr)
        return 1


def _demo(args: argparse.Namespace) -> int:
    _FAILED.clear()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = str(config_path("models", "mpi_reduced_fb5.yaml"))
    if args.bag:
        bag = Path(args.bag)
    else:
        print("== run: the default scenario on real rclpy nodes (about 95 s)", file=sys.stderr)
        bag = _clean_run(out, args.domain_id)
    failures = 0
    reports = {}
    for dof in ("heave", "pitch"):
        reports[dof] = fresh_path(out / f"report_{dof}")  # a new folder if one is there
        failures += _step(f"analyse {dof}", [
            "analyse", str(bag), "--dof", dof, "--model", model,
            "--json", str(out / f"analysis_{dof}.json"), "--report", str(reports[dof])]) != 0
        if not _have("diagnose"):
            continue
        models = [model]
        for rnd in (1, 2):  # each round adds the most significant missing effect
            fixed = fresh_path(out / f"model_fixed_{dof}_{rnd}.yaml")
            report = out / f"diagnosis_{dof}_{rnd}.json"
            failures += _step(f"diagnose {dof}, round {rnd}", [
                "diagnose", str(bag), "--model", models[-1], "--dof", dof,
                "--json", str(report), "--write-model", str(fixed)]) != 0
            if not _say_verdict(report) or not fixed.exists():
                break
            models.append(str(fixed))
        if _have("compare") and len(models) > 1:
            argv = ["compare", str(bag), "--dof", dof, "--json", str(out / f"compare_{dof}.json"),
                    "--report", str(fresh_path(out / f"compare_{dof}"))]
            for m in models:
                argv += ["--model", m]
            failures += _step(f"compare {dof}: the model before and after each fix", argv) != 0
    if _have("compensate"):
        failures += _close_loop(out, bag, model, args) != 0
    if failures or _FAILED:
        print(f"\nThe demo did not complete: {len(_FAILED) or failures} step(s) failed: "
              + "; ".join(_FAILED) + ". What the other steps wrote is in " + str(out),
              file=sys.stderr)
        return 1
    print(f"\nDone. Open {reports['heave'] / 'index.html'} (and the other report folders "
          f"of this run in {out}).", file=sys.stderr)
    return 0


#: The paper's Table 5 (MPI IMU on the SRS, tau = 0.035 s): measured delay with fb known (s).
PAPER_TABLE5_S = {"heave": 0.059, "pitch": 0.058}


def _close_loop(out: Path, bag: Path, target_path: str, args: argparse.Namespace) -> int:
    """compensate -> run again with the compensated model -> cabin vs target, before/after."""
    from stewart_emulator.core.scenario import load_scenario

    sensor = load_scenario(config_path("scenarios", "default.yaml")).imu.name
    comp = out / "model_compensated.yaml"
    rc = _step("compensate: the host from the recording, the MPI IMU taken out", [
        "compensate", str(bag), "--target", target_path, "--sensor", sensor,
        "--write-model", str(comp), "--json", str(out / "compensate.json"),
        "--report", str(fresh_path(out / "compensate_report"))])
    if rc != 0 or not comp.exists():
        return rc or 1
    if args.after_bag:
        bag2 = Path(args.after_bag)
    else:
        print(f"\n== run again on the same host with the compensated model\n   "
              f"stewart-emulator run --model {comp} --out {out / 'compensated'}",
              file=sys.stderr)
        bag2 = _clean_run(out / "compensated", args.domain_id, comp)
    return _fidelity(out, bag, bag2, target_path, sensor)


def _clean_run(out: Path, domain_id: int | None, model: Path | None = None) -> Path:
    """The default scenario on the pipeline, once.  A recording that lost messages or whose
    emulator faded is no measurement: :class:`DemoStepFailed` says so, and the demo stops."""
    res = run_pipeline_result(None, out, domain_id, model_path=model)
    if res.problems():
        raise DemoStepFailed(f"run ({out}): the recording is unfit as a measurement: "
                             + "; ".join(res.problems()))
    return res.bag


class DemoStepFailed(StewartError):
    """A step of the demo failed; the message names it."""


def _fidelity(out: Path, bag1: Path, bag2: Path, target_path: str, sensor_name: str) -> int:
    from stewart_emulator.analysis.compensate import (fidelity, sensor_model,
                                                      write_fidelity_report)
    from stewart_emulator.cli.paths import write_json
    from stewart_emulator.core.model import Model
    from stewart_emulator.io.bag import read_topic

    target, sensor = Model.load(target_path), sensor_model(sensor_name)
    print("\n== the cabin against the target, before and after compensation", file=sys.stderr)
    doc: dict = {"target": target.to_dict(), "sensor": sensor_name, "dofs": {}}
    for dof in ("heave", "pitch"):
        runs = [fidelity(read_topic(b, "/stewart/setpoint"), read_topic(b, "/stewart/imu/data"),
                         dof, target, sensor, label)
                for b, label in ((bag1, "before"), (bag2, "after compensation"))]
        before, after = runs
        doc["dofs"][dof] = {"before": before.to_json(), "after": after.to_json(),
                            "error_ratio": before.error / max(after.error, 1e-12),
                            "paper_table5_tau_s": PAPER_TABLE5_S[dof]}
        for r in runs:  # the report's head says the same, from the same functions
            print(f"   {dof:5s} {r.label:18s}: {r.delay_text()}; "
                  f"{r.largest_gain_error().text()}; error vs target {r.error:.3g}",
                  file=sys.stderr)
        print(f"   {dof:5s} error {before.error / max(after.error, 1e-12):.1f}x lower; paper "
              f"Table 5 (uncompensated): {1e3 * PAPER_TABLE5_S[dof]:.0f} ms", file=sys.stderr)
        path = write_fidelity_report(
            fresh_path(out / f"fidelity_{dof}"), dof, [r.df for r in runs],
            [r.label for r in runs], target,
            notes=[f"{r.label}: {r.delay_text()}; error vs target {r.error:.3g}"
                   for r in runs])
        print(f"   report {path}", file=sys.stderr)
    write_json(doc, str(out / "fidelity.json"))
    return 0


def _say_verdict(path: Path) -> bool:
    """Print the verdict; True when there was one (something was added)."""
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    v = d.get("verdict")
    if v is None:
        print("   verdict: the model explains the measurement (nothing to add)", file=sys.stderr)
        return False
    params = ", ".join(f"{k} {val:.4g}" for k, val in v.get("params", {}).items())
    print(f"   verdict: {v.get('action')} {v.get('effect')} ({params}); error "
          f"{d.get('baseline', {}).get('error', float('nan')):.3g} -> {v.get('error', 0):.3g}",
          file=sys.stderr)
    return True
