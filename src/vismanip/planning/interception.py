"""Interception planning of papers/004 (Haselirad's thesis), Ch. II "Control Model", Ch. III and Ch. IV.

- Camera to world (Ch. III, eqs. 48-49): ``P_w = R P_c + t``, ``V_w = R V_c`` (see
  :mod:`vismanip.camera.kinect` for how the thesis' rotation and translation are read).
- Prediction after the reaction interval ``t`` under gravity, air resistance ignored
  (eqs. 24-26): ``x_1 = v_x t + x_0``, ``y_1 = v_y t + y_0``, ``z_1 = -g t^2 / 2 + v_z t + z_0``
  in the world (= robot base) frame, z up; the thesis uses t = 0.1 s.
- Joint targets from the analytic IK (eqs. 31-44, :mod:`vismanip.robot.ik_crs`), the first
  three joints only, the wrist held.
- Joint accelerations from ``dtheta = theta_ddot t^2 / 2 + theta_dot_0 t`` with
  ``theta_dot_0 = 0`` (eq. 44): ``theta_ddot_i = 2 dtheta_i / t^2`` (eq. 45).
- Trajectories (Ch. III, Figs. 28-29): theta and theta_ddot pass "through the saturation
  blocks" (joint range, velocity and acceleration limits) into one "continuous sigmoid"
  block per joint, which "generates a sigmoid trajectory from the current position and
  acceleration to the target's position". We implement that block as the time-optimal
  trajectory from the current position and velocity to rest at the target under the block's
  velocity and acceleration bounds (a trapezoidal velocity profile: S-shaped position, the
  usual meaning of a sigmoid trajectory generator; QUARC's block documentation was not
  available to check its exact shape).
- The reachable-volume analysis of Ch. IV (eqs. 50-58), :func:`reachable_volume`.
- Beyond the thesis, :func:`earliest_rendezvous`: the earliest time along the predicted path
  at which the arm can be waiting at the object's position (the usual time-optimal
  interception point of catching and batting systems), for an arm too slow to reach the
  position predicted for the fixed interval t.

Note on eq. 45 as the sigmoid's acceleration: a rest-to-rest profile with peak acceleration
``2 dtheta / t^2`` takes ``sqrt(2) t`` (41 % longer than t) to arrive; ``accel="arrive"``
(``4 dtheta / t^2``, the least rest-to-rest acceleration that arrives by t) and
``accel="limit"`` (the joint's own limit) are offered besides the thesis' ``"thesis"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np

from ..config import check_positive
from ..estimation.ballistics import STANDARD_GRAVITY
from ..robot.ik_crs import CrsIKResult, crs_ik_position
from ..robot.kinematics import fk
from ..robot.models.crs_catalyst5 import CRS_TABLE6_LIMITS, WorkingVolume
from ..robot.spec import RobotSpec
from ..types import as_vector

__all__ = [
    "THESIS_REACTION_S",
    "FRAMES_TWO_FRAME",
    "FRAMES_BLUR_ONE_FRAME",
    "FRAMES_ALL_FIRST_FRAME",
    "camera_to_world",
    "predict_position",
    "thesis_joint_accelerations",
    "SigmoidProfile",
    "JointTrajectory",
    "InterceptionPlan",
    "JointState",
    "InterceptionTarget",
    "InterceptionSettings",
    "ACCEL_MODES",
    "plan_interception",
    "Rendezvous",
    "RendezvousSettings",
    "earliest_rendezvous",
    "time_to_reach",
    "ReachableVolume",
    "reachable_volume",
    "frames_needed_for_camera",
]

THESIS_REACTION_S = 0.1  # s, the predefined time interval (Ch. IV)
# Frames after which the velocity along world x, y, z is known (Ch. IV):
FRAMES_TWO_FRAME = (2, 2, 2)  # velocity from two frames: motion starts after the second
FRAMES_BLUR_ONE_FRAME = (1, 2, 1)  # blur gives camera x, y = world x, z; depth (world y) needs frame 2
FRAMES_ALL_FIRST_FRAME = (1, 1, 1)  # if v_y were known from the first frame too


# ---------------------------------------------------------------------------- state, prediction
def camera_to_world(p_cam: np.ndarray, v_cam: np.ndarray, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 48-49: position ``R p + t`` and velocity ``R v`` (3,) in the world, m and m/s.

    Parameters
    ----------
    p_cam, v_cam : (3,) position (m) and velocity (m/s) in the optical camera frame.
    T_world_cam : (4, 4) pose of the camera in the world.
    """
    T = np.asarray(T_world_cam, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"camera_to_world: expected T_world_cam of shape (4, 4), got {T.shape}")
    p = np.asarray(p_cam, dtype=float)
    v = np.asarray(v_cam, dtype=float)
    if p.shape != (3,) or v.shape != (3,):
        raise ValueError(f"camera_to_world: expected p_cam and v_cam of shape (3,), got {p.shape} and {v.shape}")
    R = T[:3, :3]
    return R @ p + T[:3, 3], R @ v


