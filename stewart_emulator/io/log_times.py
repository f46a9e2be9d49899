"""Times of an imported log (``bag import``): exact integer nanoseconds from whatever a lab
wrote -- integers, decimal text, floats, ISO 8601 date-time strings, timestamps -- and the
start time of a log that counts from the start of its run.

* :func:`decimal_ns` parses decimal text (``"1764576000.123456789"``, ``"-0.5"``,
  ``"1.5e3"``) to integer ns with integer arithmetic: no float on the way, so an epoch in ns or
  in s with nine decimals comes back to the nanosecond (a float64 holds an epoch in ns only to
  256 ns).
* :func:`float_ns` converts a float column to the ns nearest to each float's own value (the
  whole and the fractional part apart: no second rounding of the product).
* :func:`iso_ns` parses ISO 8601 date-time strings, with a time zone (``Z``, ``+02:00``) or
  without (then in ``zone``), fractional seconds to the ns; :func:`iso_text_ns` one string,
  strictly (the ``--start`` option, a start read from a header line or a file name).
* :class:`StartRule` reads the start from a header line or the file name by a regular
  expression (the map's ``time.start: {header: ...}`` / ``{file_name: ...}``).

Zones are ``UTC``, a fixed offset (``+02:00``) or an IANA name (``Europe/Berlin``); a zone
name's daylight-saving gap or fold is an error, never a guess.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone, tzinfo

import numpy as np

from stewart_emulator.core.series import NS_PER_S

#: Nanoseconds per unit of a numeric time column.
TIME_UNITS_NS = {"s": NS_PER_S, "ms": 1_000_000, "us": 1_000, "ns": 1}
_EPOCH = datetime(1970, 1, 1, tzinfo=timezone.utc)
_DECIMAL = r"^\s*(?P<sign>[+-]?)(?P<whole>\d*)(?:\.(?P<frac>\d*))?\s*$"
#: A time of day followed by a zone: ``...T08:00:00.5Z``, `` 08:00+02:00``, ``T0800-0500``
#: (a date alone, ``2026-12-01``, has none).
_HAS_ZONE = re.compile(r"[Tt\s]\d{2}(?::?\d{2}(?::?\d{2}(?:[.,]\d+)?)?)?\s*"
                       r"(?:[Zz]|[+-]\d{2}(?::?\d{2})?)$")
_FRACTION = re.compile(r"(\d{2}:?\d{2}:?\d{2})[.,](\d+)")
_OFFSET = re.compile(r"^([+-])(\d{2}):?(\d{2})$")


class TimeTextError(ValueError):
    """A text is not the time it should be (the caller names the file, row or option);
    ``index``: the offending cell's position in the cells given, when known."""

    def __init__(self, message: str, index: int | None = None) -> None:
        super().__init__(message)
        self.index = index


# --- zones ------------------------------------------------------------------------------------


def parse_zone(name: str) -> tzinfo:
    """``UTC``, ``Z``, a fixed offset ``+HH:MM`` / ``-HHMM``, or an IANA zone name.

    Raises
    ------
    TimeTextError
        Not one of these.
    """
    if not isinstance(name, str) or not name.strip():
        raise TimeTextError(f"{name!r} is not a time zone (UTC, +02:00 or a name such as "
                            "Europe/Berlin)")
    name = name.strip()
    if name in ("UTC", "Z", "utc"):
        return timezone.utc
    m = _OFFSET.match(name)
    if m:
        sign = -1 if m.group(1) == "-" else 1
        return timezone(sign * timedelta(hours=int(m.group(2)), minutes=int(m.group(3))))
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError) as err:
        raise TimeTextError(f"{name!r} is not a time zone (UTC, +02:00 or a name such as "
                            "Europe/Berlin)") from err


def _localize(dt: datetime, zone: tzinfo) -> datetime:
    """A naive wall time in ``zone``; a daylight-saving gap or fold is an error."""
    a, b = dt.replace(tzinfo=zone, fold=0), dt.replace(tzinfo=zone, fold=1)
    if a.astimezone(timezone.utc).astimezone(zone).replace(tzinfo=None) != dt:
        raise TimeTextError(f"{dt.isoformat()} does not exist in {zone} (a daylight-saving "
                            "gap)")
    if a.utcoffset() != b.utcoffset():
        raise TimeTextError(f"{dt.isoformat()} is ambiguous in {zone} (a daylight-saving "
                            "change): write it with its offset")
    return a


