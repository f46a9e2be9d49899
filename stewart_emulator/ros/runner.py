"""The in-process pipeline: real rclpy nodes on one executor, recorded to a bag.

``command_node -> emulator_node -> imu_node``, and ``recorder_node`` on every topic, all in one
process on one executor (:mod:`stewart_emulator.ros.executors`) with its own context (so tests
can run several pipelines one after another).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from rclpy.parameter import Parameter

from stewart_emulator.core.scenario import Scenario
from stewart_emulator.errors import StewartError
from stewart_emulator.ros.budget import pipeline_budget
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.executors import realtime_scheduling, ros_context
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.recorder_node import RecorderNode

#: What the pipeline records, relative to the nodes' namespace (the nodes' own names)...
RECORDED = ["stewart/setpoint", "stewart/platform/pose", "stewart/platform/twist",
            "stewart/platform/accel", "stewart/imu/data", "stewart/imu/raw", "vehicle/imu",
            "/diagnostics", "stewart/motion_base/state"]
#: ... and the pipeline's topics as they resolve with no namespace (the interface's names).
PIPELINE_TOPICS = ["/stewart/setpoint", "/stewart/platform/pose", "/stewart/platform/twist",
                   "/stewart/platform/accel", "/stewart/imu/data"]


#: A run is a measurement only when, inside the signal's window, every recorded pipeline
#: stream holds at least this share of its messages ...
MIN_FRACTION = 0.995
#: ... no stream has a stamp gap longer than this (s; or 1.5 of its periods, for streams
#: slower than 75 Hz) ...
MAX_GAP_S = 0.020
#: ... the emulator received at least MIN_FRACTION of the setpoints sent, and its watchdog
#: never faded the output while the signal ran.


@dataclass(frozen=True)
class RunResult:
    """What a run did.

    Attributes
    ----------
    bag : the bag directory.
    recorded : messages the recorder wrote, per topic.
    wall_s : real time of the run (s).
    emulator_stats : the emulator's diagnostics values at the end.
    diagnostics : ``{"emulator_at_finish": ...}``: its values when the signal ended.
    topics : per pipeline topic ``{"sent", "recorded", "in_window", "expected", "fraction",
        "max_gap_s"}`` (the window: the signal, from its first to its last setpoint).
    window_s : ``(start, end)`` of the signal (stamps, s).
    cpu : CPU used over the signal's window, in cores, per process (``pipeline`` for the
        one process of :func:`run_scenario`, one entry per node for one process per node).
    scheduling : how the thread that spun the nodes was scheduled (real-time or normal,
        :func:`~stewart_emulator.ros.executors.realtime_scheduling`).
    machine_stalls : ``[(cpu, end_s, late_s)]``: the times a CPU of the machine itself was
        taken away (:mod:`~stewart_emulator.ros.stall_probe`; one process per node only).
    evidence : over the signal's window, what can hold a node up without taking its CPU
        (one process per node only): ``{"major_faults": {node: n}}``, the times a node waited
        for a page read from disk, and ``{"pressure_full_ms": {"io": ms, "memory": ms}}``,
        the machine's time with every runnable task waiting on I/O or memory (Linux PSI),
        and ``{"preempted": {node: n}}``, the times a node's threads were switched out while
        runnable.  A fade's problem line names what is not zero, and each node's CPU (cores)
        and preemptions.
    """

    bag: Path
    recorded: dict[str, int]
    wall_s: float
    emulator_stats: dict
    diagnostics: dict = field(default_factory=dict)
    topics: dict = field(default_factory=dict)
    window_s: tuple[float, float] | None = None
    cpu: dict = field(default_factory=dict)
    scheduling: str = ""
    machine_stalls: list = field(default_factory=list)
    evidence: dict = field(default_factory=dict)

    def problems(self) -> list[str]:
        """Why this recording is no clean measurement (empty when it is one), one line each:
        a stream that lost messages or has a gap in the signal's window, setpoints the
        emulator did not receive, a watchdog fade while the signal ran."""
        if self.window_s is None or not all(map(math.isfinite, self.window_s)):
            return ["the signal's window is unknown (the command node never started it)"]
        out = []
        for topic, q in sorted(self.topics.items()):
            if q.get("fraction", 1.0) < MIN_FRACTION:
                out.append(f"{topic} holds {100 * q['fraction']:.1f} % of its messages in the "
                           f"signal's window ({q['in_window']} of {q['expected']})")
            if q.get("max_gap_s", 0.0) > max(MAX_GAP_S, 1.5 / q.get("rate_hz", math.inf)):
                out.append(f"{topic} has a gap of {1e3 * q['max_gap_s']:.0f} ms in the "
                           f"signal's window")
        setpoint = next((t for t in self.topics if t.endswith("/stewart/setpoint")), None)
        sent = self.topics.get(setpoint, {}).get("sent") or 0
        got = int(self.emulator_stats.get("setpoints_received", 0) or 0)
        if sent and got < MIN_FRACTION * sent:
            out.append(f"the emulator received {got} of the {sent} setpoints sent "
                       f"({100 * got / sent:.1f} %)")
        e = self.emulator_stats
        times = _times(e.get("watchdog_trip_times_s", ""))
        # the evidence kept beside each trip (the newest of each list line up)
        silent, own = (_times(e.get(k, "")) for k in ("watchdog_trip_silence_ms",
                                                      "watchdog_trip_own_gap_ms"))
        trips = [(t, i) for i, t in enumerate(times)
                 if self.window_s[0] <= t <= self.window_s[1]]
        if trips:
            def why(i: int) -> str:
                a = i - (len(times) - len(silent))
                b = i - (len(times) - len(own))
                if not (0 <= a < len(silent) and 0 <= b < len(own)
                        and math.isfinite(silent[a]) and math.isfinite(own[b])):
                    return ""
                return (f": no setpoint had arrived for {silent[a]:.0f} ms, the emulator "
                        f"itself had not run for up to {own[b]:.0f} ms")
            out.append(f"the emulator's watchdog faded the output {len(trips)} time(s) while "
                       "the signal ran (setpoints late at "
                       f"{', '.join(f'{t:.2f} s{why(i)}{self._stalled(t)}' for t, i in trips)})"
                       + self._evidence_note())
        return out

    def _evidence_note(self) -> str:
        """What else held nodes up over the signal (:attr:`evidence`), '' when nothing."""
        ev = self.evidence or {}
        said = [f"{n} waited for {k} page(s) read from disk"
                for n, k in sorted((ev.get("major_faults") or {}).items()) if k > 0]
        said += [f"every task waited on {kind} for {ms:.0f} ms"
                 for kind, ms in sorted((ev.get("pressure_full_ms") or {}).items())
                 if ms >= 1.0]
        note = f"; over the signal {', '.join(said)}" if said else ""
        # the nodes' own share, for the next reader of such a line: a node that ran late
        # with its usual CPU and few preemptions waited on something other than a CPU
        pre = ev.get("preempted") or {}
        used = [f"{n} {c:.2f}" + (f" ({pre[n]} preemptions)" if n in pre else "")
                for n, c in sorted(self.cpu.items())]
        return note + (f"; the nodes used (cores) {', '.join(used)}" if used else "")

    #: A fade is the machine's when a CPU was taken away for at least this long (s) ...
    MACHINE_STALL_S = 0.2
    #: ... ending within this window around the fade's input time (s): the silence that
    #: trips the watchdog began about the wait plus its timeout (0.3-0.5 s) before it
    STALL_BEFORE_S, STALL_AFTER_S = 1.0, 0.1

    def _stalls_at(self, t_s: float) -> list:
        return [s for s in self.machine_stalls if s[2] >= self.MACHINE_STALL_S
                and t_s - self.STALL_BEFORE_S <= s[1] <= t_s + self.STALL_AFTER_S]

    def _stalled(self, t_s: float) -> str:
        seen = self._stalls_at(t_s)
        if not seen:
            return ""
        cpu, _, late = max(seen, key=lambda s: s[2])
        return f"; the machine took CPU {cpu} away for {1e3 * late:.0f} ms then"

    def machine_stalled(self) -> bool:
        """Every problem of this run is a watchdog fade while a CPU of the machine itself was
        taken away (no process on it could run, whatever its priority): a run that measures
        the machine, not the pipeline."""
        problems = self.problems()
        if not problems or len(problems) != 1 or not problems[0].startswith(
                "the emulator's watchdog faded"):
            return False
        times = _times(self.emulator_stats.get("watchdog_trip_times_s", ""))
        trips = [t for t in times if self.window_s[0] <= t <= self.window_s[1]]
        return bool(trips) and all(self._stalls_at(t) for t in trips)

    def to_json(self) -> dict:
        """``{"bag", "wall_s", "window_s", "topics": {...}, "emulator": {...},
        "problems": [...], "fit_as_measurement": bool}``."""
        return {"bag": str(self.bag), "wall_s": round(self.wall_s, 3),
                "window_s": list(self.window_s) if self.window_s else None,
                "topics": self.topics, "emulator": self.emulator_stats,
                "cpu_cores": self.cpu, "scheduling": self.scheduling,
                "problems": self.problems(), "fit_as_measurement": not self.problems(),
                "machine_stalls": [list(m) for m in self.machine_stalls],
                "evidence": self.evidence}


def _params(**kw) -> list[Parameter]:
    # no type-description service either (see IN_PROCESS)
    return [Parameter(k, value=v) for k, v in kw.items()] + [
        Parameter("start_type_description_service", value=False)]


#: The in-process pipeline is a batch run of our own nodes: their parameter and type
#: description services (7 per node) would only lengthen every wait of the one executor
#: (133 against 84 us per wake-up for four nodes, measured), so they are not started.
IN_PROCESS = {"start_parameter_services": False}


def run_scenario(sc: Scenario, bag: str | Path, *, domain_id: int | None = None,
                 discovery_timeout_s: float = 10.0, progress=None,
                 namespace: str = "") -> RunResult:
    """Run ``sc`` in real time and record it to the bag directory ``bag``.

    ``progress`` (optional) is called with the fraction done about once a second.
    ``namespace`` (e.g. ``/sim2``) puts every node in it, so the topics, and the bag's names,
    are ``/sim2/stewart/...``; by default they are ``/stewart/...`` (:data:`PIPELINE_TOPICS`).
    """
    bag = Path(bag)
    pipeline_budget(sc).check("the in-process pipeline")  # one line, before anything runs
    ns = {"namespace": namespace, **IN_PROCESS} if namespace else dict(IN_PROCESS)
    with ros_context(domain_id) as (ctx, ex, add):
        rec, emu, imu = add_chain(sc, ctx, add, bag, RECORDED, ns)
        cmd, cueing = _source(sc, ctx, add, ns)
        _wait_for_recorder(ex, rec, discovery_timeout_s)
        at_finish: dict = {}

        def on_finish():
            # what the emulator went through while the signal ran (the tail's silence after
            # the last setpoint trips its watchdog by design)
            at_finish.update(emu._diag_values())

        # this thread spins every node: real-time while the signal runs (executors.py)
        with realtime_scheduling() as scheduling:
            wall, cpu, ended = spin_run(ex, cmd, sc.tail_s, sc.duration_s, progress, on_finish)
        stats = dict(emu._diag_values())
        sent = {rec.resolve_topic_name("stewart/setpoint"): (
                    cmd.published if cueing is None else cueing.loop.stats.published),
                **{rec.resolve_topic_name(f"stewart/platform/{k}"): emu.published
                   for k in ("pose", "twist", "accel")},
                **{rec.resolve_topic_name(f"stewart/imu/{k}"): n
                   for k, n in imu.published.items()}}
        if cueing is not None:
            sent[rec.resolve_topic_name("vehicle/imu")] = cmd.published
        window = None
        if cmd.signal_start_s is not None:
            window = (cmd.signal_start_s, cmd.signal_start_s + sc.signal.duration_s)
        rec.close()
        topics = {t: _account(bag, t, n, rec.received.get(t, 0), window, _rate_hz(sc, t))
                  for t, n in sent.items()}
        return RunResult(bag, dict(rec.received), wall, stats,
                         {"emulator_at_finish": at_finish if ended else stats},
                         topics, window, cpu if ended else {}, scheduling)


def add_chain(sc: Scenario, ctx, add, bag: Path, topics, ns: dict) -> tuple:
    """The recorder (of ``topics`` into ``bag``), the emulator and the virtual IMU of
    ``sc``, added to the executor by ``add``: ``(recorder, emulator, imu)``."""
    rec = add(RecorderNode(context=ctx, **ns, parameter_overrides=_params(
        output=str(bag), topics=topics)))
    emu = add(EmulatorNode(context=ctx, model=sc.model, **ns,
                           parameter_overrides=_params(rate_hz=float(sc.rate_hz))))
    imu = add(ImuNode(context=ctx, host=sc.host, **ns, parameter_overrides=_params(
        profile=sc.imu.name, rate_hz=float(sc.imu_rate_hz), seed=int(sc.imu_seed))))
    return rec, emu, imu


def spin_run(ex, source, tail_s: float, expected_s: float, progress=None, on_finish=None,
             give_up_s: float | None = None) -> tuple[float, dict, bool]:
    """Spin ``ex`` until ``source`` (the node playing the signal or the flight: its
    ``signal_start_s`` and ``finished``) has finished and ``tail_s`` more has passed, or
    ``give_up_s`` (a source that never started or never ended).  ``on_finish()`` runs once
    when it finishes; ``progress(fraction of expected_s)`` about once a second.  Returns
    ``(wall_s, {"pipeline": cores over the signal}, finished)``."""
    t_start = time.monotonic()
    t_end = cpu0 = None
    cpu: dict = {}
    last_progress = 0.0
    while True:
        ex.spin_once(timeout_sec=0.005)
        now = time.monotonic()
        if cpu0 is None and source.signal_start_s is not None:
            cpu0 = (time.process_time(), now)
        if source.finished and t_end is None:
            t_end = now + tail_s
            if cpu0 is not None:
                cpu = {"pipeline": round((time.process_time() - cpu0[0])
                                         / max(now - cpu0[1], 1e-9), 4)}
            if on_finish is not None:
                on_finish()
        if t_end is not None and now >= t_end:
            break
        if give_up_s is not None and now - t_start > give_up_s:
            break
        if progress is not None and now - last_progress > 1.0:
            last_progress = now
            progress(min(1.0, (now - t_start) / max(expected_s, 1e-9)))
    return time.monotonic() - t_start, cpu, t_end is not None


def _source(sc: Scenario, ctx, add, ns: dict):
    """What feeds the emulator: the command node playing the scenario's signal, or -- for a
    cueing scenario -- a vehicle node playing its vehicle motion into a cueing node (the
    washout).  Returns ``(the node that plays the signal, the cueing node or None)``; both
    wait for their two readers."""
    rate = float(sc.command_rate_hz)
    if sc.cueing is None:
        return add(CommandNode(context=ctx, signal=sc.signal, **ns, parameter_overrides=_params(
            rate_hz=rate, start_delay_s=float(sc.lead_s), wait_for_subscribers=2,
        wait_for_engaged=True))), None
    from stewart_emulator.ros.cueing_node import CueingNode
    from stewart_emulator.ros.vehicle_node import VehicleNode

    cueing = add(CueingNode(context=ctx, washout=sc.cueing, **ns,
                            parameter_overrides=_params(rate_hz=rate)))
    vehicle = add(VehicleNode(sc.vehicle, context=ctx, **ns, parameter_overrides=_params(
        rate_hz=rate, start_delay_s=float(sc.lead_s), wait_for_subscribers=2,
        wait_for_engaged=True)))
    return vehicle, cueing


def _times(text) -> list[float]:
    """``"1.5,2.25"`` -> ``[1.5, 2.25]`` (a diagnostics value)."""
    return [float(v) for v in str(text).split(",") if v.strip()]


def _rate_hz(sc: Scenario, topic: str) -> float:
    """The rate a pipeline topic is published at."""
    if topic.endswith("/vehicle/imu"):
        return float(sc.command_rate_hz)
    if "/stewart/imu/" in topic:
        return float(sc.imu_rate_hz)
    if "/stewart/platform/" in topic:
        return float(sc.rate_hz)
    return float(sc.command_rate_hz)


def _account(bag: Path, topic: str, sent: int, recorded: int,
             window: tuple[float, float] | None, rate_hz: float) -> dict:
    """One stream's accounting: sent, recorded, and its quality inside ``window``."""
    from stewart_emulator.io.bag import read_topic
    from stewart_emulator.io.info import stream_quality

    out = {"sent": int(sent), "recorded": int(recorded), "rate_hz": rate_hz}
    if window is not None and recorded:
        out.update(stream_quality(read_topic(bag, topic).t_s, rate_hz, *window).to_json())
    elif window is not None:
        out.update({"in_window": 0, "expected": 1, "fraction": 0.0,
                    "max_gap_s": window[1] - window[0]})
    return out


def _wait_for_recorder(ex, rec: RecorderNode, timeout_s: float) -> None:
    """Spin until the recorder subscribes the platform and IMU topics (resolved names) and
    has matched their publishers (under load, matching can lag the subscription)."""
    need = {rec.resolve_topic_name(t) for t in RECORDED[1:5]}
    t0 = time.monotonic()
    while not (need <= rec.subscribed and all(rec.publisher_count(t) for t in need)):
        ex.spin_once(timeout_sec=0.01)
        if time.monotonic() - t0 > timeout_s:
            missing = ", ".join(sorted(need - rec.subscribed))
            raise StewartError(f"recorder did not see {missing} within {timeout_s:g} s")
