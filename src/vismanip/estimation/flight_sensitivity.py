"""Ball flight with its sensitivities to the initial state, the drag constant and gravity.

The nonlinear refinement of the lecture (000, "Trajectory Estimation", slide 17/54) fits
``(p0, p0_dot)`` of the drag model

    p_ddot = g - k |p_dot| p_dot,     k = rho_a c_w A / (2 m_b),  A = pi (d_b / 2)^2

(slide 17/54 writes the factor with the ball diameter ``d_b``; k as in
:func:`~vismanip.estimation.ballistics.drag_constant` and FACTS.md)

to the image measurements, so it needs the positions ``p(t_k)`` *and* their derivatives
``dp(t_k) / d(p0, v0, k)`` many times per frame. :class:`~vismanip.estimation.ballistics.BallisticModel`
integrates the flight at 1 ms steps in a Python loop, which is accurate but far too slow for
that, and gives no derivatives. Here the flight and its variational equations

    d/dt dp/dθ = dv/dθ
    d/dt dv/dθ = A(v) dv/dθ + da/dk e_k^T,   A(v) = -k (|v| I + v v^T / |v|),  da/dk = -|v| v

(θ = (p0, v0, k); ``dp/dp0 = I`` and ``dv/dp0 = 0`` hold exactly since the acceleration does not
depend on the position; with ``need_g`` also θ's gravity vector g, whose block obeys
``d/dt dv/dg = A(v) dv/dg + I``) are integrated with classical RK4 on a coarse grid of nodes (``step_s``,
25 ms by default) and evaluated at the query times by cubic Hermite interpolation between the
nodes, which uses the derivatives at both ends (positions from velocities, velocities from
accelerations, sensitivities likewise). Gravity alone gives a quadratic, which RK4 and the
cubic Hermite reproduce exactly; only the small drag part carries a discretisation error. Against
``BallisticModel.propagate`` at 0.2 ms steps (tests/estimation/test_flight_sensitivity.py), with
the default 25 ms nodes: about 6e-9 m over a 1.8 s tennis-ball flight (k = 0.02 1/m) and 1.3e-7 m
for a table-tennis ball (k = 0.12 1/m); about 1.2 ms for a 0.9 s flight with all sensitivities.
With ``k = 0`` and no derivative with respect to ``k`` the closed-form parabola is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ballistics import _kernels  # the Numba kernels, or None (ballistics.USE_KERNELS)

__all__ = ["FlightSensitivity", "propagate_with_sensitivity"]


@dataclass(frozen=True)
class FlightSensitivity:
    """Flight states and their derivatives at query times.

    Attributes
    ----------
    p : (N, 3) world positions at the query times, m.
    v : (N, 3) world velocities, m/s.
    dp : (N, 3, 7) derivatives of ``p`` with respect to ``θ = (p0 (3), v0 (3), k)``: m/m,
        m/(m/s) = s, m/(1/m) = m^2; (N, 3, 10) with ``need_g``: then also the gravity
        vector's 3 components, m/(m/s^2) = s^2.
    dv : (N, 3, 7) (or (N, 3, 10)) derivatives of ``v`` with respect to ``θ``.
    """

    p: np.ndarray
    v: np.ndarray
    dp: np.ndarray
    dv: np.ndarray


def _rhs(y: np.ndarray, g: np.ndarray, k: float) -> np.ndarray:
    """Time derivative of the packed velocity block ``y = [v | dv/dv0 | dv/dk]`` (3, 5), or
    ``[v | dv/dv0 | dv/dk | dv/dg]`` (3, 8).

    Column 0: ``a = g - k |v| v``; columns 1-4: ``A(v) S + da/dk e_k^T`` with
    ``A(v) S = -k (|v| S + v (v^T S) / |v|)``; columns 5-7: ``A(v) S + I`` (da/dg = I).
    """
    v = y[:, 0]
    speed = math.sqrt(float(v @ v))
    if speed > 0.0:
        out = (-k * speed) * y - v[:, None] * ((k / speed) * (v @ y))
    else:
        out = np.zeros_like(y)
    out[:, 0] = g - (k * speed) * v
    out[:, 4] -= speed * v
    if y.shape[1] > 5:
        out[:, 5:8] += np.eye(3)
    return out


def _integrate_nodes(
    v0: np.ndarray, g: np.ndarray, k: float, tau_end: float, step_s: float, columns: int = 5
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 nodes from tau = 0 to ``tau_end`` (either sign).

    The state is packed in two (3, 5) blocks: ``Y = [p - p0 | d(p)/d(v0) | d(p)/dk]`` and
    ``y = [v | d(v)/d(v0) | d(v)/dk]``, with ``dY/dt = y`` and ``dy/dt = _rhs(y)``;
    ``columns = 8`` appends the derivatives with respect to g.

    Returns (tau (M,), Y (M, 3, c), y (M, 3, c), ydot (M, 3, c)), nodes ordered by increasing |tau|.
    """
    n = max(1, math.ceil(abs(tau_end) / step_s - 1e-9))
    kern = _kernels()
    if kern is not None:  # the same RK4 in a compiled loop (estimation/_ballistic_kernels.py)
        return kern.integrate_nodes(np.ascontiguousarray(v0, dtype=float), np.ascontiguousarray(g, dtype=float), float(k),
                                    float(tau_end), int(n), int(columns))
    return _integrate_nodes_numpy(v0, g, k, tau_end, n, columns)


