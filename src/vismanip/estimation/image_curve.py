"""The ball's trajectory in one image plane as a curve, and its two fits (papers/002, Sec. II-D).

Reference: Deguchi, Sakurai, Ushida, "A Goal Oriented Just-In-Time Visual Servoing for Ball
Catching Robot Arm" (papers/002), Sec. II-D, eqs. 10-11, Figs. 3-6. Model 1 is a conic
(eq. 10, :func:`fit_model1`), model 2 the parabola ``v(u)`` of eq. 11 (:func:`fit_model2`);
both are :class:`ImageCurve` objects, fitted by weighted least squares with forgetting
weights (:func:`forgetting_weights`) after Hartley's normalisation of the pixels.

Pixels: u right, v down, px (integer values at pixel centres, as camera.pinhole).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.polynomial import polynomial as P

from ..config import check_positive
from .conic_geometry import ClosestPoint, _coeffs_from_matrix, _real_roots, conic_matrix, nearest_point_on_conic

__all__ = ["ImageCurve", "CurveFit", "forgetting_weights", "fit_model1", "fit_model2"]


def _model2_as_conic(abc: np.ndarray) -> np.ndarray:
    """Eq. 11 written as eq. 10: a u^2 + 0 uv + 0 v^2 + b u + 1 v + c."""
    a, b, c = abc
    return np.array([a, 0.0, 0.0, b, 1.0, c])

def _normaliser(uv: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted centroid (2,) px and scale (1/px) giving unit weighted RMS radius."""
    wsum = float(np.sum(w))
    center = (w[:, None] * uv).sum(axis=0) / wsum
    rms = math.sqrt(float(np.sum(w * np.sum((uv - center) ** 2, axis=1))) / wsum)
    return center, (1.0 / rms if rms > 0 else 1.0)

