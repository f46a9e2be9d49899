"""Real pipeline recordings of non-periodic inputs for the any-input analysis tests.

Each recording is made once per session (``run_scenario``: real rclpy command, emulator, IMU
and recorder nodes on real DDS, a real MCAP bag) at 100 Hz (emulator, command and IMU), with
the MPI IMU's noise, emulating :data:`TRUTH`: the paper's Eq. 9 platform (fb 5 Hz, 35 ms) with
a resonance the baselines of the tests leave out.
"""

from __future__ import annotations

import random
from pathlib import Path

from stewart_emulator.core.model import Model

#: The emulated platform.
TRUTH = Model.from_dict({"name": "truth", "blocks": [
    {"effect": "platform_filter", "fb_hz": 5.0}, {"effect": "delay", "tau_s": 0.035},
    {"effect": "resonance", "freq_hz": 4.0, "damping": 0.2, "dofs": ["heave"]}]})
RATE_HZ = 100
#: Seconds recorded after the signal: time for a recorder that fell behind to catch up.
TAIL_S = 2.0
#: The signals (scenario mappings): the shipped sweep and step, band-limited noise (an
#: ordinary run: written to a CSV and replayed by the command node, :func:`replay_of`) and
#: the shipped multisine for comparison.
SIGNALS = {
    "sweep": {"type": "sweep", "dof": "heave", "f0_hz": 0.2, "f1_hz": 8.0, "sweep_s": 20.0,
              "fade_s": 1.0},
    "step": {"type": "step", "dof": "heave", "amplitude": 0.004, "t_step_s": 1.0,
             "hold_s": 4.0, "rest_s": 4.0},
    "noise": {"type": "noise", "dof": "heave", "duration": 22.0, "f_lo_hz": 0.3,
              "f_hi_hz": 6.0, "accel_rms": 0.25, "fade_s": 1.0, "seed": 4},
    "multisine": {"type": "multisine", "dof": "heave", "period_s": 10.0, "n_periods": 2,
                  "fade_s": 1.0},
}


def record(kind: str, out_dir: Path, truth: Model = TRUTH, seed: int = 1) -> Path:
    """Run the pipeline on ``SIGNALS[kind]`` once; return the bag.  A run that is no clean
    measurement (:func:`unclean`) fails: a starved run is a fault of the real-time path,
    never repeated."""
    from stewart_emulator.core.scenario import scenario_from_dict
    from stewart_emulator.ros.runner import run_scenario

    spec = SIGNALS[kind] if kind != "noise" else replay_of(SIGNALS[kind], Path(out_dir))
    sc = scenario_from_dict({
        "name": f"anyinput-{kind}", "model": truth.to_dict(), "rate_hz": RATE_HZ,
        "command_rate_hz": RATE_HZ, "host": "none",
        "imu": {"profile": "mpi_imu", "rate_hz": RATE_HZ, "seed": seed},
        "signals": [spec], "lead_s": 1.0, "tail_s": TAIL_S})
    bag = Path(out_dir) / f"{kind}_bag"
    # a DDS domain of its own: another pipeline on the machine must not publish into it
    res = run_scenario(sc, bag, domain_id=random.SystemRandom().randint(1, 200))
    why = unclean(res, sc)
    assert not why, f"{kind}: the recording is no clean measurement: {why}"
    return res.bag


def replay_of(spec: dict, out_dir: Path) -> dict:
    """The band-limited motion written as a user's recording (a CSV at 100 Hz: ``t_s`` and
    the DOF columns) and the ``replay`` signal that plays it back: an ordinary run replayed,
    nobody's test signal."""
    import csv

    import numpy as np

    from stewart_emulator.core.dofs import DOFS
    from stewart_emulator.core.signals import signal_from_dict

    motion = signal_from_dict(dict(spec))
    t = np.arange(0.0, motion.duration_s, 1.0 / RATE_HZ)
    path = out_dir / "ordinary_run.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", *DOFS])
        for ti, row in zip(t, motion.sample(t)):
            w.writerow([f"{ti:.6f}", *(f"{v:.9g}" for v in row)])
    return {"type": "replay", "path": str(path)}


def unclean(res, sc) -> str:
    """Why a run is no clean measurement of the emulated model ('' when it is one): the
    pipeline's own check (``RunResult.problems``: watchdog, lost messages), setpoints that
    arrived after the model needed them (held: underruns), or a bag without the whole
    signal (:func:`complete`)."""
    why = "; ".join(res.problems())
    if why:
        return why
    stats = res.diagnostics.get("emulator_at_finish", res.emulator_stats)
    if int(stats.get("underruns", 0) or 0):
        return f"{stats['underruns']} underruns (setpoints late: the newest one held)"
    if not complete(res.bag, sc.lead_s + sc.signal.duration_s, sc.duration_s):
        return "the bag lacks the end of the signal"
    return ""


def complete(bag: Path, signal_end_s: float, duration_s: float) -> bool:
    """Whether the bag holds the whole signal (setpoints and IMU samples up to its end: a
    recorder that fell behind on a loaded machine loses the end of the run when it closes)
    with one sample per tick, no more (another pipeline's messages on the same domain)."""
    sp, imu = series(bag)
    # from the first setpoint on: the IMU measures the motion base's rise before it
    imu = imu.window(sp.t_s[0], float("inf"))
    for x in (sp, imu):
        if x.t_s.size < 2 or x.t_s[-1] - sp.t_s[0] < signal_end_s - 0.05:
            return False
        span = x.t_s[-1] - x.t_s[0]
        if not 0.97 * span * RATE_HZ <= x.t_s.size <= 1.02 * duration_s * RATE_HZ + 2:
            return False
    return True


def series(bag: Path, output: str = "/stewart/imu/data"):
    """Setpoint and output series of a recording."""
    from stewart_emulator.io.bag import read_topic

    return read_topic(bag, "/stewart/setpoint"), read_topic(bag, output)
