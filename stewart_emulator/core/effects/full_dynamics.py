"""The complete Section III model of the MPI Stewart platform as one coupled 6-DOF block.

Signal path (the paper's Fig. 2), all in REP-103:

1. the commanded pose and its rate go through the inverse kinematics (Eqs. 3-4) to leg length
   and leg velocity references;
2. a leg limiter keeps the references within the Table 1 stroke, velocity and acceleration
   (inactive for any command the platform can perform; each activation is counted);
3. each leg's PD controller, ``Kp = 2 Kc``, ``Kd = 7 Kc`` (Eq. 8), acts on the leg length and
   velocity errors; a static-force feedback ``Ks J^-T G(x)`` at the *current* pose adds the
   force that holds the cabin against gravity -- with ``Ks < 1`` a small static bias is left
   (about 75 um in heave with the paper's values), which the PD loop settles slowly;
4. the rigid cabin (Eq. 7) moves under the leg forces.

Integration
-----------
The closed loop is stiff: the leg damping acting on the cabin mass gives time constants of
0.8 ms (heave) to 14 ms (yaw), while node rates run from 100 Hz to 1 kHz.  The block uses an
*exponential integrator with a frozen linear part*: the loop is linearised once about the
neutral equilibrium (``A``, ``B``); over each sub-step of at most ``max_substep_s`` the linear
part is integrated exactly (matrix exponential, first-order hold on the leg references) and the
nonlinear remainder ``f(z, u) - A z - B u`` is held constant (exponential Euler on the remainder).
At neutral this is the exact discretisation, so small-signal behaviour (the describing function,
Table 4) is right at every rate; away from neutral the remainder carries the geometric and
inertial nonlinearity.  Its stability does not depend on the step: for a stiff mode the
remainder enters with weight ``Delta lambda / lambda``, the relative change of the mode over the
workspace (well below 1), not ``h * lambda``.  Explicit Euler would need steps below 1.45 ms;
implicit Euler would be stable but distort the fast modes at 100 Hz.  Accuracy away from neutral
is set by the sub-step (default 1 ms: one sub-step per tick at 1 kHz, ten at 100 Hz).

Frequency response
------------------
:meth:`FullDynamics.frequency_response` is the small-signal response about neutral, from the
same linearisation (cached per parameter set), for the DOF asked about (commanded over actual
pose in that DOF, the other commands zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from stewart_emulator.core.blocks import Block, BlockState, ParamSpec
from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.dynamics import RigidBody
from stewart_emulator.core.effects.full_dynamics_kernel import (DR_MAX, DT, DV_MAX, G, H, KD,
                                                                KP, KS, M, M_ACT, N_SUB, V_MAX,
                                                                simulate_kernel, step_kernel)
from stewart_emulator.core.effects import jit
from stewart_emulator.core.frames import euler_to_matrix_scalar
from stewart_emulator.core.geometry import (MPI_PARAMS, ControlParams, InertialParams, Limits,
                                            PlatformParams, mpi_params)
from stewart_emulator.core.kinematics import Kinematics, skew
from stewart_emulator.errors import ConfigError, KinematicsError

# --- fast single-pose helpers (the inner loop) ----------------------------------------------


_rot = euler_to_matrix_scalar  # Rz(psi) Ry(theta) Rx(phi), one pose


def _euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """``W`` (3, 3) with Euler-angle rates ``= W @ [p, q, r]``."""
    sr, cr, tp, cp = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])


def _body_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """``E = W^-1`` (3, 3) with ``[p, q, r] = E @`` Euler-angle rates."""
    sr, cr, sp, cp = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def _euler_rate_matrix_dot(phi: float, theta: float, dphi: float, dtheta: float) -> np.ndarray:
    """Time derivative of ``W`` along Euler-angle rates ``dphi, dtheta`` (rad/s)."""
    sr, cr, tp, cp = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    d_phi = np.array([[0.0, cr * tp, -sr * tp], [0.0, -sr, -cr], [0.0, cr / cp, -sr / cp]])
    c2 = cp * cp
    d_theta = np.array([[0.0, sr / c2, cr / c2], [0.0, 0.0, 0.0],
                        [0.0, sr * tp / cp, cr * tp / cp]])
    return d_phi * dphi + d_theta * dtheta


class ClosedLoopPlatform:
    """Right-hand side of the closed loop of Fig. 2 for one state.

    The state ``z`` (12,) is ``[pose offset from neutral (3, m), roll, pitch, yaw (rad),
    c_dot (3, m/s, base frame), p, q, r (rad/s)]``; the input is the leg length reference
    (6, m, absolute) and the leg velocity reference (6, m/s).
    """

    def __init__(self, params: PlatformParams, actuator_mass_kg: float = 0.0) -> None:
        self.params = params
        #: Axial moving mass per actuator (kg; rod, nut and the motor rotor's reflected
        #: inertia), not in the paper's model (Section III.C).  Adds ``m_a J^T J`` to the mass
        #: matrix; the actuators' own Coriolis terms are neglected.  0: the paper's model.
        self.m_act = float(actuator_mass_kg)
        self.kin = Kinematics(params.geometry, params.limits)
        self.body = RigidBody(params.inertial)
        self.cabin_skew = skew(self.kin.cabin)
        self.kp = params.control.kp_n_m
        self.kd = params.control.kd_n_s_m
        self.ks = params.control.ks
        self.m = self.body.m
        self.g = params.inertial.gravity_m_s2
        self.mg = self.m * self.g
        self.r = self.body.r.tolist()

    def legs(self, z6: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Leg lengths (6,), unit vectors (6, 3), rotational Jacobian part (6, 3), ``T``."""
        t = _rot(z6[3], z6[4], z6[5])
        legs = (self.kin.ugp0 + z6[:3]) + self.kin.cabin @ t.T - self.kin.base
        length = np.sqrt(np.einsum("ij,ij->i", legs, legs))
        n = legs / length[:, None]
        return length, n, np.einsum("ijk,ik->ij", self.cabin_skew, n @ t), t

    def command(self, pose: np.ndarray, pose_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leg length (m) and velocity (m/s) references (6,) for a commanded pose and its
        derivative (Euler-angle rates), by Eqs. 3-4."""
        length, n, jr, _ = self.legs(pose)
        w = _body_rate_matrix(pose[3], pose[4]) @ pose_vel[3:]
        return length, n @ pose_vel[:3] + jr @ w

    def rhs(self, z: np.ndarray, ref_len: np.ndarray, ref_rate: np.ndarray) -> np.ndarray:
        """``dz/dt`` (12,) of the closed loop."""
        length, n, jr, t = self.legs(z)
        f = self.kp * (ref_len - length) + self.kd * (ref_rate - n @ z[6:9] - jr @ z[9:12])
        w = z[9:12].tolist()
        body, res = self.body, 1.0 - self.ks  # the static-force feedback cancels Ks of G
        lin = n.T @ f - self.m * (t @ _cross(w, _cross(w, self.r).tolist()))
        lin[2] -= res * self.mg
        g_body = (-self.g * t[2]).tolist()
        rot = jr.T @ f - _cross(w, (body.i_ugp @ z[9:12]).tolist()) + \
            (res * self.m) * _cross(self.r, g_body)
        vec = np.concatenate([t.T @ lin, rot])
        if self.m_act > 0.0:
            jb = np.concatenate([n @ t, jr], axis=1)  # leg rates per body-frame velocity
            y = np.linalg.solve(body.m_body + self.m_act * (jb.T @ jb), vec)
        else:
            y = body.m_body_inv @ vec
        eta_dot = _euler_rate_matrix(z[3], z[4]) @ z[9:12]
        return np.concatenate([z[6:9], eta_dot, t @ y[:3], y[3:]])

    def leg_forces(self, z: np.ndarray, ref_len: np.ndarray, ref_rate: np.ndarray) -> np.ndarray:
        """Total leg forces (6,) (N): PD part plus the static-force feedback."""
        length, n, jr, _ = self.legs(z)
        pd = self.kp * (ref_len - length) + self.kd * (ref_rate - n @ z[6:9] - jr @ z[9:12])
        jac = np.concatenate([n, jr], axis=1)
        return pd + self.ks * np.linalg.solve(jac.T, self.body.gravity_vector(z[:6]))


def _cross(a: list[float], b: list[float]) -> np.ndarray:
    """``a x b`` (3,) for plain 3-sequences (much faster than numpy.cross on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


# --- equilibrium, linearisation, discretisation ---------------------------------------------


def equilibrium(plant: ClosedLoopPlatform, pose_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest state (12,) under a constant command ``pose_cmd`` (6,), and its leg references.

    With ``Ks < 1`` the cabin rests slightly off the command (the static bias); found by
    Newton's method on the accelerations.

    Raises
    ------
    KinematicsError
        If no equilibrium is found (the command is far outside the workspace).
    """
    ref, _ = plant.command(pose_cmd, np.zeros(6))
    z = np.concatenate([pose_cmd, np.zeros(6)])
    zero = np.zeros(6)
    for _ in range(8):
        acc = plant.rhs(z, ref, zero)[6:]
        if np.max(np.abs(acc)) < 1e-10:
            return z, ref
        jac = np.empty((6, 6))
        for j in range(6):
            dz = np.zeros(12)
            dz[j] = 1e-7
            jac[:, j] = (plant.rhs(z + dz, ref, zero)[6:] - acc) / 1e-7
        z[:6] -= np.linalg.solve(jac, acc)
    raise KinematicsError(f"full_dynamics: no rest pose found under command {pose_cmd}")


@dataclass(frozen=True)
class Linearisation:
    """The closed loop linearised about the neutral equilibrium.

    ``dz/dt ~= A (z - z_eq) + B u`` with ``u = [ref_len - ref_eq, ref_rate]`` (12,);
    ``jc0`` (6, 6) maps a small commanded pose to leg references (the Jacobian at neutral).
    """

    z_eq: np.ndarray
    ref_eq: np.ndarray
    a: np.ndarray
    b: np.ndarray
    jc0: np.ndarray


def _numeric_jacobian(fun, x0: np.ndarray, step: float) -> np.ndarray:
    cols = []
    for j in range(x0.shape[0]):
        dx = np.zeros_like(x0)
        dx[j] = step
        cols.append((fun(x0 + dx) - fun(x0 - dx)) / (2 * step))
    return np.stack(cols, axis=1)


@lru_cache(maxsize=32)
def linearise(params: PlatformParams, actuator_mass_kg: float = 0.0) -> Linearisation:
    """Linearisation of :class:`ClosedLoopPlatform` about neutral (cached per parameters)."""
    plant = ClosedLoopPlatform(params, actuator_mass_kg)
    z_eq, ref_eq = equilibrium(plant, np.zeros(6))
    zero = np.zeros(6)
    a = _numeric_jacobian(lambda z: plant.rhs(z, ref_eq, zero), z_eq, 1e-6)
    b = _numeric_jacobian(lambda u: plant.rhs(z_eq, ref_eq + u[:6], u[6:]), np.zeros(12), 1e-6)
    jc0 = plant.kin.jacobian(np.zeros(6))
    return Linearisation(z_eq, ref_eq, a, b, jc0)


@dataclass(frozen=True)
class Discretisation:
    """One sub-step ``h`` (s) of the exponential integrator (see module docstring).

    ``z+ - z_eq = phi (z - z_eq) + g1 u + g2 w + psi f(z, u)`` for input ``u + w t`` over the
    sub-step, where ``phi = e^{Ah} - psi A`` and ``g1 = G1 - psi B`` already remove the linear
    part from the full right-hand side ``f``.
    """

    h_s: float
    phi: np.ndarray
    g1: np.ndarray
    g2: np.ndarray
    psi: np.ndarray


@lru_cache(maxsize=64)
def discretise(params: PlatformParams, h_s: float, actuator_mass_kg: float = 0.0
               ) -> Discretisation:
    """Exact first-order-hold discretisation of the linearisation over ``h_s`` (cached)."""
    from scipy.linalg import expm  # here, not with the module (as core.blocks.foh_matrices)

    lin = linearise(params, actuator_mass_kg)
    n, m = lin.a.shape[0], lin.b.shape[1]
    big = np.zeros((2 * n + m + m, 2 * n + m + m))
    big[:n, :n] = lin.a
    big[:n, n:n + m] = lin.b
    big[n:n + m, n + m:n + 2 * m] = np.eye(m)  # d(u)/dt = w (first-order hold)
    big[:n, n + 2 * m:] = np.eye(n)  # integral of e^{As} for the remainder
    e = expm(big * h_s)
    expa, g1 = e[:n, :n], e[:n, n:n + m]
    g2, psi = e[:n, n + m:n + 2 * m], e[:n, n + 2 * m:]
    return Discretisation(h_s, expa - psi @ lin.a, g1 - psi @ lin.b, g2, psi)


# --- leg limiter --------------------------------------------------------------------------


class LegLimiter:
    """Keeps the leg references within stroke, velocity and acceleration (Table 1).

    Per tick: the length reference is clipped to the stroke and moves at most ``v_max * dt``;
    the velocity reference is clipped to ``v_max`` (zero at a stroke end) and changes at most
    ``a_max * dt``.  Commands within the limits pass unchanged.
    """

    def __init__(self, plant: ClosedLoopPlatform, dt_s: float, ref0: np.ndarray) -> None:
        lim = plant.params.limits
        self.l_min, self.l_max = plant.kin.l_min, plant.kin.l_max
        self.dr_max = lim.max_leg_vel_m_s * dt_s
        self.v_max = lim.max_leg_vel_m_s
        self.dv_max = lim.max_leg_acc_m_s2 * dt_s
        self.dt_s = dt_s
        self.r = ref0.copy()
        self.rd = np.zeros(6)

    def apply(self, l_cmd: np.ndarray, ld_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Limited (length, velocity) references (6,) and whether any limit acted."""
        if (l_cmd.min() - self.l_min.max() >= 0 and l_cmd.max() - self.l_max.min() <= 0
                and np.abs(ld_cmd).max() <= self.v_max
                and np.abs(l_cmd - self.r).max() <= self.dr_max
                and np.abs(ld_cmd - self.rd).max() <= self.dv_max):
            self.r, self.rd = l_cmd, ld_cmd
            return l_cmd, ld_cmd, False
        target = np.clip(l_cmd, self.l_min, self.l_max)
        at_end = target != l_cmd
        v_target = np.where(at_end, 0.0, np.clip(ld_cmd, -self.v_max, self.v_max))
        gap = target - self.r
        dr = np.clip(gap, -self.dr_max, self.dr_max)
        lagging = dr != gap
        v_ff = np.where(lagging, dr / self.dt_s, v_target)
        dv = np.clip(v_ff - self.rd, -self.dv_max, self.dv_max)
        active = bool(np.any(at_end | lagging | (v_target != ld_cmd) | (dv != v_ff - self.rd)))
        self.r = self.r + dr
        self.rd = self.rd + dv
        return self.r, self.rd, active


# --- the block ----------------------------------------------------------------------------


class FullDynamicsState(BlockState):
    """Time stepping of :class:`FullDynamics` (all six DOFs).

    Attributes
    ----------
    saturation_events : ticks on which a leg limit acted.
    """

    def __init__(self, block: "FullDynamics", dt_s: float, pos0: np.ndarray) -> None:
        params, m_act = block.platform_params(), float(block.actuator_mass_kg)
        self.plant = ClosedLoopPlatform(params, m_act)
        self.lin = linearise(params, m_act)
        self.n_sub = max(1, math.ceil(dt_s / block.max_substep_s - 1e-9))
        self.disc = discretise(params, dt_s / self.n_sub, m_act)
        self.dt_s = dt_s
        self.z, ref0 = equilibrium(self.plant, np.asarray(pos0, dtype=float))
        self.limiter = LegLimiter(self.plant, dt_s, ref0)
        self.u = np.concatenate([ref0 - self.lin.ref_eq, np.zeros(6)])
        self.zdot = self.plant.rhs(self.z, ref0, np.zeros(6))
        self.saturation_events = 0
        self._consts = _kernel_constants(self)
        if jit.COMPILED:
            self._warm_kernel()

    def _warm_kernel(self) -> None:
        """Compile (or load from numba's disk cache) the tick kernel now, on copies of the
        state, so that the first real tick does not pay it."""
        z, zdot, u = self.z.copy(), self.zdot.copy(), self.u.copy()
        r, rd = self.limiter.r.copy(), self.limiter.rd.copy()
        pos = np.ascontiguousarray(z[:6])
        step_kernel(pos, np.zeros(6), z, zdot, u, r, rd, *self._consts, np.empty(6),
                    np.empty(6))

    def _kernel_state(self) -> tuple[np.ndarray, ...]:
        """The arrays the kernel updates in place (owned by this state)."""
        for owner, name in ((self, "z"), (self, "zdot"), (self, "u"), (self.limiter, "r"),
                            (self.limiter, "rd")):
            a = getattr(owner, name)
            if not (a.dtype == np.float64 and a.flags.c_contiguous and a.flags.owndata):
                setattr(owner, name, np.array(a, dtype=np.float64))  # never a caller's view
        return self.z, self.zdot, self.u, self.limiter.r, self.limiter.rd

    def step(self, pos, vel, acc):
        """One tick, compiled (:mod:`~stewart_emulator.core.effects.full_dynamics_kernel`;
        the same arithmetic as :meth:`step_reference`, which runs instead when numba's
        compiler is off: faster than the kernel as plain Python)."""
        if not jit.COMPILED:
            return self.step_reference(pos, vel, acc)
        out_vel, out_acc = np.empty(6), np.empty(6)
        got = step_kernel(np.ascontiguousarray(pos, dtype=np.float64),
                          np.ascontiguousarray(vel, dtype=np.float64), *self._kernel_state(),
                          *self._consts, out_vel, out_acc)
        if got < 0:
            raise KinematicsError("full_dynamics: the platform state became non-finite")
        self.saturation_events += got
        return self.z[:6].copy(), out_vel, out_acc

    def run(self, pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, ...]:
        """Ticks over the rows of ``pos``, ``vel`` (n, 6) in one compiled loop: position,
        velocity and acceleration (n, 6) each, as :meth:`step` row by row."""
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        vel = np.ascontiguousarray(vel, dtype=np.float64)
        out = [np.empty_like(pos) for _ in range(3)]
        if not jit.COMPILED:
            for i in range(pos.shape[0]):
                try:
                    out[0][i], out[1][i], out[2][i] = self.step_reference(pos[i], vel[i], None)
                except KinematicsError as err:
                    raise KinematicsError(f"{err} at tick {i}") from err
            return out[0], out[1], out[2]
        got = simulate_kernel(pos, vel, *self._kernel_state(), *self._consts, *out)
        if got < 0:
            raise KinematicsError("full_dynamics: the platform state became non-finite at "
                                  f"tick {-1 - got}")
        self.saturation_events += got
        return out[0], out[1], out[2]

    def step_reference(self, pos, vel, acc):
        """One tick in numpy: the reference the compiled :meth:`step` is tested against."""
        l_cmd, ld_cmd = self.plant.command(pos, vel)
        ref, ref_rate, active = self.limiter.apply(l_cmd, ld_cmd)
        self.saturation_events += active
        u_new = np.concatenate([ref - self.lin.ref_eq, ref_rate])
        d, z_eq = self.disc, self.lin.z_eq
        w = (u_new - self.u) / self.dt_s
        z, zdot = self.z, self.zdot
        for j in range(self.n_sub):
            u_j = self.u + w * (j * d.h_s)
            if j:
                zdot = self.plant.rhs(z, u_j[:6] + self.lin.ref_eq, u_j[6:])
            z = z_eq + d.phi @ (z - z_eq) + d.g1 @ u_j + d.g2 @ w + d.psi @ zdot
        if not np.all(np.isfinite(z)):
            raise KinematicsError("full_dynamics: the platform state became non-finite")
        self.z, self.u = z, u_new
        self.zdot = self.plant.rhs(z, ref, ref_rate)
        return self._outputs()

    def _outputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z, zd = self.z, self.zdot
        eta_dot = zd[3:6]
        wmat = _euler_rate_matrix(z[3], z[4])
        wdot = _euler_rate_matrix_dot(z[3], z[4], eta_dot[0], eta_dot[1])
        eta_ddot = wmat @ zd[9:12] + wdot @ z[9:12]
        return (z[:6].copy(), np.concatenate([z[6:9], eta_dot]),
                np.concatenate([zd[6:9], eta_ddot]))

    def output(self):
        return self.z[:6].copy()

    def leg_forces(self) -> np.ndarray:
        """Current leg forces (6,) (N)."""
        ref = self.u[:6] + self.lin.ref_eq
        return self.plant.leg_forces(self.z, ref, self.u[6:])

    def adopt(self, other: BlockState) -> None:
        if isinstance(other, FullDynamicsState):
            self.z, self.zdot = other.z.copy(), other.zdot.copy()
            self.limiter.r, self.limiter.rd = other.limiter.r.copy(), other.limiter.rd.copy()
            self.u = np.concatenate([other.limiter.r - self.lin.ref_eq, other.limiter.rd])


def _kernel_constants(st: FullDynamicsState) -> tuple[np.ndarray, ...]:
    """The kernel's constant arguments (after the state's) for one state."""
    plant, lim, d, lin = st.plant, st.limiter, st.disc, st.lin
    cst = np.zeros(12)
    cst[KP], cst[KD], cst[KS], cst[M], cst[G] = plant.kp, plant.kd, plant.ks, plant.m, plant.g
    cst[M_ACT], cst[DR_MAX], cst[V_MAX], cst[DV_MAX] = plant.m_act, lim.dr_max, lim.v_max, \
        lim.dv_max
    cst[DT], cst[H], cst[N_SUB] = st.dt_s, d.h_s, st.n_sub
    kin, body = plant.kin, plant.body

    def c(a) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.float64)

    return (c(kin.ugp0), c(kin.cabin), c(kin.base), c(body.r), c(body.i_ugp), c(body.m_body),
            c(body.m_body_inv), c(np.broadcast_to(lim.l_min, (6,))),
            c(np.broadcast_to(lim.l_max, (6,))), c(lin.z_eq), c(lin.ref_eq), c(d.phi), c(d.g1),
            c(d.g2), c(d.psi), cst)


_D = MPI_PARAMS


def _spec(unit: str, lo: float, hi: float, doc: str, log: bool = True) -> ParamSpec:
    return ParamSpec(unit, lo=lo, hi=hi, lo_open=log, log=log, doc=doc)


class FullDynamics(Block):
    """Section III model: inverse kinematics, PD leg control with static-force feedback, leg
    limits and the rigid cabin (Eqs. 3-8, Tables 1-3).  Coupled: always all six DOFs.

    Inputs and outputs are poses relative to neutral with their time derivatives (Euler-angle
    rates for the angles), REP-103.  A new state starts at rest under a command held at
    ``pos0`` (so it starts at ``pos0`` minus the small static bias).
    """

    effect = "full_dynamics"
    linear = False
    summary = "complete Section III platform model (kinematics, rigid body, PD leg control)"
    PARAMS = {
        "kc": _spec("N/m", 0.0, 1e8, "general controller gain Kc; Kp = 2 Kc, Kd = 7 Kc"),
        "ks": ParamSpec("-", lo=0.0, hi=1.5, guess=1.0, doc="static-force feedback gain Ks"),
        "mass_kg": _spec("kg", 0.0, 1e5, "cabin mass m_c"),
        "cog_x_m": ParamSpec("m", lo=-1.0, hi=1.0, doc="cog x in the cabin frame (REP-103)"),
        "cog_y_m": ParamSpec("m", lo=-1.0, hi=1.0, doc="cog y in the cabin frame (REP-103)"),
        "cog_z_m": ParamSpec("m", lo=-1.0, hi=1.0, doc="cog z in the cabin frame (REP-103)"),
        "ixx_kg_m2": _spec("kg m^2", 0.0, 1e5, "roll inertia about the cog"),
        "iyy_kg_m2": _spec("kg m^2", 0.0, 1e5, "pitch inertia about the cog"),
        "izz_kg_m2": _spec("kg m^2", 0.0, 1e5, "yaw inertia about the cog"),
        "neutral_height_m": _spec("m", 0.3, 3.0, "UGP above the base gimbal plane at neutral"),
        "stroke_m": _spec("m", 0.0, 5.0, "actuator stroke"),
        "max_leg_vel_m_s": _spec("m/s", 0.0, 100.0, "actuator velocity limit"),
        "max_leg_acc_m_s2": _spec("m/s^2", 0.0, 1000.0, "actuator acceleration limit"),
        "max_substep_s": _spec("s", 0.0, 0.01, "largest internal integration step"),
        "actuator_mass_kg": ParamSpec("kg", lo=0.0, hi=1000.0, guess=0.0,
                                      doc="axial moving mass per actuator (not in the paper's "
                                      "model; 0 = the paper's model)"),
    }
    DEFAULTS = {
        "kc": _D.control.kc_n_m, "ks": _D.control.ks, "mass_kg": _D.inertial.mass_kg,
        "cog_x_m": _D.inertial.cog_m[0], "cog_y_m": _D.inertial.cog_m[1],
        "cog_z_m": _D.inertial.cog_m[2], "ixx_kg_m2": _D.inertial.inertia_kg_m2[0],
        "iyy_kg_m2": _D.inertial.inertia_kg_m2[1], "izz_kg_m2": _D.inertial.inertia_kg_m2[2],
        "neutral_height_m": _D.geometry.neutral_height_m, "stroke_m": _D.limits.stroke_m,
        "max_leg_vel_m_s": _D.limits.max_leg_vel_m_s,
        "max_leg_acc_m_s2": _D.limits.max_leg_acc_m_s2, "max_substep_s": 0.001,
        "actuator_mass_kg": 0.0,
    }

    def _validate(self) -> None:
        if self.dofs != DOFS:
            raise ConfigError("full_dynamics is a coupled 6-DOF model: it applies to all six "
                              "DOFs and takes no 'dofs' list")

    def platform_params(self) -> PlatformParams:
        """The block's parameters as a :class:`PlatformParams` record."""
        base = mpi_params(self.neutral_height_m)
        inertial = InertialParams(self.mass_kg, (self.cog_x_m, self.cog_y_m, self.cog_z_m),
                                  (self.ixx_kg_m2, self.iyy_kg_m2, self.izz_kg_m2))
        limits = Limits(self.stroke_m, self.max_leg_vel_m_s, self.max_leg_acc_m_s2,
                        base.limits.pose_range)
        return PlatformParams(base.geometry, inertial, ControlParams(self.kc, self.ks), limits)

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        """Small-signal response about neutral in ``dof`` (required: the block is coupled).

        ``amplitude`` is accepted for the protocol but not used: within the leg limits the
        model is close to linear for the paper's test signals.
        """
        if dof is None:
            raise ConfigError("full_dynamics is coupled: frequency_response needs a dof")
        f = np.asarray(freq_hz, dtype=float)
        j = dof_index(dof)
        p, m_act = self.platform_params(), float(self.actuator_mass_kg)
        h = [small_signal_matrix(p, float(fi), m_act)[j, j] for fi in f.ravel()]
        return np.array(h, dtype=complex).reshape(f.shape)

    def new_state(self, dt_s, pos0):
        if not dt_s > 0:
            raise ConfigError(f"full_dynamics needs a positive step, got {dt_s}")
        return FullDynamicsState(self, float(dt_s), np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        """Batch response in one compiled loop (:meth:`FullDynamicsState.run`)."""
        return self.new_state(dt_s, pos[0].copy()).run(pos, vel)


@lru_cache(maxsize=4096)
def small_signal_matrix(params: PlatformParams, freq_hz: float,
                        actuator_mass_kg: float = 0.0) -> np.ndarray:
    """Commanded-to-actual pose response matrix (6, 6) about neutral at ``freq_hz`` (cached)."""
    lin = linearise(params, actuator_mass_kg)
    s = 2j * np.pi * freq_hz
    inp = (lin.b[:, :6] + s * lin.b[:, 6:]) @ lin.jc0
    x = np.linalg.solve(s * np.eye(12) - lin.a, inp)
    return x[:6]


@jit.on_prepare
def _load_tick_kernel() -> None:
    """The tick kernel loaded (from numba's cache, else compiled) for its one signature, by
    a state of the paper's platform made and dropped: what :func:`~stewart_emulator.core.
    effects.jit.prepare` runs before a real-time loop's first tick, so that a switch to the
    complete model at run time needs neither numba's targets nor this kernel loaded then."""
    FullDynamics().new_state(0.002, np.zeros(6))