def _M(center: np.ndarray, scale: float) -> np.ndarray:
    """x_px_h = M @ x_norm_h for the similarity x_norm = scale (x_px - center)."""
    return np.array([[1.0 / scale, 0.0, center[0]], [0.0, 1.0 / scale, center[1]], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class ImageCurve:
    """An estimated ball trajectory in one image, model 1 (eq. 10) or model 2 (eq. 11).

    Parameters
    ----------
    model : 1 (conic) or 2 (``a u^2 + b u + c + v = 0``).
    coeffs : model 1: (6,) ``(a, b, c, d, e, f)`` of eq. 10 in pixels, unit norm; model 2:
        (3,) ``(a, b, c)`` of eq. 11 in pixels (a in 1/px, b unitless, c in px).
    center_px, scale : the similarity ``x_n = scale (x - center_px)`` used to fit; kept to
        do the nearest-point computation in well-scaled coordinates (distances scale by the
        same factor, so the nearest point is the same).
    anchor_uv : (2,) optional point on the ball's path (its latest observation), px: for a
        hyperbola the nearest point is taken on the branch nearest this point.
    """

    model: Literal[1, 2]
    coeffs: np.ndarray
    center_px: np.ndarray = field(default_factory=lambda: np.zeros(2))
    scale: float = 1.0
    anchor_uv: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.model not in (1, 2):
            raise ValueError(f"ImageCurve.model: expected 1 or 2, got {self.model!r}")
        c = np.asarray(self.coeffs, dtype=float).ravel()
        want = 6 if self.model == 1 else 3
        if c.shape != (want,) or not np.all(np.isfinite(c)):
            raise ValueError(f"ImageCurve.coeffs: expected {want} finite coefficients for model {self.model}, got {self.coeffs!r}")
        object.__setattr__(self, "coeffs", c)
        object.__setattr__(self, "center_px", np.asarray(self.center_px, dtype=float).ravel())
        check_positive("ImageCurve.scale", self.scale)
        if self.anchor_uv is not None:
            object.__setattr__(self, "anchor_uv", np.asarray(self.anchor_uv, dtype=float).ravel())

    # ---------------------------------------------------------------- representations
    @property
    def conic_coeffs(self) -> np.ndarray:
        """(6,) eq.-10 coefficients in pixels (model 2 written as a conic)."""
        return self.coeffs.copy() if self.model == 1 else _model2_as_conic(self.coeffs)

    @property
    def C(self) -> np.ndarray:
        """(3, 3) conic matrix in pixels: ``[u v 1] C [u v 1]^T = 0``."""
        return conic_matrix(self.conic_coeffs)

    @property
    def C_normalized(self) -> np.ndarray:
        """(3, 3) conic matrix in the fit's normalised coordinates, unit Frobenius norm."""
        M = _M(self.center_px, self.scale)
        Cn = M.T @ self.C @ M
        return Cn / np.linalg.norm(Cn)

    @property
    def kind(self) -> str:
        """"ellipse", "hyperbola", "parabola" (model 2 always) or "degenerate"."""
        if self.model == 2:
            return "parabola" if self.coeffs[0] != 0 else "degenerate"
        Cn = self.C_normalized
        if abs(np.linalg.det(Cn)) < 1e-12:
            return "degenerate"
        dA = np.linalg.det(Cn[:2, :2]) / max(float(np.sum(Cn[:2, :2] ** 2)), 1e-300)
        if abs(dA) < 1e-9:
            return "parabola"
        return "ellipse" if dA > 0 else "hyperbola"

    # ---------------------------------------------------------------- evaluation
    def v_of_u(self, u: np.ndarray) -> np.ndarray:
        """Model 2 only: ``v = -(a u^2 + b u + c)`` (N,) px at u (N,) px."""
        if self.model != 2:
            raise ValueError("ImageCurve.v_of_u: only model 2 is a function v(u); use sample_in_box for model 1")
        a, b, c = self.coeffs
        u = np.asarray(u, dtype=float)
        return -(a * u * u + b * u + c)

    def sampson_distance(self, uv: np.ndarray) -> np.ndarray:
        """First-order geometric distance ``|Q(x)| / |grad Q(x)|`` (N,) px of points (N, 2) px."""
        uv = np.atleast_2d(np.asarray(uv, dtype=float))
        if uv.shape[1] != 2:
            raise ValueError(f"sampson_distance: expected points (N, 2), got {uv.shape}")
        Cn = self.C_normalized
        xn = self.scale * (uv - self.center_px)
        A, b, f = Cn[:2, :2], Cn[:2, 2], Cn[2, 2]
        qv = np.einsum("ni,ij,nj->n", xn, A, xn) + 2 * xn @ b + f
        grad = 2.0 * np.linalg.norm(xn @ A + b, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(qv) / grad / self.scale

    def closest(self, uv: np.ndarray, same_branch_as: np.ndarray | None = None) -> ClosestPoint:
        """Nearest point of the curve to ``uv`` (2,) px: the target u_d of Sec. II-D.

        Papers/002, Sec. II-D, last paragraph: ``u_dhead(k)`` is "the nearest point on the
        estimated trajectory from the current image position u_head(k)"; the same for the
        wrist. Found exactly: for model 2 as the real roots of a cubic, for a general conic by
        :func:`~vismanip.estimation.conic_geometry.nearest_point_on_conic`. For a hyperbola the
        candidates are restricted to the branch the ball is on.

        Parameters
        ----------
        uv : (2,) query point (e.g. the head marker), px.
        same_branch_as : (2,) px; defaults to ``anchor_uv`` (hyperbolas only).
        """
        p = np.asarray(uv, dtype=float).ravel()
        if p.shape != (2,):
            raise ValueError(f"ImageCurve.closest: expected a pixel (2,), got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            return ClosestPoint(success=False, reason="query point is not finite", uv=np.full(2, np.nan), distance_px=math.nan)
        pn = self.scale * (p - self.center_px)
        if self.model == 2:
            res = self._closest_model2(pn)
        else:
            ref = self.anchor_uv if same_branch_as is None else np.asarray(same_branch_as, dtype=float)
            refn = None if ref is None else self.scale * (ref - self.center_px)
            res = nearest_point_on_conic(self.C_normalized, pn, refn)
        if not res.success:
            return res
        uv_px = res.uv / self.scale + self.center_px
        return ClosestPoint(success=True, reason=res.reason, uv=uv_px, distance_px=res.distance_px / self.scale)

    def nearest_point(self, uv: np.ndarray) -> np.ndarray:
        """The nearest point (2,) px (NaN when none): :meth:`closest` without the report."""
        return self.closest(uv).uv

    def _closest_model2(self, pn: np.ndarray) -> ClosestPoint:
        # eq. 11 in normalised coordinates: v_n = -(an u_n^2 + bn u_n + cn)
        a, b, c = self.coeffs
        s, (cx, cy) = self.scale, self.center_px
        an, bn, cn = a / s, 2 * a * cx + b, s * (a * cx * cx + b * cx + c + cy)
        u0, v0 = pn
        # d/du [(u - u0)^2 + (g(u) - v0)^2] / 2 = 0 with g(u) = -(an u^2 + bn u + cn):
        # 2 an^2 u^3 + 3 an bn u^2 + (bn^2 + 2 an (cn + v0) + 1) u + bn (cn + v0) - u0 = 0
        k = cn + v0
        roots = _real_roots(np.array([bn * k - u0, bn * bn + 2 * an * k + 1.0, 3 * an * bn, 2 * an * an]))
        if roots.size == 0:  # cannot happen for a real cubic/linear equation; kept as a guard
            why = "no real root of the nearest-point cubic"
            return ClosestPoint(success=False, reason=why, uv=np.full(2, np.nan), distance_px=math.nan)
        # Newton polish on the cubic
        cub = np.array([bn * k - u0, bn * bn + 2 * an * k + 1.0, 3 * an * bn, 2 * an * an])
        dcub = P.polyder(cub)
        for _ in range(4):
            dv = P.polyval(roots, dcub)
            ok = np.abs(dv) > 1e-300
            roots = np.where(ok, roots - P.polyval(roots, cub) / np.where(ok, dv, 1.0), roots)
        pts = np.column_stack([roots, -(an * roots**2 + bn * roots + cn)])
        d = np.linalg.norm(pts - pn, axis=1)
        i = int(np.argmin(d))
        return ClosestPoint(success=True, reason="", uv=pts[i], distance_px=float(d[i]))

    def sample_in_box(self, box_px: tuple[float, float, float, float], n: int = 400) -> np.ndarray:
        """Points (M, 2) px of the curve inside ``box_px = (u_min, v_min, u_max, v_max)``, for plots.

        Solves the conic for v at ``n`` values of u and for u at ``n`` values of v (so steep
        parts are sampled too); the points are unordered.
        """
        u_min, v_min, u_max, v_max = (float(x) for x in box_px)
        if not (u_max > u_min and v_max > v_min):
            raise ValueError(f"sample_in_box: expected u_min < u_max and v_min < v_max, got {box_px!r}")
        a, b, c, d, e, f = self.conic_coeffs

        def solve(A2, B1, C0, x):
            """Real roots y of A2 y^2 + B1(x) y + C0(x) = 0 for each x (vectorised)."""
            B, Cc = B1(x), C0(x)
            out = []
            if abs(A2) < 1e-14 * (abs(B).max() + abs(Cc).max() + 1e-300):
                ok = np.abs(B) > 1e-300
                out.append(np.column_stack([x[ok], -Cc[ok] / B[ok]]))
            else:
                disc = B * B - 4 * A2 * Cc
                ok = disc >= 0
                r = np.sqrt(disc[ok])
                for sgn in (1.0, -1.0):
                    out.append(np.column_stack([x[ok], (-B[ok] + sgn * r) / (2 * A2)]))
            return np.vstack(out) if out else np.zeros((0, 2))

        us = np.linspace(u_min, u_max, n)
        vs = np.linspace(v_min, v_max, n)
        # c v^2 + (b u + e) v + (a u^2 + d u + f) = 0 for v at each u; the same for u at each v
        pu = solve(c, lambda u: b * u + e, lambda u: a * u * u + d * u + f, us)
        pv = solve(a, lambda v: b * v + d, lambda v: c * v * v + e * v + f, vs)[:, ::-1]
        pts = np.vstack([pu, pv])
        inside = (pts[:, 0] >= u_min) & (pts[:, 0] <= u_max) & (pts[:, 1] >= v_min) & (pts[:, 1] <= v_max)
        return pts[inside]


@dataclass(frozen=True)
class CurveFit:
    """Result of fitting one model to weighted image points.

    Attributes
    ----------
    success : whether a usable curve came out.
    reason : why not ("" on success).
    model : 1 or 2.
    curve : the curve (None on failure).
    n_points : points used.
    rms_px : weighted RMS of the residuals, px (model 1: Sampson distance; model 2: the
        vertical residual ``v + a u^2 + b u + c``); NaN on failure.
    singular_values : of the weighted, normalised design matrix (descending), for diagnostics.
    """

    success: bool
    reason: str
    model: int
    curve: ImageCurve | None
    n_points: int
    rms_px: float
    singular_values: np.ndarray


def _failed_fit(model: int, reason: str, n: int, sv: np.ndarray) -> CurveFit:
    return CurveFit(success=False, reason=reason, model=model, curve=None, n_points=n, rms_px=math.nan, singular_values=sv)


def _check_points(uv: np.ndarray, weights: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    uv = np.asarray(uv, dtype=float)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"expected image points of shape (N, 2) px, got {uv.shape}")
    w = np.ones(len(uv)) if weights is None else np.asarray(weights, dtype=float).ravel()
    if w.shape != (len(uv),):
        raise ValueError(f"expected weights of shape ({len(uv)},), got {w.shape}")
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite and >= 0")
    keep = np.all(np.isfinite(uv), axis=1) & (w > 0)
    return uv[keep], w[keep]


def forgetting_weights(ages_frames: np.ndarray, gamma: float) -> np.ndarray:
    """Weights ``gamma^age`` (N,) for observation ages in frames (N,) (age 0: the newest)."""
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"forgetting_weights: expected gamma in (0, 1], got {gamma!r}")
    ages = np.asarray(ages_frames, dtype=float)
    if np.any(ages < 0):
        raise ValueError("forgetting_weights: ages must be >= 0")
    return gamma**ages


def fit_model1(
    uv: np.ndarray,
    weights: np.ndarray | None = None,
    rank_tol: float = 1e-9,
    degenerate_tol: float = 1e-8,
) -> CurveFit:
    """Weighted least-squares conic (model 1, eq. 10) by SVD.

    Parameters
    ----------
    uv : (N, 2) ball positions in the image, px (rows with NaN are ignored).
    weights : (N,) non-negative weights (None: all 1), e.g. :func:`forgetting_weights`.
    rank_tol, degenerate_tol : see :class:`TrajectoryFitConfig`.

    Returns
    -------
    CurveFit; ``success`` False with a reason for fewer than 5 points, points that lie on
    more than one conic (collinear, repeated, 4 on a line, ...), or a line-pair result.

    Notes
    -----
    A drag-free ball flies along a parabola in 3-D; a pinhole camera maps its plane to the
    image by a homography, so its image is a conic (papers/002, eq. 10)::

        a u^2 + b u v + c v^2 + d u + e v + f = 0

    "estimated from a set of past images in the sense of the least square errors by the
    singular value decomposition", with "weights for the observed data to reduce the
    contribution of a long past data". We minimise ``sum_k w_k (D_k . theta)^2`` with
    ``D_k = [u^2, uv, v^2, u, v, 1]`` subject to ``|theta| = 1``: the right singular vector of
    ``diag(sqrt(w)) D`` with the smallest singular value. The pixel coordinates are first
    moved to their weighted centroid and scaled to unit RMS radius (Hartley's normalisation: a
    similarity, field practice for algebraic conic fits; without it the columns differ by
    ~1e5 and the SVD loses digits).

    Examples
    --------
    Eight points on an ellipse (semi-axes 100 and 50 px about (320, 240)) are fitted exactly:

    >>> th = np.linspace(0.0, 2.0, 8)
    >>> fit = fit_model1(np.column_stack([320 + 100 * np.cos(th), 240 + 50 * np.sin(th)]))
    >>> fit.success, fit.curve.kind, bool(fit.rms_px < 1e-9)
    (True, 'ellipse', True)
    >>> np.round(fit.curve.closest([520.0, 240.0]).uv, 6).tolist()
    [420.0, 240.0]
    """
    uv, w = _check_points(uv, weights)
    n = len(uv)
    if n < 5:
        return _failed_fit(1, f"model 1 needs at least 5 points, got {n}", n, np.zeros(0))
    center, s = _normaliser(uv, w)
    x, y = s * (uv[:, 0] - center[0]), s * (uv[:, 1] - center[1])
    D = np.column_stack([x * x, x * y, y * y, x, y, np.ones(n)])  # rows of eq. 10
    sw = np.sqrt(w / np.max(w))
    # full_matrices so that Vt is 6 x 6 even for n = 5 (the null vector is its last row)
    _, sv, Vt = np.linalg.svd(sw[:, None] * D, full_matrices=True)
    if sv[4] < rank_tol * sv[0]:  # a second (near-)null direction: no unique conic
        why = "points do not determine a unique conic (collinear, repeated or too few distinct points)"
        return _failed_fit(1, why, n, sv)
    theta_n = Vt[-1]
    Cn = conic_matrix(theta_n)
    if abs(np.linalg.det(Cn)) < degenerate_tol * np.linalg.norm(Cn) ** 3:
        return _failed_fit(1, "the best conic is degenerate (a pair of lines)", n, sv)
    # back to pixels: C_px = M^-T C_n M^-1
    Minv = np.linalg.inv(_M(center, s))
    C_px = Minv.T @ Cn @ Minv
    coeffs = _coeffs_from_matrix(C_px)
    coeffs /= np.linalg.norm(coeffs)
    curve = ImageCurve(model=1, coeffs=coeffs, center_px=center, scale=s, anchor_uv=uv[-1])
    dist = curve.sampson_distance(uv)
    rms = math.sqrt(float(np.sum(w * dist**2) / np.sum(w)))
    return CurveFit(success=True, reason="", model=1, curve=curve, n_points=n, rms_px=rms, singular_values=sv)


def fit_model2(uv: np.ndarray, weights: np.ndarray | None = None, rank_tol: float = 1e-9) -> CurveFit:
    """Weighted least-squares fit of model 2 (eq. 11): ``a u^2 + b u + c + v = 0``.

    Parameters
    ----------
    uv : (N, 2) ball positions in the image, px (rows with NaN are ignored).
    weights : (N,) non-negative weights (None: all 1).
    rank_tol : see :class:`TrajectoryFitConfig`.

    Returns
    -------
    CurveFit; ``success`` False for fewer than 3 points or fewer than 3 distinct u values
    (e.g. a vertical line of points). Collinear points give a valid straight line (a = 0).

    Notes
    -----
    With few frames five conic coefficients are poorly determined (papers/002, Fig. 5), so the
    paper starts with the simplified curve of eq. 11, ``a u^2 + b u + c + v = 0``, fitted by
    weighted least squares (linear in a, b, c; solved with an SVD-based solver, which equals
    what the paper's "iterative weighted least square" converges to with the same weights).
    What model 2 assumes: v is a quadratic function of u, which is exact when (i) the
    projection is affine (weak perspective: the depth of the ball varies little along the path
    compared with its distance to the camera), so u(t) and v(t) are polynomials in t, and (ii)
    gravity projects onto the image v axis only (camera not rolled, image columns vertical),
    so u(t) is linear in t and v(t) quadratic. Under perspective it is an approximation whose
    error grows with the depth change and the camera roll; it cannot describe a path that
    doubles back in u (seen end-on).
    """
    uv, w = _check_points(uv, weights)
    n = len(uv)
    if n < 3:
        return _failed_fit(2, f"model 2 needs at least 3 points, got {n}", n, np.zeros(0))
    center, s = _normaliser(uv, w)
    x, y = s * (uv[:, 0] - center[0]), s * (uv[:, 1] - center[1])
    sw = np.sqrt(w / np.max(w))
    D = np.column_stack([x * x, x, np.ones(n)])
    Dw = sw[:, None] * D
    sv = np.linalg.svd(Dw, compute_uv=False)
    if sv[-1] < rank_tol * sv[0]:
        return _failed_fit(2, "model 2 needs at least 3 distinct u values (points on a vertical line or repeated)", n, sv)
    abc_n, *_ = np.linalg.lstsq(Dw, -sw * y, rcond=None)
    an, bn, cn = abc_n
    # back to pixels: s (v - cy) = -(an s^2 (u - cx)^2 + bn s (u - cx) + cn), i.e.
    # a u^2 + b u + c = an s (u - cx)^2 + bn (u - cx) + cn / s - cy
    cx, cy = center
    a = an * s
    b = bn - 2.0 * a * cx
    c = a * cx * cx - bn * cx + cn / s - cy
    curve = ImageCurve(model=2, coeffs=np.array([a, b, c]), center_px=center, scale=s, anchor_uv=uv[-1])
    res = uv[:, 1] + a * uv[:, 0] ** 2 + b * uv[:, 0] + c
    rms = math.sqrt(float(np.sum(w * res**2) / np.sum(w)))
    return CurveFit(success=True, reason="", model=2, curve=curve, n_points=n, rms_px=rms, singular_values=sv)
