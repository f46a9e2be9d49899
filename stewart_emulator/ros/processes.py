"""The pipeline one process per node, the way ``ros2 run`` and the launch file start it.

:func:`run_scenario_processes` starts ``recorder_node``, ``emulator_node`` and ``imu_node``,
then -- once the recorder and the IMU have matched every stream they take, as their
diagnostics say -- ``command_node``: four executables (the installed console scripts, each on its own
:class:`~stewart_emulator.ros.executors.LeanExecutor`), follows them on ``/diagnostics``
(every node publishes its final counts there when it stops), stops them with SIGINT once the
signal has ended, and accounts for the recording exactly as the in-process runner does
(:class:`~stewart_emulator.ros.runner.RunResult`): sent, recorded, the share inside the
signal's window and the largest gap per topic, plus each process's CPU over the window.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from stewart_emulator.core.scenario import Scenario
from stewart_emulator.errors import ConfigError, StewartError
from stewart_emulator.ros.budget import processes_budget
from stewart_emulator.ros.executors import MIDDLEWARE_ENV
from stewart_emulator.ros.runner import RECORDED, RunResult, _account, _rate_hz
from stewart_emulator.ros.stall_probe import StallProbes

NODES = ("recorder_node", "emulator_node", "imu_node", "command_node")
_CLK_TCK = os.sysconf("SC_CLK_TCK")


def _stat(pid: int) -> list[str]:
    """``/proc/PID/stat``'s fields after the command name (the 3rd field is index 0)."""
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()


def process_cpu_s(pid: int) -> float:
    """User + system CPU time (s) a process has used so far (``/proc/PID/stat``)."""
    fields = _stat(pid)
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK


def process_major_faults(pid: int) -> int:
    """Major page faults of a process so far: the times one of its threads waited for a page
    to be read from disk (code of a library evicted from the page cache, a file mapped)."""
    return int(_stat(pid)[9])


def process_preemptions(pid: int) -> int:
    """How often the threads of a process have been preempted so far -- switched out while
    runnable (``nonvoluntary_ctxt_switches``, summed over ``/proc/PID/task``): a node that
    fell behind with few of them waited on something (a lock, a message), not for a CPU."""
    total = 0
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{task}/status") as f:
                total += int(next(ln for ln in f if ln.startswith(
                    "nonvoluntary_ctxt_switches")).split()[1])
        except (OSError, StopIteration, ValueError):  # a thread that ended meanwhile
            continue
    return total


def pressure_full_us() -> dict[str, int]:
    """The machine's ``full`` pressure stall totals (us since boot) for ``io`` and ``memory``
    (``/proc/pressure``, Linux PSI): the time every runnable task waited on I/O, or on
    memory (reclaim, a page read back); empty where the kernel has no PSI."""
    out = {}
    for kind in ("io", "memory"):
        try:
            with open(f"/proc/pressure/{kind}") as f:
                line = next(ln for ln in f if ln.startswith("full"))
            out[kind] = int(line.rsplit("total=", 1)[1])
        except (OSError, StopIteration, IndexError, ValueError):
            continue
    return out


def executable(name: str) -> str:
    """The console script ``name`` beside this Python (a venv's ``bin``), else on PATH."""
    here = Path(sys.executable).parent / name
    return str(here) if here.is_file() else name


def _args(sc: Scenario, bag: Path, work: Path) -> dict[str, list[str]]:
    if not sc.source or not Path(sc.source).is_file():
        raise ConfigError("one process per node needs the scenario as a file "
                          "(the command node loads it)")
    model, host = work / "model.yaml", work / "host.yaml"
    sc.model.save(model)
    sc.host.save(host)
    p = lambda **kw: [a for k, v in kw.items() for a in ("-p", f"{k}:={v}")]  # noqa: E731
    return {
        "recorder_node": p(output=str(bag), topics="[" + ",".join(RECORDED) + "]"),
        "emulator_node": p(model=str(model), rate_hz=float(sc.rate_hz)),
        "imu_node": p(host=str(host), profile=sc.imu.name, rate_hz=float(sc.imu_rate_hz),
                      seed=int(sc.imu_seed)),
        "command_node": p(scenario=str(Path(sc.source).resolve()),
                          rate_hz=float(sc.command_rate_hz), start_delay_s=float(sc.lead_s),
                          wait_for_subscribers=2, wait_for_engaged="true"),
    }


