"""Joint-angle laws of the panoramic first stage (Dune et al., papers/001, Sec. II.A, eqs. 1-2)
and the vertical centring the paper's users asked for.

Horizontal (the paper)
----------------------
The omnidirectional camera rides on the arm's first joint, so the first axis' direction stays
at one panorama column ``x_q0``, and a column ``x_qp`` is a first-joint angle (eq. 1):

    delta_q = 2 pi / x_M (x_qp - x_q0)                                           (eq. 1)

The eye-in-hand camera's optical axis is first aligned with the line through the two optical
centres (it then turns like a camera on a virtual arm centred on the base frame); its centre
(x_c, y_c) in the base frame sits at the angle q_c = arctan(x_c / y_c), off the arm's angle q0,
so the first joint goes to (eq. 2)

    q0* = q0 + delta_q - (q_c - q0) = 2 q0 + (2 pi / x_M) dx - arctan(x_c / y_c)  (eq. 2)

Conventions. Eq. 1 as written makes the joint angle grow with the column. A panorama whose
azimuth decreases to the right (:class:`vismanip.camera.panorama.PanoramaModel`, not mirrored)
is handled by ``direction = -1`` (:attr:`PanoramaModel.rad_per_px` ``* x_M / 2 pi``). Eq. 2's
``arctan(x_c / y_c)`` is the angle of the camera centre measured from the base's +y axis toward
+x: it is the joint angle of that centre only when the first joint's angle has the same zero
and sense (the paper's MANUS frames). :func:`first_joint_target` implements eq. 2 exactly as
written; :func:`first_joint_target_from_angle` takes q_c in any convention the caller's
kinematics uses (e.g. ``atan2(y_c, x_c)`` for a joint about +z with zero along +x, the Panda's).
``dx`` is wrapped to [-x_M / 2, x_M / 2) so the arm turns the short way (the paper's panorama
marks unreachable columns instead, Fig. 4; the caller checks the joint limits).

Vertical centring (our addition; the paper's users: "this solution does not control the
gripper's height", Sec. II.A)
------------------------------------------------------------------------------------------
Two laws, one before and one after the object is in the eye-in-hand view:

1. Open loop, from the click alone (:func:`click_ray_camera_height`): the clicked pixel's row is
   an elevation ``el`` of a ray from the panorama centre; the object lies on that ray at an
   unknown range. A camera placed *on* that ray (at its horizontal distance ``r_c`` from the
   vertical axis, height ``h_p + r_c tan(el)``) and pitched down by ``-el`` (looking along the
   ray) sees every point of the ray at its image centre, whatever the range: the vertical
   counterpart of eq. 2's alignment with the line through both optical centres. When the
   height cannot change, :func:`click_ray_camera_pitch` instead pitches the camera at the ray's
   point at a nominal range (the table's expected distance), which is exact at that range only.
2. Closed loop, once the object is seen (:func:`vertical_centring_pitch_rate`,
   :func:`vertical_centring_height_rate`): an IBVS on the object's normalised image row ``y``
   (Chaumette & Hutchinson 2006, eq. 11, the y-row of the point interaction matrix
   ``L_y = [0, -1/Z, y/Z, 1 + y^2, -x y, -x]``) with ``e = y - y*`` driven by
   ``edot = -lambda e``, using the one degree of freedom the first stage leaves free: the
   camera's pitch rate ``omega_x`` (then ``omega_x = -lambda e / (1 + y^2)``) or the vertical
   (world z) speed of the camera (``v_z = -lambda e / (L_y[:3] . R_cam_world[:, 2])``, which
   needs a depth estimate ``Z``).
"""

from __future__ import annotations

import math

import numpy as np

from ..config import check_positive

__all__ = [
    "click_ray_camera_height",
    "click_ray_camera_pitch",
    "first_joint_target",
    "first_joint_target_from_angle",
    "panoramic_joint_delta",
    "paper_camera_angle",
    "vertical_centring_height_rate",
    "vertical_centring_pitch_rate",
]


def _wrap_dx(dx: float, x_M: float) -> float:
    return (dx + x_M / 2.0) % x_M - x_M / 2.0


