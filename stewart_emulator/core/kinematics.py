"""Kinematics of the MPI Stewart platform (paper Eqs. 3-5), REP-103 throughout.

A *pose* is the 6-vector ``surge, sway, heave, roll, pitch, yaw`` relative to the neutral pose
(m, rad; Z-Y-X Euler angles as in :mod:`stewart_emulator.core.frames`).  A *rate* is
``[c_dot (3, m/s, base frame), omega (3, rad/s, body rates p, q, r)]`` -- the paper's Eq. 2
velocity vector, which the Jacobian of Eq. 4 maps to leg velocities.  All functions accept
leading batch dimensions (``(..., 6)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stewart_emulator.core.frames import body_rates_to_euler, euler_rates_to_body
from stewart_emulator.core.geometry import MPI_PARAMS, Limits, PlatformGeometry
from stewart_emulator.errors import KinematicsError

#: Largest Newton update (m or rad) accepted; a larger one means a (near-)singular Jacobian.
MAX_NEWTON_STEP = 1.0


def rotation_matrix(rpy: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (..., 3, 3) from angles (..., 3) (rad).

    The same convention as :func:`frames.euler_to_matrix` (a test checks it), written out
    directly because it sits in the inner loop of the dynamics.
    """
    rpy = np.asarray(rpy, dtype=float)
    c, s = np.cos(rpy), np.sin(rpy)
    cr, cp, cy = c[..., 0], c[..., 1], c[..., 2]
    sr, sp, sy = s[..., 0], s[..., 1], s[..., 2]
    rows = (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (..., 3, 3) with ``skew(v) @ w == cross(v, w)``."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1),
                     np.stack([-y, x, z], -1)], -2)


