"""Rigid-body dynamics (Eqs. 6-7): inverse vs forward, statics, conservation laws."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from stewart_emulator.core.dynamics import (RigidBody, forward_dynamics, inverse_dynamics,
                                            static_leg_forces)
from stewart_emulator.core.frames import body_rates_to_euler
from stewart_emulator.core.geometry import MPI_PARAMS, InertialParams
from stewart_emulator.core.kinematics import MPI_KINEMATICS as KIN

BODY = RigidBody(MPI_PARAMS.inertial)


def random_states(n: int, seed: int = 2) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1, 1, (n, 6)) * np.array([0.05, 0.05, 0.03, 0.08, 0.08, 0.15])
    return pose, rng.normal(0, 0.3, (n, 6)), rng.normal(0, 2.0, (n, 6))


def test_mass_matrix_symmetric_positive_and_kinetic_energy():
    pose, rate, _ = random_states(5)
    m = BODY.mass_matrix(pose)
    assert np.allclose(m, np.swapaxes(m, -1, -2))
    assert np.all(np.linalg.eigvalsh(m) > 0)
    # KE from the cog velocity and the inertia about the cog
    t = KIN.leg_vectors(pose)[1]
    w = rate[:, 3:]
    v_cog = rate[:, :3] + np.einsum("nij,nj->ni", t, np.cross(w, BODY.r))
    ke = 0.5 * BODY.m * np.sum(v_cog**2, 1) + 0.5 * np.einsum("ni,ij,nj->n", w, BODY.i_cog, w)
    assert np.allclose(BODY.kinetic_energy(pose, rate), ke)


def test_inverse_and_forward_dynamics_agree():
    pose, rate, acc = random_states(20)
    forces = inverse_dynamics(KIN, BODY, pose, rate, acc)
    assert np.allclose(forward_dynamics(KIN, BODY, pose, rate, forces), acc, atol=1e-9)


def test_static_forces_carry_the_weight():
    forces = static_leg_forces(KIN, BODY, np.zeros(6))
    assert np.allclose(forces, inverse_dynamics(KIN, BODY, np.zeros(6), np.zeros(6),
                                                np.zeros(6)))
    n = KIN.leg_vectors(np.zeros(6))[0] / KIN.l0[:, None]
    assert np.isclose(forces @ n[:, 2], 250.0 * 9.81)
    assert np.all(forces > 0)  # every leg pushes


def _free_flight(body: RigidBody, z0: np.ndarray, t_end_s: float) -> np.ndarray:
    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        pose, rate = z[:6], z[6:]
        acc = forward_dynamics(KIN, body, pose, rate, np.zeros(6))
        return np.concatenate([rate[:3], body_rates_to_euler(pose[3:], rate[3:]), acc])

    return solve_ivp(rhs, (0, t_end_s), z0, rtol=1e-11, atol=1e-12, t_eval=[0, t_end_s]).y.T


def test_energy_conserved_with_no_leg_force():
    z0 = np.array([0.0, 0.0, 0.0, 0.05, -0.03, 0.1, 0.2, -0.1, 0.3, 0.8, -0.5, 1.2])
    z = _free_flight(BODY, z0, 0.5)
    energy = [BODY.kinetic_energy(s[:6], s[6:]) + BODY.potential_energy(s[:6], KIN.ugp0)
              for s in z]
    assert abs(energy[1] - energy[0]) < 1e-7 * abs(energy[0])
    assert abs(z[1, 2] - z[0, 2]) > 0.1  # it did fall: the check is not vacuous


def test_momentum_conserved_without_gravity():
    body = RigidBody(InertialParams(cog_m=MPI_PARAMS.inertial.cog_m, gravity_m_s2=0.0))
    z0 = np.array([0.0, 0.0, 0.0, 0.05, -0.03, 0.1, 0.2, -0.1, 0.3, 0.8, -0.5, 1.2])
    z = _free_flight(body, z0, 0.5)
    (p0, h0), (p1, h1) = (body.momentum(s[:6], s[6:], KIN.ugp0) for s in z)
    assert np.allclose(p0, p1, atol=1e-8) and np.allclose(h0, h1, atol=1e-7)
    assert not np.allclose(z[0, 9:], z[1, 9:], atol=1e-3)  # the body rates do change
