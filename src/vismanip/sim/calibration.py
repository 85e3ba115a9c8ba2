"""Calibration procedures run in the lab: what a skill is told about its cameras when the
scenario says ``calibration = "procedure"`` (issue 16: calibrated, not given).

On a real cell nobody knows a camera's intrinsics, a fixed camera's pose or the hand-eye
transform; they are measured, with errors. The procedure here measures them as a technician
would, from rendered images of a chessboard (with the camera's own pixel noise):

- **intrinsics and distortion** of every pinhole camera: ``vismanip calibrate``'s pipeline
  (:func:`vismanip.camera.calibration.calibrate_chessboard`, OpenCV) on views of a chessboard
  held at 12 poses in front of it (0.85-1.15 x the distance at which the board spans 45 % of
  the image width, off-centre, tilted 15-35 degrees);
- **a fixed camera's pose** in the world (``calibrated = true`` world cameras): the board laid
  at a surveyed world pose in view, its pose seen by the calibrated camera, ``T_world_cam =
  T_world_board @ inv(T_cam_board)`` (:func:`vismanip.camera.hand_eye.fixed_camera_pose`);
- **the hand-eye transform** of an eye-in-hand camera: the board fixed in front of the hand
  camera, the arm moved to 12 postures that look at it from 10-30 degrees around its normal
  (inverse kinematics of the camera frame: a technician jogging the arm), the board's pose in each view and the forward kinematics of the measured joints into OpenCV's
  ``calibrateHandEye`` (Tsai-Lenz); the same views give the intrinsics;
- **the ball's drag constant**: a nominal value with a stated spread, k_told = k (1 + 0.1 N(0,1)),
  the spread of published tennis-ball drag coefficients (Cd about 0.5-0.6, FACTS.md).

Uncalibrated cameras (``calibrated = false``: the uncalibrated stereo pair of paper 002) are not
calibrated: they keep the rough intrinsics they are configured with and no pose, as the paper
allows. Panoramas (``kind = "panorama"``) keep their exact model (no procedure for them yet).

The procedure moves the arm kinematically (joint positions set, no dynamics) and the board as a
mocap body; :meth:`World.reset` restores everything before an episode.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from ..camera.calibration import calibrate_chessboard
from ..camera.hand_eye import calibrate_hand_eye, fixed_camera_pose, pose_error
from ..camera.pinhole import PinholeCamera
from ..estimation.ballistics import drag_constant
from ..robot.ik import IKTarget, solve_ik
from ..robot.kinematics import fk
from ..spatial import inv_T, look_at_R, make_T, rot_axis_angle
from .toss_scene import CHESSBOARD_BODY, chessboard_hook, chessboard_views

__all__ = [
    "BOARD", "CALIBRATION_MODES", "CALIBRATION_VERSION", "SQUARE_M", "CameraCalibration", "LabCalibration", "calibrate_world",
    "calibration_board_hook",
]

log = logging.getLogger(__name__)

CALIBRATION_MODES = ("exact", "procedure")
CALIBRATION_VERSION = 1  # bump when the procedure changes (cached results are keyed by it)
BOARD = (9, 6)  # inner corners (cols, rows): 10 x 7 squares, not symmetric under a half turn
SQUARE_M = 0.03
N_VIEWS = 12
DRAG_SPREAD = 0.10
# the plate's frame (sim/toss_scene.py: centre, x right, y up, z out of the print) to OpenCV's
# board frame (first inner corner, x along the columns, y along the rows, z into the print); the
# texture has one square of white margin
_MARGIN_SQUARES = 1.0
_R_PLATE_CV = np.diag([1.0, -1.0, -1.0])
# the board facing a camera: plate z toward the camera, plate y up in the image
_R_CAM_PLATE = np.diag([1.0, -1.0, -1.0])


def calibration_board_hook():
    """The scene hook that adds the calibration chessboard (a mocap plate, parked far away)."""
    return chessboard_hook(BOARD, SQUARE_M)


def _T_plate_cv() -> np.ndarray:
    cols, rows = BOARD
    hx = (cols + 1 + 2 * _MARGIN_SQUARES) * SQUARE_M / 2.0
    hy = (rows + 1 + 2 * _MARGIN_SQUARES) * SQUARE_M / 2.0
    corner0 = [-hx + SQUARE_M * (1.0 + _MARGIN_SQUARES), hy - SQUARE_M * (1.0 + _MARGIN_SQUARES), 0.0]
    return make_T(_R_PLATE_CV, corner0)


@dataclass(frozen=True)
class CameraCalibration:
    """What the procedure measured of one camera, and its errors against the truth.

    ``camera`` is the calibrated intrinsics (with distortion); ``T_world_cam`` (fixed cameras)
    and ``T_ee_cam`` (hand cameras) the measured poses, None where not measured. ``errors``:
    ``fx_rel``, ``fy_rel`` (fractions), ``cx_px``, ``cy_px``, and ``extrinsic_mm`` /
    ``extrinsic_deg`` or ``hand_eye_mm`` / ``hand_eye_deg``."""

    name: str
    mount: str
    camera: PinholeCamera
    T_world_cam: np.ndarray | None = None
    T_ee_cam: np.ndarray | None = None
    rms_px: float = float("nan")
    n_views: int = 0
    errors: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        c = self.camera
        return {"mount": self.mount, "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "dist": list(c.dist),
                "rms_px": self.rms_px, "n_views": self.n_views,
                "T_world_cam": None if self.T_world_cam is None else self.T_world_cam.tolist(),
                "T_ee_cam": None if self.T_ee_cam is None else self.T_ee_cam.tolist(), "errors": dict(self.errors)}


@dataclass(frozen=True)
class LabCalibration:
    """The result of the calibration procedure for one scenario and campaign seed."""

    seed: int
    cameras: dict[str, CameraCalibration]
    drag_k: float | None = None
    drag_k_true: float | None = None
    uncalibrated: tuple[str, ...] = ()  # cameras left as configured (no procedure for them)

    def as_dict(self) -> dict[str, Any]:
        return {"mode": "procedure", "seed": self.seed, "cameras": {k: v.as_dict() for k, v in self.cameras.items()},
                "drag_k": self.drag_k, "drag_k_true": self.drag_k_true,
                "drag_k_error_rel": None if self.drag_k is None else self.drag_k / self.drag_k_true - 1.0,
                "not_calibrated": list(self.uncalibrated)}


def _board_distance(cam: PinholeCamera) -> float:
    """Distance at which the board spans 45 % of the image width, m."""
    width_m = (BOARD[0] + 1) * SQUARE_M
    return width_m * cam.fx / (0.45 * cam.width)


def _held_poses(T_world_cam: np.ndarray, cam: PinholeCamera, rng: np.random.Generator) -> list[np.ndarray]:
    """Plate poses in the world: a board held in front of the camera (module doc)."""
    d = _board_distance(cam)
    out = []
    for k in range(N_VIEWS):
        z = d * rng.uniform(0.85, 1.15)
        half_w, half_h = 0.5 * cam.width / cam.fx * z, 0.5 * cam.height / cam.fy * z
        p = [rng.uniform(-0.25, 0.25) * half_w, rng.uniform(-0.25, 0.25) * half_h, z]
        axis = rng.normal(size=3)
        axis[2] = 0.0
        tilt = math.radians(rng.uniform(15.0, 35.0)) if k else 0.0  # the first one square to the camera
        out.append(T_world_cam @ make_T(rot_axis_angle(axis, tilt) @ _R_CAM_PLATE, p))
    return out


def _noisy(images: list[np.ndarray], sigma: float, rng: np.random.Generator) -> list[np.ndarray]:
    if sigma <= 0:
        return images
    return [np.clip(im + rng.normal(0.0, sigma, im.shape), 0, 255).astype(np.uint8) for im in images]


def _intrinsic_errors(est: PinholeCamera, true: PinholeCamera) -> dict[str, float]:
    return {"fx_rel": est.fx / true.fx - 1.0, "fy_rel": est.fy / true.fy - 1.0,
            "cx_px": est.cx - true.cx, "cy_px": est.cy - true.cy}


def _calibrate_fixed(world, name: str, rng: np.random.Generator) -> CameraCalibration:
    cam = world.cameras[name]
    T_true = cam.T_world_cam_fixed
    poses = _held_poses(T_true, cam.intrinsics, rng)
    images = _noisy(chessboard_views(world, name, poses), cam.cfg.noise_sigma, rng)
    res = calibrate_chessboard(images, BOARD, SQUARE_M)
    if not res.success or 0 not in res.used:
        raise RuntimeError(f"calibration procedure: camera {name!r}: {res.reason or 'the surveyed board view was not found'}")
    # the first pose is the board laid at its surveyed place
    T_cam_board = res.T_cam_board[res.used.index(0)]
    T_est = fixed_camera_pose(poses[0] @ _T_plate_cv(), T_cam_board)
    e_t, e_r = pose_error(T_est, T_true)
    errors = {**_intrinsic_errors(res.camera, cam.intrinsics), "extrinsic_mm": 1e3 * e_t, "extrinsic_deg": math.degrees(e_r)}
    return CameraCalibration(name, "world", res.camera, T_world_cam=T_est, rms_px=res.rms_px, n_views=res.n_views_used,
                             errors=errors)


def _hand_views(robot, T_world_base: np.ndarray, T_ee_cam: np.ndarray, q_start: np.ndarray, board_c: np.ndarray,
                R_world_cam0: np.ndarray, d: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Arm postures that look at the board from around its normal (a technician jogging the
    arm until the board is in view): tilts of 10-30 degrees, distance 0.9-1.1 d, roll +-10
    degrees, reached by inverse kinematics of the camera frame."""
    n = -R_world_cam0[:, 2]  # from the board toward the camera
    up = -R_world_cam0[:, 1]
    T_base_world = inv_T(T_world_base)
    qs, q = [q_start], q_start
    for _ in range(4 * N_VIEWS):
        if len(qs) == N_VIEWS:
            break
        axis = rng.normal(size=3)
        axis -= axis.dot(n) * n
        eye = board_c + d * rng.uniform(0.9, 1.1) * (rot_axis_angle(axis, math.radians(rng.uniform(10.0, 30.0))) @ n)
        R = look_at_R(eye, board_c, up=up) @ rot_axis_angle([0.0, 0.0, 1.0], math.radians(rng.uniform(-10.0, 10.0)))
        T_base_cam = T_base_world @ make_T(R, eye)
        res = solve_ik(robot, IKTarget(T_base_cam[:3, 3], R=T_base_cam[:3, :3], T_ee_tool=T_ee_cam), q, q_preferred=q_start)
        if res.success:
            qs.append(res.q)
    return qs


