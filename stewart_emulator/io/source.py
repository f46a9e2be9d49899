"""Where a bag's messages live: storage, files in order, compression.

:func:`open_source` turns what a user passes (a rosbag2 directory, a bare ``.mcap`` / ``.db3``
file, a ROS 1 ``.bag`` file, or a directory of them) into a :class:`BagSource`, raising
:class:`~stewart_emulator.errors.BagFormatError` for a missing path, an unknown storage, a
file listed in ``metadata.yaml`` that is not there, or a path that holds no bag.  Nothing is
read beyond ``metadata.yaml`` and the first bytes of a bare file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from stewart_emulator.errors import BagFormatError

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"

#: Storage identifiers (as in ``metadata.yaml``) this package reads, and ``rosbag1``.
STORAGES = ("mcap", "sqlite3", "rosbag1")
_SUFFIX_STORAGE = {".mcap": "mcap", ".db3": "sqlite3", ".bag": "rosbag1"}
_MAGIC_STORAGE = ((MCAP_MAGIC, "mcap"), (SQLITE_MAGIC, "sqlite3"), (ROS1_MAGIC, "rosbag1"))


@dataclass(frozen=True)
class BagSource:
    """A bag resolved to its files.

    Attributes
    ----------
    path : what the user named (directory or file).
    storage : ``mcap``, ``sqlite3`` or ``rosbag1``.
    files : the storage files in recording order (split bags: every file, in the order
        ``metadata.yaml`` lists them).
    compression_mode : rosbag2 compression mode, ``""`` (none; MCAP chunk compression is
        storage-internal and not a mode), ``"message"`` or ``"file"``.
    compression_format : ``""`` or ``"zstd"``.
    has_metadata : the bag is a rosbag2 directory with ``metadata.yaml``.
    ros_distro : the distribution ``metadata.yaml`` names (``""`` when it does not; Humble's
        bags do not).
    metadata_version : rosbag2 metadata version (0 without metadata).
    """

    path: Path
    storage: str
    files: tuple[Path, ...]
    compression_mode: str = ""
    compression_format: str = ""
    has_metadata: bool = False
    ros_distro: str = ""
    metadata_version: int = 0

    @property
    def fast_path(self) -> bool:
        """Plain MCAP files (chunk compression allowed): the vectorised reader's case."""
        return self.storage == "mcap" and self.compression_mode == ""


def one_line(err: BaseException, limit: int = 160) -> str:
    """A foreign exception as one short line (YAML and sqlite errors span several)."""
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _natural_key(p: Path) -> tuple:
    return tuple(int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p.name))


_STORAGE_NAMES = {"mcap": "an MCAP file", "sqlite3": "a sqlite3 database",
                  "rosbag1": "a ROS 1 bag"}


