"""The image point feature and its interaction matrix.

References
----------
- Lecture "Vision for Robotic Manipulation" (papers/000), section "3D Monocular Robotic Ball
  Catching", slide 14/54 (the notation and control slides before it): the ball centroid's
  normalised image coordinates ``s = [X, Y]^T``, the ball position in the camera frame
  ``p_o^c = z^c [X, Y, 1]^T``, the camera twist ``v_c^c = [pdot_c^c; omega_c^c]`` expressed in
  the camera frame, and the interaction matrix split as ``L_s = [L_sp  L_so]`` (translational
  and rotational columns), which the partitioned control law needs separately.
- Chaumette & Hutchinson, "Visual servo control, Part I: Basic approaches", IEEE RAM 2006,
  eq. (11) (written out at :func:`point_interaction_split`).

Camera motion: ``sdot = L_s v_c`` for a static point, with ``v_c = (v, omega)`` the velocity of
the camera frame's origin and its angular velocity, both expressed in the camera frame ``cam``
(optical: x right, y down, z forward). Coordinates are normalised: ``xy = (X/Z, Y/Z)``
(dimensionless), depth ``Z`` in metres.

Stacking: for N points the matrices are (2N, 6) (or (2N, 3) for a half) with the rows of point
i at 2i, 2i + 1, following the row order of the stacked feature vector (DESIGN.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "project_normalized",
    "point_interaction_matrix",
    "point_interaction_split",
    "PointFeature",
]


def _check_xy_Z(xy: np.ndarray, Z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim == 1:
        xy = xy[None, :]
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy: expected normalised coordinates of shape (2,) or (N, 2), got {np.shape(xy)}")
    Z = np.broadcast_to(np.asarray(Z, dtype=float), (len(xy),)) if np.ndim(Z) == 0 else np.asarray(Z, dtype=float)
    if Z.shape != (len(xy),):
        raise ValueError(f"Z: expected a scalar or ({len(xy)},) depths, got shape {Z.shape}")
    if not np.all(np.isfinite(Z)) or np.any(Z <= 0):
        raise ValueError(f"Z: expected finite depths > 0 m (point in front of the camera), got {Z.tolist()}")
    if not np.all(np.isfinite(xy)):
        raise ValueError("xy: expected finite normalised coordinates, got NaN or inf")
    return xy, Z


def project_normalized(p_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised coordinates and depth of points in the camera frame.

    Parameters
    ----------
    p_cam : (3,) or (N, 3) points in ``cam``, m; Z must be > 0.

    Returns
    -------
    xy : (2,) or (N, 2) ``(X/Z, Y/Z)``.
    Z : float or (N,) depth along the optical axis, m.

    Examples
    --------
    >>> project_normalized([0.2, -0.1, 2.0])
    (array([ 0.1 , -0.05]), 2.0)
    """
    p = np.asarray(p_cam, dtype=float)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    if p.shape[1] != 3:
        raise ValueError(f"p_cam: expected shape (3,) or (N, 3), got {np.shape(p_cam)}")
    Z = p[:, 2]
    if np.any(~(Z > 0)):
        raise ValueError(f"p_cam: expected points in front of the camera (Z > 0 m), got Z = {Z.tolist()}")
    xy = p[:, :2] / Z[:, None]
    return (xy[0], float(Z[0])) if single else (xy, Z)


