"""SE(3) and SO(3) helpers on plain numpy arrays.

Conventions (see DESIGN.md): ``T_a_b`` is the 4x4 pose of frame ``b`` expressed in frame
``a`` so that ``p_a = T_a_b @ p_b``; ``R_a_b`` and ``t_a_b`` are its blocks. Twists are
``(vx, vy, vz, wx, wy, wz)``. Angles are radians.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "T_MJCAM_CAM",
    "T_CAM_MJCAM",
    "rotx",
    "roty",
    "rotz",
    "rot_axis_angle",
    "make_T",
    "inv_T",
    "transform_points",
    "skew",
    "rpy_to_R",
    "R_to_rpy",
    "quat_wxyz_to_R",
    "R_to_quat_wxyz",
    "rotation_between",
    "look_at_R",
    "twist_transform",
    "angle_between",
]


def rotx(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about x by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def roty(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about y by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotz(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about z by ``angle`` rad.

    >>> np.round(rotz(np.pi / 2) @ [1.0, 0.0, 0.0], 3)
    array([0., 1., 0.])
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def skew(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(w) (3, 3) such that ``S(w) @ p == cross(w, p)``.

    >>> skew([1.0, 2.0, 3.0]) @ [4.0, 5.0, 6.0]
    array([-3.,  6., -3.])
    """
    w = np.asarray(w, dtype=float)
    if w.shape != (3,):
        raise ValueError(f"skew expects a vector of shape (3,), got shape {w.shape}")
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rot_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation (3, 3) of ``angle`` rad about ``axis`` (normalised here; Rodrigues' formula).

    >>> np.allclose(rot_axis_angle([0.0, 0.0, 2.0], 0.4), rotz(0.4))
    True
    """
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis)
    if n == 0.0:
        raise ValueError("rot_axis_angle: axis has zero length")
    k = skew(axis / n)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def make_T(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """Homogeneous transform (4, 4) from a rotation (3, 3) and a translation (3,); either may
    be left out (identity rotation, zero translation).

    >>> np.round(make_T(rotz(np.pi / 2), [1.0, 2.0, 3.0]), 3)
    array([[ 0., -1.,  0.,  1.],
           [ 1.,  0.,  0.,  2.],
           [ 0.,  0.,  1.,  3.],
           [ 0.,  0.,  0.,  1.]])
    """
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform: ``inv_T(T_a_b) == T_b_a`` (``R.T``, ``-R.T @ t``).

    >>> T_a_b = make_T(rotz(0.3), [1.0, 2.0, 3.0])
    >>> np.allclose(inv_T(T_a_b) @ T_a_b, np.eye(4))
    True
    >>> inv_T(make_T(t=[1.0, 2.0, 3.0]))[:3, 3]
    array([-1., -2., -3.])
    """
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def transform_points(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Points (N, 3) or (3,) in frame b mapped to frame a: ``p_a = R_a_b p_b + t_a_b``.

    >>> T_a_b = make_T(rotz(np.pi / 2), [1.0, 0.0, 0.0])
    >>> np.round(transform_points(T_a_b, [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 3)
    array([[1., 0., 0.],
           [1., 1., 0.]])
    """
    p_b = np.asarray(p_b, dtype=float)
    return p_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def rpy_to_R(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation from roll-pitch-yaw (fixed axes x, then y, then z): Rz(yaw) Ry(pitch) Rx(roll)."""
    return rotz(yaw) @ roty(pitch) @ rotx(roll)


def R_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_R`; returns (roll, pitch, yaw) in rad.

    >>> np.round(R_to_rpy(rpy_to_R(0.1, -0.2, 0.3)), 6)
    array([ 0.1, -0.2,  0.3])
    """
    pitch = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def quat_wxyz_to_R(q: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) from a quaternion (w, x, y, z), MuJoCo's order (normalised here).

    >>> np.allclose(quat_wxyz_to_R([0.0, 0.0, 0.0, 1.0]), rotz(np.pi))
    True
    """
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def R_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method), w >= 0.

    >>> np.round(R_to_quat_wxyz(rotx(np.pi / 2)), 4)
    array([0.7071, 0.7071, 0.    , 0.    ])
    >>> np.allclose(quat_wxyz_to_R(R_to_quat_wxyz(rpy_to_R(0.1, -0.2, 0.3))), rpy_to_R(0.1, -0.2, 0.3))
    True
    """
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation (3, 3) taking direction ``a`` onto direction ``b``.

    >>> np.round(rotation_between([2.0, 0.0, 0.0], [0.0, 1.0, 0.0]) @ [1.0, 0.0, 0.0], 6)
    array([0., 1., 0.])
    """
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1.0 + 1e-12:
        # Opposite directions: rotate by pi about any axis orthogonal to a.
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return rot_axis_angle(perp, np.pi)
    k = skew(v)
    return np.eye(3) + k + k @ k / (1.0 + c)


def look_at_R(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation ``R_world_cam`` of an optical camera (x right, y down, z forward) at ``eye``
    looking at ``target``, with the image's "up" as close to ``up`` as possible.

    Parameters
    ----------
    eye, target : (3,) world coordinates, m.
    up : (3,) world direction that should appear upward in the image.

    Examples
    --------
    A level camera looking along the world's +x: the optical axis is +x, the image's "down"
    (y) is the world's -z and its "right" (x) the world's -y.

    >>> R_world_cam = look_at_R([0.0, 0.0, 1.0], [2.0, 0.0, 1.0])
    >>> R_world_cam[:, 2] + 0.0
    array([1., 0., 0.])
    >>> R_world_cam[:, 1] + 0.0
    array([ 0.,  0., -1.])
    >>> R_world_cam[:, 0] + 0.0
    array([ 0., -1.,  0.])
    """
    z = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
    if np.linalg.norm(z) == 0:
        raise ValueError("look_at_R: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up, dtype=float), z)  # y (down) x z (forward) = x (right)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at_R: viewing direction is parallel to 'up'")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def twist_transform(T_a_b: np.ndarray) -> np.ndarray:
    """Twist transform (adjoint) V_a_b (6, 6) of a rigid transform ``T_a_b``.

    Maps the twist of a rigid body expressed in frame b, ``v_b = (v, w)`` with ``v`` the
    velocity of the body point at b's origin, onto the same motion expressed in frame a,
    ``v_a = V_a_b @ v_b``, with the linear part now the velocity of the body point at a's
    origin: ``V = [[R, S(t) R], [0, R]]``.

    Examples
    --------
    A body spinning at 1 rad/s about the z axis through b's origin, seen from a frame whose
    origin is 1 m behind it along x: the body point at a's origin moves at 1 m/s along -y.

    >>> twist_transform(make_T(t=[1.0, 0.0, 0.0])) @ [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    array([ 0., -1.,  0.,  0.,  0.,  1.])
    """
    R = T_a_b[:3, :3]
    t = T_a_b[:3, 3]
    V = np.zeros((6, 6))
    V[:3, :3] = R
    V[:3, 3:] = skew(t) @ R
    V[3:, 3:] = R
    return V


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle in rad between two vectors (3,), in [0, pi].

    >>> round(angle_between([1.0, 0.0, 0.0], [1.0, 1.0, 0.0]), 6)
    0.785398
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


# MuJoCo cameras look along their -z with y up; the optical frame looks along +z with y
# down. The two differ by a rotation of pi about x: R = diag(1, -1, -1).
T_MJCAM_CAM = make_T(np.diag([1.0, -1.0, -1.0]))
T_CAM_MJCAM = T_MJCAM_CAM.copy()
