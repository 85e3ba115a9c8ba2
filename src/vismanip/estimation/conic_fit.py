"""The conic of an object's edge points (paper 001, Dune et al., Sec. III-B.2, eq. 6).

Eq. (6) writes the apparent contour of the object in one view as the conic
``g(x, c) = x^T C x = 0`` of its edge points ``x = (u, v, 1)``. :func:`fit_conic` estimates
``C`` from the edge points by a *normalised ellipse-specific direct least-squares fit*:

1. Hartley-style normalisation: the points are translated to their centroid and scaled so
   that their mean distance to it is sqrt(2) (Hartley, "In defense of the eight-point
   algorithm", PAMI 1997). Without it the design matrix mixes u^2 ~ 1e5 px^2 with 1, and the
   scatter matrices lose most of their digits.
2. The direct least-squares fit of Fitzgibbon, Pilu and Fisher (PAMI 1999), in the
   numerically stable form of Halir and Flusser (WSCG 1998): minimise the algebraic
   distance ``sum (x^T C x)^2`` under the constraint ``4ac - b^2 = 1``. We use it rather than
   the plain SVD fit (smallest singular vector, ``|c| = 1``) because the silhouette of an
   ellipsoid seen from outside is always an ellipse, and the plain fit returns hyperbolas or
   parabolas on short, flat or noisy arcs (e.g. the flat side of a box, or a contour clipped
   by the table), which the quadric fit of eq. 8 cannot use.
3. Denormalisation ``C_px = T^T C_n T`` and scaling to unit Frobenius norm with the sign
   convention ``trace(C[:2, :2]) > 0`` (so ``x^T C x < 0`` inside the ellipse).

The returned :class:`ConicFit` carries ``success``, ``reason`` and the RMS Sampson distance of
the points (a first-order geometric distance to the conic, px). Helpers convert between
``C`` and the ellipse parameters (centre, semi-axes, angle) and give the dual conic
``C* ~ C^-1`` that the quadric projection of eq. 7 produces (``C* = P Q* P^T``).

Pixel coordinates ``uv`` (u right, v down) throughout; ``C`` is in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conic_geometry import conic_matrix

__all__ = [
    "ConicFit",
    "conic_to_ellipse",
    "dual_conic",
    "ellipse_to_conic",
    "fit_conic",
    "normalize_conic",
    "sample_ellipse",
    "sampson_distances",
]

_C1_INV = np.array([[0.0, 0.0, 0.5], [0.0, -1.0, 0.0], [0.5, 0.0, 0.0]])  # inverse of the 4ac - b^2 constraint block


@dataclass(frozen=True)
class ConicFit:
    """The conic of one view's edge points (Sec. III-B.2, eq. 6).

    Attributes
    ----------
    success : whether an ellipse was found.
    reason : why not ("" on success).
    C : (3, 3) symmetric conic in pixels, unit Frobenius norm, ``trace(C[:2, :2]) > 0``; NaN
        on failure.
    rms_px : RMS Sampson distance of the points to the conic, px (NaN on failure).
    n_points : number of edge points used.
    """

    success: bool
    reason: str
    C: np.ndarray
    rms_px: float
    n_points: int


def _check_points(uv: np.ndarray, name: str = "uv") -> np.ndarray:
    uv = np.asarray(uv, dtype=float)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"{name}: expected pixel points of shape (N, 2), got {np.shape(uv)}")
    if not np.all(np.isfinite(uv)):
        raise ValueError(f"{name}: expected finite pixel coordinates, got NaN or inf")
    return uv


def _check_conic(C: np.ndarray, name: str = "C") -> np.ndarray:
    C = np.asarray(C, dtype=float)
    if C.shape != (3, 3) or not np.all(np.isfinite(C)):
        raise ValueError(f"{name}: expected a finite (3, 3) conic matrix, got shape {np.shape(C)}")
    return 0.5 * (C + C.T)


def normalize_conic(C: np.ndarray) -> np.ndarray:
    """``C`` scaled to unit Frobenius norm with ``trace(C[:2, :2]) >= 0`` (the sign convention
    of this module: for an ellipse, ``x^T C x < 0`` inside).

    >>> normalize_conic(-2 * np.diag([1.0, 1.0, -1.0])).round(3)
    array([[ 0.577,  0.   ,  0.   ],
           [ 0.   ,  0.577,  0.   ],
           [ 0.   ,  0.   , -0.577]])
    """
    C = _check_conic(C)
    n = np.linalg.norm(C)
    if n == 0:
        raise ValueError("C: expected a non-zero conic matrix, got all zeros")
    C = C / n
    return -C if np.trace(C[:2, :2]) < 0 else C


def sampson_distances(C: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """First-order geometric distance of points to a conic: ``g / |grad g|`` (px), with
    ``g = x^T C x`` (eq. 6) and its gradient in ``(u, v)``.

    Parameters
    ----------
    C : (3, 3) conic, px. uv : (N, 2) points, px.

    Returns
    -------
    (N,) signed distances, px (negative inside an ellipse in this module's sign convention).
    """
    C = _check_conic(C)
    uv = _check_points(uv)
    x = np.column_stack([uv, np.ones(len(uv))])
    Cx = x @ C
    g = np.einsum("ij,ij->i", x, Cx)
    grad = 2.0 * Cx[:, :2]
    return g / np.maximum(np.linalg.norm(grad, axis=1), 1e-300)


def _hartley(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised points and the 3x3 similarity T with ``x_n = T x`` (centroid at 0, mean
    distance sqrt(2))."""
    m = uv.mean(axis=0)
    d = np.mean(np.linalg.norm(uv - m, axis=1))
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    T = np.array([[s, 0.0, -s * m[0]], [0.0, s, -s * m[1]], [0.0, 0.0, 1.0]])
    return (uv - m) * s, T


def _direct_ellipse(xy: np.ndarray) -> np.ndarray | None:
    """Fitzgibbon's direct ellipse fit in Halir and Flusser's form: coefficients
    ``(a, b, c, d, e, f)`` of the ellipse with ``4ac - b^2 > 0``, or None."""
    x, y = xy[:, 0], xy[:, 1]
    D1 = np.column_stack([x * x, x * y, y * y])  # quadratic part
    D2 = np.column_stack([x, y, np.ones_like(x)])  # linear part
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)  # linear part as a function of the quadratic part
    except np.linalg.LinAlgError:
        return None
    M = _C1_INV @ (S1 + S2 @ T)  # reduced scatter matrix, premultiplied by C1^-1
    w, V = np.linalg.eig(M)
    V = np.real(V)
    cond = 4.0 * V[0] * V[2] - V[1] ** 2  # the ellipse constraint of each eigenvector
    ok = np.flatnonzero((cond > 0) & (np.abs(np.imag(w)) < 1e-9 * max(1.0, float(np.max(np.abs(w))))))
    if ok.size == 0:
        return None
    a1 = V[:, ok[np.argmin(np.abs(np.real(w[ok])))]]
    return np.concatenate([a1, T @ a1])