def predict_position(
    p0_world: np.ndarray, v0_world: np.ndarray, t_s: float | np.ndarray, gravity: np.ndarray = STANDARD_GRAVITY
) -> np.ndarray:
    """Eqs. 24-26: the object's position ``t_s`` after (p0, v0), gravity only.

    Parameters
    ----------
    p0_world, v0_world : (3,) position (m) and velocity (m/s), world frame (z up).
    t_s : scalar or (N,) times, s.
    gravity : (3,) m/s^2 (default (0, 0, -9.81)).

    Returns
    -------
    (3,) or (N, 3) positions, m.

    Examples
    --------
    The thesis' reaction interval t = 0.1 s:

    >>> (np.round(predict_position([0.0, 0.0, 1.0], [1.0, 0.0, 2.0], 0.1), 5) + 0.0).tolist()
    [0.1, 0.0, 1.15095]
    """
    p0 = np.asarray(p0_world, dtype=float)
    v0 = np.asarray(v0_world, dtype=float)
    g = np.asarray(gravity, dtype=float)
    t = np.asarray(t_s, dtype=float)
    if t.ndim == 0:
        return p0 + v0 * t + 0.5 * g * t * t  # eqs. 24-26
    return p0[None, :] + v0[None, :] * t[:, None] + 0.5 * g[None, :] * (t * t)[:, None]


def thesis_joint_accelerations(q0: np.ndarray, q_target: np.ndarray, t_s: float, qd0: np.ndarray | None = None) -> np.ndarray:
    """Eqs. 44-45: ``theta_ddot = 2 (dtheta - theta_dot_0 t) / t^2`` (rad/s^2); with the thesis'
    ``theta_dot_0 = 0`` this is ``2 dtheta / t^2``."""
    check_positive("t_s", t_s)
    dq = np.asarray(q_target, dtype=float) - np.asarray(q0, dtype=float)
    v0 = np.zeros_like(dq) if qd0 is None else np.asarray(qd0, dtype=float)
    return 2.0 * (dq - v0 * t_s) / (t_s * t_s)


# ---------------------------------------------------------------------------- sigmoid block
def sample_segments(q0: float, v0: float, segments, t_s: float) -> tuple[bool, float, float, float]:
    """Sample a chain of constant-acceleration segments ``[(duration_s, acceleration), ...]``
    starting at ``(q0, v0)``: ``(inside, q, v, qdd)`` at ``t_s`` (s from the start); after the
    last segment ``inside`` is False and ``(q, v)`` is the chain's end state with ``qdd = 0``."""
    q, v = q0, v0
    t = max(0.0, float(t_s))
    for dt, acc in segments:
        if t <= dt:
            return True, q + v * t + 0.5 * acc * t * t, v + acc * t, acc
        q += v * dt + 0.5 * acc * dt * dt
        v += acc * dt
        t -= dt
    return False, q, v, 0.0


