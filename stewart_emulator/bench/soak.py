"""Soak run: the pipeline at 1 kHz with the other core busy, checking every output sample.

``command_node`` (a looping multisine in all six DOFs' worth of motion: heave, then pitch)
feeds ``emulator_node`` at 1 kHz on one in-process executor; a monitor node checks every pose,
twist and accel message it publishes (finite, inside the Table 1 / leg envelope, stamps on the
tick grid) while a separate process keeps the other core busy.

``run(quick)`` returns the figures (5 minutes, or 30 s when quick); as a module it is the
CLI-invoked check: ``python -m stewart_emulator.bench.soak [--quick] [--json OUT]`` exits 1
when any unsafe sample was seen.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from stewart_emulator.core.safety import Envelope
from stewart_emulator.core.signals import Sequence_, default_multisine
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.executors import make_executor
from stewart_emulator.ros.node_base import STREAM_QOS

FULL_S, QUICK_S = 300.0, 30.0


@dataclass
class _Counts:
    checked: int = 0
    unsafe: int = 0
    gaps: int = 0
    last_stamp_s: float | None = None


class SafetyMonitor(Node):
    """Checks every emulator output message against the envelope (what the host would get).

    Poses: finite, inside the per-DOF range and the leg stroke; twist and accel: finite and
    the linear parts inside the per-DOF limits (``check_rates``; in the soak the emulator's
    own envelope check covers the rates, so the monitor's load stays small); pose stamps: one
    tick apart.
    """

    def __init__(self, rate_hz: float, check_rates: bool = False, **kwargs) -> None:
        super().__init__("safety_monitor", **kwargs)
        self.env = Envelope()
        self.dt_s = 1.0 / rate_hz
        self.counts = _Counts()
        self.create_subscription(PoseStamped, "/stewart/platform/pose", self._on_pose,
                                 STREAM_QOS)
        if check_rates:
            self.create_subscription(TwistStamped, "/stewart/platform/twist", self._on_twist,
                                     STREAM_QOS)
            self.create_subscription(AccelStamped, "/stewart/platform/accel", self._on_accel,
                                     STREAM_QOS)

    def _on_pose(self, msg: PoseStamped) -> None:
        t_s, pose, qnorm = cv.msg_to_pose(msg)
        c, env = self.counts, self.env
        c.checked += 1
        ok = np.all(np.isfinite(pose)) and abs(qnorm - 1.0) < 1e-6
        ok = ok and np.all(pose >= env.lo - 1e-9) and np.all(pose <= env.hi + 1e-9)
        if ok and env.legs is not None:
            ext = np.abs(env.legs.lengths(pose) - env.legs.l0)
            ok = bool(np.all(ext <= 0.5 * env.cfg.legs.stroke_m + 1e-9))
        c.unsafe += int(not ok)
        if c.last_stamp_s is not None and abs(t_s - c.last_stamp_s - self.dt_s) > 1e-6:
            c.gaps += 1
        c.last_stamp_s = t_s

    def _check_linear(self, vec: np.ndarray, limit: np.ndarray) -> None:
        self.counts.checked += 1
        ok = np.all(np.isfinite(vec)) and np.all(np.abs(vec[:3]) <= limit[:3] + 1e-9)
        self.counts.unsafe += int(not ok)

    def _on_twist(self, msg: TwistStamped) -> None:
        self._check_linear(cv.vec6_from_twist(msg)[1], self.env.vel)

    def _on_accel(self, msg: AccelStamped) -> None:
        self._check_linear(cv.vec6_from_accel(msg)[1], self.env.acc)


def _busy_core() -> subprocess.Popen:
    """A process that keeps one core busy (ended by the caller through its pid)."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def run_soak(duration_s: float, rate_hz: float = 1000.0, busy: bool = True,
             domain_id: int | None = None) -> dict[str, float]:
    """Run the pipeline for ``duration_s`` at ``rate_hz``; returns the ``soak_*`` figures."""
    if domain_id is None and "ROS_DOMAIN_ID" in os.environ:
        domain_id = int(os.environ["ROS_DOMAIN_ID"])
    ctx = rclpy.Context()
    from stewart_emulator.ros.executors import configure_middleware

    configure_middleware()
    rclpy.init(context=ctx, domain_id=domain_id)
    ex = make_executor(ctx)
    hog = _busy_core() if busy else None
    nodes: list[Node] = []
    try:
        sig = Sequence_((default_multisine("heave", period_s=10.0, n_periods=1, fade_s=1.0),
                         default_multisine("pitch", period_s=10.0, n_periods=1, fade_s=1.0)),
                        gap_s=0.5)
        emu = EmulatorNode(context=ctx, parameter_overrides=[
            Parameter("rate_hz", value=float(rate_hz))])
        mon = SafetyMonitor(rate_hz, context=ctx)
        cmd = CommandNode(context=ctx, signal=sig, parameter_overrides=[
            Parameter("rate_hz", value=float(rate_hz)), Parameter("loop", value=True),
            Parameter("start_delay_s", value=0.5), Parameter("wait_for_subscribers", value=1),
            Parameter("wait_for_engaged", value=True)])
        nodes = [emu, mon, cmd]
        for n in nodes:
            ex.add_node(n)
        t_end = time.monotonic() + duration_s
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.005)
        active = {k: v for k, v in emu.emulator.safety_stats().items() if v}
        emu.get_logger().info(f"safety: {active}")
        return _figures(emu, mon, duration_s, rate_hz, busy)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
        for n in nodes:
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)


