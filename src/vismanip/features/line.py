"""The image line feature (rho, theta) of a 3-D line and its interaction matrix.

References
----------
- Espiau, Chaumette, Rives, "A new approach to visual servoing in robotics", IEEE Trans.
  Robotics and Automation 8(3), 1992, Sec. IV-C (lines); Chaumette, "La relation
  vision-commande", PhD thesis, Rennes 1990; written in the same form in ViSP's
  ``vpFeatureLine::interaction`` and in Chaumette & Hutchinson, "Visual servo control, Part I",
  IEEE RAM 2006 (which cites these for lines).
- Used by Dune et al. (papers/001), Sec. II.B.1: the epipolar line of the click, kept horizontal
  and centred in the eye-in-hand view (:mod:`vismanip.servo.redundant`).

Conventions
-----------
Normalised image coordinates ``(x, y) = (X/Z, Y/Z)`` in the optical frame ``cam`` (x right,
y down, z forward). An image line is ``x cos(theta) + y sin(theta) = rho``: ``(cos theta,
sin theta)`` is its unit normal and ``rho`` its signed distance from the principal point. The
pair ``(rho, theta)`` and ``(-rho, theta + pi)`` are the same line; here ``theta`` is kept in
``[0, pi)`` (normal pointing into the lower half, ``sin theta >= 0``), so a *horizontal* line
(``y = const``) has ``theta = pi/2`` and ``rho = y``: the chart is smooth around horizontal lines,
its seam is at vertical lines (``theta`` = 0 or pi), which the epipolar scan never aims for.

A 3-D line is given in ``cam`` by Plücker coordinates ``(u, m)``: a unit direction ``u`` and
its moment ``m = p x u`` for any point ``p`` of the line, m. ``m`` is the normal of the
*interpretation plane* (the plane through the optical centre and the line), so the image line is
``m_x x + m_y y + m_z = 0``.

Interaction matrix (Espiau et al. 1992): with any plane ``A X + B Y + C Z + D = 0`` that
contains the 3-D line and not the optical centre (``D != 0``),

    lambda_rho   = (A rho cos(theta) + B rho sin(theta) + C) / D
    lambda_theta = (A sin(theta) - B cos(theta)) / D
    L_rho   = [lambda_rho cos,   lambda_rho sin,   -lambda_rho rho,   (1 + rho^2) sin, -(1 + rho^2) cos,  0]
    L_theta = [lambda_theta cos, lambda_theta sin, -lambda_theta rho, -rho cos,        -rho sin,         -1]

so that ``d/dt (rho, theta) = L v_c`` for a static line and the camera twist ``v_c = (v, omega)``
in ``cam`` (the convention of :mod:`vismanip.features.point`). The tests check both rows against
finite differences of a moving camera.
"""

from __future__ import annotations

import numpy as np

from ..types import as_vector

__all__ = [
    "image_line_rho_theta",
    "line_feature",
    "line_interaction_from_plucker",
    "line_interaction_matrix",
    "plucker_from_planes",
    "plucker_from_points",
    "transform_plucker",
]


def image_line_rho_theta(abc) -> np.ndarray:
    """``(rho, theta)`` of the image line ``a x + b y + c = 0`` (normalised coordinates),
    ``theta`` in ``[0, pi)``.

    >>> np.round(image_line_rho_theta([0.0, 2.0, -0.2]), 4)  # y = 0.1: horizontal
    array([0.1   , 1.5708])
    >>> np.round(image_line_rho_theta([0.0, -1.0, 0.1]), 4)  # the same line
    array([0.1   , 1.5708])
    """
    a, b, c = as_vector("abc", abc, 3)
    n = np.hypot(a, b)
    if n < 1e-12:
        raise ValueError(f"abc: expected a line (a, b not both zero), got {[a, b, c]}")
    if b < 0 or (b == 0 and a < 0):
        a, b, c = -a, -b, -c
    theta = float(np.arctan2(b, a))
    if theta >= np.pi:  # a < 0, b = +0
        theta -= np.pi
    return np.array([-c / n, theta])


def plucker_from_points(P, Q) -> tuple[np.ndarray, np.ndarray]:
    """Plücker coordinates ``(u, m)`` (unit direction, moment ``P x u``, m) of the line through
    the points ``P`` and ``Q`` (3,), m.

    >>> u, m = plucker_from_points([0.0, 0.1, 1.0], [1.0, 0.1, 1.0])
    >>> u, np.round(m, 6) + 0.0
    (array([1., 0., 0.]), array([ 0. ,  1. , -0.1]))
    """
    P, Q = as_vector("P", P, 3), as_vector("Q", Q, 3)
    d = Q - P
    n = np.linalg.norm(d)
    if n < 1e-12:
        raise ValueError(f"P, Q: expected two distinct points, got {P.tolist()} twice")
    u = d / n
    return u, np.cross(P, u)


