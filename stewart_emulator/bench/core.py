"""Benchmarks of the pipeline (issue 2): model cost, timer jitter, latency, drift, bag load.

Each figure is measured in the same run as its baseline: the machine is shared and noisy.
"""

from __future__ import annotations

import os
import time

import numpy as np

from stewart_emulator.core.emulator import Emulator
from stewart_emulator.core.model import Model
from stewart_emulator.core.stage import SignalStage


def _tick_cost_us(runner, push, n_ticks: int) -> float:
    t = np.arange(n_ticks + 100) * 0.002
    x = np.zeros((t.shape[0], 6))
    x[:, 2] = 0.02 * np.sin(2 * np.pi * 1.3 * t)  # a heave test motion, as in the paper
    for i in range(100):
        push(t[i], x[i])
    t0 = time.perf_counter()
    for i in range(100, n_ticks + 100):
        push(t[i], x[i])
        runner.advance_to(t[i - 20])
    return (time.perf_counter() - t0) / n_ticks * 1e6


def model_step_us(n_ticks: int = 20000) -> dict[str, float]:
    """Cost of one 500 Hz tick of the reduced model, six DOF: the model alone (input
    interpolation at t - tau and the exact FOH step), the whole emulator tick (with the safety
    layer: guard, envelope limiter, watchdog), and a bare 2x2 @ 2x6 matmul as the baseline."""
    model = Model.reduced(5.0, 0.035)
    stage = SignalStage(model, 500.0)
    stage.start(0.0)
    step = _tick_cost_us(stage, stage.push, n_ticks)
    em = Emulator(model, 500.0)
    em.start(0.0)
    full = _tick_cost_us(em, em.push_setpoint, n_ticks)
    a, b = np.eye(2), np.ones((2, 6))
    t0 = time.perf_counter()
    for _ in range(n_ticks):
        b = a @ b
    base = (time.perf_counter() - t0) / n_ticks * 1e6
    return {"reduced_step_us": step, "emulator_tick_us": full, "baseline_matmul_us": base}


def sleep_loop_periods_ms(duration_s: float, period_s: float = 0.002) -> np.ndarray:
    """Periods of a bare loop that sleeps to absolute deadlines (the jitter floor)."""
    stamps = []
    t_next = time.monotonic()
    t_end = t_next + duration_s
    while t_next < t_end:
        t_next += period_s
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        stamps.append(time.monotonic())
    return np.diff(stamps) * 1e3


def _start_sleep_loop(duration_s: float):
    import subprocess
    import sys

    code = ("import sys, numpy as np; from stewart_emulator.bench.core import "
            f"sleep_loop_periods_ms as f; np.save(sys.stdout.buffer, f({duration_s!r}))")
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)


def _sleep_loop_result(proc) -> np.ndarray:
    import io

    out, _ = proc.communicate(timeout=120)
    periods = np.load(io.BytesIO(out))
    return periods[len(periods) // 10:]


def ros_loop_figures(duration_s: float) -> dict[str, float]:
    """emulator_node at 500 Hz fed by command_node: timer periods, setpoint -> pose latency
    beyond the model delay, and model-time drift; beside a bare sleep loop."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from stewart_emulator.core.signals import default_multisine
    from stewart_emulator.ros.command_node import CommandNode
    from stewart_emulator.ros.conversions import time_to_s
    from stewart_emulator.ros.emulator_node import EmulatorNode
    from stewart_emulator.ros.executors import make_executor

    ctx = rclpy.Context()
    from stewart_emulator.ros.executors import configure_middleware

    configure_middleware()
    rclpy.init(context=ctx, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    ex = make_executor(ctx)
    model = Model.reduced(5.0, 0.035)
    tau_s = 0.035
    emu = EmulatorNode(context=ctx, model=model,
                       parameter_overrides=[Parameter("rate_hz", value=500.0)])
    tick_walls: list[float] = []
    orig = emu._on_tick

    def timed_tick():
        tick_walls.append(time.monotonic())
        orig()

    emu._timer.callback = timed_tick
    sig = default_multisine("heave", period_s=10.0, n_periods=int(duration_s // 10) + 2,
                            fade_s=1.0)
    cmd = CommandNode(context=ctx, signal=sig, parameter_overrides=[
        Parameter("rate_hz", value=500.0), Parameter("start_delay_s", value=0.2),
        Parameter("wait_for_subscribers", value=1), Parameter("wait_for_engaged", value=True)])
    lis = Node("latency_probe", context=ctx)
    lat: list[float] = []
    clock = lis.get_clock()
    lis.create_subscription(PoseStamped, "/stewart/platform/pose", lambda m: lat.append(
        clock.now().nanoseconds * 1e-9 - time_to_s(m.header.stamp)), 1000)
    for n in (emu, cmd, lis):
        ex.add_node(n)
    # the bare sleep loop runs at the same time in its own process: the same VM stalls
    sleeper = _start_sleep_loop(duration_s + 1.0)
    t_end = time.monotonic() + duration_s + 1.0
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.002)
    drift_ms = (emu.emulator.model_time_s - clock.now().nanoseconds * 1e-9) * 1e3
    for n in (emu, cmd, lis):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()
    rclpy.shutdown(context=ctx)
    periods = np.diff(tick_walls[len(tick_walls) // 10:]) * 1e3
    lat_ms = np.array(lat[len(lat) // 10:]) * 1e3
    sleep = _sleep_loop_result(sleeper)
    # a pose stamped t reflects the setpoint of t - tau, published at about t - tau: what the
    # pose arrives later than its stamp is the pipeline's own latency beyond the model delay
    del tau_s
    return {
        "loop_period_p50_ms": float(np.percentile(periods, 50)),
        "loop_period_p99_ms": float(np.percentile(periods, 99)),
        "sleep_loop_period_p50_ms": float(np.percentile(sleep, 50)),
        "sleep_loop_period_p99_ms": float(np.percentile(sleep, 99)),
        "extra_latency_ms_p50": float(np.percentile(lat_ms, 50)),
        "extra_latency_ms_p99": float(np.percentile(lat_ms, 99)),
        "tick_ms": 2.0,
        "model_time_drift_ms": float(drift_ms),
        "late_callbacks": float(emu.emulator.stats.late_callbacks),
    }


def bag_load_figures(quick: bool) -> dict[str, float]:
    """Bag figures (read paths, writer, loss at a kill): :mod:`stewart_emulator.bench.bags`."""
    from stewart_emulator.bench.bags import bag_figures

    return bag_figures(quick)


def run(quick: bool) -> dict[str, float]:
    out = model_step_us(5000 if quick else 20000)
    out.update(ros_loop_figures(3.0 if quick else 10.0))
    out.update(bag_load_figures(quick))
    return out
