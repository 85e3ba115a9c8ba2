"""The ball's flight from a release to the cup, with drag: scoring the entry, shooting the speed.

:func:`flight_to_cup` flies any release state through
:class:`~vismanip.estimation.ballistics.BallisticModel` (quadratic drag) and scores how it
meets the cup's opening; :func:`shoot_speed` finds the release speed along a given direction
whose flight passes through the centre of the opening on its way down (used by
:func:`vismanip.planning.toss.plan_toss_drag`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..estimation.ballistics import BallisticModel

__all__ = ["CupEntry", "flight_to_cup", "shoot_speed"]


# ---------------------------------------------------------------------------- flight and cup
@dataclass(frozen=True)
class CupEntry:
    """How a flight meets the cup.

    ``entered``: the ball's centre crosses the rim plane downwards within ``cup_radius -
    ball_radius`` of the cup axis without coming within a ball radius of the rim circle
    first. ``crossing`` (3,) world point where the centre crosses the rim plane going down
    (NaN if it never does), ``t_crossing_s`` its time after release, ``miss_m`` its horizontal
    distance from the cup axis, ``miss_along_m`` / ``miss_across_m`` that miss along and
    across the horizontal direction of flight (negative along = short), ``rim_clearance_m``
    the smallest distance of the ball's surface to the rim circle until the ball is a radius
    below the rim plane (negative: contact), ``descent_angle_rad`` at the crossing, and
    ``reason`` when not entered.
    """

    entered: bool
    crossing: np.ndarray
    t_crossing_s: float
    miss_m: float
    miss_along_m: float
    miss_across_m: float
    rim_clearance_m: float
    descent_angle_rad: float
    reason: str = ""


def _sampled_flight(
    model: BallisticModel, p0: np.ndarray, v0: np.ndarray, c: np.ndarray, ball_radius_m: float, horizon_s: float, sample_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The flight sampled every ``sample_s`` (times (K,), P (K, 3), V (K, 3)) and the samples
    after which the centre goes down through the rim plane. Integrates a little past the
    drag-free time to the rim plane first (cheaper), then the whole horizon if the ball has
    not come down a radius below the rim by then."""
    g = max(-float(model.gravity[2]), 1e-9)
    disc = v0[2] ** 2 + 2.0 * g * (p0[2] - c[2])
    t_est = (v0[2] + math.sqrt(disc)) / g if disc >= 0 else horizon_s
    for span in sorted({min(horizon_s, 1.5 * max(t_est, 0.0) + 0.2), horizon_s}):
        ts = np.arange(0.0, span + sample_s, sample_s)
        P, V = model.propagate(p0, v0, ts)
        s = P[:, 2] - c[2]
        down = np.where((s[:-1] > 0) & (s[1:] <= 0) & (V[1:, 2] < 0))[0]
        below = np.where(P[:, 2] < c[2] - ball_radius_m)[0]
        if len(down) and np.any(below > down[0]):
            break
    return ts, P, V, down


def _refine_crossing(
    model: BallisticModel, p_i: np.ndarray, v_i: np.ndarray, c: np.ndarray, sample_s: float
) -> tuple[float, np.ndarray, np.ndarray]:
    """The crossing of the rim plane inside one sample, by bisection on the time integrated
    from the sample's state ``(p_i, v_i)``: (time after the sample, position, velocity)."""
    lo, hi = 0.0, sample_s
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        pm, _vm = model.propagate(p_i, v_i, mid)
        if pm[2] - c[2] > 0:
            lo = mid
        else:
            hi = mid
    pc, vc = model.propagate(p_i, v_i, 0.5 * (lo + hi))
    return 0.5 * (lo + hi), pc, vc


def _rim_clearance(P: np.ndarray, i: int, c: np.ndarray, cup_radius_m: float, ball_radius_m: float) -> float:
    """Smallest distance of the ball's surface to the rim circle over the sampled flight ``P``
    (K, 3) until a radius below the rim plane (after the crossing sample ``i``), m."""
    upto = np.where(P[:, 2] < c[2] - ball_radius_m)[0]
    last = int(upto[upto > i][0]) if np.any(upto > i) else len(P) - 1
    rho = np.linalg.norm(P[: last + 1, :2] - c[:2], axis=1)
    dist = np.sqrt((rho - cup_radius_m) ** 2 + (P[: last + 1, 2] - c[2]) ** 2)
    return float(np.min(dist) - ball_radius_m)


