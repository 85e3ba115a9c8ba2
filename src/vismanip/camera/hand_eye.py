"""Extrinsic calibration from a board seen by the camera: a fixed camera's pose in the world and
an eye-in-hand camera's hand-eye transform (OpenCV's ``calibrateHandEye``).

Frames: ``T_cam_board`` is the board's pose in the camera's optical frame (what
:func:`vismanip.camera.calibration.calibrate_chessboard` or ``cv2.solvePnP`` gives);
``T_base_ee`` the end effector's pose in the arm's base frame (forward kinematics of the
measured joints).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..spatial import inv_T

__all__ = ["calibrate_hand_eye", "fixed_camera_pose", "pose_error"]

_METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


def _stack(name: str, T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"{name}: expected (N, 4, 4) poses, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name}: expected finite poses, got NaN or inf")
    return T


def fixed_camera_pose(T_world_board: np.ndarray, T_cam_board: np.ndarray) -> np.ndarray:
    """A fixed camera's optical-frame pose in the world from a board at a surveyed pose:
    ``T_world_cam = T_world_board @ inv(T_cam_board)``; several views are averaged (translation
    mean, rotation by the SVD projection of the mean rotation matrix).

    Parameters
    ----------
    T_world_board : (4, 4) or (N, 4, 4) surveyed board pose(s) in the world.
    T_cam_board : (4, 4) or (N, 4, 4) the board's pose(s) seen by the camera.
    """
    Tw = _stack("T_world_board", np.reshape(T_world_board, (-1, 4, 4)))
    Tc = _stack("T_cam_board", np.reshape(T_cam_board, (-1, 4, 4)))
    if len(Tw) != len(Tc):
        raise ValueError(f"T_world_board and T_cam_board: expected as many poses, got {len(Tw)} and {len(Tc)}")
    poses = np.array([w @ inv_T(c) for w, c in zip(Tw, Tc, strict=True)])
    U, _, Vt = np.linalg.svd(poses[:, :3, :3].mean(axis=0))
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R, poses[:, :3, 3].mean(axis=0)
    return out


def calibrate_hand_eye(T_base_ee: np.ndarray, T_cam_board: np.ndarray, method: str = "tsai") -> np.ndarray:
    """The camera's pose in the end-effector frame, ``T_ee_cam``, from N >= 3 arm poses that see
    one fixed board (the AX = XB problem; Tsai & Lenz 1989 by default, as OpenCV).

    Parameters
    ----------
    T_base_ee : (N, 4, 4) end-effector poses in the base frame (forward kinematics), m.
    T_cam_board : (N, 4, 4) the board's pose in the camera at each of them, m.
    method : "tsai", "park", "horaud", "andreff" or "daniilidis".

    Returns
    -------
    (4, 4) ``T_ee_cam``.

    Examples
    --------
    >>> from vismanip.spatial import make_T, rot_axis_angle
    >>> rng = np.random.default_rng(0)
    >>> T_ee_cam = make_T(rot_axis_angle([0, 0, 1], 0.3), [0.05, 0.0, 0.1])
    >>> T_base_board = make_T(np.eye(3), [0.6, 0.0, 0.2])
    >>> T_base_ee = np.array([make_T(rot_axis_angle(rng.normal(size=3), 0.4), rng.normal(size=3) * 0.1) for _ in range(6)])
    >>> T_cam_board = np.array([np.linalg.inv(T @ T_ee_cam) @ T_base_board for T in T_base_ee])
    >>> bool(np.allclose(calibrate_hand_eye(T_base_ee, T_cam_board), T_ee_cam, atol=1e-6))
    True
    """
    A = _stack("T_base_ee", T_base_ee)
    B = _stack("T_cam_board", T_cam_board)
    if len(A) != len(B):
        raise ValueError(f"T_base_ee and T_cam_board: expected as many poses, got {len(A)} and {len(B)}")
    if len(A) < 3:
        raise ValueError(f"calibrate_hand_eye: expected at least 3 poses (two independent motions), got {len(A)}")
    if method not in _METHODS:
        raise ValueError(f"method: expected one of {sorted(_METHODS)}, got {method!r}")
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in A], [T[:3, 3].reshape(3, 1) for T in A],
        [T[:3, :3] for T in B], [T[:3, 3].reshape(3, 1) for T in B], method=_METHODS[method],
    )
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R, np.ravel(t)
    return out


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (rad) between two poses."""
    D = inv_T(np.asarray(T_true, dtype=float)) @ np.asarray(T_est, dtype=float)
    angle = float(np.arccos(np.clip((np.trace(D[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)))
    return float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])), angle
