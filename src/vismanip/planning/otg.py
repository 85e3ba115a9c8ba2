"""Online trajectory generation with ruckig: time-optimal, jerk-limited joint motions.

Thin, typed wrappers around ``ruckig`` (Berscheid & Kroeger, RSS 2021): :func:`time_to_state`
computes the minimum time from the current joint state to a target position and velocity
within the arm's limits; :class:`OnlineTrajectory` advances a synchronised trajectory one
control period at a time, re-targeted whenever the target changes, optionally arriving exactly
at a requested time (``minimum_duration``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ruckig

from ..robot.spec import RobotSpec

__all__ = ["OTGLimits", "time_to_state", "OnlineTrajectory", "OTGResult"]


@dataclass(frozen=True)
class OTGLimits:
    """Joint limits used by the generator (arrays (n,)): velocity, acceleration, jerk."""

    qd_max: np.ndarray
    qdd_max: np.ndarray
    jerk_max: np.ndarray

    @classmethod
    def from_spec(cls, spec: RobotSpec, scale: float = 0.9, jerk_default: float = 5000.0) -> OTGLimits:
        jerk = spec.jerk_max.copy()
        jerk[~np.isfinite(jerk)] = jerk_default
        return cls(spec.qd_max * scale, spec.qdd_max * scale, jerk * scale)


@dataclass(frozen=True)
class OTGResult:
    """Minimum-time solution: ``duration_s`` (inf if none), ``success``, ``reason``, and the
    per-joint position extremes reached on the way (``q_lo``, ``q_hi``)."""

    duration_s: float
    success: bool
    reason: str
    q_lo: np.ndarray | None = None
    q_hi: np.ndarray | None = None


def _input(n, q, qd, qdd, q_t, qd_t, limits: OTGLimits, min_duration: float | None):
    inp = ruckig.InputParameter(n)
    inp.current_position = list(map(float, q))
    inp.current_velocity = list(map(float, qd))
    inp.current_acceleration = list(map(float, qdd))
    inp.target_position = list(map(float, q_t))
    inp.target_velocity = list(map(float, qd_t))
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = list(map(float, limits.qd_max))
    inp.max_acceleration = list(map(float, limits.qdd_max))
    inp.max_jerk = list(map(float, limits.jerk_max))
    if min_duration is not None and min_duration > 0:
        inp.minimum_duration = float(min_duration)
    return inp


def time_to_state(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    q_target: np.ndarray,
    qd_target: np.ndarray,
    limits: OTGLimits,
    q_min: np.ndarray | None = None,
    q_max: np.ndarray | None = None,
) -> OTGResult:
    """Minimum synchronised time (s) from (q, qd, qdd) to (q_target, qd_target) at rest
    acceleration, and whether the motion stays within [q_min, q_max]."""
    n = len(q)
    if np.any(np.abs(qd_target) > limits.qd_max + 1e-12):
        return OTGResult(duration_s=np.inf, success=False, reason="target velocity over the limit")
    inp = _input(n, q, qd, qdd, q_target, qd_target, limits, None)
    otg = ruckig.Ruckig(n)
    traj = ruckig.Trajectory(n)
    try:
        res = otg.calculate(inp, traj)
    except (RuntimeError, ruckig.RuckigError) as exc:  # ruckig raises on invalid input
        return OTGResult(duration_s=np.inf, success=False, reason=f"ruckig: {exc}")
    if res not in (ruckig.Result.Working, ruckig.Result.Finished):
        return OTGResult(duration_s=np.inf, success=False, reason=f"ruckig: {res}")
    ext = traj.position_extrema
    lo = np.array([e.min for e in ext])
    hi = np.array([e.max for e in ext])
    if q_min is not None and np.any(lo < q_min):
        return OTGResult(
            duration_s=traj.duration,
            success=False,
            reason="path leaves the joint range",
            q_lo=lo,
            q_hi=hi,
        )
    if q_max is not None and np.any(hi > q_max):
        return OTGResult(
            duration_s=traj.duration,
            success=False,
            reason="path leaves the joint range",
            q_lo=lo,
            q_hi=hi,
        )
    return OTGResult(duration_s=float(traj.duration), success=True, reason="ok", q_lo=lo, q_hi=hi)


class OnlineTrajectory:
    """Streams a jerk-limited trajectory toward a (changing) target, one period at a time.

    Parameters
    ----------
    n : number of joints.
    period_s : control period, s.
    limits : velocity, acceleration and jerk limits.
    """

    def __init__(self, n: int, period_s: float, limits: OTGLimits) -> None:
        self.n = n
        self.period_s = period_s
        self.limits = limits
        self._otg = ruckig.Ruckig(n, period_s)
        self._out = ruckig.OutputParameter(n)
        # one input, its constant limits set once: building it anew cost ~20 us a period
        self._inp = _input(n, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), limits, None)
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.qdd = np.zeros(n)

    def reset(self, q: np.ndarray, qd: np.ndarray | None = None, qdd: np.ndarray | None = None) -> None:
        self.q = np.asarray(q, dtype=float).copy()
        self.qd = np.zeros(self.n) if qd is None else np.asarray(qd, dtype=float).copy()
        self.qdd = np.zeros(self.n) if qdd is None else np.asarray(qdd, dtype=float).copy()
        self._otg.reset()

    def step(self, q_target: np.ndarray, qd_target: np.ndarray, arrive_in_s: float | None = None) -> bool:
        """Advance one period toward the target; ``arrive_in_s`` asks for arrival no earlier
        than that (ruckig's minimum duration). Returns False if ruckig failed (state kept)."""
        inp = self._inp
        inp.current_position = self.q.tolist()
        inp.current_velocity = self.qd.tolist()
        inp.current_acceleration = self.qdd.tolist()
        inp.target_position = np.asarray(q_target, dtype=float).tolist()
        inp.target_velocity = np.clip(qd_target, -self.limits.qd_max, self.limits.qd_max).astype(float).tolist()
        inp.minimum_duration = float(arrive_in_s) if arrive_in_s is not None and arrive_in_s > 0 else None
        try:
            res = self._otg.update(inp, self._out)
        except (RuntimeError, ruckig.RuckigError):
            # e.g. no profile of exactly the requested duration: the caller falls back
            self._otg.reset()
            return False
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            return False
        self.q = np.array(self._out.new_position)
        self.qd = np.array(self._out.new_velocity)
        self.qdd = np.array(self._out.new_acceleration)
        return True
