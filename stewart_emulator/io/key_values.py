"""Key-value topics of a bag (``diagnostic_msgs/DiagnosticArray``): the nodes'
``/diagnostics`` and a flight's own data (``vehicle/flight``, ``ros/flight_node.py``), as
stamped records per status name, and as numeric time series.

Each message's statuses are read through rosbags' type store (these messages are small and
few: a status a second per node, a flight's data at 20 Hz).  Stamps are ``header.stamp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stewart_emulator.core.series import TimeSeries, stamp_ns_to_s
from stewart_emulator.errors import BagFormatError

DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"


@dataclass(frozen=True)
class KeyValueSeries:
    """One status name's records in stamp order: ``t_s`` (n,) and ``values`` (n dicts of
    str -> str), plus each record's status ``message``."""

    name: str
    t_s: np.ndarray
    values: tuple[dict, ...]
    messages: tuple[str, ...]

    def numeric(self, topic: str = "") -> TimeSeries:
        """The keys every record holds as numbers, as a :class:`TimeSeries` (a value that is
        no number reads NaN); stamps repeated or out of order are dropped."""
        keys = [k for k in self.values[0] if all(_is_number(v.get(k)) for v in self.values)] \
            if self.values else []
        if not keys:
            raise BagFormatError(f"{topic or self.name}: no numeric key in its records")
        vals = np.array([[float(v[k]) for k in keys] for v in self.values], dtype=float)
        order = np.argsort(self.t_s, kind="stable")
        t, vals = self.t_s[order], vals[order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        return TimeSeries(t[keep], vals[keep], tuple(keys), topic or self.name)

    def last_before(self, t_s: float) -> dict | None:
        """The newest record stamped at or before ``t_s`` (None if there is none)."""
        idx = np.nonzero(self.t_s <= t_s)[0]
        return dict(self.values[idx[-1]]) if idx.size else None


def _is_number(text) -> bool:
    if text is None:
        return False
    try:
        return not math.isnan(float(text)) or text.strip().lower() == "nan"
    except (TypeError, ValueError):
        return False


def read_key_values(path: str | Path, topic: str) -> dict[str, KeyValueSeries]:
    """Every status of a DiagnosticArray topic, per status name; BagFormatError when the
    topic is missing or of another type."""
    from stewart_emulator.io.bag import read_raw

    raws = read_raw(path, [topic])
    if topic not in raws:
        raise BagFormatError(f"bag {path} has no topic {topic}")
    return key_values_from_raw(raws[topic], topic)


def key_values_from_raw(raw, topic: str) -> dict[str, KeyValueSeries]:
    """:func:`read_key_values` of a topic already read (a :class:`~stewart_emulator.io.raw.
    RawTopic`, with other topics of the same bag)."""
    from stewart_emulator.io.bag import _typestore

    if raw.msgtype != DIAGNOSTIC_ARRAY or raw.ros1 is not None:
        raise BagFormatError(f"topic {topic} has type {raw.msgtype}, not {DIAGNOSTIC_ARRAY}")
    store = _typestore()
    per: dict[str, list] = {}
    for k, data in enumerate(raw.data):
        try:
            msg = store.deserialize_cdr(data, raw.msgtype)
        except Exception as err:  # noqa: BLE001  (rosbags raises several kinds)
            raise BagFormatError(f"topic {topic}: message {k} is not a valid "
                                 f"{raw.msgtype}") from err
        t = stamp_ns_to_s(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        for st in msg.status:
            per.setdefault(st.name, []).append(
                (t, {kv.key: kv.value for kv in st.values}, st.message))
    out = {}
    for name, rows in per.items():
        rows.sort(key=lambda r: r[0])
        out[name] = KeyValueSeries(name, np.array([r[0] for r in rows], dtype=float),
                                   tuple(r[1] for r in rows), tuple(r[2] for r in rows))
    return out


def read_flight_data(path: str | Path, topic: str = "/vehicle/flight",
                     status: str = "flight") -> TimeSeries:
    """A flight's own data (``flight_node``'s ``vehicle/flight``) as a time series of its
    numeric keys (altitude_msl_m, airspeed_cas_m_s, ..., ``core/flight.FLIGHT_DATA``)."""
    series = read_key_values(path, topic)
    if status not in series:
        raise BagFormatError(f"topic {topic} has no status named {status!r} (has "
                             f"{', '.join(sorted(series)) or 'none'})")
    return series[status].numeric(topic)
