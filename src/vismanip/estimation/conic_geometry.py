"""Conics in the image plane: the matrix form, and the nearest point of a conic to a point.

A conic ``a u^2 + b u v + c v^2 + d u + e v + f = 0`` is ``[u v 1] C [u v 1]^T = 0`` with the
symmetric ``C`` of :func:`conic_matrix`. :func:`nearest_point_on_conic` finds the nearest
point exactly (the real roots of a quartic in the Lagrange multiplier, plus the special
solutions on the conic's axes, each polished by Newton's method): the target of the
just-in-time servo of papers/002 (Sec. II-D), "the nearest point on the estimated trajectory".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

__all__ = ["ClosestPoint", "conic_matrix", "nearest_point_on_conic"]


def conic_matrix(coeffs: np.ndarray) -> np.ndarray:
    """Symmetric 3x3 matrix C of ``a u^2 + b uv + c v^2 + d u + e v + f`` (so that the
    conic is ``[u v 1] C [u v 1]^T = 0``) from ``coeffs = (a, b, c, d, e, f)``."""
    a, b, c, d, e, f = np.asarray(coeffs, dtype=float).ravel()
    return np.array([[a, b / 2, d / 2], [b / 2, c, e / 2], [d / 2, e / 2, f]])

def _coeffs_from_matrix(C: np.ndarray) -> np.ndarray:
    return np.array([C[0, 0], 2 * C[0, 1], C[1, 1], 2 * C[0, 2], 2 * C[1, 2], C[2, 2]])

@dataclass(frozen=True)
class ClosestPoint:
    """Nearest point of a curve to a query point.

    Attributes
    ----------
    success : whether a point was found.
    reason : why not ("" on success; a note such as a branch fallback otherwise).
    uv : (2,) the nearest point, px (NaN on failure).
    distance_px : its distance to the query point, px (NaN on failure).
    """

    success: bool
    reason: str
    uv: np.ndarray
    distance_px: float

def _real_roots(coeffs_low_to_high: np.ndarray) -> np.ndarray:
    c = np.trim_zeros(np.asarray(coeffs_low_to_high, dtype=float), "b")
    if c.size <= 1:
        return np.zeros(0)
    cmax = np.max(np.abs(c))
    c = np.where(np.abs(c) < 1e-14 * cmax, 0.0, c)
    c = np.trim_zeros(c, "b")
    if c.size <= 1:
        return np.zeros(0)
    r = P.polyroots(c)
    tol = 1e-6 * max(1.0, float(np.max(np.abs(r))) if r.size else 1.0)
    return np.real(r[np.abs(np.imag(r)) <= tol])

def _polish(C: np.ndarray, p: np.ndarray, x: np.ndarray, iters: int = 8) -> np.ndarray:
    """Newton on F(x, mu) = [x - p + mu (A x + b); Q(x)/2] = 0 from x (mu by least squares)."""
    A, b, f = C[:2, :2], C[:2, 2], C[2, 2]
    g = A @ x + b
    gg = float(g @ g)
    mu = -float((x - p) @ g) / gg if gg > 0 else 0.0
    for _ in range(iters):
        g = A @ x + b
        F = np.concatenate([x - p + mu * g, [0.5 * (x @ A @ x) + b @ x + 0.5 * f]])
        Jf = np.zeros((3, 3))
        Jf[:2, :2] = np.eye(2) + mu * A
        Jf[:2, 2] = g
        Jf[2, :2] = g
        try:
            step = np.linalg.solve(Jf, -F)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        x = x + step[:2]
        mu = mu + step[2]
        if np.linalg.norm(step[:2]) < 1e-15 * (1.0 + np.linalg.norm(x)):
            break
    return x

def _hyperbola_branch(C: np.ndarray, x: np.ndarray) -> int:
    """+1/-1: the branch of a (non-degenerate) hyperbola C that point x is nearest to; 0 if
    C is not a hyperbola."""
    A, b, f = C[:2, :2], C[:2, 2], C[2, 2]
    if np.linalg.det(A) >= 0:
        return 0
    lam, R = np.linalg.eigh(A)
    x0 = -np.linalg.solve(A, b)
    fc = f + b @ x0  # Q at the centre
    if fc == 0:
        return 0
    z = R.T @ (x - x0)
    k = 0 if -fc / lam[0] > 0 else 1  # transverse axis: z_k^2 >= -fc / lam_k > 0 on the curve
    return 1 if z[k] >= 0 else -1

def nearest_point_on_conic(C: np.ndarray, p: np.ndarray, same_branch_as: np.ndarray | None = None) -> ClosestPoint:
    """Nearest point of the conic ``x^T A x + 2 b^T x + f = 0`` to p (same coordinates).

    Parameters
    ----------
    C : (3, 3) symmetric conic matrix ``[[A, b], [b^T, f]]``.
    p : (2,) query point.
    same_branch_as : (2,) optional point; for a hyperbola only candidates on its branch count
        (the ball's branch; the other one is not a trajectory). Ignored for other conics.

    Returns
    -------
    ClosestPoint (distances in the units of p).

    Notes
    -----
    Stationary points of |x - p|^2 on the conic satisfy ``x - p + mu (A x + b) = 0``. With
    ``A = R diag(l) R^T``, ``y = R^T x``: ``y_i = (q_i - mu g_i) / (1 + mu l_i)``
    (``q = R^T p``, ``g = R^T b``); putting that into the conic and clearing denominators
    gives a quartic in mu. Where ``1 + mu l_i = 0`` (p on a symmetry axis) y_i is free and is
    solved from the conic directly. Each candidate is polished with Newton's method.

    Examples
    --------
    The unit circle ``u^2 + v^2 - 1 = 0`` seen from (2, 0):

    >>> res = nearest_point_on_conic(np.diag([1.0, 1.0, -1.0]), np.array([2.0, 0.0]))
    >>> res.success, res.uv.tolist(), res.distance_px
    (True, [1.0, 0.0], 1.0)
    """
    C = np.asarray(C, dtype=float)
    p = np.asarray(p, dtype=float).ravel()
    if C.shape != (3, 3) or p.shape != (2,):
        raise ValueError(f"nearest_point_on_conic: expected C (3, 3) and p (2,), got {C.shape} and {p.shape}")
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(p))):
        raise ValueError("nearest_point_on_conic: C and p must be finite")
    C = 0.5 * (C + C.T)
    # the conic's principal frame, once for both kinds of candidates: A = R diag(lam) R^T
    lam, R = np.linalg.eigh(C[:2, :2])
    q, g = R.T @ p, R.T @ C[:2, 2]
    cands = _lagrange_candidates(C, lam, R, q, g) + _axis_candidates(C, lam, R, q, g)
    if not cands:
        return _no_point("no real point of the conic is stationary for the query (empty conic?)")
    A, b, f = C[:2, :2], C[:2, 2], C[2, 2]
    pts = np.array([_polish(C, p, x) for x in cands])
    qv = np.einsum("ni,ij,nj->n", pts, A, pts) + 2 * pts @ b + f
    grad = np.linalg.norm(pts @ A + b, axis=1)
    on_curve = np.abs(qv) <= 1e-6 * np.maximum(grad, 1e-12) * (1.0 + np.linalg.norm(pts, axis=1))
    if not np.any(on_curve):
        return _no_point("Newton polishing did not land on the conic")
    pts = pts[on_curve]
    reason = ""
    if same_branch_as is not None:
        pts, reason = _on_branch_of(C, pts, np.asarray(same_branch_as, dtype=float).ravel())
    d = np.linalg.norm(pts - p, axis=1)
    i = int(np.argmin(d))
    return ClosestPoint(success=True, reason=reason, uv=pts[i], distance_px=float(d[i]))


def _no_point(reason: str) -> ClosestPoint:
    return ClosestPoint(success=False, reason=reason, uv=np.full(2, np.nan), distance_px=math.nan)


def _lagrange_candidates(C: np.ndarray, lam: np.ndarray, R: np.ndarray, q: np.ndarray, g: np.ndarray) -> list[np.ndarray]:
    """Stationary points from the real roots mu of the quartic (see
    :func:`nearest_point_on_conic`), where every ``1 + mu l_i`` is non-zero; ``lam``, ``R``:
    eigenvalues and eigenvectors of the conic's A, ``q``, ``g``: p and b in that frame."""
    f = C[2, 2]
    l1, l2 = lam
    N = [np.array([q[0], -g[0]]), np.array([q[1], -g[1]])]   # numerators, low -> high in mu
    D = [np.array([1.0, l1]), np.array([1.0, l2])]            # denominators 1 + mu l_i
    mul = np.convolve                                         # product without trimming zeros
    D1s, D2s = mul(D[0], D[0]), mul(D[1], D[1])
    # sum_i (l_i N_i^2 + 2 g_i N_i D_i) D_j^2 + f D_1^2 D_2^2 = 0   (quartic in mu)
    poly = (
        mul(l1 * mul(N[0], N[0]) + 2 * g[0] * mul(N[0], D[0]), D2s)
        + mul(l2 * mul(N[1], N[1]) + 2 * g[1] * mul(N[1], D[1]), D1s)
        + f * mul(D1s, D2s)
    )
    cands: list[np.ndarray] = []
    for mu in _real_roots(poly):
        den = 1.0 + mu * lam
        if np.all(np.abs(den) > 1e-12):
            cands.append(R @ ((q - mu * g) / den))
    return cands


def _axis_candidates(C: np.ndarray, lam: np.ndarray, R: np.ndarray, q: np.ndarray, g: np.ndarray) -> list[np.ndarray]:
    """The special solutions mu = -1/l_i, where y_i is free (p on the i-th symmetry axis) and
    is solved from the conic directly (arguments as :func:`_lagrange_candidates`)."""
    f = C[2, 2]
    cands: list[np.ndarray] = []
    scale = 1.0 + float(np.max(np.abs(C)))
    for i in range(2):
        j = 1 - i
        if abs(lam[i]) < 1e-12 * scale:
            continue
        mu = -1.0 / lam[i]
        if abs(q[i] - mu * g[i]) > 1e-9 * scale * (1.0 + abs(q[i])):
            continue
        den_j = 1.0 + mu * lam[j]
        if abs(den_j) < 1e-12:
            if abs(q[j] - mu * g[j]) > 1e-9 * scale * (1.0 + abs(q[j])):
                continue
            yj = -g[j] / lam[j]  # both coordinates free (p at a circle's centre): any point will do
        else:
            yj = (q[j] - mu * g[j]) / den_j
        for yi in _real_roots(np.array([lam[j] * yj * yj + 2 * g[j] * yj + f, 2 * g[i], lam[i]])):
            y = np.zeros(2)
            y[i], y[j] = yi, yj
            cands.append(R @ y)
    return cands


def _on_branch_of(C: np.ndarray, pts: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, str]:
    """For a hyperbola, the points (M, 2) on the branch of ``ref`` (all of them, with a note,
    when none is); other conics keep every point."""
    br = _hyperbola_branch(C, ref)
    if br != 0:
        keep = np.array([_hyperbola_branch(C, x) == br for x in pts])
        if np.any(keep):
            return pts[keep], ""
        return pts, "no stationary point on the reference branch; nearest on the other branch"
    return pts, ""
