"""Benchmarks of the full Section III model and of the forward kinematics.

Keys (each beside a baseline measured in the same run; per-call costs are the best of five
batches):

* ``full_step_us``: one 1 kHz tick of ``full_dynamics`` (all six DOFs) on a moving command,
  the compiled tick a node runs; baseline ``full_step_numpy_us``, the same tick in numpy
  (:meth:`FullDynamicsState.step_reference`, the arithmetic the kernel is tested against),
  and ``full_rhs_us``, one numpy evaluation of the closed-loop right-hand side;
  ``full_step_100hz_us`` is a 100 Hz tick (ten 1 ms sub-steps);
* ``full_sim_s_per_min``: :meth:`FullDynamics.simulate` of one minute at 1 kHz in one compiled
  loop (the diagnosis's and ``compare``'s base simulation).
* ``fk_solve_us``, ``fk_iterations_max``: Newton-Raphson forward kinematics from the previous
  tick's pose (1 kHz trajectory) and from guesses 2 mm / 2 mrad off on random workspace poses;
  baseline ``ik_solve_us``, one inverse kinematics.
* ``fk_batch_poses_per_s``: vectorised warm-started batch FK of a recording; baseline
  ``fk_sequential_poses_per_s``, the single-pose solver called along the same recording.
* ``model_switch_full_ms``: the real-time emulator's first switch from the reduced to the
  complete model in a fresh process (the emulator node's parameter callback: the ticks wait
  for it), median of three processes; baseline ``model_switch_full_again_ms``, a second
  switch in the same process (nothing left to load).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from stewart_emulator.core.effects.full_dynamics import FullDynamics
from stewart_emulator.core.kinematics import MPI_KINEMATICS


def _trajectory(n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / rate_hz
    amp = np.array([0.08, 0.06, 0.03, 0.05, 0.04, 0.12])
    w = 2 * np.pi / np.array([5.0, 4.0, 2.0, 3.0, 3.5, 6.0])
    return amp * (1 - np.cos(np.outer(t, w))), amp * w * np.sin(np.outer(t, w))


def _per_call_us(fn, n: int, batches: int = 5) -> float:
    """Mean cost per call (us) of ``fn(i)`` for ``i < n``: the best of ``batches`` equal
    batches (timeit's rule: the minimum is the least disturbed by other load)."""
    size = max(1, n // batches)
    best = float("inf")
    for b in range(batches):
        t0 = time.perf_counter()
        for i in range(b * size, (b + 1) * size):
            fn(i)
        best = min(best, (time.perf_counter() - t0) / size)
    return best * 1e6


def _step_us(rate_hz: float, n: int, reference: bool = False) -> float:
    pos, vel = _trajectory(n, rate_hz)
    st = FullDynamics().new_state(1.0 / rate_hz, np.zeros(6))
    step = st.step_reference if reference else st.step
    zero = np.zeros(6)
    step(pos[0], vel[0], zero)  # warm caches
    return _per_call_us(lambda i: step(pos[i], vel[i], zero), n)


def _sim_s_per_min(repeats: int) -> float:
    pos, vel = _trajectory(60_000, 1000.0)
    block = FullDynamics()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        block.simulate(0.001, pos, vel, np.zeros_like(pos))
        best = min(best, time.perf_counter() - t0)
    return best


def _rhs_us(n: int) -> float:
    st = FullDynamics().new_state(0.001, np.zeros(6))
    ref, u = st.lin.ref_eq, np.zeros(6)
    return _per_call_us(lambda i: st.plant.rhs(st.z, ref, u), n)


def _fk_figures(n: int) -> dict[str, float]:
    kin = MPI_KINEMATICS
    poses, _ = _trajectory(n + 1, 1000.0)
    lengths = kin.leg_lengths(poses)
    results = []
    fk_us = _per_call_us(lambda i: results.append(kin.forward(lengths[i + 1], poses[i])), n)
    rng = np.random.default_rng(0)
    scatter = rng.uniform(-1, 1, (n, 6)) * np.array([0.1, 0.1, 0.05, 0.1, 0.1, 0.2])
    guesses = scatter + rng.normal(0, 2e-3, (n, 6))
    far = [kin.forward(kin.leg_lengths(p), g) for p, g in zip(scatter, guesses)]
    ik_us = _per_call_us(lambda i: kin.leg_lengths(poses[i]), n)
    return {"fk_solve_us": fk_us, "ik_solve_us": ik_us,
            "fk_iterations_max": float(max(r.iterations for r in results + far))}


def _batch_figures(n: int) -> dict[str, float]:
    kin = MPI_KINEMATICS
    poses, _ = _trajectory(n, 500.0)
    lengths = kin.leg_lengths(poses)
    t0 = time.perf_counter()
    kin.forward_batch(lengths)
    batch_s = time.perf_counter() - t0
    m = min(n, 300)
    t0 = time.perf_counter()
    guess = np.zeros(6)
    for i in range(m):
        guess = kin.forward(lengths[i], guess).pose
    seq_s = time.perf_counter() - t0
    return {"fk_batch_poses_per_s": n / batch_s, "fk_sequential_poses_per_s": m / seq_s}


_SWITCH = """
import json, time
from stewart_emulator.core.emulator import Emulator
from stewart_emulator.core.model import Model
from stewart_emulator.resources import config_path
reduced = Model.load(config_path("models", "mpi_reduced_fb5.yaml"))
full = Model.load(config_path("models", "mpi_full.yaml"))
em = Emulator(reduced, 500.0)
em.start(0.0)
took = []
tick = 0
for model in (full, reduced, full):
    for i in range(400):  # the model ramp (0.5 s) ends before the next switch
        tick += 1
        em.advance_to(0.002 * tick)
    t0 = time.perf_counter()
    em.set_model(model)
    took.append(time.perf_counter() - t0)
print(json.dumps([took[0], took[2]]))
"""


def _switch_ms() -> dict[str, float]:
    first, again = [], []
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", _SWITCH], capture_output=True, text=True,
                             check=True)
        a, b = json.loads(out.stdout.strip().splitlines()[-1])
        first.append(a * 1e3)
        again.append(b * 1e3)
    return {"model_switch_full_ms": float(np.median(first)),
            "model_switch_full_again_ms": float(np.median(again))}


def run(quick: bool) -> dict[str, float]:
    """Measure; ``quick`` uses fewer repetitions (about 1 s instead of about 5 s)."""
    k = 1 if quick else 5
    out = {"full_step_us": _step_us(1000.0, 1000 * k),
           "full_step_numpy_us": _step_us(1000.0, 500 * k, reference=True),
           "full_sim_s_per_min": _sim_s_per_min(1 if quick else 3),
           "full_step_100hz_us": _step_us(100.0, 100 * k),
           "full_rhs_us": _rhs_us(1000 * k)}
    out.update(_fk_figures(200 * k))
    out.update(_batch_figures(10000 * k))
    out.update(_switch_ms())
    return out


if __name__ == "__main__":  # pragma: no cover
    for key, value in run(quick=False).items():
        print(f"{key:>28} {value:12.2f}")
