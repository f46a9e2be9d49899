"""What a bag holds, as ``ros2 bag info`` tells it: storage, files, times, topics.

:func:`bag_info` reads every storage the analysis reads and counts the messages actually in
the files (not the counts ``metadata.yaml`` claims, which a killed recorder leaves at zero).
Times are log (receive) times.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from stewart_emulator.core.series import stamp_ns_to_s
from stewart_emulator.errors import StewartError
from stewart_emulator.io.raw import RawTopic
from stewart_emulator.io.source import BagSource, open_source


@dataclass(frozen=True)
class TopicSummary:
    """One topic: type, message count, first and last log time (ns since the epoch), and
    the largest spacing of its messages (s): of their header stamps for the stamped types
    the analysis reads (``gap_of`` "stamp"), else of their log times ("log")."""

    name: str
    msgtype: str
    count: int
    first_ns: int
    last_ns: int
    max_gap_s: float | None = None
    gap_of: str = "log"

    @property
    def rate_hz(self) -> float | None:
        """Mean rate, ``(count - 1) / (last - first)``; None with fewer than two messages
        or no time between them."""
        if self.count < 2 or self.last_ns <= self.first_ns:
            return None
        return (self.count - 1) / stamp_ns_to_s(self.last_ns - self.first_ns)


@dataclass(frozen=True)
class BagInfo:
    """A bag's summary.

    Attributes
    ----------
    path : the bag as named.
    storage : ``mcap``, ``sqlite3`` or ``rosbag1``.
    compression : ``none``, ``zstd chunks`` / ``lz4 chunks`` (MCAP), ``message zstd`` or
        ``file zstd`` (rosbag2 modes).
    files : storage file names, in order.
    complete : False for an MCAP file without its footer (a killed recorder; see
        ``bag recover``) and for any file that ends before its recording did, else True.
    topics : per topic, in name order.
    truncation : the :class:`~stewart_emulator.io.truncation.Truncation` of the files that
        end early (None when every file is whole).
    """

    path: Path
    storage: str
    compression: str
    files: tuple[str, ...]
    complete: bool
    topics: tuple[TopicSummary, ...]
    truncation: object = None

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self) -> int | None:
        firsts = [t.first_ns for t in self.topics if t.count]
        return min(firsts) if firsts else None

    @property
    def end_ns(self) -> int | None:
        lasts = [t.last_ns for t in self.topics if t.count]
        return max(lasts) if lasts else None

    @property
    def duration_s(self) -> float:
        if self.start_ns is None:
            return 0.0
        return float(stamp_ns_to_s(self.end_ns - self.start_ns))

    def to_json(self) -> dict:
        """``{"storage", "compression", "complete", "truncated", "files", "start_s",
        "duration_s", "message_count", "topics": {name: {"type", "count", "rate_hz"}}}``
        (``truncated``: null for a whole bag, else what was read and what is missing)."""
        return {
            "bag": str(self.path), "storage": self.storage, "compression": self.compression,
            "complete": self.complete,
            "truncated": None if self.truncation is None else self.truncation.to_json(),
            "files": list(self.files),
            "start_s": None if self.start_ns is None else float(stamp_ns_to_s(self.start_ns)),
            "duration_s": self.duration_s, "message_count": self.message_count,
            "topics": {t.name: {"type": t.msgtype, "count": t.count, "rate_hz": t.rate_hz,
                                "max_gap_s": t.max_gap_s, "gap_of": t.gap_of}
                       for t in self.topics},
        }

    def text(self) -> str:
        """A ``ros2 bag info``-like table."""
        start = "-" if self.start_ns is None else f"{stamp_ns_to_s(self.start_ns):.9f}"
        lines = [f"bag:         {self.path}",
                 f"storage:     {self.storage} ({self.compression})"
                 + ("" if self.complete else ", incomplete: "
                    + ("cut off (see the warning; stewart-emulator bag recover writes a "
                       "whole copy)" if self.truncation is not None else "no footer "
                       "(stewart-emulator bag recover makes it whole)")),
                 f"files:       {', '.join(self.files)}",
                 f"start:       {start} s",
                 f"duration:    {self.duration_s:.3f} s",
                 f"messages:    {self.message_count}",
                 "topics:"]
        width = max([len(t.name) for t in self.topics] + [5])
        lines.append(f"  {'':<{width}}  {'type':<36}  {'count':>9}  {'rate':>11}  "
                     "largest gap")
        for t in self.topics:
            rate = "-" if t.rate_hz is None else f"{t.rate_hz:.2f} Hz"
            gap = "-" if t.max_gap_s is None else f"{1e3 * t.max_gap_s:.1f} ms ({t.gap_of})"
            lines.append(f"  {t.name:<{width}}  {t.msgtype:<36}  {t.count:>9}  {rate:>11}  "
                         f"{gap}")
        return "\n".join(lines)


def _summaries(raws: dict[str, RawTopic], stamps: dict) -> tuple[TopicSummary, ...]:
    import numpy as np

    out = []
    for name in sorted(raws):
        r = raws[name]
        ln = r.log_ns
        times, kind = (stamps[name], "stamp") if name in stamps else (
            np.sort(np.asarray(ln, dtype=np.int64)) * 1e-9, "log")
        gap = float(np.max(np.diff(times))) if len(times) > 1 else None
        out.append(TopicSummary(name, r.msgtype, len(ln), min(ln) if ln else 0,
                                max(ln) if ln else 0, gap, kind))
    return tuple(out)


def _stamps(path, raws: dict[str, RawTopic]) -> dict:
    """Header stamps (s, sorted) of the topics whose type the bag layer decodes."""
    import numpy as np

    from stewart_emulator.io.bag import read_topic
    from stewart_emulator.io.cdr import FIELDS

    out = {}
    for name, r in raws.items():
        if r.msgtype in FIELDS and r.log_ns:
            try:
                out[name] = np.sort(read_topic(path, name).t_s)
            except (StewartError, ValueError):
                continue  # a topic the decoder cannot read keeps its log-time gap
    return out


def _mcap_info(src: BagSource) -> tuple[dict[str, RawTopic], str, bool, object]:
    from stewart_emulator.io.mcap_scan import scan_mcap
    from stewart_emulator.io.source import metadata_claims
    from stewart_emulator.io.truncation import make_truncation, mcap_cut

    raws: dict[str, RawTopic] = {}
    comps: set = set()
    complete = True
    claims = metadata_claims(src)
    cuts, spans = [], []
    for f in src.files:
        scan = scan_mcap(f)
        comps |= scan.chunk_compression
        complete = complete and scan.stats.has_footer
        spans.append((scan.stats.messages, scan.stats.first_ns, scan.stats.last_ns))
        cut = mcap_cut(scan, claims.files.get(f.name))
        if cut is not None:
            cuts.append(cut)
        for cid, ch in scan.channels.items():
            m = scan.msgs.get(cid)
            part = RawTopic(scan.msgtype(cid), m.log_ns if m else [], [])
            raws.setdefault(ch.topic, RawTopic(part.msgtype)).log_ns.extend(part.log_ns)
    named = sorted(c for c in comps if c)
    comp = " + ".join(f"{c} chunks" for c in named) or "none"
    return raws, comp, complete, make_truncation(src.path, cuts, spans)


def bag_info(path: str | Path) -> BagInfo:
    """Summarise a bag of any storage.

    Raises
    ------
    BagFormatError
        The bag cannot be read.
    """
    src = open_source(path)
    if src.fast_path:
        raws, comp, complete, truncation = _mcap_info(src)
    else:
        from stewart_emulator.io.bag import read_checked

        got = read_checked(path)
        raws, truncation = got.raws, got.truncation
        complete = truncation is None
        comp = (f"{src.compression_mode} {src.compression_format}" if src.compression_mode
                else "none")
    complete = complete and truncation is None
    files = tuple(f.name for f in src.files)
    stamps = _stamps(path, raws) if complete else {}
    return BagInfo(src.path, src.storage, comp, files, complete, _summaries(raws, stamps),
                   truncation)




# -- what a stream lost: counts and gaps on its stamps ---------------------------------------
@dataclass(frozen=True)
class StreamQuality:
    """How complete one recorded stream is inside a time window.

    Attributes
    ----------
    count : messages with stamps inside the window.
    expected : messages a stream at ``rate_hz`` has inside the window.
    max_gap_s : largest stamp spacing inside the window, its edges included (s).
    """

    count: int
    expected: int
    max_gap_s: float

    @property
    def fraction(self) -> float:
        """``count / expected`` (1.0 for an empty window)."""
        return self.count / self.expected if self.expected else 1.0

    def to_json(self) -> dict:
        return {"in_window": self.count, "expected": self.expected,
                "fraction": round(self.fraction, 6), "max_gap_s": round(self.max_gap_s, 6)}


def stream_quality(t_s, rate_hz: float, start_s: float, end_s: float) -> StreamQuality:
    """:class:`StreamQuality` of stamps ``t_s`` (s) of a ``rate_hz`` stream in the half-open
    window ``[start_s, end_s)``: a stream on its grid holds ``round((end - start) * rate)``
    messages there, whatever its phase; a missing message shows as a gap of two periods, a
    silent stream as one gap the window's length."""
    import numpy as np

    t = np.sort(np.asarray(t_s, dtype=float))
    inside = t[(t >= start_s) & (t < end_s)]
    expected = max(int(round((end_s - start_s) * rate_hz)), 0)
    edges = np.concatenate([[start_s], inside, [end_s]])
    gap = float(np.max(np.diff(edges))) if edges.size > 1 else 0.0
    return StreamQuality(int(inside.size), expected, gap)


__all__ = ["BagInfo", "StreamQuality", "TopicSummary", "bag_info", "stream_quality"]
