"""One short test recording, written in every storage a user may bring.

The recording is a heave multisine setpoint and the reduced model's platform pose (both
PoseStamped), so ``stewart-emulator analyse`` finds its describing function.  Writers:
this package's :class:`BagWriter` (the reference, plain MCAP) and rosbags -- MCAP with zstd
chunks, sqlite3, message- and file-mode zstd, split in two files, a Humble bag (MCAP with
Humble's definitions, and a sqlite3 one without any), ROS 1 -- with rosbags' own serialisers.
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_typestore

from stewart_emulator.core.frames import euler_to_quat
from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.io.bag import BagWriter, qos_yaml

POSE = "geometry_msgs/msg/PoseStamped"
TOPICS = ("/stewart/setpoint", "/stewart/platform/pose")
T0_NS = 1_700_000_000_000_000_000
RATE_HZ = 100.0


@dataclass(frozen=True)
class Recording:
    """Stamps (ns) and pose rows (surge .. yaw) per topic."""

    stamp_ns: np.ndarray
    rows: dict


def recording() -> Recording:
    sig = default_multisine("heave", lines=[1, 2, 3, 5, 8], period_s=4.0, n_periods=3,
                            fade_s=0.5)
    t = np.arange(0.0, sig.duration_s, 1.0 / RATE_HZ)
    u = sig.sample(t)
    model = Model.from_dict({"name": "r", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0}, {"effect": "delay", "tau_s": 0.035}]})
    pos, _, _ = model.simulate(t, u)
    stamps = T0_NS + np.round(t * 1e9).astype(np.int64)
    return Recording(stamps, {TOPICS[0]: u, TOPICS[1]: pos})


def write_reference(path: Path, rec: Recording, compression: str = "zstd") -> Path:
    with BagWriter(path, compression=compression) as w:
        for topic, rows in rec.rows.items():
            w.write_series(topic, POSE, rec.stamp_ns, rows, "platform_neutral")
    return path


def _messages(rec: Recording, store, topic: str) -> list:
    T = store.types
    q = euler_to_quat(*rec.rows[topic][:, 3:6].T)
    out = []
    for ns, row, qq in zip(rec.stamp_ns, rec.rows[topic], q):
        stamp = T["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000),
                                                nanosec=int(ns % 1_000_000_000))
        hdr_args = {"stamp": stamp, "frame_id": "platform_neutral"}
        if "seq" in [f[0] for f in store.fielddefs["std_msgs/msg/Header"][1]]:
            hdr_args["seq"] = 0
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=row[0], y=row[1], z=row[2]),
            orientation=T["geometry_msgs/msg/Quaternion"](x=qq[0], y=qq[1], z=qq[2], w=qq[3]))
        out.append(T[POSE](header=T["std_msgs/msg/Header"](**hdr_args), pose=pose))
    return out


def _cdr(rec: Recording, store, topic: str) -> list[bytes]:
    return [bytes(store.serialize_cdr(m, POSE)) for m in _messages(rec, store, topic)]


def write_rosbags(path: Path, rec: Recording, storage: str = "mcap", mode: str = "none",
                  store_name: str = "ROS2_JAZZY", span: slice = slice(None)) -> Path:
    """A rosbag2 bag by rosbags: ``storage`` mcap|sqlite3, ``mode`` none|storage (MCAP zstd
    chunks)|message|file; messages of ``span`` only."""
    store = get_typestore(getattr(Stores, store_name))
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w = Writer(path, version=9, storage_plugin=plugin)
    w.set_compression(getattr(CompressionMode, mode.upper()), CompressionFormat.ZSTD)
    with w:
        conns = {t: w.add_connection(t, POSE, typestore=store) for t in TOPICS}
        data = {t: _cdr(rec, store, t)[span] for t in TOPICS}
        for k, ns in enumerate(rec.stamp_ns[span]):
            for t in TOPICS:
                w.write(conns[t], int(ns), data[t][k])
    return path


def write_split(path: Path, rec: Recording, storage: str = "mcap") -> Path:
    """A bag in two files (as ``--max-bag-duration`` writes it), listed in metadata.yaml."""
    half = len(rec.stamp_ns) // 2
    parts = [write_rosbags(path.parent / f"{path.name}_part{i}", rec, storage, span=s)
             for i, s in enumerate((slice(0, half), slice(half, None)))]
    path.mkdir()
    infos, names = [], []
    for i, part in enumerate(parts):
        meta = yaml.safe_load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        src = part / meta["relative_file_paths"][0]
        name = f"{path.name}_{i}{src.suffix}"
        src.rename(path / name)
        names.append(name)
        infos.append(meta)
    meta = infos[0]
    meta["relative_file_paths"] = names
    meta["files"] = [{**m["files"][0], "path": n} for m, n in zip(infos, names)]
    for k, tw in enumerate(meta["topics_with_message_count"]):
        tw["message_count"] = sum(m["topics_with_message_count"][k]["message_count"]
                                  for m in infos)
    meta["message_count"] = sum(m["message_count"] for m in infos)
    end = infos[1]["starting_time"]["nanoseconds_since_epoch"] + infos[1]["duration"][
        "nanoseconds"]
    meta["duration"] = {"nanoseconds": end - meta["starting_time"]["nanoseconds_since_epoch"]}
    (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}))
    return path


def _humble_metadata(path: Path, rec: Recording, storage: str, fname: str) -> None:
    n = len(rec.stamp_ns)
    meta = {"rosbag2_bagfile_information": {
        "version": 5, "storage_identifier": storage, "relative_file_paths": [fname],
        "duration": {"nanoseconds": int(rec.stamp_ns[-1] - rec.stamp_ns[0])},
        "starting_time": {"nanoseconds_since_epoch": int(rec.stamp_ns[0])},
        "message_count": 2 * n,
        "topics_with_message_count": [{"topic_metadata": {
            "name": t, "type": POSE, "serialization_format": "cdr",
            "offered_qos_profiles": qos_yaml()}, "message_count": n} for t in TOPICS],
        "compression_format": "", "compression_mode": "",
        "files": [{"path": fname, "starting_time": {"nanoseconds_since_epoch":
                   int(rec.stamp_ns[0])}, "duration": {"nanoseconds": int(
                       rec.stamp_ns[-1] - rec.stamp_ns[0])}, "message_count": 2 * n}]}}
    (path / "metadata.yaml").write_text(yaml.safe_dump(meta))


def write_humble_sqlite(path: Path, rec: Recording) -> Path:
    """A Humble-era sqlite3 bag: schema version 3, no message definitions anywhere."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    path.mkdir()
    db = sqlite3.connect(path / f"{path.name}_0.db3")
    db.executescript("""
        CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
        CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL,
                              metadata TEXT NOT NULL);
        CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                            serialization_format TEXT NOT NULL,
                            offered_qos_profiles TEXT NOT NULL);
        CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                              timestamp INTEGER NOT NULL, data BLOB NOT NULL);
        INSERT INTO schema VALUES (3, 'humble');""")
    for i, t in enumerate(TOPICS, 1):
        db.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', ?)", (i, t, POSE, qos_yaml()))
        db.executemany("INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)",
                       [(i, int(ns), d) for ns, d in zip(rec.stamp_ns, _cdr(rec, store, t))])
    db.commit()
    db.close()
    _humble_metadata(path, rec, "sqlite3", f"{path.name}_0.db3")
    return path


