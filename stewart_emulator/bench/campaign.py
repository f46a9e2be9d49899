"""Benchmark of ``stewart-emulator campaign``: the same campaign on 2 local workers and on 1.

Two campaigns of the shipped example of daily heave checks (``test/campaign_cases/
generate.py`` of the repository: a delay creeping from half-way, a mode from three quarters
of the way): 40 recordings (8 with ``quick``) and 12 (a small campaign: the fixed cost
weighs most there).  Each run is the whole command as a user runs it -- a fresh
``python -m stewart_emulator.cli.main campaign ... --no-cache`` process: its start, the
workers' start, every recording analysed and diagnosed, table and report; the two settings
are measured in the same run in the order 2, 1, 1, 2, 2, 1 workers, each keeping its best.

Keys (``campaign_`` the 40-recording campaign, ``campaign12_`` the 12-recording one):

* ``..._wall_s_2_workers``, ``..._wall_s_1_worker``: wall time of the command (s);
  ``..._speedup_2_over_1`` their ratio; ``campaign_recordings``: how many;
* ``..._fixed_s_2_workers``, ``..._fixed_s_1_worker``: the fixed cost, the wall time beyond
  the work: wall minus the busiest worker's time analysing its recordings (the command's
  ``--json`` ``timing.busy_s``): the command's and the workers' start, the waits, the table
  and the report;
* ``..._work_cpu_s_2_workers``, ``..._work_cpu_s_1_worker``: the workers' CPU time analysing
  (all workers; equal work, so a gap is the machine's: the load, the cache);
* ``..._results_identical``: 1 when all six runs gave the same table;
* ``campaign_load1_2_workers``, ``campaign_load1_1_worker`` (and ``campaign12_``): the
  machine's 1-minute load average after each setting's runs (the larger; the shared machine's
  context);
* ``campaign_flag_right``: 1 when the delay's first departure is the creep's first day.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stewart_emulator.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
GENERATOR = REPO / "test" / "campaign_cases" / "generate.py"
#: The campaigns: prefix -> (recordings, creep day, mode day); ``quick`` shortens the first.
CASES = {"campaign": (40, 20, 30), "campaign12": (12, 6, 9)}
QUICK = {"campaign": (8, 4, 6)}
#: The settings' order: mirrored, three runs each.  The machine's speed drifts by a quarter
#: within minutes (the same work took 11.5 and 15.0 CPU-s on one worker in two benches), so
#: each setting keeps its best of three, taken across the same stretch of time.
ORDER = (2, 1, 1, 2, 2, 1)


def _generator():
    if not GENERATOR.is_file():
        raise ConfigError(f"the campaign bench needs the repository's example generator "
                          f"{GENERATOR} (run it from a source checkout)")
    spec = importlib.util.spec_from_file_location("campaign_cases_generate", GENERATOR)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def _run(site: Path, out: Path, workers: int) -> tuple[float, dict]:
    """One whole command in a process of its own: ``(wall s, its --json timing)``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p))
    cmd = [sys.executable, "-m", "stewart_emulator.cli.main", "campaign", str(site / "day_*"),
           "--model", str(site / "nominal.yaml"), "--workers", str(workers), "--no-cache",
           "--out", str(out), "--json", str(out.with_suffix(".json"))]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
        raise ConfigError(f"campaign on {workers} worker(s) exited {proc.returncode}: {tail}")
    return wall, json.loads(out.with_suffix(".json").read_text())["timing"]


def _case(gen, tmp: Path, prefix: str, n: int, creep: int, mode: int) -> dict[str, float]:
    import pandas as pd

    site = tmp / prefix / "site"
    gen.generate(site, gen.schedule(n, creep_day=creep, mode_day=mode))
    runs: dict[int, list[tuple[float, dict]]] = {1: [], 2: []}
    loads: dict[int, list[float]] = {1: [], 2: []}
    for k, workers in enumerate(ORDER):
        runs[workers].append(_run(site, tmp / prefix / f"run{k}_{workers}", workers))
        loads[workers].append(os.getloadavg()[0])
    tables = [pd.read_parquet(p / "campaign.parquet").drop(columns="path")
              for p in sorted((tmp / prefix).glob("run*")) if p.is_dir()]
    same = all(t.equals(tables[0]) for t in tables[1:])
    dep = json.loads((tmp / prefix / "run0_2" / "trends.json").read_text())["departures"]
    flag = (dep.get("delay_tau_s") or {}).get("recording") == f"day_{creep:02d}"
    out = {f"{prefix}_recordings": float(n), f"{prefix}_results_identical": float(same),
           f"{prefix}_flag_right": float(flag)}
    for workers, name in ((2, "2_workers"), (1, "1_worker")):
        wall, timing = min(runs[workers], key=lambda r: r[0])
        out[f"{prefix}_wall_s_{name}"] = wall
        out[f"{prefix}_fixed_s_{name}"] = wall - max(timing["busy_s"], default=0.0)
        out[f"{prefix}_work_cpu_s_{name}"] = float(sum(timing["cpu_s"]))
        out[f"{prefix}_load1_{name}"] = max(loads[workers])
    out[f"{prefix}_speedup_2_over_1"] = (out[f"{prefix}_wall_s_1_worker"]
                                         / max(out[f"{prefix}_wall_s_2_workers"], 1e-9))
    return out


def run(quick: bool = False) -> dict[str, float]:
    """Wall time, fixed cost and speedup of the campaign on 2 workers against 1, for 40 (8
    with ``quick``) and 12 recordings, measured in the same run.

    Each setting is run in the order :data:`ORDER` and keeps its best time: on a shared
    machine whose load drifts, the mirrored order gives both the same share of it.
    """
    gen = _generator()
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        for prefix, case in CASES.items():
            n, creep, mode = QUICK.get(prefix, case) if quick else case
            out.update(_case(gen, Path(tmp), prefix, n, creep, mode))
    return out


if __name__ == "__main__":
    print(json.dumps(run(quick=False), indent=2))
