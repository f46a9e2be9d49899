"""``stewart-emulator bench [--json OUT] [--quick] [--only AREA ...]``: the benchmark suite.

Areas are modules ``stewart_emulator/bench/<area>.py`` with ``run(quick) -> dict``; every
figure is measured in the same run as its baseline (the machines are shared and noisy).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import platform
import time

from stewart_emulator.cli.paths import write_json
from stewart_emulator.errors import ConfigError

COMMAND = "bench"
HELP = "run the benchmark suite (figures beside baselines measured in the same run)"
AREAS = ("core", "full", "analysis", "diagnose", "ros", "soak", "soak_procs", "campaign",
         "cueing", "omct", "flight")
DEFAULT_AREAS = ("core", "full", "analysis", "diagnose", "ros", "cueing")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON ('-': stdout)")
    p.add_argument("--quick", action="store_true", help="short runs (for a smoke check)")
    p.add_argument("--only", nargs="+", choices=AREAS, help=f"areas (default: "
                   f"{' '.join(DEFAULT_AREAS)}; 'soak' runs the 5-minute 1 kHz soak, "
                   "'soak_procs' the 10-minute one with one process per node, 'campaign' 40 "
                   "recordings on 2 local workers and on 1, 'omct' the full OMCT of the chain "
                   "on the pipeline, about 30 minutes)")


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.cli.progress import Progress

    areas = args.only or DEFAULT_AREAS
    figures: dict[str, float] = {}
    prog = Progress("bench", total=len(areas))
    for area in areas:
        mod = f"stewart_emulator.bench.{area}"
        if importlib.util.find_spec(mod) is None:
            raise ConfigError(f"benchmark area {area!r} is not in this build")
        t0 = time.monotonic()
        prog.message(f"bench {area} ...")
        res = importlib.import_module(mod).run(args.quick)
        figures.update({k: float(v) for k, v in res.items()})
        prog.step(note=f"{area} in {time.monotonic() - t0:.1f} s")
    prog.finish(f"{len(areas)} area(s)")
    figures["cpu_count"] = float(__import__("os").cpu_count() or 0)
    doc = {"machine": platform.platform(), "python": platform.python_version(),
           "quick": bool(args.quick), "figures": figures, **figures}
    for k, v in sorted(figures.items()):
        print(f"{k:36s} {v:14.4g}")
    write_json(doc, args.json)
    return 0
