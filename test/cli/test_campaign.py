"""``stewart-emulator campaign`` on a generated campaign of daily heave checks
(test/campaign_cases/generate.py: the delay creeps up from day 4, a 6 Hz mode appears on
day 6), on two real local worker processes (and a Dask cluster for ``--scheduler``):

* the first recording outside the delay's reference is day 4, and the diagnosis names the
  delay there; the first to name a resonance is day 6;
* every delay before the mode is the generator's truth within its interval;
* a broken and a missing recording are rows with their errors;
* the rows are identical to an in-process serial run;
* a rerun takes every result from the cache.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from stewart_emulator.analysis.campaign import CampaignOptions
from stewart_emulator.cli.campaign import run_campaign
from stewart_emulator.cli.main import main
from stewart_emulator.core.model import Model
from test.campaign_cases.generate import generate, schedule

CREEP_DAY, MODE_DAY, N_DAYS = 4, 6, 7


@pytest.fixture(scope="module")
def checks(tmp_path_factory):
    d = tmp_path_factory.mktemp("checks")
    days = schedule(N_DAYS, creep_day=CREEP_DAY, mode_day=MODE_DAY)
    bags = generate(d / "site", days)
    broken = d / "broken"  # metadata intact, the MCAP file cut short and scrambled
    shutil.copytree(bags[1], broken)
    mcap = next(broken.glob("*.mcap"))
    mcap.rename(broken / "broken_0.mcap")
    (broken / "broken_0.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    meta = (broken / "metadata.yaml").read_text().replace(mcap.name, "broken_0.mcap")
    (broken / "metadata.yaml").write_text(meta)
    return d, days, bags, broken


def _cli(d, broken, out) -> list[str]:
    return ["campaign", f"{d}/site/day_*", str(broken), str(d / "missing"), "--model",
            str(d / "site" / "nominal.yaml"), "--workers", "2", "--out", str(out)]


@pytest.mark.slow
@pytest.mark.pipeline
def test_campaign_on_two_workers_flags_the_day_and_matches_the_serial_run(checks, tmp_path,
                                                                          capsys):
    d, days, bags, broken = checks
    out = tmp_path / "out"
    assert main(_cli(d, broken, out)) == 0
    err = capsys.readouterr().err
    assert "on 2 local worker(s)" in err
    from multiprocessing import forkserver
    assert forkserver._forkserver._forkserver_pid is None  # stopped with the command

    table = pd.read_parquet(out / "campaign.parquet")
    csv = pd.read_csv(out / "campaign.csv")
    assert list(table["recording"]) == list(csv["recording"])
    # date order (the broken copy of day 1 has its date, and sorts by name), undated last
    assert list(table["recording"]) == ["day_00", "broken"] + [
        f"day_{i:02d}" for i in range(1, N_DAYS)] + ["missing"]
    rows = table.set_index("recording")
    assert rows.loc["missing", "status"] == "error" and "no such bag" in rows.loc["missing",
                                                                                   "error"]
    assert rows.loc["broken", "status"] == "error" and "BagFormatError" in rows.loc["broken",
                                                                                     "error"]
    assert rows.loc["broken", "date_utc"] == rows.loc["day_01", "date_utc"]
    assert (rows.loc[[f"day_{i:02d}" for i in range(N_DAYS)], "status"] == "ok").all()

    # the generator's truth, within the intervals, up to the mode
    for day in days[:MODE_DAY]:
        r = rows.loc[f"day_{day.day:02d}"]
        se = (r["delay_tau_s_hi95"] - r["delay_tau_s_lo95"]) / (2 * 1.96)
        assert abs(r["delay_tau_s"] - day.tau_s) < 4 * se, (day, r["delay_tau_s"])

    tr = json.loads((out / "trends.json").read_text())
    dep = tr["departures"]["delay_tau_s"]
    assert dep["recording"] == f"day_{CREEP_DAY:02d}"
    assert dep["verdict"].startswith("refit delay")
    first = {e["effect"]: e["recording"] for e in tr["diagnosis_events"]}
    assert first["delay"] == f"day_{CREEP_DAY:02d}"
    assert first["resonance"] == f"day_{MODE_DAY:02d}"
    assert tr["references"]["delay_tau_s"]["recordings"] == ["day_00", "day_01", "day_02"]
    page = (out / "report" / "index.html").read_text()
    assert f"day_{CREEP_DAY:02d}" in page and (out / "report" / "trend_delay_tau_s.png").is_file()

    # the same recordings in this process, one after another: identical results
    model = Model.load(d / "site" / "nominal.yaml")
    pick = [str(bags[CREEP_DAY]), str(bags[MODE_DAY])]
    serial = run_campaign(pick, model, CampaignOptions(), tmp_path / "serial")
    parallel = {doc["name"]: doc for doc in (json.loads(p.read_text())
                                             for p in (out / "cache").glob("*.json"))}
    for r in serial:
        assert r.to_json() == parallel[r.name], r.name

    # a rerun: everything from the cache (the broken recording's error too), same table
    assert main(_cli(d, broken, out)) == 0
    err = capsys.readouterr().err
    assert f"{N_DAYS + 1} from the cache, 1 unreadable, 0 to analyse" in err
    again = pd.read_parquet(out / "campaign.parquet")
    pd.testing.assert_frame_equal(again, table)


def test_campaign_bad_options_exit_2(tmp_path, capsys):
    model = tmp_path / "m.yaml"
    model.write_text("name: m\nblocks: [{effect: delay, tau_s: 0.03}]\n")
    for extra, word in ((["--workers", "0"], "--workers"), (["--reference", "0"],
                                                             "--reference")):
        rc = main(["campaign", str(tmp_path), "--model", str(model), "--out",
                   str(tmp_path / "o"), *extra])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and word in err


def test_the_cache_key_is_content_model_and_options(checks, tmp_path):
    """A rerun computes nothing; a renamed copy of a bag is the same recording; another
    model or other options are computed anew.  (The executor here only counts: what it
    returns is cached like a result.)"""
    from stewart_emulator.analysis.campaign import failed

    d, _, bags, _ = checks
    calls = []

    class Counting:
        def run(self, jobs, on_done):
            for i, args in jobs:
                calls.append(args[0])
                on_done(i, failed(args[0], Path(args[0]).name, f"counted {len(calls)}", args[3],
                                  args[4]).to_json())

        def close(self):
            pass

    model = Model.load(d / "site" / "nominal.yaml")
    one = [str(bags[0])]
    a = run_campaign(one, model, CampaignOptions(), tmp_path, executor=Counting())
    b = run_campaign(one, model, CampaignOptions(), tmp_path, executor=Counting())
    assert len(calls) == 1 and a[0].to_json() == b[0].to_json()
    copy = tmp_path / "renamed_copy"
    shutil.copytree(bags[0], copy)
    c = run_campaign([str(copy)], model, CampaignOptions(), tmp_path, executor=Counting())
    assert len(calls) == 1 and c[0].name == "renamed_copy" and c[0].error == "counted 1"
    run_campaign(one, Model.reduced(4.0, 0.030), CampaignOptions(), tmp_path,
                 executor=Counting())
    run_campaign(one, model, CampaignOptions(period_s=5.0), tmp_path, executor=Counting())
    run_campaign(one, model, CampaignOptions(), tmp_path, executor=Counting(),
                 use_cache=False)
    assert len(calls) == 4


@pytest.mark.slow
@pytest.mark.pipeline
def test_campaign_on_a_running_cluster(checks, tmp_path, capsys):
    """``--scheduler ADDRESS``: the work goes to a cluster that is already running (here one
    this test starts, a worker process of its own); its rows come back, errors included."""
    from dask.distributed import LocalCluster

    d, _, _, broken = checks
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        out = tmp_path / "out"
        rc = main(["campaign", str(broken), "--model", str(d / "site" / "nominal.yaml"),
                   "--scheduler", cluster.scheduler_address, "--out", str(out)])
        assert rc == 0
        assert f"on {cluster.scheduler_address}" in capsys.readouterr().err
        assert len(cluster.scheduler.task_prefixes) > 0  # the task ran on that cluster
    row = pd.read_csv(out / "campaign.csv").iloc[0]
    assert row["recording"] == "broken" and row["status"] == "error"


def test_unreachable_scheduler_exits_2(checks, tmp_path, capsys):
    import socket

    d, _, bags, _ = checks
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rc = main(["campaign", str(bags[0]), "--model", str(d / "site" / "nominal.yaml"),
               "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "o"),
               "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "cannot reach the Dask scheduler" in err[-1]


def test_the_newest_recordings_go_first_and_timing_stays_out_of_the_rows(checks, tmp_path):
    """The jobs reach the executor newest first (the days a campaign has changed on, which
    the diagnosis works longest at); the worker's timing (``_busy_s``, ``_cpu_s``,
    ``_worker``) is counted per worker and kept out of the cache and the rows."""
    from stewart_emulator.analysis.campaign import failed

    d, days, bags, _ = checks
    order, timing = [], {}

    class Timed:
        def run(self, jobs, on_done):
            for i, args in jobs:
                order.append(Path(args[0]).name)
                doc = failed(args[0], Path(args[0]).name, "timed", args[3], args[4]).to_json()
                on_done(i, {**doc, "_busy_s": 2.0, "_cpu_s": 1.5, "_worker": f"w{i % 2}"})

        def close(self):
            pass

    model = Model.load(d / "site" / "nominal.yaml")
    rows = run_campaign([str(b) for b in bags], model, CampaignOptions(), tmp_path,
                        executor=Timed(), timing=timing)
    assert order == [f"day_{i:02d}" for i in reversed(range(N_DAYS))]
    assert timing["busy_s"] == {"w0": 2.0 * 4, "w1": 2.0 * 3}
    assert timing["cpu_s"] == {"w0": 1.5 * 4, "w1": 1.5 * 3}
    cached = [json.loads(p.read_text()) for p in (tmp_path / "cache").glob("*.json")]
    assert len(cached) == N_DAYS
    assert not any(k.startswith("_") for doc in cached for k in doc)
    assert not any(k.startswith("_") for r in rows for k in r.to_json())


@pytest.mark.slow
def test_a_local_worker_that_dies_loses_its_recording_only(checks, tmp_path):
    """A worker killed while it analyses (here one stuck reading a FIFO, as on a hung network
    file system; SIGKILL, as the out-of-memory killer sends) is a row that says so, marked
    transient (a rerun computes it, not the cache); another worker is forked in its place and
    every other recording is analysed.  A task that fails in the worker outside the
    recording's own error handling is a row with its error too."""
    import os
    import signal

    from stewart_emulator.cli.campaign import _Local

    d, days, bags, _ = checks
    stuck = tmp_path / "stuck"
    stuck.mkdir()
    os.mkfifo(stuck / "x.mcap")  # opening it for reading blocks: no writer ever comes
    model = Model.load(d / "site" / "nominal.yaml").to_dict()
    opts = CampaignOptions().key()
    jobs = [(0, (str(stuck), model, opts, "h0", None))] + [
        (k, (str(bags[k]), model, opts, f"h{k}", None)) for k in (1, 2)] + [
        (3, (str(bags[3]), model, opts, "h3", None, "an argument too many"))]
    pool = _Local(2)
    docs, killed = {}, []

    def done(i, doc):
        docs[i] = doc
        if not killed:  # recording 0 is still stuck: the other worker finished one
            killed.append(pool.busy()[0])
            os.kill(killed[0], signal.SIGKILL)

    try:
        pool.run(jobs, done)
        assert sorted(docs) == [0, 1, 2, 3]
        assert docs[0]["status"] == "error" and docs[0]["_transient"] is True
        assert "exit code -9" in docs[0]["error"] and docs[0]["error"].startswith(
            "worker failed")
        assert docs[1]["status"] == docs[2]["status"] == "ok"
        assert docs[3]["status"] == "error" and "TypeError" in docs[3]["error"]
        assert pool.lost == 1 and pool.n_workers() == 2 and pool.busy() == {}
        pids = [w.proc.pid for w in pool._pool]
        assert killed[0] not in pids
    finally:
        pool.close()
    assert not any(os.path.exists(f"/proc/{pid}") for pid in pids)


