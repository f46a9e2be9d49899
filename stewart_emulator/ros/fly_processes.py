"""A JSBSim flight through the chain with one process per node, as ``ros2 run`` starts them:
``recorder_node``, ``emulator_node``, ``imu_node``, ``cueing_node``, then -- once the
recorder and the IMU have matched every stream they take -- ``flight_node`` (which waits for
its two readers and for ``engaged``).  Followed on ``/diagnostics`` (every node publishes
its final counts there when it stops), stopped with SIGINT after the flight and the tail,
and accounted exactly as the in-process flight (:mod:`stewart_emulator.ros.fly_runner`).

Each node runs as ``python -m stewart_emulator.ros.<node>`` on this interpreter with this
package on its path, so the processes run the code this process runs.  Node logs, the
model, host and washout files go to ``BAG.nodes/``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import yaml

import stewart_emulator
from stewart_emulator.core.flight import Flight, FlightConfig
from stewart_emulator.core.scenario import Scenario
from stewart_emulator.errors import StewartError
from stewart_emulator.ros.executors import MIDDLEWARE_ENV
from stewart_emulator.ros.fly_runner import (
    ENGAGE_S, FLIGHT_RECORDED, HOLD_S, FlightRun, _account_data, flight_budget, flight_step_s)
from stewart_emulator.ros.processes import (
    MATCHED, _Watch, _int, _last_line, _number, kill_left, process_cpu_s, stop_in_order)
from stewart_emulator.ros.runner import RunResult, _account

NODES = ("recorder_node", "emulator_node", "imu_node", "cueing_node", "flight_node")


def _p(**kw) -> list[str]:
    return [a for k, v in kw.items() for a in ("-p", f"{k}:={v}")]


def _args(sc: Scenario, flight: FlightConfig, bag: Path, work: Path, hold_s: float,
          data_rate_hz: float) -> dict[str, list[str]]:
    model, host, cueing = work / "model.yaml", work / "host.yaml", work / "cueing.yaml"
    sc.model.save(model)
    sc.host.save(host)
    cueing.write_text(yaml.safe_dump(sc.cueing.to_dict(), sort_keys=False))
    f = {**flight.to_dict(), "properties": flight.properties_text()}
    flight_args = _p(**{k: (repr(v) if isinstance(v, str) else float(v)) for k, v in f.items()
                        if v not in ("", 0.0)})
    return {
        "recorder_node": _p(output=str(bag), topics="[" + ",".join(FLIGHT_RECORDED) + "]"),
        "emulator_node": _p(model=str(model), rate_hz=float(sc.rate_hz)),
        "imu_node": _p(host=str(host), profile=sc.imu.name, rate_hz=float(sc.imu_rate_hz),
                       seed=int(sc.imu_seed)),
        "cueing_node": _p(preset=str(cueing), rate_hz=float(sc.command_rate_hz)),
        "flight_node": flight_args + _p(start_delay_s=float(hold_s), wait_for_subscribers=2,
                                        wait_for_engaged="true",
                                        data_rate_hz=float(data_rate_hz)),
    }


def _env(domain_id: int | None) -> dict:
    env = {**MIDDLEWARE_ENV, **os.environ}
    root = str(Path(stewart_emulator.__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                else "")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


def run_flight_processes(sc: Scenario, flight: FlightConfig, bag: str | Path, *,
                         hold_s: float = HOLD_S, data_rate_hz: float = 20.0,
                         domain_id: int | None = None, discovery_timeout_s: float = 60.0,
                         progress=None) -> FlightRun:
    """:func:`~stewart_emulator.ros.fly_runner.run_flight` with one process per node."""
    bag = Path(bag)
    hot_s, step_s = flight_step_s(flight)
    probe = Flight(flight)
    rate_flight = probe.rate_hz
    probe.close()
    budget = flight_budget(sc, step_s, rate_flight, processes=True)
    budget.check("the flight's pipeline with one process per node")
    work = bag.parent / f"{bag.name}.nodes"
    work.mkdir(parents=True, exist_ok=True)
    args = _args(sc, flight, bag, work, hold_s, data_rate_hz)
    env = _env(domain_id)
    watch = _FlightWatch(domain_id if domain_id is not None else
                         int(env["ROS_DOMAIN_ID"]) if "ROS_DOMAIN_ID" in env else None)
    procs: dict[str, subprocess.Popen] = {}

    def start(name):
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", f"stewart_emulator.ros.{name}", "--ros-args", *args[name]],
            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=open(work / f"{name}.log", "w"))
    try:
        for name in NODES[:-1]:
            start(name)
        t_start = time.monotonic()
        _wait(watch, procs, work, discovery_timeout_s, "the pipeline's streams to match",
              lambda: all(int(watch.get(n, k, "0") or 0) >= 1 for n, k in MATCHED))
        start("flight_node")
        _wait(watch, procs, work, discovery_timeout_s + ENGAGE_S, "the flight to start",
              lambda: watch.get("flight_node", "signal_start_s", "None") not in ("None", None))
        cpu0, t0 = {n: process_cpu_s(p.pid) for n, p in procs.items()}, time.monotonic()
        planned = float(watch.get("flight_node", "planned_duration_s", "0") or 0)
        _wait(watch, procs, work, hold_s + planned + 30.0, "the flight to end",
              lambda: watch.get("flight_node", "finished") == "True", progress,
              (t_start, ENGAGE_S + hold_s + planned))
        at_finish = {n: dict(watch.values.get(n, {})) for n in ("emulator_node", "cueing_node")}
        cpu1, t1 = {n: process_cpu_s(p.pid) for n, p in procs.items()}, time.monotonic()
        watch.spin_for(sc.tail_s)
        stop_in_order(procs, watch, work, ("flight_node", "cueing_node", "imu_node",
                                           "emulator_node", "recorder_node"))
        wall = time.monotonic() - t_start
    finally:
        kill_left(procs, watch)
    cpu = {n: round((cpu1[n] - cpu0[n]) / max(t1 - t0, 1e-9), 4) for n in cpu0}
    return _result(sc, bag, watch, at_finish, wall, cpu, (hot_s, step_s), hold_s, flight,
                   budget.describe())


class _FlightWatch(_Watch):
    """The scenario runner's watch, keeping our five nodes' statuses, and each status's
    stamp with its counters (:meth:`counter_at`)."""

    def __init__(self, domain_id) -> None:
        self.history: dict[str, list] = {}
        super().__init__(domain_id)

    def _on_diag(self, msg) -> None:
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        for st in msg.status:
            name = st.name.removeprefix("stewart_emulator: ")
            if name in NODES:
                self.values[name] = {kv.key: kv.value for kv in st.values}
                self.history.setdefault(name, []).append((t, self.values[name]))

    def counter_at(self, node: str, key: str, t_s: float) -> float | None:
        """A node's counter at ``t_s``, interpolated between the statuses around it (they
        come once a second; a counter that grows at a steady rate is read to a message or
        two); None when no status brackets ``t_s``."""
        pts = [(t, float(v[key])) for t, v in self.history.get(node, []) if key in v]
        for (ta, a), (tb, b) in zip(pts, pts[1:]):
            if ta <= t_s <= tb and tb > ta:
                return a + (b - a) * (t_s - ta) / (tb - ta)
        return None


def _wait(watch, procs, work: Path, timeout_s: float, what: str, done, progress=None,
          plan: tuple[float, float] | None = None) -> None:
    end = time.monotonic() + timeout_s
    while not done():
        for name, p in procs.items():
            if p.poll() is not None:
                raise StewartError(f"{name} exited with code {p.returncode} while waiting for "
                                   f"{what}: " + _last_line(work / f"{name}.log"))
        if time.monotonic() > end:
            raise StewartError(f"timed out after {timeout_s:g} s waiting for {what}")
        watch.spin_for(0.05)
        if progress is not None and plan is not None:
            progress(min(1.0, (time.monotonic() - plan[0]) / max(plan[1], 1e-9)))


def _result(sc: Scenario, bag: Path, watch: _Watch, at_finish: dict, wall: float, cpu: dict,
            cost: tuple[float, float], hold_s: float, flight: FlightConfig,
            budget: str) -> FlightRun:
    v = {n: watch.values.get(n, {}) for n in NODES}
    fl, rec = v["flight_node"], v["recorder_node"]
    start = float(fl.get("signal_start_s", "nan"))
    end = float(fl.get("flight_end_s", "nan"))
    window = (start, end)
    rate_flight = float(fl.get("rate_hz", "120"))
    data_rate = rate_flight / max(1, round(rate_flight / 20.0))
    sent = {"/stewart/setpoint": _int(v["cueing_node"], "published"),
            **{f"/stewart/platform/{k}": _int(v["emulator_node"], "published_per_topic")
               for k in ("pose", "twist", "accel")},
            "/stewart/imu/data": _int(v["imu_node"], "published_data"),
            "/vehicle/imu": _int(fl, "published"),
            "/vehicle/flight": _int(fl, "data_published")}
    rates = {"/vehicle/imu": rate_flight, "/vehicle/flight": data_rate,
             "/stewart/setpoint": float(sc.command_rate_hz),
             "/stewart/imu/data": float(sc.imu_rate_hz)}
    topics = {t: (_account_data if t == "/vehicle/flight" else _account)(
        bag, t, n, _int(rec, f"recorded {t}"), window, rates.get(t, float(sc.rate_hz)))
        for t, n in sent.items()}
    stats = {k: _number(x) for k, x in v["emulator_node"].items()}
    # the cueing node publishes from its first tick, before the emulator's process has
    # matched it: the setpoints the emulator must receive are those from the flight's start
    # (each node's counter read there from its stamped statuses)
    pub0 = watch.counter_at("cueing_node", "published", start)
    got0 = watch.counter_at("emulator_node", "setpoints_received", start)
    if pub0 is not None and got0 is not None:
        stats["setpoints_received_total"] = stats.get("setpoints_received", 0)
        stats["setpoints_received"] = int(round(_int(v["emulator_node"], "setpoints_received")
                                                - got0))
        topics["/stewart/setpoint"]["sent_total"] = topics["/stewart/setpoint"]["sent"]
        topics["/stewart/setpoint"]["sent"] = int(round(sent["/stewart/setpoint"] - pub0))
    res = RunResult(bag, {t: _int(rec, f"recorded {t}") for t in sent}, wall, stats,
                    {"emulator_at_finish": {k: _number(x) for k, x in
                                            at_finish["emulator_node"].items()},
                     "nodes": {n: {k: _number(x) for k, x in vals.items()}
                               for n, vals in v.items()}},
                    topics, window, cpu=cpu, scheduling="; ".join(
                        f"{n}: {vals['scheduling']}" for n, vals in sorted(v.items())
                        if "scheduling" in vals))
    flight_values = {k: _number(x) for k, x in fl.items()}
    flight_values["finished"] = fl.get("finished") == "True"
    flight_values.update({"jsbsim_step_us_back_to_back": round(1e6 * cost[0], 2),
                          "jsbsim_step_us_paced": round(1e6 * cost[1], 2),
                          "hold_s": float(hold_s), "config": flight.to_dict()})
    return FlightRun(res, flight_values, {k: _number(x) for k, x in
                                          at_finish["cueing_node"].items()},
                     budget)