def flight_to_cup(
    model: BallisticModel,
    p0: np.ndarray,
    v0: np.ndarray,
    cup_center: np.ndarray,
    cup_radius_m: float = 0.045,
    ball_radius_m: float = 0.02,
    horizon_s: float = 3.0,
    sample_s: float = 0.002,
) -> CupEntry:
    """Fly the ball from (p0, v0) (world, m and m/s, z up) and score its entry into the cup
    whose opening (rim circle) is centred at ``cup_center`` (3,) m with radius ``cup_radius_m``."""
    p0 = np.asarray(p0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    c = np.asarray(cup_center, dtype=float)
    for name, vec in (("p0", p0), ("v0", v0), ("cup_center", c)):
        if vec.shape != (3,):
            raise ValueError(f"flight_to_cup: {name} must have shape (3,), got {vec.shape}")
    ts, P, V, down = _sampled_flight(model, p0, v0, c, ball_radius_m, horizon_s, sample_s)
    nan3 = np.full(3, np.nan)
    h = v0[:2] / max(np.linalg.norm(v0[:2]), 1e-12)
    if len(down) == 0:
        return CupEntry(
            entered=False,
            crossing=nan3,
            t_crossing_s=math.nan,
            miss_m=math.inf,
            miss_along_m=math.nan,
            miss_across_m=math.nan,
            rim_clearance_m=math.nan,
            descent_angle_rad=math.nan,
            reason="the ball never comes down through the rim plane",
        )
    i = int(down[0])
    dt, pc, vc = _refine_crossing(model, P[i], V[i], c, sample_s)
    t_c = float(ts[i] + dt)
    d = pc[:2] - c[:2]
    miss = float(np.linalg.norm(d))
    along = float(d @ h)
    across = float(h[0] * d[1] - h[1] * d[0])
    clearance = _rim_clearance(P, i, c, cup_radius_m, ball_radius_m)
    descent = float(math.atan2(-vc[2], np.linalg.norm(vc[:2])))
    inside = miss <= cup_radius_m - ball_radius_m
    entered = bool(inside and clearance > 0)
    reason = ""
    if clearance <= 0:
        reason = f"touches the rim (clearance {clearance * 1000:.1f} mm)"
    elif not inside:
        reason = f"crosses the rim plane {miss * 1000:.1f} mm from the axis (opening allows {(cup_radius_m - ball_radius_m) * 1000:.1f} mm)"
    return CupEntry(
        entered=entered,
        crossing=pc,
        t_crossing_s=t_c,
        miss_m=miss,
        miss_along_m=along,
        miss_across_m=across,
        rim_clearance_m=clearance,
        descent_angle_rad=descent,
        reason=reason,
    )


def shoot_speed(
    model: BallisticModel, p0: np.ndarray, d: np.ndarray, target: np.ndarray, s_guess: float, s_max: float
) -> tuple[float, str]:
    """Release speed s along unit direction d (3,) so that the ball's descending crossing of
    the target's height is at the target (3,); returns (s, "") or (nan, reason)."""
    h = (target[:2] - p0[:2]) / np.linalg.norm(target[:2] - p0[:2])
    dist = float(np.linalg.norm(target[:2] - p0[:2]))
    g = -float(model.gravity[2])

    def miss(s: float) -> float:
        v0 = s * d
        # time to come back down through the target height, drag-free estimate for the horizon
        disc = v0[2] ** 2 + 2 * g * (p0[2] - target[2])
        if disc < 0:
            return -dist  # never gets high enough: as short as possible
        t_est = (v0[2] + math.sqrt(disc)) / g
        ts = np.linspace(0.0, 1.5 * t_est + 0.05, 80)
        P, V = model.propagate(p0, v0, ts)
        z = P[:, 2] - target[2]
        idx = np.where((z[:-1] > 0) & (z[1:] <= 0))[0]
        if len(idx) == 0:
            return -dist
        i = int(idx[0])
        # refine with one short integration from the bracketing sample (secant on z)
        tl, th_ = 0.0, ts[i + 1] - ts[i]
        for _ in range(20):
            tm = tl + (th_ - tl) * 0.5
            pm, _ = model.propagate(P[i], V[i], tm)
            if pm[2] - target[2] > 0:
                tl = tm
            else:
                th_ = tm
        pc, _ = model.propagate(P[i], V[i], 0.5 * (tl + th_))
        return float((pc[:2] - p0[:2]) @ h - dist)

    lo, hi = 0.5 * s_guess, s_guess
    m_hi = miss(hi)
    while m_hi < 0:
        lo = hi
        hi *= 1.15
        if hi > s_max:
            m_top = miss(s_max)
            if m_top < 0:
                return math.nan, f"cup too far with drag: even {s_max:.2f} m/s falls {-m_top * 1000:.0f} mm short"
            hi = s_max
            m_hi = m_top
            break
        m_hi = miss(hi)
    if miss(lo) > 0:
        lo = 0.05 * s_guess
        m_lo = miss(lo)
        if m_lo > 0:  # no bracket: brentq would raise
            return math.nan, f"cup too near along this direction: even {lo:.2f} m/s lands {m_lo * 1000:.0f} mm beyond it"
    s = scipy.optimize.brentq(miss, lo, hi, xtol=1e-6)
    return float(s), ""

