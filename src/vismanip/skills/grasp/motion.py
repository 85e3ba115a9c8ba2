"""The motions a grasp skill strings together: joint moves, straight TCP lines, the hand's
close and open, waits, and the test protocol's lift, hold and shake.

A :class:`MotionSequence` runs :class:`Phase` objects one after the other, one control period at
a time; each phase returns the joint reference (q with its velocity feed-forward) and says when it
is done. The hand command is sticky: once a phase closes the hand with a force, every later
command carries that force until a phase opens it.

Joint moves are ruckig trajectories (:class:`vismanip.planning.otg.OnlineTrajectory`) at a
fraction of the arm's limits; straight lines stream the TCP along the segment at a constant
speed with the orientation fixed, solving the IK (:func:`vismanip.robot.ik.solve_ik`) from the
previous reference each period, so the path stays straight to the IK's tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...planning.otg import OnlineTrajectory, OTGLimits
from ...robot.ik import IKSettings, IKTarget, solve_ik
from ...robot.kinematics import fk
from ...robot.spec import RobotSpec
from ...runtime import ArmState, JointCommand
from ...spatial import inv_T, make_T

__all__ = [
    "ArmModel",
    "CloseHand",
    "MotionSequence",
    "MoveJoints",
    "MoveLine",
    "OpenHand",
    "Phase",
    "Shake",
    "Wait",
    "ik_tcp",
]

# tight tolerances: the streamed reference must be a smooth function of the line's point (a
# solution "within 0.2 mm" jitters from period to period, and its finite-difference velocity
# then trips the acceleration and jerk limits)
_IK_STREAM = IKSettings(max_iterations=50, tol_position_m=1e-6, tol_angle_rad=1e-5)


@dataclass(frozen=True)
class ArmModel:
    """What the motions need to know of the arm: its spec, base pose, TCP in the ee frame and
    the control period."""

    spec: RobotSpec
    T_world_base: np.ndarray
    T_ee_tcp: np.ndarray
    period_s: float

    def T_world_tcp(self, q: np.ndarray) -> np.ndarray:
        return self.T_world_base @ fk(self.spec, q) @ self.T_ee_tcp


_IK_POSE = IKSettings(max_iterations=300)


def ik_tcp(arm: ArmModel, T_world_tcp: np.ndarray, q_seed: np.ndarray, settings: IKSettings = _IK_POSE):
    """IK of a world TCP pose (6-D task) from ``q_seed``; the :class:`~vismanip.robot.ik.IKResult`."""
    T_base = inv_T(arm.T_world_base) @ T_world_tcp
    return solve_ik(arm.spec, IKTarget(p=T_base[:3, 3], R=T_base[:3, :3], T_ee_tool=arm.T_ee_tcp), q_seed, q_preferred=q_seed,
                    settings=settings)


def smooth_qd(qd: np.ndarray, qd_prev: np.ndarray, spec: RobotSpec, dt: float, scale: float = 0.5) -> np.ndarray:
    """A velocity servo's joint velocities (n,) made fit for the arm: scaled down together to
    ``scale`` of the velocity limits (the direction kept), then changed from ``qd_prev`` by at
    most ``scale`` of the acceleration limits over ``dt`` (the jerk stays below
    ``scale * qdd_max / dt``). Servo laws command steps (a new image every frame period); the
    arm's limit filter would clip them, and count it.

    >>> from vismanip.robot.models import get_robot
    >>> panda = get_robot("panda")
    >>> qd = smooth_qd(np.full(7, 10.0), np.zeros(7), panda, 0.004)
    >>> bool(np.all(np.abs(qd) <= 0.5 * panda.qdd_max * 0.004 + 1e-12))
    True
    """
    qd = np.asarray(qd, dtype=float)
    ratio = float(np.max(np.abs(qd) / (scale * spec.qd_max)))
    if ratio > 1.0:
        qd = qd / ratio
    step = scale * spec.qdd_max * dt
    return np.asarray(qd_prev, dtype=float) + np.clip(qd - qd_prev, -step, step)


class Phase:
    """One step of a motion: :meth:`start` once, then :meth:`step` every period until done."""

    name = "phase"
    failure: str = ""
    qd_start: np.ndarray | None = None  # the reference's velocity when the phase starts (set by the sequence)

    def start(self, arm: ArmModel, t: float, q_ref: np.ndarray, state: ArmState) -> None:
        self.t0 = t
        self.q_ref = q_ref.copy()

    def step(self, arm: ArmModel, t: float, state: ArmState) -> tuple[np.ndarray, np.ndarray, bool]:
        """(q, qd, done) for this period."""
        raise NotImplementedError

    def hand(self) -> tuple[str, float] | None:
        """A new hand command ("open", opening) or ("force", N), or None (keep the last one)."""
        return None


class MoveJoints(Phase):
    """A jerk-limited joint move to ``q_target`` at ``scale`` of the arm's limits."""

    name = "move"

    def __init__(self, q_target: np.ndarray, scale: float = 0.4, name: str = "move") -> None:
        self.q_target = np.asarray(q_target, dtype=float)
        self.scale = scale
        self.name = name

    def start(self, arm, t, q_ref, state) -> None:
        super().start(arm, t, q_ref, state)
        self.otg = OnlineTrajectory(arm.spec.n, arm.period_s, OTGLimits.from_spec(arm.spec, scale=self.scale))
        self.otg.reset(q_ref, self.qd_start)

    def step(self, arm, t, state):
        ok = self.otg.step(self.q_target, np.zeros_like(self.q_target))
        done = (not ok) or (np.max(np.abs(self.otg.q - self.q_target)) < 1e-4 and np.max(np.abs(self.otg.qd)) < 1e-3)
        if not ok:
            self.failure = "joint move failed (ruckig)"
        return self.otg.q.copy(), self.otg.qd.copy(), done


