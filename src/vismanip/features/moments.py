"""Point-based image moments of a polygon of image points and their interaction matrices.

References
----------
- Lecture "Vision for Robotic Manipulation" (papers/000), "Aerial Visual Manipulation",
  slide "Point-based Image Moments" (Lippiello, Cacace, Santamaria-Navarro, Andrade-Cetto,
  Trujillo, Rodriguez Esteves, Viguria, "Hybrid visual servoing with hierarchical task
  composition for aerial manipulation", RA-L 2016)::

      m_pq = sum_{i=1}^{m} (y_i - y_{i-1}) sigma_{i,pq}
      sigma_{i,pq} = sum_{k=0}^{p+1} sum_{j=0}^{q} a_kj f_x f_y,
      f_x = x_i^k x_{i-1}^{p+1-k},   f_y = y_i^j y_{i-1}^{q-j}
      L_m_pq = sum_i [sigma_{i,pq} (L_y_i - L_y_{i-1}) + (y_i - y_{i-1}) L_sigma_{i,pq}]

  The slide does not give ``a_kj``; :func:`moment_coefficients` derives it.
- The same closed form of a polygon's moments from its vertices: Singer, "A general approach
  to moment calculation for polygons and line segments", Pattern Recognition 26(7), 1993;
  Steger, "On the calculation of arbitrary moments of polygons", TU München report
  FGBV-96-05, 1996. Chaumette, "Image moments: a general and useful set of features for visual
  servoing", IEEE T-RO 20(4), 2004, gives the interaction matrix of the moments of the image of
  a planar region, 1/Z = A x + B y + C, in closed form from moments up to order p + q + 1; for a
  planar polygon the slide's edge sum gives the same matrix to rounding (checked in
  tests/features/test_moments.py). Tahri & Chaumette, "Point-based and region-based image
  moments for visual servoing of planar objects", IEEE T-RO 21(6), 2005, choose the six
  features used here (``MOMENT_FEATURE_NAMES``).

Conventions
-----------
Vertices ``xy`` are rows ``(N, 2)`` of normalised image coordinates (dimensionless, camera
frame ``cam``: x right, y down), in order around the polygon, the closing edge from vertex
``N-1`` back to vertex 0 implied (do not repeat the first vertex). Vertex ``i-1`` of vertex 0
is vertex ``N-1``.

Sign. The slide's sum is Green's theorem ``m_pq = oint x^{p+1} y^q / (p+1) dy``: positive
(the area integral ``iint x^p y^q dx dy``) when the vertices run counter-clockwise in the
(x, y) plane, i.e. the signed area ``0.5 sum (x_{i-1} y_i - x_i y_{i-1})`` is positive. With y
pointing down on the displayed image this is *clockwise as seen on the screen*. The other order
gives every moment with the opposite sign. :func:`polygon_moment`, :func:`polygon_moments` and
:func:`moment_interaction` return the signed (orientation-dependent) values of the slide;
:func:`centred_moments` and the feature functions multiply by the sign of ``m_00`` first, so
that they do not depend on the order of the vertices.

Interaction matrices: ``sdot = L v_c`` for static 3-D points seen by a camera moving with the
twist ``v_c = (v, omega)`` in ``cam`` (m/s, rad/s), built from the points' ``L`` of
:func:`vismanip.features.point.point_interaction_matrix` (rows ``2i``, ``2i+1`` of point i).
The Jacobians with respect to the points' own image velocities, ``d s / d xy`` (rows follow
``xy.reshape(-1)`` = ``(x_0, y_0, x_1, y_1, ...)``), serve points that move by themselves
(points carried by an arm: ``s_mr' = (d s / d xy) L_r q'``).
"""

from __future__ import annotations

from functools import lru_cache
from math import comb, factorial

import numpy as np

from ..types import as_vector
from .point import _check_xy_Z, point_interaction_matrix

__all__ = [
    "MOMENT_FEATURE_NAMES",
    "moment_coefficients",
    "polygon_moment",
    "polygon_moments",
    "centred_moments",
    "moment_interaction_from_points",
    "moment_interaction",
    "moment_jacobian_xy",
    "moment_features",
    "moment_features_jacobian_xy",
    "moment_features_interaction",
    "moment_feature_error",
]

