"""``bag import``: a lab's log (CSV, Parquet, HDF5, MATLAB) as a rosbag2 MCAP bag.

A motion computer that does not speak ROS logs its checks as a table: a time column, the
commanded pose, an accelerometer and a gyro.  A small *column map* (YAML, :class:`ColumnMap`;
docs/import.md, ``config/maps/``) says which column is what, in which unit, sign and axis
convention; :func:`import_log` turns the table into the standard messages the rest of the tool
reads:

* ``/stewart/setpoint``: ``geometry_msgs/msg/PoseStamped`` in ``platform_neutral`` (REP-103,
  m and rad, Z-Y-X Euler angles as quaternion);
* ``/stewart/imu/data``: ``sensor_msgs/msg/Imu`` in the sensor frame: specific force (m/s^2,
  +g on z at rest), body rate (rad/s), attitude when logged (else identity with
  ``orientation_covariance[0] = -1``, unknown, as the pipeline's IMU node marks it);
* optionally ``/stewart/platform/pose`` (a measured pose), like the setpoint.

Time: integer ns stamps, exact from integer and text columns (:mod:`.log_times`); a column that
counts from the run's start gets its start from ``--start``, the map, or a header line or the
file name by a pattern in the map.  The bag's ``metadata.yaml`` records where it came from
(:mod:`.provenance`: the source file and its SHA-256, the map, the tool's version).

Tables are read with the ecosystem's readers (:mod:`.log_readers`: pandas for CSV, pyarrow
for Parquet, h5py for HDF5 and MATLAB v7.3, :func:`scipy.io.loadmat` for MATLAB v5) and
written with the project's :class:`~stewart_emulator.io.bag.BagWriter` and CDR encoder.  Axis
conventions go through :mod:`stewart_emulator.core.frames` only; the map is
:mod:`.column_map`'s.

A bad map raises :class:`~stewart_emulator.errors.ConfigError` naming the key; a bad log
:class:`~stewart_emulator.errors.LogFormatError` naming the column or the row (rows count from
1, the first data row).  The bag is written into a temporary directory beside ``OUT`` and
renamed at the end: on any error nothing is left.  A CSV whose last line is cut short is
read to its last whole row and says so in one line (:attr:`ImportResult.ends_early`;
``strict`` refuses it); a binary file that ends early is refused in one line.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from stewart_emulator.core.dofs import dof_index
from stewart_emulator.core.frames import (GRAVITY_M_S2, aerospace_to_rep103,
                                          aerospace_vector_to_rep103, euler_to_quat,
                                          quat_to_euler)
from stewart_emulator.core.series import NS_PER_S
from stewart_emulator.errors import BagFormatError, ConfigError, LogFormatError
from stewart_emulator.io import log_times as lt
from stewart_emulator.io.column_map import (ACCEL_UNITS, IMU_ACCEL, IMU_EULER, IMU_MSG,
                                            IMU_QUAT, IMU_RATE, POSE_MSG, ColumnMap,
                                            ColumnSpec, StreamMap, TimeSpec)
from stewart_emulator.io.log_readers import FORMATS, Table, file_format, read_table
from stewart_emulator.io.log_times import TIME_UNITS_NS, StartRule

# --- columns to messages ---------------------------------------------------------------------


def _numeric(table: Table, name: str, what: str) -> np.ndarray:
    """A column as float64; LogFormatError naming the first row that is not a number."""
    a = table.get(name, what)
    if np.ma.isMaskedArray(a):
        return a.astype(float).filled(np.nan)
    if a.dtype.kind in "fiub":
        return a.astype(float)
    import pandas as pd

    x = pd.to_numeric(pd.Series(a), errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(np.isnan(x) & ~pd.isna(pd.Series(a)).to_numpy())
    if bad.size:
        i = int(bad[0])
        raise LogFormatError(f"{table.path} row {i + 1}: column {name!r} ({what}) holds "
                             f"{a[i]!r}, not a number")
    return x


def _parsed_times(table: Table, spec: TimeSpec, a: np.ndarray, notes: list) -> lt.Parsed:
    """The cells ``a`` of the time column as :class:`~.log_times.Parsed` ns (before the
    start): dates from datetime64 or ISO 8601 text, numbers exactly from integers and text,
    floats to each float's own value (a note when a float cannot resolve the ns)."""
    zone = lt.parse_zone(spec.zone)
    if a.dtype.kind == "M":
        return lt.datetime64_ns(a, zone)
    if spec.unit == "datetime":
        if a.dtype.kind in "OUS":
            return lt.iso_ns(a, zone)
        raise LogFormatError(f"{table.path}: time column {spec.column!r} holds numbers, not "
                             "dates (give its unit: s, ms, us or ns; or write ISO 8601 text)")
    per = TIME_UNITS_NS[spec.unit]
    if np.ma.isMaskedArray(a):  # integers with empty cells (Parquet)
        mask = np.ma.getmaskarray(a)
        return lt.Parsed(np.where(mask, 0, a.data.astype(np.int64) * per), mask,
                         np.zeros(a.size, bool))
    if a.dtype.kind in "iu":
        return lt.Parsed(a.astype(np.int64) * per, np.zeros(a.size, bool),
                         np.zeros(a.size, bool))
    if a.dtype.kind in "OUS":
        return lt.decimal_ns(a, per, table.decimal)
    t = a.astype(float)
    res = lt.float_resolution_ns(t, per)
    if res > 1.0:
        notes.append(f"{table.path}: time column {spec.column!r} is floating point, which "
                     f"resolves {res:.0f} ns at its values (write integers or text to keep "
                     "every ns)")
    return lt.float_ns(t, per)


