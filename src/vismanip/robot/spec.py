"""Kinematic and dynamic specification of a serial arm.

A :class:`RobotSpec` is a chain of :class:`JointSpec`. Each joint ``i`` has a fixed placement
``T_prev_joint`` relative to the previous link's frame (the base for ``i = 0``), followed by the
joint motion: a rotation (revolute) or translation (prismatic) by ``q_i + q_offset`` along its
``axis`` expressed in the joint frame. The frame after the motion is link ``i``'s frame; the
link's mass, centre of mass and inertia are given in it. The end-effector frame ``ee`` is
``T_last_ee`` after the last link.

Constructors build the chain from classic (standard) DH, modified (Craig) DH, or joint axes
and origins (URDF style):

- modified DH, Craig: ``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)``;
  the fixed part is ``RotX(alpha) TransX(a) TransZ(d)`` (TransZ commutes with RotZ).
- classic DH: ``T_{i-1,i} = RotZ(theta_i) TransZ(d_i) TransX(a_i) RotX(alpha_i)``; the fixed part
  ``F_i = TransZ(d_i) TransX(a_i) RotX(alpha_i)`` comes *after* joint i's motion, so joint i's
  placement is ``F_{i-1}`` and ``F_n`` goes into ``T_last_ee``.

Units: m, rad, kg, kg m^2, N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal, Sequence

import numpy as np

from ..errors import ConfigError
from ..spatial import make_T, rot_axis_angle, rotx, rpy_to_R

__all__ = ["JointSpec", "RobotSpec", "DHRow"]


@dataclass(frozen=True)
class DHRow:
    """One row of a DH table: ``a`` (m), ``d`` (m), ``alpha`` (rad), ``theta_offset`` (rad)."""

    a: float
    d: float
    alpha: float
    theta_offset: float = 0.0


@dataclass(frozen=True)
class JointSpec:
    """One joint and the link that follows it.

    Attributes
    ----------
    name : joint name.
    T_prev_joint : (4, 4) fixed placement of the joint frame in the previous link's frame.
    axis : (3,) unit axis of motion in the joint frame.
    kind : "revolute" or "prismatic".
    q_offset : added to q before the motion (DH theta offsets), rad or m.
    q_min, q_max : position limits, rad or m.
    qd_max : velocity limit (symmetric), rad/s.
    qdd_max : acceleration limit (symmetric), rad/s^2.
    jerk_max : jerk limit (symmetric), rad/s^3; inf when unknown.
    torque_max : effort limit (symmetric), N m or N: a servo's stall torque.
    no_load_speed : speed at which the motor's torque-speed line reaches zero, rad/s (or m/s):
        the torque available in the direction of motion falls linearly from ``torque_max`` at
        rest to 0 at this speed (a DC servo's line); inf: ``torque_max`` at every speed.
    mass : link mass, kg.
    com : (3,) centre of mass in the link frame, m; None to place it at the middle of the link.
    inertia : (3,) principal moments about the centre of mass, in the link frame's axes,
        kg m^2; None to compute them from a solid cylinder along the link.
    link_radius : radius of the link's collision and visual capsule, m.
    """

    name: str
    T_prev_joint: np.ndarray
    axis: np.ndarray
    q_min: float
    q_max: float
    qd_max: float
    qdd_max: float
    jerk_max: float = math.inf
    torque_max: float = math.inf
    no_load_speed: float = math.inf
    kind: Literal["revolute", "prismatic"] = "revolute"
    q_offset: float = 0.0
    mass: float = 1.0
    com: np.ndarray | None = None
    inertia: np.ndarray | None = None
    link_radius: float = 0.04

    def __post_init__(self) -> None:
        T = np.asarray(self.T_prev_joint, dtype=float)
        if T.shape != (4, 4):
            raise ConfigError(f"joint {self.name}: T_prev_joint must be (4, 4), got shape {T.shape}")
        axis = np.asarray(self.axis, dtype=float)
        if axis.shape != (3,) or not np.isclose(np.linalg.norm(axis), 1.0):
            raise ConfigError(f"joint {self.name}: axis must be a unit 3-vector, got {self.axis!r}")
        object.__setattr__(self, "T_prev_joint", T)
        object.__setattr__(self, "axis", axis)
        if self.kind not in ("revolute", "prismatic"):
            raise ConfigError(f"joint {self.name}: kind must be 'revolute' or 'prismatic', got {self.kind!r}")
        if not self.q_min < self.q_max:
            raise ConfigError(f"joint {self.name}: expected q_min < q_max, got {self.q_min!r} >= {self.q_max!r}")
        for attr in ("qd_max", "qdd_max", "jerk_max", "torque_max", "no_load_speed", "mass", "link_radius"):
            if not getattr(self, attr) > 0:
                raise ConfigError(f"joint {self.name}: {attr} must be > 0, got {getattr(self, attr)!r}")


@dataclass(frozen=True)
class RobotSpec:
    """A serial arm: joints, end-effector frame, home configuration.

    Attributes
    ----------
    name : model name ("panda", "crs-catalyst5", ...).
    joints : the chain, base to tip.
    T_last_ee : (4, 4) end-effector (flange) frame in the last link's frame.
    q_home : (n,) home configuration, rad.
    base_radius, base_height : size of the pedestal drawn under the first joint, m.
    source : where the numbers come from (documentation, paper, table).
    """

    name: str
    joints: tuple[JointSpec, ...]
    T_last_ee: np.ndarray = field(default_factory=lambda: np.eye(4))
    q_home: np.ndarray | None = None
    base_radius: float = 0.08
    base_height: float = 0.05
    source: str = ""

    def __post_init__(self) -> None:
        if len(self.joints) == 0:
            raise ConfigError(f"robot {self.name}: needs at least one joint")
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "T_last_ee", np.asarray(self.T_last_ee, dtype=float))
        q_home = np.zeros(self.n) if self.q_home is None else np.asarray(self.q_home, dtype=float)
        if q_home.shape != (self.n,):
            raise ConfigError(f"robot {self.name}: q_home must have {self.n} values, got {q_home.shape}")
        if np.any(q_home < self.q_min) or np.any(q_home > self.q_max):
            raise ConfigError(f"robot {self.name}: q_home {q_home.tolist()} is outside the joint limits")
        object.__setattr__(self, "q_home", q_home)

    # ------------------------------------------------------------------ limits as arrays
    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    def _arr(self, attr: str) -> np.ndarray:
        return np.array([getattr(j, attr) for j in self.joints], dtype=float)

    @property
    def q_min(self) -> np.ndarray:
        return self._arr("q_min")

    @property
    def q_max(self) -> np.ndarray:
        return self._arr("q_max")

    @property
    def qd_max(self) -> np.ndarray:
        return self._arr("qd_max")

    @property
    def qdd_max(self) -> np.ndarray:
        return self._arr("qdd_max")

    @property
    def jerk_max(self) -> np.ndarray:
        return self._arr("jerk_max")

    @property
    def torque_max(self) -> np.ndarray:
        return self._arr("torque_max")

    @property
    def no_load_speed(self) -> np.ndarray:
        return self._arr("no_load_speed")

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def link_length(self, i: int) -> np.ndarray:
        """Vector (3,) from link i's origin to the next joint's (or the ee's) origin, in link i's frame."""
        T_next = self.joints[i + 1].T_prev_joint if i + 1 < self.n else self.T_last_ee
        return T_next[:3, 3].copy()

    def link_com(self, i: int) -> np.ndarray:
        j = self.joints[i]
        return 0.5 * self.link_length(i) if j.com is None else np.asarray(j.com, dtype=float)

    def link_inertia(self, i: int) -> np.ndarray:
        """Principal moments (3,) about the CoM, kg m^2 (solid cylinder along the link unless given).

        The cylinder's axis is the link direction; its moments are rotated onto the link
        frame's axes by taking the diagonal of the rotated tensor (an approximation that keeps
        the inertia positive and of the right size, which is what a placeholder needs).
        """
        j = self.joints[i]
        if j.inertia is not None:
            return np.asarray(j.inertia, dtype=float)
        L = max(float(np.linalg.norm(self.link_length(i))), 2.0 * j.link_radius)
        r = j.link_radius
        m = j.mass
        i_axis = 0.5 * m * r * r
        i_perp = m * (3 * r * r + L * L) / 12.0
        d = self.link_length(i)
        u = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([0.0, 0.0, 1.0])
        I = i_perp * np.eye(3) + (i_axis - i_perp) * np.outer(u, u)
        return np.diag(I).copy()

    def clip_q(self, q: np.ndarray) -> np.ndarray:
        """Joint positions clipped into [q_min, q_max]."""
        return np.clip(q, self.q_min, self.q_max)

    def with_home(self, q_home: Sequence[float]) -> RobotSpec:
        return replace(self, q_home=np.asarray(q_home, dtype=float))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_dh(
        cls,
        name: str,
        dh: Sequence[DHRow],
        convention: Literal["modified", "classic"],
        limits: dict[str, Sequence[float]],
        T_flange: np.ndarray | None = None,
        masses: Sequence[float] | None = None,
        link_radii: Sequence[float] | float = 0.04,
        q_home: Sequence[float] | None = None,
        source: str = "",
        **kwargs,
    ) -> RobotSpec:
        """Build a revolute arm from a DH table.

        Parameters
        ----------
        dh : one :class:`DHRow` per joint (a, d, alpha, theta offset), m and rad.
        convention : "modified" (Craig: row i holds a_{i-1}, alpha_{i-1}, d_i, theta_i) or
            "classic" (standard: row i holds a_i, alpha_i, d_i, theta_i).
        limits : per-joint sequences under keys q_min, q_max, qd_max, qdd_max and optionally
            jerk_max, torque_max.
        T_flange : (4, 4) extra fixed transform from the last DH frame to the flange (ee).
        masses : per-link masses, kg.
        """
        n = len(dh)
        for key in ("q_min", "q_max", "qd_max", "qdd_max"):
            if key not in limits:
                raise ConfigError(f"robot {name}: limits.{key} is required")
        for key, vals in limits.items():
            if len(vals) != n:
                raise ConfigError(f"robot {name}: limits.{key} needs {n} values, got {len(vals)}")
        radii = [link_radii] * n if np.isscalar(link_radii) else list(link_radii)
        masses = [1.0] * n if masses is None else list(masses)
        placements: list[np.ndarray] = []
        if convention == "modified":
            for row in dh:
                placements.append(make_T(rotx(row.alpha)) @ make_T(t=[row.a, 0.0, row.d]))
            T_last = np.eye(4)
        elif convention == "classic":
            fixed = [make_T(t=[0.0, 0.0, r.d]) @ make_T(t=[r.a, 0.0, 0.0]) @ make_T(rotx(r.alpha)) for r in dh]
            placements = [np.eye(4)] + fixed[:-1]
            T_last = fixed[-1]
        else:
            raise ConfigError(f"robot {name}: convention must be 'modified' or 'classic', got {convention!r}")
        T_last_ee = T_last @ (np.eye(4) if T_flange is None else np.asarray(T_flange, dtype=float))
        joints = [
            _joint(i, f"joint{i + 1}", placements[i], np.array([0.0, 0.0, 1.0]), limits, masses, radii, row.theta_offset)
            for i, row in enumerate(dh)
        ]
        return cls(name=name, joints=tuple(joints), T_last_ee=T_last_ee, q_home=q_home, source=source, **kwargs)

    @classmethod
    def from_axes(
        cls,
        name: str,
        origins: Sequence[Sequence[float]],
        axes: Sequence[Sequence[float]],
        limits: dict[str, Sequence[float]],
        T_last_ee: np.ndarray | None = None,
        rpys: Sequence[Sequence[float]] | None = None,
        masses: Sequence[float] | None = None,
        link_radii: Sequence[float] | float = 0.04,
        q_home: Sequence[float] | None = None,
        joint_names: Sequence[str] | None = None,
        source: str = "",
        **kwargs,
    ) -> RobotSpec:
        """Build a revolute arm from joint origins (m) and axes, URDF style.

        ``origins[i]`` (and optional ``rpys[i]``, rad) place joint i in the previous link's
        frame; ``axes[i]`` is its axis there.
        """
        n = len(origins)
        if len(axes) != n:
            raise ConfigError(f"robot {name}: {n} origins but {len(axes)} axes")
        radii = [link_radii] * n if np.isscalar(link_radii) else list(link_radii)
        masses = [1.0] * n if masses is None else list(masses)
        joints = []
        for i in range(n):
            R = np.eye(3) if rpys is None else rpy_to_R(*rpys[i])
            axis = np.asarray(axes[i], dtype=float)
            jname = joint_names[i] if joint_names else f"joint{i + 1}"
            joints.append(_joint(i, jname, make_T(R, origins[i]), axis / np.linalg.norm(axis), limits, masses, radii))
        return cls(
            name=name,
            joints=tuple(joints),
            T_last_ee=np.eye(4) if T_last_ee is None else T_last_ee,
            q_home=q_home,
            source=source,
            **kwargs,
        )


def _joint(i, name, T_prev, axis, limits, masses, radii, q_offset: float = 0.0) -> JointSpec:
    """Joint ``i`` of a chain built from per-joint limit sequences (constructors above)."""
    n_inf = [math.inf] * (i + 1)
    return JointSpec(
        name=name,
        T_prev_joint=T_prev,
        axis=axis,
        q_offset=q_offset,
        q_min=float(limits["q_min"][i]),
        q_max=float(limits["q_max"][i]),
        qd_max=float(limits["qd_max"][i]),
        qdd_max=float(limits["qdd_max"][i]),
        jerk_max=float(limits.get("jerk_max", n_inf)[i]),
        torque_max=float(limits.get("torque_max", n_inf)[i]),
        no_load_speed=float(limits.get("no_load_speed", n_inf)[i]),
        mass=float(masses[i]),
        link_radius=float(radii[i]),
    )


def joint_motion(joint: JointSpec, q: float) -> np.ndarray:
    """Transform (4, 4) of the joint's motion by ``q`` (offset included)."""
    angle = q + joint.q_offset
    if joint.kind == "revolute":
        return make_T(rot_axis_angle(joint.axis, angle))
    return make_T(t=joint.axis * angle)
