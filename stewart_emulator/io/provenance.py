"""Where an imported bag came from, kept in the bag itself.

``bag import`` records the source file (absolute path, SHA-256, size, format), the column map
(path, SHA-256, its YAML text), where the start time came from and the tool's version in the
``custom_data`` of the bag's rosbag2 ``metadata.yaml`` (a string-to-string map, in rosbag2's
metadata since Iron; rosbags opens such bags as any other), each key prefixed ``stewart_emulator.
import.``.  ``campaign`` reads them back (:func:`read_provenance`) into its table and report.

The bag's own messages are untouched: the entries live in ``metadata.yaml`` only, written
after :class:`~stewart_emulator.io.bag.BagWriter` closed and before the bag is renamed into
place (so an import is still all or nothing).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import yaml

from stewart_emulator.errors import BagFormatError

#: Prefix of this tool's keys in ``custom_data``.
PREFIX = "stewart_emulator.import."
#: The keys ``bag import`` writes (after :data:`PREFIX`), in order.
KEYS = ("source", "source_sha256", "source_bytes", "format", "map", "map_sha256", "map_yaml",
        "start", "start_from", "tool", "ends_early")
_CHUNK = 1 << 20


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def _metadata(bag: Path) -> Path:
    return bag / "metadata.yaml"


def write_provenance(bag_dir: str | Path, fields: dict[str, str]) -> None:
    """Add ``fields`` (short keys of :data:`KEYS`; values as text) to the ``custom_data`` of
    ``bag_dir/metadata.yaml``, atomically.

    Raises
    ------
    BagFormatError
        The bag has no readable ``metadata.yaml``, or a key is not one of :data:`KEYS`.
    """
    meta = _metadata(Path(bag_dir))
    unknown = [k for k in fields if k not in KEYS]
    if unknown:
        raise BagFormatError(f"provenance key {unknown[0]!r} is not one of {', '.join(KEYS)}")
    try:
        doc = yaml.safe_load(meta.read_text())
        info = doc["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        raise BagFormatError(f"{meta}: no rosbag2 metadata to record the import in "
                             f"({type(err).__name__})") from err
    custom = dict(info.get("custom_data") or {})
    custom.update({PREFIX + k: str(v) for k, v in fields.items()})
    info["custom_data"] = custom
    tmp = meta.with_name("metadata.yaml.tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    tmp.replace(meta)


def read_provenance(bag: str | Path) -> dict[str, str]:
    """The import record of a bag: short key -> text; empty for a bag that was not imported
    (or has no ``metadata.yaml``, or an unreadable one: its messages are what counts)."""
    meta = _metadata(Path(bag))
    if not meta.is_file():
        return {}
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        custom = info.get("custom_data") or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}
    if not isinstance(custom, dict):
        return {}
    return {str(k)[len(PREFIX):]: str(v) for k, v in custom.items()
            if str(k).startswith(PREFIX)}


__all__ = ["PREFIX", "KEYS", "file_sha256", "write_provenance", "read_provenance"]