@dataclass(frozen=True)
class SigmoidProfile:
    """Time-optimal 1-D motion from ``(q0, v0)`` to rest at ``q1`` under ``|v| <= v_max`` and
    ``|a| <= a_max``: a sequence of constant-acceleration segments (module doc).

    Attributes
    ----------
    q0, v0, q1 : start position, start velocity, target (rad, rad/s).
    v_max, a_max : bounds (rad/s, rad/s^2).
    segments : ((duration_s, accel), ...).
    velocity_saturated : whether the profile cruises at v_max (the velocity limit is active).
    """

    q0: float
    v0: float
    q1: float
    v_max: float
    a_max: float
    segments: tuple[tuple[float, float], ...]
    velocity_saturated: bool

    @classmethod
    def plan(cls, q0: float, v0: float, q1: float, v_max: float, a_max: float) -> SigmoidProfile:
        """Build the profile (see class doc)."""
        check_positive("SigmoidProfile.v_max", v_max)
        check_positive("SigmoidProfile.a_max", a_max)
        q0, v0, q1 = float(q0), float(v0), float(q1)
        segs: list[tuple[float, float]] = []
        sat = False
        d = q1 - q0
        s = 1.0 if (d > 0 or (d == 0 and v0 <= 0)) else -1.0
        d, v = s * d, s * v0  # now the target is ahead (d >= 0)
        a, vm = a_max, v_max
        if v < 0:  # moving away: stop first
            segs.append((-v / a, s * a))
            d += v * v / (2 * a)
            v = 0.0
        if v * v / (2 * a) > d + 1e-15:  # cannot stop before the target: stop, then come back
            segs.append((v / a, -s * a))
            over = v * v / (2 * a) - d
            back = cls.plan(0.0, 0.0, -over, v_max, a_max)
            segs.extend((dt, s * acc) for dt, acc in back.segments)
            return cls(q0, v0, q1, v_max, a_max, tuple(segs), back.velocity_saturated)
        if v > vm:  # faster than allowed: slow down to v_max
            segs.append(((v - vm) / a, -s * a))
            d -= (v * v - vm * vm) / (2 * a)
            v = vm
        vp = math.sqrt(a * d + 0.5 * v * v)  # peak of the triangular profile
        if vp <= vm:
            segs.append(((vp - v) / a, s * a))
            segs.append((vp / a, -s * a))
        else:
            sat = True
            segs.append(((vm - v) / a, s * a))
            cruise = (d - (vm * vm - v * v) / (2 * a) - vm * vm / (2 * a)) / vm
            segs.append((max(cruise, 0.0), 0.0))
            segs.append((vm / a, -s * a))
        segs = [(dt, acc) for dt, acc in segs if dt > 0]
        return cls(q0, v0, q1, v_max, a_max, tuple(segs), sat)

    @property
    def duration_s(self) -> float:
        return float(sum(dt for dt, _ in self.segments))

    def sample(self, t_s: float) -> tuple[float, float, float]:
        """Position, velocity, acceleration at time ``t_s`` (s, from the start)."""
        inside, q, v, acc = sample_segments(self.q0, self.v0, self.segments, t_s)
        return (q, v, acc) if inside else (self.q1, 0.0, 0.0)


