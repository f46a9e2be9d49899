"""Attitude conventions: the one place where angles, quaternions and rotation matrices meet.

The package follows REP-103 (x forward, y left, z up).  A pose's orientation is given by
roll, pitch, yaw applied intrinsically Z-Y-X (yaw about z, then pitch about the new y, then
roll about the new x): ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, rotating platform-frame
vectors into the neutral frame.  The paper uses aerospace axes (x forward, y right, z down);
:func:`aerospace_to_rep103` converts a 6-DOF vector between the two, and is the only such
conversion in the package.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY_M_S2 = 9.81
#: Standard gravity (m/s^2, exact by definition: CGPM 1901), the ``g`` of a lab's
#: accelerometer log (``bag import``'s unit ``g``); :data:`GRAVITY_M_S2` is the tool's own
#: 9.81, the value the pipeline adds and the analysis removes (unit ``g_9.81``).
STANDARD_GRAVITY_M_S2 = 9.80665

#: Sign flips between aerospace (x fwd, y right, z down) and REP-103 (x fwd, y left, z up):
#: rotation of pi about x maps y -> -y and z -> -z, so sway, heave, pitch and yaw flip sign.
_AERO_SIGNS = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def aerospace_to_rep103(x: np.ndarray) -> np.ndarray:
    """Convert 6-DOF vectors (..., 6) from aerospace axes to REP-103 (its own inverse)."""
    return np.asarray(x, dtype=float) * _AERO_SIGNS


rep103_to_aerospace = aerospace_to_rep103


def aerospace_vector_to_rep103(v: np.ndarray) -> np.ndarray:
    """Convert 3-vectors (..., 3) -- a specific force, a body rate -- from aerospace axes (x
    fwd, y right, z down) to REP-103 (x fwd, y left, z up); its own inverse.

    The same rotation of pi about x as :func:`aerospace_to_rep103`: y and z flip sign.  An
    accelerometer at rest reads -9.81 m/s^2 on z in aerospace axes and +9.81 in REP-103.
    """
    return np.asarray(v, dtype=float) * _AERO_SIGNS[:3]


# -- a flight model's axes and units (JSBSim: body FRD, local NED, feet) -------------------
#: Feet to metres (exact, international foot); knots to m/s (exact, 1852 m per hour).
FT_TO_M = 0.3048
KNOT_TO_M_S = 1852.0 / 3600.0


def frd_to_flu_scalar(x: float, y: float, z: float, scale: float = 1.0
                      ) -> tuple[float, float, float]:
    """A body-axis vector from FRD (x fwd, y right, z down) to FLU (REP-103 body axes),
    times ``scale`` (e.g. :data:`FT_TO_M`): ``(s x, -s y, -s z)``.  The same rotation of pi
    about x as :func:`aerospace_vector_to_rep103`, in floats; body rates ``p, q, r`` map to
    ``p, -q, -r`` by it as well (a right-hand rotation about -y is one about y reversed)."""
    return scale * x, -scale * y, -scale * z


def ned_frd_euler_to_rep103(phi: float, theta: float, psi: float
                            ) -> tuple[float, float, float]:
    """Aerospace Euler angles (rad; the FRD body in the local NED frame, Z-Y-X: heading
    ``psi`` from north towards east, pitch ``theta`` nose up, bank ``phi`` right wing down)
    -> REP-103 ``roll, pitch, yaw`` of the FLU body in the local ENU frame (this module's
    ``Rz(yaw) Ry(pitch) Rx(roll)``): ``(phi, -theta, pi/2 - psi)``, yaw wrapped to (-pi, pi].

    From ``R_enu_flu = T R_ned_frd(phi, theta, psi) D`` with ``T`` the NED->ENU swap
    ``[[0, 1, 0], [1, 0, 0], [0, 0, -1]]`` and ``D = diag(1, -1, -1)``; a test checks the
    matrices.  Roll and pitch do not depend on the heading's origin (the cueing node uses
    only them); a level aircraft heading north has yaw +pi/2 (ENU x is east).
    """
    yaw = math.pi / 2 - psi
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return phi, -theta, yaw


def euler_to_quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) as ``x, y, z, w`` from Z-Y-X Euler angles (rad)."""
    cr, sr = np.cos(np.asarray(roll) / 2), np.sin(np.asarray(roll) / 2)
    cp, sp = np.cos(np.asarray(pitch) / 2), np.sin(np.asarray(pitch) / 2)
    cy, sy = np.cos(np.asarray(yaw) / 2), np.sin(np.asarray(yaw) / 2)
    return np.stack([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ], axis=-1)


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles (..., 3) ``roll, pitch, yaw`` (rad) from quaternions ``x, y, z, w``.

    The quaternion is normalised first; pitch is clipped to +-pi/2 at the singularity.
    """
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions ``x, y, z, w`` (normalised first)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = (q[..., i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def euler_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) ``Rz(yaw) Ry(pitch) Rx(roll)`` from angles (..., 3)."""
    rpy = np.asarray(rpy, dtype=float)
    return quat_to_matrix(euler_to_quat(rpy[..., 0], rpy[..., 1], rpy[..., 2]))


