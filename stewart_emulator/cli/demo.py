"""``stewart-emulator demo``: the shipped default end to end, as a new user would run it.

1. ``run`` the default scenario (reduced MPI model fb 5 Hz, tau 35 ms, SRS host, MPI IMU; a
   heave then a pitch multisine) on real rclpy nodes, recorded to ``OUT/bag``;
2. ``analyse`` heave and pitch (describing functions, delay fits, Bode and Nichols plots);
3. ``diagnose`` the measurement against the model the emulator ran — the IMU sees the SRS
   host too (its delay and its slight resonance), so the tool should find what the model
   lacks — and write the fixed model; a second round diagnoses the fixed model;
4. ``compare`` the models before and after each fix: the error falls.

Everything lands in OUT: ``bag/``, ``report_<dof>/index.html``, ``diagnosis_<dof>_<n>.json``,
``model_fixed_<dof>_<n>.yaml``, ``compare_<dof>/index.html``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

from stewart_emulator.cli.paths import fresh_path
from stewart_emulator.cli.run import run_pipeline
from stewart_emulator.resources import config_path

COMMAND = "demo"
HELP = "run the shipped demo: pipeline -> bag -> describing functions -> diagnosis -> fix"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--bag", help="skip the run and use this bag")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to use")


def _have(cmd: str) -> bool:
    return importlib.util.find_spec(f"stewart_emulator.cli.{cmd}") is not None


def _step(title: str, argv: list[str]) -> int:
    from stewart_emulator.cli.main import main

    print(f"\n== {title}\n   stewart-emulator {' '.join(argv)}", file=sys.stderr)
    rc = main(argv)
    if rc != 0:
        print(f"   (step failed with exit code {rc})", file=sys.stderr)
    return rc


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = str(config_path("models", "mpi_reduced_fb5.yaml"))
    if args.bag:
        bag = Path(args.bag)
    else:
        print("== run: the default scenario on real rclpy nodes (about 95 s)", file=sys.stderr)
        bag = run_pipeline(None, out, args.domain_id)
    failures = 0
    for dof in ("heave", "pitch"):
        failures += _step(f"analyse {dof}", [
            "analyse", str(bag), "--dof", dof, "--model", model,
            "--json", str(out / f"analysis_{dof}.json"),
            "--report", str(fresh_path(out / f"report_{dof}"))]) != 0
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
    print(f"\nDone. Open {out}/report_heave/index.html (and the other report folders).",
          file=sys.stderr)
    return 1 if failures else 0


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
