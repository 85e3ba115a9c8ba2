"""Launch velocity for a throw that reaches a point at a given time, with drag (shooting).

Given the launch point ``p_l``, the arrival point ``p_a`` and the flight time ``T``, find ``v0``
with ``p(T; p_l, v0) = p_a`` under :class:`~vismanip.estimation.ballistics.BallisticModel`.
The drag-free solution ``v0 = (p_a - p_l - g T^2 / 2) / T`` starts a Newton iteration whose
3x3 Jacobian ``d p(T) / d v0`` is taken by central differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..estimation.ballistics import BallisticModel

__all__ = ["LaunchSolution", "solve_launch_velocity"]


@dataclass(frozen=True)
class LaunchSolution:
    """Result of :func:`solve_launch_velocity`.

    ``v0`` (3,) m/s; ``miss_m`` the remaining distance from the arrival point at ``T``;
    ``iterations``; ``success`` when ``miss_m <= tol_m``; ``reason`` otherwise.
    """

    v0: np.ndarray
    miss_m: float
    iterations: int
    success: bool
    reason: str = ""


def solve_launch_velocity(
    model: BallisticModel,
    p_launch: np.ndarray,
    p_arrival: np.ndarray,
    flight_time_s: float,
    tol_m: float = 1e-6,
    max_iterations: int = 20,
) -> LaunchSolution:
    """Solve for the launch velocity (see module doc).

    Parameters
    ----------
    model : flight model (gravity, drag constant).
    p_launch, p_arrival : (3,) world points, m.
    flight_time_s : time from launch to arrival, s (> 0).
    tol_m : accepted miss distance at the arrival time, m.

    Examples
    --------
    Two metres along x in one second: drag-free the answer is the closed form, with drag
    (``k = 0.1`` 1/m) the ball must leave faster and higher:

    >>> solve_launch_velocity(BallisticModel(drag_k=0.0), np.zeros(3), [2.0, 0.0, 0.0], 1.0).v0.tolist()
    [2.0, 0.0, 4.905]
    >>> sol = solve_launch_velocity(BallisticModel(drag_k=0.1), np.zeros(3), [2.0, 0.0, 0.0], 1.0)
    >>> sol.success, (np.round(sol.v0, 3) + 0.0).tolist()
    (True, [2.362, 0.0, 5.279])
    """
    if not flight_time_s > 0:
        raise ValueError(f"solve_launch_velocity: flight_time_s must be > 0 s, got {flight_time_s!r}")
    p_l = np.asarray(p_launch, dtype=float)
    p_a = np.asarray(p_arrival, dtype=float)
    T = float(flight_time_s)
    g = np.asarray(model.gravity, dtype=float)
    v = (p_a - p_l - 0.5 * g * T**2) / T

    def miss(v0: np.ndarray) -> np.ndarray:
        return model.positions(p_l, v0, np.array([T]))[0] - p_a

    r = miss(v)
    it = 0
    for it in range(1, max_iterations + 1):
        if np.linalg.norm(r) <= tol_m:
            break
        J = np.empty((3, 3))
        h = 1e-4
        for j in range(3):
            dv = np.zeros(3)
            dv[j] = h
            J[:, j] = (miss(v + dv) - miss(v - dv)) / (2 * h)
        v = v - np.linalg.solve(J, r)
        r = miss(v)
    err = float(np.linalg.norm(r))
    ok = err <= tol_m
    return LaunchSolution(
        v0=v,
        miss_m=err,
        iterations=it,
        success=ok,
        reason="" if ok else f"did not converge: miss {err:.2e} m after {it} iterations",
    )
