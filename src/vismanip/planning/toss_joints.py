"""The throw in joint space (report 003, Sec. III.6.2): release pose and rates, the trapezoid.

The release pose is the IK of ``(p, phi)`` with ``phi`` the angle of ``p`` (report). Eq. 24
gives the arm's angular rate ``omega_t = |v| / |p|``; it would be the shoulder rate of a rigid
arm, but ``V_max`` (:func:`~vismanip.planning.toss_release.max_release_speed`) counts every
joint, so the release joint rates are the ones that give the ee the velocity ``v`` with the
smallest largest fraction of the joint speed limits (:func:`release_joint_rates`, a small
linear programme; on the stretched arm every joint then runs at the same fraction), within
per-joint bounds that keep the wind-up inside the joint limits (:func:`windup_rate_bounds`,
an addition).

Trajectory: every joint accelerates at its acceleration limit from rest to its release rate,
arriving at its release angle at the common release instant, and then decelerates to rest the
same way (:class:`TrapezoidalThrow`, the trapezoidal profile of Fig. 21; eq. 25 is its sampled
form, :func:`windup_samples`); as in the report's algorithm, which integrates each joint back
from the release until its rate is zero, a slower joint starts later. Optional holds at the
release rate before and after the release instant give the flat top of the trapezoid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.optimize

from ..robot.planar import PlanarArm, planar_ik_all, planar_jacobian
from ..robot.spec import RobotSpec
from .toss_release import ReleaseSolution, TossConfig

__all__ = [
    "JointRelease",
    "TrapezoidalThrow",
    "joint_release",
    "release_joint_rates",
    "trapezoidal_throw",
    "windup_samples",
    "windup_rate_bounds",
]


# ---------------------------------------------------------------------------- joint space
@dataclass(frozen=True)
class JointRelease:
    """Release in joint space: planar ``theta`` (3,) rad and ``thetad`` (3,) rad/s, the spec's
    ``q`` (n,) and ``qd`` (n,), the largest fraction of a joint speed limit ``speed_ratio``,
    the IK's elbow, ``success`` / ``reason``."""

    theta: np.ndarray
    thetad: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    speed_ratio: float
    elbow: str
    success: bool
    reason: str = ""


def release_joint_rates(
    arm: PlanarArm,
    theta: np.ndarray,
    v: np.ndarray,
    qd_max: Sequence[float],
    rate_bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, float]:
    """Joint rates thetad (3,) rad/s giving the ee velocity ``v`` (2,) m/s at ``theta`` with the
    smallest ``s = max_i |thetad_i| / qd_max_i``.

    ``rate_bounds`` (lo (3,), hi (3,)) rad/s optionally bound each rate (used to keep the
    wind-up inside the joint limits). Returns thetad and s (s > 1: beyond the speed limits);
    s = inf if no rates give ``v`` (within the bounds).
    """
    J = planar_jacobian(arm, theta)[:2]
    w = np.asarray(qd_max, dtype=float)
    # On the stretched arm J has rank 1 and only velocities normal to the arm are possible;
    # take the part of v in J's range (v itself when v . p = 0 holds exactly).
    U, sv, _ = np.linalg.svd(J)
    rank = int(np.sum(sv > 1e-6 * max(sv[0], 1e-12)))
    v = U[:, :rank] @ (U[:, :rank].T @ np.asarray(v, dtype=float))
    # variables (thetad_1..3, s): minimise s s.t. J thetad = v, -s w_i <= thetad_i <= s w_i
    c = np.array([0.0, 0.0, 0.0, 1.0])
    A_ub = np.vstack([np.hstack([np.eye(3), -w[:, None]]), np.hstack([-np.eye(3), -w[:, None]])])
    b_ub = np.zeros(6)
    A_eq = np.hstack([J, np.zeros((2, 1))])
    bounds = [(None, None)] * 3 if rate_bounds is None else [(float(lo), float(hi)) for lo, hi in zip(*rate_bounds)]
    res = scipy.optimize.linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=v, bounds=bounds + [(0, None)])
    if not res.success:
        return np.full(3, np.nan), math.inf
    return res.x[:3], float(res.x[3])


