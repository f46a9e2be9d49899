"""A bag whose files end before their recording did: what was read, what is missing.

Every reader path (:mod:`.mcap_scan` for MCAP, :mod:`.sqlite_scan` and rosbags for sqlite3,
file by file for split bags) reads such a file to its last whole message and reports a
:class:`FileCut` for it; :class:`Truncation` is the bag's account: which files, how many
messages and seconds were read, how much is missing where that can be known, and that
``stewart-emulator bag recover`` writes a whole copy.  The commands print
:meth:`Truncation.text` as one line on stderr, put :meth:`Truncation.to_json` under
``"truncated"`` in their JSON and their report, and with ``--strict`` refuse the bag
(:class:`TruncatedBagError`, exit 2).

How much is missing is known only from outside the cut file:

* ``metadata.yaml``'s message count and end time for that file (a copy of a whole bag that
  stopped; a split bag's earlier files) -- exact;
* the header of an MCAP chunk cut by the end of the file (its last message's log time):
  at least that many seconds;
* a sqlite3 header's page count: how many bytes are missing, not how many messages.

A killed recorder's ``metadata.yaml`` still counts zero messages; what it held in memory at
the kill never reached the file: neither can be counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from stewart_emulator.core.series import stamp_ns_to_s
from stewart_emulator.errors import BagFormatError


class TruncatedBagError(BagFormatError):
    """A bag's file ends before its recording did and ``--strict`` refuses it."""


@dataclass(frozen=True)
class FileCut:
    """One storage file that ends before its recording did.

    Attributes
    ----------
    file : the file.
    storage : ``mcap`` or ``sqlite3``.
    why : how it ends, in words ("ends 812 bytes into a record").
    messages : whole messages read from it.
    first_ns, last_ns : first and last log time read (ns since the epoch; 0 when none).
    missing_messages : messages known to be missing (None when that cannot be known).
    missing_s : seconds of recording known to be missing (None when unknown).
    missing_s_at_least : ``missing_s`` is a lower bound (a cut chunk's own end).
    missing_bytes : bytes the file's own header promises past its end (sqlite3), or None.
    known_from : where the missing figures come from (``metadata.yaml``, ``chunk header``,
        ``sqlite3 header``; ``""`` when nothing is known).
    """

    file: Path
    storage: str
    why: str
    messages: int
    first_ns: int
    last_ns: int
    missing_messages: int | None = None
    missing_s: float | None = None
    missing_s_at_least: bool = False
    missing_bytes: int | None = None
    known_from: str = ""

    @property
    def read_s(self) -> float:
        return float(stamp_ns_to_s(self.last_ns - self.first_ns)) if self.messages else 0.0

    def missing_text(self) -> str:
        """How much is missing and how that is known, or that it cannot be known."""
        counted = []
        if self.missing_messages is not None:
            counted.append(f"{self.missing_messages} messages")
        if self.missing_s is not None:
            counted.append(f"{'at least ' if self.missing_s_at_least else ''}"
                           f"{self.missing_s:.3f} s")
        if counted:
            return f"{' and '.join(counted)} missing ({self.known_from})"
        if self.missing_bytes:  # (said in ``why``)
            return "how many messages those bytes held cannot be known"
        return "how much is missing cannot be known from the file"

    def to_json(self) -> dict:
        return {"file": str(self.file), "storage": self.storage, "why": self.why,
                "read": {"messages": self.messages, "seconds": round(self.read_s, 9),
                         "first_s": float(stamp_ns_to_s(self.first_ns)) if self.messages
                         else None,
                         "last_s": float(stamp_ns_to_s(self.last_ns)) if self.messages
                         else None},
                "missing": {"messages": self.missing_messages, "seconds": self.missing_s,
                            "seconds_at_least": self.missing_s_at_least,
                            "bytes": self.missing_bytes, "known_from": self.known_from or None}}


@dataclass(frozen=True)
class Truncation:
    """A bag of which at least one file ends before its recording did.

    Attributes
    ----------
    bag : the bag as named.
    cuts : the files that end early, in recording order.
    messages : whole messages read from the whole bag (every file, every topic read).
    first_ns, last_ns : first and last log time read from the bag.
    """

    bag: Path
    cuts: tuple[FileCut, ...]
    messages: int
    first_ns: int
    last_ns: int

    @property
    def read_s(self) -> float:
        return float(stamp_ns_to_s(self.last_ns - self.first_ns)) if self.messages else 0.0

    @property
    def recover_command(self) -> str:
        return f"stewart-emulator bag recover {self.bag} {_recovered_name(self.bag)}"

    def text(self) -> str:
        """One line: which file ends how, what was read, what is missing, what to do."""
        files = "; ".join(f"{c.file.name} {c.why}, {c.missing_text()}" for c in self.cuts)
        return (f"bag {self.bag} is cut off: {files}; read to the last whole message: "
                f"{self.messages} messages, {self.read_s:.3f} s; `{self.recover_command}` "
                "writes a whole copy (--strict refuses a cut bag)")

    def to_json(self) -> dict:
        """``{"bag", "files": [FileCut.to_json()...], "read": {"messages", "seconds"},
        "missing": {"messages", "seconds"}, "recover", "text"}``; the bag's missing figures
        are the files' sums, null when any file's is unknown."""
        def total(key):
            vals = [getattr(c, key) for c in self.cuts]
            return None if any(v is None for v in vals) else sum(vals)

        return {"bag": str(self.bag), "files": [c.to_json() for c in self.cuts],
                "read": {"messages": self.messages, "seconds": round(self.read_s, 9)},
                "missing": {"messages": total("missing_messages"),
                            "seconds": total("missing_s")},
                "recover": self.recover_command, "text": self.text()}


