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


def topic_types(src: BagSource) -> dict[str, str]:
    """``{topic: pkg/msg/Type}`` without reading messages."""
    with open_reader(src) as r:
        return {c.topic: c.msgtype for c in r.connections}


__all__ = ["read_raw", "topic_types", "open_reader", "default_store_name", "is_foreign_error"]
