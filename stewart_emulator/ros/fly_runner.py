"""A JSBSim flight through the whole chain, in real time, recorded:
``flight_node -> cueing_node -> emulator_node -> imu_node``, ``recorder_node`` on every
stream and on the flight's data, all in one process on one executor (as
:func:`~stewart_emulator.ros.runner.run_scenario` runs a scenario), accounted the same way
(:class:`~stewart_emulator.ros.runner.RunResult`: sent, recorded, the share inside the
flight's window, the largest gap, the CPU).

The window is the flight itself: from its first state (after the hold of ``hold_s`` that
lets the washout settle on it) to its last.  The emulator engages first (the rise from
settled, 2.75 s); the flight node waits for ``engaged``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

from stewart_emulator.core.flight import Flight, FlightConfig
from stewart_emulator.core.scenario import Scenario
from stewart_emulator.ros.budget import Budget, pipeline_budget
from stewart_emulator.ros.cueing_node import CueingNode
from stewart_emulator.ros.executors import realtime_scheduling, ros_context
from stewart_emulator.ros.flight_node import FLIGHT_TOPIC, VEHICLE_TOPIC, FlightNode
from stewart_emulator.ros.runner import (
    IN_PROCESS, RECORDED, RunResult, _account, _params, _wait_for_recorder, add_chain, spin_run)

#: What a flight's run records: the pipeline's streams and the flight's own data.
FLIGHT_RECORDED = [*RECORDED, FLIGHT_TOPIC]
#: The default hold of the flight's first state before it flies (s): a third-order
#: washout (omega_b 0.4 rad/s) has settled on a sudden trimmed state within about 5 s.
HOLD_S = 5.0
#: The emulator's rise from settled to neutral before anything follows it (s).
ENGAGE_S = 2.75


@dataclass(frozen=True)
class FlightRun:
    """A flight's run: the accounting of every stream (:attr:`result`), what the flight
    node and the cueing node counted at the flight's end, and JSBSim's step cost."""

    result: RunResult
    flight: dict = field(default_factory=dict)
    cueing: dict = field(default_factory=dict)
    budget: str = ""

    def problems(self) -> list[str]:
        out = list(self.result.problems())
        if not self.flight.get("finished"):
            out.append("the flight did not finish")
        return out

    def to_json(self) -> dict:
        return {**self.result.to_json(), "problems": self.problems(),
                "fit_as_measurement": not self.problems(), "flight": self.flight,
                "cueing": self.cueing, "budget": self.budget}


def flight_step_s(cfg: FlightConfig, n: int = 120, paced: int = 24) -> tuple[float, float]:
    """JSBSim's cost of one step (s) for this flight, timed on a scratch copy from its
    start: ``(back to back over n steps, paced: each of ``paced`` more steps one period
    after the last)``.  Paced is what a real-time run pays: between steps the caches go
    cold (the C172 take-off: about 20 us back to back, 80-150 us paced at 120 Hz)."""
    f = Flight(cfg)
    t0 = time.perf_counter()
    k = 0
    while k < n and f.step():
        k += 1
    hot = (time.perf_counter() - t0) / max(k, 1)
    costs = []
    for _ in range(paced):
        time.sleep(f.dt_s)
        t0 = time.perf_counter()
        if not f.step():
            break
        costs.append(time.perf_counter() - t0)
    f.close()
    return hot, (sorted(costs)[len(costs) // 2] if costs else hot)


def flight_budget(sc: Scenario, step_s: float, flight_rate_hz: float,
                  processes: bool = False) -> Budget:
    """The pipeline's budget (:func:`pipeline_budget`, or ``processes_budget`` for one
    process per node; the cueing node in the command node's place) with the flight node's
    work added: its JSBSim step and its two message events (a timer, one sample) at its own
    rate, per emulator tick."""
    from stewart_emulator.ros.budget import processes_budget

    b = processes_budget(sc) if processes else pipeline_budget(sc)
    per_tick = flight_rate_hz / float(sc.rate_hz)
    return dataclasses.replace(b, work_s={**b.work_s, "flight": step_s * per_tick},
                               events=b.events + 2.0 * per_tick)


def run_flight(sc: Scenario, flight: FlightConfig, bag: str | Path, *, hold_s: float = HOLD_S,
               data_rate_hz: float = 20.0, domain_id: int | None = None,
               discovery_timeout_s: float = 10.0, progress=None) -> FlightRun:
    """Fly ``flight`` through ``sc``'s chain (its washout ``sc.cueing``, model, host, IMU
    and rates; the cueing node at ``sc.command_rate_hz``) in real time, recorded to
    ``bag``.  ConfigError (one line) before anything runs when the machine cannot hold
    the rates (the budget, JSBSim's step included) or the flight cannot be loaded."""
    bag = Path(bag)
    hot_s, step_s = flight_step_s(flight)
    probe = Flight(flight)
    rate_flight, planned_s = probe.rate_hz, probe.planned_duration_s
    probe.close()
    budget = flight_budget(sc, step_s, rate_flight)
    budget.check("the flight's pipeline")
    rate = float(sc.command_rate_hz)
    with ros_context(domain_id) as (ctx, ex, add):
        rec, emu, imu = add_chain(sc, ctx, add, bag, FLIGHT_RECORDED, dict(IN_PROCESS))
        cueing = add(CueingNode(context=ctx, washout=sc.cueing, **IN_PROCESS,
                                parameter_overrides=_params(rate_hz=rate)))
        fl = add(FlightNode(context=ctx, flight=flight, **IN_PROCESS,
                            parameter_overrides=_params(
                                start_delay_s=float(hold_s), wait_for_subscribers=2,
                                wait_for_engaged=True, data_rate_hz=float(data_rate_hz))))
        _wait_for_recorder(ex, rec, discovery_timeout_s)
        expected_s = ENGAGE_S + hold_s + planned_s + sc.tail_s
        at_finish: dict = {}
        cue_at_finish: dict = {}

        def on_finish():
            at_finish.update(emu._diag_values())
            cue_at_finish.update(cueing._diag_values())

        with realtime_scheduling() as scheduling:
            wall, cpu, _ = spin_run(ex, fl, sc.tail_s, expected_s, progress, on_finish,
                                    give_up_s=expected_s + 60.0)
        stats = dict(emu._diag_values())
        flight_values = fl._diag_values()
        sent = {rec.resolve_topic_name("stewart/setpoint"): cueing.loop.stats.published,
                **{rec.resolve_topic_name(f"stewart/platform/{k}"): emu.published
                   for k in ("pose", "twist", "accel")},
                **{rec.resolve_topic_name(f"stewart/imu/{k}"): n
                   for k, n in imu.published.items()},
                rec.resolve_topic_name(VEHICLE_TOPIC): fl.published,
                rec.resolve_topic_name(FLIGHT_TOPIC): fl.data_published}
        rates = {rec.resolve_topic_name(VEHICLE_TOPIC): fl.rate_hz,
                 rec.resolve_topic_name(FLIGHT_TOPIC): fl.data_rate_hz,
                 rec.resolve_topic_name("stewart/setpoint"): rate}
        window = None
        if fl.signal_start_s is not None:
            window = (fl.signal_start_s, fl.flight_end_s if fl.flight_end_s is not None
                      else fl.signal_start_s + fl.flight.model_time_s)
        data_topic = rec.resolve_topic_name(FLIGHT_TOPIC)
        rec.close()
    topics = {t: (_account_data if t == data_topic else _account)(
        bag, t, n, rec.received.get(t, 0), window,
        rates.get(t, float(sc.imu_rate_hz) if "/stewart/imu/" in t else float(sc.rate_hz)))
        for t, n in sent.items()}
    res = RunResult(bag, dict(rec.received), wall, stats,
                    {"emulator_at_finish": at_finish or stats}, topics, window, cpu,
                    scheduling)
    flight_values.update({"jsbsim_step_us_back_to_back": round(1e6 * hot_s, 2),
                          "jsbsim_step_us_paced": round(1e6 * step_s, 2),
                          "hold_s": float(hold_s), "config": flight.to_dict()})
    return FlightRun(res, flight_values, cue_at_finish or cueing._diag_values(),
                     budget.describe())


def _account_data(bag: Path, topic: str, sent: int, recorded: int,
                  window: tuple[float, float] | None, rate_hz: float) -> dict:
    """:func:`~stewart_emulator.ros.runner._account` of the flight's data (a key-value
    topic, read by :func:`~stewart_emulator.io.key_values.read_flight_data`); its window
    is closed at the end (the last state's data is stamped at the window's end)."""
    from stewart_emulator.io.info import stream_quality
    from stewart_emulator.io.key_values import read_flight_data

    out = {"sent": int(sent), "recorded": int(recorded), "rate_hz": rate_hz}
    if window is not None and recorded:
        out.update(stream_quality(read_flight_data(bag, topic).t_s, rate_hz, window[0],
                                  window[1] + 1.0 / rate_hz).to_json())
    elif window is not None:
        out.update({"in_window": 0, "expected": 1, "fraction": 0.0,
                    "max_gap_s": window[1] - window[0]})
    return out


def flight_pipeline_scenario(base: Scenario, washout, rate_hz: float | None = None
                             ) -> Scenario:
    """``base``'s model, host and IMU with ``washout`` as its cueing, at ``rate_hz`` for
    the emulator, the IMU and the cueing node (the base's rates when None)."""
    sc = dataclasses.replace(base, cueing=washout, vehicle=None, tail_s=3.0)
    if rate_hz is not None:
        sc = dataclasses.replace(sc, rate_hz=float(rate_hz), command_rate_hz=float(rate_hz),
                                 imu_rate_hz=float(rate_hz))
    return sc