def _integrate_nodes_numpy(v0, g, k, tau_end, n, columns):
    """The numpy reference of :func:`_integrate_nodes` (``n`` RK4 steps)."""
    h = tau_end / n
    M = n + 1
    tau = np.linspace(0.0, tau_end, M)
    Ys = np.zeros((M, 3, columns))
    ys = np.zeros((M, 3, columns))
    yds = np.zeros((M, 3, columns))
    Y = np.zeros((3, columns))
    y = np.zeros((3, columns))
    y[:, 0] = v0
    y[:, 1:4] = np.eye(3)
    f1 = _rhs(y, g, k)
    ys[0], yds[0] = y, f1
    h2, h6 = 0.5 * h, h / 6.0
    for j in range(1, M):
        # classical RK4; Y is driven by y only, so its stages are the y stages
        y2 = y + h2 * f1
        f2 = _rhs(y2, g, k)
        y3 = y + h2 * f2
        f3 = _rhs(y3, g, k)
        y4 = y + h * f3
        f4 = _rhs(y4, g, k)
        Y = Y + h6 * (y + 2.0 * (y2 + y3) + y4)
        y = y + h6 * (f1 + 2.0 * (f2 + f3) + f4)
        f1 = _rhs(y, g, k)
        Ys[j], ys[j], yds[j] = Y, y, f1
    return tau, Ys, ys, yds


