"""Joint command filter that keeps a reference trajectory inside the arm's limits.

The runner (like a robot controller's command interface, cf. libfranka's ``limitRate``) turns
each :class:`~vismanip.runtime.JointCommand` into a desired joint velocity at the end of the
control period ``T`` and plans a constant-acceleration segment toward it that never leaves the
limits. Within the period the reference is sampled at the physics rate
(:meth:`JointLimitFilter.sample`).

A (q, qd) command (a sample of a smooth trajectory for the end of the period, as ruckig's
``new_position`` / ``new_velocity``) is followed exactly by the cubic Hermite segment through
both end states when that segment is within all limits (velocity extremum, end accelerations,
its constant jerk, a stoppable end state). Otherwise, and for the other command kinds, the
filter plans a constant-acceleration segment ``q(tau) = q_k + qd_k tau + a tau^2 / 2`` toward
the desired end velocity through the limits below.

Limits, in order of priority (lowest first):

1. velocity: ``|qd| <= qd_max``;
2. jerk: ``|a_k - a_{k-1}| <= jerk_max T``;
3. acceleration: ``|a_k| <= qdd_max``;
4. position: the velocity toward a position limit is bounded so that the joint can still stop
   before the limit at full deceleration. With the trapezoidal update
   ``q_{k+1} = q_k + (qd_k + qd_{k+1}) T / 2`` and ``d`` the distance left, stopping needs
   ``qd^2 / (2 a) + qd T / 2 <= d - qd_k T / 2``, i.e.
   ``qd <= a (-T/2 + sqrt(T^2/4 + 2 (d - qd_k T/2) / a))``.
   When holding this would need more than the acceleration limit (only possible from an
   inconsistent start state) the position limit wins and the event is counted.

Commands: ``qd`` only is a velocity command. ``q`` and ``qd`` is a trajectory sample to reach at
the end of the period (ruckig's ``new_position`` / ``new_velocity``); the filter aims at
``qd`` corrected by the predicted position error. ``q`` only is a set-point approached on the
fastest braking curve that can still stop on it. Neither means "stop".

The limits used are the spec's, shrunk by a margin (``margin`` fraction of velocity,
acceleration and jerk; ``position_margin`` rad inside the position range), so that the tracking
error of the physical arm stays inside the real limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .spec import RobotSpec

__all__ = ["LimitFilterConfig", "ClipCounts", "JointLimitFilter", "TorqueLimitStage", "braking_speed"]


def braking_speed(distance: np.ndarray, v_now: np.ndarray, a: np.ndarray, T: float) -> np.ndarray:
    """The largest end-of-period speed toward a limit ``distance`` away from which the joint can
    still stop at deceleration ``a`` (limit 4 of the module doc, trapezoidal update)."""
    d = np.maximum(distance - v_now * T / 2.0, 0.0)
    return a * (-T / 2.0 + np.sqrt(T * T / 4.0 + 2.0 * d / a))


@dataclass(frozen=True)
class LimitFilterConfig:
    """Margins and gains.

    Attributes
    ----------
    margin : fraction by which velocity, acceleration and jerk limits are reduced.
    position_margin : distance kept from the position limits, rad.
    correction : fraction of the predicted position error of a (q, qd) command corrected per
        period (0-1).
    use_jerk : whether to enforce jerk limits (the spec's jerk_max).
    """

    margin: float = 0.05
    position_margin: float = 0.01
    correction: float = 0.5
    use_jerk: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.margin < 0.5:
            raise ValueError(f"LimitFilterConfig.margin: expected a value in [0, 0.5), got {self.margin!r}")
        if self.position_margin < 0:
            raise ValueError(f"LimitFilterConfig.position_margin: expected >= 0 rad, got {self.position_margin!r}")
        if not 0.0 < self.correction <= 1.0:
            raise ValueError(f"LimitFilterConfig.correction: expected a value in (0, 1], got {self.correction!r}")


@dataclass
class ClipCounts:
    """How many control periods each limit changed the command in."""

    velocity: int = 0
    jerk: int = 0
    acceleration: int = 0
    position: int = 0
    position_over_acceleration: int = 0
    torque: int = 0  # a torque command beyond what the motors give (TorqueLimitStage)
    periods_clipped: int = 0
    periods: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class JointLimitFilter:
    """Plans limit-respecting constant-acceleration segments from commands (see module doc).

    Parameters
    ----------
    spec : the arm; its q/qd/qdd/jerk limits are used.
    period_s : control period T, s.
    config : margins and gains.
    """

    spec: RobotSpec
    period_s: float
    config: LimitFilterConfig = field(default_factory=LimitFilterConfig)

    def __post_init__(self) -> None:
        if not self.period_s > 0:
            raise ValueError(f"JointLimitFilter.period_s: expected > 0 s, got {self.period_s!r}")
        c = self.config
        self.q_lo = self.spec.q_min + c.position_margin
        self.q_hi = self.spec.q_max - c.position_margin
        self.v_max = self.spec.qd_max * (1.0 - c.margin)
        self.a_max = self.spec.qdd_max * (1.0 - c.margin)
        self.j_max = self.spec.jerk_max * (1.0 - c.margin) if c.use_jerk else np.full(self.spec.n, np.inf)
        self.reset(self.spec.q_home)

    def reset(self, q: np.ndarray, qd: np.ndarray | None = None, keep_counts: bool = False) -> None:
        """Start from rest (or ``qd``) at ``q`` (clipped into the margins); the counts start from
        zero unless ``keep_counts`` (the filter following an arm under torque commands)."""
        n = self.spec.n
        self.q = np.clip(np.asarray(q, dtype=float), self.q_lo, self.q_hi)  # at the segment start
        self.qd = np.zeros(n) if qd is None else np.asarray(qd, dtype=float).copy()
        self.a = np.zeros(n)  # acceleration at the start of the current segment
        self.jerk = np.zeros(n)  # constant jerk of the current segment (cubic segments)
        if not keep_counts or not hasattr(self, "counts"):
            self.counts = ClipCounts()
        self._fresh = True  # the first step starts at the reset state itself

    # ------------------------------------------------------------------ sampling
    def sample(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference (q, qd, qdd) at ``tau`` s into the current segment (0 <= tau <= T)."""
        tau = min(max(tau, 0.0), self.period_s)
        a, j = self.a, self.jerk
        q = self.q + self.qd * tau + a * tau * tau / 2.0 + j * tau**3 / 6.0
        return q, self.qd + a * tau + j * tau * tau / 2.0, a + j * tau

    @property
    def q_end(self) -> np.ndarray:
        return self.sample(self.period_s)[0]

    @property
    def qd_end(self) -> np.ndarray:
        return self.sample(self.period_s)[1]

    # ------------------------------------------------------------------ planning
    def advance(self) -> None:
        """Move to the end of the current segment (the start of the next)."""
        q, qd, a = self.sample(self.period_s)
        self.q, self.qd, self.a = np.clip(q, self.q_lo, self.q_hi), qd, a
        self.jerk = np.zeros(self.spec.n)

    def desired_velocity(self, q_cmd: np.ndarray | None, qd_cmd: np.ndarray | None) -> np.ndarray:
        """End-of-period velocity the command asks for (see module doc)."""
        T = self.period_s
        if q_cmd is None:
            return np.zeros(self.spec.n) if qd_cmd is None else np.asarray(qd_cmd, dtype=float)
        q_cmd = np.asarray(q_cmd, dtype=float)
        if qd_cmd is not None:
            qd_cmd = np.asarray(qd_cmd, dtype=float)
            q_pred = self.q + 0.5 * (self.qd + qd_cmd) * T
            return qd_cmd + self.config.correction * 2.0 * (q_cmd - q_pred) / T
        e = q_cmd - self.q
        a = self.a_max
        return np.sign(e) * a * (-T / 2 + np.sqrt(T * T / 4 + 2.0 * np.abs(e) / a))

    def _braking_bound(self, distance: np.ndarray, v_now: np.ndarray) -> np.ndarray:
        return braking_speed(distance, v_now, self.a_max, self.period_s)

    def _try_hermite(self, q1: np.ndarray, v1: np.ndarray) -> bool:
        """Adopt the cubic through (q, qd) now and (q1, v1) at T if it respects every limit."""
        T = self.period_s
        q0, v0 = self.q, self.qd
        a0 = (6.0 * (q1 - q0) - (4.0 * v0 + 2.0 * v1) * T) / T**2
        a1 = (-6.0 * (q1 - q0) + (2.0 * v0 + 4.0 * v1) * T) / T**2
        j = (a1 - a0) / T
        tol = 1e-9
        if np.any(np.abs(a0) > self.a_max + tol) or np.any(np.abs(a1) > self.a_max + tol):
            return False
        if np.any(np.abs(j) > self.j_max + tol):
            return False
        # velocity extremum inside the period, where a0 + j tau = 0
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(np.abs(j) > 1e-12, -a0 / j, 0.0)
        tau = np.clip(tau, 0.0, T)
        v_mid = v0 + a0 * tau + j * tau * tau / 2.0
        if np.any(np.abs(v1) > self.v_max + tol) or np.any(np.abs(v_mid) > self.v_max + tol):
            return False
        # the end state must stay in range and be able to stop before the limits
        if np.any(q1 > self.q_hi) or np.any(q1 < self.q_lo):
            return False
        a = self.a_max
        if np.any(np.maximum(v1, 0.0) ** 2 / (2 * a) > self.q_hi - q1 + tol):
            return False
        if np.any(np.maximum(-v1, 0.0) ** 2 / (2 * a) > q1 - self.q_lo + tol):
            return False
        self.a, self.jerk = a0, j
        return True

    def step(self, q_cmd: np.ndarray | None = None, qd_cmd: np.ndarray | None = None) -> bool:
        """Plan the next segment from the current one's end toward the command.

        Returns True if any limit changed the command.
        """
        if not self._fresh:
            self.advance()
        self._fresh = False
        T = self.period_s
        tol = 1e-9
        c = self.counts
        c.periods += 1
        if q_cmd is not None and qd_cmd is not None:
            q1 = np.asarray(q_cmd, dtype=float)
            v1 = np.asarray(qd_cmd, dtype=float)
            if q1.shape != (self.spec.n,) or v1.shape != (self.spec.n,) or not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))):
                raise ValueError(f"joint command must give {self.spec.n} finite q and qd values, got {q_cmd!r}, {qd_cmd!r}")
            if self._try_hermite(q1, v1):
                return False
        a_prev = self.a  # acceleration at the end of the previous segment
        v_des = self.desired_velocity(q_cmd, qd_cmd)
        if v_des.shape != (self.spec.n,) or not np.all(np.isfinite(v_des)):
            raise ValueError(f"joint command must give {self.spec.n} finite values, got {v_des!r}")
        clipped = False
        v = np.clip(v_des, -self.v_max, self.v_max)
        if np.any(np.abs(v - v_des) > tol):
            c.velocity += 1
            clipped = True
        a_des = (v - self.qd) / T
        a = a_des
        if np.all(np.isfinite(self.j_max)):
            a = np.clip(a, a_prev - self.j_max * T, a_prev + self.j_max * T)
            if np.any(np.abs(a - a_des) > 1e-6):
                c.jerk += 1
                clipped = True
        a_j = a
        a = np.clip(a, -self.a_max, self.a_max)
        if np.any(np.abs(a - a_j) > 1e-6):
            c.acceleration += 1
            clipped = True
        v = self.qd + a * T
        # position limits: braking bound toward each limit
        v_hi = self._braking_bound(self.q_hi - self.q, self.qd)
        v_lo = -self._braking_bound(self.q - self.q_lo, -self.qd)
        v_pos = np.clip(v, v_lo, v_hi)
        if np.any(np.abs(v_pos - v) > tol):
            c.position += 1
            clipped = True
            if np.any(np.abs(v_pos - self.qd) > self.a_max * T + 1e-9):
                c.position_over_acceleration += 1
        self.a = (v_pos - self.qd) / T
        if clipped:
            c.periods_clipped += 1
        return clipped