def _stamps_ns(table: Table, spec: TimeSpec, rows: np.ndarray, notes: list | None = None
               ) -> np.ndarray:
    """Integer ns stamps of ``rows``: exact for integer and text columns (module
    docstring); ``spec.start_ns`` added."""
    a = table.get(spec.column, "time")[rows]
    try:
        p = _parsed_times(table, spec, a, [] if notes is None else notes)
    except lt.TimeTextError as err:
        where = "" if err.index is None else f" row {int(rows[err.index]) + 1}"
        raise LogFormatError(f"{table.path}{where}: time column {spec.column!r}: {err}") \
            from err
    for mask, what in ((p.empty, "is empty"), (p.bad, None)):
        if mask.any():
            k = int(np.flatnonzero(mask)[0])
            i = int(rows[k])
            if what is None:
                kind = ("an ISO 8601 date-time" if spec.unit == "datetime"
                        else f"a number of {spec.unit}")
                what = f"holds {_cell(a[k])!r}, not {kind}"
                if spec.unit == "datetime" and _is_number(a[k]):
                    what += " (numbers: give the column's unit, s, ms, us or ns)"
            raise LogFormatError(f"{table.path} row {i + 1}: time column {spec.column!r} "
                                 f"{what}")
    return p.ns + spec.start_ns


def _is_number(x) -> bool:
    try:
        float(_cell(x))
    except (TypeError, ValueError):
        return False
    return True


def _cell(x) -> Any:
    return x.decode("utf-8", "replace") if isinstance(x, bytes) else x


def _stream_rows(table: Table, sm: StreamMap, values: dict) -> np.ndarray:
    """Rows that belong to the stream: those with a value in any of its columns (an
    outer-joined log leaves the others empty); a row with some but not all is an error."""
    stack = np.stack([values[c.field] for c in sm.columns], axis=1)
    present = ~np.isnan(stack)
    rows = np.flatnonzero(present.any(axis=1))
    if rows.size < 2:
        raise LogFormatError(f"{table.path}: {sm.name}: {rows.size} row(s) with values in "
                             f"its columns ({', '.join(c.column for c in sm.columns)})")
    partial = rows[~present[rows].all(axis=1)]
    if partial.size:
        i = int(partial[0])
        col = sm.columns[int(np.flatnonzero(~present[i])[0])].column
        raise LogFormatError(f"{table.path} row {i + 1}: column {col!r} ({sm.name}) is "
                             "empty while the stream's other columns have values")
    inf = rows[~np.isfinite(stack[rows]).all(axis=1)]
    if inf.size:
        i = int(inf[0])
        col = sm.columns[int(np.flatnonzero(~np.isfinite(stack[i]))[0])].column
        raise LogFormatError(f"{table.path} row {i + 1}: column {col!r} is not finite")
    return rows


def _check_increasing(table: Table, sm: StreamMap, rows: np.ndarray, ns: np.ndarray,
                      column: str) -> None:
    bad = np.flatnonzero(np.diff(ns) <= 0)
    if bad.size:
        i = int(bad[0])
        raise LogFormatError(f"{table.path} row {int(rows[i + 1]) + 1}: time ({column!r}) "
                             f"does not increase over row {int(rows[i]) + 1} ({sm.name})")