def _calibrate_hand(world, name: str, q_start: np.ndarray, rng: np.random.Generator) -> CameraCalibration:
    cam = world.cameras[name]
    robot, T_world_base = world.robot, world.scene.T_world_base
    T_world_cam0 = T_world_base @ fk(robot, q_start) @ cam.T_ee_cam
    d = _board_distance(cam.intrinsics)
    T_board = T_world_cam0 @ make_T(_R_CAM_PLATE, [0.0, 0.0, d])
    qs = _hand_views(robot, T_world_base, cam.T_ee_cam, q_start, T_board[:3, 3], T_world_cam0[:3, :3], d, rng)
    images = []
    for q in qs:
        world.data.qpos[world._qadr] = q
        images += chessboard_views(world, name, [T_board])
    images = _noisy(images, cam.cfg.noise_sigma, rng)
    world.data.qpos[world._qadr] = q_start
    mujoco.mj_forward(world.model, world.data)
    res = calibrate_chessboard(images, BOARD, SQUARE_M)
    if not res.success or res.n_views_used < 4:
        raise RuntimeError(f"calibration procedure: camera {name!r}: {res.reason or f'the board in only {res.n_views_used} views'}")
    T_base_ee = np.array([fk(robot, qs[i]) for i in res.used])
    T_est = calibrate_hand_eye(T_base_ee, res.T_cam_board)
    e_t, e_r = pose_error(T_est, cam.T_ee_cam)
    errors = {**_intrinsic_errors(res.camera, cam.intrinsics), "hand_eye_mm": 1e3 * e_t, "hand_eye_deg": math.degrees(e_r)}
    return CameraCalibration(name, "hand", res.camera, T_ee_cam=T_est, rms_px=res.rms_px, n_views=res.n_views_used,
                             errors=errors)