def datetime_ns(dt: datetime, zone: tzinfo = timezone.utc) -> int:
    """Integer ns since the epoch of ``dt`` (a naive one is a wall time in ``zone``)."""
    if dt.tzinfo is None:
        dt = _localize(dt, zone)
    delta = dt - _EPOCH
    return (delta.days * 86400 + delta.seconds) * NS_PER_S + delta.microseconds * 1000


# --- one text ---------------------------------------------------------------------------------


def iso_text_ns(text: str, zone: tzinfo = timezone.utc, fmt: str | None = None) -> int:
    """One date-time text as integer ns since the epoch, exactly (fractional seconds to the
    ns): ISO 8601 (``2026-12-01T08:00:00.123456789+01:00``, ``20261201T080000Z``), or
    ``fmt`` for :meth:`datetime.strptime` (e.g. ``%Y%m%d_%H%M%S``); naive times in ``zone``.

    Raises
    ------
    TimeTextError
        The text is not such a time.
    """
    s = str(text).strip()
    if fmt is not None:
        try:
            return datetime_ns(datetime.strptime(s, fmt), zone)
        except ValueError as err:
            if isinstance(err, TimeTextError):
                raise
            raise TimeTextError(f"{s!r} does not match the format {fmt!r}") from err
    extra_ns = 0
    m = _FRACTION.search(s)
    if m:  # datetime keeps microseconds: the digits go apart, to the ns
        digits = m.group(2)
        extra_ns = int((digits + "000000000")[:9])
        s = s[:m.end(1)] + s[m.end(2):]
    try:
        dt = datetime.fromisoformat(s)
    except ValueError as err:
        raise TimeTextError(f"{str(text).strip()!r} is not an ISO 8601 date-time") from err
    return datetime_ns(dt, zone) + extra_ns


def start_value_ns(x, zone: tzinfo = timezone.utc) -> int:
    """A start time as given in a map or on the command line: integer ns since the epoch
    (an int, or a text of digits), an ISO 8601 text, or a datetime (YAML's own timestamps).

    Raises
    ------
    TimeTextError
        None of these.
    """
    if isinstance(x, bool):
        raise TimeTextError(f"{x!r} is not a time")
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, datetime):
        return datetime_ns(x, zone)
    if isinstance(x, str):
        if re.fullmatch(r"\s*[+-]?\d+\s*", x):
            return int(x)
        return iso_text_ns(x, zone)
    raise TimeTextError(f"{x!r} is not a time (ISO 8601 or integer ns since the epoch)")


def ns_text(ns: int) -> str:
    """``2026-12-01T08:00:00.123456789Z`` (UTC, to the ns)."""
    sec, frac = divmod(int(ns), NS_PER_S)
    base = (_EPOCH + timedelta(seconds=sec)).strftime("%Y-%m-%dT%H:%M:%S")
    return f"{base}.{frac:09d}Z" if frac else f"{base}Z"


# --- columns ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Parsed:
    """A time column's stamps (``ns``, int64) and the rows that are ``empty`` or ``bad``
    (not a time; ``ns`` is 0 there)."""

    ns: np.ndarray
    empty: np.ndarray
    bad: np.ndarray