def write_humble_mcap(path: Path, rec: Recording) -> Path:
    """A Humble MCAP bag: Humble's message definitions, version-5 metadata, no type hashes."""
    from mcap.writer import Writer as McapWriter

    store = get_typestore(Stores.ROS2_HUMBLE)
    path.mkdir()
    fname = f"{path.name}_0.mcap"
    with open(path / fname, "wb") as fh:
        w = McapWriter(fh)
        w.start(profile="ros2", library="rosbag2 humble (test)")
        sid = w.register_schema(POSE, "ros2msg", store.generate_msgdef(POSE)[0].encode())
        cids = {t: w.register_channel(t, "cdr", sid, {"offered_qos_profiles": qos_yaml()})
                for t in TOPICS}
        data = {t: _cdr(rec, store, t) for t in TOPICS}
        for k, ns in enumerate(rec.stamp_ns):
            for t in TOPICS:
                w.add_message(cids[t], int(ns), data[t][k], int(ns), k)
        w.finish()
    _humble_metadata(path, rec, "mcap", fname)
    return path


def write_ros1(path: Path, rec: Recording) -> Path:
    """A ROS 1 (noetic) ``.bag`` file."""
    from rosbags.rosbag1 import Writer as Writer1

    store = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(path) as w:
        conns = {t: w.add_connection(t, POSE, typestore=store) for t in TOPICS}
        msgs = {t: _messages(rec, store, t) for t in TOPICS}
        for k, ns in enumerate(rec.stamp_ns):
            for t in TOPICS:
                w.write(conns[t], int(ns), bytes(store.serialize_ros1(msgs[t][k], POSE)))
    return path
