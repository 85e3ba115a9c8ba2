"""The thesis' Kinect (papers/004): intrinsics, depth range and noise, and its mounting.

Intrinsics (Ch. III, "Coordinate Transformation", MATLAB calibration toolbox):
``f = (521.509, 520.271)`` px, ``c = (317.675, 234.552)`` px, skew 0,
``kc = (0.04810, -0.17419, -0.00076, -0.00098, 0)``; 640 x 480; RGB exposure 0.0167 s
(Ch. II, "Velocity Estimation Formulation"); depth valid 0.8-4.0 m (Ch. III). The thesis
ignores the distortion ("its impact on the results were minimal"); :func:`kinect_thesis_camera`
leaves it out unless asked.

Depth noise: sigma_z ~= 1.6e-3 z^2 m, which fits the random error that Khoshelham & Oude Elberink
("Accuracy and resolution of Kinect depth data for indoor mapping applications", Sensors 12,
2012) measured: a few mm at 1 m, growing with the square of the distance to about 4 cm at 5 m.

Mounting (Ch. III, Fig. 23, eqs. 48-49): :func:`thesis_T_world_kinect` and
:func:`thesis_T_world_cam`, whose docstrings say how the two ambiguous points of the text are
read. The depth range the lab uses: :data:`KINECT_NEAR_DEPTH_RANGE_M` (why: beside it).
"""

from __future__ import annotations

import numpy as np

from ..spatial import make_T, rotx, roty
from .pinhole import PinholeCamera

__all__ = [
    "KINECT_THESIS_FX",
    "KINECT_THESIS_FY",
    "KINECT_THESIS_CX",
    "KINECT_THESIS_CY",
    "KINECT_THESIS_DIST",
    "KINECT_EXPOSURE_S",
    "KINECT_FRAME_RATE_HZ",
    "KINECT_DEPTH_RANGE_M",
    "KINECT_NEAR_DEPTH_RANGE_M",
    "KINECT_THESIS_POSITION_M",
    "R_KINECT_CAM",
    "kinect_thesis_camera",
    "kinect_depth_sigma_m",
    "thesis_T_world_kinect",
    "thesis_T_world_cam",
]

KINECT_THESIS_FX = 521.509  # px (papers/004, Ch. III)
KINECT_THESIS_FY = 520.271  # px
KINECT_THESIS_CX = 317.675  # px
KINECT_THESIS_CY = 234.552  # px
KINECT_THESIS_DIST = (0.04810, -0.17419, -0.00076, -0.00098, 0.0)  # kc, OpenCV order
KINECT_EXPOSURE_S = 0.0167  # s, RGB exposure (papers/004, Ch. II)
KINECT_FRAME_RATE_HZ = 30.0  # fps (papers/004, Ch. IV)
KINECT_DEPTH_RANGE_M = (0.8, 4.0)  # m (papers/004, Ch. III), default mode
# The depth range. The thesis gives the default range 0.8-4.0 m and the *near mode*, 0.4-3.5 m
# (Ch. III), and says the mounting "allows the Kinect to observe the whole working volume". At
# the stated position the volume's depth runs from 0.54 m (its near face, y = -0.27 m) to
# 1.08 m: in the default range its near half has no depth at all, and a cup moving along y_w
# faster than about 2.7 m/s could not be seen and still be inside the volume 0.1 s later - yet
# Table 7 lists interceptions at |v_y| = 3.5-4.6 m/s. Only the near mode fits both statements,
# so the lab's ``kinect-intercept`` scenario uses it; ``kinect-intercept-default-range`` keeps
# 0.8-4.0 m.
KINECT_NEAR_DEPTH_RANGE_M = (0.4, 3.5)  # m (papers/004, Ch. III), near mode
KINECT_DEPTH_NOISE_COEFF = 1.6e-3  # 1/m: sigma_z = coeff * z^2 (Khoshelham & Oude Elberink 2012)
KINECT_THESIS_POSITION_M = (0.533, -0.812, 0.431)  # camera origin in the world frame (Ch. III)

# Kinect camera space (x left, y up, z forward) -> optical frame (x right, y down, z forward).
R_KINECT_CAM = np.diag([-1.0, -1.0, 1.0])


