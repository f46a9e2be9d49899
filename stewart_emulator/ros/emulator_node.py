"""emulator_node: applies the chosen platform model to the setpoint stream at a fixed rate.

Subscribes ``/stewart/setpoint`` (PoseStamped); publishes ``/stewart/platform/{pose,twist,accel}``
for every tick of the model grid (stamps = model time), so a late timer callback publishes the
missed ticks rather than losing them.

Parameters: ``model`` (YAML path; empty = reduced model from ``fb_hz`` and ``tau_s``),
``fb_hz``, ``tau_s``, ``rate_hz`` (read-only), ``frame_id``.  Changes are validated (an invalid
value is refused with a reason) and applied without a jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.node import Node

from stewart_emulator.core.emulator import Emulator
from stewart_emulator.core.model import Model
from stewart_emulator.errors import StewartError
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, accept, declare, refuse, run_node)


@dataclass(frozen=True)
class EmulatorConfig:
    model_path: str
    fb_hz: float
    tau_s: float
    rate_hz: float
    frame_id: str

    def model(self) -> Model:
        if self.model_path:
            return Model.load(self.model_path)
        return Model.reduced(self.fb_hz, self.tau_s, name=f"reduced-fb{self.fb_hz:g}")


class EmulatorNode(Node):
    def __init__(self, name: str = "emulator_node", model: Model | None = None,
                 **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.cfg = EmulatorConfig(
            model_path=declare(self, "model", "", "model YAML path; empty: fb_hz and tau_s"),
            fb_hz=declare(self, "fb_hz", 5.0, "platform filter break frequency (Hz)",
                          lo=0.01, hi=1000.0),
            tau_s=declare(self, "tau_s", 0.035, "model delay (s)", lo=0.0, hi=10.0),
            rate_hz=declare(self, "rate_hz", 500.0, "tick rate (Hz)", read_only=True,
                            lo=1.0, hi=10000.0),
            frame_id=declare(self, "frame_id", "platform_neutral", "frame of the outputs"),
        )
        self.emulator = Emulator(model if model is not None else self.cfg.model(),
                                 self.cfg.rate_hz)
        self.rejected = {"stamp_not_newer": 0, "not_finite": 0, "bad_quaternion": 0}
        self.received = 0
        self.add_on_set_parameters_callback(self._on_set)
        self._pub_pose = self.create_publisher(PoseStamped, "/stewart/platform/pose", STREAM_QOS)
        self._pub_twist = self.create_publisher(TwistStamped, "/stewart/platform/twist",
                                                STREAM_QOS)
        self._pub_accel = self.create_publisher(AccelStamped, "/stewart/platform/accel",
                                                STREAM_QOS)
        self.create_subscription(PoseStamped, "/stewart/setpoint", self._on_setpoint, STREAM_QOS)
        self.emulator.start(self._now_s())
        self._timer = self.create_timer(1.0 / self.cfg.rate_hz, self._on_tick)
        self._diag = Diagnostics(self, "stewart_emulator: emulator_node", self._diag_values)
        self.get_logger().info(f"emulating {self.emulator.model.describe()} at "
                               f"{self.cfg.rate_hz:g} Hz")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- parameters -----------------------------------------------------------------------
    def _on_set(self, params) -> object:
        cfg = self.cfg
        changes = {p.name: p.value for p in params}
        try:
            new = EmulatorConfig(
                model_path=str(changes.get("model", cfg.model_path)),
                fb_hz=float(changes.get("fb_hz", cfg.fb_hz)),
                tau_s=float(changes.get("tau_s", cfg.tau_s)),
                rate_hz=cfg.rate_hz,
                frame_id=str(changes.get("frame_id", cfg.frame_id)))
            model = new.model()
        except (StewartError, TypeError, ValueError) as exc:
            return refuse(str(exc))
        self.cfg = new
        self.emulator.set_model(model)
        self.get_logger().info(f"model now {model.describe()}")
        return accept()

    # -- data -----------------------------------------------------------------------------
    def _on_setpoint(self, msg: PoseStamped) -> None:
        self.received += 1
        t_s, pose, qnorm = cv.msg_to_pose(msg)
        if not (math.isfinite(t_s) and np.all(np.isfinite(pose))):
            self.rejected["not_finite"] += 1
            return
        if abs(qnorm - 1.0) > 1e-3:
            self.rejected["bad_quaternion"] += 1
            return
        if not self.emulator.push_setpoint(t_s, pose):
            self.rejected["stamp_not_newer"] += 1
            return
        self._on_tick()  # ticks that waited for this input run now, not at the next timer

    def _on_tick(self) -> None:
        frame = self.cfg.frame_id
        for tick in self.emulator.advance_to(self._now_s()):
            self._pub_pose.publish(cv.pose_to_msg(tick.t_s, tick.pos, frame))
            self._pub_twist.publish(cv.twist_to_msg(tick.t_s, tick.pos, tick.vel, frame))
            self._pub_accel.publish(cv.accel_to_msg(tick.t_s, tick.pos, tick.vel, tick.acc,
                                                    frame))

    def _diag_values(self) -> dict:
        s = self.emulator.stats
        return {"rate_hz": self.cfg.rate_hz, "model": self.emulator.model.describe(),
                "ticks": s.ticks, "late_callbacks": s.late_callbacks,
                "max_catchup_ticks": s.max_catchup_ticks, "underruns": s.underruns,
                "resyncs": s.resyncs, "setpoints_received": self.received,
                **{f"rejected_{k}": v for k, v in self.rejected.items()}}


def main(args=None) -> int:
    return run_node(EmulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
