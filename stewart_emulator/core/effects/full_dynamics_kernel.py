"""Compiled time stepping of :class:`~stewart_emulator.core.effects.full_dynamics.FullDynamics`.

The same arithmetic as :class:`~stewart_emulator.core.effects.full_dynamics.ClosedLoopPlatform`
(``command``, ``rhs``), :class:`~stewart_emulator.core.effects.full_dynamics.LegLimiter` and the
exponential integrator of ``FullDynamicsState.step``, written as scalar loops so that numba
compiles it (:mod:`stewart_emulator.core.effects.jit`).  The numpy classes stay the reference:
they linearise, find the rest pose and are what the kernel is tested against (to 1e-12).

A numpy tick costs about 150 us of interpreter overhead on 6x3 arrays; the compiled one a few
microseconds, so a minute of the complete model at 1 kHz simulates in a fraction of a second
instead of ten (the diagnosis's base, the emulator node's tick).

Arrays are float64 and C-contiguous.  ``cst`` packs the scalars
``[kp, kd, ks, m, g, m_act, dr_max, v_max, dv_max, dt_s, h_s, n_sub]``.
"""

from __future__ import annotations

import math

import numpy as np

from stewart_emulator.core.effects.jit import njit

#: Indices into the kernel's scalar array.
KP, KD, KS, M, G, M_ACT, DR_MAX, V_MAX, DV_MAX, DT, H, N_SUB = range(12)


