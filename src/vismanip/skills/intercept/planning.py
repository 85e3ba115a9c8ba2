"""How the interception skills move the arm (the thesis, papers/004, Ch. III-IV): the arm as
they plan with it, the aim point, and eq. 44 read as the motion itself.

*Sigmoid acceleration.* ``accel`` chooses the blocks' acceleration
(:func:`~vismanip.planning.interception.plan_interception`): "limit" (default: the saturation
value, the time-optimal motion that the Ch. IV volume analysis assumes), "arrive"
(4 dtheta / t^2) or "thesis" (eq. 45's 2 dtheta / t^2, which arrives 41 % late from rest).
``trajectory="pass-through"`` instead reads eqs. 44-45 as the motion itself
(:class:`PassThroughProfile`: constant acceleration, at the target at the deadline while
moving); on 40 throws of kinect-intercept it intercepted 38 against the rest-to-rest blocks'
39, so the blocks stay the default. The trajectories are planned inside ``limit_fraction`` of
the arm's limits (:func:`planning_spec`), so that the controller's own margin does not clip
them (the thesis: the controller disconnects the arm when a limit is exceeded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from ...robot.ik_crs import crs_ik_position
from ...robot.kinematics import fk
from ...robot.spec import RobotSpec
from ...planning.interception import InterceptionPlan, JointTrajectory, SigmoidProfile, sample_segments

__all__ = ["planning_spec", "PassThroughProfile", "nearest_reachable", "aim_point", "pass_through_plan"]


def planning_spec(spec: RobotSpec, fraction: float, range_margin: float) -> RobotSpec:
    """The arm as the skill plans with it: ``fraction`` of the velocity and acceleration limits
    and the joint ranges shrunk by ``range_margin`` rad at both ends.

    >>> from vismanip.robot.models.crs_catalyst5 import crs_catalyst5
    >>> spec = crs_catalyst5()
    >>> plan = planning_spec(spec, 0.9, 0.02)
    >>> round(float(plan.q_min[1]), 3), round(float(plan.qd_max[0] / spec.qd_max[0]), 3)
    (0.02, 0.9)
    """
    narrow = [j.name for j in spec.joints if j.q_max - j.q_min <= 2.0 * range_margin]
    if narrow:
        raise ValueError(f"range_margin_rad = {range_margin} rad leaves no range for joint(s) {', '.join(narrow)} of {spec.name}")
    joints = tuple(
        replace(
            j, qd_max=j.qd_max * fraction, qdd_max=j.qdd_max * fraction,
            q_min=j.q_min + range_margin, q_max=j.q_max - range_margin,
        )
        for j in spec.joints
    )
    lo, hi = np.array([j.q_min for j in joints]), np.array([j.q_max for j in joints])
    q_home = None if spec.q_home is None else np.clip(spec.q_home, lo, hi)
    return replace(spec, joints=joints, q_home=q_home)


@dataclass(frozen=True)
class PassThroughProfile:
    """Eq. 44 as a motion: from ``(q0, v0)`` with the constant acceleration that puts the joint
    at ``q1`` after ``T`` s, ``theta_ddot = 2 (dtheta - theta_dot_0 T) / T^2`` (eq. 45 when
    ``v0 = 0``), saturated at ``a_max`` and ``v_max`` (the saturation blocks; the joint then
    arrives later, at full acceleration, cruising at ``v_max`` if it must); once at ``q1`` it
    brakes to rest at ``a_max``. This is the motion the Ch. IV volume analysis assumes
    (``dx = a t^2 / 2`` from rest); the end effector passes the target at the deadline instead
    of stopping there.

    Attributes
    ----------
    q0, v0, q1 : rad, rad/s, rad; T : the requested arrival time, s.
    segments : ((duration_s, accel), ...) up to the arrival and then the braking.
    t_hit : when the joint is at ``q1``, s; saturated : whether a limit changed eq. 44's motion.

    >>> p = PassThroughProfile.plan(0.1, 0.0, 0.4, 0.1, v_max=50.0, a_max=100.0)  # eq. 45: 60 rad/s^2
    >>> p.segments, p.saturated
    (((0.1, 60.0), (0.06, -100.0)), False)
    >>> [round(x, 6) for x in p.sample(0.1)]  # at q1 after T, moving
    [0.4, 6.0, 60.0]
    >>> p = PassThroughProfile.plan(0.0, 0.0, 1.0, 0.1, v_max=50.0, a_max=100.0)  # would need 200 rad/s^2
    >>> round(p.t_hit, 4), p.saturated
    (0.1414, True)
    """

    q0: float
    v0: float
    q1: float
    T: float
    segments: tuple[tuple[float, float], ...]
    t_hit: float
    saturated: bool

    @classmethod
    def plan(cls, q0: float, v0: float, q1: float, T: float, v_max: float, a_max: float) -> "PassThroughProfile":
        q0, v0, q1, T = float(q0), float(v0), float(q1), float(T)
        d = q1 - q0
        a = 2.0 * (d - v0 * T) / (T * T)  # eqs. 44-45
        if abs(a) <= a_max and abs(v0 + a * T) <= v_max:
            segs, t_hit, v_hit, sat = [(T, a)], T, v0 + a * T, False
        else:
            sat = True
            if abs(d) < 1e-12:
                segs, t_hit, v_hit = [], 0.0, v0
            else:
                sgn = math.copysign(1.0, d)
                A = sgn * a_max
                disc = v0 * v0 + 2.0 * A * d
                if disc < 0:  # cannot reach it while moving away at full deceleration: stop, then go
                    t_stop = abs(v0) / a_max
                    p = _sigmoid_plan(q0 + v0 * t_stop / 2.0, 0.0, q1, v_max, a_max)
                    return cls(q0, v0, q1, T, ((t_stop, A),) + p.segments, t_stop + p.duration_s, True)
                t_hit = (-v0 + sgn * math.sqrt(disc)) / A
                v_hit = v0 + A * t_hit
                if abs(v_hit) <= v_max:
                    segs = [(t_hit, A)]
                else:  # reach v_max, then cruise
                    t1 = max((sgn * v_max - v0) / A, 0.0)
                    d1 = v0 * t1 + 0.5 * A * t1 * t1
                    t2 = (d - d1) / (sgn * v_max)
                    segs, t_hit, v_hit = [(t1, A), (t2, 0.0)], t1 + t2, sgn * v_max
        if abs(v_hit) > 0:
            segs.append((abs(v_hit) / a_max, -math.copysign(a_max, v_hit)))
        segs = [(dt, acc) for dt, acc in segs if dt > 0]
        return cls(q0, v0, q1, T, tuple(segs), float(t_hit), sat)

    @property
    def duration_s(self) -> float:
        """Arrival time at ``q1`` (what :class:`JointTrajectory` reports as arrival), s."""
        return self.t_hit

    def sample(self, t_s: float) -> tuple[float, float, float]:
        inside, q, v, acc = sample_segments(self.q0, self.v0, self.segments, t_s)
        return (q, v, acc) if inside else (q, 0.0, 0.0)


def _sigmoid_plan(q0: float, v0: float, q1: float, v_max: float, a_max: float) -> SigmoidProfile:
    return SigmoidProfile.plan(q0, v0, q1, v_max, a_max)


def nearest_reachable(spec: RobotSpec, p_base: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
    """Joint positions (n,) within the ranges whose tool point is nearest ``p_base`` (3,) (base
    frame, m), moving q1-q3 only (q4, q5 held at ``q_seed``'s): bounded least squares.

    >>> from vismanip.robot.models.crs_catalyst5 import crs_catalyst5
    >>> spec = crs_catalyst5()
    >>> q = nearest_reachable(spec, np.array([0.0, 0.0, 2.0]), spec.q_home)  # straight up, out of reach
    >>> round(float(fk(spec, q)[2, 3]), 3), bool(np.all((spec.q_min <= q) & (q <= spec.q_max)))
    (0.921, True)
    """
    q_seed = np.asarray(q_seed, dtype=float)
    lo, hi = spec.q_min[:3], spec.q_max[:3]
    x0 = np.clip(q_seed[:3], lo + 1e-9, hi - 1e-9)

    def resid(x):
        q = q_seed.copy()
        q[:3] = x
        return fk(spec, q)[:3, 3] - p_base

    sol = least_squares(resid, x0, bounds=(lo, hi), xtol=1e-10, ftol=1e-10, max_nfev=200)
    q = q_seed.copy()
    q[:3] = sol.x
    return q


def aim_point(
    spec: RobotSpec, p_target_w: np.ndarray, q_now: np.ndarray, T_world_base: np.ndarray, T_base_world: np.ndarray, nearest: bool,
) -> tuple[np.ndarray, str]:
    """Where the tool is sent for the target ``p_target_w`` (3,) (world, m), and the IK's note.

    *Targets outside the joint ranges.* The analytic IK (elbow up, q4 and q5 held at ``q_now``'s,
    eqs. 31-44) gives the joint targets; the thesis' saturation block then clips targets outside
    the joint ranges. With ``nearest`` we aim instead at the reachable tool position nearest the
    target (:func:`nearest_reachable`), which the clipped target is not.
    """
    p_b = (T_base_world @ np.append(p_target_w, 1.0))[:3]
    ik = crs_ik_position(p_b, q4=q_now[3], q5=q_now[4], spec=spec)
    aim_w = p_target_w
    if not ik.success and nearest:
        q_r = nearest_reachable(spec, p_b, ik.q if np.all(np.isfinite(ik.q)) else q_now)
        aim_w = (T_world_base @ fk(spec, q_r))[:3, 3]
    return aim_w, ik.reason


def pass_through_plan(
    plan: InterceptionPlan, spec: RobotSpec, q_now: np.ndarray, qd_now: np.ndarray, T: float, t_now: float, aim_w: np.ndarray,
    T_world_base: np.ndarray,
) -> InterceptionPlan:
    """``trajectory = "pass-through"``: ``plan`` (with its joint targets) moved along
    :class:`PassThroughProfile` s from ``(q_now, qd_now)`` at ``t_now`` to arrive after ``T`` s,
    the wrist held; its miss at the deadline is the tool's distance from ``aim_w`` (world, m)."""
    q_t = plan.q_target.copy()
    q_t[3:] = q_now[3:]  # the wrist is held (after eq. 44)
    profiles = tuple(
        PassThroughProfile.plan(q_now[i], qd_now[i], q_t[i], T, spec.qd_max[i], spec.qdd_max[i]) for i in range(spec.n)
    )
    traj = JointTrajectory(profiles, t_now)
    q_at = traj.sample(t_now + T)[0]
    miss = float(np.linalg.norm((T_world_base @ fk(spec, q_at))[:3, 3] - np.asarray(aim_w)))
    late = [spec.joints[i].name for i, p in enumerate(profiles) if p.t_hit > T + 1e-9]
    return replace(
        plan, trajectory=traj, miss_at_deadline_m=miss, success=not late,
        reason="ok" if not late else "saturated, late: " + ", ".join(late),
        saturated={**plan.saturated, "acceleration": np.array([p.saturated for p in profiles])},
    )