def pose_rates_to_rate(pose: np.ndarray, pose_vel: np.ndarray,
                       pose_acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose derivatives (Euler-angle rates) to ``rate`` and ``rate_dot`` (body rates).

    Parameters
    ----------
    pose, pose_vel, pose_acc : (..., 6) pose and its first two time derivatives.

    Returns
    -------
    rate, rate_dot : (..., 6) ``[c_dot, p, q, r]`` and its derivative; the angular part of
        ``rate_dot`` is the time derivative of the body rates along the motion (a central
        difference over +-1e-5 s of the Euler-rate map, exact to ~1e-10).
    """
    pose, vel, acc = (np.asarray(a, dtype=float) for a in (pose, pose_vel, pose_acc))
    eps = 1e-5
    w = euler_rates_to_body(pose[..., 3:], vel[..., 3:])
    wp = euler_rates_to_body(pose[..., 3:] + eps * vel[..., 3:], vel[..., 3:] + eps * acc[..., 3:])
    wm = euler_rates_to_body(pose[..., 3:] - eps * vel[..., 3:], vel[..., 3:] - eps * acc[..., 3:])
    return (np.concatenate([vel[..., :3], w], -1),
            np.concatenate([acc[..., :3], (wp - wm) / (2 * eps)], -1))


def rate_to_pose_rates(pose: np.ndarray, rate: np.ndarray,
                       rate_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`pose_rates_to_rate`: ``(pose_vel, pose_acc)`` (..., 6)."""
    pose, rate, rd = (np.asarray(a, dtype=float) for a in (pose, rate, rate_dot))
    eps = 1e-5
    e = body_rates_to_euler(pose[..., 3:], rate[..., 3:])
    ep = body_rates_to_euler(pose[..., 3:] + eps * e, rate[..., 3:] + eps * rd[..., 3:])
    em = body_rates_to_euler(pose[..., 3:] - eps * e, rate[..., 3:] - eps * rd[..., 3:])
    return (np.concatenate([rate[..., :3], e], -1),
            np.concatenate([rd[..., :3], (ep - em) / (2 * eps)], -1))


@dataclass(frozen=True)
class FKResult:
    """Result of one forward-kinematics solve.

    Attributes
    ----------
    pose : (6,) pose relative to neutral (m, rad).
    iterations : Newton updates made (0 when the guess already met the tolerance).
    residual_m : largest leg-length mismatch left (m).
    """

    pose: np.ndarray
    iterations: int
    residual_m: float


class Kinematics:
    """Inverse and forward kinematics of one platform geometry.

    Parameters
    ----------
    geometry : gimbal locations and neutral height (REP-103).
    limits : stroke used by :meth:`check_stroke` (Table 1).
    """

    def __init__(self, geometry: PlatformGeometry = MPI_PARAMS.geometry,
                 limits: Limits = MPI_PARAMS.limits) -> None:
        self.geometry = geometry
        self.limits = limits
        self.base = geometry.base_array()
        self.cabin = geometry.cabin_array()
        self.ugp0 = geometry.neutral_ugp_m()
        self._cabin_skew = skew(self.cabin)
        self.l0 = geometry.neutral_leg_lengths_m()
        self.l_min = self.l0 - 0.5 * limits.stroke_m
        self.l_max = self.l0 + 0.5 * limits.stroke_m

    # -- inverse position and rate kinematics -----------------------------------------------
    def leg_vectors(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 3 ``l = c + T a - b``: leg vectors (..., 6, 3) (m) and ``T`` (..., 3, 3)."""
        pose = np.asarray(pose, dtype=float)
        t = rotation_matrix(pose[..., 3:])
        c = self.ugp0 + pose[..., :3]
        legs = c[..., None, :] + self.cabin @ np.swapaxes(t, -1, -2) - self.base
        return legs, t

    def leg_lengths(self, pose: np.ndarray) -> np.ndarray:
        """Leg lengths (..., 6) (m) of ``pose`` (..., 6)."""
        return np.linalg.norm(self.leg_vectors(pose)[0], axis=-1)

    def inverse(self, pose: np.ndarray) -> np.ndarray:
        """Leg lengths (..., 6) (m); raises :class:`KinematicsError` outside the stroke."""
        lengths = self.leg_lengths(pose)
        self.check_stroke(lengths)
        return lengths

    def check_stroke(self, lengths_m: np.ndarray) -> None:
        """Raise :class:`KinematicsError` if any leg length (m) lies outside the stroke."""
        lengths_m = np.asarray(lengths_m, dtype=float)
        bad = (lengths_m < self.l_min - 1e-9) | (lengths_m > self.l_max + 1e-9)
        if not np.all(np.isfinite(lengths_m)) or np.any(bad):
            idx = np.argwhere(bad | ~np.isfinite(lengths_m))[0]
            leg = int(idx[-1])
            raise KinematicsError(
                f"unreachable: leg {leg + 1} would be {float(lengths_m[tuple(idx)]):.4f} m, "
                f"outside its stroke [{self.l_min[leg]:.4f}, {self.l_max[leg]:.4f}] m")

    def _jacobian_from(self, legs: np.ndarray, t: np.ndarray) -> np.ndarray:
        n = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
        n_body = n @ t  # rows T^T n_i
        return np.concatenate([n, np.einsum("ijk,...ik->...ij", self._cabin_skew, n_body)], -1)

    def jacobian(self, pose: np.ndarray) -> np.ndarray:
        """Eq. 4 Jacobian (..., 6, 6): leg velocities = J @ [c_dot, p, q, r].

        Row i is ``[n_i, a_i x (T^T n_i)]`` with ``n_i`` the unit leg vector (base frame)
        and ``a_i`` the cabin gimbal (cabin frame).
        """
        return self._jacobian_from(*self.leg_vectors(pose))

    def leg_rates(self, pose: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """Leg velocities (..., 6) (m/s) for a rate ``[c_dot, p, q, r]`` (..., 6)."""
        return np.einsum("...ij,...j->...i", self.jacobian(pose), rate)

    def leg_accelerations(self, pose: np.ndarray, rate: np.ndarray,
                          rate_dot: np.ndarray) -> np.ndarray:
        """Inverse acceleration kinematics: leg accelerations (..., 6) (m/s^2).

        Parameters
        ----------
        pose, rate : as above; ``rate_dot`` is ``[c_ddot, p_dot, q_dot, r_dot]`` (..., 6).

        Notes
        -----
        With ``v_i = c_dot + T (w x a_i)`` and ``a_i' = c_ddot + T (w_dot x a_i + w x (w x a_i))``
        the gimbal velocity and acceleration, ``l_ddot = n . a_i' + (|v_i|^2 - l_dot^2) / l``.
        """
        legs, t = self.leg_vectors(pose)
        length = np.linalg.norm(legs, axis=-1)
        n = legs / length[..., None]
        w, wd = np.asarray(rate)[..., None, 3:], np.asarray(rate_dot)[..., None, 3:]
        wa = np.cross(w, self.cabin)
        vel = np.asarray(rate)[..., None, :3] + wa @ np.swapaxes(t, -1, -2)
        acc_body = np.cross(wd, self.cabin) + np.cross(w, wa)
        acc = np.asarray(rate_dot)[..., None, :3] + acc_body @ np.swapaxes(t, -1, -2)
        ldot = np.sum(n * vel, axis=-1)
        return np.sum(n * acc, axis=-1) + (np.sum(vel * vel, axis=-1) - ldot**2) / length

    # -- forward kinematics ----------------------------------------------------------------
    def newton_update(self, pose: np.ndarray, lengths_m: np.ndarray) -> tuple[np.ndarray, ...]:
        """One Eq. 5 update on poses (..., 6): returns (new pose, mismatch before it).

        The body-rate step ``J^-1 (l_meas - l(x))`` is mapped to Euler angles with the
        Euler-rate matrix at the current pose.
        """
        legs, t = self.leg_vectors(pose)
        mismatch = lengths_m - np.linalg.norm(legs, axis=-1)
        return self._step(pose, legs, t, mismatch), mismatch

    def _step(self, pose: np.ndarray, legs: np.ndarray, t: np.ndarray,
              mismatch: np.ndarray) -> np.ndarray:
        step = np.linalg.solve(self._jacobian_from(legs, t), mismatch[..., None])[..., 0]
        ang = body_rates_to_euler(pose[..., 3:], step[..., 3:])
        return np.concatenate([pose[..., :3] + step[..., :3], pose[..., 3:] + ang], -1)

    def forward(self, lengths_m: np.ndarray, guess: np.ndarray | None = None,
                tol_m: float = 1e-6, max_iter: int = 10) -> FKResult:
        """Forward kinematics by Newton-Raphson (Eq. 5) from ``guess`` (default neutral).

        Raises
        ------
        KinematicsError
            Non-finite lengths, a singular Jacobian, or no convergence to ``tol_m`` (m) in
            ``max_iter`` updates.
        """
        lengths_m = np.asarray(lengths_m, dtype=float)
        if lengths_m.shape != (6,) or not np.all(np.isfinite(lengths_m)):
            raise KinematicsError(f"forward kinematics needs 6 finite leg lengths, got "
                                  f"{lengths_m!r}")
        pose = np.zeros(6) if guess is None else np.asarray(guess, dtype=float).copy()
        for it in range(max_iter + 1):
            legs, t = self.leg_vectors(pose)
            mismatch = lengths_m - np.sqrt(np.einsum("ij,ij->i", legs, legs))
            residual = float(np.max(np.abs(mismatch)))
            if residual <= tol_m:
                return FKResult(pose, it, residual)
            if it == max_iter:
                break
            try:
                new = self._step(pose, legs, t, mismatch)
            except np.linalg.LinAlgError:
                new = np.full(6, np.nan)
            if not np.all(np.isfinite(new)) or np.max(np.abs(new - pose)) > MAX_NEWTON_STEP:
                raise KinematicsError(f"forward kinematics hit a singular pose near "
                                      f"{np.round(pose, 4)} (lengths {np.round(lengths_m, 4)} m)")
            pose = new
        raise KinematicsError(
            f"forward kinematics did not converge: leg mismatch {residual:.2e} m after "
            f"{max_iter} iterations (lengths {np.round(lengths_m, 4)} m unreachable?)")

    def forward_batch(self, lengths_m: np.ndarray, guess: np.ndarray | None = None,
                      tol_m: float = 1e-6, max_iter: int = 10,
                      chunk: int = 64) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of a whole recording (n, 6), vectorised and warm-started.

        The trajectory is cut into chunks of ``chunk`` samples; every sample of a chunk starts
        from the previous chunk's last solution plus one linearised step (the warm start
        along the trajectory), then all samples of the chunk take Newton updates together.

        Returns
        -------
        poses : (n, 6) (m, rad).
        iterations : (n,) Newton updates per sample (the linearised start counts as one).

        Raises
        ------
        KinematicsError
            If any sample does not converge (the message names the first one).
        """
        lengths_m = np.asarray(lengths_m, dtype=float)
        if lengths_m.ndim != 2 or lengths_m.shape[1] != 6 or not np.all(np.isfinite(lengths_m)):
            raise KinematicsError(f"forward_batch needs finite lengths (n, 6), got "
                                  f"{lengths_m.shape}")
        poses = np.empty_like(lengths_m)
        iters = np.zeros(lengths_m.shape[0], dtype=int)
        last = np.zeros(6) if guess is None else np.asarray(guess, dtype=float)
        for start in range(0, lengths_m.shape[0], chunk):
            block = lengths_m[start:start + chunk]
            p, it = self._solve_chunk(block, last, tol_m, max_iter, start)
            poses[start:start + chunk], iters[start:start + chunk] = p, it
            last = p[-1]
        return poses, iters

    def _solve_chunk(self, lengths_m: np.ndarray, warm: np.ndarray, tol_m: float,
                     max_iter: int, offset: int) -> tuple[np.ndarray, np.ndarray]:
        legs, t = self.leg_vectors(warm)
        jac = self._jacobian_from(legs, t)
        step = np.linalg.solve(jac, (lengths_m - np.linalg.norm(legs, axis=-1)).T).T
        ang = body_rates_to_euler(np.broadcast_to(warm[3:], step[:, 3:].shape), step[:, 3:])
        pose = np.concatenate([warm[:3] + step[:, :3], warm[3:] + ang], axis=1)
        iters = np.ones(lengths_m.shape[0], dtype=int)
        for _ in range(max_iter):
            new, mismatch = self.newton_update(pose, lengths_m)
            todo = np.max(np.abs(mismatch), axis=1) > tol_m
            if not np.any(todo):
                return pose, iters
            pose = np.where(todo[:, None], new, pose)
            iters += todo
        bad = int(np.argmax(np.max(np.abs(lengths_m - self.leg_lengths(pose)), axis=1) > tol_m))
        raise KinematicsError(f"forward kinematics did not converge at sample {offset + bad} "
                              f"within {max_iter} iterations")


MPI_KINEMATICS = Kinematics()
