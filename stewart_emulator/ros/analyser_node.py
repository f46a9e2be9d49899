"""analyser_node: live describing functions while a test runs, a report when it ends.

Subscribes the setpoint (``input_topic``, PoseStamped, default ``stewart/setpoint``) and the
measured output (``output_topic``; ``output_type`` ``imu`` -> sensor_msgs/Imu, default
``stewart/imu/data``, or ``pose`` -> PoseStamped).  Relative names resolve in the node's
namespace (``/stewart/...`` with none).  Every ``update_s`` it runs the offline
analysis (:func:`stewart_emulator.analysis.report.run_analysis`, the same code as
``stewart-emulator analyse``) on the latest ``window_periods`` whole periods and publishes

* ``stewart/analysis/describing_function`` (std_msgs/String): the ``analyse --json``
  document of the window (dof, lines with 95% intervals and coherence, fits, noise ratio,
  criterion) plus ``"window": {"t0_s", "t1_s"}``;
* a status on ``/diagnostics`` (periods seen, delay estimate, last error).

On shutdown, when ``report_dir`` is set, the whole recording is analysed once more and an HTML
report plus ``analysis.json`` are written there.

Parameters: ``dof`` ("" = the most excited), ``period_s`` (0 = found from the input),
``fb_hz`` (0 = fitted), ``window_periods`` (3), ``update_s`` (5), ``buffer_s`` (900),
``report_dir`` ("").
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import ConfigError, StewartError
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, Param, accept, declare_all, refuse, run_node)

DF_TOPIC = "stewart/analysis/describing_function"
PARAMS = (
    Param("input_topic", "stewart/setpoint", "setpoint topic", read_only=True),
    Param("output_topic", "stewart/imu/data", "measured output topic", read_only=True),
    Param("output_type", "imu", "imu or pose", read_only=True),
    Param("dof", "", "DOF to analyse ('' = the most excited)"),
    Param("period_s", 0.0, "test period (s), 0 = from the input", lo=0.0, hi=3600.0),
    Param("fb_hz", 0.0, "fb held in the delay fit, 0 = fitted", lo=0.0, hi=1000.0),
    Param("window_periods", 3, "whole periods per window", lo=1, hi=1000),
    Param("update_s", 5.0, "analysis interval (s)", read_only=True, lo=0.1, hi=3600.0),
    Param("buffer_s", 900.0, "history kept (s)", read_only=True, lo=1.0, hi=86400.0),
    Param("report_dir", "", "report written on shutdown ('' = none)", read_only=True),
)
IMU_FIELDS = ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2", "rate_x_rad_s", "rate_y_rad_s",
              "rate_z_rad_s", "qx", "qy", "qz", "qw")


def imu_row(msg: Imu) -> tuple[float, list[float]]:
    """Stamp (s) and the :data:`IMU_FIELDS` values of an Imu message."""
    a, w, q = msg.linear_acceleration, msg.angular_velocity, msg.orientation
    return cv.time_to_s(msg.header.stamp), [a.x, a.y, a.z, w.x, w.y, w.z, q.x, q.y, q.z, q.w]


class _Buffer:
    """Samples of one topic, kept for ``keep_s`` seconds."""

    def __init__(self, fields: tuple[str, ...], topic: str, keep_s: float) -> None:
        self.fields, self.topic, self.keep_s = fields, topic, keep_s
        self.t: list[float] = []
        self.rows: list[list[float]] = []

    def add(self, t_s: float, row) -> None:
        self.t.append(t_s)
        self.rows.append(list(row))
        if self.t[-1] - self.t[0] > 1.2 * self.keep_s:
            cut = int(np.searchsorted(np.asarray(self.t), self.t[-1] - self.keep_s))
            del self.t[:cut], self.rows[:cut]

    def series(self, t0_s: float | None = None) -> TimeSeries:
        t = np.asarray(self.t, dtype=float)
        v = np.asarray(self.rows, dtype=float).reshape(len(self.t), len(self.fields))
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        if t0_s is not None:
            m = t >= t0_s
            t, v = t[m], v[m]
        return TimeSeries(t, v, self.fields, self.topic)


class AnalyserNode(Node):
    EXECUTABLE = "analyser_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "analyser_node", **kwargs) -> None:
        super().__init__(name, **kwargs)
        v = declare_all(self, PARAMS)
        self.output_type, self.dof = v["output_type"], v["dof"]
        self.period_s, self.fb_hz = v["period_s"], v["fb_hz"]
        self.window_periods, self.update_s = v["window_periods"], v["update_s"]
        self.report_dir, keep = v["report_dir"], v["buffer_s"]
        self._check()
        self.input_topic = self.resolve_topic_name(v["input_topic"])
        self.output_topic = self.resolve_topic_name(v["output_topic"])
        self._in = _Buffer(DOFS, self.input_topic, keep)
        self.create_subscription(PoseStamped, self.input_topic, self._on_input, STREAM_QOS)
        self._out = self._subscribe_output(keep)
        self._pub = self.create_publisher(String, DF_TOPIC, 10)
        self.updates, self.last_doc, self.last_error = 0, None, ""
        self._found_period = 0.0
        self._timer = self.create_timer(self.update_s, self.update)
        self._diag = Diagnostics(self, self._status)
        self.add_on_set_parameters_callback(self._on_set)
        self.get_logger().info(
            f"analysing {self.output_topic} ({self.output_type}) over {self.input_topic}, "
            f"dof {self.dof or 'most excited'}, every {self.update_s:g} s on "
            f"{self.window_periods} periods -> {self._pub.topic_name}"
            + (f"; report to {self.report_dir} at stop" if self.report_dir else ""))

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        return (f"{len(self._in.t)} input and {len(self._out.t)} output samples held, "
                f"{self.updates} live updates published"
                + (f"; last: {self.last_error}" if self.last_error else ""))

    def _check(self) -> None:
        if self.output_type not in ("imu", "pose"):
            raise ConfigError(f"output_type must be imu or pose, got {self.output_type!r}")
        if self.dof and self.dof not in DOFS:
            raise ConfigError(f"dof must be one of {', '.join(DOFS)} or '', got {self.dof!r}")

    def _on_set(self, params):
        for p in params:
            if p.name == "dof" and p.value and p.value not in DOFS:
                return refuse(f"dof must be one of {', '.join(DOFS)} or ''")
        for p in params:
            if p.name in ("dof", "period_s", "fb_hz", "window_periods"):
                setattr(self, p.name, p.value)
        return accept()

    def _subscribe_output(self, keep: float) -> _Buffer:
        if self.output_type == "imu":
            buf = _Buffer(IMU_FIELDS, self.output_topic, keep)
            self.create_subscription(Imu, self.output_topic,
                                     lambda m: buf.add(*imu_row(m)), STREAM_QOS)
        else:
            buf = _Buffer(DOFS, self.output_topic, keep)
            self.create_subscription(PoseStamped, self.output_topic,
                                     lambda m: buf.add(*cv.msg_to_pose(m)[:2]), STREAM_QOS)
        return buf

    def _on_input(self, msg: PoseStamped) -> None:
        t_s, pose, _ = cv.msg_to_pose(msg)
        self._in.add(t_s, pose)

    # -- analysis ---------------------------------------------------------------------------
    def analyse(self, whole: bool = False):
        """Run the offline analysis on the window (or everything); returns the result."""
        from stewart_emulator.analysis.describing import dof_signal, most_excited_dof
        from stewart_emulator.analysis.report import run_analysis

        period = self.period_s or self._found_period
        t0 = None
        if period and not whole and self._in.t:
            t0 = self._in.t[-1] - (self.window_periods + 1.0) * period
        inp, out = self._in.series(t0), self._out.series(t0)
        dof = self.dof or most_excited_dof(inp)
        t_in, x_in, d_in = dof_signal(inp, dof)
        t_out, x_out, d_out = dof_signal(out, dof)
        res = run_analysis((t_in, x_in), (t_out, x_out), dof, d_in, d_out,
                           fb_hz=self.fb_hz or None, criterion=self._criterion(),
                           period_s=period or None,
                           meta={"input_topic": self.input_topic,
                                 "output_topic": self.output_topic,
                                 "input_domain": d_in, "output_domain": d_out},
                           title=f"{dof}: {self.output_topic} over {self.input_topic} (live)")
        self._found_period = res.df.period_s
        return res

    def _criterion(self):
        from stewart_emulator.analysis.criterion import load_criterion

        if not hasattr(self, "_crit"):
            self._crit = load_criterion()
        return self._crit

    def update(self) -> None:
        """One live update: analyse the window, publish the JSON document."""
        if len(self._in.t) < 32 or len(self._out.t) < 32:
            return
        try:
            res = self.analyse()
        except StewartError as exc:  # not enough data yet, or not a periodic test
            self.last_error = str(exc)
            return
        doc = res.to_json()
        t0 = float(res.df.extra["t0_s"])
        doc["window"] = {"t0_s": t0, "t1_s": t0 + res.df.n_periods * res.df.period_s}
        self.last_doc, self.last_error = doc, ""
        self.updates += 1
        self._pub.publish(String(data=json.dumps(doc)))

    def _status(self) -> dict:
        d = {"updates": self.updates, "input_samples": len(self._in.t),
             "output_samples": len(self._out.t), "last_error": self.last_error}
        if self.last_doc:
            from stewart_emulator.analysis.report import delay_fit_of

            fit = delay_fit_of(self.last_doc["fits"]) or {}
            d.update(dof=self.last_doc["dof"], periods=self.last_doc["n_periods"])
            if "tau_s" in fit:
                d.update(tau_ms=round(1e3 * fit["tau_s"], 2), fb_hz=fit.get("fb_hz"))
        return d

    def close(self) -> None:
        """Write the final report (whole recording) when ``report_dir`` is set."""
        if not self.report_dir or getattr(self, "_closed", False):
            return
        self._closed = True
        from stewart_emulator.analysis.report import write_report

        try:
            res = self.analyse(whole=True)
        except StewartError as exc:
            self.get_logger().warning(f"no report: {exc}")
            return
        d = Path(self.report_dir)
        write_report(res, d)
        (d / "analysis.json").write_text(json.dumps(res.to_json(), indent=2) + "\n")
        self.get_logger().info(f"report written to {d / 'index.html'}")


def main(args=None) -> int:
    return run_node(AnalyserNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
