"""A record-by-record MCAP scanner that survives truncation: the fast reader and ``recover``.

The scanner walks every record of an MCAP file in file order (chunks decompressed in place),
keeps schemas, channels and messages, and stops at the first record that does not fit in the
file: a recorder killed mid-write leaves everything before its last complete record readable.
It never needs the summary or the footer.  The complete messages of a last chunk cut by the
end of the file are read too (streaming decompression), and :class:`ScanStats` says how the
file ends (bytes after the last whole record, footer or not, the cut chunk's own time span).

With ``full=True`` it also keeps publish times, sequence numbers and channel metadata, skips
damaged chunks instead of failing, and accounts for what was lost -- what
:mod:`stewart_emulator.io.recover` needs.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.source import MCAP_MAGIC, one_line

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, \
    0x05, 0x06
OP_DATA_END = 0x0F


@dataclass(frozen=True)
class SchemaRec:
    """An MCAP schema record (``data`` holds the message definition)."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRec:
    """An MCAP channel record."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict


@dataclass
class ChannelMsgs:
    """Messages of one channel in file order: log times (ns) and payloads; with a full scan
    also publish times (ns) and sequence numbers."""

    log_ns: list = field(default_factory=list)
    data: list = field(default_factory=list)
    pub_ns: list = field(default_factory=list)
    seq: list = field(default_factory=list)


@dataclass
class ScanStats:
    """What a scan found: chunks read whole, salvaged from a cut, or damaged (a full scan);
    bytes at the end that hold no complete record; whether the file has its footer; every
    whole message record in the file (wanted or not), with its first and last log time."""

    chunks_ok: int = 0
    chunks_partial: int = 0
    chunks_damaged: int = 0
    lost_windows_ns: list = field(default_factory=list)
    tail_bytes: int = 0
    has_footer: bool = False
    profile: str = ""
    library: str = ""
    messages: int = 0
    first_ns: int = 0
    last_ns: int = 0


@dataclass
class Scan:
    """Everything read from one MCAP file."""

    path: Path
    schemas: dict[int, SchemaRec] = field(default_factory=dict)
    channels: dict[int, ChannelRec] = field(default_factory=dict)
    msgs: dict[int, ChannelMsgs] = field(default_factory=dict)
    chunk_compression: set = field(default_factory=set)
    stats: ScanStats = field(default_factory=ScanStats)

    def msgtype(self, channel_id: int) -> str:
        ch = self.channels[channel_id]
        sch = self.schemas.get(ch.schema_id)
        return sch.name if sch is not None else ""


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise BagFormatError(f"unsupported MCAP chunk compression {compression!r}")


def _decompress_prefix(compression: str, data: bytes) -> bytes:
    """As much of a cut compressed stream as decodes (for a truncated last chunk)."""
    try:
        if compression == "":
            return data
        if compression == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.LZ4FrameDecompressor().decompress(data)
    except Exception:  # noqa: BLE001  (a damaged prefix salvages nothing, it is not an error)
        return b""
    return b""


def _string(buf, p: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, p)
    return bytes(buf[p + 4: p + 4 + n]).decode(), p + 4 + n


def _string_map(buf, p: int) -> dict:
    (n,) = struct.unpack_from("<I", buf, p)
    end, p, out = p + 4 + n, p + 4, {}
    while p < end:
        k, p = _string(buf, p)
        v, p = _string(buf, p)
        out[k] = v
    return out


class _Scanner:
    def __init__(self, scan: Scan, wanted: set | None, full: bool) -> None:
        self.scan, self.wanted, self.full = scan, wanted, full
        self.n, self.lo, self.hi, self.track = 0, None, 0, True

    def _span(self, log_ns: int) -> None:
        if log_ns > self.hi:
            self.hi = log_ns
        if self.lo is None or log_ns < self.lo:
            self.lo = log_ns

    def records(self, buf: memoryview, pos: int, end: int, nested: bool) -> int:
        """Walk records in ``buf[pos:end]``; returns where an incomplete record starts."""
        unpack_from = struct.unpack_from
        msgs, full = self.scan.msgs, self.full
        while pos + 9 <= end:
            op, length = unpack_from("<BQ", buf, pos)
            body = pos + 9
            if body + length > end:
                return pos
            if op == OP_MESSAGE:
                cid, seq, log_ns, pub_ns = unpack_from("<HIQQ", buf, body)
                self.n += 1
                if self.track:  # (a whole chunk's span comes from its header)
                    self._span(log_ns)
                m = msgs.get(cid)
                if m is None and full and self.wanted is None and cid not in self.scan.channels:
                    m = msgs[cid] = ChannelMsgs()  # its channel record may come later
                if m is not None:
                    m.log_ns.append(log_ns)
                    m.data.append(bytes(buf[body + 22: body + length]))
                    if full:
                        m.pub_ns.append(pub_ns)
                        m.seq.append(seq)
            elif op == OP_CHUNK and not nested:
                self.chunk(buf, body, body + length, complete=True)
            elif op == OP_SCHEMA:
                self.schema(buf, body)
            elif op == OP_CHANNEL:
                self.channel(buf, body)
            elif op == OP_HEADER and full:
                self.scan.stats.profile, p = _string(buf, body)
                self.scan.stats.library, _ = _string(buf, p)
            elif op == OP_FOOTER:
                self.scan.stats.has_footer = True
            pos = body + length
        return pos

    def schema(self, buf, body: int) -> None:
        (sid,) = struct.unpack_from("<H", buf, body)
        if sid in self.scan.schemas:
            return
        name, p = _string(buf, body + 2)
        enc, p = _string(buf, p)
        (n,) = struct.unpack_from("<I", buf, p)
        self.scan.schemas[sid] = SchemaRec(sid, name, enc, bytes(buf[p + 4: p + 4 + n]))

    def channel(self, buf, body: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, body)
        if cid in self.scan.channels:
            return  # (a repeat, e.g. in the summary)
        topic, p = _string(buf, body + 4)
        enc, p = _string(buf, p)
        meta = _string_map(buf, p) if self.full else {}
        self.scan.channels[cid] = ChannelRec(cid, sid, topic, enc, meta)
        if self.wanted is None or topic in self.wanted:
            self.scan.msgs.setdefault(cid, ChannelMsgs())

    def chunk(self, buf, body: int, end: int, complete: bool) -> None:
        """One chunk record (``complete=False``: cut by the end of the file)."""
        start_ns, end_ns, usize, crc = struct.unpack_from("<QQQI", buf, body)
        comp, p = _string(buf, body + 28)
        self.scan.chunk_compression.add(comp)
        stats = self.scan.stats
        if not complete:
            data = _decompress_prefix(comp, bytes(buf[p + 8: end]))
            stats.chunks_partial += 1
            got = self._chunk_records(data)
            stats.lost_windows_ns.append((got or start_ns, end_ns))
            return
        (rlen,) = struct.unpack_from("<Q", buf, p)
        raw = bytes(buf[p + 8: p + 8 + rlen])
        if not self.full:
            data = _decompress(comp, raw, usize)
            self._whole_chunk(memoryview(data), start_ns, end_ns)
            return
        try:
            data = _decompress(comp, raw, usize)
            if crc and zlib.crc32(data) != crc:
                raise ValueError("chunk CRC mismatch")
        except Exception:  # noqa: BLE001  (a damaged chunk is skipped and accounted for)
            stats.chunks_damaged += 1
            stats.lost_windows_ns.append((start_ns, end_ns))
            return
        stats.chunks_ok += 1
        self._whole_chunk(memoryview(data), start_ns, end_ns)

    def _whole_chunk(self, data: memoryview, start_ns: int, end_ns: int) -> None:
        """The records of a whole chunk, its time span from its header."""
        n, self.track = self.n, False
        try:
            self.records(data, 0, len(data), True)
        finally:
            self.track = True
        if self.n > n:
            self._span(start_ns)
            self._span(end_ns)

    def _chunk_records(self, data: bytes) -> int:
        """Scan a salvaged chunk prefix; returns the last log time kept (0 if none)."""
        before = {cid: len(m.log_ns) for cid, m in self.scan.msgs.items()}
        self.records(memoryview(data), 0, len(data), True)
        last = [m.log_ns[-1] for cid, m in self.scan.msgs.items()
                if len(m.log_ns) > before.get(cid, 0)]
        return max(last) if last else 0

    def tail(self, buf: memoryview, pos: int, end: int) -> None:
        """Account for (and salvage what can be salvaged from) the cut record at ``pos``."""
        self.scan.stats.tail_bytes = end - pos
        if pos + 9 > end:
            return
        op, _ = struct.unpack_from("<BQ", buf, pos)
        if op == OP_CHUNK and end - pos > 9 + 40:
            try:
                comp_len = struct.unpack_from("<I", buf, pos + 9 + 28)[0]
                if pos + 9 + 32 + comp_len + 8 < end:
                    self.chunk(buf, pos + 9, end, complete=False)
            except (struct.error, UnicodeDecodeError):
                pass


def scan_mcap(path: Path, wanted: set | None = None, full: bool = False) -> Scan:
    """Read one MCAP file record by record.

    Parameters
    ----------
    path : the ``.mcap`` file.
    wanted : topics whose messages to keep (None: all).
    full : keep publish times, sequences and channel metadata; skip damaged chunks (counted
        in ``stats``) instead of raising.  Either way the complete messages of a last chunk
        cut by the end of the file are read (streaming decompression).

    Raises
    ------
    BagFormatError
        Not an MCAP file, unreadable, or (``full=False``) a damaged record or chunk.
    """
    try:
        blob = path.read_bytes()
    except OSError as err:
        raise BagFormatError(f"cannot read {path}: {err.strerror or one_line(err)}") from err
    if not blob.startswith(MCAP_MAGIC):
        raise BagFormatError(f"{path} is not an MCAP file (bad magic)")
    scan = Scan(path)
    sc = _Scanner(scan, wanted, full)
    buf = memoryview(blob)
    try:
        stop = sc.records(buf, len(MCAP_MAGIC), len(blob), False)
        sc.tail(buf, stop, len(blob))
    except BagFormatError:
        raise
    except (struct.error, UnicodeDecodeError, ValueError, KeyError) as err:
        raise BagFormatError(f"{path} is corrupt: {one_line(err)}") from err
    except Exception as err:  # zstandard / lz4 errors on a damaged chunk
        if type(err).__module__.split(".")[0] in ("zstandard", "lz4", "_lz4"):
            raise BagFormatError(f"{path} has a damaged chunk ({one_line(err)}): "
                                 "stewart-emulator bag recover keeps the rest") from err
        raise
    if stop == len(blob) - len(MCAP_MAGIC) and bytes(buf[stop:]) == MCAP_MAGIC:
        scan.stats.tail_bytes = 0
    scan.stats.messages, scan.stats.first_ns, scan.stats.last_ns = sc.n, sc.lo or 0, sc.hi
    return scan


def scan_summary(path: Path) -> Scan | None:
    """Schemas and channels from a complete file's summary section (no chunk is read);
    None when the file has no footer, no summary, or a summary without channels.

    Raises
    ------
    BagFormatError
        The file cannot be read.
    """
    footer_len = 9 + 20
    try:
        with open(path, "rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            if size < 2 * len(MCAP_MAGIC) + footer_len:
                return None
            fh.seek(size - len(MCAP_MAGIC) - footer_len)
            tail = fh.read()
            if tail[-len(MCAP_MAGIC):] != MCAP_MAGIC or tail[0] != OP_FOOTER:
                return None
            summary_start, _, _ = struct.unpack_from("<QQI", tail, 9)
            end = size - len(MCAP_MAGIC) - footer_len
            if not 0 < summary_start < end:
                return None
            fh.seek(summary_start)
            buf = memoryview(fh.read(end - summary_start))
    except OSError as err:
        raise BagFormatError(f"cannot read {path}: {err.strerror or one_line(err)}") from err
    scan = Scan(path)
    try:
        _Scanner(scan, set(), False).records(buf, 0, len(buf), True)
    except (struct.error, UnicodeDecodeError, ValueError):
        return None
    scan.stats.has_footer = True
    return scan if scan.channels else None


__all__ = ["scan_summary", "Scan", "ScanStats", "SchemaRec", "ChannelRec", "ChannelMsgs", "scan_mcap"]