def test_the_fork_server_stops_at_once_and_starts_again(monkeypatch):
    """The command stops the fork server it started (its own teardown held the command's
    stdout and stderr for about 0.8 s after the command ended); a later campaign in the same
    process gets a new one, with one BLAS thread and the heap's pad for its workers and not
    the trim threshold an import of ``distributed`` leaves in this process's environment
    (which stays as it was)."""
    import os
    from multiprocessing import forkserver

    from stewart_emulator.cli.campaign import start_fork_server, stop_fork_server

    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # as importing distributed does
    server = forkserver._forkserver
    start_fork_server()
    pid = server._forkserver_pid
    assert pid is not None and os.path.exists(f"/proc/{pid}")
    stop_fork_server()
    assert server._forkserver_pid is None and not os.path.exists(f"/proc/{pid}")
    stop_fork_server()  # nothing running: nothing to do
    start_fork_server()
    again = server._forkserver_pid
    assert again not in (None, pid)
    import multiprocessing

    child = multiprocessing.get_context("forkserver").Process(target=int)
    child.start()  # served: the server has started (its environment is readable)
    child.join()
    env = open(f"/proc/{again}/environ", "rb").read().split(b"\0")
    assert b"OPENBLAS_NUM_THREADS=1" in env and b"MALLOC_TOP_PAD_=67108864" in env
    assert not any(e.startswith(b"MALLOC_TRIM_THRESHOLD_") for e in env)
    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == "65536"
    assert "MALLOC_TOP_PAD_" not in os.environ
    stop_fork_server()