def windup_rate_bounds(
    theta: np.ndarray, theta_min: np.ndarray, theta_max: np.ndarray, accel: np.ndarray, hold_before_s: float, hold_after_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lo, hi) (3,) rad/s on release rates whose trapezoid stays in the joint range.

    A joint released at ``theta`` with rate ``w`` and acceleration ``a`` winds up
    ``w^2 / (2 a) + |w| hold_before`` behind the release angle and stops
    ``w^2 / (2 a) + |w| hold_after`` beyond it. With ``room`` the distance to the limit on that
    side, ``|w| <= a (-h + sqrt(h^2 + 2 room / a))``.
    """

    def wmax(room, a, h):
        room = np.maximum(room, 0.0)
        return a * (-h + np.sqrt(h * h + 2.0 * room / a))

    # w > 0: winds up towards theta_min, stops towards theta_max; w < 0 the other way round
    hi = np.minimum(wmax(theta - theta_min, accel, hold_before_s), wmax(theta_max - theta, accel, hold_after_s))
    lo = -np.minimum(wmax(theta_max - theta, accel, hold_before_s), wmax(theta - theta_min, accel, hold_after_s))
    return lo, hi


def _rates_within_windup(
    arm: PlanarArm, theta: np.ndarray, v: np.ndarray, qd_max: np.ndarray, accel: np.ndarray, config: TossConfig
) -> tuple[np.ndarray, float, str]:
    """Minimax release rates (:func:`release_joint_rates`) whose trapezoid stays inside the
    joint limits (:func:`windup_rate_bounds`; an addition to the report that lets the other
    joints take over from one near its limit)."""
    lo, hi = windup_rate_bounds(
        theta, np.array(arm.theta_min), np.array(arm.theta_max), accel, config.hold_before_s, config.hold_after_s
    )
    thetad, s = release_joint_rates(arm, theta, v, qd_max, (lo - 1e-12, hi + 1e-12))
    if math.isfinite(s):
        return thetad, s, ""
    free, s_free = release_joint_rates(arm, theta, v, qd_max)
    if not math.isfinite(s_free):
        return free, s_free, "the release velocity is not reachable from this pose"
    j = int(np.argmax(np.maximum(free - hi, lo - free)))
    return free, s_free, (
        f"joint limit: the wind-up for this release leaves the range of pitch joint {j + 1} "
        f"(needs {abs(free[j]):.2f} rad/s, the range allows {max(abs(lo[j]), abs(hi[j])):.2f})"
    )


def joint_release(arm: PlanarArm, spec: RobotSpec, rel: ReleaseSolution, psi: float, config: TossConfig) -> JointRelease:
    """The release ``rel`` in joint space at base yaw ``psi`` (rad): the IK of every elbow,
    each with its minimax release rates inside the wind-up bounds; the best executable one
    (else the one with the smallest speed ratio), with the reason when none is executable."""
    pj = list(arm.pitch_joints)
    qd_max = spec.qd_max[pj]
    accel = config.accel_scale * spec.qdd_max[pj]
    best: JointRelease | None = None
    reasons = []
    p = rel.p
    r = float(np.linalg.norm(p))
    if abs(r - arm.reach) < 1e-5 * arm.reach:  # on the reach circle up to the solver's tolerance
        p = p * (arm.reach / r)
    for ik in planar_ik_all(arm, float(p[0]), float(p[1]), rel.phi):
        if not ik.success:
            reasons.append(ik.reason)
            continue
        thetad, s, why = _rates_within_windup(arm, ik.theta, rel.v, qd_max, accel, config)
        ok = s <= 1.0 + 1e-9 and not why
        if not why and s > 1.0 + 1e-9:
            why = f"release velocity over the joint speed limits: {s:.2f} x qd_max"
        jr = JointRelease(
            theta=ik.theta,
            thetad=thetad,
            q=arm.theta_to_q(ik.theta, psi),
            qd=arm.thetad_to_qd(thetad),
            speed_ratio=s,
            elbow=ik.elbow,
            success=ok,
            reason=why,
        )
        if best is None or (jr.success and not best.success) or (jr.success == best.success and s < best.speed_ratio):
            best = jr
    if best is None:
        nan = np.full(spec.n, np.nan)
        return JointRelease(
            theta=np.full(3, np.nan),
            thetad=np.full(3, np.nan),
            q=nan,
            qd=nan,
            speed_ratio=math.inf,
            elbow="",
            success=False,
            reason="; ".join(reasons),
        )
    return best


@dataclass(frozen=True)
class TrapezoidalThrow:
    """Joint-space throw of III.6.2: each joint rests, accelerates at a constant rate to its
    release rate, (optionally holds it,) passes its release angle at the common release
    instant, (holds,) and decelerates at the same rate to rest.

    Joints accelerate at their own limit, so a slow joint starts later than a fast one; the
    report's algorithm does the same (it integrates each joint back from the release until
    its rate is zero).

    Attributes
    ----------
    q_release : (n,) configuration at the release instant, rad.
    qd_release : (n,) joint rates at the release instant, rad/s.
    accel_times_s : (n,) duration of each joint's acceleration (and deceleration), s.
    hold_before_s, hold_after_s : time at the release rate before / after the release, s.
    t_start_s : time before the first joint starts moving, s.
    """

    q_release: np.ndarray
    qd_release: np.ndarray
    accel_times_s: np.ndarray
    hold_before_s: float = 0.0
    hold_after_s: float = 0.0
    t_start_s: float = 0.0

    @property
    def accel_time_s(self) -> float:
        """The longest acceleration phase, s."""
        return float(np.max(self.accel_times_s))

    @property
    def t_release_s(self) -> float:
        """Release instant, s from the start of the profile."""
        return self.t_start_s + self.accel_time_s + self.hold_before_s

    @property
    def duration_s(self) -> float:
        """Time until the arm is at rest again, s."""
        return self.t_release_s + self.hold_after_s + self.accel_time_s

    @property
    def alpha(self) -> np.ndarray:
        """(n,) constant acceleration of each joint while it speeds up, rad/s^2."""
        T = self.accel_times_s
        return np.where(T > 0, self.qd_release / np.where(T > 0, T, 1.0), 0.0)

    @property
    def q_start(self) -> np.ndarray:
        """(n,) rest configuration the throw starts from, rad."""
        return self.q_release - self.qd_release * (0.5 * self.accel_times_s + self.hold_before_s)

    @property
    def q_end(self) -> np.ndarray:
        """(n,) rest configuration after the deceleration, rad."""
        return self.q_release + self.qd_release * (0.5 * self.accel_times_s + self.hold_after_s)

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (rad), qd (rad/s), qdd (rad/s^2) at times ``t`` (scalar or (N,)) s; shapes (n,) or (N, n)."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        T = self.accel_times_s[None, :]
        w = self.qd_release[None, :]
        a = self.alpha[None, :]
        tr = self.t_release_s
        t2 = tr - self.hold_before_s  # end of acceleration (common)
        t1 = t2 - T  # start of each joint's acceleration
        t3 = tr + self.hold_after_s  # start of deceleration (common)
        t4 = t3 + T
        q2 = self.q_release[None, :] - w * self.hold_before_s  # at t2
        q1 = q2 - 0.5 * w * T  # rest before
        q3 = self.q_release[None, :] + w * self.hold_after_s  # at t3
        q4 = q3 + 0.5 * w * T  # rest after
        q = np.where(t < t1, q1, q4)
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        acc = (t >= t1) & (t < t2)
        q = np.where(acc, q1 + 0.5 * a * (t - t1) ** 2, q)
        qd = np.where(acc, a * (t - t1), qd)
        qdd = np.where(acc, a, qdd)
        hold = (t >= t2) & (t < t3)
        q = np.where(hold, q2 + w * (t - t2), q)
        qd = np.where(hold, w, qd)
        dec = (t >= t3) & (t < t4)
        q = np.where(dec, q3 + w * (t - t3) - 0.5 * a * (t - t3) ** 2, q)
        qd = np.where(dec, w - a * (t - t3), qd)
        qdd = np.where(dec, -a, qdd)
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


def windup_samples(theta_p: np.ndarray, omega: np.ndarray, alpha: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """The acceleration phase as the report builds it (III.6.2 algorithm with eq. 25), going
    back from the release: starting at ``(theta_p, omega)`` (m,) each, prepend samples

        omega(k-1) = omega(k) - alpha Ts,   theta(k-1) = theta(k) - omega(k) Ts + alpha Ts^2 / 2

    (eq. 25 run backwards, exact for a constant acceleration) until every rate reaches zero;
    a joint whose rate reached zero stays put. ``alpha`` (m,) has the sign of ``omega``.
    Returns ``theta`` (K, m) and ``omega`` (K, m) in time order, ending at the release.
    """
    if not Ts > 0:
        raise ValueError(f"windup_samples: Ts must be > 0 s, got {Ts!r}")
    th = [np.asarray(theta_p, dtype=float)]
    om = [np.asarray(omega, dtype=float)]
    alpha = np.asarray(alpha, dtype=float)
    if np.any(np.sign(alpha) * np.sign(om[0]) < 0) or np.any((alpha == 0) & (om[0] != 0)):
        raise ValueError("windup_samples: alpha must have the sign of omega (and be non-zero where omega is)")
    safe = np.where(alpha != 0, alpha, 1.0)
    steps = int(np.ceil(np.max(np.abs(om[0]) / np.abs(safe)) / Ts + 1e-9)) if np.any(om[0] != 0) else 0
    for _ in range(steps):
        w = om[0]
        moving = w != 0
        w_prev = np.where(moving, w - alpha * Ts, 0.0)
        # a joint that reaches zero within this step only moves until it stops
        stops = moving & ((np.sign(w_prev) * np.sign(w) <= 0) | (np.abs(w_prev) < 1e-12))
        step_th = np.where(stops, 0.5 * w * w / safe, np.where(moving, w * Ts - 0.5 * alpha * Ts**2, 0.0))
        th.insert(0, th[0] - step_th)
        om.insert(0, np.where(stops, 0.0, w_prev))
    return np.array(th), np.array(om)


def trapezoidal_throw(
    spec: RobotSpec,
    q_release: np.ndarray,
    qd_release: np.ndarray,
    config: TossConfig = TossConfig(),
) -> TrapezoidalThrow:
    """The trapezoidal profile through (q_release, qd_release) (III.6.2).

    Each joint accelerates at ``config.accel_scale * qdd_max``, so its acceleration lasts
    ``|qd_i| / (accel_scale qdd_max_i)``. The profile starts ``t_start_s`` late when the
    gripper must be commanded before the motion begins (``gripper_delay_s`` longer than the
    time to the release).
    """
    q_release = np.asarray(q_release, dtype=float)
    qd_release = np.asarray(qd_release, dtype=float)
    if q_release.shape != (spec.n,) or qd_release.shape != (spec.n,):
        raise ValueError(
            f"trapezoidal_throw: q_release and qd_release must have shape ({spec.n},), got {q_release.shape}, {qd_release.shape}"
        )
    T = np.abs(qd_release) / (config.accel_scale * spec.qdd_max)
    lead = float(np.max(T)) + config.hold_before_s
    t_start = max(0.0, config.gripper_delay_s - lead)
    return TrapezoidalThrow(
        q_release=q_release,
        qd_release=qd_release,
        accel_times_s=T,
        hold_before_s=config.hold_before_s,
        hold_after_s=config.hold_after_s,
        t_start_s=t_start,
    )