# The 6-vector s_m of the slide ("s_mo, s_mr in R^6"; the slide does not list its entries).
# Our choice, after Tahri & Chaumette 2005 (and ViSP's vpFeatureMomentCommon, which implements
# it), with the centroid and area left unnormalised:
#   x_g, y_g  centroid m10/m00, m01/m00   -> mostly v_x, v_y (and omega_y, omega_x)
#   a         area m00                    -> mostly v_z (depth)
#   s_x, s_y  Tahri & Chaumette's invariants from 2nd and 3rd order centred moments
#             (ViSP's normalised form): invariant to image translation and scale, rotating as
#             a 2-vector under an image rotation; they carry omega_x, omega_y (perspective
#             tilt), which 2nd-order moments alone cannot separate from v_x, v_y
#   alpha     orientation 0.5 atan2(2 mu11, mu20 - mu02), rad -> omega_z
# Why unnormalised x_g, y_g, a instead of Tahri & Chaumette's x_n = a_n x_g, y_n = a_n y_g,
# a_n = Z* sqrt(a*/a): the lecture's error e_m = s_mr - s_mo compares two polygons measured in
# the same image (carried points against target points), so there is no desired depth Z* or
# desired area a* to normalise with; both polygons use the same map, and e_m = 0 means the
# same centroid, area, shape invariants and orientation. s_x, s_y are undefined when the
# second-order moments are isotropic (mu20 = mu02 and mu11 = 0: a square, a regular polygon):
# the functions raise ValueError there; use a polygon of distinct second moments (e.g. the
# rectangle of a bar's markers).
MOMENT_FEATURE_NAMES = ("x_g", "y_g", "a", "s_x", "s_y", "alpha")


def moment_coefficients(p: int, q: int) -> np.ndarray:
    """The slide's coefficients ``a_kj`` (p+2, q+1) of ``sigma_{i,pq}``.

    Derivation (Green's theorem on the edge from vertex ``i-1`` to vertex ``i``).
    ``iint x^p y^q dx dy = oint x^{p+1} y^q / (p+1) dy`` over the positively oriented boundary.
    On the edge, ``x(t) = (1-t) x_{i-1} + t x_i``, ``y(t) = (1-t) y_{i-1} + t y_i``,
    ``dy = (y_i - y_{i-1}) dt``, ``t in [0, 1]``, so the edge contributes
    ``(y_i - y_{i-1}) sigma_{i,pq}`` with

        sigma_{i,pq} = 1/(p+1) int_0^1 [(1-t) x_{i-1} + t x_i]^{p+1} [(1-t) y_{i-1} + t y_i]^q dt.

    The binomial theorem gives ``[..]^{p+1} = sum_k C(p+1, k) x_i^k x_{i-1}^{p+1-k}
    t^k (1-t)^{p+1-k}`` and ``[..]^q = sum_j C(q, j) y_i^j y_{i-1}^{q-j} t^j (1-t)^{q-j}``:
    the products are the slide's ``f_x f_y`` times ``t^{k+j} (1-t)^{p+q+1-k-j}``, whose integral
    is the beta function ``B(k+j+1, p+q+2-k-j) = (k+j)! (p+q+1-k-j)! / (p+q+2)!``. Hence

        a_kj = C(p+1, k) C(q, j) (k+j)! (p+q+1-k-j)! / ((p+1) (p+q+2)!).

    This is Steger's (1996) and Singer's (1993) polygon-moment formula. ``p = q = 0`` gives
    ``a_00 = a_10 = 1/2``: ``m_00 = sum (y_i - y_{i-1}) (x_i + x_{i-1}) / 2``, the trapezoid
    (shoelace) area.

    Parameters
    ----------
    p, q : orders (int >= 0).

    Returns
    -------
    a : (p+2, q+1) ``a[k, j] = a_kj`` (dimensionless).

    Examples
    --------
    >>> moment_coefficients(0, 0)
    array([[0.5],
           [0.5]])
    >>> np.round(moment_coefficients(1, 0) * 6, 6)  # m_10: (x0^2 + x0 x1 + x1^2) / 6
    array([[1.],
           [1.],
           [1.]])
    """
    return _coefficients(_check_order("p", p), _check_order("q", q)).copy()


