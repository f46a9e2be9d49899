"""The general read path: every storage rosbags opens, as raw payloads per topic.

sqlite3 ``.db3`` bags, rosbag2 message- and file-mode compression, split bags (rosbags reads
every file ``metadata.yaml`` lists), bags without embedded message definitions (Humble's
sqlite3 bags: the type store of the bag's distribution stands in) and ROS 1 ``.bag`` files all
come through :class:`rosbags.highlevel.AnyReader`.  Every failure of rosbags, sqlite or a
decompressor is raised as :class:`~stewart_emulator.errors.BagFormatError`, chained.
"""

from __future__ import annotations

import struct
from contextlib import contextmanager
from typing import Iterator

from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.raw import RawTopic
from stewart_emulator.io.source import BagSource, one_line

#: ``metadata.yaml`` ``ros_distro`` -> rosbags type store used when a bag embeds no
#: message definitions.
DISTRO_STORES = {"foxy": "ROS2_FOXY", "galactic": "ROS2_GALACTIC", "humble": "ROS2_HUMBLE",
                 "iron": "ROS2_IRON", "jazzy": "ROS2_JAZZY", "kilted": "ROS2_KILTED"}
#: The last rosbag2 metadata version Humble writes (it names no distribution).
HUMBLE_METADATA_VERSION = 5
_FOREIGN_MODULES = ("rosbags", "apsw", "sqlite3", "zstandard", "backports", "compression",
                    "lz4", "_lz4", "ruamel")


def default_store_name(src: BagSource) -> str:
    """Name of the rosbags ``Stores`` member for a bag's distribution."""
    if src.storage == "rosbag1":
        return "ROS1_NOETIC"
    if src.ros_distro in DISTRO_STORES:
        return DISTRO_STORES[src.ros_distro]
    if src.has_metadata and 0 < src.metadata_version <= HUMBLE_METADATA_VERSION:
        return "ROS2_HUMBLE"
    return "ROS2_JAZZY"


def is_foreign_error(err: BaseException) -> bool:
    """An exception raised by rosbags or the storage/compression libraries it uses."""
    return type(err).__module__.split(".")[0] in _FOREIGN_MODULES or isinstance(
        err, (OSError, EOFError, KeyError, IndexError, ValueError, struct.error))