@dataclass(frozen=True)
class JointTrajectory:
    """One :class:`SigmoidProfile` per joint, started at ``t0_s``."""

    profiles: tuple[SigmoidProfile, ...]
    t0_s: float = 0.0

    @property
    def duration_s(self) -> float:
        """Time until every joint is at rest at its target, s."""
        return max(p.duration_s for p in self.profiles)

    @property
    def arrival_s(self) -> np.ndarray:
        """(n,) each joint's arrival time after the start, s."""
        return np.array([p.duration_s for p in self.profiles])

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each (n,), at absolute time ``t_s`` (rad, rad/s, rad/s^2)."""
        out = np.array([p.sample(t_s - self.t0_s) for p in self.profiles])
        return out[:, 0], out[:, 1], out[:, 2]


# ---------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class InterceptionPlan:
    """Joint-space plan to the predicted interception point.

    Attributes
    ----------
    success : the target is inside the working volume (when one is given), reachable within
        the joint ranges, and every joint arrives by the deadline.
    reason : "ok", or what failed ("outside the working volume", "out of reach",
        "outside joint range (clipped): ...", "too late: ...").
    p_target_world : (3,) the point aimed at, m.
    ik : the IK result (None when the point was rejected before).
    q_target : (n,) the commanded target after the position saturation (clipped to the
        ranges), rad; None when no target could be formed.
    qdd_eq45 : (n,) the thesis' accelerations 2 dtheta / t^2 (eq. 45; 0 for the held wrist).
    qdd_used : (n,) the sigmoid blocks' accelerations after the acceleration saturation.
    saturated : which saturation blocks acted: {"position": (n,) bool, "acceleration": ...,
        "velocity": ...}.
    trajectory : the joint trajectory (None when no target).
    deadline_s : time from the start at which the object is at ``p_target_world``, s.
    p_ee_at_deadline : (3,) where the tool point is at the deadline, m (world).
    miss_at_deadline_m : its distance to the target, m.
    """

    success: bool
    reason: str
    p_target_world: np.ndarray
    ik: CrsIKResult | None = None
    q_target: np.ndarray | None = None
    qdd_eq45: np.ndarray | None = None
    qdd_used: np.ndarray | None = None
    saturated: dict = field(default_factory=dict)
    trajectory: JointTrajectory | None = None
    deadline_s: float = float("nan")
    p_ee_at_deadline: np.ndarray | None = None
    miss_at_deadline_m: float = float("nan")

    @property
    def in_time(self) -> bool:
        """Whether every joint reaches its target by the deadline."""
        return self.trajectory is not None and bool(np.all(self.trajectory.arrival_s <= self.deadline_s + 1e-9))


@dataclass(frozen=True)
class JointState:
    """Where the arm is now: joint positions ``q`` (n,, rad), velocities ``qd`` (n,, rad/s;
    None: at rest) and the absolute time ``t_s`` (s) they hold at."""

    q: np.ndarray
    qd: np.ndarray | None = None
    t_s: float = 0.0

    def __post_init__(self) -> None:
        q = as_vector("JointState.q", self.q, finite=False)
        object.__setattr__(self, "q", q)
        if self.qd is not None:
            object.__setattr__(self, "qd", as_vector("JointState.qd", self.qd, len(q), finite=False))


@dataclass(frozen=True)
class InterceptionTarget:
    """Where the object will be, ``p_world`` (3,, m, world frame; eqs. 24-26), and how long from
    now, ``time_s`` (t of eq. 45, s, > 0)."""

    p_world: np.ndarray
    time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_world", as_vector("InterceptionTarget.p_world", self.p_world, 3, finite=False))
        check_positive("InterceptionTarget.time_s", self.time_s)


ACCEL_MODES = ("thesis", "arrive", "limit")


@dataclass(frozen=True)
class InterceptionSettings:
    """How :func:`plan_interception` plans.

    Attributes
    ----------
    accel : the sigmoid blocks' acceleration (module doc): "thesis" (eq. 45), "arrive"
        (4 dtheta / t^2) or "limit" (qdd_max); always saturated at qdd_max.
    working_volume : when given, targets outside it are rejected (the thesis: the object must
        be inside the working volume after the interval).
    elbow : IK branch, "up", "down" or "auto".
    min_accel : floor of the blocks' acceleration, rad/s^2 (a joint that needs no motion), > 0.
    T_world_base : (4, 4) the arm's base in the world (None: identity, the thesis' world
        frame is the robot's base).
    """

    accel: Literal["thesis", "arrive", "limit"] = "thesis"
    working_volume: WorkingVolume | None = None
    elbow: Literal["up", "down", "auto"] = "up"
    min_accel: float = 1e-3
    T_world_base: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.accel not in ACCEL_MODES:
            raise ValueError(f"InterceptionSettings.accel must be 'thesis', 'arrive' or 'limit', got {self.accel!r}")
        if self.elbow not in ("up", "down", "auto"):
            raise ValueError(f"InterceptionSettings.elbow must be 'up', 'down' or 'auto', got {self.elbow!r}")
        check_positive("InterceptionSettings.min_accel", self.min_accel)
        object.__setattr__(self, "T_world_base", _base_pose("InterceptionSettings", self.T_world_base))


def _base_pose(owner: str, T_world_base: np.ndarray | None) -> np.ndarray | None:
    """``T_world_base`` as a (4, 4) float array (None stays None), or a ValueError naming it."""
    if T_world_base is None:
        return None
    T = np.asarray(T_world_base, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{owner}.T_world_base: expected shape (4, 4), got {T.shape}")
    return T


def _interception_inputs(spec: RobotSpec, current: JointState) -> tuple[np.ndarray, np.ndarray]:
    """The joint state of :func:`plan_interception` checked against the arm: q0 (n,), v0 (n,)."""
    q0 = current.q
    if q0.shape != (spec.n,):
        raise ValueError(f"plan_interception: expected current.q of shape ({spec.n},), got {q0.shape}")
    v0 = np.zeros(spec.n) if current.qd is None else current.qd
    return q0, v0


def _block_accelerations(
    spec: RobotSpec, q0: np.ndarray, q_t: np.ndarray, t: float, accel: str, min_accel: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sigmoid blocks' accelerations (n,): eq. 45's ``2 dtheta / t^2`` for the first three
    joints (the wrist is held, after eq. 44), the one ``accel`` asks for, and that one after
    the acceleration saturation block (with ``min_accel`` as its floor); with which joints
    the saturation clipped."""
    qdd45 = np.zeros(spec.n)
    qdd45[:3] = thesis_joint_accelerations(q0[:3], q_t[:3], t)
    if accel == "thesis":
        a_req = np.abs(qdd45)
    elif accel == "arrive":
        a_req = 2.0 * np.abs(qdd45)
    else:
        a_req = spec.qdd_max.copy()
    a_used = np.minimum(np.maximum(a_req, min_accel), spec.qdd_max)
    sat_acc = a_req > spec.qdd_max
    return qdd45, a_used, sat_acc


