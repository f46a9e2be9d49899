"""The column map of ``bag import`` (YAML; docs/import.md, ``config/maps/``): which column of
a lab's log is which message field, in which unit, sign and axes, and where its time starts.

:meth:`ColumnMap.load` reads and checks a map; a bad one raises
:class:`~stewart_emulator.errors.ConfigError` naming the key (``map M.yaml: imu.columns.
accel_z.unit: 'G' is not a unit of accel_z (m/s^2, m/s2, g, g_9.81)``).  Applying it is
:mod:`.importer`'s.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from stewart_emulator.core.dofs import DOFS, is_rotation
from stewart_emulator.core.frames import GRAVITY_M_S2, STANDARD_GRAVITY_M_S2
from stewart_emulator.errors import ConfigError
from stewart_emulator.io import log_times as lt
from stewart_emulator.io.log_readers import FORMATS
from stewart_emulator.io.log_times import TIME_UNITS_NS, StartRule

LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
#: ``g`` is standard gravity, 9.80665 m/s^2 (what a lab's accelerometer means by 1 g);
#: ``g_9.81`` is the tool's own 9.81 (:data:`~stewart_emulator.core.frames.GRAVITY_M_S2`,
#: what the pipeline adds and the analysis removes) for a lab that logs in that unit.
ACCEL_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "g": STANDARD_GRAVITY_M_S2, "g_9.81": GRAVITY_M_S2}
RATE_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
UNITLESS = {"1": 1.0}
AXES = ("rep103", "aerospace")

POSE_MSG = "geometry_msgs/msg/PoseStamped"
IMU_MSG = "sensor_msgs/msg/Imu"
IMU_ACCEL = ("accel_x", "accel_y", "accel_z")
IMU_RATE = ("rate_x", "rate_y", "rate_z")
IMU_EULER = ("roll", "pitch", "yaw")
IMU_QUAT = ("qx", "qy", "qz", "qw")


def _field_units(stream_kind: str, name: str) -> dict[str, float] | None:
    """The units a field may be logged in (None: not a field of that stream)."""
    if stream_kind == "pose":
        if name not in DOFS:
            return None
        return ANGLE_UNITS if is_rotation(name) else LENGTH_UNITS
    return {**{f: ACCEL_UNITS for f in IMU_ACCEL}, **{f: RATE_UNITS for f in IMU_RATE},
            **{f: ANGLE_UNITS for f in IMU_EULER}, **{f: UNITLESS for f in IMU_QUAT}
            }.get(name)


def _fields(stream_kind: str) -> tuple[str, ...]:
    return DOFS if stream_kind == "pose" else IMU_ACCEL + IMU_RATE + IMU_EULER + IMU_QUAT


#: The streams a map may name: kind, default topic, default frame id.
STREAMS = {"setpoint": ("pose", "/stewart/setpoint", "platform_neutral"),
           "pose": ("pose", "/stewart/platform/pose", "platform_neutral"),
           "imu": ("imu", "/stewart/imu/data", "imu_link")}


# --- the map ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ColumnSpec:
    """One logged column and the message field it fills.

    Attributes
    ----------
    field : the field (``heave``, ``pitch``, ``accel_z``, ``rate_y``, ``roll``, ``qw`` ...).
    column : the column's name in the log.
    unit : its unit as logged (``mm``, ``deg``, ``g``, ``deg/s`` ...).
    factor : SI value per logged value: the unit's factor times ``sign`` times ``scale``.
    """

    field: str
    column: str
    unit: str
    factor: float


@dataclass(frozen=True)
class TimeSpec:
    """The time column: ``column``, ``unit`` (``s``, ``ms``, ``us``, ``ns``, ``datetime``)
    and ``start_ns``, the epoch (ns since 1970, UTC) of time 0 (0 when the column holds
    absolute times).

    Attributes
    ----------
    start_rule : the start read from the log (a header line, the file name) by a pattern;
        resolved into ``start_ns`` at import (:func:`resolve_starts`).
    zone : the zone of dates and starts written without one (``UTC``, ``+02:00``,
        ``Europe/Berlin``).
    follows_log : a stream's own time column that counts from the log's start
        (``start: log``), whatever gives it.
    start_given : the map says where time 0 is (a fixed start or a rule).
    """

    column: str
    unit: str = "s"
    start_ns: int = 0
    start_rule: StartRule | None = None
    zone: str = "UTC"
    follows_log: bool = False
    start_given: bool = False


@dataclass(frozen=True)
class StreamMap:
    """One message stream of the bag: which columns, in which axes, on which topic."""

    name: str
    kind: str
    topic: str
    frame_id: str
    axes: str
    columns: tuple[ColumnSpec, ...]
    time: TimeSpec | None = None
    gravity: str = "included"

    def spec(self, name: str) -> ColumnSpec | None:
        return next((c for c in self.columns if c.field == name), None)


@dataclass(frozen=True)
class ColumnMap:
    """A column map (``bag import --map``): see docs/import.md for the YAML.

    Attributes
    ----------
    time : the time column (a stream may name its own).
    streams : ``setpoint`` (required), then ``imu`` and/or ``pose``.
    format : ``csv``, ``parquet``, ``hdf5`` or ``mat``; None: from the file's extension.
    table : HDF5 group or compound dataset, or MATLAB struct variable (``a.b`` for nested
        ones) holding the columns; None: the file's root.
    csv : pandas ``read_csv`` options the map may set (``delimiter``, ``comment``,
        ``skiprows``, ``decimal``).
    source : where the map came from (for messages).
    """

    time: TimeSpec
    streams: tuple[StreamMap, ...]
    format: str | None = None
    table: str | None = None
    csv: tuple[tuple[str, Any], ...] = field(default=(("comment", "#"),))
    source: str = "map"
    text: str = ""

    @classmethod
    def load(cls, path: str | Path) -> "ColumnMap":
        """Read a map YAML; ConfigError naming the key when it is not a valid map."""
        p = Path(path)
        try:
            text = p.read_text()
            doc = yaml.safe_load(text)
        except OSError as err:
            raise ConfigError(f"map {p}: cannot be read ({err.strerror or err})") from err
        except yaml.YAMLError as err:
            raise ConfigError(f"map {p}: not valid YAML ({str(err).splitlines()[0]})") from err
        return replace(cls.from_dict(doc, str(p)), text=text)

    @classmethod
    def from_dict(cls, doc: Any, source: str = "map") -> "ColumnMap":
        cmap = _parse_map(doc, source)
        return replace(cmap, text=yaml.safe_dump(doc, sort_keys=False))

    def stream(self, name: str) -> StreamMap | None:
        return next((s for s in self.streams if s.name == name), None)

    @property
    def columns(self) -> tuple[str, ...]:
        """Every log column the map reads (time columns first)."""
        out = [self.time.column] + [s.time.column for s in self.streams if s.time]
        out += [c.column for s in self.streams for c in s.columns]
        return tuple(dict.fromkeys(out))

    @property
    def time_columns(self) -> tuple[str, ...]:
        """The time columns (the log's, then the streams' own)."""
        return tuple(dict.fromkeys([self.time.column] + [s.time.column for s in self.streams
                                                          if s.time]))


_TOP_KEYS = ("format", "table", "time", "csv", *STREAMS)
_STREAM_KEYS = ("columns", "axes", "frame_id", "topic", "time", "gravity")
_COLUMN_KEYS = ("column", "unit", "sign", "scale")
_CSV_KEYS = ("delimiter", "comment", "skiprows", "decimal")


def _bad(source: str, where: str, what: str) -> ConfigError:
    return ConfigError(f"map {source}: {where}: {what}")


def _mapping(source: str, where: str, x: Any, known: tuple[str, ...]) -> dict:
    if not isinstance(x, dict):
        raise _bad(source, where, f"must be a mapping, got {type(x).__name__}")
    for k in x:
        if k not in known:
            raise _bad(source, where, f"unknown key {k!r} (known: {', '.join(known)})")
    return x


def _parse_map(doc: Any, source: str) -> ColumnMap:
    d = _mapping(source, "top level", doc, _TOP_KEYS)
    fmt = d.get("format")
    if fmt is not None and fmt not in set(FORMATS.values()):
        raise _bad(source, "format", f"{fmt!r} is not one of csv, parquet, hdf5, mat")
    if "time" not in d:
        raise _bad(source, "top level", "no 'time' (the time column and its unit)")
    time = _parse_time(source, "time", d["time"])
    if "setpoint" not in d:
        raise _bad(source, "top level", "no 'setpoint' (the commanded DOFs' columns)")
    if "imu" not in d and "pose" not in d:
        raise _bad(source, "top level", "no output: 'imu' (the sensor's columns) or 'pose'")
    streams = tuple(_parse_stream(source, name, d[name]) for name in STREAMS if name in d)
    csv = _mapping(source, "csv", d.get("csv", {}), _CSV_KEYS)
    csv = {"comment": "#", **csv}
    table = d.get("table")
    if table is not None and not isinstance(table, str):
        raise _bad(source, "table", "must be a name or path string")
    return ColumnMap(time, streams, fmt, table, tuple(sorted(csv.items())), source)


_START_KEYS = (*lt.START_SOURCES, "format")


def _start_rule(source: str, where: str, x: dict) -> StartRule:
    x = _mapping(source, where, x, _START_KEYS)
    found = [k for k in lt.START_SOURCES if k in x]
    if len(found) != 1:
        raise _bad(source, where, "needs one of " + ", ".join(lt.START_SOURCES)
                   + " (a regular expression whose group 'start', or first group, is the time)")
    pattern = x[found[0]]
    try:
        re.compile(pattern)
    except (re.error, TypeError) as err:
        raise _bad(source, f"{where}.{found[0]}", f"{pattern!r} is not a regular expression "
                   f"({err})") from err
    fmt = x.get("format")
    if fmt is not None and not (isinstance(fmt, str) and "%" in fmt):
        raise _bad(source, f"{where}.format", f"{fmt!r} is not a strptime format (e.g. "
                   "'%Y%m%d_%H%M%S'); omit it for ISO 8601")
    return StartRule(found[0], pattern, fmt)


def _parse_time(source: str, where: str, x: Any, stream: bool = False) -> TimeSpec:
    if isinstance(x, str):
        x = {"column": x}
    t = _mapping(source, where, x, ("column", "unit", "start", "zone"))
    if not isinstance(t.get("column"), str):
        raise _bad(source, where, "needs 'column' (the time column's name)")
    unit = t.get("unit", "s")
    if unit not in TIME_UNITS_NS and unit != "datetime":
        raise _bad(source, f"{where}.unit", f"{unit!r} is not one of "
                   f"{', '.join(TIME_UNITS_NS)}, datetime")
    zone = t.get("zone", "UTC")
    try:
        tz = lt.parse_zone(zone)
    except lt.TimeTextError as err:
        raise _bad(source, f"{where}.zone", str(err)) from err
    start = t.get("start")
    spec = TimeSpec(t["column"], unit, zone=str(zone), start_given=start is not None)
    if start is None:
        return spec
    if start == "log":
        if not stream:
            raise _bad(source, f"{where}.start", "'log' is for a stream's own time column "
                       "(the log's start); here give the start itself")
        return replace(spec, follows_log=True, start_given=False)
    if isinstance(start, dict):
        if unit == "datetime":
            raise _bad(source, f"{where}.start", "a date column holds its own dates: no "
                       "start to read")
        return replace(spec, start_rule=_start_rule(source, f"{where}.start", start))
    try:
        return replace(spec, start_ns=lt.start_value_ns(start, tz))
    except lt.TimeTextError as err:
        raise _bad(source, f"{where}.start", f"{err}; give an ISO 8601 time, integer ns, "
                   "or {header: PATTERN} / {file_name: PATTERN}") from err


def _parse_stream(source: str, name: str, x: Any) -> StreamMap:
    kind, topic, frame = STREAMS[name]
    s = _mapping(source, name, x, _STREAM_KEYS)
    axes = s.get("axes", "rep103")
    if axes not in AXES:
        raise _bad(source, f"{name}.axes", f"{axes!r} is not one of {', '.join(AXES)}")
    gravity = s.get("gravity", "included")
    if kind != "imu" and "gravity" in s:
        raise _bad(source, f"{name}.gravity", "only an imu has gravity in its readings")
    if gravity not in ("included", "removed"):
        raise _bad(source, f"{name}.gravity", f"{gravity!r} is not 'included' (specific "
                   "force, as an accelerometer reads) or 'removed'")
    cols = _mapping(source, f"{name}.columns", s.get("columns"), _fields(kind))
    if not cols:
        raise _bad(source, f"{name}.columns", "names no column")
    specs = tuple(_parse_column(source, f"{name}.columns.{f}", kind, f, c)
                  for f, c in cols.items())
    if kind == "imu":
        _check_attitude(source, name, {c.field for c in specs})
    for key in ("topic", "frame_id"):
        if key in s and not (isinstance(s[key], str) and s[key]):
            raise _bad(source, f"{name}.{key}", "must be a non-empty string")
    tspec = _parse_time(source, f"{name}.time", s["time"], stream=True) if "time" in s \
        else None
    return StreamMap(name, kind, s.get("topic", topic), s.get("frame_id", frame), axes, specs,
                     tspec, gravity)


def _check_attitude(source: str, name: str, have: set) -> None:
    euler, quat = have & set(IMU_EULER), have & set(IMU_QUAT)
    if euler and quat:
        raise _bad(source, f"{name}.columns", "attitude as Euler angles or as a quaternion, "
                   "not both")
    if quat and quat != set(IMU_QUAT):
        raise _bad(source, f"{name}.columns", "a quaternion needs all of qx, qy, qz, qw")
    if not have & set(IMU_ACCEL + IMU_RATE):
        raise _bad(source, f"{name}.columns", "names no accelerometer or gyro axis")


def _parse_column(source: str, where: str, kind: str, name: str, x: Any) -> ColumnSpec:
    units = _field_units(kind, name)
    if isinstance(x, str):
        x = {"column": x}
    c = _mapping(source, where, x, _COLUMN_KEYS)
    if not isinstance(c.get("column"), str):
        raise _bad(source, where, "needs 'column' (the column's name in the log)")
    unit = c.get("unit", next(iter(units)))
    if unit not in units:
        raise _bad(source, f"{where}.unit", f"{unit!r} is not a unit of {name} "
                   f"({', '.join(units)})")
    sign = c.get("sign", 1)
    if sign not in (1, -1) or isinstance(sign, bool):
        raise _bad(source, f"{where}.sign", f"must be 1 or -1, got {sign!r}")
    scale = c.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (
            math.isfinite(scale) and scale != 0):
        raise _bad(source, f"{where}.scale", f"must be a finite non-zero number, got "
                   f"{scale!r}")
    return ColumnSpec(name, c["column"], unit, float(units[unit] * sign * scale))


__all__ = ["ColumnMap", "ColumnSpec", "TimeSpec", "StreamMap", "STREAMS", "AXES",
           "ACCEL_UNITS", "LENGTH_UNITS", "ANGLE_UNITS", "RATE_UNITS", "IMU_ACCEL", "IMU_RATE",
           "IMU_EULER", "IMU_QUAT", "POSE_MSG", "IMU_MSG"]