def plucker_from_planes(plane1, plane2) -> tuple[np.ndarray, np.ndarray]:
    """Plücker coordinates of the intersection of two planes ``(A, B, C, D)``:
    ``A X + B Y + C Z + D = 0``.

    >>> u, m = plucker_from_planes([0.0, 1.0, 0.0, -0.1], [0.0, 0.0, 1.0, -1.0])  # y=0.1, z=1
    >>> u + 0.0, np.round(m, 6) + 0.0
    (array([1., 0., 0.]), array([ 0. ,  1. , -0.1]))
    """
    p1, p2 = as_vector("plane1", plane1, 4), as_vector("plane2", plane2, 4)
    n1, n2 = p1[:3], p2[:3]
    d = np.cross(n1, n2)
    nd = np.linalg.norm(d)
    if nd < 1e-12:
        raise ValueError(f"plane1, plane2: expected two non-parallel planes, got {p1.tolist()}, {p2.tolist()}")
    u = d / nd
    # the line's point nearest the origin: n1.X = -D1, n2.X = -D2, u.X = 0
    X = np.linalg.solve(np.vstack([n1, n2, u]), [-p1[3], -p2[3], 0.0])
    return u, np.cross(X, u)


def transform_plucker(T_b_a: np.ndarray, u_a, m_a) -> tuple[np.ndarray, np.ndarray]:
    """A line's Plücker coordinates from frame a to frame b: ``u_b = R u_a``,
    ``m_b = R m_a + t x (R u_a)`` with ``T_b_a = [R t]``."""
    T = np.asarray(T_b_a, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_b_a: expected shape (4, 4), got {T.shape}")
    R, t = T[:3, :3], T[:3, 3]
    u_b = R @ as_vector("u_a", u_a, 3)
    return u_b, R @ as_vector("m_a", m_a, 3) + np.cross(t, u_b)


def _check_plucker(u, m) -> tuple[np.ndarray, np.ndarray]:
    u, m = as_vector("u", u, 3), as_vector("m", m, 3)
    nu = np.linalg.norm(u)
    if nu < 1e-12:
        raise ValueError(f"u: expected a non-zero line direction, got {u.tolist()}")
    u, m = u / nu, m / nu
    if abs(u @ m) > 1e-9 * max(1.0, np.linalg.norm(m)):
        raise ValueError(f"u, m: expected Plücker coordinates with u . m = 0, got {float(u @ m):.3g}")
    if np.linalg.norm(m) < 1e-12:
        raise ValueError("m: the line passes through the optical centre (m = 0): its image is a point")
    if np.hypot(m[0], m[1]) < 1e-12:
        raise ValueError("m: the line lies in the plane Z = 0 through the optical centre: no image line")
    return u, m


def line_feature(u, m) -> np.ndarray:
    """``s = (rho, theta)`` of the 3-D line ``(u, m)`` (Plücker, in ``cam``) in the image.

    >>> np.round(line_feature([1.0, 0.0, 0.0], [0.0, 1.0, -0.1]), 4)  # y = 0.1 at Z = 1
    array([0.1   , 1.5708])
    """
    u, m = _check_plucker(u, m)
    return image_line_rho_theta(m)


def line_interaction_matrix(rho: float, theta: float, plane) -> np.ndarray:
    """Interaction matrix (2, 6) of ``(rho, theta)`` (rows L_rho, L_theta; module doc).

    Parameters
    ----------
    rho, theta : the image line (normalised coordinates; rad).
    plane : ``(A, B, C, D)`` of a plane in ``cam`` that contains the 3-D line, with D != 0 (m).

    >>> np.round(line_interaction_matrix(0.1, np.pi / 2, [0.0, 1.0, 0.0, -0.1]), 4) + 0.0  # Y = 0.1
    array([[ 0.  , -1.  ,  0.1 ,  1.01,  0.  ,  0.  ],
           [ 0.  ,  0.  ,  0.  ,  0.  , -0.1 , -1.  ]])
    """
    A, B, C, D = as_vector("plane", plane, 4)
    if abs(D) < 1e-12:
        raise ValueError(f"plane: expected D != 0 (a plane not through the optical centre), got {D!r}")
    co, si = np.cos(theta), np.sin(theta)
    l_rho = (A * rho * co + B * rho * si + C) / D
    l_theta = (A * si - B * co) / D
    return np.array([
        [l_rho * co, l_rho * si, -l_rho * rho, (1.0 + rho**2) * si, -(1.0 + rho**2) * co, 0.0],
        [l_theta * co, l_theta * si, -l_theta * rho, -rho * co, -rho * si, -1.0],
    ])


def line_interaction_from_plucker(u, m) -> tuple[np.ndarray, np.ndarray]:
    """``(s, L)``: the feature (2,) and its interaction matrix (2, 6) of a 3-D line in ``cam``.

    The plane of the interaction matrix is the one through the line perpendicular to the
    interpretation plane: normal ``p0`` (the line's point nearest the optical centre,
    ``p0 = u x m``), ``D = -|p0|^2``.

    >>> s, L = line_interaction_from_plucker([1.0, 0.0, 0.0], [0.0, 1.0, -0.1])
    >>> L.shape, np.round(s, 4)
    ((2, 6), array([0.1   , 1.5708]))
    """
    u, m = _check_plucker(u, m)
    s = image_line_rho_theta(m)
    p0 = np.cross(u, m)
    return s, line_interaction_matrix(s[0], s[1], np.append(p0, -(p0 @ p0)))