def _recovered_name(bag: Path) -> str:
    name = bag.name[:-5] if bag.suffix == ".mcap" else bag.name
    return str(bag.with_name(f"{name or 'bag'}_recovered"))


def make_truncation(bag: str | Path, cuts: list[FileCut], spans: list[tuple[int, int, int]]
                    ) -> Truncation | None:
    """The bag's :class:`Truncation` from its files' cuts and, per file,
    ``(messages, first_ns, last_ns)`` read (every topic); None when no file is cut."""
    if not cuts:
        return None
    held = [s for s in spans if s[0]]
    return Truncation(Path(bag), tuple(cuts), sum(s[0] for s in held),
                      min((s[1] for s in held), default=0), max((s[2] for s in held),
                                                                default=0))


def _missing(claim, messages: int, last_ns: int) -> tuple:
    """``(missing messages, missing s)`` from ``metadata.yaml``'s claim for a file, or
    ``(None, None)`` when it claims nothing more than was read."""
    if claim is None or claim.count <= messages:
        return None, None
    return claim.count - messages, max(0.0, float(stamp_ns_to_s(claim.end_ns - last_ns)))


def mcap_cut(scan, claim=None) -> FileCut | None:
    """The :class:`FileCut` of a scanned MCAP file (:class:`~.mcap_scan.Scan`), None when the
    file is whole; ``claim``: its :class:`~.source.FileClaim` from ``metadata.yaml``."""
    st = scan.stats
    if st.has_footer and not st.tail_bytes:
        return None
    if st.tail_bytes:
        why = f"ends {st.tail_bytes} bytes into a record"
        if st.chunks_partial:
            why += " (the whole messages of its cut chunk read)"
    else:
        why = "ends without its summary and footer (its writer never closed it)"
    msgs, secs = _missing(claim, st.messages, st.last_ns)
    if msgs is not None:
        return FileCut(scan.path, "mcap", why, st.messages, st.first_ns, st.last_ns, msgs,
                       secs, known_from="metadata.yaml")
    ends = [b for _, b in st.lost_windows_ns if b > st.last_ns]
    if ends:
        return FileCut(scan.path, "mcap", why, st.messages, st.first_ns, st.last_ns, None,
                       float(stamp_ns_to_s(max(ends) - st.last_ns)), True,
                       known_from="chunk header")
    return FileCut(scan.path, "mcap", why, st.messages, st.first_ns, st.last_ns)


def sqlite_cut(scan, claim=None, malformed: bool = False) -> FileCut | None:
    """The :class:`FileCut` of a scanned sqlite3 file (:class:`~.sqlite_scan.SqliteScan`),
    None when nothing in it or in ``claim`` says it is incomplete; ``malformed``: SQLite
    itself refused the file."""
    st = scan.stats
    n, first, last = st.messages, st.first_ns, st.last_ns
    why = []
    if st.partial_bytes:
        why.append(f"ends {st.partial_bytes} bytes into a page of {st.page_size}")
    if st.missing_bytes:
        why.append(f"is {st.missing_bytes} bytes shorter than its header says")
    if st.header_pages and st.file_pages > st.header_pages:
        why.append(f"holds {st.file_pages - st.header_pages} pages past its last commit")
    if st.journal:
        why.append(f"has an open transaction ({st.journal} beside it)")
    if malformed and not why:
        why.append("is malformed (SQLite refuses it)")
    msgs, secs = _missing(claim, n, last)
    if not why and msgs is None:
        return None
    text = " and ".join(why) or "holds fewer messages than metadata.yaml counts"
    if msgs is not None:
        return FileCut(scan.path, "sqlite3", text, n, first, last, msgs, secs,
                       missing_bytes=st.missing_bytes or None, known_from="metadata.yaml")
    if st.missing_bytes:
        return FileCut(scan.path, "sqlite3", text, n, first, last,
                       missing_bytes=st.missing_bytes, known_from="sqlite3 header")
    return FileCut(scan.path, "sqlite3", text, n, first, last)


def check_strict(truncation: Truncation | None, strict: bool) -> None:
    """Raise :class:`TruncatedBagError` for a cut bag when ``strict``."""
    if strict and truncation is not None:
        raise TruncatedBagError(truncation.text().replace(" (--strict refuses a cut bag)",
                                                          " (refused: --strict)"))


__all__ = ["FileCut", "Truncation", "TruncatedBagError", "make_truncation", "check_strict",
           "mcap_cut", "sqlite_cut"]