def test_the_worker_environment_is_dasks_threads_without_its_trim():
    """The local workers get the thread limits Dask gives its workers (one BLAS thread; the
    copy must not drift from Dask's), not its malloc trim threshold (measured slower here,
    for the same peak memory) but a 64 MiB pad kept at the top of the heap."""
    import dask.config
    import distributed  # noqa: F401  (registers Dask's distributed configuration)

    from stewart_emulator.cli.campaign import WORKER_ENV

    want = {k: str(v) for k, v in
            dask.config.get("distributed.nanny.pre-spawn-environ").items()}
    assert want.pop("MALLOC_TRIM_THRESHOLD_") == "65536"
    assert WORKER_ENV == {**want, "MALLOC_TOP_PAD_": str(64 << 20)}


def test_the_fork_servers_preload_is_what_a_recording_needs(checks, tmp_path):
    """In a fresh process with :data:`WORKER_MODULES` imported (the fork server's preload),
    analysing a recording -- one with a delay and a mode, so that the diagnosis fits its
    candidates -- imports no module of the package nor of scipy more: none is left to a
    worker's first recording.  Nor numba: a linear model's analysis runs no compiled kernel
    (numba and its compiler's set-up were 0.4 s of each worker's start)."""
    import subprocess
    import sys

    d, _days, bags, _broken = checks
    script = f"""
import importlib, json, sys
from stewart_emulator.cli.campaign import WORKER_MODULES, process_recording
for name in WORKER_MODULES:
    importlib.import_module(name)
before = set(sys.modules)
from stewart_emulator.analysis.campaign import CampaignOptions
from stewart_emulator.core.model import Model
model = Model.load({str(d / "site" / "nominal.yaml")!r}).to_dict()
doc = process_recording({str(bags[MODE_DAY])!r}, model, CampaignOptions().key())
new = sorted(m for m in set(sys.modules) - before
             if m.split(".")[0] in ("stewart_emulator", "scipy"))
print(json.dumps({{"new": new, "verdict": doc.get("verdict"), "error": doc.get("error"),
                  "numba": "numba" in sys.modules}}))
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True, cwd=tmp_path)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["error"] in (None, ""), got
    assert "resonance" in got["verdict"], got  # the candidates were fitted
    assert got["new"] == [], got["new"]
    assert not got["numba"]


def test_loading_a_model_imports_no_scipy():
    """``core.model`` is the first import of every command that reads a model (the
    campaign's command among them): scipy's linear algebra is imported where a block is
    discretised, not with the module (0.15 s of 0.23 s, measured)."""
    import subprocess
    import sys

    script = ("import sys; from stewart_emulator.core.model import Model; "
              "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
