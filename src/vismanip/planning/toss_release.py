"""The release state of a throw into a cup (report 003, Sec. III.6.1), drag-free.

Planning happens in the arm's vertical plane after the base yaw (report Sec. III.2 / III.6.1):
planar ``x`` forward (horizontal, from the yaw axis towards the cup), ``y`` up, origin at the
shoulder (the first pitch axis); see :class:`vismanip.robot.planar.PlanarArm`. The release
minimises the energy per unit mass (eq. 20) under the reach and speed bounds of eq. 21 and the
drag-free flight of eq. 22 (:func:`optimize_release`, equations beside the code).
:class:`TossConfig` holds the parameters of the whole throw planner
(:mod:`vismanip.planning.toss`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import scipy.optimize

from ..config import check_nonnegative, check_positive, check_range
from ..errors import ConfigError
from ..robot.planar import PlanarArm

__all__ = ["TossConfig", "ReleaseSolution", "max_release_speed", "flight_time", "optimize_release"]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class TossConfig:
    """Parameters of the throw planner.

    Attributes
    ----------
    g : gravity magnitude, m/s^2.
    l_min_ratio, l_max_ratio : the reach band of eq. 21 as fractions of the arm's reach
        l1 + l2 + l3. The report asks for a release "closer to the maximum reach" and bounds
        the speed by ``sum_i qd_max_i R_i``, which only the stretched arm attains: on a bent
        arm close to straight the joint rates for a velocity normal to p blow up (a
        near-singular pose), so the default is the stretched arm, L_min = L_max = reach.
    v_max_m_s : release speed bound V_max of eq. 21, m/s; None for the report's
        ``sum_i qd_max_i R_i``.
    clearance_m : lowest release height above the base plane, m (keeps the hand off the
        table the arm stands on).
    path_clearance_m : lowest height of the ee above the base plane along the whole throw, m.
    min_descent_angle_rad : smallest angle below horizontal of the ball's velocity at the cup
        opening, rad (0: the report's problem).
    accel_scale : fraction of the spec's acceleration limits the profile may use.
    hold_before_s, hold_after_s : time at the release rate before / after the release, s
        (the flat top of the trapezoid, Fig. 21). The report's algorithm has none (pure
        accelerate / decelerate); then the velocity peaks at the release and a 1 ms timing
        error moves the ball 11-21 mm at the cup, against 3-4 mm with 30 ms holds. Plans
        halve the holds down to 0 when the longer wind-up does not fit the joint limits.
    gripper_delay_s : time from the open command to the fingers releasing the ball, s.
    torque_margin : fraction of the torque limits the profile's inverse dynamics may use.
    starts : release-angle guesses phi (rad) for SLSQP's starts.
    """

    g: float = 9.81
    l_min_ratio: float = 1.0
    l_max_ratio: float = 1.0
    v_max_m_s: float | None = None
    clearance_m: float = 0.05
    path_clearance_m: float = 0.03
    min_descent_angle_rad: float = 0.0
    accel_scale: float = 1.0
    hold_before_s: float = 0.03
    hold_after_s: float = 0.03
    gripper_delay_s: float = 0.02
    torque_margin: float = 0.9
    starts: tuple[float, ...] = (2.4, 1.9, 1.2, 0.5, -0.2)

    def __post_init__(self) -> None:
        check_positive("TossConfig.g", self.g)
        check_range("TossConfig.l_max_ratio", self.l_max_ratio, 1e-3, 1.0)
        check_range("TossConfig.l_min_ratio", self.l_min_ratio, 0.0, self.l_max_ratio)
        if self.v_max_m_s is not None:
            check_positive("TossConfig.v_max_m_s", self.v_max_m_s)
        check_nonnegative("TossConfig.clearance_m", self.clearance_m)
        check_nonnegative("TossConfig.path_clearance_m", self.path_clearance_m)
        check_range("TossConfig.min_descent_angle_rad", self.min_descent_angle_rad, 0.0, math.pi / 2 - 1e-3)
        check_range("TossConfig.accel_scale", self.accel_scale, 1e-3, 1.0)
        check_nonnegative("TossConfig.hold_before_s", self.hold_before_s)
        check_nonnegative("TossConfig.hold_after_s", self.hold_after_s)
        check_nonnegative("TossConfig.gripper_delay_s", self.gripper_delay_s)
        check_range("TossConfig.torque_margin", self.torque_margin, 1e-3, 1.0)
        if len(self.starts) == 0:
            raise ConfigError("TossConfig.starts: expected at least one start angle (rad), got ()")


# ---------------------------------------------------------------------------- release optimisation
@dataclass(frozen=True)
class ReleaseSolution:
    """Release state in the arm's plane (III.6.1).

    p (2,) m and v (2,) m/s, planar (x forward, y up, shoulder origin); ``t_flight_s`` to the
    target (eq. 22); ``cost`` J of eq. 20 (J/kg); ``phi`` the angle of p (rad); ``omega_t``
    eq. 24 (rad/s); ``descent_angle_rad`` of the ball at the target (drag-free unless the
    solution came from the drag planner); ``success`` / ``reason``.
    """

    p: np.ndarray
    v: np.ndarray
    t_flight_s: float
    cost: float
    phi: float
    omega_t: float
    descent_angle_rad: float
    success: bool
    reason: str = ""


def max_release_speed(arm: PlanarArm, qd_max: Sequence[float]) -> float:
    """The report's V_max: ``sum_i qd_max_i R_i``, R_i the distance from pitch joint i to the
    ee on the stretched arm (m/s); ``qd_max`` (3,) rad/s of the pitch joints.

    >>> round(max_release_speed(PlanarArm(lengths=(0.1, 0.1, 0.1)), [1.0, 1.0, 1.0]), 9)
    0.6
    """
    l1, l2, l3 = arm.lengths
    R = np.array([l1 + l2 + l3, l2 + l3, l3])
    return float(np.dot(np.asarray(qd_max, dtype=float), R))


def flight_time(p: np.ndarray, v_y: float, y_end: float, g: float = 9.81) -> float:
    """Eq. 22: drag-free time from the release ``p`` (2,) with vertical speed ``v_y`` to the
    descending crossing of height ``y_end``, s (NaN when the ball never gets that high).

    >>> round(flight_time(np.array([0.0, 0.3]), 1.0, 0.1), 4)
    0.3281
    """
    disc = v_y * v_y + 2.0 * g * (p[1] - y_end)
    if disc < 0:
        return float("nan")
    return (v_y + math.sqrt(disc)) / g


def _v_from_x(x: np.ndarray, target: np.ndarray, g: float) -> tuple[np.ndarray, float]:
    px, py, vy = x
    disc = vy * vy + 2.0 * g * (py - target[1])
    t = (vy + math.sqrt(max(disc, 0.0))) / g  # eq. 22
    t = max(t, 1e-6)
    vx = (target[0] - px) / t  # eq. 22
    return np.array([vx, vy]), t


@dataclass(frozen=True)
class _ReleaseProblem:
    """The release problem of report Sec. III.6.1 over ``x = (p_x, p_y, v_y)`` (eq. 23).

    Minimise the release energy per unit mass (eq. 20)::

        J = g p_y + (v_x^2 + v_y^2) / 2

    where the drag-free flight to the target ``(x_end, y_end)`` fixes the flight time and
    ``v_x`` (eq. 22, written for a target at height ``y_end`` rather than 0; :func:`_v_from_x`)::

        t_end = (v_y + sqrt(v_y^2 + 2 g (p_y - y_end))) / g,     v_x = (x_end - p_x) / t_end

    subject to eq. 21, ``L_min^2 <= p_x^2 + p_y^2 <= L_max^2``, ``0 <= v_x^2 + v_y^2 <= V_max^2``,
    and the release direction ``p_x v_x + p_y v_y = 0`` (the ball leaves perpendicular to the
    arm). Additions: the release stays above ``y_min`` (``clearance_m`` above the base plane),
    the square root of eq. 22 is real, and the ball comes down at least
    ``min_descent_angle_rad`` below horizontal (a shallow ball hits the cup's rim).
    """

    target: np.ndarray
    g: float
    L_min: float
    L_max: float
    v_max: float
    y_min: float
    min_descent_angle_rad: float

    def cost(self, x: np.ndarray) -> float:  # eq. 20
        v, _ = _v_from_x(x, self.target, self.g)
        return self.g * x[1] + 0.5 * (v @ v)

    def ineq(self, x: np.ndarray) -> np.ndarray:  # eq. 21 as c(x) >= 0 (SciPy's sign), plus the additions
        g, target = self.g, self.target
        v, t = _v_from_x(x, target, g)
        p = x[:2]
        vy_end = v[1] - g * t
        cons = [
            p @ p - self.L_min**2,  # -(p_x^2 + p_y^2) + L_min^2 <= 0
            self.L_max**2 - p @ p,  # p_x^2 + p_y^2 - L_max^2 <= 0
            v @ v,  # -(v_x^2 + v_y^2) <= 0
            self.v_max**2 - v @ v,  # v_x^2 + v_y^2 - V_max^2 <= 0
            x[1] - self.y_min,  # release above the table
            x[2] ** 2 + 2.0 * g * (x[1] - target[1]),  # eq. 22's square root is real
            -vy_end - math.tan(self.min_descent_angle_rad) * v[0],  # descent angle
        ]
        return np.array(cons)

    def eq(self, x: np.ndarray) -> np.ndarray:  # p_x v_x + p_y v_y = 0
        v, _ = _v_from_x(x, self.target, self.g)
        return np.array([x[:2] @ v])

    def solve_from(self, phi0: float) -> ReleaseSolution:
        """SLSQP from the release angle guess ``phi0`` (rad): the middle of the reach band,
        moving forward perpendicular to the arm; the solution and whether it is feasible."""
        g = self.g
        r0 = 0.5 * (self.L_min + self.L_max)
        p0 = r0 * np.array([math.cos(phi0), math.sin(phi0)])
        d = np.array([-math.sin(phi0), math.cos(phi0)])
        if d[0] < 0:
            d = -d
        x0 = np.array([p0[0], p0[1], 2.5 * d[1]])
        res = scipy.optimize.minimize(
            self.cost,
            x0,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": self.ineq}, {"type": "eq", "fun": self.eq}],
            options={"maxiter": 200, "ftol": 1e-10},
        )
        x = res.x
        v, t = _v_from_x(x, self.target, g)
        p = x[:2].copy()
        feasible = bool(np.all(self.ineq(x) >= -1e-6) and abs(self.eq(x)[0]) < 1e-6)
        return ReleaseSolution(
            p=p,
            v=v,
            t_flight_s=float(t),
            cost=float(self.cost(x)),
            phi=float(math.atan2(p[1], p[0])),
            omega_t=float(np.linalg.norm(v) / max(np.linalg.norm(p), 1e-12)),  # eq. 24
            descent_angle_rad=float(math.atan2(-(v[1] - g * t), v[0])),
            success=bool(res.success and feasible and v[0] > 0),
            reason=""
            if (res.success and feasible and v[0] > 0)
            else f"SLSQP from phi0={phi0:.2f}: {res.message}; constraints met: {feasible}; forward: {v[0] > 0}",
        )


def _distinct(sols: list[ReleaseSolution]) -> list[ReleaseSolution]:
    """The solutions lowest cost first, each local solution once (1e-4 apart in p or v)."""
    sols.sort(key=lambda s: s.cost)
    distinct: list[ReleaseSolution] = []
    for s in sols:
        if all(np.linalg.norm(s.p - d.p) > 1e-4 or np.linalg.norm(s.v - d.v) > 1e-4 for d in distinct):
            distinct.append(s)
    return distinct


def _explained_failures(fails: list[ReleaseSolution], problem: _ReleaseProblem) -> list[ReleaseSolution]:
    """The failed starts lowest cost first, the most common cause said in plain words."""
    if not fails:
        nan2 = np.full(2, np.nan)
        fails = [
            ReleaseSolution(
                p=nan2,
                v=np.full(2, np.nan),
                t_flight_s=math.nan,
                cost=math.inf,
                phi=math.nan,
                omega_t=math.nan,
                descent_angle_rad=math.nan,
                success=False,
                reason="no start",
            )
        ]
    v_need = _min_speed_drag_free(problem.target, problem.L_max, problem.g)
    if v_need > problem.v_max:
        why = (
            f"cup too far: reaching it needs at least {v_need:.2f} m/s at the rim of the reach, "
            f"V_max is {problem.v_max:.2f} m/s"
        )
        fails = [replace(f, reason=f"{why} ({f.reason})") for f in fails]
    return sorted(fails, key=lambda s: s.cost)


def optimize_release(
    arm: PlanarArm,
    target: Sequence[float],
    config: TossConfig = TossConfig(),
    v_max: float | None = None,
    y_min: float = -math.inf,
    phi_starts: Sequence[float] | None = None,
) -> list[ReleaseSolution]:
    """Solve the release problem of eq. 23 (:class:`_ReleaseProblem`) from several starts.

    SciPy's SLSQP runs from each release-angle guess (over-arm and under-arm).

    Parameters
    ----------
    arm : the planar arm (lengths give the reach).
    target : (2,) planar target (x_end, y_end), m: the centre of the cup's opening.
    v_max : V_max, m/s (default ``config.v_max_m_s``, else must be given).
    y_min : lowest release height in the plane, m.
    phi_starts : release-angle guesses (default ``config.starts``).

    Returns
    -------
    The distinct local solutions, lowest cost first; failures (with reasons) only when no
    start succeeded.

    Examples
    --------
    The OpenManipulator-X towards a cup opening 0.6 m ahead, 0.1 m below the shoulder: the
    cheapest release is on the stretched arm, perpendicular to it.

    >>> from vismanip.robot.models import get_robot
    >>> spec = get_robot("openmanipulator-x")
    >>> arm = PlanarArm.from_spec(spec)
    >>> v_max = max_release_speed(arm, spec.qd_max[list(arm.pitch_joints)])
    >>> best = optimize_release(arm, [0.6, -0.1], TossConfig(), v_max=v_max, y_min=-0.03)[0]
    >>> best.success, round(float(np.linalg.norm(best.p)), 4), bool(abs(best.p @ best.v) < 1e-6)
    (True, 0.3802, True)
    """
    target = np.asarray(target, dtype=float)
    if target.shape != (2,):
        raise ValueError(f"optimize_release: target must be (x_end, y_end), shape (2,), got {target.shape}")
    v_max = config.v_max_m_s if v_max is None else v_max
    if v_max is None:
        raise ValueError("optimize_release: give v_max (m/s) or config.v_max_m_s")
    problem = _ReleaseProblem(
        target=target,
        g=config.g,
        L_min=config.l_min_ratio * arm.reach,
        L_max=config.l_max_ratio * arm.reach,
        v_max=v_max,
        y_min=y_min,
        min_descent_angle_rad=config.min_descent_angle_rad,
    )
    if target[0] <= problem.L_max:
        log.debug("target x %.3f m is within the reach %.3f m", target[0], problem.L_max)
    sols: list[ReleaseSolution] = []
    fails: list[ReleaseSolution] = []
    for phi0 in config.starts if phi_starts is None else phi_starts:
        sol = problem.solve_from(phi0)
        (sols if sol.success else fails).append(sol)
    distinct = _distinct(sols)
    if distinct:
        return distinct
    return _explained_failures(fails, problem)


def _min_speed_drag_free(target: np.ndarray, r: float, g: float) -> float:
    """Lower bound on the release speed to reach ``target`` from anywhere within radius r
    (drag-free; the minimum-speed shot from the nearest point, ignoring the direction rule)."""
    best = math.inf
    for phi in np.linspace(-math.pi / 2, math.pi, 181):
        p = r * np.array([math.cos(phi), math.sin(phi)])
        dx, dy = target - p
        if dx <= 0:
            continue
        # minimum launch speed for a displacement (dx, dy): v^2 = g (dy + sqrt(dx^2 + dy^2))
        best = min(best, math.sqrt(g * (dy + math.hypot(dx, dy))))
    return best
