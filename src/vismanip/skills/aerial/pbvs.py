"""``aerial-pbvs``: the bar-grasp experiment's position-based task hierarchy (papers/000,
"Aerial Visual Manipulation", the experiments slide: "the grasp of a bar has been
experimentally performed with the use of visual information provided by a camera mounted on
the vehicle base (position-based approach)"; Lippiello et al., RA-L 2016).

The slide's hierarchy, in its order, each task in the null space of the one above it
(:func:`vismanip.servo.hierarchy.prioritized_velocity`, the successive form of the lecture),
for ``xi = (q', v, omega_z)`` in the level frame (:mod:`.common`):

1. camera field of view - the bar's centre kept inside a window of the (virtual) onboard
   image: ``e_f`` its distance outside the window, ``e_f' = L_b (v, omega_z)`` (a static point seen
   from the moving vehicle; ``L_b`` the point's interaction matrix through ``V_cam_body``);
2. gripper orientation - ``e_o = theta u`` of ``R_ee R_ee*^T`` (level frame), with
   ``e_o' = R_level_base J_omega(q) q' + omega_z z`` (the target turns by ``-omega_z`` in the
   level frame);
3. gripper position - ``e_p = p_ee - p_ee*``, ``e_p' = R_level_base J_v(q) q' + v + omega_z
   (z x p_ee*)`` minus the reference path's own rate (fed forward);
4. arm-joint limits, "i.e. desired arm configuration": ``q' = -lambda_4 (q - q_d)``;
5. yaw approaching angle - the bar's axis along the vehicle's heading, ``e_psi`` the bar
   axis's azimuth in the level frame, ``e_psi' = -omega_z``.

Every task's law is ``x_i' = -lambda_i e_i`` (plus the path's feed-forward for task 3); the
bar's pose comes from IPPE on its markers (:mod:`.perception`), the gripper's from the arm's
kinematics. Each task can be switched off (``use_fov``, ``use_orientation``, ``use_position``,
``use_joints``, ``use_yaw``) for the ablation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ...features.point import point_interaction_matrix
from ...robot.kinematics import fk, jacobian
from ...servo.hierarchy import prioritized_velocity
from ...spatial import inv_T, transform_points
from ...types import as_vector
from .common import REFERENCE_RATE_DT, AerialGraspConfig, AerialGraspSkill

__all__ = ["AerialPBVSConfig", "AerialPBVS"]


@dataclass(frozen=True)
class AerialPBVSConfig(AerialGraspConfig):
    """Gains (1/s) and switches of the five tasks (module doc), with the shared phases.

    ``fov_center_x/y``, ``fov_half_x/y``: the window of the (virtual) onboard image, normalised
    coordinates, that the bar's centre must stay in. The slide names the task, not its form;
    it is the usual visibility task as an inequality: a row enters the hierarchy only while the
    centre is outside the window, with its distance to the window as the error (an equality
    task "hold the centre at one pixel" ranks above the gripper's pose and leaves the gripper
    1.2 cm short of the pre-grasp on ideal kinematics, 8.7 px of image error). ``q_desired``: the desired arm configuration of task 4 (rad; the arm
    hanging with the gripper down). ``rank_tol``: the pseudo-inverses' relative cut.
    """

    lambda_fov: float = 0.8
    lambda_orientation: float = 0.8
    lambda_position: float = 0.8
    lambda_joints: float = 0.3
    lambda_yaw: float = 0.5
    fov_center_x: float = 0.0
    fov_center_y: float = 0.0
    fov_half_x: float = 0.8
    fov_half_y: float = 0.65
    q_desired: tuple[float, float, float, float] = (0.0, 0.0, 0.0, -1.5707963267948966)
    rank_tol: float = 0.02
    use_fov: bool = True
    use_orientation: bool = True
    use_position: bool = True
    use_joints: bool = True
    use_yaw: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        as_vector("q_desired", self.q_desired, 4)


class AerialPBVS(AerialGraspSkill):
    """The experiment's position-based hierarchy (module doc)."""

    name = "aerial-pbvs"
    config_type = AerialPBVSConfig

    def servo(self, state, view, T_bar_target):
        c: AerialPBVSConfig = self.config
        n = self.robot.n
        D = self.D
        z = np.array([0.0, 0.0, 1.0])
        T_level_base = view.T_level_base
        R_lb = T_level_base[:3, :3]
        T_level_ee = T_level_base @ fk(self.robot, state.q)
        J_arm = jacobian(self.robot, state.q)
        tasks, errors = [], {}
        # 1. field of view: the bar's centre in the virtual image
        p_v = transform_points(inv_T(self.T_body_cam) @ view.T_level_bar, np.zeros((1, 3)))[0]
        x_b = p_v[:2] / p_v[2]
        d = x_b - np.array([c.fov_center_x, c.fov_center_y])
        half = np.array([c.fov_half_x, c.fov_half_y])
        e_f = np.sign(d) * np.maximum(np.abs(d) - half, 0.0)  # how far outside the window
        L_b = point_interaction_matrix(x_b[None, :], p_v[2]) @ self.V_cam_body
        J_f = np.zeros((2, n + 4))
        J_f[:, n:n + 3], J_f[:, n + 3] = L_b[:, :3], L_b[:, 5]
        errors["fov_error"] = float(np.linalg.norm(e_f))
        active = e_f != 0.0  # an inequality task: only its violated rows enter the hierarchy
        if c.use_fov and np.any(active):
            tasks.append(((J_f * D)[active], -c.lambda_fov * e_f[active]))
        # 2. gripper orientation
        T_level_des = view.T_level_bar @ T_bar_target
        e_o = Rotation.from_matrix(T_level_ee[:3, :3] @ T_level_des[:3, :3].T).as_rotvec()
        J_o = np.zeros((3, n + 4))
        J_o[:, :n], J_o[:, n + 3] = R_lb @ J_arm[3:], z
        errors["orientation_error_rad"] = float(np.linalg.norm(e_o))
        if c.use_orientation:
            tasks.append((J_o * D, -c.lambda_orientation * e_o))
        # 3. gripper position, with the reference path's rate fed forward
        p_des = T_level_des[:3, 3]
        p_next = (view.T_level_bar @ self._reference(state.t_s + REFERENCE_RATE_DT))[:3, 3]
        e_p = T_level_ee[:3, 3] - p_des
        J_p = np.zeros((3, n + 4))
        J_p[:, :n], J_p[:, n:n + 3], J_p[:, n + 3] = R_lb @ J_arm[:3], np.eye(3), np.cross(z, p_des)
        errors["position_error_m"] = float(np.linalg.norm(e_p))
        if c.use_position:
            tasks.append((J_p * D, -c.lambda_position * e_p + (p_next - p_des) / REFERENCE_RATE_DT))
        # 4. arm-joint limits: the desired arm configuration
        J_q = np.zeros((n, n + 4))
        J_q[:, :n] = np.eye(n)
        e_q = state.q - np.asarray(c.q_desired)
        errors["joint_error_rad"] = float(np.linalg.norm(e_q))
        if c.use_joints:
            tasks.append((J_q * D, -c.lambda_joints * e_q))
        # 5. yaw approaching angle: the bar's axis (its y) along the vehicle's heading (level x)
        a = view.T_level_bar[:3, 1]
        e_psi = float(np.arctan2(a[1], a[0]))
        J_psi = np.zeros((1, n + 4))
        J_psi[0, n + 3] = -1.0
        errors["yaw_error_rad"] = abs(e_psi)
        if c.use_yaw:
            tasks.append((J_psi * D, np.array([-c.lambda_yaw * e_psi])))
        if not tasks:
            return np.zeros(n + 4), errors
        return prioritized_velocity(tasks, rank_tol=c.rank_tol) * D, errors
