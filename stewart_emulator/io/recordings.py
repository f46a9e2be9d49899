"""A set of recordings on disk: finding them, their content hash and start time, and a cache
of per-recording results keyed by content (for ``stewart-emulator campaign``).

* :func:`find_recordings` expands the paths a user names -- bags, directories holding bags
  (searched recursively, a bag is not entered), glob patterns -- into bag paths in natural
  order; a name that matches nothing stays, so that its row can say so.
* :func:`content_hash` is the SHA-256 of a bag's bytes (every file of a bag directory, with
  its relative name), so a renamed or copied bag is the same recording and a re-recorded one
  is not.
* :func:`start_ns` is the bag's start time from its ``metadata.yaml`` (the earliest message
  otherwise).
* :func:`provenance` is where an imported bag came from (``bag import``'s record in its
  ``metadata.yaml``, :mod:`.provenance`), as the campaign table's columns.
* :class:`ResultCache` stores one JSON document per key in a directory, written atomically.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
from pathlib import Path

import yaml

from stewart_emulator.errors import BagFormatError

#: Files that are a bag by themselves.
BAG_SUFFIXES = (".mcap", ".db3", ".bag")
_GLOB = re.compile(r"[*?\[]")
_CHUNK = 1 << 20


def _natural(p: str) -> tuple:
    return tuple(int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p))


def is_bag(p: Path) -> bool:
    """A rosbag2 directory (``metadata.yaml``, or storage files at its top) or a bag file."""
    if p.is_file():
        return p.suffix in BAG_SUFFIXES
    if not p.is_dir():
        return False
    if (p / "metadata.yaml").is_file():
        return True
    return any(c.is_file() and c.suffix in BAG_SUFFIXES for c in p.iterdir())


def _bags_below(d: Path) -> list[str]:
    out = []
    for root, dirs, files in os.walk(d):
        r = Path(root)
        if is_bag(r) and r != d:
            out.append(str(r))
            dirs[:] = []
            continue
        dirs.sort()
        out += [str(r / f) for f in files if Path(f).suffix in BAG_SUFFIXES]
    return out


def find_recordings(names: list[str]) -> list[str]:
    """The bags the names stand for, each once, in the order named (natural order within a
    directory or pattern).  A name that is neither a bag, a directory with bags nor a
    pattern with matches is kept as it is (its row will carry the error)."""
    out: list[str] = []
    for name in names:
        if _GLOB.search(name) and not Path(name).exists():
            hits = sorted(glob.glob(name), key=_natural)
            found = [b for h in hits for b in ([h] if is_bag(Path(h)) else
                                                _bags_below(Path(h)) if Path(h).is_dir()
                                                else [])]
            out += found or [name]
            continue
        p = Path(name)
        if p.is_dir() and not is_bag(p):
            out += sorted(_bags_below(p), key=_natural) or [name]
        else:
            out.append(name)
    return list(dict.fromkeys(out))


def _files(p: Path) -> list[Path]:
    if p.is_file():
        return [p]
    return sorted((f for f in p.rglob("*") if f.is_file()), key=lambda f: f.as_posix())


def content_hash(path: str | Path) -> str:
    """SHA-256 (hex) of the bag's bytes: every file, with its name relative to the bag.

    Raises
    ------
    BagFormatError
        The path does not exist.
    """
    p = Path(path)
    if not p.exists():
        raise BagFormatError(f"{p}: no such bag")
    h = hashlib.sha256()
    for f in _files(p):
        rel = f.name if p.is_file() else f.relative_to(p).as_posix()
        h.update(rel.encode() + b"\0")
        with open(f, "rb") as fh:
            while chunk := fh.read(_CHUNK):
                h.update(chunk)
        h.update(b"\0")
    return h.hexdigest()


def start_ns(path: str | Path) -> int | None:
    """The bag's start time (ns since the epoch): ``metadata.yaml``'s ``starting_time``, or
    the earliest message of a bag without one; None when it holds no message.

    Raises
    ------
    BagFormatError
        The bag cannot be read.
    """
    p = Path(path)
    meta = p / "metadata.yaml" if p.is_dir() else None
    if meta is not None and meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            ns = int(info["starting_time"]["nanoseconds_since_epoch"])
            if int(info.get("message_count", 1)) > 0:
                return ns
        except (yaml.YAMLError, KeyError, TypeError, ValueError):
            pass  # unreadable metadata: the messages say
    from stewart_emulator.io.info import bag_info

    return bag_info(p).start_ns


#: The campaign table's provenance columns (:data:`~stewart_emulator.analysis.campaign.
#: PROVENANCE_COLUMNS`) -> the import record's key (:data:`.provenance.KEYS`).
PROVENANCE_KEYS = {"source_file": "source", "source_sha256": "source_sha256",
                   "source_ends_early": "ends_early", "import_map": "map",
                   "import_map_sha256": "map_sha256", "import_start_from": "start_from",
                   "import_tool": "tool"}


def provenance(path: str | Path) -> dict[str, str]:
    """Where an imported bag came from, by the campaign table's column names; empty for a
    bag that was not imported (or cannot be found)."""
    from stewart_emulator.io.provenance import read_provenance

    rec = read_provenance(path)
    return {col: rec.get(key, "") for col, key in PROVENANCE_KEYS.items()} if rec else {}


def cache_key(*parts) -> str:
    """SHA-256 (hex) of the parts as canonical JSON."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


class ResultCache:
    """JSON documents by key in a directory (created on first write); None: no cache."""

    def __init__(self, directory: str | Path | None) -> None:
        self.dir = None if directory is None else Path(directory)

    def get(self, key: str) -> dict | None:
        if self.dir is None:
            return None
        f = self.dir / f"{key}.json"
        try:
            return json.loads(f.read_text())
        except (OSError, ValueError):
            return None

    def put(self, key: str, doc: dict) -> None:
        if self.dir is None:
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / f".{key}.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(doc, sort_keys=True))
        tmp.replace(self.dir / f"{key}.json")


__all__ = ["find_recordings", "is_bag", "content_hash", "start_ns", "provenance", "cache_key",
           "ResultCache", "PROVENANCE_KEYS"]