@njit
def _rot(phi, theta, psi):
    cr, sr = math.cos(phi), math.sin(phi)
    cp, sp = math.cos(theta), math.sin(theta)
    cy, sy = math.cos(psi), math.sin(psi)
    t = np.empty((3, 3))
    t[0, 0], t[0, 1], t[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    t[1, 0], t[1, 1], t[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    t[2, 0], t[2, 1], t[2, 2] = -sp, cp * sr, cp * cr
    return t


@njit
def _legs(z, ugp0, cabin, base, length, n, jr):
    """Leg lengths, unit vectors and rotational Jacobian rows into ``length`` (6,), ``n``
    (6, 3), ``jr`` (6, 3); returns ``T`` (3, 3)."""
    t = _rot(z[3], z[4], z[5])
    for i in range(6):
        lv = np.empty(3)
        for a in range(3):
            lv[a] = (ugp0[a] + z[a] + t[a, 0] * cabin[i, 0] + t[a, 1] * cabin[i, 1]
                     + t[a, 2] * cabin[i, 2] - base[i, a])
        ln = math.sqrt(lv[0] * lv[0] + lv[1] * lv[1] + lv[2] * lv[2])
        length[i] = ln
        for a in range(3):
            n[i, a] = lv[a] / ln
        # n in the cabin frame, T^T n; jr = a_i x (T^T n)
        nb0 = t[0, 0] * n[i, 0] + t[1, 0] * n[i, 1] + t[2, 0] * n[i, 2]
        nb1 = t[0, 1] * n[i, 0] + t[1, 1] * n[i, 1] + t[2, 1] * n[i, 2]
        nb2 = t[0, 2] * n[i, 0] + t[1, 2] * n[i, 1] + t[2, 2] * n[i, 2]
        c0, c1, c2 = cabin[i, 0], cabin[i, 1], cabin[i, 2]
        jr[i, 0] = c1 * nb2 - c2 * nb1
        jr[i, 1] = c2 * nb0 - c0 * nb2
        jr[i, 2] = c0 * nb1 - c1 * nb0
    return t


@njit
def _command(pose, pose_vel, ugp0, cabin, base, l_cmd, ld_cmd):
    """Eqs. 3-4: leg length and velocity references for a pose and its Euler-angle rates."""
    n, jr = np.empty((6, 3)), np.empty((6, 3))
    _legs(pose, ugp0, cabin, base, l_cmd, n, jr)
    sr, cr = math.sin(pose[3]), math.cos(pose[3])
    sp, cp = math.sin(pose[4]), math.cos(pose[4])
    w0 = pose_vel[3] - sp * pose_vel[5]
    w1 = cr * pose_vel[4] + sr * cp * pose_vel[5]
    w2 = -sr * pose_vel[4] + cr * cp * pose_vel[5]
    for i in range(6):
        ld_cmd[i] = (n[i, 0] * pose_vel[0] + n[i, 1] * pose_vel[1] + n[i, 2] * pose_vel[2]
                     + jr[i, 0] * w0 + jr[i, 1] * w1 + jr[i, 2] * w2)


@njit
def _rhs(z, ref_len, ref_rate, ugp0, cabin, base, r, i_ugp, m_body, m_body_inv, cst, out):
    """``dz/dt`` (12,) of the closed loop into ``out``."""
    length, n, jr = np.empty(6), np.empty((6, 3)), np.empty((6, 3))
    t = _legs(z, ugp0, cabin, base, length, n, jr)
    kp, kd, m, g = cst[KP], cst[KD], cst[M], cst[G]
    res = 1.0 - cst[KS]
    w0, w1, w2 = z[9], z[10], z[11]
    f = np.empty(6)
    for i in range(6):
        rate = (n[i, 0] * z[6] + n[i, 1] * z[7] + n[i, 2] * z[8]
                + jr[i, 0] * w0 + jr[i, 1] * w1 + jr[i, 2] * w2)
        f[i] = kp * (ref_len[i] - length[i]) + kd * (ref_rate[i] - rate)
    # m T (w x (w x r))
    a0 = w1 * r[2] - w2 * r[1]
    a1 = w2 * r[0] - w0 * r[2]
    a2 = w0 * r[1] - w1 * r[0]
    b0 = w1 * a2 - w2 * a1
    b1 = w2 * a0 - w0 * a2
    b2 = w0 * a1 - w1 * a0
    lin = np.empty(3)
    rot = np.empty(3)
    for a in range(3):
        s_lin, s_rot = 0.0, 0.0
        for i in range(6):
            s_lin += n[i, a] * f[i]
            s_rot += jr[i, a] * f[i]
        lin[a] = s_lin - m * (t[a, 0] * b0 + t[a, 1] * b1 + t[a, 2] * b2)
        rot[a] = s_rot
    lin[2] -= res * m * g
    # w x (I_u w)
    iw0 = i_ugp[0, 0] * w0 + i_ugp[0, 1] * w1 + i_ugp[0, 2] * w2
    iw1 = i_ugp[1, 0] * w0 + i_ugp[1, 1] * w1 + i_ugp[1, 2] * w2
    iw2 = i_ugp[2, 0] * w0 + i_ugp[2, 1] * w1 + i_ugp[2, 2] * w2
    gb0, gb1, gb2 = -g * t[2, 0], -g * t[2, 1], -g * t[2, 2]
    rot[0] += -(w1 * iw2 - w2 * iw1) + res * m * (r[1] * gb2 - r[2] * gb1)
    rot[1] += -(w2 * iw0 - w0 * iw2) + res * m * (r[2] * gb0 - r[0] * gb2)
    rot[2] += -(w0 * iw1 - w1 * iw0) + res * m * (r[0] * gb1 - r[1] * gb0)
    vec = np.empty(6)
    for a in range(3):
        vec[a] = t[0, a] * lin[0] + t[1, a] * lin[1] + t[2, a] * lin[2]
        vec[3 + a] = rot[a]
    if cst[M_ACT] > 0.0:
        jb = np.empty((6, 6))
        for i in range(6):
            for a in range(3):
                jb[i, a] = n[i, 0] * t[0, a] + n[i, 1] * t[1, a] + n[i, 2] * t[2, a]
                jb[i, 3 + a] = jr[i, a]
        y = np.linalg.solve(m_body + cst[M_ACT] * (jb.T @ jb), vec)
    else:
        y = m_body_inv @ vec
    sr, cr = math.sin(z[3]), math.cos(z[3])
    tp, cp = math.tan(z[4]), math.cos(z[4])
    for a in range(3):
        out[a] = z[6 + a]
        out[6 + a] = t[a, 0] * y[0] + t[a, 1] * y[1] + t[a, 2] * y[2]
        out[9 + a] = y[3 + a]
    out[3] = w0 + sr * tp * w1 + cr * tp * w2
    out[4] = cr * w1 - sr * w2
    out[5] = (sr * w1 + cr * w2) / cp


@njit
def _limit(l_cmd, ld_cmd, l_min, l_max, cst, lim_r, lim_rd):
    """:meth:`LegLimiter.apply` on the limiter state ``lim_r``, ``lim_rd`` (6,) in place;
    returns whether a limit acted."""
    dr_max, v_max, dv_max, dt = cst[DR_MAX], cst[V_MAX], cst[DV_MAX], cst[DT]
    inside = True
    for i in range(6):
        if (l_cmd[i] < l_min[i] or l_cmd[i] > l_max[i] or abs(ld_cmd[i]) > v_max
                or abs(l_cmd[i] - lim_r[i]) > dr_max or abs(ld_cmd[i] - lim_rd[i]) > dv_max):
            inside = False
            break
    if inside:
        for i in range(6):
            lim_r[i], lim_rd[i] = l_cmd[i], ld_cmd[i]
        return False
    active = False
    for i in range(6):
        target = min(max(l_cmd[i], l_min[i]), l_max[i])
        at_end = target != l_cmd[i]
        v_target = 0.0 if at_end else min(max(ld_cmd[i], -v_max), v_max)
        gap = target - lim_r[i]
        dr = min(max(gap, -dr_max), dr_max)
        lagging = dr != gap
        v_ff = dr / dt if lagging else v_target
        want = v_ff - lim_rd[i]
        dv = min(max(want, -dv_max), dv_max)
        active = active or at_end or lagging or v_target != ld_cmd[i] or dv != want
        lim_r[i] += dr
        lim_rd[i] += dv
    return active


@njit
def step_kernel(pos, vel, z, zdot, u, lim_r, lim_rd, ugp0, cabin, base, r, i_ugp, m_body,
                m_body_inv, l_min, l_max, z_eq, ref_eq, phi, g1, g2, psi, cst, out_vel,
                out_acc):
    """One tick: updates ``z``, ``zdot``, ``u`` and the limiter state in place, writes the
    Euler-angle rates and accelerations into ``out_vel``, ``out_acc`` (6,).

    Returns ``1`` if a leg limit acted, ``0`` if not, ``-1`` if the state became non-finite
    (the state is then left as it was).
    """
    l_cmd, ld_cmd = np.empty(6), np.empty(6)
    _command(pos, vel, ugp0, cabin, base, l_cmd, ld_cmd)
    active = _limit(l_cmd, ld_cmd, l_min, l_max, cst, lim_r, lim_rd)
    u_new, w = np.empty(12), np.empty(12)
    dt, h, n_sub = cst[DT], cst[H], int(cst[N_SUB])
    for i in range(6):
        u_new[i] = lim_r[i] - ref_eq[i]
        u_new[6 + i] = lim_rd[i]
    for k in range(12):
        w[k] = (u_new[k] - u[k]) / dt
    zk, zd = z.copy(), zdot.copy()
    u_j, dz, ref_j = np.empty(12), np.empty(12), np.empty(6)
    for j in range(n_sub):
        for k in range(12):
            u_j[k] = u[k] + w[k] * (j * h)
        if j:
            for i in range(6):
                ref_j[i] = u_j[i] + ref_eq[i]
            _rhs(zk, ref_j, u_j[6:], ugp0, cabin, base, r, i_ugp, m_body, m_body_inv, cst,
                 zd)
        for k in range(12):
            dz[k] = zk[k] - z_eq[k]
        zk = z_eq + phi @ dz + g1 @ u_j + g2 @ w + psi @ zd
    for k in range(12):
        if not math.isfinite(zk[k]):
            return -1
    z[:] = zk
    u[:] = u_new
    _rhs(z, lim_r, lim_rd, ugp0, cabin, base, r, i_ugp, m_body, m_body_inv, cst, zdot)
    # outputs: pose rates and accelerations (Euler-angle rates for the angles)
    sr, cr = math.sin(z[3]), math.cos(z[3])
    tp, cp = math.tan(z[4]), math.cos(z[4])
    c2 = cp * cp
    dphi, dtheta = zdot[3], zdot[4]
    wm = np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])
    wd = (np.array([[0.0, cr * tp, -sr * tp], [0.0, -sr, -cr], [0.0, cr / cp, -sr / cp]]) * dphi
          + np.array([[0.0, sr / c2, cr / c2], [0.0, 0.0, 0.0],
                      [0.0, sr * tp / cp, cr * tp / cp]]) * dtheta)
    for a in range(3):
        out_vel[a] = z[6 + a]
        out_vel[3 + a] = zdot[3 + a]
        out_acc[a] = zdot[6 + a]
        out_acc[3 + a] = (wm[a, 0] * zdot[9] + wm[a, 1] * zdot[10] + wm[a, 2] * zdot[11]
                          + wd[a, 0] * z[9] + wd[a, 1] * z[10] + wd[a, 2] * z[11])
    return 1 if active else 0


@njit
def simulate_kernel(pos, vel, z, zdot, u, lim_r, lim_rd, ugp0, cabin, base, r, i_ugp, m_body,
                    m_body_inv, l_min, l_max, z_eq, ref_eq, phi, g1, g2, psi, cst,
                    out_pos, out_vel, out_acc):
    """:func:`step_kernel` over the rows of ``pos``, ``vel`` (n, 6).

    Returns the number of ticks on which a leg limit acted, or ``-1 - i`` if the state became
    non-finite at tick ``i`` (the rows from ``i`` on are left unwritten).
    """
    limited = 0
    for i in range(pos.shape[0]):
        got = step_kernel(pos[i], vel[i], z, zdot, u, lim_r, lim_rd, ugp0, cabin, base, r,
                          i_ugp, m_body, m_body_inv, l_min, l_max, z_eq, ref_eq, phi, g1, g2,
                          psi, cst, out_vel[i], out_acc[i])
        if got < 0:
            return -1 - i
        limited += got
        out_pos[i] = z[:6]
    return limited
