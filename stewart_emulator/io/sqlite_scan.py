"""A page-by-page reader of rosbag2 sqlite3 files that survives truncation.

SQLite refuses a database file cut short ("database disk image is malformed": a page the
b-tree points to lies past the end of the file), and so does rosbags.  The rows are still
there: a rosbag2 ``messages`` table grows by appending leaf pages, so a file cut at a third
holds the first third of the messages in whole pages.  This module reads the file format
itself (https://www.sqlite.org/fileformat2.html): the header, ``sqlite_master`` on page 1,
the small ``topics`` and ``message_definitions`` tables through their b-trees, and every
table-leaf page whose cells have the shape of a ``messages`` row
``(id, topic_id INTEGER, timestamp INTEGER, data BLOB)`` -- whatever interior page was lost.
A cell is kept only when its whole record is in the file (its overflow pages too); a page cut
by the end of the file is not read (its cells sit at the page's end, past the cut).

What SQLite itself lets one know, and :class:`SqliteStats` records:

* the header's page count (valid when its "version-valid-for" number equals the change
  counter) against the pages in the file: fewer -- the file was cut (a copy that stopped, a
  full disk) and the missing bytes are known; more -- pages written after the last commit
  (a writer killed inside a transaction);
* a file whose length is not a whole number of pages: cut mid-page;
* a rollback journal or WAL file beside it: a transaction was open when the writer stopped.

A writer killed between two commits leaves a consistent, smaller database: nothing in the
file says that more was meant to follow (``metadata.yaml``'s counts may).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.source import one_line

SQLITE_MAGIC = b"SQLite format 3\x00"
_LEAF_TABLE, _INTERIOR_TABLE = 0x0D, 0x05
_INT_TYPES = (1, 2, 3, 4, 5, 6, 8, 9)


@dataclass
class SqliteStats:
    """What the file's own structure says about its completeness.

    Attributes
    ----------
    page_size : bytes per page.
    header_pages : pages the header says the database has (0 when that count is not valid).
    file_pages : whole pages in the file.
    partial_bytes : bytes of a last, incomplete page.
    journal : name of a rollback journal or WAL file beside the database ("" when none).
    lost_cells : message cells whose record or overflow pages lie past the end of the file.
    messages, first_ns, last_ns : whole message rows read (every topic) and their first and
        last timestamp (ns).
    """

    page_size: int = 4096
    header_pages: int = 0
    file_pages: int = 0
    partial_bytes: int = 0
    journal: str = ""
    lost_cells: int = 0
    messages: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def missing_bytes(self) -> int | None:
        """Bytes the header promises beyond the end of the file (None when it cannot say)."""
        if not self.header_pages:
            return None
        return max(0, self.header_pages * self.page_size
                   - (self.file_pages * self.page_size + self.partial_bytes))

    @property
    def cut(self) -> bool:
        """The file ends before the database does, or inside a page."""
        return bool(self.partial_bytes) or bool(self.missing_bytes)


@dataclass
class SqliteScan:
    """Everything read from one rosbag2 ``.db3`` file.

    Attributes
    ----------
    topics : topic id -> ``(name, msgtype, serialization_format, offered_qos_profiles)``.
    msgdefs : msgtype -> ``(encoding, definition)`` (schema 4 files; empty otherwise).
    log_ns, data : per topic id, timestamps (ns) and payloads in ``id`` (write) order.
    stats : :class:`SqliteStats`.
    """

    path: Path
    topics: dict = field(default_factory=dict)
    msgdefs: dict = field(default_factory=dict)
    log_ns: dict = field(default_factory=dict)
    data: dict = field(default_factory=dict)
    stats: SqliteStats = field(default_factory=SqliteStats)

    @property
    def message_count(self) -> int:
        return sum(len(v) for v in self.log_ns.values())


def _varint(buf, p: int) -> tuple[int, int]:
    v = 0
    for i in range(8):
        b = buf[p + i]
        v = (v << 7) | (b & 0x7F)
        if b < 0x80:
            return v, p + i + 1
    return (v << 8) | buf[p + 8], p + 9


def _serial_size(t: int) -> int:
    if t < 12:
        return (0, 1, 2, 3, 4, 6, 8, 8, 0, 0, 0, 0)[t]
    return (t - 12) // 2 if t % 2 == 0 else (t - 13) // 2


def _value(buf, p: int, t: int):
    n = _serial_size(t)
    if t == 0:
        return None
    if t in (8, 9):
        return t - 8
    if t < 7:
        return int.from_bytes(buf[p:p + n], "big", signed=True)
    if t == 7:
        return struct.unpack_from(">d", buf, p)[0]
    raw = bytes(buf[p:p + n])
    return raw if t % 2 == 0 else raw.decode("utf-8", "replace")


class _File:
    """The database file as pages."""

    def __init__(self, blob: bytes, path: Path) -> None:
        self.blob, self.path = blob, path
        size = struct.unpack_from(">H", blob, 16)[0]
        self.page_size = 65536 if size == 1 else size
        if self.page_size < 512 or self.page_size & (self.page_size - 1):
            raise BagFormatError(f"{path} is not a sqlite3 database (page size {size})")
        self.usable = self.page_size - blob[20]
        self.n_pages = len(blob) // self.page_size

    def page(self, no: int) -> int | None:
        """Byte offset of whole page ``no`` (1-based), None when it is not in the file."""
        return (no - 1) * self.page_size if 1 <= no <= self.n_pages else None

    def payload(self, off: int, cell: int, payload_len: int, p: int) -> bytes | None:
        """A cell's whole payload (local part at ``p``, then its overflow chain); None when
        the chain leaves the file."""
        u = self.usable
        x = u - 35
        if payload_len <= x:
            end = p + payload_len
            return bytes(self.blob[p:end]) if end <= off + self.page_size else None
        m = ((u - 12) * 32 // 255) - 23
        k = m + (payload_len - m) % (u - 4)
        local = k if k <= x else m
        parts = [self.blob[p:p + local]]
        (nxt,) = struct.unpack_from(">I", self.blob, p + local)
        left = payload_len - local
        seen = set()
        while left > 0:
            o = self.page(nxt)
            if o is None or nxt in seen:
                return None
            seen.add(nxt)
            take = min(left, u - 4)
            parts.append(self.blob[o + 4:o + 4 + take])
            left -= take
            (nxt,) = struct.unpack_from(">I", self.blob, o)
        return b"".join(parts)

    def leaf_cells(self, no: int):
        """``(rowid, payload or None)`` of every cell of table-leaf page ``no``."""
        off = self.page(no)
        hdr = off + (100 if no == 1 else 0)
        n = struct.unpack_from(">H", self.blob, hdr + 3)[0]
        for i in range(n):
            cell = off + struct.unpack_from(">H", self.blob, hdr + 8 + 2 * i)[0]
            if not off < cell < off + self.page_size:
                continue
            plen, p = _varint(self.blob, cell)
            rowid, p = _varint(self.blob, p)
            yield rowid, self.payload(off, cell, plen, p)

    def kind(self, no: int) -> int:
        off = self.page(no)
        return self.blob[off + (100 if no == 1 else 0)]

    def walk(self, root: int, seen: set | None = None):
        """``(rowid, payload)`` of a table b-tree from ``root``, pages outside the file
        skipped; ``seen`` collects the pages visited."""
        seen = set() if seen is None else seen
        stack = [root]
        while stack:
            no = stack.pop()
            if no in seen or self.page(no) is None:
                continue
            seen.add(no)
            k = self.kind(no)
            if k == _LEAF_TABLE:
                yield from self.leaf_cells(no)
            elif k == _INTERIOR_TABLE:
                off = self.page(no)
                hdr = off + (100 if no == 1 else 0)
                n = struct.unpack_from(">H", self.blob, hdr + 3)[0]
                kids = [struct.unpack_from(">I", self.blob, hdr + 8)[0]]
                for i in range(n):
                    cell = off + struct.unpack_from(">H", self.blob, hdr + 12 + 2 * i)[0]
                    kids.append(struct.unpack_from(">I", self.blob, cell)[0])
                stack.extend(reversed(kids))


def record(payload: bytes) -> tuple[list[int], list]:
    """Serial types and values of a record."""
    hsize, p = _varint(payload, 0)
    types = []
    while p < hsize:
        t, p = _varint(payload, p)
        types.append(t)
    vals, q = [], hsize
    for t in types:
        vals.append(_value(payload, q, t))
        q += _serial_size(t)
    return types, vals


def _is_message(types: list[int]) -> bool:
    return (len(types) == 4 and types[0] == 0 and types[1] in _INT_TYPES
            and types[2] in _INT_TYPES and types[3] >= 12 and types[3] % 2 == 0)


def _schema(f: _File) -> dict[str, tuple[str, int]]:
    """``sqlite_master``: name -> (type, root page)."""
    out = {}
    for _, payload in f.walk(1):
        if payload is None:
            continue
        try:
            _, vals = record(payload)
            out[str(vals[1])] = (str(vals[0]), int(vals[3] or 0))
        except (IndexError, ValueError, TypeError, struct.error):
            continue
    return out


def _journal(path: Path) -> str:
    for suffix in ("-journal", "-wal"):
        j = path.with_name(path.name + suffix)
        if j.is_file() and j.stat().st_size > 0:
            return j.name
    return ""


def looks_incomplete(path: Path) -> bool:
    """From the header and the size alone: the file ends inside a page, holds another number
    of pages than its (valid) header says, or has a journal beside it (module docstring).
    A file that cannot be read, or is no sqlite3 file, is left to the reader to refuse."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(100)
    except OSError:
        return False
    if len(head) < 100 or not head.startswith(SQLITE_MAGIC):
        return len(head) > 0 and head.startswith(SQLITE_MAGIC[:len(head)])
    raw = struct.unpack_from(">H", head, 16)[0]
    page = 65536 if raw == 1 else raw
    if page < 512 or page & (page - 1):
        return False
    counter, pages, valid_for = (struct.unpack_from(">I", head, o)[0] for o in (24, 28, 92))
    if size % page or (valid_for == counter and pages and pages != size // page):
        return True
    return bool(_journal(path))


def scan_sqlite(path: Path, wanted: set | None = None) -> SqliteScan:
    """Read one rosbag2 sqlite3 file page by page (module docstring).

    Parameters
    ----------
    path : the ``.db3`` file.
    wanted : topic names whose messages to keep (None: all).

    Raises
    ------
    BagFormatError
        Not a sqlite3 file, or no ``topics`` table can be read from it.
    """
    try:
        blob = path.read_bytes()
    except OSError as err:
        raise BagFormatError(f"cannot read {path}: {err.strerror or one_line(err)}") from err
    if not blob.startswith(SQLITE_MAGIC) or len(blob) < 100:
        raise BagFormatError(f"{path} is not a sqlite3 database")
    f = _File(blob, path)
    counter, pages, valid_for = struct.unpack_from(">I", blob, 24)[0], struct.unpack_from(
        ">I", blob, 28)[0], struct.unpack_from(">I", blob, 92)[0]
    stats = SqliteStats(f.page_size, pages if valid_for == counter else 0, f.n_pages,
                        len(blob) % f.page_size, _journal(path))
    scan = SqliteScan(path, stats=stats)
    try:
        _read_tables(f, scan, wanted)
    except (IndexError, struct.error, UnicodeDecodeError) as err:
        raise BagFormatError(f"{path} is corrupt beyond what can be salvaged "
                             f"({one_line(err)})") from err
    return scan


def _read_tables(f: _File, scan: SqliteScan, wanted: set | None) -> None:
    master = _schema(f) if f.n_pages else {}
    if "topics" not in master:
        raise BagFormatError(f"{f.path}: no readable topics table (the file ends at byte "
                             f"{len(f.blob)}, before the database's first pages)")
    other: set = {1}
    for name, (kind, root) in master.items():
        if name != "messages" and root:
            for _ in f.walk(root, other):
                pass
    for rowid, payload in f.walk(master["topics"][1]):
        if payload is None:
            continue
        _, v = record(payload)
        tid = rowid if v[0] is None else int(v[0])  # id INTEGER PRIMARY KEY: the rowid
        scan.topics[tid] = (str(v[1]), str(v[2]), str(v[3]) if len(v) > 3 else "cdr",
                            str(v[4]) if len(v) > 4 else "")
    if "message_definitions" in master:
        for _, payload in f.walk(master["message_definitions"][1]):
            if payload is not None:
                _, v = record(payload)
                scan.msgdefs[str(v[1])] = (str(v[2]), str(v[3]))
    keep = {tid for tid, t in scan.topics.items() if wanted is None or t[0] in wanted}
    rows, stamps = {}, {}
    for no in range(1, f.n_pages + 1):
        if no in other or f.kind(no) != _LEAF_TABLE:
            continue
        for rowid, payload in f.leaf_cells(no):
            if payload is None:
                scan.stats.lost_cells += 1
                continue
            types, vals = record(payload)
            if not _is_message(types):
                continue
            stamps[rowid] = vals[2]
            if vals[1] in keep:
                rows[rowid] = (vals[1], vals[2], vals[3])
    if stamps:
        ts = stamps.values()
        scan.stats.messages, scan.stats.first_ns, scan.stats.last_ns = (len(stamps), min(ts),
                                                                        max(ts))
    for rowid in sorted(rows):
        tid, ts, data = rows[rowid]
        scan.log_ns.setdefault(tid, []).append(int(ts))
        scan.data.setdefault(tid, []).append(data)


__all__ = ["SqliteScan", "SqliteStats", "scan_sqlite", "looks_incomplete", "SQLITE_MAGIC"]