def _texts(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cells as stripped texts and the empty ones (None, NaN, '')."""
    import pandas as pd

    s = pd.Series(a, dtype=object)
    empty = s.isna().to_numpy() | (s.astype(str).str.strip() == "").to_numpy()
    text = s.where(~empty, "").astype(str).str.strip()
    return text.to_numpy(dtype=object), empty


def decimal_ns(a: np.ndarray, per_ns: int, decimal: str = ".") -> Parsed:
    """Decimal texts (or ints) times ``per_ns`` (a power of ten: ns per unit) as integer ns,
    rounded half away from zero below the ns; integer arithmetic throughout (Arrow's string
    kernels; numbers in scientific notation or beyond int64 through :class:`decimal.Decimal`,
    row by row)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    text, empty = _texts(a)
    arr = pa.array(text, type=pa.string())
    if decimal != ".":
        arr = pc.replace_substring(arr, decimal, ".")
    m = pc.extract_regex(arr, _DECIMAL)
    matched = m.is_valid().to_numpy(zero_copy_only=False)
    sign, whole, frac = (pc.fill_null(pc.struct_field(m, [k]), "")
                         for k in ("sign", "whole", "frac"))
    wl = pc.utf8_length(whole).to_numpy(zero_copy_only=False)
    fl = pc.utf8_length(frac).to_numpy(zero_copy_only=False)
    digits = len(str(per_ns)) - 1
    fast = matched & ((wl > 0) | (fl > 0)) & (wl <= 18) & ~empty
    ns = np.zeros(len(text), dtype=np.int64)
    if fast.any():
        keep = pa.array(fast)
        w = pc.filter(whole, keep)
        w = pc.cast(pc.if_else(pc.equal(w, ""), "0", w), pa.int64()).to_numpy()
        fits = w <= (np.iinfo(np.int64).max - per_ns) // per_ns  # else Decimal decides
        fast[np.flatnonzero(fast)[~fits]] = False
        keep = pa.array(fast)
        f = pc.utf8_slice_codeunits(pc.utf8_rpad(pc.filter(frac, keep), digits + 1, "0"), 0,
                                    digits + 1)
        f = pc.cast(f, pa.int64()).to_numpy()
        mag = w[fits] * per_ns + f // 10 + (f % 10 >= 5)
        neg = pc.equal(pc.filter(sign, keep), "-").to_numpy(zero_copy_only=False)
        ns[fast] = np.where(neg, -mag, mag)
    bad = ~fast & ~empty
    for i in np.flatnonzero(bad):
        v = _decimal_one(text[i], per_ns)
        if v is not None:
            ns[i], bad[i] = v, False
    return Parsed(ns, empty, bad)


def _decimal_one(text: str, per_ns: int) -> int | None:
    from decimal import ROUND_HALF_UP, Decimal, InvalidOperation

    try:
        v = int((Decimal(text.strip()) * per_ns).quantize(Decimal(1), rounding=ROUND_HALF_UP))
    except (InvalidOperation, ValueError, OverflowError):
        return None
    return v if abs(v) <= np.iinfo(np.int64).max else None


def float_ns(t: np.ndarray, per_ns: int) -> Parsed:
    """Floats times ``per_ns`` as the integer ns nearest each float's own value (the whole
    part and the fraction apart, so that the product is not rounded a second time)."""
    t = np.asarray(t, dtype=float)
    empty = np.isnan(t)
    bad = np.isinf(t)
    ns = np.zeros(t.size, dtype=np.int64)
    ok = ~(empty | bad)
    whole = np.floor(t[ok])
    ns[ok] = whole.astype(np.int64) * per_ns + np.round((t[ok] - whole) * per_ns).astype(
        np.int64)
    return Parsed(ns, empty, bad)


def float_resolution_ns(t: np.ndarray, per_ns: int) -> float:
    """The spacing of float64 at the column's largest magnitude, in ns (what a float time
    column can resolve; an epoch in s: 238 ns, in ns: 256 ns)."""
    t = np.asarray(t, dtype=float)
    t = t[np.isfinite(t)]
    return float(np.spacing(np.max(np.abs(t))) * per_ns) if t.size else 0.0


def datetime64_ns(a: np.ndarray, zone: tzinfo = timezone.utc) -> Parsed:
    """A ``datetime64`` column (naive: wall times in ``zone``) as integer ns since the epoch
    (UTC)."""
    ns = np.asarray(a).astype("datetime64[ns]").astype(np.int64)
    empty = ns == np.iinfo(np.int64).min
    if zone is not timezone.utc and (~empty).any():
        import pandas as pd

        s = pd.Series(np.asarray(a).astype("datetime64[ns]"))
        ns = _local_series_ns(s, zone, empty)
    return Parsed(np.where(empty, 0, ns), empty, np.zeros(ns.size, bool))


def _local_series_ns(s, zone: tzinfo, empty: np.ndarray) -> np.ndarray:
    """Naive pandas datetimes in ``zone`` -> int64 ns UTC; a DST gap or fold raises."""
    try:
        loc = s.dt.tz_localize(zone, ambiguous="raise", nonexistent="raise")
    except Exception as err:  # noqa: BLE001  (pandas' own error types): find the cell
        for k, x in enumerate(s):
            if not empty[k]:
                try:
                    _localize(x.to_pydatetime(), zone)
                except TimeTextError as bad:
                    raise TimeTextError(str(bad), k) from err
        raise TimeTextError(f"a time does not exist or is ambiguous in {zone} (a daylight-"
                            "saving change): write the times with their offset") from err
    out = loc.dt.tz_convert("UTC").dt.tz_localize(None).astype("datetime64[ns]")
    ns = out.to_numpy().astype(np.int64)
    return np.where(empty, 0, ns)


def iso_ns(a: np.ndarray, zone: tzinfo = timezone.utc) -> Parsed:
    """ISO 8601 date-time strings (bytes are decoded as UTF-8) as integer ns since the epoch:
    with a zone (``Z``, ``+02:00``) as written, without one in ``zone``; fractional seconds to
    the ns.

    Raises
    ------
    TimeTextError
        A wall time without zone that ``zone`` skips or repeats (daylight saving).
    """
    import pandas as pd

    a = np.asarray(a)
    if a.dtype.kind == "S" or (a.dtype == object and a.size and isinstance(
            next((x for x in a if x is not None), None), bytes)):
        a = np.array([x.decode("utf-8", "replace") if isinstance(x, bytes) else x for x in a],
                     dtype=object)
    import pyarrow as pa
    import pyarrow.compute as pc

    text, empty = _texts(a)
    s = pd.Series(text, dtype=object)
    aware = pc.match_substring_regex(pa.array(text, type=pa.string()), _HAS_ZONE.pattern
                                     ).to_numpy(zero_copy_only=False) & ~empty
    naive = ~aware & ~empty
    ns = np.zeros(len(text), dtype=np.int64)
    bad = np.zeros(len(text), dtype=bool)
    if aware.any():
        t = pd.to_datetime(s[aware], format="ISO8601", utc=True, errors="coerce")
        nat = t.isna().to_numpy()
        t = t.dt.tz_localize(None).astype("datetime64[ns]").to_numpy().astype(np.int64)
        ns[aware] = np.where(nat, 0, t)
        bad[np.flatnonzero(aware)[nat]] = True
    if naive.any():
        t = pd.to_datetime(s[naive], format="ISO8601", errors="coerce")
        nat = t.isna().to_numpy()
        if getattr(t.dt, "tz", None) is not None:  # pragma: no cover (aware filtered above)
            t = t.dt.tz_convert("UTC").dt.tz_localize(None)
        t = t.astype("datetime64[ns]")
        try:
            ns[naive] = (_local_series_ns(t, zone, nat) if zone is not timezone.utc else
                         np.where(nat, 0, t.to_numpy().astype(np.int64)))
        except TimeTextError as err:  # its index among the naive cells -> among all
            k = None if err.index is None else int(np.flatnonzero(naive)[err.index])
            raise TimeTextError(str(err), k) from err
        bad[np.flatnonzero(naive)[nat]] = True
    return Parsed(ns, empty, bad)


# --- the start of a log -----------------------------------------------------------------------


#: Where a :class:`StartRule` looks.
START_SOURCES = ("header", "file_name", "path")


@dataclass(frozen=True)
class StartRule:
    """The start (time 0 of a time column) read from the log by a regular expression.

    Attributes
    ----------
    source : ``header`` (the file's header lines: docs/import.md says which, per format),
        ``file_name`` (the file's name) or ``path`` (the path as given).
    pattern : a regular expression; its group ``start`` (or its first group, or the whole
        match) is the time.
    format : :meth:`datetime.strptime` format of that text; None: ISO 8601.
    """

    source: str
    pattern: str
    format: str | None = None

    def find(self, texts: list[str], zone: tzinfo) -> tuple[int, str]:
        """``(start ns, the text it was read from)`` from the first text that matches.

        Raises
        ------
        TimeTextError
            No text matches, or the matched text is not a time.
        """
        rx = re.compile(self.pattern)
        for line in texts:
            m = rx.search(line)
            if m is None:
                continue
            got = (m.group("start") if "start" in rx.groupindex else
                   m.group(1) if rx.groups else m.group(0))
            try:
                return iso_text_ns(got, zone, self.format), line.strip()
            except TimeTextError as err:
                raise TimeTextError(f"{line.strip()[:120]!r} matches the start pattern but "
                                    f"{err}") from err
        where = {"header": "no header line", "file_name": "the file name",
                 "path": "the path"}[self.source]
        raise TimeTextError(f"{where} matches the start pattern '{self.pattern}'"
                            + (f" ({len(texts)} header line(s))" if self.source == "header"
                               else f" ({texts[0]!r})" if texts else ""))


__all__ = ["TIME_UNITS_NS", "Parsed", "StartRule", "START_SOURCES", "TimeTextError",
           "parse_zone", "datetime_ns", "iso_text_ns", "start_value_ns", "ns_text",
           "decimal_ns", "float_ns", "float_resolution_ns", "datetime64_ns", "iso_ns"]
