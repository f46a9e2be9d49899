"""Time series records handed between layers (the bag layer hands these out, never messages)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stewart_emulator.errors import AnalysisError

NS_PER_S = 1_000_000_000


def stamp_ns_to_s(stamp_ns: np.ndarray | int) -> np.ndarray | float:
    """The one conversion from integer nanoseconds (bag/ROS boundary) to float seconds."""
    if isinstance(stamp_ns, (int, np.integer)):
        return int(stamp_ns) / NS_PER_S
    a = np.asarray(stamp_ns, dtype=np.int64)
    return (a // NS_PER_S).astype(float) + (a % NS_PER_S).astype(float) / NS_PER_S


def s_to_stamp_ns(t_s: float) -> int:
    """Float seconds to integer nanoseconds (rounded to the nearest ns)."""
    return int(round(t_s * NS_PER_S))


@dataclass(frozen=True)
class TimeSeries:
    """Samples of a vector signal.

    ``t_s`` (n,) strictly increasing stamps in seconds (the time each value holds for);
    ``values`` (n, k); ``fields`` names the k columns (e.g. ``surge, sway, ...`` for poses in
    m/rad, ``accel_x_m_s2`` ... for IMU data).
    """

    t_s: np.ndarray
    values: np.ndarray
    fields: tuple[str, ...]
    topic: str = ""

    def __post_init__(self) -> None:
        if self.values.ndim != 2 or self.values.shape[0] != self.t_s.shape[0]:
            raise AnalysisError(f"time series {self.topic}: values {self.values.shape} do not "
                                f"match {self.t_s.shape[0]} stamps")
        if self.values.shape[1] != len(self.fields):
            raise AnalysisError(f"time series {self.topic}: {len(self.fields)} field names for "
                                f"{self.values.shape[1]} columns")

    def column(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.fields.index(name)]
        except ValueError:
            raise AnalysisError(f"{self.topic or 'series'} has no field {name!r} "
                                f"(fields: {', '.join(self.fields)})") from None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def since(self, t0_s: float) -> "TimeSeries":
        """The samples stamped at or after ``t0_s`` (the whole series when all are).

        A recording's outputs before its first setpoint are not part of the measurement:
        the motion base rose from settled before it took its commander's setpoints
        (docs/operation.md), and a model's prediction starts at rest at the first setpoint.
        """
        if self.t_s.shape[0] == 0 or self.t_s[0] >= t0_s:
            return self
        return TimeSeries(self.t_s[self.t_s >= t0_s], self.values[self.t_s >= t0_s],
                          self.fields, self.topic)

    def window(self, t0_s: float, t1_s: float) -> "TimeSeries":
        m = (self.t_s >= t0_s) & (self.t_s <= t1_s)
        return TimeSeries(self.t_s[m], self.values[m], self.fields, self.topic)