def _pose_values(sm: StreamMap, v: dict, rows: np.ndarray) -> np.ndarray:
    out = np.zeros((rows.size, 6))
    for c in sm.columns:
        out[:, dof_index(c.field)] = v[c.field][rows] * c.factor
    return aerospace_to_rep103(out) if sm.axes == "aerospace" else out


def _vec3(sm: StreamMap, v: dict, rows: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    out = np.zeros((rows.size, 3))
    for j, name in enumerate(names):
        c = sm.spec(name)
        if c is not None:
            out[:, j] = v[name][rows] * c.factor
    return aerospace_vector_to_rep103(out) if sm.axes == "aerospace" else out


def _imu_values(sm: StreamMap, v: dict, rows: np.ndarray) -> np.ndarray:
    """Columns of ``cdr.FIELDS['sensor_msgs/msg/Imu']``: specific force, rate, quaternion
    (qw NaN: attitude unknown)."""
    force = _vec3(sm, v, rows, IMU_ACCEL)
    if sm.gravity == "removed":  # the log removed gravity: the specific force of a level IMU
        force[:, 2] += GRAVITY_M_S2
    rate = _vec3(sm, v, rows, IMU_RATE)
    quat = np.full((rows.size, 4), np.nan)
    fields = {c.field for c in sm.columns}
    if fields & set(IMU_EULER):
        rpy = np.zeros((rows.size, 6))
        for j, name in enumerate(IMU_EULER):
            c = sm.spec(name)
            if c is not None:
                rpy[:, 3 + j] = v[name][rows] * c.factor
        if sm.axes == "aerospace":
            rpy = aerospace_to_rep103(rpy)
        quat = euler_to_quat(rpy[:, 3], rpy[:, 4], rpy[:, 5])
    elif fields & set(IMU_QUAT):
        quat = np.stack([v[n][rows] * sm.spec(n).factor for n in IMU_QUAT], axis=1)
        if sm.axes == "aerospace":
            rpy = np.zeros((rows.size, 6))
            rpy[:, 3:6] = quat_to_euler(quat)
            rpy = aerospace_to_rep103(rpy)
            quat = euler_to_quat(rpy[:, 3], rpy[:, 4], rpy[:, 5])
    return np.hstack([force, rate, quat])


@dataclass(frozen=True)
class Stream:
    """One stream ready to write: topic, type, frame, stamps (ns), values (cdr.FIELDS)."""

    topic: str
    msgtype: str
    frame_id: str
    stamp_ns: np.ndarray
    values: np.ndarray


def convert(table: Table, cmap: ColumnMap, notes: list | None = None) -> list[Stream]:
    """The map applied to the table: one :class:`Stream` per mapped stream (``cmap``'s
    starts resolved: :func:`resolve_starts`); warnings are appended to ``notes``.

    Raises
    ------
    LogFormatError
        A mapped column is missing, holds a non-number, is empty in a row where the stream's
        other columns are not, or its time does not increase.
    """
    out = []
    for sm in cmap.streams:
        values = {c.field: _numeric(table, c.column, f"{sm.name} {c.field}")
                  for c in sm.columns}
        rows = _stream_rows(table, sm, values)
        tspec = sm.time or cmap.time
        ns = _stamps_ns(table, tspec, rows, notes)
        _check_increasing(table, sm, rows, ns, tspec.column)
        if sm.kind == "pose":
            out.append(Stream(sm.topic, POSE_MSG, sm.frame_id, ns, _pose_values(sm, values,
                                                                                 rows)))
        else:
            out.append(Stream(sm.topic, IMU_MSG, sm.frame_id, ns, _imu_values(sm, values,
                                                                               rows)))
    topics = [s.topic for s in out]
    if len(set(topics)) != len(topics):
        raise ConfigError(f"map {cmap.source}: two streams on one topic ({', '.join(topics)})")
    return out


# --- the start of a log ----------------------------------------------------------------------


def _is_date_column(table: Table, spec: TimeSpec) -> bool:
    a = table.columns.get(spec.column)
    return spec.unit == "datetime" or (a is not None and a.dtype.kind == "M")


def _rule_texts(table: Table, rule: StartRule) -> list[str]:
    if rule.source == "header":
        return list(table.header)
    if rule.source == "file_name":
        return [table.path.name]
    return [table.path.resolve().as_posix()]


def resolve_starts(table: Table, cmap: ColumnMap, start: str | int | None = None
                   ) -> tuple[ColumnMap, str]:
    """The map with every time column's start in ``start_ns``, and where the log's start
    came from (``--start``, ``map``, ``header line '...'``, ``file name '...'``; '' for a
    column of absolute times).

    ``start`` (``--start``: ISO 8601, naive in the time's ``zone``, or integer ns) wins over
    the map's; it sets time 0 of the log's time column and of every stream time column that
    follows the log (``start: log``).

    Raises
    ------
    ConfigError
        ``start`` is not a time, or is given for a column that holds dates.
    LogFormatError
        The map's pattern matches no header line or file name, or what it matches is not a
        time.
    """
    spec = cmap.time
    zone = lt.parse_zone(spec.zone)
    if start is not None:
        if _is_date_column(table, spec):
            raise ConfigError(f"--start: the time column {spec.column!r} holds dates; a start "
                              "is for a column that counts from the run's start")
        try:
            start_ns = lt.start_value_ns(start, zone)
        except lt.TimeTextError as err:
            raise ConfigError(f"--start: {err}") from err
        how = f"--start {start}"
    elif spec.start_rule is not None:
        rule = spec.start_rule
        try:
            start_ns, line = rule.find(_rule_texts(table, rule), zone)
        except lt.TimeTextError as err:
            raise LogFormatError(f"{table.path}: time.start: {err}") from err
        how = {"header": "header line", "file_name": "file name", "path": "path"}[
            rule.source] + f" {line!r}"
    else:
        start_ns = spec.start_ns
        how = "map" if spec.start_given else ""
    top = replace(spec, start_ns=start_ns, start_rule=None)
    streams = []
    for sm in cmap.streams:
        t = sm.time
        if t is not None and t.follows_log:
            t = replace(t, start_ns=start_ns)
        elif t is not None and t.start_rule is not None:
            try:
                ns, _ = t.start_rule.find(_rule_texts(table, t.start_rule),
                                          lt.parse_zone(t.zone))
            except lt.TimeTextError as err:
                raise LogFormatError(f"{table.path}: {sm.name}.time.start: {err}") from err
            t = replace(t, start_ns=ns, start_rule=None)
        streams.append(replace(sm, time=t))
    return replace(cmap, time=top, streams=tuple(streams)), how


# --- writing ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImportResult:
    """What :func:`import_log` wrote: the bag, per topic its count, the time span (ns).

    Attributes
    ----------
    start_from : where time 0 came from (``--start ...``, ``map``, ``header line '...'``,
        ``file name '...'``; '' when the column holds absolute times).
    notes : warnings, one line each (a float time column, a last line without line end).
    ends_early : '' for a whole file; else the one line that says where it ends.
    provenance : what the bag's metadata records (:mod:`.provenance`).
    """

    bag: Path
    source: Path
    counts: dict
    start_ns: int
    end_ns: int
    start_from: str = ""
    notes: tuple[str, ...] = ()
    ends_early: str = ""
    provenance: dict = field(default_factory=dict)

    def text(self) -> str:
        span = (self.end_ns - self.start_ns) / NS_PER_S
        start = datetime.fromtimestamp(self.start_ns / NS_PER_S, tz=timezone.utc)
        parts = ", ".join(f"{t} {n}" for t, n in self.counts.items())
        origin = f" (time 0: {self.start_from})" if self.start_from else ""
        return (f"imported {self.source} -> {self.bag}: {parts} messages over {span:.3f} s "
                f"from {start.isoformat(timespec='milliseconds')}{origin}")

    def warnings(self) -> list[str]:
        """The lines to show besides :meth:`text` (the file's end first)."""
        return ([self.ends_early] if self.ends_early else []) + list(self.notes)

    def to_json(self) -> dict:
        return {"bag": str(self.bag), "source": str(self.source), "counts": self.counts,
                "start_ns": int(self.start_ns), "end_ns": int(self.end_ns),
                "start_utc": lt.ns_text(self.start_ns), "start_from": self.start_from,
                "ends_early": self.ends_early, "notes": list(self.notes),
                "provenance": {k: v for k, v in self.provenance.items() if k != "map_yaml"}}


def write_streams(out: str | Path, streams: list[Stream],
                  provenance: dict[str, str] | None = None) -> dict:
    """Write the streams as one rosbag2 MCAP bag at ``out``, all or nothing: into a temporary
    directory beside it, renamed at the end.  Messages go in stamp order (log time = stamp);
    ``provenance`` goes into ``metadata.yaml``'s ``custom_data`` (:mod:`.provenance`).

    Raises
    ------
    BagFormatError
        ``out`` exists already.
    """
    from stewart_emulator.io import cdr
    from stewart_emulator.io.bag import BagWriter
    from stewart_emulator.io.provenance import write_provenance

    out = Path(out)
    if out.exists():
        raise BagFormatError(f"bag output {out} already exists")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".importing",
                                dir=out.parent if str(out.parent) else "."))
    try:
        bag = tmp / out.name
        items = []
        for k, s in enumerate(streams):
            data = cdr.encode_fixed(s.msgtype, s.stamp_ns, s.values, s.frame_id)
            items += [(int(ns), k, d) for ns, d in zip(s.stamp_ns, data)]
        items.sort(key=lambda x: (x[0], x[1]))
        with BagWriter(bag, flush_interval_s=None) as w:
            for s in streams:
                w.add_topic(s.topic, s.msgtype)
            for ns, k, d in items:
                w.write(streams[k].topic, ns, d)
            counts = dict(w.counts)
        if provenance:
            write_provenance(bag, provenance)
        bag.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return counts


