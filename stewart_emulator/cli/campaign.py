"""``stewart-emulator campaign BAGS... --model M.yaml --out DIR``: analyse and diagnose every
recording of a campaign in parallel, and report the trends.

Each recording (bags, directories of bags, glob patterns) is analysed as ``analyse`` does and
diagnosed as ``diagnose`` does (:mod:`stewart_emulator.analysis.campaign`), on ``--workers``
local processes (:class:`_Local`), or on the ``dask.distributed`` cluster whose scheduler is at
``--scheduler ADDRESS`` (its workers must see the bags' paths).  Out, in DIR:

* ``campaign.parquet`` and ``campaign.csv``: one row per recording in date order, its fitted
  parameters with 95 % intervals, its verdict; a recording that failed is a row with its error;
* ``trends.json`` and ``report/index.html``: each parameter against the recording's date with
  its interval, the reference (the first ``--reference`` recordings pooled), the first
  recording that left it and what the diagnosis named there;
* ``cache/``: one result per (bag content, model, options); a rerun reuses them.

The local workers start while this process reads the model and the bags, forked from one
fork server that has imported the package's analysis once (:func:`start_fork_server`); the
newest recordings go first (where a campaign has changed, the diagnosis works longest); this
process writes the table and the report, with pandas and matplotlib imported in a thread
while the workers start.  ``--json`` adds where the time went (``timing``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

from stewart_emulator.core.dofs import DOFS

COMMAND = "campaign"
HELP = ("analyse and diagnose every recording of a campaign in parallel (local processes or "
        "a Dask cluster): one table of fitted parameters with 95% intervals and verdicts, and "
        "an HTML report of the trends")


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
                       "processes on this machine (default: the CPU count)")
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
    it cannot be analysed.  Runs on a worker (or in-process): everything it needs is in
    its arguments."""
    from stewart_emulator.analysis.campaign import CampaignOptions, failed
    from stewart_emulator.errors import StewartError
    from stewart_emulator.io.bag import reading_once
    from stewart_emulator.io.limiting import DIAGNOSTICS_TOPIC

    name = Path(recording).name or recording
    opts = CampaignOptions(**options)
    try:
        with reading_once(also=[DIAGNOSTICS_TOPIC]):  # the bag's files read once for all three
            res = _analysed(recording, name, opts, model_doc, content_hash, start_ns)
    except StewartError as err:
        res = failed(recording, name, err, content_hash, start_ns)
    except Exception as err:  # noqa: BLE001  (a bug on one recording must not lose the rest)
        res = failed(recording, name, f"internal error: {type(err).__name__}: {err}",
                     content_hash, start_ns)
    return res.to_json()


def _analysed(recording: str, name: str, opts, model_doc: dict, content_hash: str,
              start_ns: int | None):
    """The :class:`RecordingResult` of one bag: loaded as ``analyse`` and ``diagnose`` load
    it, with the emulator's limiting over its signal (``io/limiting.py``)."""
    from stewart_emulator.analysis.campaign import analyse_recording
    from stewart_emulator.cli.analyse import load_signals
    from stewart_emulator.cli.compare import load_measurement
    from stewart_emulator.core.model import Model
    from stewart_emulator.io.limiting import recording_limiting

    model = Model.from_dict(model_doc)
    signals = load_signals(recording, opts.input_topic, opts.output_topic, opts.dof)
    meas = load_measurement([recording], opts.input_topic, opts.output_topic, opts.dof,
                            opts.period_s, opts.sensor)
    limiting = recording_limiting(recording, signals[5]["input_topic"])
    return analyse_recording(recording, name, signals, meas, model, opts, content_hash,
                             start_ns, None if limiting is None else limiting.to_json())


def warm_for_outputs() -> None:
    """Import what the table and the report need (pandas, matplotlib): in a thread of this
    process, started with the workers -- most of it while the fork server still imports and
    this process's own reading is done -- so that the outputs are written at once after the
    last recording, by this process (the workers never import either)."""
    import pandas  # noqa: F401  (imported for the table's writer)

    from stewart_emulator.analysis.page import pyplot

    pyplot()


