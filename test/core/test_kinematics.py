"""Kinematics of the MPI platform: geometry conversion, IK (Eq. 3), Jacobian (Eq. 4), inverse
acceleration kinematics and Newton-Raphson forward kinematics (Eq. 5)."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.core.frames import euler_rates_to_body, euler_to_matrix
from stewart_emulator.core.geometry import MPI_PARAMS, PAPER_BASE_XY_M, paper_to_rep103
from stewart_emulator.core.kinematics import (MPI_KINEMATICS, pose_rates_to_rate,
                                              rate_to_pose_rates, rotation_matrix)
from stewart_emulator.errors import KinematicsError

KIN = MPI_KINEMATICS
#: Poses well inside Table 1 (fractions of the range), m and rad.
SPAN = np.array([0.15, 0.15, 0.08, 0.15, 0.15, 0.3])


def workspace_poses(n: int, seed: int = 7) -> np.ndarray:
    """``n`` random poses within ``SPAN`` whose legs all stay within the stroke."""
    rng = np.random.default_rng(seed)
    poses = rng.uniform(-1, 1, (4 * n, 6)) * SPAN
    lengths = KIN.leg_lengths(poses)
    ok = np.all((lengths > KIN.l_min) & (lengths < KIN.l_max), axis=1)
    assert ok.sum() >= n
    return poses[ok][:n]


def test_paper_to_rep103_flips_y_z_and_pitch_yaw():
    assert np.allclose(paper_to_rep103(np.array([1.0, 2.0, 3.0])), [1.0, -2.0, -3.0])
    assert np.allclose(paper_to_rep103(np.array([0.1, 0.2, 0.3]), angular=True),
                       [0.1, -0.2, -0.3])
    base = MPI_PARAMS.geometry.base_array()
    assert np.allclose(base[0], [PAPER_BASE_XY_M[0][0], -PAPER_BASE_XY_M[0][1], 0.0])
    assert np.allclose(MPI_PARAMS.inertial.cog_m, [0.025, 0.015, -0.05])
    pitch_lo, pitch_hi = MPI_PARAMS.limits.pose_range[4]
    assert np.isclose(pitch_lo, -np.radians(34)) and np.isclose(pitch_hi, np.radians(32))


def test_rotation_matches_frames_convention():
    rpy = np.random.default_rng(1).uniform(-0.7, 0.7, (20, 3))
    assert np.allclose(rotation_matrix(rpy), euler_to_matrix(rpy), atol=1e-14)


def test_neutral_is_mid_stroke_and_heave_range_matches_table1():
    assert np.allclose(KIN.leg_lengths(np.zeros(6)), KIN.l0)
    reach = []
    for sign in (1, -1):
        z = np.arange(0.0, 0.5, 0.001)
        poses = np.zeros((z.size, 6))
        poses[:, 2] = sign * z
        lengths = KIN.leg_lengths(poses)
        ok = np.all((lengths >= KIN.l_min) & (lengths <= KIN.l_max), axis=1)
        reach.append(z[np.argmin(ok)])
    assert abs(sum(reach) - 0.5) < 0.05  # Table 1: 500 mm of heave


def test_ik_fk_round_trip_across_workspace_in_three_iterations():
    poses = workspace_poses(60)
    rng = np.random.default_rng(3)
    worst = 0
    for pose in poses:
        guess = pose + rng.normal(0, 1, 6) * np.array([2e-3] * 3 + [2e-3] * 3)
        res = KIN.forward(KIN.inverse(pose), guess)
        assert res.residual_m <= 1e-6
        assert np.max(np.abs(res.pose - pose)) < 1e-5
        worst = max(worst, res.iterations)
    assert 1 <= worst <= 3


def test_fk_from_neutral_converges_for_large_poses():
    for pose in workspace_poses(10, seed=11):
        res = KIN.forward(KIN.leg_lengths(pose))
        assert np.max(np.abs(res.pose - pose)) < 1e-5


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(5)
    for pose in workspace_poses(10):
        rate = rng.normal(0, 0.2, 6)
        # move along pose rates that realise the body rate, by central differences
        pose_rate = np.concatenate([rate[:3], np.linalg.solve(
            np.stack([euler_rates_to_body(pose[3:], e) for e in np.eye(3)], axis=1), rate[3:])])
        h = 1e-6
        fd = (KIN.leg_lengths(pose + h * pose_rate)
              - KIN.leg_lengths(pose - h * pose_rate)) / (2 * h)
        assert np.allclose(KIN.jacobian(pose) @ rate, fd, atol=1e-8)


def test_leg_accelerations_match_finite_differences():
    rng = np.random.default_rng(6)
    pose, vel, acc = workspace_poses(1)[0], rng.normal(0, 0.2, 6), rng.normal(0, 1.0, 6)
    h = 1e-5

    def leg_rate(t: float) -> np.ndarray:
        p, v = pose + vel * t + 0.5 * acc * t * t, vel + acc * t
        rate, _ = pose_rates_to_rate(p, v, acc)
        return KIN.leg_rates(p, rate)

    fd = (leg_rate(h) - leg_rate(-h)) / (2 * h)
    rate, rate_dot = pose_rates_to_rate(pose, vel, acc)
    assert np.allclose(KIN.leg_accelerations(pose, rate, rate_dot), fd, atol=1e-7)
    back_vel, back_acc = rate_to_pose_rates(pose, rate, rate_dot)
    assert np.allclose(back_vel, vel) and np.allclose(back_acc, acc, atol=1e-8)


def test_unreachable_pose_and_lengths_raise():
    with pytest.raises(KinematicsError, match="stroke"):
        KIN.inverse(np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0]))
    lengths = KIN.l0.copy()
    lengths[0] = 0.2  # no pose has one leg that short with the others at neutral
    with pytest.raises(KinematicsError):
        KIN.forward(lengths, max_iter=5)
    with pytest.raises(KinematicsError):
        KIN.forward(np.full(6, np.nan))


def test_batch_fk_recovers_a_recording_warm_started():
    t = np.arange(0.0, 8.0, 0.002)
    poses = np.zeros((t.size, 6))
    poses[:, 0] = 0.1 * np.sin(2 * np.pi * t / 4)
    poses[:, 1] = 0.1 * np.cos(2 * np.pi * t / 4) - 0.1
    poses[:, 5] = 0.2 * np.sin(2 * np.pi * 0.3 * t)
    lengths = KIN.leg_lengths(poses)
    solved, iters = KIN.forward_batch(lengths)
    assert np.max(np.abs(solved - poses)) < 1e-6
    assert iters.max() <= 3
    assert np.max(np.abs(KIN.leg_lengths(solved) - lengths)) <= 1e-6
