"""Synthetic test recordings for the analysis tests: a model simulated on the test multisine,
optionally resampled to other rates with jittered stamps, noise and an IMU view."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stewart_emulator.core.dofs import dof_index
from stewart_emulator.core.frames import GRAVITY_M_S2, euler_rates_to_body, euler_to_matrix, \
    euler_to_quat
from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine


@dataclass(frozen=True)
class Run:
    t_s: np.ndarray      # simulation grid
    u: np.ndarray        # setpoint (n, 6)
    pos: np.ndarray      # output position (n, 6)
    vel: np.ndarray
    acc: np.ndarray
    signal: object


def simulate(model: Model, dof: str, rate_hz: float = 200.0, n_periods: int = 4,
             period_s: float = 10.0, scale: float = 1.0, lines: str = "combined") -> Run:
    sig = default_multisine(dof, lines=lines, period_s=period_s, n_periods=n_periods,
                            scale=scale)
    t = np.arange(0.0, sig.duration_s, 1.0 / rate_hz)
    u = sig.sample(t)
    v, a = sig.sample_rates(t)
    pos, vel, acc = model.simulate(t, u, v, a)
    return Run(t, u, pos, vel, acc, sig)


def resample(t: np.ndarray, x: np.ndarray, rate_hz: float, jitter_s: float = 0.0,
             seed: int = 0, t0_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``x`` (n,) or (n, k) at new, optionally jittered stamps (cubic-accurate enough: the
    simulation grid is fine)."""
    rng = np.random.default_rng(seed)
    tn = np.arange(t[0] + t0_s, t[-1], 1.0 / rate_hz)
    if jitter_s:
        tn = np.sort(tn + rng.normal(0.0, jitter_s, tn.shape))
        tn = tn[(tn > t[0]) & (tn < t[-1])]
    if x.ndim == 1:
        return tn, np.interp(tn, t, x)
    return tn, np.stack([np.interp(tn, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def imu_values(run: Run, accel_noise: float = 0.0, gyro_noise: float = 0.0,
               seed: int = 0) -> np.ndarray:
    """IMU columns (n, 10) as in ``cdr.FIELDS['sensor_msgs/msg/Imu']`` from the output."""
    rng = np.random.default_rng(seed)
    rpy = run.pos[:, 3:6]
    r = euler_to_matrix(rpy)
    f = np.einsum("nji,nj->ni", r, run.acc[:, :3] + np.array([0.0, 0.0, GRAVITY_M_S2]))
    w = euler_rates_to_body(rpy, run.vel[:, 3:6])
    f = f + accel_noise * rng.standard_normal(f.shape)
    w = w + gyro_noise * rng.standard_normal(w.shape)
    q = euler_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    return np.hstack([f, w, q])


def write_bag(path, run: Run, imu: np.ndarray | None = None, pose: bool = True,
              imu_t: np.ndarray | None = None) -> None:
    from stewart_emulator.core.series import s_to_stamp_ns
    from stewart_emulator.io.bag import BagWriter

    ns = np.array([s_to_stamp_ns(t + 100.0) for t in run.t_s], dtype=np.int64)
    with BagWriter(path) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", ns, run.u,
                       "platform_neutral")
        if pose:
            w.write_series("/stewart/platform/pose", "geometry_msgs/msg/PoseStamped", ns,
                           run.pos, "platform_neutral")
        if imu is not None:
            t_imu = run.t_s if imu_t is None else imu_t
            ins = np.array([s_to_stamp_ns(t + 100.0) for t in t_imu], dtype=np.int64)
            w.write_series("/stewart/imu/data", "sensor_msgs/msg/Imu", ins, imu, "imu_link")


def column(run: Run, name: str, dof: str) -> np.ndarray:
    return getattr(run, name)[:, dof_index(dof)]