def _hermite(tau_q: np.ndarray, tau: np.ndarray, y: np.ndarray, yd: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of node values ``y`` (M, ...) with slopes ``yd`` at ``tau_q``.

    ``tau`` is monotonic (increasing or decreasing) with equal spacing.
    """
    kern = _kernels()
    if kern is not None and y.ndim == 3:  # the same interpolation compiled (estimation/_ballistic_kernels.py)
        return kern.hermite(np.ascontiguousarray(tau_q, dtype=float), np.ascontiguousarray(tau, dtype=float),
                            np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(yd, dtype=float))
    M = len(tau)
    if M == 1:
        return np.broadcast_to(y[0], (len(tau_q),) + y.shape[1:]).copy()
    h = tau[1] - tau[0]
    s = (tau_q - tau[0]) / h
    j = np.clip(np.floor(s).astype(int), 0, M - 2)
    u = s - j
    u2, u3 = u * u, u * u * u
    h00 = 2 * u3 - 3 * u2 + 1
    h10 = u3 - 2 * u2 + u
    h01 = -2 * u3 + 3 * u2
    h11 = u3 - u2
    shape = (-1,) + (1,) * (y.ndim - 1)
    return (
        h00.reshape(shape) * y[j]
        + (h10 * h).reshape(shape) * yd[j]
        + h01.reshape(shape) * y[j + 1]
        + (h11 * h).reshape(shape) * yd[j + 1]
    )


def propagate_with_sensitivity(
    p0: np.ndarray,
    v0: np.ndarray,
    drag_k: float,
    gravity: np.ndarray,
    times_s: np.ndarray,
    t0_s: float = 0.0,
    *,
    step_s: float = 0.025,
    need_k: bool = True,
    need_g: bool = False,
) -> FlightSensitivity:
    """Positions, velocities and their derivatives w.r.t. ``(p0, v0, k)`` (and with ``need_g``
    the gravity vector) at ``times_s``.

    Parameters
    ----------
    p0, v0 : (3,) world position (m) and velocity (m/s) of the ball at ``t0_s``.
    drag_k : drag constant k (1/m), any sign is integrated (a fit may step through k < 0).
    gravity : (3,) world gravity, m/s^2.
    times_s : (N,) query times, s, in any order, before or after ``t0_s``.
    t0_s : time of the initial state, s.
    step_s : largest RK4 step between interpolation nodes, s.
    need_k : when False and ``drag_k == 0`` the closed-form parabola is used and the
        k-derivative is left at zero.
    need_g : also the derivatives with respect to the 3 components of ``gravity`` (columns
        7-9 of ``dp`` and ``dv``).

    Returns
    -------
    FlightSensitivity
    """
    p0 = np.asarray(p0, dtype=float).reshape(3)
    v0 = np.asarray(v0, dtype=float).reshape(3)
    g = np.asarray(gravity, dtype=float).reshape(3)
    tau_q = np.atleast_1d(np.asarray(times_s, dtype=float)) - float(t0_s)
    if not step_s > 0:
        raise ValueError(f"propagate_with_sensitivity: step_s must be > 0 s, got {step_s!r}")
    N = len(tau_q)
    P = np.empty((N, 3))
    V = np.empty((N, 3))
    n_theta = 10 if need_g else 7
    dP = np.zeros((N, 3, n_theta))
    dV = np.zeros((N, 3, n_theta))
    dP[:, :, :3] = np.eye(3)
    if drag_k == 0.0 and not need_k:
        # closed form: p = p0 + v0 tau + g tau^2 / 2 (slide 16/54)
        P[:] = p0 + np.outer(tau_q, v0) + 0.5 * np.outer(tau_q**2, g)
        V[:] = v0 + np.outer(tau_q, g)
        dP[:, :, 3:6] = tau_q[:, None, None] * np.eye(3)
        dV[:, :, 3:6] = np.eye(3)
        if need_g:
            dP[:, :, 7:10] = 0.5 * tau_q[:, None, None] ** 2 * np.eye(3)
            dV[:, :, 7:10] = tau_q[:, None, None] * np.eye(3)
        return FlightSensitivity(p=P, v=V, dp=dP, dv=dV)
    for sign in (1.0, -1.0):
        idx = np.where(tau_q >= 0.0)[0] if sign > 0 else np.where(tau_q < 0.0)[0]
        if len(idx) == 0:
            continue
        tq = tau_q[idx]
        tau_end = float(tq.max()) if sign > 0 else float(tq.min())
        if tau_end == 0.0:
            P[idx], V[idx] = p0, v0
            dP[idx, :, 3:6] = 0.0
            dV[idx, :, 3:6] = np.eye(3)
            continue
        tau, Yn, yn, ydn = _integrate_nodes(v0, g, float(drag_k), tau_end, step_s, n_theta - 2)
        Yq = _hermite(tq, tau, Yn, yn)
        yq = _hermite(tq, tau, yn, ydn)
        P[idx] = p0 + Yq[:, :, 0]
        V[idx] = yq[:, :, 0]
        dP[idx, :, 3:] = Yq[:, :, 1:]
        dV[idx, :, 3:] = yq[:, :, 1:]
    return FlightSensitivity(p=P, v=V, dp=dP, dv=dV)
