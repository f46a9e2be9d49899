"""``stewart-emulator campaign BAGS... --model M.yaml --out DIR``: analyse and diagnose every
recording of a campaign in parallel on Dask, and report the trends.

Each recording (bags, directories of bags, glob patterns) is analysed as ``analyse`` does and
diagnosed as ``diagnose`` does (:mod:`stewart_emulator.analysis.campaign`), on a
``dask.distributed`` ``LocalCluster`` of ``--workers`` processes, or on the cluster whose
scheduler is at ``--scheduler ADDRESS`` (its workers must see the bags' paths).  Out, in DIR:

* ``campaign.parquet`` and ``campaign.csv``: one row per recording in date order, its fitted
  parameters with 95 % intervals, its verdict; a recording that failed is a row with its error;
* ``trends.json`` and ``report/index.html``: each parameter against the recording's date with
  its interval, the reference (the first ``--reference`` recordings pooled), the first
  recording that left it and what the diagnosis named there;
* ``cache/``: one result per (bag content, model, options); a rerun reuses them.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from stewart_emulator.core.dofs import DOFS

COMMAND = "campaign"
HELP = ("analyse and diagnose every recording of a campaign in parallel (Dask): one table of "
        "fitted parameters with 95% intervals and verdicts, and an HTML report of the trends")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("bags", nargs="+", metavar="BAGS", help="bags, directories holding bags, "
                   "or glob patterns (quote them)")
    p.add_argument("--model", required=True, metavar="M.yaml", help="the model every "
                   "recording is judged against (fb for the delay fit; the diagnosis' base)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (table, "
                   "report, cache; reused by a rerun)")
    p.add_argument("--dof", choices=DOFS, help="default: the DOF most excited in each input")
    p.add_argument("--input-topic", default=None, help="default /stewart/setpoint")
    p.add_argument("--output-topic", default=None, help="default /stewart/imu/data if "
                   "recorded, else /stewart/platform/pose")
    p.add_argument("--period-s", type=float, default=None, help="test-signal period (default: "
                   "found from each input spectrum)")
    p.add_argument("--sensor-model", choices=("average", "instant"), default="average",
                   help="how a rate or acceleration output reads the motion (as in diagnose)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N", help="worker "
                       "processes of the local Dask cluster (default: the CPU count)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="the scheduler of a running "
                       "Dask cluster (tcp://host:8786) instead of a local one")
    p.add_argument("--reference", type=int, default=3, metavar="K", help="recordings (first "
                   "by date) pooled into the reference of each parameter (default 3)")
    p.add_argument("--no-cache", action="store_true", help="recompute every recording (the "
                   "cache is still written)")
    p.add_argument("--json", metavar="OUT", help="write rows and trends as JSON ('-': stdout)")


# --- one recording (runs on a worker) -------------------------------------------------------


def process_recording(recording: str, model_doc: dict, options: dict, content_hash: str = "",
                      start_ns: int | None = None) -> dict:
    """Analyse and diagnose one bag; the :class:`RecordingResult` as JSON, an error row when
    it cannot be analysed.  Runs on a Dask worker (or in-process): everything it needs is in
    its arguments."""
    from stewart_emulator.analysis.campaign import CampaignOptions, analyse_recording, failed
    from stewart_emulator.cli.analyse import load_signals
    from stewart_emulator.cli.compare import load_measurement
    from stewart_emulator.core.model import Model
    from stewart_emulator.errors import StewartError

    name = Path(recording).name or recording
    opts = CampaignOptions(**options)
    try:
        model = Model.from_dict(model_doc)
        signals = load_signals(recording, opts.input_topic, opts.output_topic, opts.dof)
        meas = load_measurement([recording], opts.input_topic, opts.output_topic, opts.dof,
                                opts.period_s, opts.sensor)
        res = analyse_recording(recording, name, signals, meas, model, opts, content_hash,
                                start_ns)
    except StewartError as err:
        res = failed(recording, name, err, content_hash, start_ns)
    except Exception as err:  # noqa: BLE001  (a bug on one recording must not lose the rest)
        res = failed(recording, name, f"internal error: {type(err).__name__}: {err}",
                     content_hash, start_ns)
    return res.to_json()


def _identify(recording: str) -> tuple[str, int | None, str]:
    """``(content hash, start ns, error)`` of a bag; the error is '' when it could be read."""
    from stewart_emulator.errors import StewartError
    from stewart_emulator.io.recordings import content_hash, start_ns

    try:
        digest = content_hash(recording)
    except (StewartError, OSError) as err:
        return "", None, f"{type(err).__name__}: {err}"
    try:
        return digest, start_ns(recording), ""
    except (StewartError, OSError) as err:
        return digest, None, f"{type(err).__name__}: {err}"


# --- scheduling -------------------------------------------------------------------------------


class _Serial:
    """In-process execution with the interface the campaign uses of a Dask client."""

    def run(self, jobs, on_done) -> None:
        for i, args in jobs:
            on_done(i, process_recording(*args))

    def close(self) -> None:
        pass


class _Dask:
    """A ``dask.distributed`` client: a LocalCluster of ``workers`` processes, or the cluster
    at ``scheduler``."""

    def __init__(self, workers: int | None, scheduler: str | None) -> None:
        from dask.distributed import Client, LocalCluster

        from stewart_emulator.errors import ConfigError

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="5s")
            except (OSError, TimeoutError) as err:
                raise ConfigError(f"cannot reach the Dask scheduler at {scheduler} ({err})") \
                    from err
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None,
                                        silence_logs=logging.ERROR)
            self.client = Client(self.cluster)

    def run(self, jobs, on_done) -> None:
        from dask.distributed import as_completed

        from stewart_emulator.analysis.campaign import failed

        futures = {}
        for i, args in jobs:
            fut = self.client.submit(process_recording, *args, pure=False,
                                     key=f"recording-{i}-{os.getpid()}-{time.time_ns()}")
            futures[fut] = (i, args)
        for fut in as_completed(list(futures)):
            i, args = futures[fut]
            try:
                doc = fut.result()
            except Exception as err:  # noqa: BLE001  (a lost worker: that row, not the rest)
                rec = args[0]
                doc = failed(rec, Path(rec).name or rec, f"worker failed: "
                             f"{type(err).__name__}: {err}", args[3], args[4]).to_json()
                doc["_transient"] = True
            on_done(i, doc)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def run_campaign(recordings: list[str], model, options, out_dir: str | Path, *,
                 executor=None, use_cache: bool = True, progress=None) -> list:
    """Every recording's :class:`~stewart_emulator.analysis.campaign.RecordingResult`, in the
    order given: from ``out_dir/cache`` when the same bag content was analysed with the same
    model and options, else computed by ``executor`` -- an object with ``run(jobs, on_done)``
    and ``close()``, or a factory of one, called only when something is left to compute
    (None: in this process, one after another).  The executor is closed at the end."""
    from stewart_emulator import __version__
    from stewart_emulator.analysis.campaign import RESULT_VERSION, RecordingResult, failed
    from stewart_emulator.io.recordings import ResultCache, cache_key, provenance

    cache = ResultCache(Path(out_dir) / "cache")
    model_doc = model.to_dict()
    opts = options.key()
    results: list = [None] * len(recordings)
    keys: dict[int, str] = {}
    jobs = []
    reused = 0
    for i, rec in enumerate(recordings):
        digest, start, err = _identify(rec)
        if err:
            results[i] = RecordingResult.from_json(failed(rec, Path(rec).name or rec, err,
                                                          digest, start).to_json())
            continue
        keys[i] = cache_key(RESULT_VERSION, __version__, digest, model_doc, opts)
        doc = cache.get(keys[i]) if use_cache else None
        if doc is not None:
            doc["recording"], doc["name"] = rec, Path(rec).name or rec
            results[i] = RecordingResult.from_json(doc)
            reused += 1
            continue
        # the worker gets an absolute path (a cluster's workers have their own directory)
        jobs.append((i, (str(Path(rec).absolute()), model_doc, opts, digest, start)))
    if progress is not None:
        progress.total = len(recordings)
        unreadable = len(recordings) - len(jobs) - reused
        progress.update(len(recordings) - len(jobs), note=f"{reused} from the cache, "
                        f"{unreadable} unreadable, {len(jobs)} to analyse")

    def done(i: int, doc: dict) -> None:
        transient = doc.pop("_transient", False)
        if not transient and not doc.get("error", "").startswith("internal error"):
            cache.put(keys[i], doc)
        doc["recording"] = recordings[i]  # as the user named it
        results[i] = RecordingResult.from_json(doc)
        if progress is not None:
            r = results[i]
            progress.step(note=f"{r.name}: " + (r.verdict or "no verdict" if r.ok
                                                 else "error"))

    if jobs:
        if executor is None:
            executor = _Serial()
        elif callable(executor):  # a factory: the cluster starts only when there is work
            executor = executor()
        try:
            executor.run(jobs, done)
        finally:
            executor.close()
    # where each imported bag came from, read from the bag as its date is (not cached)
    return [replace(r, provenance=origin) if (origin := provenance(rec)) else r
            for r, rec in zip(results, recordings)]


# --- the command ------------------------------------------------------------------------------


def _check(args: argparse.Namespace) -> None:
    from stewart_emulator.errors import ConfigError

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    if args.reference < 1:
        raise ConfigError(f"--reference must be at least 1, got {args.reference}")
    if args.period_s is not None and not (args.period_s > 0 and math.isfinite(args.period_s)):
        raise ConfigError(f"--period-s must be a positive number, got {args.period_s}")


def write_table(results: list, order, out_dir: Path) -> tuple[Path, Path]:
    """``campaign.parquet`` and ``campaign.csv``: one row per recording in date order."""
    import pandas as pd

    frame = pd.DataFrame([results[i].row() for i in order])
    frame["start_ns"] = frame["start_ns"].astype("Int64")
    pq, csv = out_dir / "campaign.parquet", out_dir / "campaign.csv"
    frame.to_parquet(pq, index=False)
    frame.to_csv(csv, index=False)
    return pq, csv


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.campaign import CampaignOptions, trends
    from stewart_emulator.analysis.campaign_report import summary_lines, write_campaign_report
    from stewart_emulator.cli.paths import write_json
    from stewart_emulator.cli.progress import Progress
    from stewart_emulator.core.model import Model
    from stewart_emulator.io.recordings import find_recordings

    _check(args)
    model = Model.load(args.model)
    options = CampaignOptions(args.dof, args.input_topic, args.output_topic, args.period_s,
                              args.sensor_model)
    recordings = find_recordings(args.bags)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    prog = Progress("campaign", total=len(recordings))
    where = args.scheduler or f"{args.workers or os.cpu_count() or 1} local worker(s)"
    prog.message(f"campaign: {len(recordings)} recording(s) on {where}")
    workers = args.workers or os.cpu_count() or 1
    results = run_campaign(recordings, model, options, out,
                           executor=lambda: _Dask(workers, args.scheduler),
                           use_cache=not args.no_cache, progress=prog)
    n_err = sum(not r.ok for r in results)
    prog.finish(f"{len(results)} recording(s), {n_err} failed")
    tr = trends(results, args.reference)
    pq, csv = write_table(results, tr.order, out)
    (out / "trends.json").write_text(json.dumps(tr.to_json(), indent=2) + "\n")
    report = write_campaign_report(results, tr, out / "report", title=f"campaign: "
                                   f"{len(results)} recordings against {model.name}")
    for line in summary_lines(results, tr):
        print(line, file=sys.stderr)
    print(f"table {pq} ({csv.name})\nreport {report}", file=sys.stderr)
    write_json({"recordings": [results[i].to_json() for i in tr.order],
                "trends": tr.to_json()}, args.json)
    return 0
