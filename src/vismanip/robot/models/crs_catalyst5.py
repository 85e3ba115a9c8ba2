"""CRS CataLyst-5, 5 DoF articulated arm, from Haselirad's thesis (papers/004).

Source: A. Haselirad, "Reactive motions in a fully autonomous CRS Catalyst 5 robotic arm based
on RGBD data", M.Sc. thesis, University of North Dakota (papers/004 in /work/shared):

- Table 5, the DH table (classic/standard DH, eq. 27: ``A = Rot(z, theta) Trans(0, 0, d)
  Trans(a, 0, 0) Rot(x, alpha)``), lengths in mm there, metres here:

  ====  ===========  =====  =====  ========
  i     theta        d      a      alpha
  ====  ===========  =====  =====  ========
  1     0            254    0      -pi/2
  2     -pi/2        0      254    0
  3     pi/2         0      254    0
  4     -pi/2        0      0      -pi/2
  5     0            159    0      0
  ====  ===========  =====  =====  ========

  The theta column is read as the DH joint angle at the home pose (Ch. III, "the Abs to Rel
  Offset block sets the angular offset for the arm in its home position"), i.e. a constant
  offset: ``theta_i = theta_i^0 + q_i`` and ``q = 0`` is home. At home the upper arm is
  vertical, the forearm and the tool (d5 = 159 mm along z5) point forward horizontally, and
  the tool point is at (413, 0, 508) mm in the base (= world) frame. Positive q2 leans the
  upper arm forward, positive q3 tilts the forearm down, positive q4 pitches the tool down.
- Table 3, the joint ranges (deg): (-180, 180), (0, 50), (-90, 30), (-45, 45), (-75, 75),
  read in the same q (relative-to-home) coordinates.
- Table 4 (Cartesian ranges about home) and Ch. III: the working volume is a box
  0.180 x 0.540 x 0.360 m (x, y, z) centred at the tool's home position.
- Table 6: Cartesian speed and acceleration limits of the equipment (mm/s, mm/s^2).

Joint speed / acceleration limits: the thesis gives none, only the Cartesian ones of Table 6;
the three variants (:data:`LIMIT_KINDS`) are described beside :func:`_limits`. Link masses
are approximate placeholders for the simulator (:data:`CRS_MASSES`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ...errors import ConfigError
from ..spec import DHRow, RobotSpec

__all__ = [
    "crs_catalyst5",
    "crs_catalyst5_table6",
    "crs_catalyst5_a255",
    "LIMIT_KINDS",
    "CRS_DH",
    "CRS_JOINT_RANGES_DEG",
    "CRS_A255_QD_MAX",
    "CRS_A255_QDD_MAX",
    "CRS_MASSES",
    "CRS_HOME",
    "CRS_CARTESIAN_RANGES_M",
    "CRS_TABLE6_LIMITS",
    "CRS_WORKING_VOLUME_SIZE_M",
    "WorkingVolume",
    "crs_working_volume",
    "table6_joint_limits",
]

PI = math.pi

# Table 5 (papers/004), classic DH; metres. theta_offset = the Table 5 theta column.
CRS_DH = (
    DHRow(a=0.0, d=0.254, alpha=-PI / 2, theta_offset=0.0),
    DHRow(a=0.254, d=0.0, alpha=0.0, theta_offset=-PI / 2),
    DHRow(a=0.254, d=0.0, alpha=0.0, theta_offset=PI / 2),
    DHRow(a=0.0, d=0.0, alpha=-PI / 2, theta_offset=-PI / 2),
    DHRow(a=0.0, d=0.159, alpha=0.0, theta_offset=0.0),
)

# Table 3 (papers/004): joint ranges in degrees, relative to the home pose.
CRS_JOINT_RANGES_DEG = ((-180.0, 180.0), (0.0, 50.0), (-90.0, 30.0), (-45.0, 45.0), (-75.0, 75.0))

# CRS A255 user guide (FACTS.md): 210 deg/s = 3.67 rad/s waist/shoulder/elbow; 11.8 rad/s
# wrist pitch; 23.6 rad/s tool roll. A proxy: the thesis gives no joint speed limits.
CRS_A255_QD_MAX = (3.67, 3.67, 3.67, 11.8, 23.6)
# CRS A255 default joint acceleration 8.7 rad/s^2 (FACTS.md; listed for joints 1-3, used for
# all five).
CRS_A255_QDD_MAX = (8.7, 8.7, 8.7, 8.7, 8.7)

# Approximate link masses (kg): no published figures found; an A255-class arm of about 17 kg,
# split over the links by their size. Placeholders for the simulator.
CRS_MASSES = (5.0, 4.0, 3.0, 1.0, 0.5)
CRS_LINK_RADII = (0.07, 0.05, 0.045, 0.035, 0.03)

# Home pose: q = 0, i.e. the DH angles of Table 5's theta column (see module doc).
CRS_HOME = (0.0, 0.0, 0.0, 0.0, 0.0)

# Table 4 (papers/004): Cartesian ranges about the home position, mm -> m (x, y, z).
CRS_CARTESIAN_RANGES_M = ((-0.090, 0.090), (-0.270, 0.270), (-0.180, 0.180))
CRS_WORKING_VOLUME_SIZE_M = (0.180, 0.540, 0.360)

# Table 6 (papers/004): world-frame kinematic limits of the equipment; mm/s and mm/s^2 there,
# m/s and m/s^2 here, per axis (x, y, z).
CRS_TABLE6_LIMITS = {
    "speed_mps": (30.0, 30.0, 30.0),
    "accel_mps2": (30.0, 60.0, 60.0),
}


@dataclass(frozen=True)
class WorkingVolume:
    """An axis-aligned box in the world (= robot base) frame.

    Attributes
    ----------
    center : (3,) centre, m (world).
    size : (3,) edge lengths along x, y, z, m.
    """

    center: np.ndarray
    size: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float)
        s = np.asarray(self.size, dtype=float)
        if c.shape != (3,) or s.shape != (3,):
            raise ConfigError(f"WorkingVolume: expected center and size of shape (3,), got {c.shape} and {s.shape}")
        if np.any(s <= 0):
            raise ConfigError(f"WorkingVolume.size: expected positive edge lengths (m), got {s.tolist()}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "size", s)

    @property
    def half_extents(self) -> np.ndarray:
        """(3,) half edge lengths, m."""
        return 0.5 * self.size

    @property
    def lower(self) -> np.ndarray:
        return self.center - self.half_extents

    @property
    def upper(self) -> np.ndarray:
        return self.center + self.half_extents

    @property
    def volume_m3(self) -> float:
        return float(np.prod(self.size))

    def contains(self, p_world: np.ndarray, margin_m: float = 0.0) -> np.ndarray | bool:
        """Whether points are inside the box (shrunk by ``margin_m``).

        Parameters
        ----------
        p_world : (3,) or (N, 3) points in the world frame, m.

        Returns
        -------
        bool for one point, (N,) bool array for N points.
        """
        p = np.asarray(p_world, dtype=float)
        if p.shape[-1] != 3:
            raise ValueError(f"WorkingVolume.contains: expected points of shape (3,) or (N, 3), got {p.shape}")
        inside = np.all(np.abs(p - self.center) <= self.half_extents - margin_m, axis=-1)
        return bool(inside) if p.ndim == 1 else inside

    def corners(self) -> np.ndarray:
        """(8, 3) corners of the box, m (world)."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return self.center + signs * self.half_extents


