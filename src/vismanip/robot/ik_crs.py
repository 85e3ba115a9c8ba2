"""Analytic inverse kinematics of the CRS CataLyst-5, elbow up (papers/004, Ch. II, eqs. 31-44).

The thesis' construction (Fig. 21, "elbow-up"): theta_1 from the target position (eqs. 31-32,
:func:`_theta1`), the wrist from the approach vector (eqs. 33-34, :func:`_pose_core`), the
shoulder-elbow triangle for theta_2 and theta_3 (eqs. 35-43, :func:`_triangle`, with a sign
typo of eq. 38 fixed), each equation beside the code.

Two entry points:

- :func:`crs_ik_pose`: position + the two orientation DoF a 5-DoF arm controls (the approach
  vector's pitch in the arm plane and the roll q5 about it) - eqs. 31-44 as written;
- :func:`crs_ik_position`: position only with q4 and q5 held (the thesis' interception mode:
  "the fourth and fifth joint angles will be kept constant", after eq. 44). With q4 fixed the
  approach vector depends on q2 + q3, so instead of subtracting ``d5 a`` (eq. 34) the tool is
  folded into an effective forearm from the elbow to the tool point (length
  ``|(a3 + d5 cos q4, d5 sin q4)|``, angle offset ``delta``); the same triangle (eqs. 36-43)
  then gives q2 and q3 exactly.

Lengths come from :data:`~vismanip.robot.models.crs_catalyst5.CRS_DH` (m); the joint ranges
from the ``spec`` (Table 3 by default). Results are :class:`CrsIKResult` with ``success`` and
``reason`` ("ok", "out of reach", "outside joint range: ...", "target on the waist axis").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..types import as_vector
from .kinematics import fk
from .models.crs_catalyst5 import CRS_DH, crs_catalyst5
from .spec import RobotSpec

__all__ = ["CrsIKResult", "crs_ik_position", "crs_ik_pose", "crs_ik_from_T", "crs_pitch_roll"]

D1 = CRS_DH[0].d  # shoulder height, m (Table 5, d1)
A2 = CRS_DH[1].a  # upper arm, m (a2)
A3 = CRS_DH[2].a  # forearm, m (a3)
D5 = CRS_DH[4].d  # wrist to tool point, m (d5)

Elbow = Literal["up", "down", "auto"]


@dataclass(frozen=True)
class CrsIKResult:
    """Result of the CataLyst-5 analytic IK.

    Attributes
    ----------
    q : (5,) joint angles, rad (relative to home, Table 3 coordinates); NaN when out of reach.
        When ``success`` is False because of the joint ranges, the (unclipped) solution.
    success : True when the target is reachable within the joint ranges.
    reason : "ok", "out of reach", "outside joint range: ...", "target on the waist axis".
    wrist_m : (3,) the point the shoulder-elbow triangle reaches (the wrist O_w of eq. 34 for
        the pose IK; the tool point for the position IK), world frame, m.
    r_m : distance |r| from the shoulder O_1 to that point (eq. 37), m.
    elbow : which branch the returned q is on ("up" or "down").
    violations : names of the joints outside their range.
    """

    q: np.ndarray
    success: bool
    reason: str
    wrist_m: np.ndarray
    r_m: float
    elbow: str = "up"
    violations: tuple[str, ...] = field(default_factory=tuple)


def _check_point(name: str, p: np.ndarray) -> np.ndarray:
    return as_vector(f"{name} (m)", p, 3)


def _limit_violations(spec: RobotSpec, q: np.ndarray, tol: float) -> tuple[str, ...]:
    out = []
    for j, qi, lo, hi in zip(spec.joints, q, spec.q_min, spec.q_max):
        if qi < lo - tol or qi > hi + tol:
            out.append(
                f"{j.name} = {math.degrees(qi):.2f} deg not in [{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
            )
    return tuple(out)


def _triangle(rho: float, h: float, L: float, elbow_sign: float) -> tuple[float, float, float] | None:
    """Shoulder-elbow triangle (eqs. 35-43) in the arm plane.

    ``rho`` (horizontal, along the arm plane's outward direction) and ``h`` (height above the
    shoulder) locate the point to reach; ``a2`` is the upper arm and ``L`` the (effective)
    forearm. Returns (upper-arm elevation, elbow angle theta_3e, |r|) or None when the point
    is out of reach. ``elbow_sign`` +1: elbow up (theta_3e >= 0), -1: elbow down.

    - eqs. 35-37: the shoulder ``O_1 = (0, 0, d1)``, ``r = O_w - O_1`` and its length ``|r|``;
    - eq. 38: the elbow angle from the law of cosines. The text prints
      ``arccos((r^2 - a2^2 + a3^2) / (2 a2 a3))``; the law of cosines (and the thesis' own
      eq. 41, which is the same triangle) needs ``(r^2 - a2^2 - a3^2) / (2 a2 a3)``: a sign
      typo, fixed here;
    - eqs. 39-40: ``S = |ow3 - d1|``, ``alpha = arcsin(S / r)``, the elevation of ``r``; we
      keep the sign (``alpha = atan2(ow3 - d1, rho)``), which equals the thesis' value
      whenever the wrist is above the shoulder (true over the whole working volume) and stays
      right below it;
    - eq. 41: ``beta = arccos(r / (a2 + a3))``, the angle between ``r`` and the upper arm;
      that is the isosceles case (a2 = a3 = 254 mm) of
      ``arccos((a2^2 + r^2 - a3^2) / (2 a2 r))``, used here so that the effective forearm of
      :func:`crs_ik_position` (a3 != a2) is handled too;
    - eqs. 42-43: ``theta_2 = alpha - beta`` in Fig. 21's angle convention, which we cannot
      see; in the DH coordinates of Table 5 the elbow-up upper arm has elevation
      ``alpha + beta`` above the horizontal, i.e. ``q2 = pi/2 - (alpha + beta)`` (q2 = 0:
      upper arm vertical, positive leaning forward), and ``q3 = theta_3 - pi/2`` (the
      Table 5 offset of +pi/2; both in :func:`_solve_planar`).
    """
    r = math.hypot(rho, h)  # eq. 37
    c3 = (r * r - A2 * A2 - L * L) / (2.0 * A2 * L)  # eq. 38 (sign typo fixed, see above)
    tol = 1e-12
    if c3 > 1.0 + tol or c3 < -1.0 - tol:
        return None
    theta3e = elbow_sign * math.acos(min(1.0, max(-1.0, c3)))
    alpha = math.atan2(h, rho)  # eqs. 39-40, signed
    # eq. 41 generalised to a2 != L: angle between r and the upper arm.
    beta = math.atan2(L * math.sin(theta3e), A2 + L * math.cos(theta3e))
    return alpha + beta, theta3e, r


def _solve_planar(
    spec: RobotSpec,
    target: np.ndarray,
    theta1: float,
    L: float,
    delta: float,
    q45: tuple[float, float],
    elbow: Elbow,
    check_limits: bool,
    tol_rad: float,
) -> CrsIKResult:
    radial = np.array([math.cos(theta1), math.sin(theta1), 0.0])
    rho = float(target @ radial)  # signed: the wrist may be behind the waist axis
    h = float(target[2] - D1)
    branches = {"up": (1.0,), "down": (-1.0,), "auto": (1.0, -1.0)}[elbow]
    first: CrsIKResult | None = None
    for sign in branches:
        tri = _triangle(rho, h, L, sign)
        if tri is None:
            nan = np.full(spec.n, np.nan)
            return CrsIKResult(
                q=nan,
                success=False,
                reason="out of reach",
                wrist_m=target.copy(),
                r_m=math.hypot(rho, h),
                elbow="up" if sign > 0 else "down",
            )
        elevation, theta3e, r = tri
        q2 = math.pi / 2.0 - elevation  # DH theta_2 = -pi/2 + q2 (Table 5)
        q3 = (theta3e - delta) - math.pi / 2.0  # DH theta_3 = +pi/2 + q3 (Table 5)
        q = np.array([theta1, q2, q3, q45[0], q45[1]])
        viol = _limit_violations(spec, q, tol_rad) if check_limits else ()
        res = CrsIKResult(
            q=q,
            success=not viol,
            reason="ok" if not viol else "outside joint range: " + "; ".join(viol),
            wrist_m=target.copy(),
            r_m=r,
            elbow="up" if sign > 0 else "down",
            violations=tuple(v.split(" = ")[0] for v in viol),
        )
        if res.success:
            return res
        first = first or res
    assert first is not None
    return first


def _theta1(p: np.ndarray) -> float | None:
    """Eqs. 31-32: ``theta_1 = arctan(y / x)`` of the target ``P = (x, y, z)`` (world = base
    frame), with ``atan2``: the arm has no lateral offsets, d2 = d3 = d4 = 0, so the whole arm
    lies in the vertical plane through the waist axis and P. None on the waist axis."""
    if math.hypot(p[0], p[1]) < 1e-9:
        return None
    return math.atan2(p[1], p[0])  # eq. 32


def crs_ik_position(
    p_world: np.ndarray,
    q4: float = 0.0,
    q5: float = 0.0,
    spec: RobotSpec | None = None,
    elbow: Elbow = "up",
    check_limits: bool = True,
    tol_rad: float = 1e-9,
) -> CrsIKResult:
    """Joint angles that put the tool point at ``p_world`` with q4 and q5 held (interception).

    Parameters
    ----------
    p_world : (3,) target tool point in the world (= base) frame, m.
    q4, q5 : the held wrist pitch and tool roll, rad (relative to home; 0 at home).
    spec : the arm, for the joint ranges (default :func:`crs_catalyst5`).
    elbow : "up" (the thesis), "down", or "auto" (up, else down if only that fits the ranges).
    check_limits : report joint-range violations as a failure.
    tol_rad : tolerance on the joint ranges, rad.

    Returns
    -------
    CrsIKResult. q5 does not move the tool point (it lies on the roll axis).

    Examples
    --------
    The tool point at home, (413, 0, 508) mm, is the home pose q = 0:

    >>> res = crs_ik_position(np.array([0.413, 0.0, 0.508]))
    >>> res.success, res.reason, (np.round(res.q, 9) + 0.0).tolist()
    (True, 'ok', [0.0, 0.0, 0.0, 0.0, 0.0])
    """
    spec = crs_catalyst5() if spec is None else spec
    p = _check_point("crs_ik_position: p_world", p_world)
    theta1 = _theta1(p)
    if theta1 is None:
        return _on_waist_axis(spec, p)
    # Effective forearm elbow -> tool point in frame 3 axes: (a3 + d5 cos q4, d5 sin q4).
    ex, ey = A3 + D5 * math.cos(q4), D5 * math.sin(q4)
    L = math.hypot(ex, ey)
    delta = math.atan2(ey, ex)
    return _solve_planar(spec, p, theta1, L, delta, (float(q4), float(q5)), elbow, check_limits, tol_rad)


def _on_waist_axis(spec: RobotSpec, p: np.ndarray) -> CrsIKResult:
    """The failure of eq. 32: a target on the waist axis has no theta_1."""
    return CrsIKResult(
        q=np.full(spec.n, np.nan), success=False, reason="target on the waist axis", wrist_m=p.copy(), r_m=float("nan")
    )


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def _pose_core(
    spec: RobotSpec, p: np.ndarray, theta1: float, a: np.ndarray, elbow: Elbow, check_limits: bool, tol_rad: float
) -> CrsIKResult:
    """Eqs. 33-44 for one theta_1: the wrist ``O_w = P - d5 a`` (eqs. 33-34) with the approach
    vector ``a`` of the desired orientation, the triangle, then q4 from the pitch."""
    e_r = np.array([math.cos(theta1), math.sin(theta1), 0.0])
    pitch = math.atan2(-float(a[2]), float(a @ e_r))  # the pitch q2 + q3 + q4 in this arm plane
    o_w = p - D5 * a  # eq. 34
    res = _solve_planar(spec, o_w, theta1, A3, 0.0, (0.0, 0.0), elbow, False, tol_rad)
    if not np.all(np.isfinite(res.q)):
        return res
    q = res.q.copy()
    q[3] = _wrap(pitch - q[1] - q[2])
    viol = _limit_violations(spec, q, tol_rad) if check_limits else ()
    return CrsIKResult(
        q=q,
        success=not viol,
        reason="ok" if not viol else "outside joint range: " + "; ".join(viol),
        wrist_m=o_w,
        r_m=res.r_m,
        elbow=res.elbow,
        violations=tuple(v.split(" = ")[0] for v in viol),
    )


def _pose_both_planes(
    spec: RobotSpec, p: np.ndarray, a: np.ndarray, roll_of, elbow: Elbow, check_limits: bool, tol_rad: float
) -> CrsIKResult:
    """Eq. 32 gives theta_1 from the tool point; when the tool points backwards past the
    vertical the tool point can lie behind the waist axis while the wrist is in front, so the
    half-plane theta_1 + pi is tried as well (the wrist of every in-range pose is in front)."""
    theta1 = _theta1(p)
    if theta1 is None:
        return _on_waist_axis(spec, p)
    first: CrsIKResult | None = None
    for th in (theta1, _wrap(theta1 + math.pi)):
        res = _pose_core(spec, p, th, a, elbow, False, tol_rad)
        if np.all(np.isfinite(res.q)):
            q = res.q.copy()
            q[4] = roll_of(q)
            viol = _limit_violations(spec, q, tol_rad) if check_limits else ()
            res = CrsIKResult(
                q=q,
                success=not viol,
                reason="ok" if not viol else "outside joint range: " + "; ".join(viol),
                wrist_m=res.wrist_m,
                r_m=res.r_m,
                elbow=res.elbow,
                violations=tuple(v.split(" = ")[0] for v in viol),
            )
        if res.success:
            return res
        first = first or res
    assert first is not None
    return first


def crs_ik_pose(
    p_world: np.ndarray,
    pitch_rad: float,
    roll_rad: float = 0.0,
    spec: RobotSpec | None = None,
    elbow: Elbow = "up",
    check_limits: bool = True,
    tol_rad: float = 1e-9,
) -> CrsIKResult:
    """Eqs. 31-44: tool point ``p_world`` with the approach vector pitched ``pitch_rad`` below
    the horizontal in the arm plane and the tool rolled by q5 = ``roll_rad``.

    The approach vector (eq. 33) is ``a = cos(pitch) e_r - sin(pitch) e_z`` with ``e_r`` the
    outward horizontal direction towards the tool point (theta_1 of eq. 32); at home
    pitch = 0 (the tool points forward). A 5-DoF arm can only point its approach vector inside
    that plane; use :func:`crs_ik_from_T` to start from a pose and be told when it is not
    reachable.

    Parameters
    ----------
    p_world : (3,) target tool point, world frame, m.
    pitch_rad : approach-vector pitch below the horizontal, rad (= q2 + q3 + q4 when the tool
        point is in front of the waist axis).
    roll_rad : q5, rad.
    """
    spec = crs_catalyst5() if spec is None else spec
    p = _check_point("crs_ik_pose: p_world", p_world)
    theta1 = _theta1(p)
    if theta1 is None:
        return _on_waist_axis(spec, p)
    e_r = np.array([math.cos(theta1), math.sin(theta1), 0.0])
    a = math.cos(pitch_rad) * e_r - math.sin(pitch_rad) * np.array([0.0, 0.0, 1.0])  # eq. 33
    return _pose_both_planes(spec, p, a, lambda q: float(roll_rad), elbow, check_limits, tol_rad)


def crs_pitch_roll(spec: RobotSpec, T_world_ee: np.ndarray, q_partial: np.ndarray) -> tuple[float, float]:
    """Pitch of the approach vector (rad) and the roll q5 that give ``T_world_ee``'s z and x axes,
    given q1..q4 already solved (``q_partial`` (5,), q5 ignored)."""
    q0 = np.asarray(q_partial, dtype=float).copy()
    q0[4] = 0.0
    T0 = fk(spec, q0)  # x, y axes of the tool at q5 = 0 (DH frame 4's, the last A has no rotation)
    n = T_world_ee[:3, 0]
    roll = math.atan2(float(n @ T0[:3, 1]), float(n @ T0[:3, 0]))
    return float(q0[1] + q0[2] + q0[3]), roll


def crs_ik_from_T(
    T_world_ee: np.ndarray,
    spec: RobotSpec | None = None,
    elbow: Elbow = "up",
    check_limits: bool = True,
    plane_tol_rad: float = 1e-6,
    tol_rad: float = 1e-9,
) -> CrsIKResult:
    """The pose IK from a desired tool pose ``T_world_ee`` (4, 4).

    Uses the position, the approach vector (column 2, ``a`` of eq. 30) and the normal
    (column 0, ``n``) for the roll. A pose whose approach vector leaves the arm plane (more
    than ``plane_tol_rad``) cannot be reached by a 5-DoF arm: reason "orientation not
    reachable by a 5-DoF arm".
    """
    spec = crs_catalyst5() if spec is None else spec
    T = np.asarray(T_world_ee, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"crs_ik_from_T: expected T_world_ee of shape (4, 4), got {T.shape}")
    p = T[:3, 3]
    theta1 = _theta1(p)
    if theta1 is None:
        return _on_waist_axis(spec, p)
    a = T[:3, 2]
    e_t = np.array([-math.sin(theta1), math.cos(theta1), 0.0])
    if abs(math.asin(max(-1.0, min(1.0, float(a @ e_t))))) > plane_tol_rad:
        return CrsIKResult(
            q=np.full(spec.n, np.nan),
            success=False,
            reason="orientation not reachable by a 5-DoF arm",
            wrist_m=p.copy(),
            r_m=float("nan"),
        )
    return _pose_both_planes(spec, p, a, lambda q: crs_pitch_roll(spec, T, q)[1], elbow, check_limits, tol_rad)