@contextmanager
def open_reader(src: BagSource) -> Iterator:
    """An open ``AnyReader`` on ``src``; every failure inside is a BagFormatError."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    paths = [src.path] if src.has_metadata else list(src.files)
    try:
        store = get_typestore(getattr(Stores, default_store_name(src)))
        with AnyReader(paths, default_typestore=store) as reader:
            yield reader
    except BagFormatError:
        raise
    except Exception as err:  # noqa: BLE001  (filtered just below)
        if not is_foreign_error(err):
            raise
        raise BagFormatError(f"cannot read bag {src.path}: {one_line(err)}") from err


def read_raw(src: BagSource, wanted: set | None = None) -> dict[str, RawTopic]:
    """Raw payloads per topic in log-time order (``wanted``: topics to keep, None: all)."""
    out: dict[str, RawTopic] = {}
    with open_reader(src) as r:
        ros1 = r.typestore if src.storage == "rosbag1" else None
        conns = [c for c in r.connections if wanted is None or c.topic in wanted]
        for c in conns:
            out.setdefault(c.topic, RawTopic(c.msgtype, ros1=ros1))
        if conns:
            for c, log_ns, data in r.messages(connections=conns):
                rt = out[c.topic]
                rt.log_ns.append(log_ns)
                rt.data.append(bytes(data))
    return out


def read_raw_checked(src: BagSource, wanted: set | None = None
                     ) -> tuple[dict[str, RawTopic], list, list]:
    """:func:`read_raw`, each file read to its last whole message: returns the topics, the
    files that end early (:class:`~.truncation.FileCut`) and per file ``(messages,
    first_ns, last_ns)`` (one entry for the whole bag when rosbags read it).

    A sqlite3 bag whose files SQLite would refuse or that hold an unfinished transaction
    (cut short, cut inside a page, a journal beside them: :mod:`.sqlite_scan`) is read page
    by page instead of through rosbags; so is one rosbags cannot open as malformed.  A bag
    read whole is still checked against ``metadata.yaml``'s counts.
    """
    from stewart_emulator.io import sqlite_scan

    if src.storage == "sqlite3" and src.compression_mode != "file":
        suspect = [f for f in src.files if sqlite_scan.looks_incomplete(f)]
        if suspect:
            return _read_sqlite_pages(src, wanted, malformed=False)
        try:
            raws = read_raw(src, wanted)
        except BagFormatError as err:
            if not _malformed(err):
                raise
            return _read_sqlite_pages(src, wanted, malformed=True)
    else:
        raws = read_raw(src, wanted)
    return raws, _short_of_claims(src, raws, wanted), [_span(raws)]


def _span(raws: dict[str, RawTopic]) -> tuple[int, int, int]:
    logs = [r.log_ns for r in raws.values() if r.log_ns]
    return (sum(len(v) for v in logs), min((min(v) for v in logs), default=0),
            max((max(v) for v in logs), default=0))


def _malformed(err: BaseException) -> bool:
    text = f"{err} {err.__cause__ or ''}".lower()
    return "malformed" in text or "disk image" in text or "not a database" in text


def _short_of_claims(src: BagSource, raws: dict, wanted: set | None) -> list:
    """A :class:`~.truncation.FileCut` (of the last file) when the topics read hold fewer
    messages than ``metadata.yaml`` counts for them."""
    from stewart_emulator.io.source import metadata_claims
    from stewart_emulator.io.truncation import FileCut

    claims = metadata_claims(src)
    short = {t: n - len(raws[t].log_ns) for t, n in claims.topics.items()
             if t in raws and (wanted is None or t in wanted) and n > len(raws[t].log_ns)}
    if not short:
        return []
    n, first, last = _span({t: raws[t] for t in short})
    ends = [c.end_ns for c in claims.files.values() if c.count]
    missing_s = max(0.0, (max(ends) - last) * 1e-9) if ends and last else None
    return [FileCut(src.files[-1], src.storage, "holds fewer messages than metadata.yaml "
                    f"counts ({', '.join(sorted(short))})", n, first, last,
                    sum(short.values()), missing_s, known_from="metadata.yaml")]


def _read_sqlite_pages(src: BagSource, wanted: set | None, malformed: bool
                       ) -> tuple[dict[str, RawTopic], list, list]:
    """Every file of a sqlite3 bag page by page (:func:`~.sqlite_scan.scan_sqlite`)."""
    from stewart_emulator.io.sqlite_scan import scan_sqlite
    from stewart_emulator.io.source import metadata_claims
    from stewart_emulator.io.truncation import sqlite_cut

    claims = metadata_claims(src)
    out: dict[str, RawTopic] = {}
    cuts, spans = [], []
    for f in src.files:
        scan = scan_sqlite(f, wanted)
        st = scan.stats
        spans.append((st.messages, st.first_ns, st.last_ns))
        cut = sqlite_cut(scan, claims.files.get(f.name), malformed)
        if cut is not None:
            cuts.append(cut)
        for tid, (name, msgtype, _fmt, _qos) in scan.topics.items():
            if wanted is not None and name not in wanted:
                continue
            rt = out.setdefault(name, RawTopic(msgtype))
            data = scan.data.get(tid, [])
            if src.compression_mode == "message":
                from stewart_emulator.io.bag import _unzstd
                data = _unzstd(f, data)
            rt.extend(RawTopic(msgtype, scan.log_ns.get(tid, []), data))
    if not any(s[0] for s in spans):
        raise BagFormatError(f"nothing readable in {src.path}: no whole message in "
                             f"{', '.join(f.name for f in src.files)}")
    for rt in out.values():  # log-time order, as rosbags hands them out
        order = sorted(range(len(rt.log_ns)), key=rt.log_ns.__getitem__)
        rt.log_ns[:] = [rt.log_ns[i] for i in order]
        rt.data[:] = [rt.data[i] for i in order]
    return out, cuts, spans


def topic_types(src: BagSource) -> dict[str, str]:
    """``{topic: pkg/msg/Type}`` without reading messages (a sqlite3 file SQLite refuses:
    from its pages)."""
    try:
        with open_reader(src) as r:
            return {c.topic: c.msgtype for c in r.connections}
    except BagFormatError as err:
        if src.storage != "sqlite3" or not _malformed(err):
            raise
    from stewart_emulator.io.sqlite_scan import scan_sqlite

    out: dict[str, str] = {}
    for f in src.files:
        for name, msgtype, _fmt, _qos in scan_sqlite(f, set()).topics.values():
            out.setdefault(name, msgtype)
    return out


__all__ = ["read_raw", "read_raw_checked", "topic_types", "open_reader", "default_store_name",
           "is_foreign_error"]