class MoveLine(Phase):
    """The TCP along a straight line to ``p_to`` (world, m) at ``speed_mps``, orientation kept.

    Fails (``failure`` set, done) when the IK cannot follow the line (out of reach, limits).
    """

    def __init__(self, p_to: np.ndarray, speed_mps: float = 0.08, name: str = "line") -> None:
        self.p_to = np.asarray(p_to, dtype=float)
        self.speed = speed_mps
        self.name = name

    def start(self, arm, t, q_ref, state) -> None:
        super().start(arm, t, q_ref, state)
        T = arm.T_world_tcp(q_ref)
        self.R = T[:3, :3].copy()
        self.p_from = T[:3, 3].copy()
        length = float(np.linalg.norm(self.p_to - self.p_from))
        # a smooth (cosine) speed profile: peak speed pi/2 times the mean
        self.T_s = max(length / self.speed, 4 * arm.period_s)

    def step(self, arm, t, state):
        s = min(1.0, (t - self.t0 + arm.period_s) / self.T_s)
        f = 0.5 - 0.5 * math.cos(math.pi * s)
        p = self.p_from + f * (self.p_to - self.p_from)
        res = ik_tcp(arm, make_T(self.R, p), self.q_ref, _IK_STREAM)
        if not res.success and res.position_error_m > 0.005:
            self.failure = f"line {self.name}: IK {res.reason} at {np.round(p, 3).tolist()}"
            return self.q_ref.copy(), np.zeros_like(self.q_ref), True
        qd = (res.q - self.q_ref) / arm.period_s
        self.q_ref = res.q
        return res.q.copy(), qd, s >= 1.0


class Wait(Phase):
    """Hold the reference for ``duration_s``."""

    def __init__(self, duration_s: float, name: str = "wait") -> None:
        self.duration_s = duration_s
        self.name = name

    def step(self, arm, t, state):
        return self.q_ref.copy(), np.zeros_like(self.q_ref), t - self.t0 >= self.duration_s


class CloseHand(Phase):
    """Grasp with ``force_n`` per finger; done when the load cells read 90 % of it and the jaw
    has stopped for 0.2 s, or after ``timeout_s`` (then ``failure`` says the jaw closed empty
    when it is nearly closed)."""

    name = "close"

    def __init__(self, force_n: float, timeout_s: float = 3.0) -> None:
        self.force_n = force_n
        self.timeout_s = timeout_s
        self._still_since: float | None = None
        self._last_width: float | None = None

    def hand(self):
        return ("force", self.force_n)

    def step(self, arm, t, state):
        h = state.hand
        q, qd = self.q_ref.copy(), np.zeros_like(self.q_ref)
        if h is None:
            self.failure = "the arm reports no hand"
            return q, qd, True
        moving = self._last_width is None or abs(h.width_m - self._last_width) > 1e-5
        self._last_width = h.width_m
        if h.force_n >= 0.9 * self.force_n and not moving:
            self._still_since = t if self._still_since is None else self._still_since
            if t - self._still_since >= 0.2:
                return q, qd, True
        else:
            self._still_since = None
        if t - self.t0 >= self.timeout_s:
            if h.width_m < 0.003:
                self.failure = "the jaw closed on nothing"
            return q, qd, True
        return q, qd, False