def fit_conic(uv: np.ndarray, min_points: int = 6) -> ConicFit:
    """Ellipse of edge points (Sec. III-B.2, eq. 6): Hartley normalisation, then the direct
    ellipse-specific least-squares fit of Fitzgibbon et al. (see the module doc).

    Parameters
    ----------
    uv : (N, 2) edge points, px.
    min_points : fewest points accepted (>= 5; 6 by default, one more than the conic's dof).

    Returns
    -------
    ConicFit with ``C`` (3, 3) in pixels (unit Frobenius norm, ``trace(C[:2, :2]) > 0``).

    Examples
    --------
    >>> uv = sample_ellipse((320.0, 240.0), (80.0, 40.0), 0.3, 50)
    >>> fit = fit_conic(uv)
    >>> fit.success, round(fit.rms_px, 9)
    (True, 0.0)
    >>> c, ab, ang = conic_to_ellipse(fit.C)
    >>> c.round(6), ab.round(6), round(ang, 6)
    (array([320., 240.]), array([80., 40.]), 0.3)
    """
    uv = _check_points(uv)
    if min_points < 5:
        raise ValueError(f"min_points: expected an integer >= 5, got {min_points!r}")
    nan = np.full((3, 3), np.nan)
    if len(uv) < min_points:
        return ConicFit(False, f"too few edge points: {len(uv)} < {min_points}", nan, float("nan"), len(uv))
    xy, T = _hartley(uv)
    coeffs = _direct_ellipse(xy)
    if coeffs is None:
        return ConicFit(False, "no ellipse fits the points (degenerate scatter matrix)", nan, float("nan"), len(uv))
    C = normalize_conic(T.T @ conic_matrix(coeffs) @ T)  # C_px = T^T C_n T
    try:
        _, ab, _ = conic_to_ellipse(C)
    except ValueError as e:
        return ConicFit(False, f"degenerate conic: {e}", nan, float("nan"), len(uv))
    if not ab[1] > 1e-4 * ab[0]:
        return ConicFit(False, f"degenerate ellipse: semi-axes {ab[0]:.3g} and {ab[1]:.3g} px (collinear points?)", nan,
                        float("nan"), len(uv))
    rms = float(np.sqrt(np.mean(sampson_distances(C, uv) ** 2)))
    return ConicFit(True, "", C, rms, len(uv))


