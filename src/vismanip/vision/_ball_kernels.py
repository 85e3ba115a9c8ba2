"""Numba kernels of :mod:`vismanip.vision.ball_detector` (issue 17's speed stage): the outline's
crack points with their sub-pixel shift, the robust cone fit's re-weighting loop and the
outline's angular coverage, each the same computation as the numpy code it replaces (which
stays, as the reference: ``ball_detector.USE_KERNELS``; tests/vision/test_ball_kernels.py). On a
windowed frame of the catching lab (~300 outline points) the numpy versions spend most of their
~2 ms in the overhead of ~200 small array operations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# fit statuses
OK, SINGULAR, DEGENERATE, REJECTED = 0, 1, 2, 3


@njit(cache=True, nogil=True)
def crack_points(mask, u0, v0, W, H, rgb, use_rgb, min_contrast):  # pragma: no cover - compiled
    """ball_detector._crack_points: (pts (N, 2) float64, touches) for a filled mask (h, w)."""
    h, w = mask.shape
    cap = 2 * (h + 1) * (w + 1)
    ua = np.empty(cap, np.int64)
    va = np.empty(cap, np.int64)
    du = np.empty(cap, np.int64)
    dv = np.empty(cap, np.int64)
    n = 0
    # horizontal neighbours, row by row (padded columns c, c + 1 = mask columns c - 1, c)
    for i in range(h):
        for c in range(w + 1):
            left = mask[i, c - 1] != 0 if c >= 1 else False
            right = mask[i, c] != 0 if c < w else False
            if left != right:
                a_u = (c - 1 if left else c) + u0
                d = 1 if left else -1
                b_u = a_u + d
                b_v = i + v0
                if 0 <= b_u < W and 0 <= b_v < H:
                    ua[n], va[n], du[n], dv[n] = a_u, i + v0, d, 0
                    n += 1
    # vertical neighbours
    for r in range(h + 1):
        for j in range(w):
            top = mask[r - 1, j] != 0 if r >= 1 else False
            bottom = mask[r, j] != 0 if r < h else False
            if top != bottom:
                a_v = (r - 1 if top else r) + v0
                d = 1 if top else -1
                b_u = j + u0
                b_v = a_v + d
                if 0 <= b_u < W and 0 <= b_v < H:
                    ua[n], va[n], du[n], dv[n] = j + u0, a_v, 0, d
                    n += 1
    pts = np.empty((n, 2))
    mc2 = np.float32(min_contrast) * np.float32(min_contrast)
    for q in range(n):
        off = np.float32(0.5)
        if use_rgb:
            au, av, ddu, ddv = ua[q], va[q], du[q], dv[q]
            bu, bv = au + ddu, av + ddv
            ui = min(max(au - ddu, 0), W - 1)
            vi = min(max(av - ddv, 0), H - 1)
            uo = min(max(bu + ddu, 0), W - 1)
            vo = min(max(bv + ddv, 0), H - 1)
            s0 = np.float32(rgb[vi, ui, 0]) - np.float32(rgb[vo, uo, 0])
            s1 = np.float32(rgb[vi, ui, 1]) - np.float32(rgb[vo, uo, 1])
            s2 = np.float32(rgb[vi, ui, 2]) - np.float32(rgb[vo, uo, 2])
            n2 = s0 * s0 + s1 * s1 + s2 * s2
            if n2 >= mc2:
                al = ((np.float32(rgb[av, au, 0]) - np.float32(rgb[vo, uo, 0])) * s0
                      + (np.float32(rgb[av, au, 1]) - np.float32(rgb[vo, uo, 1])) * s1
                      + (np.float32(rgb[av, au, 2]) - np.float32(rgb[vo, uo, 2])) * s2) / n2
                be = ((np.float32(rgb[bv, bu, 0]) - np.float32(rgb[vo, uo, 0])) * s0
                      + (np.float32(rgb[bv, bu, 1]) - np.float32(rgb[vo, uo, 1])) * s1
                      + (np.float32(rgb[bv, bu, 2]) - np.float32(rgb[vo, uo, 2])) * s2) / n2
                frac = min(max(al, np.float32(0.0)), np.float32(1.0)) + min(max(be, np.float32(0.0)), np.float32(1.0)) - np.float32(1.0)
                off = np.float32(0.5) + min(max(frac, np.float32(-0.5)), np.float32(0.5))
        pts[q, 0] = ua[q] + np.float64(off) * du[q]
        pts[q, 1] = va[q] + np.float64(off) * dv[q]
    touches = False
    if u0 == 0:
        for i in range(h):
            touches |= mask[i, 0] != 0
    if v0 == 0:
        for j in range(w):
            touches |= mask[0, j] != 0
    if u0 + w == W:
        for i in range(h):
            touches |= mask[i, w - 1] != 0
    if v0 + h == H:
        for j in range(w):
            touches |= mask[h - 1, j] != 0
    return pts, touches


@njit(cache=True, nogil=True)
def cone_irls(R, w, f_px, tukey_c_px, iterations):  # pragma: no cover - compiled
    """fit_sphere_cone's re-weighting loop on unit rays R (n, 3) from weights w (n,):
    (status, axis (3,), alpha, weights (n,), residuals (n,) px)."""
    n = R.shape[0]
    axis = np.full(3, np.nan)
    alpha = np.nan
    ap0, ap1, ap2, alpha_prev = np.nan, np.nan, np.nan, np.nan
    res = np.full(n, np.nan)
    w = w.copy()
    for it in range(iterations + 1):
        a00 = a01 = a02 = a11 = a12 = a22 = 0.0
        b0 = b1 = b2 = 0.0
        for i in range(n):
            wi = w[i]
            x, y, z = R[i, 0] * wi, R[i, 1] * wi, R[i, 2] * wi
            a00 += x * R[i, 0]
            a01 += x * R[i, 1]
            a02 += x * R[i, 2]
            a11 += y * R[i, 1]
            a12 += y * R[i, 2]
            a22 += z * R[i, 2]
            b0 += x
            b1 += y
            b2 += z
        # Cramer's rule (ball_detector._solve3), A symmetric
        a, b_, c = a00, a01, a02
        d, e, f = a01, a11, a12
        g, hh, k = a02, a12, a22
        co0, co1, co2 = e * k - f * hh, f * g - d * k, d * hh - e * g
        det = a * co0 + b_ * co1 + c * co2
        if not abs(det) > 1e-300:
            return SINGULAR, axis, alpha, w, res
        s0 = (b0 * co0 + b_ * (f * b2 - b1 * k) + c * (b1 * hh - e * b2)) / det
        s1 = (a * (b1 * k - f * b2) + b0 * co1 + c * (d * b2 - b1 * g)) / det
        s2 = (a * (e * b2 - b1 * hh) + b_ * (b1 * g - d * b2) + b0 * co2) / det
        nw = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if not math.isfinite(nw) or nw < 1.0:
            return DEGENERATE, np.full(3, np.nan), np.nan, w, res
        axis = np.array([s0 / nw, s1 / nw, s2 / nw])
        alpha = math.acos(1.0 / nw)
        for i in range(n):
            dot = R[i, 0] * axis[0] + R[i, 1] * axis[1] + R[i, 2] * axis[2]
            res[i] = f_px * (math.acos(min(dot, 1.0)) - alpha)
        # the robust scale from the MAD of the current inliers' residuals
        r_in = res[w > 0]
        med = np.median(r_in)
        mad = np.median(np.abs(r_in - med))
        cc = max(tukey_c_px, 4.685 * 1.4826 * mad)
        count = 0
        for i in range(n):
            u = res[i] / cc
            if abs(u) < 1.0:
                w[i] = (1.0 - u * u) ** 2
                count += 1
            else:
                w[i] = 0.0
        if count < 5:
            return REJECTED, axis, alpha, w, res
        if it > 0 and f_px * (max(abs(axis[0] - ap0), abs(axis[1] - ap1), abs(axis[2] - ap2)) + abs(alpha - alpha_prev)) < 2e-3:
            break
        ap0, ap1, ap2, alpha_prev = axis[0], axis[1], axis[2], alpha
    return OK, axis, alpha, w, res


@njit(cache=True, nogil=True)
def coverage(uv, cu, cv, sectors):  # pragma: no cover - compiled
    """ball_detector._coverage: the fraction of ``sectors`` angular sectors around (cu, cv)
    that hold a point of uv (N, 2)."""
    seen = np.zeros(sectors, np.bool_)
    for i in range(uv.shape[0]):
        ang = math.atan2(uv[i, 1] - cv, uv[i, 0] - cu)
        seen[int(math.floor((ang + math.pi) / (2 * math.pi) * sectors)) % sectors] = True
    return np.count_nonzero(seen) / sectors
