"""Geometry, inertial and control parameters of the MPI Stewart platform (paper Tables 1-3).

The paper gives its numbers in aerospace axes (x forward, y right, z down).  They are kept here
verbatim (``PAPER_*``) and converted to REP-103 (x forward, y left, z up) in exactly one place,
:func:`paper_to_rep103`, which builds on the package-wide pose conversion
:func:`stewart_emulator.core.frames.aerospace_to_rep103`.  Everything else in the package
(kinematics, dynamics, the ``full_dynamics`` block) works in REP-103 only.

What the paper leaves out -- the gimbal heights and the neutral pose -- is identified in
``docs/full_model.md``: base and cabin gimbals each lie in a plane, the cabin gimbal plane goes
through the Upper Gimbal Point (UGP), and at neutral the UGP is ``neutral_height_m`` above the
base gimbal plane (:data:`NEUTRAL_HEIGHT_M`, chosen to reproduce Table 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from stewart_emulator.core.frames import GRAVITY_M_S2, aerospace_to_rep103

# --- the paper's numbers, aerospace axes --------------------------------------------------

#: Table 2: base gimbal (x, y) per leg (m), aerospace axes, gimbal plane z = 0.
PAPER_BASE_XY_M: tuple[tuple[float, float], ...] = (
    (-0.327, -0.730), (0.796, -0.082), (0.796, 0.082),
    (-0.327, 0.730), (-0.469, 0.648), (-0.469, -0.648))
#: Table 2: cabin gimbal (x, y) per leg (m) in the cabin frame, aerospace axes.
PAPER_CABIN_XY_M: tuple[tuple[float, float], ...] = (
    (0.226, -0.556), (0.369, -0.473), (0.369, 0.473),
    (0.226, 0.556), (-0.594, 0.082), (-0.594, -0.082))
#: Table 3: centre of gravity in the cabin frame (m), aerospace axes (z down: below the UGP).
PAPER_COG_M: tuple[float, float, float] = (0.025, -0.015, 0.05)
#: Table 1: pose ranges (lo, hi) per DOF (m, rad), aerospace axes; pitch is +34/-32 deg.
PAPER_POSE_RANGE: tuple[tuple[float, float], ...] = (
    (-0.465, 0.465), (-0.430, 0.430), (-0.250, 0.250),
    (-math.radians(28), math.radians(28)), (-math.radians(32), math.radians(34)),
    (-math.radians(44), math.radians(44)))

#: Identified neutral height: UGP above the base gimbal plane at neutral (m), docs/full_model.md.
NEUTRAL_HEIGHT_M = 1.10


def paper_to_rep103(points_m: np.ndarray, angular: bool = False) -> np.ndarray:
    """Convert paper (aerospace-axes) vectors to REP-103: the one place this module does so.

    Parameters
    ----------
    points_m : array (..., 3)
        Points or displacements (m) with ``angular=False``; roll/pitch/yaw triples (rad) with
        ``angular=True``.  Both are mapped by a rotation of pi about x (y -> -y, z -> -z; roll
        keeps its sign, pitch and yaw flip), via :func:`frames.aerospace_to_rep103`.
    angular : bool
        Whether the triples are angles rather than points.

    Returns
    -------
    numpy.ndarray (..., 3) in REP-103 axes.
    """
    p = np.asarray(points_m, dtype=float)
    six = np.zeros(p.shape[:-1] + (6,))
    sl = slice(3, 6) if angular else slice(0, 3)
    six[..., sl] = p
    return aerospace_to_rep103(six)[..., sl] + 0.0  # + 0.0 turns -0.0 into 0.0


def _rows(points: np.ndarray) -> tuple[tuple[float, float, float], ...]:
    return tuple(tuple(float(v) for v in row) for row in points)


# --- records -------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlatformGeometry:
    """Gimbal locations (REP-103, m) and the neutral pose.

    Attributes
    ----------
    base_gimbals_m : six (x, y, z) base gimbal points in the base frame; z = 0 is the base
        gimbal plane.
    cabin_gimbals_m : six (x, y, z) cabin gimbal points in the cabin frame (origin at the UGP).
    neutral_height_m : height of the UGP above the base frame origin at neutral (m).
    """

    base_gimbals_m: tuple[tuple[float, float, float], ...]
    cabin_gimbals_m: tuple[tuple[float, float, float], ...]
    neutral_height_m: float = NEUTRAL_HEIGHT_M

    def base_array(self) -> np.ndarray:
        """Base gimbals as an array (6, 3) (m)."""
        return np.array(self.base_gimbals_m, dtype=float)

    def cabin_array(self) -> np.ndarray:
        """Cabin gimbals as an array (6, 3) (m)."""
        return np.array(self.cabin_gimbals_m, dtype=float)

    def neutral_ugp_m(self) -> np.ndarray:
        """UGP at neutral in the base frame, (3,) (m)."""
        return np.array([0.0, 0.0, self.neutral_height_m])

    def neutral_leg_lengths_m(self) -> np.ndarray:
        """Leg lengths at the neutral pose, (6,) (m) (mid-stroke by definition)."""
        legs = self.neutral_ugp_m() + self.cabin_array() - self.base_array()
        return np.linalg.norm(legs, axis=1)


@dataclass(frozen=True)
class InertialParams:
    """Table 3 rigid-body parameters (REP-103).

    Attributes
    ----------
    mass_kg : cabin mass m_c (kg).
    cog_m : centre of gravity in the cabin frame (m).
    inertia_kg_m2 : principal moments (Ixx, Iyy, Izz) about the cog, cabin axes (kg m^2); a
        diagonal tensor is the same in aerospace and REP-103 axes (``R I R^T = I`` for the
        pi rotation about x), so Table 3 carries over unchanged.
    gravity_m_s2 : magnitude of gravity (m/s^2), acting along -z.
    """

    mass_kg: float = 250.0
    cog_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia_kg_m2: tuple[float, float, float] = (825.0, 825.0, 425.0)
    gravity_m_s2: float = GRAVITY_M_S2


@dataclass(frozen=True)
class ControlParams:
    """Leg controller of Fig. 2: PD with ``Kp = 2 Kc``, ``Kd = 7 Kc`` (Eq. 8), static-force
    feedback gain ``Ks``.

    Attributes
    ----------
    kc_n_m : general controller gain Kc (N/m).
    ks : gain on the static-force feedback (-).
    """

    kc_n_m: float = 10500.0
    ks: float = 0.9973

    @property
    def kp_n_m(self) -> float:
        """Proportional gain on leg length (N/m)."""
        return 2.0 * self.kc_n_m

    @property
    def kd_n_s_m(self) -> float:
        """Derivative gain on leg velocity (N s/m)."""
        return 7.0 * self.kc_n_m


@dataclass(frozen=True)
class Limits:
    """Table 1 actuator and pose limits (REP-103 pose ranges).

    Attributes
    ----------
    stroke_m : actuator stroke (m), centred on the neutral leg length.
    max_leg_vel_m_s : actuator velocity limit (m/s).
    max_leg_acc_m_s2 : actuator acceleration limit (m/s^2).
    pose_range : (lo, hi) per DOF (m, rad), REP-103.
    """

    stroke_m: float = 0.45
    max_leg_vel_m_s: float = 0.3
    max_leg_acc_m_s2: float = 2.0
    pose_range: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class PlatformParams:
    """Everything the Section III model needs."""

    geometry: PlatformGeometry
    inertial: InertialParams = field(default_factory=InertialParams)
    control: ControlParams = field(default_factory=ControlParams)
    limits: Limits = field(default_factory=Limits)

    def with_neutral_height(self, neutral_height_m: float) -> "PlatformParams":
        """A copy with another neutral height (m)."""
        return replace(self, geometry=replace(self.geometry, neutral_height_m=neutral_height_m))


def _pose_range_rep103() -> tuple[tuple[float, float], ...]:
    rng = np.array(PAPER_POSE_RANGE)
    lin = np.sort(paper_to_rep103(rng[:3].T).T, axis=1)
    ang = np.sort(paper_to_rep103(rng[3:].T, angular=True).T, axis=1)
    return _rows(np.vstack([lin, ang]))  # type: ignore[return-value]


def mpi_params(neutral_height_m: float = NEUTRAL_HEIGHT_M) -> PlatformParams:
    """The MPI Stewart platform with the paper's Table 1-3 values, in REP-103.

    Parameters
    ----------
    neutral_height_m : UGP height above the base gimbal plane at neutral (m).
    """
    base = paper_to_rep103(np.c_[np.array(PAPER_BASE_XY_M), np.zeros(6)])
    cabin = paper_to_rep103(np.c_[np.array(PAPER_CABIN_XY_M), np.zeros(6)])
    geometry = PlatformGeometry(_rows(base), _rows(cabin), float(neutral_height_m))
    cog = paper_to_rep103(np.array(PAPER_COG_M))
    inertial = InertialParams(cog_m=tuple(float(v) for v in cog))  # type: ignore[arg-type]
    return PlatformParams(geometry, inertial, ControlParams(),
                          Limits(pose_range=_pose_range_rep103()))


MPI_PARAMS: PlatformParams = mpi_params()