def _check_width(x_M) -> float:
    if not (isinstance(x_M, (int, float, np.integer, np.floating)) and x_M > 0 and math.isfinite(x_M)):
        raise ValueError(f"x_M: expected the panorama width > 0 px, got {x_M!r}")
    return float(x_M)


def _check_direction(direction) -> float:
    if direction not in (1, -1, 1.0, -1.0):
        raise ValueError(f"direction: expected +1 or -1 (sign of d(joint angle)/d(column)), got {direction!r}")
    return float(direction)


def panoramic_joint_delta(x_qp: float, x_q0: float, x_M: float, direction: float = 1.0, wrap: bool = True) -> float:
    """First-joint motion toward a clicked column, Sec. II.A eq. (1).

    Parameters
    ----------
    x_qp : the clicked column, px.
    x_q0 : the column of the first axis' direction (constant when the panoramic camera rides on
        the first joint), px.
    x_M : the panorama width, px.
    direction : +1 when the joint angle grows with the column (eq. 1 as written), -1 for a
        panorama whose azimuth decreases to the right (``PanoramaModel``).
    wrap : take ``x_qp - x_q0`` modulo ``x_M`` into [-x_M/2, x_M/2) (the short way round).

    Returns
    -------
    delta_q, rad.

    >>> round(panoramic_joint_delta(300.0, 100.0, 800.0), 6)  # a quarter turn
    1.570796
    >>> round(panoramic_joint_delta(700.0, 100.0, 800.0, direction=-1), 6)  # 600 px = -200 px
    1.570796
    """
    x_M = _check_width(x_M)
    s = _check_direction(direction)
    dx = float(x_qp) - float(x_q0)
    if wrap:
        dx = _wrap_dx(dx, x_M)
    return s * 2.0 * math.pi / x_M * dx


def paper_camera_angle(x_c: float, y_c: float) -> float:
    """``q_c = arctan(x_c / y_c)`` of eq. (2), with the quadrant kept (``atan2(x_c, y_c)``):
    the angle of the eye-in-hand camera centre from the base's +y axis toward +x, rad.

    >>> round(paper_camera_angle(1.0, 1.0), 6)
    0.785398
    """
    return math.atan2(float(x_c), float(y_c))


def first_joint_target_from_angle(q0: float, delta_q: float, q_c: float) -> float:
    """Eq. (2), first line: ``q0* = q0 + delta_q - (q_c - q0)``, rad.

    ``q_c``: the joint angle at which the first axis would point at the eye-in-hand camera's
    centre (same zero and sense as ``q0``), rad. The result puts the camera centre's
    azimuth on the clicked direction.

    >>> round(first_joint_target_from_angle(0.2, 0.5, 0.25), 6)
    0.65
    """
    return float(q0) + float(delta_q) - (float(q_c) - float(q0))


def first_joint_target(q0: float, dx: float, x_M: float, x_c: float, y_c: float,
                       direction: float = 1.0, wrap: bool = True) -> float:
    """Eq. (2) as written: ``q0* = 2 q0 + (2 pi / x_M) dx - arctan(x_c / y_c)``, rad.

    Parameters
    ----------
    q0 : the first joint's current angle, rad (same convention as ``arctan(x_c / y_c)``:
        zero along the base's +y, growing toward +x; see the module doc).
    dx : ``x_qp - x_q0``, px.
    x_M : the panorama width, px.
    x_c, y_c : the eye-in-hand camera centre in the base frame, m.
    direction, wrap : as :func:`panoramic_joint_delta`.

    >>> round(first_joint_target(0.0, 100.0, 800.0, 0.0, 0.5), 6)  # camera on the arm's axis
    0.785398
    """
    dq = panoramic_joint_delta(float(dx), 0.0, x_M, direction, wrap)
    return first_joint_target_from_angle(q0, dq, paper_camera_angle(x_c, y_c))


