"""Planar kinematics of a yaw + three-pitch arm (report 003, III.2).

After the base yaw ``psi`` the three pitch joints move the arm in a vertical plane. In that
plane (the report's convention) ``x`` points forward (horizontally, away from the yaw axis, in
the direction ``psi``) and ``y`` points up; the origin is the shoulder (the first pitch axis).
``theta_1`` is the absolute angle of link 1 from the x axis, ``theta_2`` and ``theta_3`` are
relative angles, all counter-clockwise seen with x right and y up, and the gripper
orientation is ``phi = theta_1 + theta_2 + theta_3``.

Mapping to the 3-D base frame (z up): a planar point ``(x, y)`` at yaw ``psi`` is

    p_base = p_shoulder + x * (cos psi, sin psi, 0) + y * (0, 0, 1)

and a spec's joint values follow ``theta_k = sign_k * q_{k} + offset_k`` (for the
OpenManipulator-X the pitch axes are +y, so ``sign = -1``; link 1 leans forward by
``atan2(0.024, 0.128)`` so ``offset_1 = atan2(0.128, 0.024)`` and ``offset_2 = -offset_1``).
:meth:`PlanarArm.from_spec` derives all of this from a :class:`RobotSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import ConfigError
from ..types import as_vector
from .spec import RobotSpec

__all__ = [
    "PlanarArm",
    "PlanarIKResult",
    "planar_fk",
    "planar_points",
    "planar_jacobian",
    "planar_ik",
    "planar_ik_all",
]

Elbow = Literal["up", "down"]


@dataclass(frozen=True)
class PlanarArm:
    """A three-link planar arm behind a yaw joint, with its map to a spec's joints.

    Attributes
    ----------
    lengths : (l1, l2, l3) link lengths, m (shoulder-elbow, elbow-wrist, wrist-ee).
    signs : (3,) +1 or -1: ``theta_k = signs[k] * q[pitch_joints[k]] + offsets[k]``.
    offsets : (3,) rad.
    pitch_joints : indices of the three pitch joints in the spec's q.
    yaw_joint : index of the yaw joint in q (None for a fixed plane, yaw = 0).
    p_shoulder_base : (3,) the planar origin (on the yaw axis) in the base frame, m.
    n_joints : length of the spec's q.
    theta_min, theta_max : (3,) limits on theta from the spec's joint limits, rad.
    """

    lengths: tuple[float, float, float]
    signs: tuple[float, float, float] = (1.0, 1.0, 1.0)
    offsets: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pitch_joints: tuple[int, int, int] = (0, 1, 2)
    yaw_joint: int | None = None
    p_shoulder_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    n_joints: int = 3
    theta_min: tuple[float, float, float] = (-math.inf, -math.inf, -math.inf)
    theta_max: tuple[float, float, float] = (math.inf, math.inf, math.inf)

    def __post_init__(self) -> None:
        if len(self.lengths) != 3 or not all(l > 0 for l in self.lengths):
            raise ConfigError(f"PlanarArm.lengths: expected three lengths > 0 m, got {self.lengths!r}")
        if not all(s in (1.0, -1.0) for s in self.signs):
            raise ConfigError(f"PlanarArm.signs: expected +1 or -1 each, got {self.signs!r}")

    @property
    def reach(self) -> float:
        """Largest distance from the shoulder to the ee, l1 + l2 + l3, m."""
        return float(sum(self.lengths))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec: RobotSpec, yaw_joint: int | None = 0, pitch_joints: tuple[int, int, int] = (1, 2, 3)) -> PlanarArm:
        """Derive the planar arm of a yaw + three-pitch spec (e.g. the OpenManipulator-X).

        Requirements (checked, ConfigError otherwise): the yaw axis is the base z axis through
        the yaw joint origin; the pitch joints have parallel axes along +-y of their frames,
        with no rotation in their placements; the offsets between pitch joints and to the ee
        lie in the x-z plane of the link frames; and the shoulder lies on the yaw axis.
        """
        joints = spec.joints
        for k in pitch_joints:
            j = joints[k]
            if j.kind != "revolute" or not np.allclose(np.abs(j.axis), [0.0, 1.0, 0.0]):
                raise ConfigError(f"PlanarArm.from_spec: joint {j.name} must be revolute about +-y, got axis {j.axis.tolist()}")
            if not np.allclose(j.T_prev_joint[:3, :3], np.eye(3)):
                raise ConfigError(f"PlanarArm.from_spec: joint {j.name} placement must not rotate")
        first = pitch_joints[0]
        if not all(b == a + 1 for a, b in zip(pitch_joints, pitch_joints[1:])) or pitch_joints[-1] != spec.n - 1:
            raise ConfigError(f"PlanarArm.from_spec: pitch_joints must be the last three consecutive joints, got {pitch_joints}")
        # shoulder position in the base frame at q = 0 (everything before the first pitch joint)
        T = np.eye(4)
        for j in joints[:first]:
            T = T @ j.T_prev_joint
        T = T @ joints[first].T_prev_joint
        p_shoulder = T[:3, 3]
        if yaw_joint is not None:
            jy = joints[yaw_joint]
            if not np.allclose(jy.axis, [0.0, 0.0, 1.0]) or not np.allclose(jy.T_prev_joint[:3, :3], np.eye(3)):
                raise ConfigError(f"PlanarArm.from_spec: yaw joint {jy.name} must rotate about the base z axis")
            if not np.allclose(p_shoulder[:2], jy.T_prev_joint[:2, 3], atol=1e-9):
                raise ConfigError(
                    f"PlanarArm.from_spec: the shoulder {p_shoulder.tolist()} must lie on the yaw axis "
                    f"through {jy.T_prev_joint[:3, 3].tolist()}"
                )
        vecs = []
        for k in pitch_joints:
            d = spec.link_length(k)
            if abs(d[1]) > 1e-9:
                raise ConfigError(f"PlanarArm.from_spec: link after {joints[k].name} leaves the x-z plane: {d.tolist()}")
            vecs.append(d)
        if not np.allclose(spec.T_last_ee[:3, :3], np.eye(3)):
            raise ConfigError("PlanarArm.from_spec: T_last_ee must not rotate")
        signs = tuple(-1.0 if joints[k].axis[1] > 0 else 1.0 for k in pitch_joints)
        # A rotation q about +y turns x towards -z: the planar (x up-is-y) angle of a link
        # vector d = (dx, 0, dz) is atan2(dz, dx) - q (sign -1), or + q about -y.
        abs_offsets = [math.atan2(d[2], d[0]) for d in vecs]
        offsets = (abs_offsets[0], abs_offsets[1] - abs_offsets[0], abs_offsets[2] - abs_offsets[1])
        # a joint's own q_offset adds to its motion: theta_k = sign_k (q_k + q_offset_k) + offset_k
        offsets = tuple(float(o + signs[i] * joints[k].q_offset) for i, (o, k) in enumerate(zip(offsets, pitch_joints)))
        lengths = tuple(float(math.hypot(d[0], d[2])) for d in vecs)
        th_a = [signs[i] * spec.q_min[k] + offsets[i] for i, k in enumerate(pitch_joints)]
        th_b = [signs[i] * spec.q_max[k] + offsets[i] for i, k in enumerate(pitch_joints)]
        return cls(
            lengths=lengths,
            signs=signs,
            offsets=offsets,
            pitch_joints=tuple(pitch_joints),
            yaw_joint=yaw_joint,
            p_shoulder_base=tuple(float(v) for v in p_shoulder),
            n_joints=spec.n,
            theta_min=tuple(float(min(a, b)) for a, b in zip(th_a, th_b)),
            theta_max=tuple(float(max(a, b)) for a, b in zip(th_a, th_b)),
        )

    # ------------------------------------------------------------------ joint maps
    def q_to_theta(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """Planar angles ``theta`` (3,) rad and the yaw ``psi`` rad of a spec configuration q (n,)."""
        q = as_vector("q", q, self.n_joints, finite=False)
        theta = np.array([s * q[k] + o for s, k, o in zip(self.signs, self.pitch_joints, self.offsets)])
        psi = 0.0 if self.yaw_joint is None else float(q[self.yaw_joint])
        return theta, psi

    def theta_to_q(self, theta: np.ndarray, psi: float = 0.0) -> np.ndarray:
        """Spec configuration q (n,) from planar angles ``theta`` (3,) rad and yaw ``psi`` rad."""
        theta = as_vector("theta", theta, 3, finite=False)
        q = np.zeros(self.n_joints)
        for s, k, o, t in zip(self.signs, self.pitch_joints, self.offsets, theta):
            q[k] = s * (t - o)
        if self.yaw_joint is not None:
            q[self.yaw_joint] = psi
        return q

    def thetad_to_qd(self, thetad: np.ndarray, psid: float = 0.0) -> np.ndarray:
        """Joint velocities qd (n,) from planar rates ``thetad`` (3,) rad/s and yaw rate rad/s."""
        thetad = as_vector("thetad", thetad, 3, finite=False)
        qd = np.zeros(self.n_joints)
        for s, k, t in zip(self.signs, self.pitch_joints, thetad):
            qd[k] = s * t
        if self.yaw_joint is not None:
            qd[self.yaw_joint] = psid
        return qd

    def qd_to_thetad(self, qd: np.ndarray) -> np.ndarray:
        """Planar rates (3,) rad/s from joint velocities qd (n,)."""
        qd = as_vector("qd", qd, self.n_joints, finite=False)
        return np.array([s * qd[k] for s, k in zip(self.signs, self.pitch_joints)])

    def within_limits(self, theta: np.ndarray, tol: float = 1e-9) -> bool:
        """True when ``theta`` (3,) maps to joint values inside the spec's limits."""
        theta = np.asarray(theta, dtype=float)
        return bool(np.all(theta >= np.array(self.theta_min) - tol) and np.all(theta <= np.array(self.theta_max) + tol))

    # ------------------------------------------------------------------ plane <-> base frame
    def to_base(self, xy: np.ndarray, psi: float) -> np.ndarray:
        """Base-frame point(s) (..., 3), m, of planar point(s) ``xy`` (..., 2) at yaw ``psi``."""
        xy = np.asarray(xy, dtype=float)
        if xy.shape[-1] != 2:
            raise ValueError(f"PlanarArm.to_base: xy must have shape (..., 2), got {xy.shape}")
        u = np.array([math.cos(psi), math.sin(psi), 0.0])
        return np.asarray(self.p_shoulder_base) + xy[..., :1] * u + xy[..., 1:2] * np.array([0.0, 0.0, 1.0])

    def vel_to_base(self, vxy: np.ndarray, psi: float) -> np.ndarray:
        """Base-frame velocity (..., 3), m/s, of planar velocity ``vxy`` (..., 2) at yaw ``psi`` (no yaw rate)."""
        vxy = np.asarray(vxy, dtype=float)
        u = np.array([math.cos(psi), math.sin(psi), 0.0])
        return vxy[..., :1] * u + vxy[..., 1:2] * np.array([0.0, 0.0, 1.0])

    def from_base(self, p_base: np.ndarray) -> tuple[float, np.ndarray]:
        """Yaw ``psi`` (rad) that puts base point ``p_base`` (3,) in the arm's plane, and its planar (2,) point, m.

        The yaw faces the point (planar x >= 0). A point on the yaw axis gets psi = 0.
        """
        p = np.asarray(p_base, dtype=float) - np.asarray(self.p_shoulder_base)
        if p.shape != (3,):
            raise ValueError(f"PlanarArm.from_base: p_base must have shape (3,), got {np.shape(p_base)}")
        d = math.hypot(p[0], p[1])
        psi = math.atan2(p[1], p[0]) if d > 1e-12 else 0.0
        return psi, np.array([d, p[2]])