class OpenHand(Phase):
    """Open the jaw to ``opening`` (fraction of the stroke) and wait ``duration_s``."""

    name = "open"

    def __init__(self, opening: float = 1.0, duration_s: float = 1.0) -> None:
        self.opening = opening
        self.duration_s = duration_s

    def hand(self):
        return ("open", self.opening)

    def step(self, arm, t, state):
        return self.q_ref.copy(), np.zeros_like(self.q_ref), t - self.t0 >= self.duration_s


class Shake(Phase):
    """The protocol's shake: the last joint swung ``amplitude_rad`` each way, ``cycles`` times,
    each swing ``period_s`` long (a sine about the start posture, clipped into the joint's
    range less a margin)."""

    name = "shake"

    def __init__(self, amplitude_rad: float, cycles: int, period_s: float) -> None:
        self.A = amplitude_rad
        self.cycles = cycles
        self.period_s = period_s

    def start(self, arm, t, q_ref, state) -> None:
        super().start(arm, t, q_ref, state)
        j = arm.spec.n - 1
        lo, hi = arm.spec.q_min[j] + 0.05, arm.spec.q_max[j] - 0.05
        self.centre = float(np.clip(q_ref[j], lo + self.A, hi - self.A)) if hi - lo > 2 * self.A else float(q_ref[j])
        self.T = 2 * self.cycles * self.period_s

    def step(self, arm, t, state):
        tau = t - self.t0 + arm.period_s
        w = math.pi / self.period_s
        q, qd = self.q_ref.copy(), np.zeros_like(self.q_ref)
        j = arm.spec.n - 1
        # a raised-cosine envelope on the first and last swing keeps the start and end smooth
        env = min(1.0, tau / self.period_s, max(0.0, (self.T - tau) / self.period_s))
        q[j] = self.q_ref[j] + (self.centre - self.q_ref[j]) * min(1.0, tau / self.period_s) + self.A * env * math.sin(w * tau)
        qd[j] = self.A * env * w * math.cos(w * tau)
        return q, qd, tau >= self.T


@dataclass
class MotionSequence:
    """Runs phases in order (module doc); ``log`` holds (phase name, start time) pairs.

    ``q0`` / ``qd0``: the reference (and its velocity) the sequence starts from, when it takes
    over from a servo that was moving the arm (default: the measured joints, at rest).
    """

    arm: ArmModel
    phases: list[Phase]
    q0: np.ndarray | None = None
    qd0: np.ndarray | None = None
    log: list[tuple[str, float]] = field(default_factory=list)
    failure: str = ""
    _k: int = -1
    _q_ref: np.ndarray | None = None
    _hand: tuple[str, float] = ("open", 1.0)

    @property
    def done(self) -> bool:
        return self._k >= len(self.phases) or bool(self.failure)

    @property
    def current(self) -> str:
        return self.phases[self._k].name if 0 <= self._k < len(self.phases) else ("done" if self._k >= 0 else "not started")

    def _command(self, q: np.ndarray, qd: np.ndarray) -> JointCommand:
        mode, value = self._hand
        if mode == "force":
            return JointCommand(q=q, qd=qd, grip_force_n=value)
        return JointCommand(q=q, qd=qd, gripper=value)

    def _next(self, t: float, state: ArmState) -> None:
        self._k += 1
        if self._k < len(self.phases):
            ph = self.phases[self._k]
            ph.start(self.arm, t, self._q_ref, state)
            self.log.append((ph.name, t))
            self._hand = ph.hand() or self._hand

    def step(self, t: float, state: ArmState) -> JointCommand:
        if self._q_ref is None:
            self._q_ref = state.q.copy() if self.q0 is None else np.asarray(self.q0, dtype=float).copy()
            if self.qd0 is not None and self.phases:
                self.phases[0].qd_start = np.asarray(self.qd0, dtype=float).copy()
            self._next(t, state)
        if self.done:
            return self._command(self._q_ref, np.zeros_like(self._q_ref))
        q, qd, finished = self.phases[self._k].step(self.arm, t, state)
        self._q_ref = q
        if self.phases[self._k].failure:
            self.failure = self.phases[self._k].failure
            return self._command(q, np.zeros_like(q))
        if finished:
            self._next(t, state)
        return self._command(q, qd)
