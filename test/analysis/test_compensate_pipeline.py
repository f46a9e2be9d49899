"""Acceptance on the real pipeline (real rclpy nodes on the in-process executor, recorded
bags): a host this test builds itself (22 ms delay, a 12 Hz mode with damping 0.2) carries
the reduced MPI model (fb 5 Hz, tau 35 ms); ``compensate`` on the first run's bag, a second
run with the written model, and the cabin meets Eq. 9.  Two runs of about 67 s each;
``STEWART_PIPELINE_TESTS=0`` skips it.

The IMU is the ``ideal`` profile: with the MPI IMU's noise, three 10 s periods leave the
0.1 Hz heave line (20 mm, 0.008 m/s^2) with a +-5 dB interval, and a 0.5 dB check at every
line would test the noise, not the compensation (test_compensate.py covers the noisy and the
filtered sensors offline).
"""

from __future__ import annotations

import json
import os

import pytest
import yaml

from stewart_emulator.analysis.compensate import fidelity
from stewart_emulator.cli.main import main
from stewart_emulator.cli.run import run_pipeline
from stewart_emulator.core.imu import PROFILES
from stewart_emulator.core.model import Model
from stewart_emulator.io.bag import read_topic

pytestmark = pytest.mark.skipif(os.environ.get("STEWART_PIPELINE_TESTS") == "0",
                                reason="STEWART_PIPELINE_TESTS=0 skips the real-pipeline tests")

TARGET = Model.reduced(5.0, 0.035, "mpi-reduced")
SCENARIO = {
    "name": "compensate-acceptance",
    "model": TARGET.to_dict(),
    # 100 Hz (Nyquist 7x the top line; the emulator is exact at any rate) needs a fifth of
    # the CPU of the 500 Hz default: the shared 2-core VM starves a real-time run when the
    # other engineers' jobs run.
    "rate_hz": 100, "command_rate_hz": 100,
    "host": [{"effect": "delay", "tau_s": 0.022},
             {"effect": "resonance", "freq_hz": 12.0, "damping": 0.2}],
    "imu": {"profile": "ideal", "rate_hz": 100, "seed": 1},
    "signals": [{"type": "multisine", "dof": d, "period_s": 10.0, "n_periods": 3,
                 "fade_s": 1.0} for d in ("heave", "pitch")],
    "gap_s": 1.0, "lead_s": 1.0, "tail_s": 0.5,
}
GAIN_TOL_DB = {"heave": 0.5, "pitch": 1.0}


#: A run whose recorded streams stop for longer than this (s), or miss more than
#: MAX_LOST of their messages, was starved by the machine (at a load of 5-20 on the shared
#: 2-core VM the executor falls seconds behind and the 1000-deep queues overflow); such a run
#: is no measurement of the compensation and is repeated (twice at most).
MAX_GAP_S = 0.1
MAX_LOST = 0.01
RATE_HZ = 100.0


def _series(bag):
    return (read_topic(bag, "/stewart/setpoint"), read_topic(bag, "/stewart/imu/data"))


def _starved(bag, signal_s: float) -> str:
    """Why the run is no measurement ('' when it is one): gaps, lost messages, or a setpoint
    stream shorter than the signal (the run ends on the wall clock)."""
    import numpy as np

    t = read_topic(bag, "/stewart/setpoint").t_s
    if t[-1] - t[0] < signal_s - 0.05:
        return f"the setpoints cover {t[-1] - t[0]:.2f} s of the {signal_s:.2f} s signal"
    for topic in ("/stewart/setpoint", "/stewart/platform/pose", "/stewart/imu/data"):
        t = read_topic(bag, topic).t_s
        gap = float(np.max(np.diff(t)))
        lost = 1.0 - t.size / ((t[-1] - t[0]) * RATE_HZ + 1.0)
        if gap > MAX_GAP_S or lost > MAX_LOST:
            return f"{topic}: {100 * lost:.1f} % of the messages lost, gap {gap:.2f} s"
    return ""


def _run(scenario, out, model=None):
    """The pipeline, repeated when the machine starved it."""
    from stewart_emulator.core.scenario import load_scenario

    signal_s = load_scenario(scenario).signal.duration_s
    for _ in range(3):
        bag = run_pipeline(str(scenario), out, model_path=model)
        why = _starved(bag, signal_s)
        if not why:
            return bag
    pytest.fail(f"the pipeline was starved three times (CPU contention): {why}")


def test_compensated_host_moves_like_eq9(tmp_path):
    sc = tmp_path / "scenario.yaml"
    sc.write_text(yaml.safe_dump(SCENARIO, sort_keys=False))
    target = tmp_path / "target.yaml"
    TARGET.save(target)
    bag1 = _run(sc, tmp_path / "before")
    emu = tmp_path / "emulator.yaml"
    rc = main(["compensate", str(bag1), "--target", str(target), "--sensor", "ideal",
               "--write-model", str(emu), "--json", str(tmp_path / "c.json")])
    assert rc == 0
    doc = json.loads((tmp_path / "c.json").read_text())
    assert set(doc["dofs"]) == {"heave", "pitch"}
    for d, r in doc["dofs"].items():
        lo, hi = r["host"]["delay_ci95"]
        assert lo - 0.003 < 0.022 < hi + 0.003, (d, r["host"])
        assert abs(r["host"]["modes"][0]["freq_hz"] - 12.0) < 1.5, (d, r["host"])
        assert r["error_vs_target"]["ratio"] > 5, (d, r["error_vs_target"])
        assert len(r["lines_vs_target"]) == r["host"]["n_lines"] >= 8  # periods per stream
    bag2 = _run(sc, tmp_path / "after", str(emu))
    sensor = PROFILES["ideal"].model()
    for d in ("heave", "pitch"):
        before = fidelity(*_series(bag1), d, TARGET, sensor, "before")
        after = fidelity(*_series(bag2), d, TARGET, sensor, "after")
        print(d, "delay with fb known", before.delay.tau_s, "->", after.delay.tau_s,
              "ci", after.delay.ci95, "max gain error dB", before.max_gain_error_db(), "->",
              after.max_gain_error_db(7.1), "error", before.error, "->", after.error)
        assert 0.055 < before.delay.tau_s < 0.066, before.delay
        assert abs(after.delay.tau_s - 0.035) <= 0.002, after.delay
        lines = [x for x in after.lines if x.freq_hz <= 7.1 + 1e-9]
        assert len(lines) >= 8 and lines[-1].freq_hz > 7.0  # at 100 Hz: 8 lines, 0.1-7.1 Hz
        assert all(abs(x.gain_db) <= GAIN_TOL_DB[d] for x in lines), after.to_json()
        assert before.max_gain_error_db(7.1) > 2.0
        assert after.error * 5 <= before.error, (before.error, after.error)