def kinect_thesis_camera(with_distortion: bool = False) -> PinholeCamera:
    """The thesis' calibrated Kinect RGB camera, 640 x 480 (distortion ignored by default, as
    in the thesis).

    >>> cam = kinect_thesis_camera()
    >>> (cam.width, cam.height, cam.fx, cam.cy, cam.has_distortion)
    (640, 480, 521.509, 234.552, False)
    >>> kinect_thesis_camera(with_distortion=True).dist[:2]
    (0.0481, -0.17419)
    """
    dist = KINECT_THESIS_DIST if with_distortion else (0.0, 0.0, 0.0, 0.0, 0.0)
    return PinholeCamera(
        width=640, height=480, fx=KINECT_THESIS_FX, fy=KINECT_THESIS_FY, cx=KINECT_THESIS_CX, cy=KINECT_THESIS_CY, dist=dist
    )


def kinect_depth_sigma_m(z_m: np.ndarray | float) -> np.ndarray | float:
    """Standard deviation of the Kinect's depth noise at depth ``z_m`` (m): 1.6e-3 z^2 m.

    >>> float(kinect_depth_sigma_m(2.0))
    0.0064
    """
    return KINECT_DEPTH_NOISE_COEFF * np.asarray(z_m, dtype=float) ** 2


def thesis_T_world_kinect(position_m=KINECT_THESIS_POSITION_M) -> np.ndarray:
    """Pose (4, 4) of the Kinect camera-space frame (x left, y up, z forward) in the world:
    ``R = Rot(x, pi/2) Rot(y, pi)`` (eq. 48), origin at ``position_m``.

    The thesis (Ch. III, Fig. 23): the camera is "mounted on the right side of the robot at
    (0.533 m, -0.812 m, 0.431 m) in the world coordinate frame", and "to align the Kinect's
    coordinate frame with the world's, a rotation of pi/2 around x and a rotation of pi around
    y are needed": ``P_arm = Rot(x, pi/2) Rot(y, pi) T(dx, dy, dz) P_cam`` (eq. 48), and the
    same for velocities (eq. 49).

    Eq. 48 applies ``T(dx, dy, dz)`` first, i.e. ``R (P_cam + d)``; taken literally that puts
    the camera at ``-R d`` = (-0.533, 0.431, -0.812) m, below the floor. The sentence before
    gives the camera's position in the world frame, so this pose is ``P_world = R P_cam + d``
    with ``d = (0.533, -0.812, 0.431)``. Velocities rotate only (a translation does not act on
    a velocity): ``V_world = R V_cam`` (eq. 49).

    >>> np.round(thesis_T_world_kinect(), 3) + 0.0
    array([[-1.   ,  0.   ,  0.   ,  0.533],
           [ 0.   ,  0.   ,  1.   , -0.812],
           [ 0.   ,  1.   ,  0.   ,  0.431],
           [ 0.   ,  0.   ,  0.   ,  1.   ]])
    """
    return make_T(rotx(np.pi / 2.0) @ roty(np.pi), np.asarray(position_m, dtype=float))


def thesis_T_world_cam(position_m=KINECT_THESIS_POSITION_M) -> np.ndarray:
    """Pose (4, 4) of the optical camera frame (x right, y down, z forward) in the world:
    ``T_world_kinect @ T_kinect_cam``. Upright, looking along +y_w.

    The thesis' camera frame is the Kinect SDK's camera space (Fig. 25): x to the sensor's
    left, y up, z forward. With it, ``R_world_kinect = Rot(x, pi/2) Rot(y, pi)`` has columns
    x_k = -x_w, y_k = +z_w, z_k = +y_w: the sensor looks along +y_w (at the arm, from
    y = -0.812 m) with its y axis up. Read literally in the optical frame (x right, y down),
    the same matrix would make the image's "down" the world's up: an upside-down camera. So
    ``R_kinect_cam = diag(-1, -1, 1)`` (:data:`R_KINECT_CAM`, a rotation by pi about the
    optical axis), giving x_cam = +x_w, y_cam = -z_w, z_cam = +y_w. The optical axis is the
    same in both readings; only the roll about it differs.

    >>> np.round(thesis_T_world_cam(), 3) + 0.0
    array([[ 1.   ,  0.   ,  0.   ,  0.533],
           [ 0.   ,  0.   ,  1.   , -0.812],
           [ 0.   , -1.   ,  0.   ,  0.431],
           [ 0.   ,  0.   ,  0.   ,  1.   ]])
    """
    return thesis_T_world_kinect(position_m) @ make_T(R_KINECT_CAM)