@dataclass(frozen=True)
class PlanarIKResult:
    """Result of :func:`planar_ik`: ``theta`` (3,) rad, ``elbow``, ``success``, ``reason``."""

    theta: np.ndarray
    elbow: Elbow
    success: bool
    reason: str = ""


def planar_fk(arm: PlanarArm, theta: np.ndarray) -> np.ndarray:
    """Planar pose ``(x, y, phi)`` (3,) of the ee (m, m, rad) for angles ``theta`` (3,) rad.

    Report 003 III.2.1::

        x = l1 cos(t1) + l2 cos(t1 + t2) + l3 cos(t1 + t2 + t3)
        y = l1 sin(t1) + l2 sin(t1 + t2) + l3 sin(t1 + t2 + t3)

    >>> np.round(planar_fk(PlanarArm(lengths=(0.1, 0.1, 0.1)), np.zeros(3)), 9).tolist()
    [0.3, 0.0, 0.0]
    """
    t1, t2, t3 = as_vector("theta", theta, 3, finite=False)
    l1, l2, l3 = arm.lengths
    x = l1 * math.cos(t1) + l2 * math.cos(t1 + t2) + l3 * math.cos(t1 + t2 + t3)
    y = l1 * math.sin(t1) + l2 * math.sin(t1 + t2) + l3 * math.sin(t1 + t2 + t3)
    return np.array([x, y, t1 + t2 + t3])


