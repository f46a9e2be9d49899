"""Benchmark of a JSBSim flight in the loop, beside the pipeline without it (same run).

- ``flight_jsbsim_step_us``: one JSBSim step of the C172 take-off (``c1723`` from 12 s, the
  roll), back to back; ``flight_jsbsim_step_paced_us``: the same, each step one period
  (1/120 s) after the last, as a real-time run steps it (the caches go cold between steps);
  ``flight_jsbsim_cores``: the paced step at the script's 120 Hz, in cores;
- ``flight_pipeline_cpu``: ``stewart-emulator fly``'s pipeline in one process (flight,
  cueing, emulator, IMU, recorder at 100 Hz; the 737 rudder kick, 10 s) over the flight's
  window, in cores, beside ``flight_plain_cpu``: the same pipeline with the vehicle node's
  sinusoids in the flight node's place (``run`` with a cueing scenario, 10 s), and their
  difference ``flight_extra_cpu``.  Needs the extra ``flight``; not a default area.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from stewart_emulator.core.flight import Flight, FlightConfig


def jsbsim_step_us(n: int, paced: int) -> tuple[float, float, float]:
    """``(back to back us, paced us, rate Hz)`` of the C172 take-off roll."""
    f = Flight(FlightConfig("c1723", start_s=12.0))
    t0 = time.perf_counter()
    for _ in range(n):
        f.step()
    hot = (time.perf_counter() - t0) / n * 1e6
    costs = []
    for _ in range(paced):
        time.sleep(f.dt_s)
        t0 = time.perf_counter()
        f.step()
        costs.append((time.perf_counter() - t0) * 1e6)
    rate = f.rate_hz
    f.close()
    return hot, sorted(costs)[len(costs) // 2], rate


def _pipelines(duration_s: float) -> tuple[float, float]:
    """CPU (cores) of the flight's pipeline and of the plain cueing pipeline."""
    from stewart_emulator.core.cueing import load_washout
    from stewart_emulator.core.scenario import load_scenario, scenario_from_dict
    from stewart_emulator.resources import config_path
    from stewart_emulator.ros.fly_runner import flight_pipeline_scenario, run_flight
    from stewart_emulator.ros.runner import run_scenario

    base = load_scenario(config_path("scenarios", "default.yaml"))
    sc = flight_pipeline_scenario(base, load_washout("mpi_table1"), 100.0)
    with tempfile.TemporaryDirectory() as tmp:
        fl = run_flight(sc, FlightConfig("rudder_kick", start_s=0.5, duration_s=duration_s),
                        Path(tmp) / "fly", hold_s=1.0)
        plain = scenario_from_dict({
            "name": "plain", "model": str(config_path("models", "mpi_reduced_fb5.yaml")),
            "rate_hz": 100, "command_rate_hz": 100, "imu": {"profile": "mpi_imu",
                                                            "rate_hz": 100},
            "cueing": "mpi_table1",
            # three periods in about the flight's length
            "vehicle": [{"dof": "sway", "omega_rad_s": 3 * 6.2832 / duration_s,
                         "amplitude": 1.0, "n_periods": 3}]})
        pr = run_scenario(plain, Path(tmp) / "plain")
    return float(fl.result.cpu.get("pipeline", 0.0)), float(pr.cpu.get("pipeline", 0.0))


def run(quick: bool) -> dict:
    hot, paced, rate = jsbsim_step_us(600 if quick else 3000, 24 if quick else 120)
    fly_cpu, plain_cpu = _pipelines(4.0 if quick else 10.0)
    return {"flight_jsbsim_step_us": hot, "flight_jsbsim_step_paced_us": paced,
            "flight_jsbsim_cores": paced * 1e-6 * rate, "flight_pipeline_cpu": fly_cpu,
            "flight_plain_cpu": plain_cpu, "flight_extra_cpu": fly_cpu - plain_cpu}