class _Watch:
    """Follows the nodes' ``/diagnostics``: the latest values per node."""

    def __init__(self, domain_id: int | None) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from stewart_emulator.ros.executors import configure_middleware, make_executor

        configure_middleware()
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = Node("pipeline_watch", context=self.ctx)
        self.values: dict[str, dict[str, str]] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100)
        self.ex = make_executor(self.ctx)
        self.ex.add_node(self.node)

    def _on_diag(self, msg) -> None:
        """Keep the statuses of our four nodes: named exactly ``stewart_emulator: <node>``
        (no namespace), so a namespaced pipeline in the same domain is not taken for ours."""
        for st in msg.status:
            name = st.name.removeprefix("stewart_emulator: ")
            if name in NODES:
                self.values[name] = {kv.key: kv.value for kv in st.values}

    def get(self, node: str, key: str, default=None):
        return self.values.get(node, {}).get(key, default)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def close(self) -> None:
        import rclpy

        self.ex.remove_node(self.node)
        self.node.destroy_node()
        self.ex.shutdown()
        rclpy.shutdown(context=self.ctx)


def run_scenario_processes(sc: Scenario, bag: str | Path, *, domain_id: int | None = None,
                           discovery_timeout_s: float = 60.0, progress=None) -> RunResult:
    """Run ``sc`` with one process per node, recorded to ``bag``; see the module docstring.

    Node logs go to ``BAG.nodes/<node>.log`` beside the bag, with the model and host files
    the nodes were given.  Raises StewartError when a node does not start or the signal
    does not begin within ``discovery_timeout_s``.
    """
    from stewart_emulator.ros.domain import check_domain_id, environment_domain_id

    bag = Path(bag)
    domain_id = environment_domain_id() if domain_id is None else check_domain_id(domain_id)
    processes_budget(sc).check("the pipeline with one process per node")
    work = bag.parent / f"{bag.name}.nodes"
    work.mkdir(parents=True, exist_ok=True)
    args = _args(sc, bag, work)
    env = {**MIDDLEWARE_ENV, **os.environ}
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    watch = _Watch(domain_id if domain_id is not None else
                   int(env["ROS_DOMAIN_ID"]) if "ROS_DOMAIN_ID" in env else None)
    procs: dict[str, subprocess.Popen] = {}

    def start(name):
        procs[name] = subprocess.Popen(
            [executable(name), "--ros-args", *args[name]], env=env,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=open(work / f"{name}.log", "w"))
    probes = StallProbes(work)  # what the machine itself took away (stall_probe.py)
    stalls: list = []
    try:
        for name in NODES[:-1]:
            start(name)
        t_start = time.monotonic()
        # the command node last, once the recorder and the IMU have matched every stream
        # they take: the command node itself waits only for its own two subscribers
        _wait_matched(watch, procs, work, discovery_timeout_s)
        start(NODES[-1])
        cpu0, t0 = _wait_started(watch, procs, work, discovery_timeout_s)
        faults0, psi0 = {n: process_major_faults(p.pid) for n, p in procs.items()}, \
            pressure_full_us()
        preempted0 = {n: process_preemptions(p.pid) for n, p in procs.items()}
        at_finish = _wait_finished(watch, procs, sc, t_start, progress)
        cpu1, t1 = {n: process_cpu_s(p.pid) for n, p in procs.items()}, time.monotonic()
        psi1 = pressure_full_us()
        # what else may hold a node up without taking its CPU (for a fade's problem line)
        evidence = {"major_faults": {n: process_major_faults(p.pid) - faults0[n]
                                     for n, p in procs.items()},
                    "pressure_full_ms": {k: round((psi1[k] - psi0[k]) / 1e3, 1)
                                         for k in psi0 if k in psi1},
                    "preempted": {n: process_preemptions(p.pid) - preempted0[n]
                                  for n, p in procs.items()}}
        watch.spin_for(sc.tail_s)
        stop_in_order(procs, watch, work, ("command_node", "imu_node", "emulator_node",
                                           "recorder_node"))
        wall = time.monotonic() - t_start
    finally:
        kill_left(procs, watch)
        stalls = probes.stop()
    return _result(sc, bag, watch, at_finish, wall,
                   {n: (cpu1[n] - cpu0[n]) / max(t1 - t0, 1e-9) for n in cpu0}, stalls,
                   evidence)


def stop_in_order(procs: dict, watch, work: Path, names) -> None:
    """SIGINT each of ``names`` in turn (the source first, the recorder last), taking each
    node's final diagnostics before the next stops."""
    for name in names:
        _stop(procs[name], work / f"{name}.log")
        watch.spin_for(0.2)


def kill_left(procs: dict, watch) -> None:
    """Kill whatever process is still running (a run that failed half-way) and close the
    watch."""
    for p in procs.values():
        if p.poll() is None:
            p.kill()
    watch.close()


