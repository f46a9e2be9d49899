"""Rigid-body dynamics of the MPI Stewart platform cabin (paper Eqs. 6-7), REP-103.

Generalised velocity ``v = [c_dot (base frame, m/s), omega (body rates p, q, r, rad/s)]`` as in
:mod:`stewart_emulator.core.kinematics`.  With the UGP as reference point, the cog at ``r`` in
the cabin frame and the inertia ``I_u = I_cog + m (|r|^2 I - r r^T)`` about the UGP::

    M(x) v_dot + C(x, v) v + G(x) = J(x)^T f                                     (Eq. 7)

    M = [[m I,             -m T [r]x],     C v = [m T (w x (w x r))],    G = [-m g_vec          ]
         [m [r]x T^T,       I_u     ]]           [w x (I_u w)      ]         [-m r x (T^T g_vec)]

with ``g_vec = (0, 0, -g)`` and ``f`` the six leg forces (N, positive pushing the cabin away
from the base).  With the cog at the UGP this is exactly Eq. 6 written in body rates.
Actuator masses are neglected, as in the paper.
"""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.geometry import InertialParams
from stewart_emulator.core.kinematics import Kinematics, rotation_matrix, skew


class RigidBody:
    """Mass properties of the cabin and the terms of Eq. 7.

    Parameters
    ----------
    inertial : Table 3 mass, cog and inertia (REP-103).
    """

    def __init__(self, inertial: InertialParams) -> None:
        self.inertial = inertial
        self.m = float(inertial.mass_kg)
        self.r = np.array(inertial.cog_m, dtype=float)
        self.i_cog = np.diag(np.array(inertial.inertia_kg_m2, dtype=float))
        self.i_ugp = self.i_cog + self.m * (self.r @ self.r * np.eye(3) - np.outer(self.r, self.r))
        self.g_vec = np.array([0.0, 0.0, -inertial.gravity_m_s2])
        self.r_skew = skew(self.r)
        #: Mass matrix in body coordinates ``[T^T c_dot, omega]`` (constant).
        self.m_body = np.block([[self.m * np.eye(3), -self.m * self.r_skew],
                                [self.m * self.r_skew, self.i_ugp]])
        self.m_body_inv = np.linalg.inv(self.m_body)

    def mass_matrix(self, pose: np.ndarray) -> np.ndarray:
        """``M(x)`` (..., 6, 6) (kg, kg m, kg m^2)."""
        t = rotation_matrix(np.asarray(pose, dtype=float)[..., 3:])
        shape = t.shape[:-2]
        top = np.concatenate([np.broadcast_to(self.m * np.eye(3), shape + (3, 3)),
                              -self.m * t @ self.r_skew], axis=-1)
        bottom = np.concatenate([self.m * self.r_skew @ np.swapaxes(t, -1, -2),
                                 np.broadcast_to(self.i_ugp, shape + (3, 3))], axis=-1)
        return np.concatenate([top, bottom], axis=-2)

    def bias_vector(self, pose: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """Coriolis and centripetal term ``C(x, v) v`` (..., 6) (N, N m)."""
        t = rotation_matrix(np.asarray(pose, dtype=float)[..., 3:])
        w = np.asarray(rate, dtype=float)[..., 3:]
        centripetal = self.m * np.cross(w, np.cross(w, self.r))
        lin = np.einsum("...ij,...j->...i", t, centripetal)
        return np.concatenate([lin, np.cross(w, w @ self.i_ugp)], axis=-1)

    def gravity_vector(self, pose: np.ndarray) -> np.ndarray:
        """Gravity term ``G(x)`` (..., 6) (N, N m): the generalised force the legs must give
        to hold the cabin still."""
        t = rotation_matrix(np.asarray(pose, dtype=float)[..., 3:])
        g_body = np.swapaxes(t, -1, -2) @ self.g_vec
        lin = np.broadcast_to(-self.m * self.g_vec, g_body.shape)
        return np.concatenate([lin, -self.m * np.cross(self.r, g_body)], axis=-1)

    # -- conserved quantities (checks) ------------------------------------------------------
    def kinetic_energy(self, pose: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """``v^T M v / 2`` (...) (J)."""
        m = self.mass_matrix(pose)
        return 0.5 * np.einsum("...i,...ij,...j->...", rate, m, rate)

    def potential_energy(self, pose: np.ndarray, ugp0_m: np.ndarray) -> np.ndarray:
        """Gravitational energy of the cog (...) (J), zero with the UGP at the base origin."""
        pose = np.asarray(pose, dtype=float)
        cog = ugp0_m + pose[..., :3] + rotation_matrix(pose[..., 3:]) @ self.r
        return -self.m * cog @ self.g_vec

    def momentum(self, pose: np.ndarray, rate: np.ndarray,
                 ugp0_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear momentum (..., 3) (kg m/s) and angular momentum about the base origin
        (..., 3) (kg m^2/s), both in the base frame."""
        pose, rate = np.asarray(pose, dtype=float), np.asarray(rate, dtype=float)
        t = rotation_matrix(pose[..., 3:])
        w = rate[..., 3:]
        cog = ugp0_m + pose[..., :3] + t @ self.r
        p = self.m * (rate[..., :3] + t @ np.cross(w, self.r))
        h_cog = t @ (self.i_cog @ w)
        return p, np.cross(cog, p) + h_cog


def inverse_dynamics(kin: Kinematics, body: RigidBody, pose: np.ndarray, rate: np.ndarray,
                     rate_dot: np.ndarray) -> np.ndarray:
    """Leg forces (..., 6) (N) that produce ``rate_dot`` at ``(pose, rate)`` (Eq. 7 solved for
    ``f``): ``f = J^-T (M v_dot + C v + G)``."""
    gen = np.einsum("...ij,...j->...i", body.mass_matrix(pose), rate_dot)
    gen = gen + body.bias_vector(pose, rate) + body.gravity_vector(pose)
    jac_t = np.swapaxes(kin.jacobian(pose), -1, -2)
    return np.linalg.solve(jac_t, gen[..., None])[..., 0]


def forward_dynamics(kin: Kinematics, body: RigidBody, pose: np.ndarray, rate: np.ndarray,
                     leg_forces_n: np.ndarray) -> np.ndarray:
    """Acceleration ``[c_ddot, p_dot, q_dot, r_dot]`` (..., 6) for leg forces (..., 6) (N)."""
    gen = np.einsum("...ji,...j->...i", kin.jacobian(pose), leg_forces_n)
    gen = gen - body.bias_vector(pose, rate) - body.gravity_vector(pose)
    return np.linalg.solve(body.mass_matrix(pose), gen[..., None])[..., 0]


def static_leg_forces(kin: Kinematics, body: RigidBody, pose: np.ndarray) -> np.ndarray:
    """Leg forces (..., 6) (N) holding the cabin at rest at ``pose``: ``J^-T G``."""
    jac_t = np.swapaxes(kin.jacobian(pose), -1, -2)
    return np.linalg.solve(jac_t, body.gravity_vector(pose)[..., None])[..., 0]