def _timed(recording: str, *args) -> dict:
    """:func:`process_recording` with how long it took (``_busy_s``, wall; ``_cpu_s``, this
    process's CPU) and where (``_worker``), for the command's timing; they are taken off
    before the row is kept."""
    t0, c0 = time.perf_counter(), time.process_time()
    doc = process_recording(recording, *args)
    doc["_busy_s"], doc["_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    doc["_worker"] = f"{os.uname().nodename}:{os.getpid()}"
    return doc


#: What a worker imports to analyse a recording: imported once, into the fork server the
#: local workers are forked from.  Not matplotlib nor pandas, which only the report and the
#: table need (0.4 s and 0.3 s on the start's critical path): this process writes those
#: (:func:`warm_for_outputs`).  Nor numba: the analysis of a linear model runs no compiled
#: kernel (the period finder's peaks are numpy's), and numba's import was 0.2 s of the
#: server's 0.65 s before the first fork, with another 0.2 s in each worker's first
#: recording setting up its compiler; a worker whose diagnosis simulates a nonlinear
#: candidate imports it at the kernel's first call (:mod:`~stewart_emulator.core.effects.jit`).
WORKER_MODULES = ("stewart_emulator.cli.campaign", "stewart_emulator.analysis.campaign",
                  "stewart_emulator.analysis.report", "stewart_emulator.analysis.diagnosis",
                  "stewart_emulator.analysis.diagnosis.experiment",
                  "stewart_emulator.analysis.spectral", "stewart_emulator.cli.analyse",
                  "stewart_emulator.cli.compare", "stewart_emulator.io.bag",
                  "stewart_emulator.io.cdr", "stewart_emulator.io.mcap_scan",
                  "stewart_emulator.io.raw", "stewart_emulator.io.source",
                  "stewart_emulator.io.truncation", "stewart_emulator.io.limiting",
                  "stewart_emulator.io.key_values")


#: A local worker's environment: one thread per BLAS, as one task at a time per worker -- the
#: threads Dask gives its workers (``distributed.nanny.pre-spawn-environ``).  Without it
#: numpy's and scipy's OpenBLAS each ran a thread server that spun beside every worker (4
#: CPU-s of 18 in a 12-day campaign on one worker, taken from the other worker on two).  Not
#: Dask's ``MALLOC_TRIM_THRESHOLD_=65536`` (memory handed back to the system at every free,
#: for workers that live for days): for a campaign's workers it took 3.8x the page faults and
#: 12 % more time analysing the same 12 recordings, for the same peak memory (213 MB).
#: Instead glibc keeps 64 MiB free at the top of its heap (``MALLOC_TOP_PAD_``): the arrays
#: of one recording after another reuse it, 78k page faults -> 1k and 3-4 % less time, the
#: same peak (215 MB).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MALLOC_TOP_PAD_": str(64 << 20)}
#: ... and what it must not have: ``distributed``, once imported, sets Dask's trim threshold
#: in this process's environment (a library user's, a test's), which the workers would take.
WORKER_ENV_UNSET = ("MALLOC_TRIM_THRESHOLD_",)


def start_fork_server() -> None:
    """Start (once per process) the fork server the local workers are forked from, with
    :data:`WORKER_MODULES` preloaded and :data:`WORKER_ENV` (the server imports numpy, so the
    setting must be there before it does).  A worker is then a fork of a process that has
    imported everything: no worker imports the package, and this process need not have
    imported it either -- the server imports while this one reads the model and the bags."""
    import multiprocessing
    from multiprocessing import forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(list(WORKER_MODULES))
    saved = {k: os.environ.get(k) for k in (*WORKER_ENV, *WORKER_ENV_UNSET)}
    os.environ.update(WORKER_ENV)
    for k in WORKER_ENV_UNSET:
        os.environ.pop(k, None)
    try:
        forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def stop_fork_server() -> None:
    """Stop the fork server now, if it runs (it holds no state: its workers are closed).

    Left to itself it exits with this process, after its interpreter's teardown with every
    preloaded module -- about 0.8 s during which it still holds this command's stdout and
    stderr, so that whatever reads them (a pipe, a CI log, ``| tee``) waited that much longer
    than the command.  SIGTERM ends it without the teardown; a later campaign in the same
    process starts a new one."""
    import signal
    from multiprocessing import forkserver

    server = forkserver._forkserver
    pid = getattr(server, "_forkserver_pid", None)
    if pid is None or not hasattr(server, "_stop"):
        return
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    try:
        server._stop()  # closes its pipe, reaps it, forgets it (CPython's own reset)
    except (ChildProcessError, OSError):
        pass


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
    """In-process execution with the interface the campaign uses of its workers, on one BLAS
    thread as a worker has (:data:`WORKER_ENV`, Dask's too): the same rows to the last digit
    wherever they were computed -- the thread count changes how OpenBLAS splits a long
    product (a period's projection onto its lines), and so its rounding, which the fits carry
    into the 15th digit of a verdict's parameters."""

    def run(self, jobs, on_done) -> None:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            for i, args in jobs:
                on_done(i, _timed(*args))

    def close(self) -> None:
        pass


class _Dask:
    """A ``dask.distributed`` client of the cluster whose scheduler is at ``scheduler``."""

    def __init__(self, scheduler: str) -> None:
        from dask.distributed import Client

        from stewart_emulator.errors import ConfigError

        try:
            self.client = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError) as err:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler} ({err})") \
                from err

    def run(self, jobs, on_done) -> None:
        from dask.distributed import as_completed

        futures = {}
        for k, (i, args) in enumerate(jobs):  # in the order given, whichever worker is free
            fut = self.client.submit(_timed, *args, pure=False, priority=len(jobs) - k,
                                     key=f"recording-{i}-{os.getpid()}-{time.time_ns()}")
            futures[fut] = (i, args)
        for fut in as_completed(list(futures)):
            i, args = futures[fut]
            try:
                doc = fut.result()
            except Exception as err:  # noqa: BLE001  (a lost worker: that row, not the rest)
                doc = _lost(args, f"{type(err).__name__}: {err}")
            on_done(i, doc)

    def close(self) -> None:
        self.client.close()