def _plan_failures(spec: RobotSpec, ik: CrsIKResult, traj: JointTrajectory, t: float) -> list[str]:
    """Why a plan does not intercept: its target was clipped into the joint ranges, or joints
    arrive after the deadline ``t`` (s); empty when it does."""
    reasons = []
    if not ik.success:
        reasons.append(ik.reason.replace("outside joint range:", "outside joint range (clipped):"))
    late = np.nonzero(traj.arrival_s > t + 1e-9)[0]
    if late.size:
        reasons.append(
            "too late: "
            + ", ".join(f"{spec.joints[i].name} arrives at {traj.arrival_s[i]:.3f} s" for i in late)
            + f" > {t:.3f} s"
        )
    return reasons


def plan_interception(
    spec: RobotSpec,
    current: JointState,
    target: InterceptionTarget,
    settings: InterceptionSettings = InterceptionSettings(),
) -> InterceptionPlan:
    """Plan the arm's motion to ``target.p_world``, reached ``target.time_s`` from now.

    Parameters
    ----------
    spec : the CataLyst-5 (or a spec with its kinematics), limits included.
    current : (5,) joint positions (rad) and velocities (rad/s; default rest) now, and the
        absolute time the trajectory starts at, s.
    target : the predicted object position (eqs. 24-26), world frame, and t of eq. 45.
    settings : the blocks' acceleration, the working volume, the IK branch, the acceleration
        floor and the arm's base in the world.

    Examples
    --------
    The CataLyst-5 with the Table 6 limits, from home to a point 0.1 s away:

    >>> from vismanip.robot.models.crs_catalyst5 import crs_catalyst5, crs_working_volume
    >>> spec = crs_catalyst5("table6")
    >>> wv = crs_working_volume(spec)
    >>> target = InterceptionTarget(wv.center + np.array([0.05, 0.10, -0.05]), 0.1)
    >>> plan = plan_interception(spec, JointState(spec.q_home), target, InterceptionSettings("arrive", wv))
    >>> plan.success, plan.reason, plan.miss_at_deadline_m < 1e-9
    (True, 'ok', True)
    """
    q0, v0 = _interception_inputs(spec, current)
    p_w, t, t0_s = target.p_world, float(target.time_s), current.t_s
    accel, working_volume, elbow = settings.accel, settings.working_volume, settings.elbow
    min_accel, T_world_base = settings.min_accel, settings.T_world_base
    if working_volume is not None and not working_volume.contains(p_w):
        return InterceptionPlan(
            success=False,
            reason=f"outside the working volume: predicted point {np.round(p_w, 3).tolist()} m, box "
            f"{np.round(working_volume.lower, 3).tolist()} .. {np.round(working_volume.upper, 3).tolist()} m",
            p_target_world=p_w,
            deadline_s=t,
        )
    T_wb = np.eye(4) if T_world_base is None else T_world_base
    p_b = np.linalg.solve(T_wb, np.append(p_w, 1.0))[:3]
    ik = crs_ik_position(p_b, q4=q0[3], q5=q0[4], spec=spec, elbow=elbow, check_limits=True)
    if not np.all(np.isfinite(ik.q)):
        return InterceptionPlan(success=False, reason=ik.reason, p_target_world=p_w, ik=ik, deadline_s=t)
    # saturation block, position (Fig. 29): clip the target into the joint ranges
    q_t = spec.clip_q(ik.q)
    sat_pos = np.abs(q_t - ik.q) > 1e-12
    qdd45, a_used, sat_acc = _block_accelerations(spec, q0, q_t, t, accel, min_accel)
    profiles = tuple(
        SigmoidProfile.plan(q0[i], v0[i], q_t[i], spec.qd_max[i], a_used[i]) for i in range(spec.n)
    )
    traj = JointTrajectory(profiles, t0_s)
    sat_vel = np.array([p.velocity_saturated for p in profiles])
    q_at = traj.sample(t0_s + t)[0]
    p_ee = (T_wb @ fk(spec, q_at))[:3, 3]
    miss = float(np.linalg.norm(p_ee - p_w))
    reasons = _plan_failures(spec, ik, traj, t)
    return InterceptionPlan(
        success=not reasons,
        reason="ok" if not reasons else "; ".join(reasons),
        p_target_world=p_w,
        ik=ik,
        q_target=q_t,
        qdd_eq45=qdd45,
        qdd_used=a_used,
        saturated={"position": sat_pos, "acceleration": sat_acc, "velocity": sat_vel},
        trajectory=traj,
        deadline_s=t,
        p_ee_at_deadline=p_ee,
        miss_at_deadline_m=miss,
    )


