"""The OMCT on the real pipeline: per test group, ``vehicle -> cueing_node -> emulator_node ->
imu_node`` and a ``recorder_node``, real rclpy nodes on one executor
(:func:`stewart_emulator.ros.executors.ros_context`, as ``ros/runner.py`` composes them).

Each group runs in its own namespace (``/omct_rotation``, ``/omct_translation``) and is
recorded to its own bag; groups run at once (``concurrent``) or one after the other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from stewart_emulator.analysis.omct import OmctPlan
from stewart_emulator.core.cueing import WashoutConfig
from stewart_emulator.core.scenario import Scenario
from stewart_emulator.errors import StewartError
from stewart_emulator.ros.cueing_node import CueingNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.executors import ros_context
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.node_base import STREAM_QOS
from stewart_emulator.ros.recorder_node import RecorderNode
from stewart_emulator.ros.vehicle_node import VehicleNode

#: Slack for a shared machine.  The stamps, not the arrival times, carry the timing, so a
#: test signal can run late without harm as long as no node holds a value for want of its
#: input: the cueing node waits for late vehicle samples (up to CUEING_TIMEOUT_S), the
#: emulator for late setpoints (max_input_wait_s, its largest), the IMU computes its samples
#: IMU_LAG_S behind the clock; the watchdog and the stale-stamp guard are widened to match.
#: The cueing node runs no further behind than its input (lag 0): the emulator evaluates its
#: input at t - tau by cubic interpolation, which needs setpoints beyond t - tau; stamps
#: lagging the clock by more than tau would leave it holding the newest one.
CUEING_LAG_S = 0.0
CUEING_TIMEOUT_S = 5.0
EMULATOR_SLACK = {"watchdog_timeout_s": 5.0, "stamp_stale_s": 60.0, "max_input_wait_s": 1.0}
IMU_LAG_S = 0.75
#: What each group records (relative to its namespace).
RECORDED = ["vehicle/imu", "stewart/setpoint", "stewart/platform/pose", "stewart/imu/data",
            "/diagnostics"]


@dataclass(frozen=True)
class GroupRun:
    """One group's recording: its bag, namespace, the stamp of the motion's t = 0, and what
    the nodes counted at the end."""

    group: str
    bag: Path
    namespace: str
    start_s: float
    counters: dict = field(default_factory=dict)
    wall_s: float = 0.0


def _params(**kw) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in kw.items()]


def namespace_of(group: str) -> str:
    return f"/omct_{group}"


class _Watch(Node):
    """The newest cabin IMU stamp seen in a namespace: the run ends by stamps, not by wall
    time, so that nothing still queued in the executor is cut off when the bag closes."""

    def __init__(self, ctx, ns: str) -> None:
        super().__init__("omct_watch", context=ctx, namespace=ns)
        self.newest_s = -float("inf")
        self.create_subscription(Imu, "stewart/imu/data", self._on, STREAM_QOS)

    def _on(self, m: Imu) -> None:
        self.newest_s = max(self.newest_s, cv.time_to_s(m.header.stamp))


def _build(add, ctx, group: str, sc: Scenario, washout: WashoutConfig, plan: OmctPlan,
           bag: Path) -> dict:
    ns = namespace_of(group)
    nodes = {"watch": add(_Watch(ctx, ns))}
    nodes["rec"] = add(RecorderNode(context=ctx, namespace=ns, parameter_overrides=_params(
        output=str(bag), topics=RECORDED, compression="none")))
    nodes["emu"] = add(EmulatorNode(context=ctx, model=sc.model, namespace=ns,
                                    parameter_overrides=_params(
                                        rate_hz=float(sc.rate_hz), **EMULATOR_SLACK)))
    nodes["imu"] = add(ImuNode(context=ctx, host=sc.host, namespace=ns,
                               parameter_overrides=_params(
                                   profile=sc.imu.name, rate_hz=float(sc.imu_rate_hz),
                                   seed=int(sc.imu_seed), input_lag_s=IMU_LAG_S)))
    nodes["cue"] = add(CueingNode(context=ctx, washout=washout, namespace=ns,
                                  parameter_overrides=_params(
                                      rate_hz=float(sc.rate_hz), input_lag_s=CUEING_LAG_S,
                                      input_timeout_s=CUEING_TIMEOUT_S)))
    nodes["veh"] = add(VehicleNode(plan.motion(group), context=ctx, namespace=ns,
                                   parameter_overrides=_params(
                                       rate_hz=float(sc.command_rate_hz),
                                       start_delay_s=float(sc.lead_s),
                                       wait_for_subscribers=2, wait_for_engaged=True)))
    return nodes


def _wait_subscribed(ex, recs: Sequence[RecorderNode], timeout_s: float) -> None:
    t0 = time.monotonic()
    need = [{r.resolve_topic_name(t) for t in RECORDED[:4]} for r in recs]
    while not all(n <= r.subscribed for n, r in zip(need, recs)):
        ex.spin_once(timeout_sec=0.01)
        if time.monotonic() - t0 > timeout_s:
            raise StewartError(f"the OMCT recorders did not see their topics within "
                               f"{timeout_s:g} s")


def counters(nodes: dict) -> dict:
    """What the cueing and emulator nodes counted so far (numbers only)."""
    return {**{f"cueing.{k}": v for k, v in nodes["cue"]._diag_values().items()
               if isinstance(v, (int, float))},
            **{f"emulator.{k}": v for k, v in nodes["emu"]._diag_values().items()
               if isinstance(v, (int, float))}}


def starved(c: dict) -> str:
    """Why a group's run is no clean measurement ('' when it is one), from its counters at
    the end of the motion: the emulator's watchdog faded, or the cueing node ran out of
    vehicle samples (the process was starved of CPU)."""
    if c.get("emulator.watchdog_trips", 0):
        return f"the emulator's watchdog faded the output {c['emulator.watchdog_trips']} time(s)"
    if c.get("cueing.stale_ticks", 0):
        return f"the cueing node went {c['cueing.stale_ticks']} ticks without vehicle samples"
    if c.get("emulator.underruns", 0):
        return f"the emulator held its input {c['emulator.underruns']} ticks (setpoints late)"
    if c.get("emulator.limited_ticks", 0):
        return f"the emulator's envelope limited {c['emulator.limited_ticks']} ticks"
    return ""


def _spin_groups(ex, built: dict, tail_s: float, progress, total_s: float,
                 drain_timeout_s: float = 30.0) -> dict:
    """Spin until every vehicle has finished and the cabin IMU stamps have passed the end of
    the motion by ``tail_s``; returns wall times (the counters at each motion's end are
    kept in ``built[group]["at_finish"]``)."""
    t_start = time.monotonic()
    done: dict = {}
    last = 0.0
    while len(done) < len(built):
        ex.spin_once(timeout_sec=0.005)
        now = time.monotonic()
        for g, nodes in built.items():
            veh = nodes["veh"]
            if "at_finish" not in nodes and veh.finished:
                nodes["at_finish"] = counters(nodes)
                nodes["finished_wall"] = now
                veh.stop()  # no more samples: what was sent can be counted in the bag
            if g in done or "at_finish" not in nodes:
                continue
            end_s = veh.signal_start_s + veh.motion.duration_s + tail_s
            vehicle_topic = nodes["rec"].resolve_topic_name("vehicle/imu")
            if (nodes["watch"].newest_s >= end_s
                    and nodes["rec"].received.get(vehicle_topic, 0) >= veh.published):
                done[g] = now - t_start
            elif now - nodes["finished_wall"] > drain_timeout_s:
                raise StewartError(f"OMCT group {g}: the cabin IMU did not reach the end of "
                                   f"the motion within {drain_timeout_s:g} s")
        if progress is not None and now - last > 1.0:
            last = now
            progress(min(1.0, (now - t_start) / max(total_s, 1e-9)))
    return done


def run_omct(sc: Scenario, washout: WashoutConfig, plan: OmctPlan, out_dir: str | Path,
             groups: Sequence[str] = ("rotation", "translation"), concurrent: bool = True,
             domain_id: int | None = None, discovery_timeout_s: float = 10.0,
             progress: Callable[[float], None] | None = None) -> list[GroupRun]:
    """Run the plan's groups on the pipeline of ``sc`` (model, host, IMU, rates) with the
    washout ``washout``; bags ``OUT/bag_<group>``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    batches = [list(groups)] if concurrent else [[g] for g in groups]
    runs: list[GroupRun] = []
    for batch in batches:
        with ros_context(domain_id) as (ctx, ex, add):
            built = {g: _build(add, ctx, g, sc, washout, plan, out / f"bag_{g}") for g in batch}
            _wait_subscribed(ex, [b["rec"] for b in built.values()], discovery_timeout_s)
            total = sc.lead_s + max(plan.duration_s(g) for g in batch) + sc.tail_s
            walls = _spin_groups(ex, built, sc.tail_s, progress, total)
            for g, nodes in built.items():
                nodes["rec"].close()
                runs.append(GroupRun(g, out / f"bag_{g}", namespace_of(g),
                                     float(nodes["veh"].signal_start_s), nodes["at_finish"],
                                     walls[g]))
    return runs