LIMIT_KINDS = ("a255-speed", "a255", "table6")


def _limits(kind: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Joint speed (rad/s) and acceleration (rad/s^2) limits of the variant ``kind``.

    The thesis gives no joint limits, only the Cartesian ones of Table 6 (30 m/s; 30 / 60 /
    60 m/s^2 along x / y / z), which its saturation blocks and its Ch. IV volume analysis use.
    The default ``"a255-speed"`` combines the joint *speeds* of the closely related CRS A255
    (same maker, 5 axes, same C500C controller; FACTS.md, A255 user guide): 3.67 rad/s
    (210 deg/s) for waist, shoulder and elbow, 11.8 rad/s for wrist pitch, 23.6 rad/s for tool
    roll (a proxy, no Catalyst-5 figure having been found), with the joint *accelerations* of
    joints 1-3 implied by Table 6 at home (:func:`table6_joint_limits`: 145 / 118 / 145
    rad/s^2), the wrist keeping the A255's default 8.7 rad/s^2.

    ``"a255"`` is the A255 proxy throughout (its default acceleration 8.7 rad/s^2 for all
    joints: the tool then moves about 2 cm in the thesis' 0.1 s); ``"table6"`` derives both
    the speeds and the accelerations of joints 1-3 from Table 6 (about 73 rad/s: no speed cap
    in effect). None is the CataLyst-5's own published joint limit.
    """
    if kind == "a255-speed":
        return CRS_A255_QD_MAX, table6_joint_limits()[1]
    if kind == "a255":
        return CRS_A255_QD_MAX, CRS_A255_QDD_MAX
    if kind == "table6":
        return table6_joint_limits()
    raise ConfigError(f"crs_catalyst5: limits must be one of {', '.join(map(repr, LIMIT_KINDS))}, got {kind!r}")


_LIMITS_SOURCE = {
    "a255-speed": "joint speeds: CRS A255 user guide (proxy, FACTS.md); joint accelerations: Table 6 at home",
    "a255": "joint speed/acceleration: CRS A255 user guide (proxy, FACTS.md)",
    "table6": "joint speed/acceleration of joints 1-3: Table 6 at home; wrist: CRS A255 (proxy)",
}


def _build(qd_max, qdd_max, limits: str = "a255") -> RobotSpec:
    ranges = np.radians(np.array(CRS_JOINT_RANGES_DEG))
    return RobotSpec.from_dh(
        "crs-catalyst5",
        CRS_DH,
        "classic",
        {
            "q_min": list(ranges[:, 0]),
            "q_max": list(ranges[:, 1]),
            "qd_max": list(qd_max),
            "qdd_max": list(qdd_max),
        },
        masses=CRS_MASSES,
        link_radii=CRS_LINK_RADII,
        q_home=CRS_HOME,
        source=(
            "Haselirad, M.Sc. thesis UND (papers/004): Table 5 (DH), Table 3 (joint ranges); "
            f"{_LIMITS_SOURCE[limits]}; masses approximate"
        ),
        base_radius=0.10,
        base_height=0.05,
    )


def table6_joint_limits() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Joint speed and acceleration bounds (rad/s, rad/s^2) implied by Table 6 at home.

    At rest ``xdd = J qdd`` (and ``xd = J qd``), so the largest rate of joint ``i`` that keeps
    every Cartesian component of the tool within Table 6 is ``min_k limit_k / |J_ki|`` with the
    translational Jacobian ``J`` (3, 5) at home. Joints 1-3 only; the wrist keeps the A255
    values (it does not move the tool point's position at home much, and the thesis holds it
    constant). This is our derivation, not a published joint limit.
    """
    from ..kinematics import jacobian  # local: avoid an import cycle through robot/__init__

    spec = _build(CRS_A255_QD_MAX, CRS_A255_QDD_MAX)
    J = jacobian(spec, spec.q_home)[:3]
    qd = list(CRS_A255_QD_MAX)
    qdd = list(CRS_A255_QDD_MAX)
    v = np.array(CRS_TABLE6_LIMITS["speed_mps"])
    a = np.array(CRS_TABLE6_LIMITS["accel_mps2"])
    for i in range(3):
        col = np.abs(J[:, i])
        use = col > 1e-9
        qd[i] = float(np.min(v[use] / col[use]))
        qdd[i] = float(np.min(a[use] / col[use]))
    return tuple(qd), tuple(qdd)


def crs_catalyst5(limits: Literal["a255-speed", "a255", "table6"] = "a255-speed") -> RobotSpec:
    """The CRS CataLyst-5 :class:`RobotSpec` (ee = the tool point, d5 = 159 mm past the wrist).

    Parameters
    ----------
    limits : "a255-speed" (default): the CRS A255's joint speeds with the joint accelerations
        implied by the thesis' Table 6; "a255": the A255's speeds and its default acceleration
        8.7 rad/s^2; "table6": joints 1-3 get both bounds from Table 6 at home
        (:func:`table6_joint_limits`). The sources: :func:`_limits`.
    """
    qd_max, qdd_max = _limits(limits)
    return _build(qd_max, qdd_max, limits)


def crs_catalyst5_a255() -> RobotSpec:
    """:func:`crs_catalyst5` with ``limits="a255"`` (the built-in robot "crs-catalyst5-a255")."""
    return crs_catalyst5("a255")


def crs_catalyst5_table6() -> RobotSpec:
    """:func:`crs_catalyst5` with ``limits="table6"`` (the built-in robot "crs-catalyst5-table6")."""
    return crs_catalyst5("table6")


def crs_working_volume(spec: RobotSpec | None = None) -> WorkingVolume:
    """The thesis' working volume: a 0.180 x 0.540 x 0.360 m box (x, y, z, world frame)
    centred at the tool's home position (Ch. III; Table 4)."""
    from ..kinematics import fk

    spec = crs_catalyst5() if spec is None else spec
    center = fk(spec, spec.q_home)[:3, 3]
    return WorkingVolume(center=center, size=np.array(CRS_WORKING_VOLUME_SIZE_M))