def planar_points(arm: PlanarArm, theta: np.ndarray) -> np.ndarray:
    """Shoulder, elbow, wrist and ee positions (4, 2) in the plane, m."""
    t1, t2, t3 = as_vector("theta", theta, 3, finite=False)
    a = np.cumsum([t1, t2, t3])
    pts = [np.zeros(2)]
    for l, ang in zip(arm.lengths, a):
        pts.append(pts[-1] + l * np.array([math.cos(ang), math.sin(ang)]))
    return np.array(pts)


def planar_jacobian(arm: PlanarArm, theta: np.ndarray) -> np.ndarray:
    """Jacobian (3, 3) of ``(x, y, phi)`` with respect to ``theta`` (derivative of III.2.1)."""
    t1, t2, t3 = as_vector("theta", theta, 3, finite=False)
    l1, l2, l3 = arm.lengths
    a1, a2, a3 = t1, t1 + t2, t1 + t2 + t3
    s = (l1 * math.sin(a1), l2 * math.sin(a2), l3 * math.sin(a3))
    c = (l1 * math.cos(a1), l2 * math.cos(a2), l3 * math.cos(a3))
    return np.array(
        [
            [-(s[0] + s[1] + s[2]), -(s[1] + s[2]), -s[2]],
            [c[0] + c[1] + c[2], c[1] + c[2], c[2]],
            [1.0, 1.0, 1.0],
        ]
    )