def calibrate_world(world, seed: int, q_start: np.ndarray | None = None) -> LabCalibration:
    """Run the procedure (module doc) on ``world`` (built with :func:`calibration_board_hook`).

    Parameters
    ----------
    world : the lab world; its arm is moved kinematically and restored.
    seed : the campaign seed (board poses, arm poses, pixel noise and the drag spread draw from it).
    q_start : the arm's start posture for the hand-eye poses (default: the robot's home).
    """
    if mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, CHESSBOARD_BODY) < 0:
        raise ValueError("calibrate_world: the world has no calibration board (build it with calibration_board_hook())")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 16]))
    q0 = np.asarray(world.robot.q_home if q_start is None else q_start, dtype=float)
    world.reset(q0)
    out, skipped = {}, []
    for name, cam in world.cameras.items():
        cfg = cam.cfg
        if cfg.kind != "pinhole" or (cfg.mount == "world" and not cfg.calibrated):
            skipped.append(name)
            continue
        out[name] = _calibrate_fixed(world, name, rng) if cfg.mount == "world" else _calibrate_hand(world, name, q0, rng)
        log.info("calibrated %s: %s", name, out[name].errors)
    drag_k = drag_true = None
    if world.ball_body >= 0:
        b = world.parts.ball
        drag_true = drag_constant(b.radius_m, b.mass_kg, b.drag_coefficient, b.air_density)
        drag_k = max(0.0, drag_true * (1.0 + DRAG_SPREAD * rng.standard_normal()))
    world.reset(q0)
    return LabCalibration(int(seed), out, drag_k, drag_true, tuple(skipped))