def _lost(args: tuple, why: str) -> dict:
    """The row of a recording whose worker was lost (not cached: a rerun computes it)."""
    from stewart_emulator.analysis.campaign import failed

    rec = args[0]
    doc = failed(rec, Path(rec).name or rec, f"worker failed: {why}", args[3],
                 args[4]).to_json()
    doc["_transient"] = True
    return doc


def _serve(conn) -> None:
    """A local worker's loop: ``(function, args)`` in, ``("ok", result)`` or ``("err",
    exception)`` out, until None or the command's end of the pipe closes.  ^C goes to the
    command, which closes the workers."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        fn, args = task
        try:
            reply = ("ok", fn(*args))
        except BaseException as err:  # noqa: BLE001  (the command decides what it means)
            reply = ("err", err)
        try:
            conn.send(reply)
        except OSError:  # the command's end is gone: nothing to report to
            return
        except Exception as err:  # noqa: BLE001  (an exception or a result that won't pickle)
            try:
                conn.send(("err", RuntimeError(f"{type(err).__name__}: {err}")))
            except OSError:
                return


class _Local:
    """``workers`` processes on this machine, forked from the fork server
    (:func:`start_fork_server`: everything a recording needs imported once, before the first
    fork), each given one task at a time over a pipe of its own.

    Started in well under a second after the server's imports -- a Dask ``LocalCluster`` took
    0.6-1.5 s more here (its scheduler, a nanny per worker and each worker's own start, with
    ``distributed`` imported in this process and in the server), the largest part of a small
    campaign's fixed cost.  A worker that dies (killed, out of memory, a crash in compiled
    code) loses the recording it had, as a row that says so (not cached), and another is
    forked in its place; the rest go on."""

    def __init__(self, workers: int) -> None:
        import multiprocessing

        start_fork_server()
        self._ctx = multiprocessing.get_context("forkserver")
        self.lost, self.broken = 0, ""  # workers lost; why none could be forked, if so
        self._pool: list = []
        self._doing: dict = {}  # a busy worker -> its task's tag
        try:
            for _ in range(workers):
                self._pool.append(self._fork())
        except BaseException:
            self.close()
            raise

    def _fork(self):
        start_fork_server()  # a server that died is started again with WORKER_ENV, not bare
        here, there = self._ctx.Pipe()
        proc = self._ctx.Process(target=_serve, args=(there,), daemon=True,
                                 name="campaign-worker")
        proc.start()
        there.close()
        return _Worker(proc, here)

    def n_workers(self) -> int:
        return len(self._pool)

    def _give(self, worker, tag, fn, args) -> None:
        worker.conn.send((fn, args))
        self._doing[worker] = tag

    def _next(self) -> list:
        """Wait for at least one busy worker to answer or die: ``[(worker, tag, ok, value)]``
        (a dead worker: ok None, value its exit code), each freed (a dead one replaced)."""
        from multiprocessing.connection import wait

        waits = {}
        for w in self._doing:
            waits[w.conn] = w
            waits[w.proc.sentinel] = w
        out, seen = [], set()
        for ready in wait(list(waits)):
            w = waits[ready]
            if w in seen:
                continue
            seen.add(w)
            tag = self._doing.pop(w)
            try:
                kind, value = w.conn.recv()
                out.append((w, tag, kind == "ok", value))
            except (EOFError, OSError):  # died with the task
                w.proc.join(1.0)
                out.append((w, tag, None, w.proc.exitcode))
                self._replace(w)
            except Exception as err:  # noqa: BLE001  (a reply that will not unpickle here)
                out.append((w, tag, False, err))
        return out

    def _replace(self, dead) -> None:
        self.lost += 1
        dead.conn.close()
        dead.proc.join(0)
        if not dead.proc.is_alive():
            dead.proc.close()
        i = self._pool.index(dead)
        try:
            self._pool[i] = self._fork()
        except Exception as err:  # noqa: BLE001  (no fork server left: go on with the others)
            del self._pool[i]
            self.broken = f"no worker process could be started ({type(err).__name__}: {err})"

    def busy(self) -> dict:
        """``{recording's index: pid}`` of the recordings being analysed now."""
        return {tag[0]: w.proc.pid for w, tag in self._doing.items()}

    def _idle(self) -> list:
        """The workers without a task (one that died idle is replaced first)."""
        for w in [w for w in self._pool if w not in self._doing and not w.proc.is_alive()]:
            w.proc.join(0)
            self._replace(w)
        return [w for w in self._pool if w not in self._doing]

    def run(self, jobs, on_done) -> None:
        pending = list(reversed(jobs))  # popped from the end: in the order given
        left = len(jobs)
        refused: dict = {}  # job -> how many workers died before it reached them
        while left:
            for w in self._idle():
                if not pending:
                    break
                i, args = pending.pop()
                try:
                    self._give(w, (i, args), _timed, args)
                except OSError:  # it died idle just now: a new one takes the job
                    self._replace(w)
                    refused[i] = refused.get(i, 0) + 1
                    if refused[i] < 3:
                        pending.append((i, args))
                    else:
                        left -= 1
                        on_done(i, _lost(args, self.broken or "three worker processes "
                                                              "ended before it reached them"))
            if not self._pool:  # every worker lost and none could be forked: say so per row
                while pending:
                    i, args = pending.pop()
                    left -= 1
                    on_done(i, _lost(args, self.broken))
                continue
            if not self._doing:  # every send failed this round: the new workers take them
                continue
            for _w, (i, args), ok, value in self._next():
                if ok is None:
                    doc = _lost(args, f"its process ended (exit code {value}) while it "
                                      f"analysed this recording")
                elif ok:
                    doc = value
                else:
                    doc = _lost(args, f"{type(value).__name__}: {value}")
                left -= 1
                on_done(i, doc)

    def close(self) -> None:
        """Stop the workers: an idle one when it reads the end, one still busy (^C, an error
        in this process) at once."""
        for w in self._pool:
            try:
                if w in self._doing:
                    w.proc.terminate()
                else:
                    w.conn.send(None)
            except OSError:
                pass
        for w in self._pool:
            w.proc.join(2.0)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(1.0)
            w.conn.close()
            if not w.proc.is_alive():
                w.proc.close()
        self._pool, self._doing = [], {}


class _Worker:
    """A local worker: its process and the command's end of its pipe (hashable by identity)."""

    __slots__ = ("proc", "conn")

    def __init__(self, proc, conn) -> None:
        self.proc, self.conn = proc, conn


class _Ahead:
    """An executor made by ``factory`` in a thread of its own, started (:meth:`start`) before
    it is needed -- the workers start while this process reads the model and the bags -- or
    on first use.  :meth:`close` closes it if it was made."""

    def __init__(self, factory, on_start=None) -> None:
        self._factory, self._thread, self._made, self._err = factory, None, None, None
        self.on_start = on_start  # called once, as the executor starts to be made

    def start(self) -> "_Ahead":
        if self._thread is None:
            self._thread = threading.Thread(target=self._make, name="campaign-workers",
                                            daemon=True)
            self._thread.start()
            if self.on_start is not None:
                self.on_start()
        return self

    def _make(self) -> None:
        try:
            self._made = self._factory()
        except BaseException as err:  # noqa: BLE001  (raised where the executor is used)
            self._err = err

    @property
    def started(self) -> bool:
        return self._thread is not None

    def get(self):
        self.start()._thread.join()
        if self._err is not None:
            raise self._err
        return self._made

    def run(self, jobs, on_done) -> None:
        self.get().run(jobs, on_done)

    def close(self) -> None:
        if self._thread is not None:
            self._thread.join()
            if self._made is not None:
                self._made.close()


def newest_first(jobs: list) -> list:
    """The jobs by the recording's start time, newest first (undated last): where a campaign
    has changed -- its latest days -- the diagnosis fits the most, so the longest recordings
    start first and no worker is left with one while the others wait."""
    return sorted(jobs, key=lambda job: (job[1][4] is None, -(job[1][4] or 0)))


def run_campaign(recordings: list[str], model, options, out_dir: str | Path, *,
                 executor=None, use_cache: bool = True, progress=None,
                 close_executor: bool = True, timing: dict | None = None) -> list:
    """Every recording's :class:`~stewart_emulator.analysis.campaign.RecordingResult`, in the
    order given: from ``out_dir/cache`` when the same bag content was analysed with the same
    model and options, else computed by ``executor`` -- an object with ``run(jobs, on_done)``
    and ``close()``, or a factory of one, called only when something is left to compute
    (None: in this process, one after another), newest recording first (:func:`newest_first`).
    The executor is closed at the end unless ``close_executor`` is False.  ``timing``, when
    given, receives the seconds each worker spent analysing (``busy_s``, wall, and ``cpu_s``,
    its CPU: worker -> s)."""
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
    timing = {} if timing is None else timing
    busy, cpu = timing.setdefault("busy_s", {}), timing.setdefault("cpu_s", {})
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
        worker = doc.pop("_worker", "?")
        busy[worker] = busy.get(worker, 0.0) + doc.pop("_busy_s", 0.0)
        cpu[worker] = cpu.get(worker, 0.0) + doc.pop("_cpu_s", 0.0)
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
        elif callable(executor):  # a factory: the workers start only when there is work
            executor = executor()
        try:
            executor.run(newest_first(jobs), done)
        finally:
            if close_executor:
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
    for col in ("start_ns", "limited_ticks", "limited_of"):  # whole numbers, or none
        frame[col] = frame[col].astype("Int64")
    pq, csv = out_dir / "campaign.parquet", out_dir / "campaign.csv"
    frame.to_parquet(pq, index=False)
    frame.to_csv(csv, index=False)
    return pq, csv


def _computes(args: argparse.Namespace, out: Path) -> bool:
    """A run that will analyse something for sure: the cache is off, or there is none yet
    (then the local workers are started at once, before the model and the bags are read)."""
    return args.no_cache or not any((out / "cache").glob("*.json"))


def write_outputs(results: list, tr, out: Path, title: str) -> tuple:
    """The table (:func:`write_table`) and the report; nothing of the report when it is
    current (the same rows, trends and title)."""
    from stewart_emulator.analysis.campaign_report import write_campaign_report

    write_table(results, tr.order, out)
    write_campaign_report(results, tr, out / "report", title)
    return out / "campaign.parquet", out / "campaign.csv", out / "report" / "index.html"


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    _check(args)
    out = Path(args.out)
    workers = args.workers or os.cpu_count() or 1
    pool = _Ahead(lambda: _Dask(args.scheduler) if args.scheduler else _Local(workers))
    if args.scheduler is None and _computes(args, out):
        start_fork_server()  # imports for the workers while this process reads (below)
        pool.start()
    try:
        return _run(args, out, workers, pool, t0)
    finally:
        pool.close()
        if pool.started and args.scheduler is None:
            stop_fork_server()


def _run(args: argparse.Namespace, out: Path, workers: int, pool: _Ahead, t0: float) -> int:
    from stewart_emulator.analysis.campaign import CampaignOptions, trends
    from stewart_emulator.analysis.campaign_report import summary_lines
    from stewart_emulator.cli.paths import write_json
    from stewart_emulator.cli.progress import Progress
    from stewart_emulator.core.model import Model
    from stewart_emulator.io.recordings import find_recordings

    model = Model.load(args.model)
    options = CampaignOptions(args.dof, args.input_topic, args.output_topic, args.period_s,
                              args.sensor_model)
    recordings = find_recordings(args.bags)
    out.mkdir(parents=True, exist_ok=True)
    prog = Progress("campaign", total=len(recordings))
    where = args.scheduler or f"{workers} local worker(s)"
    prog.message(f"campaign: {len(recordings)} recording(s) on {where}")
    timing: dict = {}
    # this process writes the outputs: what they need is imported as the workers start (now,
    # or at the first recording the cache lacks; a rerun with nothing to compute needs no
    # figure unless its report is out of date)
    warm = threading.Thread(target=warm_for_outputs, name="campaign-warm", daemon=True)
    if pool.started:
        warm.start()
    else:
        pool.on_start = warm.start
    results = run_campaign(recordings, model, options, out, executor=pool,
                           use_cache=not args.no_cache, progress=prog, close_executor=False,
                           timing=timing)
    t_analysed = time.perf_counter()
    n_err = sum(not r.ok for r in results)
    prog.finish(f"{len(results)} recording(s), {n_err} failed")
    tr = trends(results, args.reference)
    (out / "trends.json").write_text(json.dumps(tr.to_json(), indent=2) + "\n")
    if warm.is_alive():
        warm.join()
    pq, csv, report = write_outputs(results, tr, out, f"campaign: {len(results)} recordings "
                                    f"against {model.name}")
    for line in summary_lines(results, tr):
        print(line, file=sys.stderr)
    print(f"table {pq} ({csv.name})\nreport {report}", file=sys.stderr)
    write_json({"recordings": [results[i].to_json() for i in tr.order],
                "trends": tr.to_json(),
                "timing": {"on": where, "analysed_after_s": t_analysed - t0,
                           "written_after_s": time.perf_counter() - t0,
                           **{k: sorted(timing[k].values(), reverse=True)
                              for k in ("busy_s", "cpu_s")}}}, args.json)
    return 0