def planar_ik(arm: PlanarArm, x: float, y: float, phi: float, elbow: Elbow = "up", check_limits: bool = True) -> PlanarIKResult:
    """Joint angles reaching ``(x, y)`` (m) with gripper orientation ``phi`` (rad), report III.2.2.

    The wrist point is ``x_B = x - l3 cos(phi)``, ``y_B = y - l3 sin(phi)``; then
    ``theta_2 = +-acos(((x_B^2 + y_B^2) - (l1^2 + l2^2)) / (2 l1 l2))`` and
    ``theta_3 = phi - theta_1 - theta_2``. The report writes ``theta_1`` with an arcsine,
    which only covers [-pi/2, pi/2]; we use the equivalent two-argument form
    ``theta_1 = atan2(y_B, x_B) - atan2(l2 sin(theta_2), l1 + l2 cos(theta_2))``, whose sine
    is the report's expression, valid over the whole circle.

    ``elbow="up"`` takes ``theta_2 <= 0`` (the elbow above the shoulder-wrist line for a
    forward-pointing arm, the OpenManipulator-X's usual posture), ``"down"`` ``theta_2 >= 0``.
    Unreachable targets and (with ``check_limits``) solutions outside the joint limits come
    back with ``success=False`` and a reason.
    """
    if elbow not in ("up", "down"):
        raise ValueError(f"planar_ik: elbow must be 'up' or 'down', got {elbow!r}")
    l1, l2, l3 = arm.lengths
    xb = x - l3 * math.cos(phi)
    yb = y - l3 * math.sin(phi)
    r2 = xb * xb + yb * yb
    c2 = (r2 - (l1 * l1 + l2 * l2)) / (2.0 * l1 * l2)
    nan = np.full(3, np.nan)
    if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
        what = "beyond the reach" if c2 > 1 else "inside the inner radius"
        return PlanarIKResult(
            theta=nan,
            elbow=elbow,
            success=False,
            reason=f"wrist point ({xb:.4f}, {yb:.4f}) m is {what} of links 1-2 (cos(theta_2) = {c2:.4f})",
        )
    c2 = min(1.0, max(-1.0, c2))
    # acos is ill-conditioned at +-1 (1 - 1e-16 gives a 1.5e-8 rad bend): snap the stretched
    # and folded arms so that they come out exactly singular
    t2 = 0.0 if c2 > 1.0 - 1e-12 else (math.pi if c2 < -1.0 + 1e-12 else math.acos(c2))
    if elbow == "up":
        t2 = -t2
    t1 = math.atan2(yb, xb) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    t3 = phi - t1 - t2
    theta = np.array([_wrap(t1), t2, _wrap(t3)])
    if check_limits and not arm.within_limits(theta):
        # try the 2 pi equivalents of the absolute angles before giving up
        for k1 in (-1, 0, 1):
            for k3 in (-1, 0, 1):
                cand = theta + 2 * math.pi * np.array([k1, 0, k3])
                if arm.within_limits(cand):
                    return PlanarIKResult(theta=cand, elbow=elbow, success=True)
        return PlanarIKResult(
            theta=theta,
            elbow=elbow,
            success=False,
            reason=f"elbow-{elbow} solution {np.round(theta, 4).tolist()} rad is outside the joint limits",
        )
    return PlanarIKResult(theta=theta, elbow=elbow, success=True)


def planar_ik_all(arm: PlanarArm, x: float, y: float, phi: float, check_limits: bool = True) -> list[PlanarIKResult]:
    """Both elbow configurations (up first) of :func:`planar_ik`, failed ones included."""
    return [planar_ik(arm, x, y, phi, e, check_limits) for e in ("up", "down")]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
