"""Message <-> numpy conversions: pure functions, the only place nodes touch message fields.

Stamps: ``builtin_interfaces/Time`` <-> float seconds via integer nanoseconds
(:func:`stewart_emulator.core.series.stamp_ns_to_s` is the one ns->s conversion).
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from sensor_msgs.msg import Imu

from stewart_emulator.core.frames import (
    euler_accel_to_body, euler_rates_to_body, euler_to_quat, quat_to_euler)
from stewart_emulator.core.series import NS_PER_S, s_to_stamp_ns, stamp_ns_to_s


def time_to_s(stamp: Time) -> float:
    """``builtin_interfaces/Time`` -> float seconds."""
    return stamp_ns_to_s(int(stamp.sec) * NS_PER_S + int(stamp.nanosec))


def s_to_time(t_s: float) -> Time:
    """Float seconds -> ``builtin_interfaces/Time``."""
    ns = s_to_stamp_ns(t_s)
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def pose_to_msg(t_s: float, pose: np.ndarray, frame_id: str) -> PoseStamped:
    """6-DOF pose (m, rad; Z-Y-X angles) -> PoseStamped."""
    m = PoseStamped()
    m.header.stamp = s_to_time(t_s)
    m.header.frame_id = frame_id
    p = m.pose.position
    p.x, p.y, p.z = float(pose[0]), float(pose[1]), float(pose[2])
    q = euler_to_quat(pose[3], pose[4], pose[5])
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return m


def msg_to_pose(m: PoseStamped) -> tuple[float, np.ndarray, float]:
    """PoseStamped -> ``(t_s, pose (6,), quaternion norm)``; the norm lets callers reject
    non-unit quaternions."""
    p, o = m.pose.position, m.pose.orientation
    q = np.array([o.x, o.y, o.z, o.w], dtype=float)
    norm = float(np.linalg.norm(q)) if np.all(np.isfinite(q)) else math.nan
    rpy = quat_to_euler(q) if norm > 0 else np.full(3, math.nan)
    return time_to_s(m.header.stamp), np.array([p.x, p.y, p.z, *rpy], dtype=float), norm


def twist_to_msg(t_s: float, pose: np.ndarray, vel: np.ndarray, frame_id: str) -> TwistStamped:
    """Linear velocity (m/s) and body rates from Euler-angle rates -> TwistStamped."""
    m = TwistStamped()
    m.header.stamp = s_to_time(t_s)
    m.header.frame_id = frame_id
    pqr = euler_rates_to_body(pose[3:6], vel[3:6])
    lin, ang = m.twist.linear, m.twist.angular
    lin.x, lin.y, lin.z = float(vel[0]), float(vel[1]), float(vel[2])
    ang.x, ang.y, ang.z = (float(v) for v in pqr)
    return m


def accel_to_msg(t_s: float, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                 frame_id: str) -> AccelStamped:
    """Linear acceleration (m/s^2) and body angular acceleration -> AccelStamped."""
    m = AccelStamped()
    m.header.stamp = s_to_time(t_s)
    m.header.frame_id = frame_id
    dw = euler_accel_to_body(pose[3:6], vel[3:6], acc[3:6])
    lin, ang = m.accel.linear, m.accel.angular
    lin.x, lin.y, lin.z = float(acc[0]), float(acc[1]), float(acc[2])
    ang.x, ang.y, ang.z = (float(v) for v in dw)
    return m


def vec6_from_twist(m: TwistStamped) -> tuple[float, np.ndarray]:
    lin, ang = m.twist.linear, m.twist.angular
    return time_to_s(m.header.stamp), np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])


def vec6_from_accel(m: AccelStamped) -> tuple[float, np.ndarray]:
    lin, ang = m.accel.linear, m.accel.angular
    return time_to_s(m.header.stamp), np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])


def imu_to_msg(t_s: float, specific_force: np.ndarray, rate: np.ndarray,
               quat: np.ndarray | None, frame_id: str, accel_var: float,
               gyro_var: float) -> Imu:
    """Specific force (m/s^2, sensor frame) and angular rate (rad/s) -> sensor_msgs/Imu.

    With ``quat`` None the orientation is marked unknown (covariance[0] = -1, REP-145).
    """
    m = Imu()
    m.header.stamp = s_to_time(t_s)
    m.header.frame_id = frame_id
    a, w, o = m.linear_acceleration, m.angular_velocity, m.orientation
    a.x, a.y, a.z = (float(v) for v in specific_force)
    w.x, w.y, w.z = (float(v) for v in rate)
    if quat is None:
        o.w = 1.0
        m.orientation_covariance[0] = -1.0
    else:
        o.x, o.y, o.z, o.w = (float(v) for v in quat)
    for i in (0, 4, 8):
        m.linear_acceleration_covariance[i] = accel_var
        m.angular_velocity_covariance[i] = gyro_var
    return m
