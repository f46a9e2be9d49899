"""Bag figures, each beside its baseline from the same run.

* ``bag_load_msgs_per_s``: bag -> numpy time series on the fast path (MCAP, zstd chunks);
  baselines ``rosbags_deserialize_msgs_per_s`` (rosbags' own deserialise of the same bag) and
  ``rosbags_raw_read_msgs_per_s`` (rosbags only iterating the raw messages).
* ``rosbags_path_msgs_per_s``: the same recording as a sqlite3 bag, read into the same series
  through the general (rosbags) path; baseline ``rosbags_raw_read_sqlite3_msgs_per_s``.
  ``rosbags_path_mcap_msgs_per_s``: the general path forced on the MCAP bag (what the fast
  path saves).
* ``bag_write_msgs_per_s``: :class:`BagWriter` throughput with the default flush interval
  (0.05 s); baselines ``bag_write_flush_0p5s_msgs_per_s`` (the old 0.5 s) and
  ``bag_write_unflushed_msgs_per_s`` (chunks closed by size only).
* ``bag_kill_loss_ms``: a writer process at 1 kHz killed with SIGKILL: log time of the kill
  minus the last message on disk (worst of the runs), default flush; baseline
  ``bag_kill_loss_flush_0p5s_ms``.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

POSE, IMU = "geometry_msgs/msg/PoseStamped", "sensor_msgs/msg/Imu"
TOPICS = ("/stewart/platform/pose", "/stewart/imu/data")

_KILL_WRITER = """
import sys, time
import numpy as np
from stewart_emulator.io.bag import BagWriter
from stewart_emulator.io import cdr
w = BagWriter(sys.argv[1], flush_interval_s=float(sys.argv[2]))
w.add_topic("/p", "geometry_msgs/msg/PoseStamped")
payload = cdr.encode_fixed("geometry_msgs/msg/PoseStamped", np.array([0]), np.zeros((1, 6)),
                           "platform_neutral")[0]
print("ready", flush=True)
t0, k = time.monotonic(), 0
while True:
    w.write("/p", time.time_ns(), payload)
    k += 1
    time.sleep(max(0.0, t0 + k * 1e-3 - time.monotonic()))