# ---------------------------------------------------------------------------- rendezvous
@dataclass(frozen=True)
class Rendezvous:
    """Result of :func:`earliest_rendezvous`.

    Attributes
    ----------
    success : some candidate time lets the arm arrive (at rest) by then with ``slack_s`` to spare.
    reason : "ok", or why none did ("no predicted point inside the volume and in reach", or
        "late by ... s": then the least late candidate is returned).
    t_s : the chosen absolute time, s (NaN when no candidate was in reach).
    p_world : (3,) the predicted object position then, m.
    q_target : (n,) the joint target (IK, wrist held), rad.
    arrival_s : the time the arm needs from now (its slowest joint), s.
    candidates : how many candidate times were inside the volume and in reach.
    """

    success: bool
    reason: str
    t_s: float
    p_world: np.ndarray
    q_target: np.ndarray | None
    arrival_s: float
    candidates: int


def time_to_reach(
    spec: RobotSpec,
    q_now: np.ndarray,
    qd_now: np.ndarray | None,
    p_world: np.ndarray,
    T_world_base: np.ndarray | None = None,
) -> tuple[float, np.ndarray | None]:
    """How long the arm needs from ``(q_now, qd_now)`` to be at rest with its tool point at
    ``p_world``: the slowest of joints 1-3's time-optimal profiles to the analytic IK's
    solution (wrist held, elbow up) at the joint limits. ``(inf, None)`` when that solution is
    outside the joint ranges. Returns (seconds, the joint target)."""
    q0 = np.asarray(q_now, dtype=float)
    v0 = np.zeros(spec.n) if qd_now is None else np.asarray(qd_now, dtype=float)
    T_wb = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=float)
    p_b = np.linalg.solve(T_wb, np.append(np.asarray(p_world, dtype=float), 1.0))[:3]
    ik = crs_ik_position(p_b, q4=q0[3], q5=q0[4], spec=spec, check_limits=True)
    if not ik.success:
        return math.inf, None
    t = max(SigmoidProfile.plan(q0[i], v0[i], ik.q[i], spec.qd_max[i], spec.qdd_max[i]).duration_s for i in range(3))
    return float(t), ik.q


