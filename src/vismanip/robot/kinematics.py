"""Forward kinematics and the geometric Jacobian of a :class:`~vismanip.robot.spec.RobotSpec`.

All results are in the arm's base frame (``T_base_*``, ``J_base``); compose with
``T_world_base`` for the world. Tested against MuJoCo (mj_kinematics, mj_jacSite) and against
finite differences.
"""

from __future__ import annotations

import math

import numpy as np

from ..types import as_vector
from .spec import RobotSpec, joint_motion

__all__ = ["link_frames", "link_capsules", "fk", "jacobian", "manipulability"]


def _check_q(spec: RobotSpec, q: np.ndarray) -> np.ndarray:
    a = np.asarray(q, dtype=float)
    if a.shape == (spec.n,):  # the per-call path: no error message to format
        return a
    return as_vector(f"{spec.name}: q", q, spec.n, finite=False)


def _motion(joint, qi: float) -> np.ndarray:
    """Joint motion transform; the common z-axis revolute case without Rodrigues' formula."""
    if joint.kind == "revolute" and joint.axis[2] == 1.0:
        c, sn = math.cos(qi + joint.q_offset), math.sin(qi + joint.q_offset)
        return np.array([[c, -sn, 0.0, 0.0], [sn, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    return joint_motion(joint, qi)


def link_frames(spec: RobotSpec, q: np.ndarray) -> list[np.ndarray]:
    """Poses ``T_base_link_i`` (4, 4) of every link frame (after each joint's motion),
    followed by ``T_base_ee`` as the last element (n + 1 matrices)."""
    q = _check_q(spec, q)
    T = np.eye(4)
    out = []
    for joint, qi in zip(spec.joints, q):
        T = T @ joint.T_prev_joint @ _motion(joint, float(qi))
        out.append(T)
    out.append(T @ spec.T_last_ee)
    return out


def link_capsules(
    spec: RobotSpec, q: np.ndarray, T_world_base: np.ndarray | None = None
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The moving links as capsules ``(start, end, radius)`` in the base frame (or the world
    frame, given ``T_world_base``): from each joint's origin to the next joint's (the last to
    the end effector), with the link's ``link_radius`` (the lab draws each link as a capsule of
    0.8 ``link_radius`` and its joint housing as a cylinder of ``link_radius``, sim/scene.py:
    these capsules enclose the drawn links, and the housings all but their rims). For collision
    checks and depth self-filtering."""
    frames = link_frames(spec, q)
    if T_world_base is not None:
        frames = [np.asarray(T_world_base, dtype=float) @ T for T in frames]
    out = []
    for i, joint in enumerate(spec.joints):
        T = frames[i]
        out.append((T[:3, 3].copy(), T[:3, :3] @ spec.link_length(i) + T[:3, 3], float(joint.link_radius)))
    return out


def fk(spec: RobotSpec, q: np.ndarray, T_ee_point: np.ndarray | None = None) -> np.ndarray:
    """End-effector pose ``T_base_ee`` (4, 4), or ``T_base_ee @ T_ee_point`` if given.

    The OpenManipulator-X at zero, stretched forward (m, base frame):

    >>> from vismanip.robot.models import get_robot
    >>> (np.round(fk(get_robot("openmanipulator-x"), np.zeros(4))[:3, 3], 4) + 0.0).tolist()
    [0.286, 0.0, 0.2045]
    """
    T = link_frames(spec, q)[-1]
    return T if T_ee_point is None else T @ T_ee_point


def jacobian(spec: RobotSpec, q: np.ndarray, p_ee: np.ndarray | None = None) -> np.ndarray:
    """Geometric Jacobian ``J_base`` (6, n) of a point fixed to the end effector.

    Parameters
    ----------
    q : (n,) joint positions.
    p_ee : (3,) the point in the ee frame, m (default: the ee origin).

    Returns
    -------
    J : (6, n); rows 0-2 map qd to the point's linear velocity, rows 3-5 to the angular
        velocity, both in the base frame: ``J_i = [z_i x (p - o_i); z_i]`` for a revolute
        joint, ``[z_i; 0]`` for a prismatic one (z_i the joint axis in the base frame).

    Examples
    --------
    The OpenManipulator-X at zero: the waist turns about z, the three pitch joints about y.

    >>> from vismanip.robot.models import get_robot
    >>> J = jacobian(get_robot("openmanipulator-x"), np.zeros(4))
    >>> J.shape, (J[3:] + 0.0).tolist()
    ((6, 4), [[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1.0, 1.0], [1.0, 0.0, 0.0, 0.0]])
    """
    q = _check_q(spec, q)
    frames = link_frames(spec, q)
    T_ee = frames[-1]
    p = T_ee[:3, 3] if p_ee is None else T_ee[:3, :3] @ np.asarray(p_ee, dtype=float) + T_ee[:3, 3]
    F = np.stack(frames[:-1])  # (n, 4, 4); a joint's axis is the same before and after its motion
    axes = np.stack([j.axis for j in spec.joints])  # (n, 3) in the joint frames
    z = np.einsum("nij,nj->ni", F[:, :3, :3], axes)  # joint axes in the base frame
    o = F[:, :3, 3]
    revolute = np.array([j.kind == "revolute" for j in spec.joints])
    J = np.zeros((6, spec.n))
    lin = np.cross(z, p - o)
    J[:3] = np.where(revolute[:, None], lin, z).T
    J[3:] = np.where(revolute[:, None], z, 0.0).T
    return J


def manipulability(J: np.ndarray) -> float:
    """Yoshikawa's measure ``w = sqrt(det(J J^T))`` (0 at a singularity)."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
