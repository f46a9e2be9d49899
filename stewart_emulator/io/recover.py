"""Recover a truncated or footer-less recording (MCAP or sqlite3) into a complete rosbag2 bag.

A recorder killed by SIGKILL, an OOM kill or a power cut leaves an MCAP file without its
summary and footer (and a ``metadata.yaml`` that still counts zero messages): this package's
reader opens it, but rosbags, ``ros2 bag`` and Foxglove refuse it.  :func:`recover_bag`
scans it record by record (:mod:`.mcap_scan`), keeps every complete chunk and message, the
complete messages of a cut last chunk, every schema and channel, skips damaged chunks, and
writes a new rosbag2 directory: one MCAP file with summary, chunk index and statistics
rebuilt, and a ``metadata.yaml`` with the true counts and times.  The report says what was
kept and what was lost.  A sqlite3 recording (cut short, cut inside a page, a writer killed
inside a transaction) is read page by page (:mod:`.sqlite_scan`) and written the same way,
as MCAP.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import yaml

from stewart_emulator.core.series import stamp_ns_to_s
from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.mcap_scan import Scan, scan_mcap
from stewart_emulator.io.source import BagSource, open_source


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover_bag` kept and lost.

    Attributes
    ----------
    source, output : the input and the bag written.
    counts : messages kept per topic.
    start_ns, end_ns : first and last log time kept (ns since the epoch).
    chunks_ok : chunks kept whole; ``chunks_partial``: cut chunks whose complete messages were
        salvaged; ``chunks_damaged``: chunks that failed to decompress or their CRC (dropped).
    lost_s : seconds of recording lost: inside damaged chunks, and past the last message kept
        (to the end ``metadata.yaml`` claims, or the end of a cut chunk).
    lost_messages : messages known to be lost: ``metadata.yaml``'s count minus those kept when
        it holds one, else an estimate from the recorded rate over ``lost_s`` (messages still
        in the recorder's memory at a crash never reached the file and cannot be counted).
    lost_is_estimate : ``lost_messages`` is an estimate.
    orphaned : complete messages dropped because their channel's definition was lost (it sat
        in a damaged chunk and the file has no summary); included in ``lost_messages``.
    tail_bytes : bytes at the end of the input that held no complete record.
    had_footer : the input was already complete (a sqlite3 input: nothing in its files said
        otherwise).
    notes : what the input's files said about their end (a sqlite3 input's cut pages, open
        transaction), one sentence each.
    """

    source: Path
    output: Path
    counts: dict
    start_ns: int
    end_ns: int
    chunks_ok: int
    chunks_partial: int
    chunks_damaged: int
    lost_s: float
    lost_messages: int
    lost_is_estimate: bool
    orphaned: int
    tail_bytes: int
    had_footer: bool
    notes: tuple = ()

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_s(self) -> float:
        return float(stamp_ns_to_s(self.end_ns - self.start_ns))

    def to_json(self) -> dict:
        return {"source": str(self.source), "output": str(self.output),
                "messages": self.messages, "topics": dict(self.counts),
                "start_s": float(stamp_ns_to_s(self.start_ns)), "duration_s": self.duration_s,
                "chunks": {"kept": self.chunks_ok, "salvaged_from_cut": self.chunks_partial,
                           "damaged": self.chunks_damaged},
                "lost": {"messages": self.lost_messages, "estimate": self.lost_is_estimate,
                         "seconds": self.lost_s, "orphaned": self.orphaned,
                         "tail_bytes": self.tail_bytes},
                "had_footer": self.had_footer, "notes": list(self.notes)}

    def text(self) -> str:
        """Two or three lines: what was kept, what was lost, where the recording ends."""
        chunks = self.chunks_ok + self.chunks_partial + self.chunks_damaged
        lines = [f"recovered {_n(self.messages, 'message')} on "
                 f"{_n(len(self.counts), 'topic')} ({self.duration_s:.3f} s"
                 + (f", {_n(self.chunks_ok + self.chunks_partial, 'chunk')}" if chunks
                    or not self.notes else "")
                 + f") from {self.source} into {self.output}"]
        if self.lost_messages or self.chunks_partial or self.chunks_damaged or self.orphaned:
            about = "about " if self.lost_is_estimate else ""
            why = []
            if self.chunks_damaged:
                why.append(f"{_n(self.chunks_damaged, 'damaged chunk')} skipped")
            if self.chunks_partial:
                why.append(f"{_n(self.chunks_partial, 'chunk')} cut by the end of the file "
                           "(its complete messages kept)")
            if self.orphaned:
                why.append(f"{_n(self.orphaned, 'message')} whose channel definition was in "
                           "a damaged chunk")
            lines.append(f"lost {about}{_n(self.lost_messages, 'message')} "
                         f"({self.lost_s:.3f} s of recording)"
                         + (f": {'; '.join(why)}" if why else ""))
        elif self.notes:
            lines.append("lost: no whole message in the input's files (what its writer still "
                         "held in memory never reached them and cannot be counted)")
        else:
            lines.append("lost: no complete record of the input")
        lines.extend(self.notes)
        if not self.had_footer:
            lines.append(f"the input had no footer and ends at log time "
                         f"{stamp_ns_to_s(self.end_ns):.6f} s ({self.tail_bytes} bytes after "
                         "the last complete record); what the recorder still held in memory "
                         "then never reached the file")
        return "\n".join(lines)


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _metadata_claim(src: BagSource) -> tuple[int, int]:
    """The message count and the end (ns) ``metadata.yaml`` claims; ``(0, 0)`` when absent or
    unreadable (a killed recorder's still says zero)."""
    if not src.has_metadata:
        return 0, 0
    try:
        info = yaml.safe_load((src.path / "metadata.yaml").read_text())[
            "rosbag2_bagfile_information"]
        count = int(info["message_count"])
        end = int(info["starting_time"]["nanoseconds_since_epoch"]) + int(
            info["duration"]["nanoseconds"])
        return count, end if count else 0
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return 0, 0