@dataclass(frozen=True)
class RendezvousSettings:
    """Constraints of :func:`earliest_rendezvous`: candidates outside ``working_volume`` (when
    given) are skipped; the arm must arrive ``slack_s`` (s, >= 0) before the object; its base
    is at ``T_world_base`` (4, 4) in the world (None: identity)."""

    working_volume: WorkingVolume | None = None
    slack_s: float = 0.0
    T_world_base: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not self.slack_s >= 0:
            raise ValueError(f"RendezvousSettings.slack_s: expected a value >= 0 s, got {self.slack_s!r}")
        object.__setattr__(self, "T_world_base", _base_pose("RendezvousSettings", self.T_world_base))


def earliest_rendezvous(
    spec: RobotSpec,
    current: JointState,
    predict,
    times_s: Sequence[float],
    settings: RendezvousSettings = RendezvousSettings(),
) -> Rendezvous:
    """The earliest of ``times_s`` at which the arm, starting from ``current`` (its joint
    positions and velocities at time ``current.t_s``), can be at rest at the object's predicted
    position (wrist held, the analytic IK within the joint ranges, each joint's time-optimal
    profile at its velocity and acceleration limits).

    Parameters
    ----------
    current : the arm's joint state now.
    predict : callable ``t_s -> (3,)`` the object's predicted world position at absolute time t.
    times_s : candidate absolute times, s, in increasing order.
    settings : the working volume, the slack and the arm's base in the world.

    Returns
    -------
    :class:`Rendezvous`; when no candidate is early enough, the least late one (success False).

    Examples
    --------
    An object 0.5 m beside the volume's centre, crossing it at 3 m/s:

    >>> from vismanip.robot.models.crs_catalyst5 import crs_catalyst5, crs_working_volume
    >>> spec = crs_catalyst5()
    >>> wv = crs_working_volume(spec)
    >>> p0, v0 = wv.center + np.array([0.0, 0.5, 0.05]), np.array([0.0, -3.0, 0.0])
    >>> rv = earliest_rendezvous(spec, JointState(spec.q_home), lambda t: predict_position(p0, v0, t),
    ...                          0.005 * np.arange(1, 120), RendezvousSettings(wv))
    >>> rv.success, round(rv.t_s, 3)
    (True, 0.12)
    """
    q_now, qd_now, t_now_s = current.q, current.qd, current.t_s
    working_volume, slack_s, T_world_base = settings.working_volume, settings.slack_s, settings.T_world_base
    best: tuple[float, float, np.ndarray, np.ndarray, float] | None = None  # (lateness, t, p, q, arrival)
    n_ok = 0
    for t in times_s:
        p_w = np.asarray(predict(float(t)), dtype=float)
        if working_volume is not None and not working_volume.contains(p_w):
            continue
        arrival, q_t = time_to_reach(spec, q_now, qd_now, p_w, T_world_base)
        if q_t is None:
            continue
        n_ok += 1
        late = (t_now_s + arrival + slack_s) - float(t)
        if late <= 0.0:
            return Rendezvous(success=True, reason="ok", t_s=float(t), p_world=p_w, q_target=q_t, arrival_s=arrival, candidates=n_ok)
        if best is None or late < best[0]:
            best = (late, float(t), p_w, q_t, arrival)
    if best is None:
        return Rendezvous(
            success=False,
            reason="no predicted point inside the volume and in reach",
            t_s=float("nan"),
            p_world=np.full(3, np.nan),
            q_target=None,
            arrival_s=float("nan"),
            candidates=0,
        )
    late, t, p_w, q_t, arrival = best
    return Rendezvous(
        success=False, reason=f"late by {late:.3f} s at best", t_s=t, p_world=p_w, q_target=q_t, arrival_s=arrival, candidates=n_ok
    )