"""


def _series(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 2_000_000
    vals = np.random.default_rng(0).normal(size=(n, 6)) * 0.01
    imu = np.concatenate([vals, np.tile([0, 0, 0, 1.0], (n, 1))], axis=1)
    return stamps, vals, imu


def _rate(n: int, fn) -> float:
    t0 = time.perf_counter()
    fn()
    return n / (time.perf_counter() - t0)


def load_figures(tmp: Path, n_msgs: int) -> dict[str, float]:
    """Fast path, rosbags path and rosbags' own figures on the same recording."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    from stewart_emulator.io import cdr, rosbags_reader
    from stewart_emulator.io.bag import BagWriter, decode_raw, read_topics
    from stewart_emulator.io.source import open_source

    bag, db3 = tmp / "bag", tmp / "db3"
    stamps, vals, imu = _series(n_msgs // 2)
    with BagWriter(bag) as w:
        w.write_series(TOPICS[0], POSE, stamps, vals, "platform_neutral")
        w.write_series(TOPICS[1], IMU, stamps, imu, "imu_link")
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(db3, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        for topic, typ, rows, frame in ((TOPICS[0], POSE, vals, "platform_neutral"),
                                        (TOPICS[1], IMU, imu, "imu_link")):
            conn = w.add_connection(topic, typ, typestore=ts)
            for s, d in zip(stamps, cdr.encode_fixed(typ, stamps, rows, frame)):
                w.write(conn, int(s), d)
    n = 2 * len(stamps)

    def deserialize() -> None:
        with AnyReader([bag], default_typestore=ts) as r:
            for c, _, raw in r.messages():
                r.deserialize(raw, c.msgtype)

    def raw_read(path: Path):
        def go() -> None:
            with AnyReader([path], default_typestore=ts) as r:
                for _ in r.messages():
                    pass
        return go

    def general_path_on_mcap() -> None:
        raws = rosbags_reader.read_raw(open_source(bag), set(TOPICS))
        for t in TOPICS:
            decode_raw(t, raws[t])

    return {
        "bag_load_msgs_per_s": _rate(n, lambda: read_topics(bag, TOPICS)),
        "rosbags_path_mcap_msgs_per_s": _rate(n, general_path_on_mcap),
        "rosbags_deserialize_msgs_per_s": _rate(n, deserialize),
        "rosbags_raw_read_msgs_per_s": _rate(n, raw_read(bag)),
        "rosbags_path_msgs_per_s": _rate(n, lambda: read_topics(db3, TOPICS)),
        "rosbags_raw_read_sqlite3_msgs_per_s": _rate(n, raw_read(db3)),
        "bag_msgs": float(n),
    }


def write_figures(tmp: Path, n_msgs: int) -> dict[str, float]:
    """BagWriter throughput (pre-encoded payloads) by flush interval."""
    from stewart_emulator.io import cdr
    from stewart_emulator.io.bag import DEFAULT_FLUSH_INTERVAL_S, BagWriter

    stamps, vals, _ = _series(n_msgs)
    payloads = cdr.encode_fixed(POSE, stamps, vals, "platform_neutral")
    out = {}
    for key, interval in (("bag_write_msgs_per_s", DEFAULT_FLUSH_INTERVAL_S),
                          ("bag_write_flush_0p5s_msgs_per_s", 0.5),
                          ("bag_write_unflushed_msgs_per_s", None)):
        path = tmp / f"w_{key}"

        def go() -> None:
            with BagWriter(path, flush_interval_s=interval) as w:
                w.add_topic(TOPICS[0], POSE)
                for s, d in zip(stamps.tolist(), payloads):
                    w.write(TOPICS[0], s, d)
        out[key] = _rate(len(stamps), go)
        if key == "bag_write_msgs_per_s":
            size = sum(f.stat().st_size for f in path.glob("*.mcap"))
            out["bag_write_bytes_per_msg"] = size / len(stamps)
    return out


def _kill_loss_ms(tmp: Path, interval_s: float, run_s: float, seed: int) -> float:
    """Kill a 1 kHz writer after ``run_s`` plus a seeded random fraction of a flush; ms lost."""
    from stewart_emulator.io.bag import read_raw

    bag = tmp / f"kill_{interval_s}_{seed}"
    proc = subprocess.Popen([sys.executable, "-c", _KILL_WRITER, str(bag), str(interval_s)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        proc.stdout.readline()
        time.sleep(run_s + np.random.default_rng(seed).uniform(0.0, 0.25))
        t_kill = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    log_ns = read_raw(bag)["/p"].log_ns
    return (t_kill - max(log_ns)) * 1e-6


def kill_figures(tmp: Path, runs: int, run_s: float) -> dict[str, float]:
    from stewart_emulator.io.bag import DEFAULT_FLUSH_INTERVAL_S

    out = {}
    for key, interval in (("bag_kill_loss_ms", DEFAULT_FLUSH_INTERVAL_S),
                          ("bag_kill_loss_flush_0p5s_ms", 0.5)):
        out[key] = max(_kill_loss_ms(tmp, interval, run_s, seed) for seed in range(runs))
    return out


def bag_figures(quick: bool) -> dict[str, float]:
    """Every bag figure (see the module docstring)."""
    tmp = Path(tempfile.mkdtemp(prefix="stewart_bench_bags_"))
    try:
        out = load_figures(tmp, 60000 if quick else 300000)
        out.update(write_figures(tmp, 20000 if quick else 100000))
        out.update(kill_figures(tmp, 1 if quick else 3, 1.0 if quick else 1.5))
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run(quick: bool) -> dict[str, float]:
    return bag_figures(quick)