def click_ray_camera_height(elevation: float, r_c: float, h_p: float) -> np.ndarray:
    """Camera height and pitch that put the clicked panorama ray on the optical axis.

    Parameters
    ----------
    elevation : the click's elevation in the panorama (``PanoramaModel.row_to_elevation``), rad
        (up positive).
    r_c : the eye-in-hand camera centre's horizontal distance from the panorama's vertical
        axis, m (after eq. 2 its azimuth is the click's).
    h_p : the panorama centre's height in the same frame, m.

    Returns
    -------
    (2,) (h_c, pitch): the camera centre's height, m, and the optical axis' angle below the
    horizontal, rad (``-elevation``): every point of the click's ray then projects at the image
    centre, at any range beyond the camera.

    >>> np.round(click_ray_camera_height(np.radians(-30.0), 0.4, 1.0), 4)
    array([0.7691, 0.5236])
    """
    check_positive("r_c", r_c)
    el = float(elevation)
    if not -math.pi / 2 < el < math.pi / 2:
        raise ValueError(f"elevation: expected a value in (-pi/2, pi/2) rad, got {elevation!r}")
    return np.array([float(h_p) + float(r_c) * math.tan(el), -el])


def click_ray_camera_pitch(elevation: float, r_c: float, h_p: float, h_c: float, range_m: float) -> float:
    """Pitch (rad, down positive) that points a camera at height ``h_c`` (m), horizontal distance
    ``r_c`` (m) from the axis, at the click ray's point at horizontal range ``range_m`` (m).

    The object's range is unknown before the eye-in-hand camera sees it: ``range_m`` is a prior
    (e.g. the table's distance); the pitch is exact at that range only.

    >>> round(click_ray_camera_pitch(0.0, 0.3, 1.0, 1.2, 0.8), 4)  # 0.2 m down over 0.5 m
    0.3805
    """
    check_positive("range_m", range_m)
    if range_m <= r_c:
        raise ValueError(f"range_m: expected a range beyond the camera (> r_c = {r_c!r} m), got {range_m!r}")
    z_obj = float(h_p) + float(range_m) * math.tan(float(elevation))
    return math.atan2(float(h_c) - z_obj, float(range_m) - float(r_c))


def vertical_centring_pitch_rate(y: float, lambda_: float, y_star: float = 0.0, x: float = 0.0) -> float:
    """Camera pitch rate ``omega_x`` (rad/s, about the camera's x axis) of the row IBVS.

    With ``ydot = (1 + y^2) omega_x`` (the ``omega_x`` column of ``L_y``; the other twist
    components held at zero) and ``edot = -lambda e``, ``e = y - y*``:
    ``omega_x = -lambda (y - y*) / (1 + y^2)``. ``x`` is unused by this column and accepted for
    symmetry with :func:`vertical_centring_height_rate`.

    >>> round(vertical_centring_pitch_rate(0.2, 1.0), 4)
    -0.1923
    """
    check_positive("lambda_", lambda_)
    del x
    y = float(y)
    return -float(lambda_) * (y - float(y_star)) / (1.0 + y * y)


def vertical_centring_height_rate(y: float, Z: float, R_cam_world: np.ndarray, lambda_: float,
                                  y_star: float = 0.0, min_gain: float = 1e-3) -> float:
    """Vertical (world z) camera speed, m/s, of the row IBVS: ``v_z = -lambda e / g``.

    ``g = L_y[:3] . R_cam_world[:, 2]`` is how fast ``y`` moves per metre per second of world-z
    camera motion (``L_y[:3] = [0, -1/Z, y/Z]``, the translational part of the point's y-row);
    ``Z`` is the object's depth estimate, m (a rough one only scales the gain).

    Parameters
    ----------
    y : the object's normalised image row.
    Z : its depth, m (> 0).
    R_cam_world : (3, 3) rotation of the world frame in ``cam`` (``R_world_cam.T``).
    lambda_ : gain, 1/s.
    min_gain : below this ``|g|`` (a camera looking straight down) the height does not move the
        row; returns 0.

    >>> R_world_cam = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # level
    >>> round(vertical_centring_height_rate(0.1, 1.0, R_world_cam.T, 1.0), 4)  # object low: go down
    -0.1
    """
    check_positive("lambda_", lambda_)
    check_positive("Z", Z)
    R = np.asarray(R_cam_world, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"R_cam_world: expected shape (3, 3), got {R.shape}")
    y = float(y)
    L_v = np.array([0.0, -1.0 / Z, y / Z])
    g = float(L_v @ R[:, 2])
    if abs(g) < min_gain:
        return 0.0
    return -float(lambda_) * (y - float(y_star)) / g