class TorqueLimitStage:
    """The limit stage of torque commands: the motors as they are.

    Each control period a torque command ``tau`` (N m) is clipped to what the motors can give. A
    servo's torque-speed line: driving in the direction of motion a motor gives at most
    ``torque_max (1 - |qd| / no_load_speed)`` (zero at the no-load speed); braking (torque
    against the motion) it gives up to ``torque_max``. Without a no-load speed in the spec, or
    with ``torque_speed_line=False``, the bound is ``torque_max`` at every speed. Each clip is
    counted in the :class:`ClipCounts` shared with the motion filter, so that a campaign's
    clipped commands count torque commands too.

    Joint speeds and ranges are not shaped here: a real torque interface passes torques through,
    and its controller stops the arm when a joint breaks a limit; in the lab the safety monitor
    (:mod:`vismanip.sim.safety`) does that. (A guard that replaced the torque by the one reaching
    the speed or braking bound, ``M qdd' + b``, was tried and dropped: with the motors saturating
    and the wrists' small inertia it redistributed torque over the coupled joints and made
    overspeeds worse.)

    Parameters
    ----------
    spec : the arm (``torque_max``, ``no_load_speed``).
    counts : where to count (the motion filter's counts).
    torque_speed_line : follow the motors' torque-speed line; False: ``torque_max`` at every speed.
    """

    def __init__(self, spec: RobotSpec, counts: ClipCounts, torque_speed_line: bool = True) -> None:
        self.counts = counts
        self.tau_max = spec.torque_max
        # without the line, the stall torque at every speed (the lab's ideal motor)
        self.w0 = spec.no_load_speed if torque_speed_line else np.full(spec.n, np.inf)

    def motor_bounds(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The torque range ``(lo, hi)`` the motors can give at joint speeds ``qd``."""
        drive = self.tau_max * np.clip(1.0 - np.abs(qd) / self.w0, 0.0, 1.0)
        hi = np.where(qd > 0, drive, self.tau_max)
        lo = np.where(qd < 0, -drive, -self.tau_max)
        return lo, hi

    def limit(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The torque to apply for this period at joint speeds ``qd``; counts a clip."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self.tau_max.shape or not np.all(np.isfinite(tau)):
            raise ValueError(f"torque command must give {len(self.tau_max)} finite values, got {tau!r}")
        c = self.counts
        c.periods += 1
        lo, hi = self.motor_bounds(qd)
        out = np.clip(tau, lo, hi)
        if np.any(out != tau):
            c.torque += 1
            c.periods_clipped += 1
        return out