def _check_paths(src: BagSource, out: Path) -> None:
    if out.exists() or out.is_symlink():
        raise BagFormatError(f"{out} exists: bag recover writes a new bag and overwrites "
                             "nothing")
    ins = [src.path.resolve(), *(f.resolve() for f in src.files)]
    o = out.resolve()
    if any(o == p or p in o.parents for p in ins):
        raise BagFormatError(f"{out} is inside the input {src.path}: choose another OUT")


def _write(scans: list[Scan], out: Path, fname: str, compression_mode: str,
           compression_format: str) -> tuple[dict, int, int]:
    """Write the kept records of ``scans`` as a rosbag2 MCAP bag in the directory ``out`` (file
    ``fname``); returns counts per topic and the first and last log time."""
    from mcap.writer import CompressionType, Writer

    from stewart_emulator.io.bag import TopicRecord, qos_yaml, write_metadata

    schema_ids: dict[tuple, int] = {}
    channel_ids: dict[tuple, int] = {}
    topics: dict[str, TopicRecord] = {}
    counts: dict[str, int] = {}
    items = []
    with open(out / fname, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        profile = next((s.stats.profile for s in scans if s.stats.profile), "ros2")
        w.start(profile=profile, library="stewart_emulator bag recover")
        for scan in scans:
            for cid, ch in sorted(scan.channels.items()):
                sch = scan.schemas.get(ch.schema_id)
                skey = (sch.name, sch.encoding, sch.data) if sch else None
                if skey is not None and skey not in schema_ids:
                    schema_ids[skey] = w.register_schema(*skey)
                key = (ch.topic, ch.message_encoding, skey)
                if key not in channel_ids:
                    channel_ids[key] = w.register_channel(
                        ch.topic, ch.message_encoding, schema_ids.get(skey, 0), ch.metadata)
                    topics.setdefault(ch.topic, TopicRecord(
                        ch.topic, sch.name if sch else "", 0,
                        ch.metadata.get("offered_qos_profiles", qos_yaml()),
                        ch.metadata.get("topic_type_hash", "")))
                m = scan.msgs.get(cid)
                if m is None:
                    continue
                new = channel_ids[key]
                items.extend(zip(m.log_ns, m.pub_ns, m.seq, [new] * len(m.log_ns),
                                 [ch.topic] * len(m.log_ns), m.data))
        items.sort(key=lambda x: x[0])
        for log_ns, pub_ns, seq, new, topic, data in items:
            w.add_message(new, log_ns, data, pub_ns, seq)
            counts[topic] = counts.get(topic, 0) + 1
        w.finish()
    if not items:
        return counts, 0, 0
    t0, t1 = items[0][0], items[-1][0]
    write_metadata(out, [(fname, t0, t1, len(items))],
                   [TopicRecord(t.name, t.msgtype, counts.get(t.name, 0), t.qos, t.type_hash)
                    for t in topics.values()],
                   compression_mode=compression_mode, compression_format=compression_format)
    return counts, t0, t1


def recover_bag(src_path: str | Path, out_path: str | Path) -> RecoveryReport:
    """Rewrite the MCAP recording at ``src_path`` as a complete rosbag2 bag at ``out_path``.

    Parameters
    ----------
    src_path : a rosbag2 directory with MCAP storage (every file, in order) or a bare
        ``.mcap`` file; truncated, footer-less or with damaged chunks.
    out_path : the bag directory to create (must not exist, nor lie inside the input).

    Raises
    ------
    BagFormatError
        The input is not an MCAP recording, holds no complete message, or ``out_path`` exists
        or lies inside the input.
    """
    src = open_source(src_path)
    out = Path(out_path)
    _check_paths(src, out)
    if src.storage not in ("mcap", "sqlite3") or src.compression_mode == "file":
        raise BagFormatError(f"{src.path} is a {src.storage} bag"
                             f"{' with file compression' if src.compression_mode else ''}: "
                             "bag recover repairs MCAP and sqlite3 recordings (rosbags reads "
                             "this one as it is, if it is readable)")
    notes: tuple = ()
    if src.storage == "sqlite3":
        scans, notes = _sqlite_scans(src)
    else:
        scans = [scan_mcap(f, full=True) for f in src.files]
    if not any(m.log_ns for s in scans for cid, m in s.msgs.items() if cid in s.channels):
        raise BagFormatError(f"nothing recoverable in {src.path}: no complete message on a "
                             f"known channel ({', '.join(f.name for f in src.files)})")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".recovering", dir=out.parent))
    tmp.chmod(0o755)
    try:
        counts, t0, t1 = _write(scans, tmp, f"{out.name}_0.mcap", src.compression_mode,
                                src.compression_format)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _report(src, out, scans, counts, t0, t1, notes)


