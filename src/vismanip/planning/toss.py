"""Throw planning for tossing a ball into a cup (report 003, Sec. III.6), drag-free and drag-aware.

**Coordinates.** Planning happens in the arm's vertical plane after the base yaw (report
Sec. III.2 / III.6.1): planar ``x`` forward (horizontal, from the yaw axis towards the cup),
``y`` up, origin at the shoulder (the first pitch axis). The map to the 3-D base frame (z up)
is :meth:`vismanip.robot.planar.PlanarArm.to_base`: ``p_base = p_shoulder + x (cos psi,
sin psi, 0) + y (0, 0, 1)``, with the yaw ``psi`` facing the cup. The world frame enters
through ``T_world_base`` (the base's z axis must be vertical). The ball is the point at the ee
origin (the grasp centre), so its release state is the ee's.

The steps, one module each: the release state (Sec. III.6.1, :mod:`.toss_release`), the
throw in joint space (Sec. III.6.2, :mod:`.toss_joints`), the flight with drag
(:mod:`.toss_flight`). This module composes them: :func:`plan_toss` (drag-free),
:func:`plan_toss_drag` (the drag-free release point and direction, the speed shot through the
drag model) and :func:`compare_planners`. The gripper is commanded open ``gripper_delay_s``
before the release instant (the time from the command to the fingers letting go).

The names of the step modules stay importable from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal, Sequence

import numpy as np
import scipy.optimize

from ..estimation.ballistics import BallisticModel
from ..robot.dynamics import STANDARD_GRAVITY, JointAttributes, inverse_dynamics
from ..robot.planar import PlanarArm, planar_fk
from ..robot.spec import RobotSpec
from .toss_flight import CupEntry, flight_to_cup, shoot_speed
from .toss_joints import (
    JointRelease,
    TrapezoidalThrow,
    joint_release,
    release_joint_rates,
    trapezoidal_throw,
    windup_rate_bounds,
    windup_samples,
)
from .toss_release import ReleaseSolution, TossConfig, flight_time, max_release_speed, optimize_release

__all__ = [
    "TossConfig",
    "ReleaseSolution",
    "JointRelease",
    "TrapezoidalThrow",
    "TossPlan",
    "CupEntry",
    "max_release_speed",
    "flight_time",
    "optimize_release",
    "release_joint_rates",
    "trapezoidal_throw",
    "windup_samples",
    "windup_rate_bounds",
    "plan_toss",
    "plan_toss_drag",
    "flight_to_cup",
    "PlannerComparison",
    "compare_planners",
]


# ---------------------------------------------------------------------------- the full plan
@dataclass(frozen=True)
class TossPlan:
    """A planned throw.

    Attributes
    ----------
    success, reason : whether the plan is executable, and why not.
    flight_model : "drag-free" or "drag" (what the release velocity was solved with).
    release : the planar release state (:class:`ReleaseSolution`).
    joints : the release in joint space (:class:`JointRelease`).
    trajectory : the joint-space throw (:class:`TrapezoidalThrow`), None on failure.
    psi : base yaw facing the cup, rad.
    target_world : (3,) centre of the cup's opening, m.
    p_release_world, v_release_world : (3,) the ball's release state, m and m/s.
    t_release_s, t_gripper_open_s : release instant and gripper open command, s from the
        start of the trajectory.
    max_torque_ratio : largest |tau_i| / torque_max_i of the profile's inverse dynamics.
    """

    success: bool
    reason: str
    flight_model: Literal["drag-free", "drag"]
    release: ReleaseSolution
    joints: JointRelease | None
    trajectory: TrapezoidalThrow | None
    psi: float
    target_world: np.ndarray
    p_release_world: np.ndarray
    v_release_world: np.ndarray
    t_release_s: float = math.nan
    t_gripper_open_s: float = math.nan
    max_torque_ratio: float = math.nan
    alternatives: tuple = field(default=(), repr=False)


def _frames(T_world_base: np.ndarray | None) -> np.ndarray:
    T = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_world_base must be (4, 4), got {T.shape}")
    if not np.allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-6):
        raise ValueError(f"the planner needs the base z axis vertical (world z); got z_base = {T[:3, 2].tolist()}")
    return T


def _torque_ratio(spec: RobotSpec, traj: TrapezoidalThrow, gravity, drive, dt: float = 0.004) -> float:
    ts = np.arange(traj.t_start_s, traj.duration_s + dt, dt)
    Q, QD, QDD = traj.sample(ts)
    worst = 0.0
    for q, qd, qdd in zip(Q, QD, QDD):
        tau = inverse_dynamics(spec, q, qd, qdd, gravity, drive)
        worst = max(worst, float(np.max(np.abs(tau) / spec.torque_max)))
    return worst


@dataclass(frozen=True)
class _TossSetup:
    """What every step of one cup's plan shares: the arm (``spec`` and its planar view),
    ``T`` = T_world_base (4, 4), the cup opening ``cup_world`` (3,) m, the base yaw ``psi``
    (rad) facing it, its planar position ``target`` (2,) m, and the torque check's
    ``gravity`` (base frame, m/s^2) and ``drive``."""

    spec: RobotSpec
    arm: PlanarArm
    T: np.ndarray
    cup_world: np.ndarray
    psi: float
    target: np.ndarray
    gravity: Sequence[float]
    drive: JointAttributes | None


def _setup(spec: RobotSpec, cup_center_world, T_world_base, arm: PlanarArm | None, gravity, drive) -> _TossSetup:
    T = _frames(T_world_base)
    arm = PlanarArm.from_spec(spec) if arm is None else arm
    c = np.asarray(cup_center_world, dtype=float)
    if c.shape != (3,):
        raise ValueError(f"cup_center_world must have shape (3,), got {c.shape}")
    c_base = T[:3, :3].T @ (c - T[:3, 3])
    psi, target = arm.from_base(c_base)
    return _TossSetup(spec=spec, arm=arm, T=T, cup_world=c, psi=psi, target=target, gravity=gravity, drive=drive)


def _finish(setup: _TossSetup, rel: ReleaseSolution, config: TossConfig, flight_model: str) -> TossPlan:
    """Joint-space plan of a release; the holds shrink (halving, then 0) when the wind-up
    with the configured holds does not fit the joint limits."""
    plan = _finish_once(setup, rel, config, flight_model)
    hb, ha = config.hold_before_s, config.hold_after_s
    while not plan.success and plan.joints is not None and (hb > 0 or ha > 0):
        hb, ha = (hb / 2, ha / 2) if max(hb, ha) > 0.004 else (0.0, 0.0)
        cfg = replace(config, hold_before_s=hb, hold_after_s=ha)
        plan = _finish_once(setup, rel, cfg, flight_model)
    return plan


def _finish_once(setup: _TossSetup, rel: ReleaseSolution, config: TossConfig, flight_model: str) -> TossPlan:
    """The release in joint space and its trapezoid, checked against the joint range, the base
    plane and the torque limits (report Sec. III.6.2); the first failure is the reason."""
    spec, arm, T, psi = setup.spec, setup.arm, setup.T, setup.psi
    R = T[:3, :3]
    p_w = T[:3, :3] @ arm.to_base(rel.p, psi) + T[:3, 3]
    v_w = R @ arm.vel_to_base(rel.v, psi)
    fail = dict(
        flight_model=flight_model, release=rel, psi=psi, target_world=setup.cup_world, p_release_world=p_w, v_release_world=v_w
    )
    if not rel.success:
        return TossPlan(success=False, reason=rel.reason, joints=None, trajectory=None, **fail)
    yaw = arm.yaw_joint
    if yaw is not None and not spec.q_min[yaw] <= psi <= spec.q_max[yaw]:
        why = f"cup direction needs base yaw {psi:.3f} rad, outside the joint range"
        return TossPlan(success=False, reason=why, joints=None, trajectory=None, **fail)
    jr = joint_release(arm, spec, rel, psi, config)
    if not jr.success:
        return TossPlan(success=False, reason=jr.reason, joints=jr, trajectory=None, **fail)
    traj = trapezoidal_throw(spec, jr.q, jr.qd, config)
    tol = 1e-9
    for name, qq in (("start", traj.q_start), ("end", traj.q_end)):
        bad = (qq < spec.q_min - tol) | (qq > spec.q_max + tol)
        if np.any(bad):
            j = int(np.argmax(bad))
            return TossPlan(
                success=False,
                reason=f"joint limit: the throw's {name} puts {spec.joint_names[j]} at {qq[j]:.3f} rad, outside "
                f"[{spec.q_min[j]:.3f}, {spec.q_max[j]:.3f}]",
                joints=jr,
                trajectory=traj,
                **fail,
            )
    # the hand must stay above the base plane (the table) along the whole throw
    ts = np.linspace(traj.t_start_s, traj.duration_s, 121)
    Qs = traj.sample(ts)[0]
    heights = np.array([planar_fk(arm, arm.q_to_theta(qq)[0])[1] for qq in Qs]) + arm.p_shoulder_base[2]
    if np.min(heights) < config.path_clearance_m:
        return TossPlan(
            success=False,
            reason=f"the hand comes within {np.min(heights) * 1000:.0f} mm of the base plane during the throw "
            f"(path_clearance_m = {config.path_clearance_m})",
            joints=jr,
            trajectory=traj,
            **fail,
        )
    ratio = _torque_ratio(spec, traj, setup.gravity, setup.drive)
    t_open = traj.t_release_s - config.gripper_delay_s
    timing = dict(t_release_s=traj.t_release_s, t_gripper_open_s=t_open, max_torque_ratio=ratio)
    if ratio > config.torque_margin:
        why = f"torque over limits: the profile needs {ratio:.2f} x torque_max (margin {config.torque_margin})"
        return TossPlan(success=False, reason=why, joints=jr, trajectory=traj, **timing, **fail)
    return TossPlan(success=True, reason="", joints=jr, trajectory=traj, **timing, **fail)


def plan_toss(
    spec: RobotSpec,
    cup_center_world: np.ndarray,
    config: TossConfig = TossConfig(),
    T_world_base: np.ndarray | None = None,
    arm: PlanarArm | None = None,
    gravity: Sequence[float] = STANDARD_GRAVITY,
    drive: JointAttributes | None = None,
) -> TossPlan:
    """Drag-free throw plan (report III.6) to the cup opening centred at ``cup_center_world`` (3,) m.

    Solves eq. 23 from several starts, then takes the cheapest solution that is executable
    (IK within limits, joint rates within limits, trapezoid within the position limits and
    within ``torque_margin`` of the torque limits). ``gravity`` and ``drive`` are only used
    for the torque check (base frame, m/s^2).
    """
    setup = _setup(spec, cup_center_world, T_world_base, arm, gravity, drive)
    arm = setup.arm
    v_max = config.v_max_m_s or max_release_speed(arm, spec.qd_max[list(arm.pitch_joints)])
    y_min = -arm.p_shoulder_base[2] + config.clearance_m
    sols = optimize_release(arm, setup.target, config, v_max=v_max, y_min=y_min)
    plans = [_finish(setup, s, config, "drag-free") for s in sols]
    ok = [p for p in plans if p.success]
    best = ok[0] if ok else plans[0]
    if not ok and len(plans) > 1:
        reasons = "; ".join(sorted({p.reason for p in plans}))
        best = replace(best, reason=f"no executable release: {reasons}")
    return replace(best, alternatives=tuple(p for p in plans if p is not best))



def _drag_release_at(
    phi: float, setup: _TossSetup, rel0: ReleaseSolution, fast: BallisticModel, v_max: float, config: TossConfig
) -> tuple[ReleaseSolution, float]:
    """The release at angle ``phi`` (rad) on the drag-free release's circle, moving forward
    perpendicular to the arm, its speed shot through the drag model ``fast``
    (:func:`~vismanip.planning.toss_flight.shoot_speed`); with its cost of eq. 20, inf when
    it breaks the speed bound or the descent-angle rule."""
    T, arm, c, psi = setup.T, setup.arm, setup.cup_world, setup.psi
    r = float(np.linalg.norm(rel0.p))
    p = r * np.array([math.cos(phi), math.sin(phi)])
    dpl = np.array([-math.sin(phi), math.cos(phi)])  # perpendicular to p, forward
    if dpl[0] < 0:
        dpl = -dpl
    p_w = T[:3, :3] @ arm.to_base(p, psi) + T[:3, 3]
    d_w = T[:3, :3] @ arm.vel_to_base(dpl, psi)
    s0 = max(float(np.linalg.norm(rel0.v)), 0.3)
    s, why = shoot_speed(fast, p_w, d_w, c, s0, 1.5 * v_max)
    if not math.isfinite(s):
        failed = ReleaseSolution(
            p=p,
            v=np.full(2, np.nan),
            t_flight_s=math.nan,
            cost=math.inf,
            phi=phi,
            omega_t=math.nan,
            descent_angle_rad=math.nan,
            success=False,
            reason=why,
        )
        return failed, math.inf
    v = s * dpl
    e = flight_to_cup(fast, p_w, s * d_w, c)
    cost = config.g * p[1] + 0.5 * s * s  # eq. 20
    ok, why = True, ""
    if s > v_max + 1e-9:
        ok, why = False, f"release velocity over limits: {s:.2f} m/s > V_max {v_max:.2f} m/s"
    elif e.descent_angle_rad < config.min_descent_angle_rad - 1e-6:
        ok, why = False, f"descent {math.degrees(e.descent_angle_rad):.1f} deg below the minimum {math.degrees(config.min_descent_angle_rad):.1f} deg"
    sol = ReleaseSolution(
        p=p,
        v=v,
        t_flight_s=e.t_crossing_s,
        cost=cost,
        phi=phi,
        omega_t=s / r,
        descent_angle_rad=e.descent_angle_rad,
        success=ok,
        reason=why,
    )
    return sol, cost if ok else math.inf


def plan_toss_drag(
    spec: RobotSpec,
    cup_center_world: np.ndarray,
    model: BallisticModel,
    config: TossConfig = TossConfig(),
    T_world_base: np.ndarray | None = None,
    arm: PlanarArm | None = None,
    gravity: Sequence[float] = STANDARD_GRAVITY,
    drive: JointAttributes | None = None,
    reoptimize_angle: bool = False,
) -> TossPlan:
    """Drag-aware throw plan: the drag-free plan's release point and direction, with the
    release speed found by shooting through ``model`` (:func:`~vismanip.planning.toss_flight.shoot_speed`).

    With ``reoptimize_angle`` the release angle phi (at the same radius) is searched again
    to minimise the cost of eq. 20 with the drag speeds, within the speed bound and the
    descent-angle rule. ``model.gravity`` must match ``config.g`` along world -z.
    """
    if not np.allclose(model.gravity, (0.0, 0.0, -config.g)):
        raise ValueError(f"plan_toss_drag: model.gravity {tuple(model.gravity)} must be (0, 0, -{config.g}) (world, z up)")
    free = plan_toss(spec, cup_center_world, config, T_world_base, arm, gravity, drive)
    setup = _setup(spec, cup_center_world, T_world_base, arm, gravity, drive)
    arm = setup.arm
    rel0 = free.release
    if not np.all(np.isfinite(rel0.p)):
        return replace(free, flight_model="drag", reason=f"no drag-free release to start from: {free.reason}")
    v_max = config.v_max_m_s or max_release_speed(arm, spec.qd_max[list(arm.pitch_joints)])
    fast = BallisticModel(drag_k=model.drag_k, gravity=model.gravity, max_step_s=max(model.max_step_s, 5e-3))

    def solve_at(phi: float) -> tuple[ReleaseSolution, float]:
        return _drag_release_at(phi, setup, rel0, fast, v_max, config)

    sol, _ = solve_at(rel0.phi)
    if reoptimize_angle:
        res = scipy.optimize.minimize_scalar(lambda ph: solve_at(ph)[1], bounds=(rel0.phi - 0.35, rel0.phi + 0.35), method="bounded", options={"xatol": 1e-3})
        cand, cost = solve_at(float(res.x))
        if cand.success and (not sol.success or cand.cost < sol.cost):
            sol = cand
    plan = _finish(setup, sol, config, "drag")
    return replace(plan, alternatives=(free,))


# ---------------------------------------------------------------------------- comparison
@dataclass(frozen=True)
class PlannerComparison:
    """One cup planned both ways and flown through the drag model.

    ``cup_world`` (3,) m; ``free`` / ``drag`` the two plans; ``free_entry`` / ``drag_entry``
    their flights through the drag model (:class:`CupEntry`, None when the plan failed).
    """

    cup_world: np.ndarray
    free: TossPlan
    drag: TossPlan
    free_entry: CupEntry | None
    drag_entry: CupEntry | None


def compare_planners(
    spec: RobotSpec,
    cups_world: np.ndarray,
    model: BallisticModel,
    config: TossConfig = TossConfig(),
    T_world_base: np.ndarray | None = None,
    cup_radius_m: float = 0.045,
    ball_radius_m: float = 0.02,
    reoptimize_angle: bool = False,
) -> list[PlannerComparison]:
    """Plan every cup (N, 3) drag-free and drag-aware and fly both releases with ``model``."""
    cups = np.atleast_2d(np.asarray(cups_world, dtype=float))
    if cups.shape[1] != 3:
        raise ValueError(f"compare_planners: cups_world must have shape (N, 3), got {cups.shape}")
    out = []
    for c in cups:
        drag = plan_toss_drag(spec, c, model, config, T_world_base, reoptimize_angle=reoptimize_angle)
        free = drag.alternatives[0] if drag.alternatives else plan_toss(spec, c, config, T_world_base)

        def fly(plan: TossPlan) -> CupEntry | None:
            if not plan.success:
                return None
            return flight_to_cup(model, plan.p_release_world, plan.v_release_world, c, cup_radius_m, ball_radius_m)

        out.append(PlannerComparison(cup_world=c, free=free, drag=drag, free_entry=fly(free), drag_entry=fly(drag)))
    return out