def point_interaction_split(xy: np.ndarray, Z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Translational and rotational halves ``(L_sp, L_so)`` of the point interaction matrix.

    Lecture slide 14/54: ``L_s = [L_sp  L_so]``. ``L_sp`` (the columns of the camera's linear
    velocity) depends on the depth; ``L_so`` (angular velocity) depends on ``xy`` only, which is
    why the partitioned law can use the measured ``s`` in ``L_so`` and needs an estimated depth
    only in ``L_sp``. Chaumette & Hutchinson 2006, eq. (11)::

        L = [[-1/Z,    0, x/Z,   x y, -(1 + x^2),  y],
             [   0, -1/Z, y/Z, 1 + y^2,     -x y, -x]]

    The slide's text extraction prints the (1, 5) entry as ``1 - X^2``; that is a typo of the
    extraction or the slide: ``-(1 + X^2)`` is the entry that the finite-difference test of
    this module confirms (a camera rotation about its y axis moves every point in -x).

    Parameters
    ----------
    xy : (2,) or (N, 2) normalised coordinates (dimensionless).
    Z : scalar or (N,) depths, m (> 0).

    Returns
    -------
    L_sp : (2N, 3), 1/m (maps the camera's linear velocity in ``cam``, m/s, to sdot, 1/s).
    L_so : (2N, 3), dimensionless (maps the camera's angular velocity in ``cam``, rad/s).

    Examples
    --------
    >>> L_sp, L_so = point_interaction_split([0.1, -0.05], 2.0)
    >>> L_so  # no depth in it
    array([[-0.005 , -1.01  , -0.05  ],
           [ 1.0025,  0.005 , -0.1   ]])
    """
    xy, Z = _check_xy_Z(xy, Z)
    n = len(xy)
    x, y = xy[:, 0], xy[:, 1]
    iz = 1.0 / Z
    L_sp = np.zeros((2 * n, 3))
    L_so = np.zeros((2 * n, 3))
    # Chaumette & Hutchinson 2006 eq. (11), rows 2i and 2i + 1.
    L_sp[0::2, 0] = -iz
    L_sp[0::2, 2] = x * iz
    L_sp[1::2, 1] = -iz
    L_sp[1::2, 2] = y * iz
    L_so[0::2, 0] = x * y
    L_so[0::2, 1] = -(1.0 + x * x)
    L_so[0::2, 2] = y
    L_so[1::2, 0] = 1.0 + y * y
    L_so[1::2, 1] = -x * y
    L_so[1::2, 2] = -x
    return L_sp, L_so


def point_interaction_matrix(xy: np.ndarray, Z: np.ndarray | float) -> np.ndarray:
    """Interaction matrix ``L_s = [L_sp  L_so]`` (2N, 6) of N image points.

    Parameters
    ----------
    xy : (2,) or (N, 2) normalised coordinates.
    Z : scalar or (N,) depths, m (> 0).

    Returns
    -------
    L : (2N, 6) with ``sdot = L v_c`` for static points and the camera twist
        ``v_c = (v, omega)`` in ``cam`` (m/s, rad/s).

    Examples
    --------
    A point at ``xy = (0.1, -0.05)``, 2 m ahead (Chaumette & Hutchinson 2006, eq. 11):

    >>> point_interaction_matrix([0.1, -0.05], 2.0)
    array([[-0.5   ,  0.    ,  0.05  , -0.005 , -1.01  , -0.05  ],
           [ 0.    , -0.5   , -0.025 ,  1.0025,  0.005 , -0.1   ]])
    """
    L_sp, L_so = point_interaction_split(xy, Z)
    return np.hstack([L_sp, L_so])


@dataclass(frozen=True)
class PointFeature:
    """A point feature ``s = (X, Y)`` with its depth ``Z`` (ViSP's vpFeaturePoint, in spirit).

    Attributes
    ----------
    xy : (2,) normalised coordinates (dimensionless).
    Z : depth along the optical axis, m (> 0): measured, estimated, or the desired one.

    The feature owns its error ``s - s_star`` (ViSP's sign; the monocular catcher's law uses
    ``e_s = s_star - s``, i.e. ``-error(s_star)``) and its interaction matrix.

    Examples
    --------
    >>> f = PointFeature.from_point([0.2, -0.1, 2.0])
    >>> f.s, f.Z
    (array([ 0.1 , -0.05]), 2.0)
    >>> f.error([0.1, 0.0])
    array([ 0.  , -0.05])
    >>> f.interaction().shape
    (2, 6)
    """

    xy: np.ndarray
    Z: float

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, dtype=float).reshape(-1)
        if xy.shape != (2,):
            raise ValueError(f"PointFeature.xy: expected 2 normalised coordinates, got shape {np.shape(self.xy)}")
        _check_xy_Z(xy, self.Z)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "Z", float(self.Z))

    @classmethod
    def from_point(cls, p_cam: np.ndarray) -> PointFeature:
        """The feature of a 3-D point (3,) in ``cam``, m."""
        xy, Z = project_normalized(np.asarray(p_cam, dtype=float).reshape(3))
        return cls(xy, Z)

    @property
    def s(self) -> np.ndarray:
        """The feature vector (2,)."""
        return self.xy.copy()

    def error(self, s_star: np.ndarray) -> np.ndarray:
        """``s - s_star`` (2,) (the lecture's tracking law uses ``e_s = s_star - s``; see
        :func:`vismanip.servo.partitioned.rotational_law`)."""
        s_star = np.asarray(s_star, dtype=float).reshape(-1)
        if s_star.shape != (2,):
            raise ValueError(f"s_star: expected 2 normalised coordinates, got shape {s_star.shape}")
        return self.xy - s_star

    def interaction(self) -> np.ndarray:
        """``L_s`` (2, 6)."""
        return point_interaction_matrix(self.xy, self.Z)

    def interaction_split(self) -> tuple[np.ndarray, np.ndarray]:
        """``(L_sp, L_so)``, each (2, 3)."""
        return point_interaction_split(self.xy, self.Z)