def _sqlite_scans(src: BagSource) -> tuple[list[Scan], tuple]:
    """Each sqlite3 file read page by page (:mod:`.sqlite_scan`) as the records an MCAP scan
    would have found: one schema per type (the file's own definition, else Jazzy's), one
    channel per topic (its QoS profiles kept), the messages in write order; and one note per
    file whose own structure says it is incomplete."""
    from stewart_emulator.io.bag import schema_text
    from stewart_emulator.io.mcap_scan import ChannelMsgs, ChannelRec, SchemaRec
    from stewart_emulator.io.sqlite_scan import scan_sqlite
    from stewart_emulator.io.truncation import sqlite_cut

    scans, notes = [], []
    for f in src.files:
        sq = scan_sqlite(f)
        scan = Scan(f)
        scan.stats.has_footer = True
        types = sorted({t[1] for t in sq.topics.values()})
        for sid, msgtype in enumerate(types, start=1):
            enc, text = sq.msgdefs.get(msgtype, ("ros2msg", ""))
            if not text:
                try:
                    enc, text = "ros2msg", schema_text(msgtype)
                except Exception:  # noqa: BLE001  (an unknown type keeps an empty schema)
                    enc, text = "ros2msg", ""
            scan.schemas[sid] = SchemaRec(sid, msgtype, enc, text.encode())
        for tid, (name, msgtype, fmt, qos) in sorted(sq.topics.items()):
            meta = {"offered_qos_profiles": qos} if qos else {}
            scan.channels[tid] = ChannelRec(tid, types.index(msgtype) + 1, name, fmt, meta)
            logs, data = sq.log_ns.get(tid, []), sq.data.get(tid, [])
            scan.msgs[tid] = ChannelMsgs(list(logs), list(data), list(logs),
                                         list(range(len(logs))))
        cut = sqlite_cut(sq)
        if cut is not None:
            notes.append(f"{f.name} {cut.why}: its whole messages were kept")
        scans.append(scan)
    return scans, tuple(notes)


def _report(src: BagSource, out: Path, scans: list[Scan], counts: dict, t0: int,
            t1: int, notes: tuple = ()) -> RecoveryReport:
    stats = [s.stats for s in scans]
    windows = [w for st in stats for w in st.lost_windows_ns]
    claimed, claimed_end = _metadata_claim(src)
    # inside the kept span: cut or damaged chunks; past it: up to the claimed or chunk end
    inner = sum(b - a for a, b in windows if b <= t1)
    tail = max([claimed_end, *(b for _, b in windows)]) - t1
    lost_s = float(stamp_ns_to_s(max(0, inner) + max(0, tail)))
    kept = sum(counts.values())
    orphaned = sum(len(m.log_ns) for s in scans for cid, m in s.msgs.items()
                   if cid not in s.channels)
    if claimed >= kept and claimed > 0:
        lost, estimate = claimed - kept, False
    else:
        span = stamp_ns_to_s(t1 - t0)
        rate = (kept - 1) / span if span > 0 else 0.0
        lost, estimate = int(round(rate * lost_s)) + orphaned, True
    return RecoveryReport(
        src.path, out, counts, t0, t1, sum(st.chunks_ok for st in stats),
        sum(st.chunks_partial for st in stats), sum(st.chunks_damaged for st in stats),
        lost_s, lost, estimate, orphaned, sum(st.tail_bytes for st in stats),
        all(st.has_footer for st in stats), notes)


__all__ = ["RecoveryReport", "recover_bag"]