def provenance_of(path: Path, fmt: str, cmap: ColumnMap, start_ns: int, start_from: str,
                  ends_early: str = "") -> dict[str, str]:
    """The import record (:data:`.provenance.KEYS`) of ``path`` read through ``cmap``."""
    import hashlib

    from stewart_emulator import __version__
    from stewart_emulator.io.provenance import file_sha256

    map_path = Path(cmap.source)
    rec = {"source": path.resolve().as_posix(), "source_sha256": file_sha256(path),
           "source_bytes": str(path.stat().st_size), "format": fmt,
           "map": map_path.resolve().as_posix() if map_path.is_file() else cmap.source,
           "map_sha256": hashlib.sha256(cmap.text.encode()).hexdigest(),
           "map_yaml": cmap.text, "start": lt.ns_text(start_ns) if start_from else "",
           "start_from": start_from, "tool": f"stewart_emulator {__version__}"}
    if ends_early:
        rec["ends_early"] = ends_early
    return rec


def import_log(path: str | Path, cmap: ColumnMap, out: str | Path,
               start: str | int | None = None, strict: bool = False) -> ImportResult:
    """Read the log at ``path``, apply ``cmap`` and write the bag ``out`` (module docstring).

    Parameters
    ----------
    start : time 0 of the log's time column (``--start``: ISO 8601 or integer ns), over the
        map's.
    strict : refuse a log that ends early (a CSV's last line cut short) instead of reading
        its whole rows.

    Raises
    ------
    LogFormatError
        The log is unreadable, ends early (``strict``; always for a binary format) or does
        not fit the map (the message names column or row).
    ConfigError
        ``start`` is not a time or is given for a column of dates.
    BagFormatError
        ``out`` exists.
    """
    if Path(out).exists():
        raise BagFormatError(f"bag output {out} already exists")
    table = read_table(path, cmap)
    if strict and table.ends_early:
        raise LogFormatError(f"{table.ends_early}; nothing imported (--strict)")
    ends = f"{table.ends_early}; rows 1-{table.n_rows} imported" if table.ends_early else ""
    resolved, how = resolve_starts(table, cmap, start)
    notes = list(table.notes)
    streams = convert(table, resolved, notes)
    rec = provenance_of(Path(path), file_format(Path(path), cmap), cmap,
                        resolved.time.start_ns, how, ends)
    counts = write_streams(out, streams, rec)
    first = min(int(s.stamp_ns[0]) for s in streams)
    end = max(int(s.stamp_ns[-1]) for s in streams)
    return ImportResult(Path(out), Path(path), counts, first, end, how, tuple(notes), ends,
                        rec)


__all__ = ["ColumnMap", "ColumnSpec", "TimeSpec", "StreamMap", "Table", "Stream",
           "ImportResult", "read_table", "convert", "write_streams", "import_log",
           "resolve_starts", "provenance_of", "FORMATS", "ACCEL_UNITS", "TIME_UNITS_NS",
           "StartRule"]
