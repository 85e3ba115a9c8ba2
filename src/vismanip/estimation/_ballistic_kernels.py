"""Numba kernels of the ball's flight with drag (issue 17's speed stage): the same equations, in
the same order of operations, as the numpy code they replace one call at a time.

- :func:`rk4_drag`: :meth:`vismanip.estimation.ballistics.BallisticModel.propagate`'s RK4 loop
  (``p_dot = v``, ``v_dot = g - k |v| v``) over query times sorted by distance from ``t0``;
- :func:`integrate_nodes`: :func:`vismanip.estimation.flight_sensitivity._integrate_nodes`, the
  RK4 nodes of the flight and its variational equations (the packed blocks ``Y``, ``y`` and
  ``y_dot``, 5 or 8 columns).

The numpy versions stay as the reference (tests/estimation/test_ballistic_kernels.py compares
them); the kernels are ~50x faster on a catching episode's fits and plans.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _acc(vx, vy, vz, gx, gy, gz, k):  # pragma: no cover - compiled
    s = k * math.sqrt(vx * vx + vy * vy + vz * vz)
    return gx - s * vx, gy - s * vy, gz - s * vz


@njit(cache=True, nogil=True)
def rk4_drag(p0, v0, g, k, targets, sign, max_step, P, V):  # pragma: no cover - compiled
    """States at ``targets`` (M,) >= 0, sorted increasing: distances in time from t0 in the
    direction ``sign`` (+1 forward, -1 backward); written to rows of P, V (M, 3)."""
    px, py, pz = p0[0], p0[1], p0[2]
    vx, vy, vz = v0[0], v0[1], v0[2]
    gx, gy, gz = g[0], g[1], g[2]
    t = 0.0
    for i in range(targets.size):
        target = targets[i]
        remaining = target - t
        n = 0
        if remaining > 0:
            n = max(1, int(math.ceil(remaining / max_step - 1e-9)))
        if n > 0:
            h = sign * remaining / n
            hh = 0.5 * h
            h6 = h / 6.0
            for _ in range(n):
                a1x, a1y, a1z = _acc(vx, vy, vz, gx, gy, gz, k)
                v2x, v2y, v2z = vx + hh * a1x, vy + hh * a1y, vz + hh * a1z
                a2x, a2y, a2z = _acc(v2x, v2y, v2z, gx, gy, gz, k)
                v3x, v3y, v3z = vx + hh * a2x, vy + hh * a2y, vz + hh * a2z
                a3x, a3y, a3z = _acc(v3x, v3y, v3z, gx, gy, gz, k)
                v4x, v4y, v4z = vx + h * a3x, vy + h * a3y, vz + h * a3z
                a4x, a4y, a4z = _acc(v4x, v4y, v4z, gx, gy, gz, k)
                px = px + h6 * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
                py = py + h6 * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
                pz = pz + h6 * (vz + 2.0 * v2z + 2.0 * v3z + v4z)
                vx = vx + h6 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
                vy = vy + h6 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
                vz = vz + h6 * (a1z + 2.0 * a2z + 2.0 * a3z + a4z)
        t = target
        P[i, 0], P[i, 1], P[i, 2] = px, py, pz
        V[i, 0], V[i, 1], V[i, 2] = vx, vy, vz


@njit(cache=True, nogil=True)
def _rhs(y, g, k, out):  # pragma: no cover - compiled
    """flight_sensitivity._rhs into ``out`` (3, c)."""
    c = y.shape[1]
    v0, v1, v2 = y[0, 0], y[1, 0], y[2, 0]
    speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if speed > 0.0:
        a = -k * speed
        b = k / speed
        for j in range(c):
            vy = b * (v0 * y[0, j] + v1 * y[1, j] + v2 * y[2, j])
            out[0, j] = a * y[0, j] - v0 * vy
            out[1, j] = a * y[1, j] - v1 * vy
            out[2, j] = a * y[2, j] - v2 * vy
    else:
        out[:, :] = 0.0
    ks = k * speed
    out[0, 0] = g[0] - ks * v0
    out[1, 0] = g[1] - ks * v1
    out[2, 0] = g[2] - ks * v2
    out[0, 4] -= speed * v0
    out[1, 4] -= speed * v1
    out[2, 4] -= speed * v2
    if c > 5:
        out[0, 5] += 1.0
        out[1, 6] += 1.0
        out[2, 7] += 1.0


@njit(cache=True, nogil=True)
def integrate_nodes(v0, g, k, tau_end, n, columns):  # pragma: no cover - compiled
    """``n`` RK4 steps from tau = 0 to ``tau_end``: (tau (n+1,), Y, y, ydot (n+1, 3, columns))."""
    h = tau_end / n
    M = n + 1
    tau = np.linspace(0.0, tau_end, M)
    Ys = np.zeros((M, 3, columns))
    ys = np.zeros((M, 3, columns))
    yds = np.zeros((M, 3, columns))
    Y = np.zeros((3, columns))
    y = np.zeros((3, columns))
    y[0, 0], y[1, 0], y[2, 0] = v0[0], v0[1], v0[2]
    y[0, 1] = 1.0
    y[1, 2] = 1.0
    y[2, 3] = 1.0
    f1 = np.empty((3, columns))
    f2 = np.empty((3, columns))
    f3 = np.empty((3, columns))
    f4 = np.empty((3, columns))
    y2 = np.empty((3, columns))
    y3 = np.empty((3, columns))
    y4 = np.empty((3, columns))
    _rhs(y, g, k, f1)
    ys[0] = y
    yds[0] = f1
    h2, h6 = 0.5 * h, h / 6.0
    for j in range(1, M):
        for a in range(3):
            for b in range(columns):
                y2[a, b] = y[a, b] + h2 * f1[a, b]
        _rhs(y2, g, k, f2)
        for a in range(3):
            for b in range(columns):
                y3[a, b] = y[a, b] + h2 * f2[a, b]
        _rhs(y3, g, k, f3)
        for a in range(3):
            for b in range(columns):
                y4[a, b] = y[a, b] + h * f3[a, b]
        _rhs(y4, g, k, f4)
        for a in range(3):
            for b in range(columns):
                Y[a, b] = Y[a, b] + h6 * (y[a, b] + 2.0 * (y2[a, b] + y3[a, b]) + y4[a, b])
                y[a, b] = y[a, b] + h6 * (f1[a, b] + 2.0 * (f2[a, b] + f3[a, b]) + f4[a, b])
        _rhs(y, g, k, f1)
        Ys[j] = Y
        ys[j] = y
        yds[j] = f1
    return tau, Ys, ys, yds


@njit(cache=True, nogil=True)
def hermite(tau_q, tau, y, yd):  # pragma: no cover - compiled
    """flight_sensitivity._hermite for node blocks y, yd (M, 3, c): (N, 3, c) at ``tau_q`` (N,)."""
    M = tau.size
    N = tau_q.size
    c = y.shape[2]
    out = np.empty((N, 3, c))
    if M == 1:
        for i in range(N):
            out[i] = y[0]
        return out
    h = tau[1] - tau[0]
    for i in range(N):
        s = (tau_q[i] - tau[0]) / h
        j = int(math.floor(s))
        j = min(max(j, 0), M - 2)
        u = s - j
        u2, u3 = u * u, u * u * u
        h00 = 2 * u3 - 3 * u2 + 1
        h10 = (u3 - 2 * u2 + u) * h
        h01 = -2 * u3 + 3 * u2
        h11 = (u3 - u2) * h
        for a in range(3):
            for b in range(c):
                out[i, a, b] = h00 * y[j, a, b] + h10 * yd[j, a, b] + h01 * y[j + 1, a, b] + h11 * yd[j + 1, a, b]
    return out