@lru_cache(maxsize=None)
def _coefficients(p: int, q: int) -> np.ndarray:
    """:func:`moment_coefficients`, computed once per order (read-only)."""
    den = (p + 1) * factorial(p + q + 2)
    a = np.empty((p + 2, q + 1))
    for k in range(p + 2):
        for j in range(q + 1):
            a[k, j] = comb(p + 1, k) * comb(q, j) * factorial(k + j) * factorial(p + q + 1 - k - j) / den
    a.flags.writeable = False
    return a


def _check_order(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name}: expected an integer moment order >= 0, got {value!r}")
    return int(value)


def _check_polygon(xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 3:
        raise ValueError(f"xy: expected (N, 2) polygon vertices with N >= 3, got shape {np.shape(xy)}")
    if not np.all(np.isfinite(xy)):
        raise ValueError("xy: expected finite normalised coordinates, got NaN or inf")
    return xy


def _powers(x: np.ndarray, e: int) -> np.ndarray:
    """(e+1, N) rows ``x**0 ... x**e`` (``0**0 = 1``)."""
    return np.vstack([x**k for k in range(e + 1)])


def _edge_sigma(xy: np.ndarray, p: int, q: int) -> tuple[np.ndarray, ...]:
    """Per edge i (from vertex i-1 to vertex i): ``sigma_{i,pq}`` and its partial derivatives
    with respect to ``x_i, x_{i-1}, y_i, y_{i-1}``, each (N,), and ``y_i - y_{i-1}`` (N,)."""
    x1, y1 = xy[:, 0], xy[:, 1]  # vertex i
    x0, y0 = np.roll(x1, 1), np.roll(y1, 1)  # vertex i-1
    a = _coefficients(p, q)
    X1, X0, Y1, Y0 = _powers(x1, p + 1), _powers(x0, p + 1), _powers(y1, q), _powers(y0, q)
    k = np.arange(p + 2)[:, None]
    j = np.arange(q + 1)[:, None]
    Fx = X1 * X0[::-1]  # f_x[k] = x_i^k x_{i-1}^{p+1-k}
    Fy = Y1 * Y0[::-1]  # f_y[j] = y_i^j y_{i-1}^{q-j}
    zx, zy = np.zeros((1, len(xy))), np.zeros((1, len(xy)))
    dFx_dx1 = k * np.vstack([zx, X1[:-1]]) * X0[::-1]  # k x_i^{k-1} x_{i-1}^{p+1-k}
    dFx_dx0 = X1 * ((p + 1 - k) * np.vstack([X0[:-1][::-1], zx]))  # (p+1-k) x_i^k x_{i-1}^{p-k}
    dFy_dy1 = j * np.vstack([zy, Y1[:-1]]) * Y0[::-1]
    dFy_dy0 = Y1 * ((q - j) * np.vstack([Y0[:-1][::-1], zy]))
    sigma = np.einsum("kj,kn,jn->n", a, Fx, Fy)
    ds_dx1 = np.einsum("kj,kn,jn->n", a, dFx_dx1, Fy)
    ds_dx0 = np.einsum("kj,kn,jn->n", a, dFx_dx0, Fy)
    ds_dy1 = np.einsum("kj,kn,jn->n", a, Fx, dFy_dy1)
    ds_dy0 = np.einsum("kj,kn,jn->n", a, Fx, dFy_dy0)
    return sigma, ds_dx1, ds_dx0, ds_dy1, ds_dy0, y1 - y0


def polygon_moment(xy: np.ndarray, p: int, q: int) -> float:
    """The slide's point-based moment ``m_pq = sum_i (y_i - y_{i-1}) sigma_{i,pq}``.

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates (N >= 3; module doc for the
        order and the implied closing edge).
    p, q : orders (int >= 0).

    Returns
    -------
    m_pq : ``iint x^p y^q dx dy`` over the polygon (units of ``xy^{p+q+2}``), positive for
        counter-clockwise vertices in the (x, y) plane (clockwise on a y-down screen),
        negative for the other order.

    Examples
    --------
    The unit square, counter-clockwise in (x, y), then reversed:

    >>> sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> polygon_moment(sq, 0, 0), polygon_moment(sq, 1, 0), polygon_moment(sq[::-1], 0, 0)
    (1.0, 0.5, -1.0)
    """
    xy = _check_polygon(xy)
    sigma, *_, dy = _edge_sigma(xy, _check_order("p", p), _check_order("q", q))
    return float(dy @ sigma)


def polygon_moments(xy: np.ndarray, order: int) -> np.ndarray:
    """The table of signed moments ``M[p, q] = m_pq`` for ``p + q <= order``.

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates.
    order : highest total order ``p + q`` (int >= 0).

    Returns
    -------
    M : (order+1, order+1); entries with ``p + q > order`` are NaN.

    Examples
    --------
    >>> tri = np.array([[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]])
    >>> M = polygon_moments(tri, 1)
    >>> np.round(M, 4)  # area 0.045, centroid (0.1, 0.1)
    array([[0.045 , 0.0045],
           [0.0045,    nan]])
    """
    xy = _check_polygon(xy)
    order = _check_order("order", order)
    M = np.full((order + 1, order + 1), np.nan)
    for p in range(order + 1):
        for q in range(order + 1 - p):
            M[p, q] = polygon_moment(xy, p, q)
    return M


def moment_interaction_from_points(xy: np.ndarray, L_points: np.ndarray, p: int, q: int) -> np.ndarray:
    """The slide's ``L_m_pq = sum_i [sigma_i (L_y_i - L_y_{i-1}) + (y_i - y_{i-1}) L_sigma_i]``.

    ``L_sigma_i = (d sigma_i / d x_i) L_x_i + (d sigma_i / d x_{i-1}) L_x_{i-1}
    + (d sigma_i / d y_i) L_y_i + (d sigma_i / d y_{i-1}) L_y_{i-1}``, with ``L_x_i`` and
    ``L_y_i`` the rows of point i in ``L_points``.

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates.
    L_points : (2N, c) the points' Jacobian with respect to any velocity ``zeta`` (c,):
        ``xy_dot.reshape(-1) = L_points zeta`` (rows ``2i``, ``2i+1``: point i's x, y). The
        camera twist's (:func:`~vismanip.features.point.point_interaction_matrix`), an arm's
        joint velocities' (``L_r``), or the identity (then the result is ``d m_pq / d xy``).

    Returns
    -------
    L_m_pq : (1, c) with ``m_pq_dot = L_m_pq zeta`` (signed as :func:`polygon_moment`).
    """
    xy = _check_polygon(xy)
    L = np.asarray(L_points, dtype=float)
    if L.ndim != 2 or L.shape[0] != 2 * len(xy):
        raise ValueError(f"L_points: expected a ({2 * len(xy)}, c) matrix for {len(xy)} points, got shape {L.shape}")
    sigma, ds_dx1, ds_dx0, ds_dy1, ds_dy0, dy = _edge_sigma(xy, _check_order("p", p), _check_order("q", q))
    L_x, L_y = L[0::2], L[1::2]  # (N, c): point i
    L_xp, L_yp = np.roll(L_x, 1, axis=0), np.roll(L_y, 1, axis=0)  # point i-1
    L_sigma = ds_dx1[:, None] * L_x + ds_dx0[:, None] * L_xp + ds_dy1[:, None] * L_y + ds_dy0[:, None] * L_yp
    return (sigma @ (L_y - L_yp) + dy @ L_sigma)[None, :]


def moment_interaction(xy: np.ndarray, Z: np.ndarray | float, p: int, q: int) -> np.ndarray:
    """``L_m_pq`` (1, 6) of the polygon of static points with respect to the camera twist.

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates.
    Z : scalar or (N,) the vertices' depths, m (> 0).
    p, q : orders.

    Returns
    -------
    L_m_pq : (1, 6) with ``m_pq_dot = L_m_pq (v, omega)``, the camera twist in ``cam``
        (m/s, rad/s); signed as :func:`polygon_moment`.

    Examples
    --------
    The area of a fronto-parallel square 2 m ahead grows as the camera approaches it
    (``a_dot = 2 a v_z / Z``, Chaumette 2004):

    >>> sq = 0.1 * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    >>> np.round(moment_interaction(sq, 2.0, 0, 0), 6) + 0.0
    array([[0.  , 0.  , 0.04, 0.  , 0.  , 0.  ]])
    """
    xy = _check_polygon(xy)
    xy, Z = _check_xy_Z(xy, Z)
    return moment_interaction_from_points(xy, point_interaction_matrix(xy, Z), p, q)


def moment_jacobian_xy(xy: np.ndarray, p: int, q: int) -> np.ndarray:
    """``d m_pq / d xy`` (1, 2N), columns ``(x_0, y_0, x_1, y_1, ...)`` (the slide's sum with
    the identity as the points' Jacobian)."""
    xy = _check_polygon(xy)
    return _moment_and_gradient(xy, _check_order("p", p), _check_order("q", q))[1][None, :]


def _oriented(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """The vertices and the sign of their signed area (error on a degenerate polygon)."""
    xy = _check_polygon(xy)
    m00 = polygon_moment(xy, 0, 0)
    scale = float(np.max(np.ptp(xy, axis=0))) ** 2
    if not abs(m00) > 1e-12 * scale or scale == 0.0:
        raise ValueError(f"xy: expected a polygon of non-zero area, got signed area {m00:.3g}")
    return xy, float(np.sign(m00))


def _centred_and_grad(xy: np.ndarray, order: int, grad: bool = True) -> tuple[dict, dict, np.ndarray, np.ndarray]:
    """Orientation-free centred moments ``mu[p, q]`` and ``d mu / d xy`` (2N,), and the
    centroid with its Jacobian (2, 2N).

    ``mu_pq(xy) = m_pq(xy - g(xy))`` with ``g = (m10, m01) / m00``; by the chain rule
    ``d mu / d xy = G - (sum_i G_x_i) d x_g / d xy - (sum_i G_y_i) d y_g / d xy`` where ``G``
    is ``d m_pq / d xy`` at the centred vertices. ``grad=False`` skips them (zeros)."""
    xy, sgn = _oriented(xy)
    m, dm = {}, {}
    for pq in [(0, 0), (1, 0), (0, 1)]:
        v, dv = _moment_and_gradient(xy, *pq)
        m[pq], dm[pq] = sgn * v, sgn * dv
    g = np.array([m[1, 0], m[0, 1]]) / m[0, 0]
    dg = np.vstack([(dm[1, 0] - g[0] * dm[0, 0]) / m[0, 0], (dm[0, 1] - g[1] * dm[0, 0]) / m[0, 0]])
    c = xy - g
    mu, dmu = {}, {}
    for p in range(order + 1):
        for q in range(order + 1 - p):
            v, G = _moment_and_gradient(c, p, q)
            mu[p, q], G = sgn * v, sgn * G
            dmu[p, q] = G - G[0::2].sum() * dg[0] - G[1::2].sum() * dg[1] if grad else np.zeros(xy.size)
    return mu, dmu, g, dg


def _moment_and_gradient(xy: np.ndarray, p: int, q: int) -> tuple[float, np.ndarray]:
    """``m_pq`` and ``d m_pq / d xy`` (2N,) from one pass over the edges: the slide's sum with
    the identity as the points' Jacobian (:func:`moment_interaction_from_points` with
    ``L_points = I``), written out. Vertex
    i enters edge i (as its end: ``dy_i = y_i - y_{i-1}``) and edge i+1 (as its start)."""
    sigma, ds_dx1, ds_dx0, ds_dy1, ds_dy0, dy = _edge_sigma(xy, p, q)
    dy_next, sigma_next = np.roll(dy, -1), np.roll(sigma, -1)
    grad = np.empty(xy.size)
    grad[0::2] = dy * ds_dx1 + dy_next * np.roll(ds_dx0, -1)
    grad[1::2] = sigma - sigma_next + dy * ds_dy1 + dy_next * np.roll(ds_dy0, -1)
    return float(dy @ sigma), grad


def centred_moments(xy: np.ndarray, order: int) -> np.ndarray:
    """Centred moments ``mu_pq = iint (x - x_g)^p (y - y_g)^q dx dy`` for ``p + q <= order``,
    independent of the vertices' orientation.

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates (non-zero area).
    order : highest total order (int >= 0).

    Returns
    -------
    mu : (order+1, order+1); NaN where ``p + q > order``.

    Examples
    --------
    >>> rect = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.2], [0.0, 0.2]])
    >>> mu = centred_moments(rect[::-1], 2)  # either order: a^3 b / 12, a b^3 / 12
    >>> float(np.round(mu[2, 0], 6)), float(np.round(mu[0, 2], 6)), float(np.round(mu[1, 1], 9)) + 0.0
    (0.001067, 0.000267, 0.0)
    """
    order = _check_order("order", order)
    mu, *_ = _centred_and_grad(xy, order, grad=False)
    out = np.full((order + 1, order + 1), np.nan)
    for (p, q), v in mu.items():
        out[p, q] = v
    return out


def _invariants_and_grad(a: float, mu: dict, dmu: dict, da: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(s_x, s_y, alpha)`` (3,) and their Jacobian (3, 2N) from the area and centred moments.

    Tahri & Chaumette 2005 in ViSP's normalised form (vpMomentCInvariant::calcSxSyNormalized):
    ``II3 = mu20 + mu02``, ``cn1 = (mu20 - mu02) / II3``, ``sn1 = 2 mu11 / II3``,
    ``d = sqrt(a) / II3^1.5``, ``cn2 = (mu03 - 3 mu21) d``, ``sn2 = (mu30 - 3 mu12) d``,
    ``cn3 = cn1^2 - sn1^2``, ``sn3 = 2 sn1 cn1``, ``In1 = cn1^2 + sn1^2``,
    ``s_x = (cn2 cn3 + sn2 sn3) / In1``, ``s_y = (sn2 cn3 - cn2 sn3) / In1``;
    ``alpha = 0.5 atan2(2 mu11, mu20 - mu02)`` (Chaumette 2004)."""
    II3 = mu[2, 0] + mu[0, 2]
    dII3 = dmu[2, 0] + dmu[0, 2]
    cn1, sn1 = (mu[2, 0] - mu[0, 2]) / II3, 2.0 * mu[1, 1] / II3
    dcn1 = (dmu[2, 0] - dmu[0, 2]) / II3 - cn1 * dII3 / II3
    dsn1 = 2.0 * dmu[1, 1] / II3 - sn1 * dII3 / II3
    In1 = cn1 * cn1 + sn1 * sn1
    if not In1 > 1e-10:
        raise ValueError(
            "xy: s_x, s_y and alpha are undefined for a polygon with isotropic second moments "
            f"(mu20 = mu02, mu11 = 0: a square, a regular polygon), got (cn1, sn1) = ({cn1:.3g}, {sn1:.3g})"
        )
    d = np.sqrt(a) / II3**1.5
    dd = d * (0.5 * da / a - 1.5 * dII3 / II3)
    cn2, sn2 = (mu[0, 3] - 3.0 * mu[2, 1]) * d, (mu[3, 0] - 3.0 * mu[1, 2]) * d
    dcn2 = (dmu[0, 3] - 3.0 * dmu[2, 1]) * d + (mu[0, 3] - 3.0 * mu[2, 1]) * dd
    dsn2 = (dmu[3, 0] - 3.0 * dmu[1, 2]) * d + (mu[3, 0] - 3.0 * mu[1, 2]) * dd
    cn3, sn3 = cn1 * cn1 - sn1 * sn1, 2.0 * sn1 * cn1
    dcn3, dsn3 = 2.0 * (cn1 * dcn1 - sn1 * dsn1), 2.0 * (dsn1 * cn1 + sn1 * dcn1)
    dIn1 = 2.0 * (cn1 * dcn1 + sn1 * dsn1)
    num_x, num_y = cn2 * cn3 + sn2 * sn3, sn2 * cn3 - cn2 * sn3
    dnum_x = dcn2 * cn3 + cn2 * dcn3 + dsn2 * sn3 + sn2 * dsn3
    dnum_y = dsn2 * cn3 + sn2 * dcn3 - dcn2 * sn3 - cn2 * dsn3
    s_x, s_y = num_x / In1, num_y / In1
    ds_x, ds_y = dnum_x / In1 - s_x * dIn1 / In1, dnum_y / In1 - s_y * dIn1 / In1
    # alpha = 0.5 atan2(sn1, cn1) (II3 > 0 cancels); d atan2(Y, X) = (X dY - Y dX) / (X^2 + Y^2)
    alpha = 0.5 * np.arctan2(sn1, cn1)
    dalpha = 0.5 * (cn1 * dsn1 - sn1 * dcn1) / In1
    return np.array([s_x, s_y, alpha]), np.vstack([ds_x, ds_y, dalpha])


def _features_and_jacobian(xy: np.ndarray, grad: bool = True) -> tuple[np.ndarray, np.ndarray]:
    mu, dmu, g, dg = _centred_and_grad(xy, 3, grad)
    a, da = mu[0, 0], dmu[0, 0]  # the centred m00 is the (oriented) area
    inv, dinv = _invariants_and_grad(a, mu, dmu, da)
    s = np.array([g[0], g[1], a, *inv])
    return s, np.vstack([dg, da[None, :], dinv])


def moment_features(xy: np.ndarray) -> np.ndarray:
    """The 6-vector ``s_m = (x_g, y_g, a, s_x, s_y, alpha)`` of a polygon (``MOMENT_FEATURE_NAMES``).

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates, either orientation; second
        moments not isotropic (module comment at ``MOMENT_FEATURE_NAMES``).

    Returns
    -------
    s_m : (6,) centroid (normalised coordinates), area (normalised units squared), s_x, s_y
        (dimensionless), alpha (rad, in (-pi/2, pi/2], from x toward y: clockwise on a y-down
        screen).

    Examples
    --------
    >>> rect = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.2], [0.0, 0.2]])
    >>> np.round(moment_features(rect), 4) + 0.0  # centrally symmetric: s_x = s_y = 0
    array([0.2 , 0.1 , 0.08, 0.  , 0.  , 0.  ])
    """
    return _features_and_jacobian(xy, grad=False)[0]


def moment_features_jacobian_xy(xy: np.ndarray) -> np.ndarray:
    """``d s_m / d xy`` (6, 2N), columns ``(x_0, y_0, x_1, y_1, ...)``: for points that move by
    themselves (carried by an arm, ``s_mr' = (d s_m / d xy) L_r q'``)."""
    return _features_and_jacobian(xy)[1]


def moment_features_interaction(xy: np.ndarray, Z: np.ndarray | float) -> np.ndarray:
    """``L_s_m`` (6, 6) of :func:`moment_features` for static points and the camera twist.

    Parameters
    ----------
    xy : (N, 2) polygon vertices, normalised image coordinates.
    Z : scalar or (N,) the vertices' depths, m (> 0).

    Returns
    -------
    L : (6, 6) with ``s_m_dot = L (v, omega)``, the camera twist in ``cam`` (m/s, rad/s);
        rows in ``MOMENT_FEATURE_NAMES`` order. Each row is the slide's edge sum
        (:func:`moment_interaction_from_points`) chained through the features' formulas.

    Examples
    --------
    >>> rect = 0.1 * np.array([[-2.0, -1.0], [2.0, -1.0], [2.0, 1.0], [-2.0, 1.0]])
    >>> L = moment_features_interaction(rect, 1.0)
    >>> np.round(L[[2, 5]], 3) + 0.0  # area: v_z only; alpha: omega_z only (Chaumette 2004)
    array([[ 0.  ,  0.  ,  0.16,  0.  ,  0.  ,  0.  ],
           [ 0.  ,  0.  ,  0.  ,  0.  ,  0.  , -1.  ]])
    """
    xy = _check_polygon(xy)
    xy, Z = _check_xy_Z(xy, Z)
    return moment_features_jacobian_xy(xy) @ point_interaction_matrix(xy, Z)


def moment_feature_error(s_m: np.ndarray, s_m_star: np.ndarray) -> np.ndarray:
    """``s_m - s_m_star`` (6,) with the orientation difference wrapped into [-pi/2, pi/2)
    (``alpha`` is defined modulo pi). The lecture's ``e_m = s_mr - s_mo`` is
    ``moment_feature_error(s_mr, s_mo)``.

    >>> e = moment_feature_error([0, 0, 0.1, 0, 0, 1.5], [0, 0, 0.1, 0, 0, -1.5])
    >>> round(float(e[5]), 4)
    -0.1416
    """
    e = as_vector("s_m", s_m, 6) - as_vector("s_m_star", s_m_star, 6)
    e[5] = (e[5] + np.pi / 2) % np.pi - np.pi / 2
    return e