# ---------------------------------------------------------------------------- Ch. IV volumes
@dataclass(frozen=True)
class ReachableVolume:
    """Result of :func:`reachable_volume`.

    Attributes
    ----------
    times_s : (3,) the time the end effector has along world x, y, z, s.
    displacements_m : (3,) ``a t^2 / 2`` along x, y, z (eqs. 51-52, 54-56), m.
    volume_m3 : their product (eqs. 53, 57), m^3.
    """

    times_s: np.ndarray
    displacements_m: np.ndarray
    volume_m3: float

    @property
    def volume_mm3(self) -> float:
        return self.volume_m3 * 1e9

    @property
    def displacements_mm(self) -> np.ndarray:
        return self.displacements_m * 1e3


def reachable_volume(
    frames_needed: Sequence[int] = FRAMES_BLUR_ONE_FRAME,
    accel_limits_mps2: Sequence[float] = CRS_TABLE6_LIMITS["accel_mps2"],
    reaction_s: float = THESIS_REACTION_S,
    frame_rate_hz: float = 30.0,
    round_time_s: float | None = 0.001,
) -> ReachableVolume:
    """The chapter IV analysis: the box the end effector can sweep, from rest, before the
    object reaches its predicted position.

    Along world axis k the velocity is known after ``frames_needed[k]`` frames, so the arm can
    move along it for ``t_k = t - (frames_needed[k] - 1) / fps`` (eq. 50: ``t_1 = t - 1/30``
    for the two-frame method) and covers ``dx_k = a_k t_k^2 / 2`` (eqs. 51, 54-56) with the
    Cartesian acceleration limits of Table 6 (the text says "table (4)"; the numbers are Table
    6's); the volume is ``dx dy dz`` (eqs. 53, 57).

    Parameters
    ----------
    frames_needed : (3,) frames after which v_x, v_y, v_z (world) are known:
        :data:`FRAMES_TWO_FRAME` gives V1, :data:`FRAMES_BLUR_ONE_FRAME` V2 and
        :data:`FRAMES_ALL_FIRST_FRAME` the thesis' "if v_y were known" case.
    accel_limits_mps2 : (3,) Cartesian acceleration limits along x, y, z, m/s^2 (Table 6).
    reaction_s : the predefined interval t, s (0.1 in the thesis).
    frame_rate_hz : camera frame rate, Hz (30).
    round_time_s : the thesis rounds t - 1/30 = 0.0667 s to 0.067 s ("approximately equal to
        0.067 s") before computing; times are rounded to this step (None: exact).
    """
    n = np.asarray(frames_needed, dtype=float)
    a = np.asarray(accel_limits_mps2, dtype=float)
    if n.shape != (3,) or np.any(n < 1) or np.any(n != np.round(n)):
        raise ValueError(f"reachable_volume: frames_needed must be 3 integers >= 1, got {list(frames_needed)!r}")
    if a.shape != (3,) or np.any(a <= 0):
        raise ValueError(f"reachable_volume: accel_limits_mps2 must be 3 positive values (m/s^2), got {list(accel_limits_mps2)!r}")
    check_positive("reaction_s", reaction_s)
    check_positive("frame_rate_hz", frame_rate_hz)
    t = reaction_s - (n - 1.0) / frame_rate_hz  # eq. 50
    if round_time_s is not None:
        check_positive("round_time_s", round_time_s)
        t = np.round(t / round_time_s) * round_time_s
    t = np.maximum(t, 0.0)
    dx = 0.5 * a * t * t  # eqs. 51, 52, 54-56
    return ReachableVolume(times_s=t, displacements_m=dx, volume_m3=float(np.prod(dx)))  # eqs. 53, 57


def frames_needed_for_camera(R_world_cam: np.ndarray) -> tuple[int, int, int]:
    """Frames after which each world axis' velocity is known with the blur method: the world
    axis closest to the camera's optical (depth) axis needs the second depth frame (eq. 23),
    the others come from the first frame's blur. For the thesis' mounting this is (1, 2, 1)."""
    R = np.asarray(R_world_cam, dtype=float)
    if R.shape not in ((3, 3), (4, 4)):
        raise ValueError(f"frames_needed_for_camera: expected a (3, 3) rotation or (4, 4) pose, got {R.shape}")
    z_cam_in_world = R[:3, 2]
    k = int(np.argmax(np.abs(z_cam_in_world)))
    out = [1, 1, 1]
    out[k] = 2
    return tuple(out)
