"""Catch-point selection on a predicted ball path.

Given the ball's predicted path (times, positions, velocities in the arm's base frame), the
planner looks for the point where the cup can meet the ball in time:

1. candidate times along the path where the ball is inside a reach sphere of the arm;
2. for each, the arm configuration that puts the cup's opening centre on the ball's centre
   with the cup axis against the incoming velocity (``z_tool = -v / |v|``; 5-D IK, the roll
   about the axis is free). The axis may stay up to ``max_axis_tilt_rad`` short of that
   direction, turned toward the cup's current axis: a ball entering 20 degrees off the axis still
   drops into a cup whose opening clears it by 2 cm, and the shorter reorientation saves
   the arm time (the Panda's wrist is the slow part of most catches);
3. the cup's velocity at the catch: moving along the ball's path at ``follow_ratio`` of the
   ball speed (scaled down until the joint velocities are within the limits), which lowers the
   impact speed and starts the absorbing motion;
4. feasibility: ruckig's minimum time from the current joint state to (q, qd) must leave
   ``min_slack_s`` before the ball gets there;
5. among feasible candidates, the one with the most slack (capped at ``slack_cap_s``), ties
   broken toward better manipulability.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..robot.ik import IKSettings, IKTarget, solve_ik
from ..robot.kinematics import fk, jacobian, manipulability
from ..spatial import angle_between, rot_axis_angle
from ..robot.spec import RobotSpec
from .otg import OTGLimits, time_to_state

__all__ = [
    "CatchPlannerConfig",
    "CatchPlan",
    "CatchArm",
    "JointReference",
    "PredictedPath",
    "ReplanSearch",
    "plan_catch",
    "replan_catch",
]


@dataclass(frozen=True)
class CatchPlannerConfig:
    """Parameters of :func:`plan_catch`.

    reach_center_m : (3,) centre of the reach sphere in the base frame (the shoulder), m.
    reach_radius_m : candidates farther than this from the centre are skipped, m.
    min_height_m : candidates lower than this (base frame z) are skipped, m.
    follow_ratio : cup speed along the ball's path at the catch, fraction of the ball speed.
    min_slack_s : time margin required between arrival of the arm and of the ball, s.
    slack_cap_s : slack beyond this does not make a candidate better, s.
    time_step_s : spacing of candidate times, s.
    earliest_s : candidates sooner than this from now are skipped, s.
    limit_margin : the IK targets stay this far inside the joint ranges (the trajectory to them
        half as far), rad.
    max_axis_tilt_rad : largest angle between the cup axis and the reversed ball velocity, rad.
    """

    reach_center_m: tuple[float, float, float] = (0.0, 0.0, 0.333)
    reach_radius_m: float = 0.80
    min_height_m: float = 0.15
    follow_ratio: float = 0.3
    min_slack_s: float = 0.03
    slack_cap_s: float = 0.15
    time_step_s: float = 0.02
    earliest_s: float = 0.05
    limit_margin: float = 0.05
    max_axis_tilt_rad: float = 0.15


@dataclass
class CatchPlan:
    """Chosen catch: time (s, absolute), cup position (3,) and axis (3,) in the base frame,
    joint target ``q`` and velocity ``qd``, ball velocity there, and the slack (s)."""

    success: bool
    reason: str
    t_catch_s: float = float("nan")
    p_catch: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    z_catch: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    v_ball: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    slack_s: float = float("nan")
    candidates: int = 0


@dataclass(frozen=True)
class CatchArm:
    """The arm that catches: its description and the cup's opening frame ``T_ee_tool`` (4, 4)
    in the end-effector frame."""

    spec: RobotSpec
    T_ee_tool: np.ndarray


@dataclass(frozen=True)
class JointReference:
    """Where the arm's joint reference is now (ruckig's ``current_*``): time ``t_s`` (s,
    absolute) and ``q``, ``qd``, ``qdd`` (n,) in rad, rad/s, rad/s^2."""

    t_s: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class PredictedPath:
    """The ball's predicted path, the target of a re-plan.

    path : ``path(times_s) -> (P, V)``, the predicted ball centre and velocity (N, 3) in the
        base frame at absolute times (N,), m and m/s.
    horizon_s : how far ahead of now the full search looks, s.
    """

    path: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    horizon_s: float


@dataclass(frozen=True)
class ReplanSearch:
    """How :func:`replan_catch` searches.

    local_window_s : with a previous plan, candidates within this of its catch time, s.
    late_s : no full search once the previous catch is less than this away, s.
    sample_s : spacing of the path samples of the full search, s.
    """

    local_window_s: float = 0.03
    late_s: float = 0.25
    sample_s: float = 0.005


@dataclass(frozen=True)
class _Candidate:
    """One candidate catch evaluated: the plan and its score, or why it failed; and the IK
    seed for the next candidate."""

    plan: CatchPlan | None
    score: float
    reason: str
    seed: np.ndarray


def plan_catch(
    arm: CatchArm,
    now: JointReference,
    times_s: np.ndarray,
    p_ball: np.ndarray,
    v_ball: np.ndarray,
    config: CatchPlannerConfig | None = None,
    limits: OTGLimits | None = None,
    q_seed: np.ndarray | None = None,
    t_window: tuple[float, float] | None = None,
) -> CatchPlan:
    """Choose where and when to catch (see module doc).

    Parameters
    ----------
    arm : the arm and its cup; now : the current joint reference.
    times_s : (N,) absolute times of the predicted path, s.
    p_ball, v_ball : (N, 3) predicted ball centre and velocity in the base frame.
    config : the planner's parameters; limits : the arm's motion limits (default its spec's).
    q_seed : (n,) IK seed for the first candidate (default ``now.q``).
    t_window : (t_lo, t_hi) absolute times; only candidates inside are tried (a local
        re-plan around a previous catch time, which costs a few IK solves instead of dozens).
    """
    cfg = config or CatchPlannerConfig()
    spec, q = arm.spec, now.q
    limits = limits or OTGLimits.from_spec(spec)
    center = np.asarray(cfg.reach_center_m)
    best: tuple[float, CatchPlan] | None = None
    seed = np.asarray(q if q_seed is None else q_seed, dtype=float)
    z_now = fk(spec, np.asarray(q, dtype=float), arm.T_ee_tool)[:3, 2]
    n_cand = 0
    last_reason = "ball never enters the reach sphere"
    t_next = now.t_s + cfg.earliest_s
    for t, p, v in zip(times_s, p_ball, v_ball):
        if t < t_next:
            continue
        if t_window is not None and not (t_window[0] - 1e-9 <= t <= t_window[1] + 1e-9):
            continue
        if np.linalg.norm(p - center) > cfg.reach_radius_m or p[2] < cfg.min_height_m:
            continue
        t_next = t + cfg.time_step_s
        n_cand += 1
        speed = float(np.linalg.norm(v))
        if speed < 1e-6:
            continue
        z = _tilted_axis(-v / speed, z_now, cfg.max_axis_tilt_rad)
        cand = _evaluate_candidate(arm, now, t, p, v, z, seed, cfg, limits, n_cand)
        seed = cand.seed
        if cand.plan is None:
            last_reason = cand.reason
        elif best is None or cand.score > best[0]:
            best = (cand.score, cand.plan)
    if best is None:
        return CatchPlan(False, f"unreachable: {last_reason}", candidates=n_cand)
    best[1].candidates = n_cand
    return best[1]


def _evaluate_candidate(
    arm: CatchArm, now: JointReference, t, p: np.ndarray, v: np.ndarray, z: np.ndarray, seed: np.ndarray,
    cfg: CatchPlannerConfig, limits: OTGLimits, n_cand: int,
) -> _Candidate:
    """Steps 2-5 of the module doc for one candidate time ``t``: IK with the cup axis ``z``,
    the follow velocity, ruckig's minimum time and the slack, and the score."""
    spec, T_ee_tool = arm.spec, arm.T_ee_tool
    ik = solve_ik(
        spec, IKTarget(p, z=z, T_ee_tool=T_ee_tool), seed, q_preferred=seed,
        settings=IKSettings(limit_margin=cfg.limit_margin, max_iterations=60),
    )
    if not ik.success:
        return _Candidate(plan=None, score=-np.inf, reason=f"no IK solution ({ik.reason})", seed=seed)
    J = jacobian(spec, ik.q, T_ee_tool[:3, 3])
    J_pinv = np.linalg.pinv(J)
    qd_follow = J_pinv @ np.concatenate([v, np.zeros(3)])
    scale = cfg.follow_ratio
    ratio = np.max(np.abs(qd_follow) / (0.8 * limits.qd_max))
    if ratio * scale > 1.0:
        scale = 1.0 / ratio
    qd_c = scale * qd_follow
    lo = spec.q_min + cfg.limit_margin
    hi = spec.q_max - cfg.limit_margin
    res = time_to_state(now.q, now.qd, now.qdd, ik.q, qd_c, limits, lo - cfg.limit_margin / 2, hi + cfg.limit_margin / 2)
    if not res.success:
        return _Candidate(plan=None, score=-np.inf, reason=res.reason, seed=ik.q)
    slack = (t - now.t_s) - res.duration_s
    if slack < cfg.min_slack_s:
        return _Candidate(plan=None, score=-np.inf, reason="too late: the arm cannot get there in time", seed=ik.q)
    w = manipulability(J[:3])
    score = min(slack, cfg.slack_cap_s) + 0.05 * w
    plan = CatchPlan(
        success=True, reason="ok", t_catch_s=float(t), p_catch=p.copy(), z_catch=z, v_ball=v.copy(), q=ik.q.copy(), qd=qd_c,
        slack_s=float(slack), candidates=n_cand,
    )
    return _Candidate(plan=plan, score=score, reason="", seed=ik.q)


def replan_catch(
    arm: CatchArm,
    now: JointReference,
    ball: PredictedPath,
    config: CatchPlannerConfig | None = None,
    previous: CatchPlan | None = None,
    search: ReplanSearch = ReplanSearch(),
) -> CatchPlan:
    """Re-plan a catch as the predicted path changes, cheaply where a plan exists.

    With a ``previous`` plan: first the same catch time, then candidates within
    ``search.local_window_s`` of it, both only required to stay feasible (the arm is already on
    its way, so the slack shrinks as it goes); the full search of :func:`plan_catch` over
    ``ball.horizon_s`` runs only when these fail and the catch is more than ``search.late_s``
    away.

    Parameters
    ----------
    arm : the arm and its cup; now : the current joint reference (current state).
    ball : the predicted path (target); config : the planner's parameters (limits).
    previous : the plan being executed, if any; search : how the re-plan searches.

    """
    cfg = config or CatchPlannerConfig()
    path = ball.path
    plan = None
    if previous is not None:
        tc = previous.t_catch_s
        local = replace(cfg, min_slack_s=0.0)
        for w in (0.0, search.local_window_s):
            tl = tc + np.arange(-w, w + 1e-9, cfg.time_step_s) if w > 0 else np.array([tc])
            P, V = path(tl)
            plan = plan_catch(arm, now, tl, P, V, local, q_seed=previous.q)
            if plan.success:
                return plan
        if tc - now.t_s < search.late_s:  # a full search is not worth it this late: keep the old plan
            return plan
    ts = now.t_s + np.arange(0.0, ball.horizon_s, search.sample_s)
    P, V = path(ts)
    return plan_catch(arm, now, ts, P, V, cfg, q_seed=None if previous is None else previous.q)


def _tilted_axis(z_ideal: np.ndarray, z_now: np.ndarray, max_tilt: float) -> np.ndarray:
    """``z_ideal`` turned toward ``z_now`` by as much as ``max_tilt`` allows (rad)."""
    ang = angle_between(z_ideal, z_now)
    if ang < 1e-9 or max_tilt <= 0:
        return z_ideal
    axis = np.cross(z_ideal, z_now)
    if np.linalg.norm(axis) < 1e-9:
        return z_ideal
    return rot_axis_angle(axis, min(ang, max_tilt)) @ z_ideal