def euler_rates_to_body(rpy: np.ndarray, rpy_dot: np.ndarray) -> np.ndarray:
    """Body angular rates ``p, q, r`` (..., 3) from Euler angles and their rates (rad/s)."""
    rpy, d = np.asarray(rpy, dtype=float), np.asarray(rpy_dot, dtype=float)
    phi, th = rpy[..., 0], rpy[..., 1]
    p = d[..., 0] - np.sin(th) * d[..., 2]
    q = np.cos(phi) * d[..., 1] + np.sin(phi) * np.cos(th) * d[..., 2]
    r = -np.sin(phi) * d[..., 1] + np.cos(phi) * np.cos(th) * d[..., 2]
    return np.stack([p, q, r], axis=-1)


def body_rates_to_euler(rpy: np.ndarray, pqr: np.ndarray) -> np.ndarray:
    """Euler-angle rates (..., 3) from body rates ``p, q, r`` (inverse of the above)."""
    rpy, w = np.asarray(rpy, dtype=float), np.asarray(pqr, dtype=float)
    phi, th = rpy[..., 0], rpy[..., 1]
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    sphi, cphi, cth, tth = np.sin(phi), np.cos(phi), np.cos(th), np.tan(th)
    return np.stack([p + (q * sphi + r * cphi) * tth, q * cphi - r * sphi,
                     (q * sphi + r * cphi) / cth], axis=-1)


def euler_accel_to_body(rpy: np.ndarray, rpy_dot: np.ndarray, rpy_ddot: np.ndarray) -> np.ndarray:
    """Body angular accelerations (..., 3), the exact time derivative of
    :func:`euler_rates_to_body` (rad/s^2)."""
    a, d, dd = (np.asarray(x, dtype=float) for x in (rpy, rpy_dot, rpy_ddot))
    phi, th = a[..., 0], a[..., 1]
    dphi, dth, dpsi = d[..., 0], d[..., 1], d[..., 2]
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    pd = dd[..., 0] - ct * dth * dpsi - st * dd[..., 2]
    qd = (-sf * dphi * dth + cf * dd[..., 1] + cf * ct * dphi * dpsi - sf * st * dth * dpsi
          + sf * ct * dd[..., 2])
    rd = (-cf * dphi * dth - sf * dd[..., 1] - sf * ct * dphi * dpsi - cf * st * dth * dpsi
          + cf * ct * dd[..., 2])
    return np.stack([pd, qd, rd], axis=-1)


# -- one pose in plain floats: the real-time paths (the same numbers as the array forms) ----
def euler_to_quat_scalar(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """:func:`euler_to_quat` for one pose: ``(x, y, z, w)`` as floats."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def euler_to_matrix_scalar(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """:func:`euler_to_matrix` for one pose: ``Rz(yaw) Ry(pitch) Rx(roll)`` (3, 3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def world_to_body_scalar(roll: float, pitch: float, yaw: float, x: float, y: float,
                         z: float) -> tuple[float, float, float]:
    """``euler_to_matrix_scalar(roll, pitch, yaw).T @ (x, y, z)``: a base-frame vector in the
    body frame (floats; the IMU's specific force every tick)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (cy * cp * x + sy * cp * y - sp * z,
            (cy * sp * sr - sy * cr) * x + (sy * sp * sr + cy * cr) * y + cp * sr * z,
            (cy * sp * cr + sy * sr) * x + (sy * sp * cr - cy * sr) * y + cp * cr * z)


def euler_rates_to_body_scalar(rpy, rpy_dot) -> tuple[float, float, float]:
    """:func:`euler_rates_to_body` for one pose (floats)."""
    phi, th = float(rpy[0]), float(rpy[1])
    d0, d1, d2 = float(rpy_dot[0]), float(rpy_dot[1]), float(rpy_dot[2])
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    return d0 - st * d2, cf * d1 + sf * ct * d2, -sf * d1 + cf * ct * d2


def euler_accel_to_body_scalar(rpy, rpy_dot, rpy_ddot) -> tuple[float, float, float]:
    """:func:`euler_accel_to_body` for one pose (floats)."""
    phi, th = float(rpy[0]), float(rpy[1])
    dphi, dth, dpsi = float(rpy_dot[0]), float(rpy_dot[1]), float(rpy_dot[2])
    dd0, dd1, dd2 = float(rpy_ddot[0]), float(rpy_ddot[1]), float(rpy_ddot[2])
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    pd = dd0 - ct * dth * dpsi - st * dd2
    qd = (-sf * dphi * dth + cf * dd1 + cf * ct * dphi * dpsi - sf * st * dth * dpsi
          + sf * ct * dd2)
    rd = (-cf * dphi * dth - sf * dd1 - sf * ct * dphi * dpsi - cf * st * dth * dpsi
          + cf * ct * dd2)
    return pd, qd, rd


def quat_to_euler_scalar(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """:func:`quat_to_euler` for one quaternion (normalised first; floats)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw
