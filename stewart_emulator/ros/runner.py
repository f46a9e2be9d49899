"""The in-process pipeline: real rclpy nodes on one executor, recorded to a bag.

``command_node -> emulator_node -> imu_node``, and ``recorder_node`` on every topic, all in one
process on one executor (:mod:`stewart_emulator.ros.executors`) with its own context (so tests
can run several pipelines one after another).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from rclpy.parameter import Parameter

from stewart_emulator.core.scenario import Scenario
from stewart_emulator.errors import StewartError
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.executors import ros_context
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.recorder_node import RecorderNode

#: What the pipeline records, relative to the nodes' namespace (the nodes' own names)...
RECORDED = ["stewart/setpoint", "stewart/platform/pose", "stewart/platform/twist",
            "stewart/platform/accel", "stewart/imu/data", "stewart/imu/raw", "/diagnostics"]
#: ... and the pipeline's topics as they resolve with no namespace (the interface's names).
PIPELINE_TOPICS = ["/stewart/setpoint", "/stewart/platform/pose", "/stewart/platform/twist",
                   "/stewart/platform/accel", "/stewart/imu/data"]


@dataclass(frozen=True)
class RunResult:
    bag: Path
    recorded: dict[str, int]
    wall_s: float
    emulator_stats: dict
    diagnostics: dict = field(default_factory=dict)


def _params(**kw) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in kw.items()]


def run_scenario(sc: Scenario, bag: str | Path, *, domain_id: int | None = None,
                 discovery_timeout_s: float = 10.0, progress=None,
                 namespace: str = "") -> RunResult:
    """Run ``sc`` in real time and record it to the bag directory ``bag``.

    ``progress`` (optional) is called with the fraction done about once a second.
    ``namespace`` (e.g. ``/sim2``) puts every node in it, so the topics, and the bag's names,
    are ``/sim2/stewart/...``; by default they are ``/stewart/...`` (:data:`PIPELINE_TOPICS`).
    """
    bag = Path(bag)
    ns = {"namespace": namespace} if namespace else {}
    with ros_context(domain_id) as (ctx, ex, add):
        rec = add(RecorderNode(context=ctx, **ns, parameter_overrides=_params(
            output=str(bag), topics=RECORDED)))
        emu = add(EmulatorNode(context=ctx, model=sc.model, **ns,
                               parameter_overrides=_params(rate_hz=float(sc.rate_hz))))
        add(ImuNode(context=ctx, host=sc.host, **ns, parameter_overrides=_params(
            profile=sc.imu.name, rate_hz=float(sc.imu_rate_hz), seed=int(sc.imu_seed))))
        cmd = add(CommandNode(context=ctx, signal=sc.signal, **ns, parameter_overrides=_params(
            rate_hz=float(sc.command_rate_hz), start_delay_s=float(sc.lead_s),
            wait_for_subscribers=2)))
        _wait_for_recorder(ex, rec, discovery_timeout_s)
        t_start = time.monotonic()
        t_end = None
        last_progress = 0.0
        while True:
            ex.spin_once(timeout_sec=0.005)
            now = time.monotonic()
            if cmd.finished and t_end is None:
                t_end = now + sc.tail_s
                # what the emulator went through while the signal ran (the tail's silence
                # after the last setpoint trips its watchdog by design)
                at_finish = dict(emu._diag_values())
            if t_end is not None and now >= t_end:
                break
            if progress is not None and now - last_progress > 1.0:
                last_progress = now
                progress(min(1.0, (now - t_start) / max(sc.duration_s, 1e-9)))
        wall = time.monotonic() - t_start
        stats = dict(emu._diag_values())
        rec.close()
        return RunResult(bag, dict(rec.received), wall, stats,
                         {"emulator_at_finish": at_finish if t_end is not None else stats})


def _wait_for_recorder(ex, rec: RecorderNode, timeout_s: float) -> None:
    """Spin until the recorder subscribes the platform and IMU topics (resolved names)."""
    need = {rec.resolve_topic_name(t) for t in RECORDED[1:5]}
    t0 = time.monotonic()
    while not need <= rec.subscribed:
        ex.spin_once(timeout_sec=0.01)
        if time.monotonic() - t0 > timeout_s:
            missing = ", ".join(sorted(need - rec.subscribed))
            raise StewartError(f"recorder did not see {missing} within {timeout_s:g} s")