def conic_to_ellipse(C: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre, semi-axes and angle of the ellipse ``x^T C x = 0``.

    Returns
    -------
    centre : (2,) px. semi_axes : (2,) px, major first. angle : rad, of the major axis from the
    u axis towards v, in (-pi/2, pi/2].

    Raises ValueError when ``C`` is not a real ellipse.

    >>> C = ellipse_to_conic((10.0, 5.0), (4.0, 2.0), 0.5)
    >>> centre, ab, angle = conic_to_ellipse(C)
    >>> centre.round(6), ab.round(6), round(angle, 6)
    (array([10.,  5.]), array([4., 2.]), 0.5)
    """
    C = _check_conic(C)
    A, b, c = C[:2, :2], C[:2, 2], C[2, 2]
    if np.linalg.det(A) <= 0:
        raise ValueError(f"C: expected an ellipse (det of the 2x2 block > 0), got det {np.linalg.det(A):.3g}")
    x0 = -np.linalg.solve(A, b)
    k = c + b @ x0  # value of x^T C x at the centre
    w, V = np.linalg.eigh(A)
    if np.any(-k / w <= 0):
        raise ValueError("C: expected a real ellipse, got an imaginary one (no real points)")
    ab = np.sqrt(-k / w)  # eigh: ascending eigenvalues -> major axis first
    v = V[:, 0]
    ang = float(np.arctan2(v[1], v[0]))
    if ang <= -np.pi / 2:
        ang += np.pi
    elif ang > np.pi / 2:
        ang -= np.pi
    return x0, ab, ang


def ellipse_to_conic(centre, semi_axes, angle: float) -> np.ndarray:
    """Conic (unit Frobenius norm, module sign convention) of the ellipse with ``centre`` (2,)
    px, ``semi_axes`` (2,) px (first along ``angle``) and ``angle`` rad from u towards v."""
    x0 = np.asarray(centre, dtype=float).reshape(2)
    a, b = np.asarray(semi_axes, dtype=float).reshape(2)
    if not (a > 0 and b > 0):
        raise ValueError(f"semi_axes: expected two values > 0 px, got {(a, b)}")
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    A = R @ np.diag([1.0 / a**2, 1.0 / b**2]) @ R.T
    C = np.zeros((3, 3))
    C[:2, :2] = A
    C[:2, 2] = C[2, :2] = -A @ x0
    C[2, 2] = x0 @ A @ x0 - 1.0
    return normalize_conic(C)


def dual_conic(C: np.ndarray) -> np.ndarray:
    """Dual conic ``C* ~ adj(C)`` (the lines tangent to the conic), scaled so that
    ``C*[2, 2] = -1`` for an ellipse: then ``C*[:2, 2] = -x0`` and
    ``C*[:2, :2] + x0 x0^T`` is the ellipse's shape matrix ``R diag(a^2, b^2) R^T`` (px^2).

    >>> dual_conic(ellipse_to_conic((3.0, 1.0), (2.0, 1.0), 0.0)).round(6)
    array([[-5., -3., -3.],
           [-3.,  0., -1.],
           [-3., -1., -1.]])
    """
    C = _check_conic(C)
    adj = np.linalg.det(C) * np.linalg.inv(C) if abs(np.linalg.det(C)) > 0 else None
    if adj is None:
        raise ValueError("C: expected a non-degenerate conic (det != 0), got a singular one")
    if adj[2, 2] == 0:
        raise ValueError("C: expected a central conic (dual C*[2, 2] != 0), got a parabola")
    return -adj / adj[2, 2]


def sample_ellipse(centre, semi_axes, angle: float, n: int) -> np.ndarray:
    """``n`` points (n, 2) px equally spaced in the parameter around an ellipse (for tests and
    synthetic studies)."""
    t = np.linspace(0.0, 2.0 * np.pi, int(n), endpoint=False)
    a, b = np.asarray(semi_axes, dtype=float).reshape(2)
    c, s = np.cos(angle), np.sin(angle)
    p = np.column_stack([a * np.cos(t), b * np.sin(t)])
    return p @ np.array([[c, s], [-s, c]]) + np.asarray(centre, dtype=float).reshape(2)
