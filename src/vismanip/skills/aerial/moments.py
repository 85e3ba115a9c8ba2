"""``aerial-moments``: the lecture's hierarchical image-moment servo for an aerial manipulator
(papers/000, "Aerial Visual Manipulation", slides "Point-based Image Moments" and the task
hierarchy after it; Lippiello et al., RA-L 2016), on the onboard camera (onboard eye-to-hand).

Per control cycle, with ``xi = (q', v, omega_z)`` (n + 4; body frame) and the measured
``omega_bar = (omega_x, omega_y)`` (IMU):

- main task: the moment features ``s_m = (x_g, y_g, a, s_x, s_y, alpha)`` of the carried
  points' polygon ``s_mr`` and of the target's ``s_mo`` (:mod:`vismanip.features.moments`),
  ``e_m = s_mr - s_mo``, ``L_mr = (d s_m / d xy) L_r``, ``L_mo = (d s_m / d xy) L_o``,
  ``J_m = (L_mr  -L_mo_v  -L_mo_wz)``, ``Lbar_m_omega = (L_mo_wx  L_mo_wy)``:
  ``xi' = J_m^+ (-lambda_1 e_m + Lbar_m_omega omega_bar) + (I - J_m^+ J_m) xi'_2``;
- task 2: the image points' error ``e_c = s_r - s_o`` (8), same form with ``J_c`` and ``lambda_2``;
- task 3: the arm's centre of gravity under the vehicle, ``q'_g = J_t^+ (-lambda_3 (t_bar -
  t_bar_0)) + (I - J_t^+ J_t) q'_l``, ``xi'_3 = (q'_g, 0_4)``;
- task 4: dexterity, ``q'_l,i = -lambda_4 (q_i - (q_m,i + q_M,i) / 2)``.

The target points' depths ``Z`` in ``L_o`` come from the pose of the markers' known layout
(IPPE, :mod:`.perception`): the lecture does not say where they come from; a measured depth is
what the field uses when the target's geometry is known. Each task can be switched off
(``use_main``, ``use_points``, ``use_cog``, ``use_dexterity``) for the ablation: a task
switched off passes the lower tasks' velocity through unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...features.moments import moment_feature_error, moment_features, moment_features_jacobian_xy
from ...servo.hierarchy import (
    cog_task_velocity,
    dexterity_velocity,
    main_task_velocity,
    points_task_velocity,
    underactuated_error_jacobian,
)
from .common import AerialGraspConfig, AerialGraspSkill

__all__ = ["AerialMomentsConfig", "AerialMoments"]


@dataclass(frozen=True)
class AerialMomentsConfig(AerialGraspConfig):
    """Gains (1/s) and switches of the four tasks (module doc), with the shared phases.

    ``cog_target_x_m`` is the lecture's ``t_bar_0``: the arm's centre of gravity held this far
    ahead of the vehicle's axis (body x), m. With ``t_bar_0 = 0`` task 3 brings the vehicle
    right over the grasp, where the onboard camera (on the nose, 60 deg down) no longer sees
    the bar's near markers (development runs on seed 0 lost them 12-15 s into the approach);
    0.08 m is the offset of the arm hanging straight down (``Q_ARM_DOWN``).
    ``rank_tol`` and ``cog_rank_tol`` are the relative singular-value cuts of the pseudo-inverses
    of tasks 1-2 and of task 3: the image points' task (8 rows on 8 velocities) is square and
    nearly singular where the arm's three pitch joints move the points alike, and its plain
    pseudo-inverse then asks for joint rates of 10^4 rad/s."""

    lambda_1: float = 0.8
    lambda_2: float = 0.8
    lambda_3: float = 2.0
    lambda_4: float = 0.1
    cog_rank_tol: float = 0.05
    cog_target_x_m: float = 0.08
    rank_tol: float = 0.02
    use_main: bool = True
    use_points: bool = True
    use_cog: bool = True
    use_dexterity: bool = True


class AerialMoments(AerialGraspSkill):
    """The image-moment hierarchy (module doc)."""

    name = "aerial-moments"
    config_type = AerialMomentsConfig

    def _start(self, context) -> None:
        self.moments_undefined = 0  # cycles whose polygons had no defined s_x, s_y, alpha

    def report(self):
        return {**super().report(), "moments_undefined_cycles": self.moments_undefined}

    def servo(self, state, view, T_bar_target):
        c: AerialMomentsConfig = self.config
        n = self.robot.n
        cp = view.carried
        omega_bar = self.omega_bar(state)
        errors = {}
        # task 4 and task 3 (joint space), then xi'_3 = (q'_g, 0_4)
        q_l = dexterity_velocity(state.q, self.q_min, self.q_max, c.lambda_4) if c.use_dexterity else np.zeros(n)
        t_bar, J_t = self.cog(state.q)
        errors["cog_offset_m"] = float(np.linalg.norm(t_bar))
        # the CoG Jacobian loses rank as its goal is reached (the waist stops moving a CoG that
        # sits on its axis): singular values under cog_rank_tol of the largest are dropped
        t_bar_0 = np.array([c.cog_target_x_m, 0.0])
        q_g = cog_task_velocity(J_t, t_bar, t_bar_0, c.lambda_3, q_l, rank_tol=c.cog_rank_tol) if c.use_cog else q_l
        D = self.D  # tasks 1 and 2 are solved for xi~ = D^-1 xi (AerialGraspConfig doc)
        xi = np.concatenate([q_g, np.zeros(4)]) / D
        # task 2: the image points, e_c = s_r - s_o; e_c' = J_c xi - Lbar_c omega_bar
        J_c, _ = underactuated_error_jacobian(cp.L, view.L_o)
        Lw_c = -view.L_tilt  # the carried points' tilt term (module doc of .common)
        e_c = (cp.xy - view.xy_o).ravel()
        errors["points_error"] = float(np.linalg.norm(e_c))
        if c.use_points:  # the reference path's rate fed forward (module doc of .common)
            e_ff = e_c + view.ref_rate / max(c.lambda_2, 1e-9)
            xi = points_task_velocity(J_c * D, e_ff, Lw_c, omega_bar, c.lambda_2, xi, rank_tol=c.rank_tol)
        # main task: the moments, e_m = s_mr - s_mo
        try:
            s_mr, s_mo = moment_features(cp.xy), moment_features(view.xy_o)
        except ValueError:  # a polygon seen with isotropic second moments: alpha, s_x, s_y undefined
            self.moments_undefined += 1
            errors["moments_error"] = float("nan")
            return xi * D, errors  # the lower tasks alone this cycle
        e_m = moment_feature_error(s_mr, s_mo)
        errors["moments_error"] = float(np.linalg.norm(e_m))
        if c.use_main:
            M_r, M_o = moment_features_jacobian_xy(cp.xy), moment_features_jacobian_xy(view.xy_o)
            J_m, _ = underactuated_error_jacobian(M_r @ cp.L, M_o @ view.L_o)
            e_ff = e_m + M_r @ view.ref_rate / max(c.lambda_1, 1e-9)
            xi = main_task_velocity(J_m * D, e_ff, M_r @ Lw_c, omega_bar, c.lambda_1, xi, rank_tol=c.rank_tol)
        return xi * D, errors