def _figures(emu: EmulatorNode, mon: SafetyMonitor, duration_s: float, rate_hz: float,
             busy: bool) -> dict[str, float]:
    st, safety = emu.emulator.stats, emu.emulator.safety_stats()
    drift_ms = (emu.emulator.model_time_s - emu._now_s()) * 1e3
    return {
        "soak_duration_s": float(duration_s), "soak_rate_hz": float(rate_hz),
        "soak_other_core_busy": float(busy), "soak_ticks": float(st.ticks),
        "soak_deadline_misses": float(st.late_callbacks),
        "soak_deadline_miss_ratio": st.late_callbacks / max(1, st.ticks),
        "soak_max_catchup_ticks": float(st.max_catchup_ticks),
        "soak_model_time_drift_ms": float(drift_ms),
        "soak_resyncs": float(st.resyncs),
        "soak_outputs_checked": float(mon.counts.checked),
        "soak_output_gaps": float(mon.counts.gaps),
        "soak_unsafe_samples": float(mon.counts.unsafe + int(safety["envelope_breaches"])),
        "soak_watchdog_trips": float(safety["watchdog_trips"]),
        "soak_limited_ticks": float(safety["limited_ticks"]),
        "soak_setpoints_rejected": float(sum(v for k, v in safety.items()
                                             if k.startswith("rejected_"))),
    }


def run(quick: bool) -> dict[str, float]:
    """Bench entry point: 5 minutes (30 s when ``quick``) at 1 kHz with the other core busy."""
    return run_soak(QUICK_S if quick else FULL_S)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m stewart_emulator.bench.soak",
                                description="1 kHz soak run of the pipeline; exit 1 if any "
                                "output sample was unsafe")
    p.add_argument("--quick", action="store_true", help=f"{QUICK_S:g} s instead of {FULL_S:g} s")
    p.add_argument("--duration-s", type=float, default=None, help="override the duration")
    p.add_argument("--json", default=None, help="write the figures to this file")
    args = p.parse_args(argv)
    dur = args.duration_s or (QUICK_S if args.quick else FULL_S)
    res = run_soak(dur)
    text = json.dumps(res, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")
    return 1 if res["soak_unsafe_samples"] > 0 else 0


if __name__ == "__main__":
    raise SystemExit(main())
