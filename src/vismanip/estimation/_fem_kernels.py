"""Numba kernels of :mod:`vismanip.estimation.fem`: the same equations as its numpy code, one
element at a time in compiled loops (issue 14's speed stage).

The numpy path evaluates ``R_e`` by a batched 3 x 3 SVD and ``R_e K_e R_e^T`` by ``einsum``; on
~3,000 tetrahedra these take ~11 ms and ~7 ms a step. Here one loop over the elements computes,
for each: ``F = D_s D_m^-1``; its polar rotation by Higham's scaled Newton iteration
``X <- (gamma X + X^-T / gamma) / 2`` (Higham 1986, "Computing the polar decomposition with
applications", with its Frobenius-norm scaling), which for ``det F > 0``
converges to the same ``U V^T`` as the SVD, and the SVD with the reflection fix of
:func:`vismanip.estimation.fem.polar_rotations` where ``det F <= 0``; the co-rotated force
``R_e K_e (R_e^T x - x_0)`` (Müller & Gross 2004) summed into the nodes; and the blocks
``R_e K_ij R_e^T`` added into the CSR data of the assembled matrix at precomputed
positions. Imported only when Numba is installed (``CorotationalFem(backend="numba")``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True, error_model="numpy")
def _polar_newton(F, R, C):
    det = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]) - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
           + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
    nF = 0.0
    for a in range(3):
        for b in range(3):
            nF += F[a, b] * F[a, b]
    if det <= 1e-9 * nF ** 1.5:  # inverted, flat or nearly so: the SVD with the reflection fix
        U, s, Vt = np.linalg.svd(F)
        Rt = U @ Vt
        d = (Rt[0, 0] * (Rt[1, 1] * Rt[2, 2] - Rt[1, 2] * Rt[2, 1]) - Rt[0, 1] * (Rt[1, 0] * Rt[2, 2] - Rt[1, 2] * Rt[2, 0])
             + Rt[0, 2] * (Rt[1, 0] * Rt[2, 1] - Rt[1, 1] * Rt[2, 0]))
        if d < 0:
            for a in range(3):
                U[a, 2] = -U[a, 2]
            Rt = U @ Vt
        R[:, :] = Rt
        return
    X = R  # iterate in place in the output
    for a in range(3):
        for b in range(3):
            X[a, b] = F[a, b]
    for _ in range(30):
        # cofactor matrix: X^-T = cof(X) / det(X)
        C[0, 0] = X[1, 1] * X[2, 2] - X[1, 2] * X[2, 1]
        C[0, 1] = X[1, 2] * X[2, 0] - X[1, 0] * X[2, 2]
        C[0, 2] = X[1, 0] * X[2, 1] - X[1, 1] * X[2, 0]
        C[1, 0] = X[0, 2] * X[2, 1] - X[0, 1] * X[2, 2]
        C[1, 1] = X[0, 0] * X[2, 2] - X[0, 2] * X[2, 0]
        C[1, 2] = X[0, 1] * X[2, 0] - X[0, 0] * X[2, 1]
        C[2, 0] = X[0, 1] * X[1, 2] - X[0, 2] * X[1, 1]
        C[2, 1] = X[0, 2] * X[1, 0] - X[0, 0] * X[1, 2]
        C[2, 2] = X[0, 0] * X[1, 1] - X[0, 1] * X[1, 0]
        d = X[0, 0] * C[0, 0] + X[0, 1] * C[0, 1] + X[0, 2] * C[0, 2]
        nX = 0.0
        nC = 0.0
        for a in range(3):
            for b in range(3):
                nX += X[a, b] * X[a, b]
                nC += C[a, b] * C[a, b]
        # gamma = sqrt(||X^-1||_F / ||X||_F), ||X^-1||_F = ||cof X||_F / |det X|
        gamma = (np.sqrt(nC) / abs(d) / np.sqrt(nX)) ** 0.5
        change = 0.0
        for a in range(3):
            for b in range(3):
                new = 0.5 * (gamma * X[a, b] + C[a, b] / (d * gamma))
                change += (new - X[a, b]) ** 2
                X[a, b] = new
        if change < 1e-20 * nX:  # quadratic convergence: the next change would be below 1e-20
            break


@njit(cache=True, fastmath=True, error_model="numpy")
def corotational_pass(x, tets, X_e, Dm_inv, K_e, pos, c_blocks, R_out, f_out, data_out):
    """For every element: ``R_e`` into ``R_out`` (M, 3, 3), ``R_e K_e (R_e^T x_e - X_e)``
    added into ``f_out`` (3N,), and ``c_blocks * R_e K_ij R_e^T`` added into ``data_out`` at
    ``pos`` (M, 144) (``c_blocks = 0`` skips the matrix)."""
    M = tets.shape[0]
    F = np.empty((3, 3))
    Ds = np.empty((3, 3))
    R = np.empty((3, 3))
    u = np.empty(12)
    g = np.empty(12)
    RK = np.empty((3, 3))
    C = np.empty((3, 3))
    for m in range(M):
        i0 = tets[m, 0]
        for c in range(3):
            for a in range(3):
                Ds[a, c] = x[tets[m, c + 1], a] - x[i0, a]
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += Ds[a, c] * Dm_inv[m, c, b]
                F[a, b] = s
        _polar_newton(F, R, C)
        R_out[m] = R
        # u = R^T x_hat - x_hat_0
        for i in range(4):
            n = tets[m, i]
            for a in range(3):
                u[3 * i + a] = R[0, a] * x[n, 0] + R[1, a] * x[n, 1] + R[2, a] * x[n, 2] - X_e[m, i, a]
        for r in range(12):
            s = 0.0
            for c in range(12):
                s += K_e[m, r, c] * u[c]
            g[r] = s
        for i in range(4):
            n = tets[m, i]
            for a in range(3):
                f_out[3 * n + a] += R[a, 0] * g[3 * i] + R[a, 1] * g[3 * i + 1] + R[a, 2] * g[3 * i + 2]
        if c_blocks == 0.0:
            continue
        for i in range(4):
            for j in range(i, 4):  # K_e is symmetric: block (j, i) is block (i, j) transposed
                # RK = R K_ij, then (R K_ij) R^T
                for a in range(3):
                    for c in range(3):
                        RK[a, c] = (R[a, 0] * K_e[m, 3 * i, 3 * j + c] + R[a, 1] * K_e[m, 3 * i + 1, 3 * j + c]
                                    + R[a, 2] * K_e[m, 3 * i + 2, 3 * j + c])
                for a in range(3):
                    for d in range(3):
                        val = c_blocks * (RK[a, 0] * R[d, 0] + RK[a, 1] * R[d, 1] + RK[a, 2] * R[d, 2])
                        data_out[pos[m, (3 * i + a) * 12 + 3 * j + d]] += val
                        if j != i:
                            data_out[pos[m, (3 * j + d) * 12 + 3 * i + a]] += val