#: What must be matched before the signal starts: each stream the recorder takes from the
#: emulator and the IMU, and the IMU's three inputs.
MATCHED = [("recorder_node", f"publishers /{t}") for t in RECORDED[1:5]] + [
    ("imu_node", "inputs_matched")]


def _check_running(procs, work: Path) -> None:
    for name, p in procs.items():
        if p.poll() is not None:
            raise StewartError(f"{name} exited with code {p.returncode} at start: "
                               + _last_line(work / f"{name}.log"))


def _wait_matched(watch: _Watch, procs, work: Path, timeout_s: float) -> None:
    """Until every endpoint of :data:`MATCHED` has a publisher (the nodes' diagnostics)."""
    end = time.monotonic() + timeout_s
    while not all(int(watch.get(node, key, "0") or 0) >= 1 for node, key in MATCHED):
        _check_running(procs, work)
        if time.monotonic() > end:
            missing = [f"{n} {k}" for n, k in MATCHED if int(watch.get(n, k, "0") or 0) < 1]
            raise StewartError(f"the pipeline's streams were not matched within {timeout_s:g} s"
                               f" (discovery): {', '.join(missing)}")
        watch.spin_for(0.05)


def _wait_started(watch: _Watch, procs, work: Path, timeout_s: float):
    """Until the command node has started its signal (its diagnostics say so)."""
    end = time.monotonic() + timeout_s
    while watch.get("command_node", "signal_start_s", "None") == "None":
        _check_running(procs, work)
        if time.monotonic() > end:
            raise StewartError(f"the command node did not start its signal within "
                               f"{timeout_s:g} s (discovery)")
        watch.spin_for(0.05)
    return {n: process_cpu_s(p.pid) for n, p in procs.items()}, time.monotonic()


def _wait_finished(watch: _Watch, procs, sc: Scenario, t_start: float, progress) -> dict:
    limit = time.monotonic() + sc.duration_s + 30.0
    while watch.get("command_node", "finished") != "True":
        if time.monotonic() > limit:
            raise StewartError("the command node did not finish its signal in time")
        for name, p in procs.items():
            if p.poll() is not None:
                raise StewartError(f"{name} exited with code {p.returncode} while running")
        watch.spin_for(0.1)
        if progress is not None:
            progress(min(1.0, (time.monotonic() - t_start) / max(sc.duration_s, 1e-9)))
    return dict(watch.values.get("emulator_node", {}))


def _stop(proc: subprocess.Popen, log: Path) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise StewartError(f"{log.stem} did not stop on SIGINT") from None
    if proc.returncode != 0:
        raise StewartError(f"{log.stem} exited with code {proc.returncode}: "
                           + _last_line(log))


def _last_line(log: Path) -> str:
    try:
        lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
    except OSError:
        return "(no log)"
    return lines[-1] if lines else "(empty log)"


def _int(values: dict, key: str) -> int:
    try:
        return int(float(values.get(key, 0)))
    except (TypeError, ValueError):
        return 0


def _result(sc: Scenario, bag: Path, watch: _Watch, at_finish: dict, wall: float,
            cpu: dict, stalls: list = (), evidence: dict | None = None) -> RunResult:
    cmd, emu, imu = (watch.values.get(n, {}) for n in ("command_node", "emulator_node",
                                                         "imu_node"))
    start = float(cmd.get("signal_start_s", "nan"))
    window = (start, start + sc.signal.duration_s)
    rec = watch.values.get("recorder_node", {})
    sent = {"/stewart/setpoint": _int(cmd, "published"),
            **{f"/stewart/platform/{k}": _int(emu, "published_per_topic")
               for k in ("pose", "twist", "accel")},
            "/stewart/imu/data": _int(imu, "published_data")}
    topics = {t: _account(bag, t, n, _int(rec, f"recorded {t}"), window, _rate_hz(sc, t))
              for t, n in sent.items()}
    stats = {k: _number(v) for k, v in emu.items()}
    return RunResult(bag, {t: _int(rec, f"recorded {t}") for t in sent}, wall, stats,
                     {"emulator_at_finish": {k: _number(v) for k, v in at_finish.items()},
                      "nodes": {n: {k: _number(v) for k, v in vals.items()}
                                for n, vals in watch.values.items()}},
                     topics, window, cpu={f"{n}": round(c, 4) for n, c in cpu.items()},
                     scheduling="; ".join(f"{n}: {vals['scheduling']}" for n, vals in
                                          sorted(watch.values.items()) if "scheduling" in vals),
                     machine_stalls=list(stalls), evidence=dict(evidence or {}))


def _number(v: str):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return v
    return int(f) if f.is_integer() else f