def _sniff(path: Path) -> str:
    """Storage of a bare file by its magic bytes (which must agree with a known suffix)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as err:
        raise BagFormatError(f"cannot read {path}: {err.strerror or one_line(err)}") from err
    found = next((storage for magic, storage in _MAGIC_STORAGE if head.startswith(magic)), None)
    claimed = _SUFFIX_STORAGE.get(path.suffix)
    if found is None and claimed is not None:
        raise BagFormatError(f"{path} is not {_STORAGE_NAMES[claimed]} "
                             f"({'empty file' if not head else 'bad magic'})")
    if found is None and head.startswith(ZSTD_MAGIC):
        raise BagFormatError(f"{path} is a zstd-compressed storage file: open its bag "
                             "directory (the one with metadata.yaml)")
    if found is None or (claimed is not None and found != claimed):
        raise BagFormatError(f"{path} is not a bag (neither MCAP, sqlite3 nor ROS 1 .bag)")
    return found


def _from_metadata(path: Path) -> BagSource:
    meta_path = path / "metadata.yaml"
    try:
        doc = yaml.safe_load(meta_path.read_text())
        info = doc["rosbag2_bagfile_information"]
        storage = str(info.get("storage_identifier", ""))
        names = [Path(str(x)).name for x in info.get("relative_file_paths") or []]
        mode = str(info.get("compression_mode") or "").lower()
        fmt = str(info.get("compression_format") or "").lower()
        version = int(info.get("version", 0))
        distro = str(info.get("ros_distro") or "")
    except (OSError, UnicodeDecodeError) as err:
        raise BagFormatError(f"cannot read {meta_path}: {one_line(err)}") from err
    except (yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as err:
        raise BagFormatError(f"{meta_path} is not rosbag2 metadata ({one_line(err)})") from err
    if storage not in ("mcap", "sqlite3"):
        raise BagFormatError(f"bag {path} uses storage {storage!r}, which is not supported "
                             "(supported: mcap, sqlite3)")
    if mode == "none":
        mode = ""
    if mode not in ("", "message", "file"):
        raise BagFormatError(f"bag {path}: unknown compression mode {mode!r}")
    if mode and fmt != "zstd":
        raise BagFormatError(f"bag {path}: compression format {fmt!r} is not supported "
                             "(supported: zstd)")
    files = tuple(path / n for n in names)
    if not files:
        files = _storage_files(path, storage)
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise BagFormatError(f"bag {path} lists {', '.join(missing)}, which "
                             f"{'is' if len(missing) == 1 else 'are'} missing")
    return BagSource(path, storage, files, mode, fmt if mode else "", True, distro, version)


@dataclass(frozen=True)
class FileClaim:
    """What ``metadata.yaml`` says one storage file holds: messages, first and last log
    time (ns since the epoch).  A killed recorder's metadata counts zero."""

    count: int
    start_ns: int
    end_ns: int


@dataclass(frozen=True)
class MetadataClaims:
    """``metadata.yaml``'s counts: per file name, and per topic for the whole bag."""

    files: dict
    topics: dict


def metadata_claims(src: BagSource) -> MetadataClaims:
    """The counts ``metadata.yaml`` claims (empty when the bag has none or they cannot be
    read: they only ever tell how much is missing, never what is read)."""
    if not src.has_metadata:
        return MetadataClaims({}, {})
    try:
        info = yaml.safe_load((src.path / "metadata.yaml").read_text())[
            "rosbag2_bagfile_information"]
        files = {}
        for f in info.get("files") or []:
            start = int(f["starting_time"]["nanoseconds_since_epoch"])
            files[Path(str(f["path"])).name] = FileClaim(
                int(f["message_count"]), start, start + int(f["duration"]["nanoseconds"]))
        topics = {str(t["topic_metadata"]["name"]): int(t["message_count"])
                  for t in info.get("topics_with_message_count") or []}
        if not files and len(src.files) == 1:  # (older metadata: no per-file entries)
            start = int(info["starting_time"]["nanoseconds_since_epoch"])
            files[src.files[0].name] = FileClaim(int(info["message_count"]), start,
                                                 start + int(info["duration"]["nanoseconds"]))
        return MetadataClaims(files, topics)
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError):
        return MetadataClaims({}, {})


def _storage_files(path: Path, storage: str) -> tuple[Path, ...]:
    suffix = {v: k for k, v in _SUFFIX_STORAGE.items()}[storage]
    return tuple(sorted(path.glob(f"*{suffix}"), key=_natural_key))


def open_source(path: str | Path) -> BagSource:
    """Resolve ``path`` to a :class:`BagSource`.

    Raises
    ------
    BagFormatError
        The path does not exist, holds no bag, names an unknown storage or compression,
        or its ``metadata.yaml`` lists files that are missing.
    """
    p = Path(path)
    if not p.exists():
        raise BagFormatError(f"no bag at {p}")
    if p.is_file():
        if p.name == "metadata.yaml":
            return open_source(p.parent)
        return BagSource(p, _sniff(p), (p,))
    if (p / "metadata.yaml").is_file():
        return _from_metadata(p)
    for storage in STORAGES:
        files = _storage_files(p, storage)
        if files:
            return BagSource(p, storage, files)
    raise BagFormatError(f"bag directory {p} holds no bag (no metadata.yaml, .mcap, .db3 or "
                         ".bag file)")


__all__ = ["BagSource", "open_source", "one_line", "STORAGES", "MCAP_MAGIC", "FileClaim",
           "MetadataClaims", "metadata_claims"]
