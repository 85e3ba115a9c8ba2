"""Tests of the hierarchical task composition of the aerial manipulator (lecture papers/000,
"Aerial Visual Manipulation")."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.features.moments import moment_features, moment_features_interaction
from vismanip.servo.hierarchy import (
    cog_task_velocity,
    dexterity_velocity,
    main_task_velocity,
    null_space,
    pinv,
    points_task_velocity,
    prioritized_levels,
    prioritized_velocity,
    underactuated_error_jacobian,
    underactuated_split,
)

N_JOINTS = 3
N_XI = N_JOINTS + 4


def _rank_deficient(rng, k, n, r):
    return rng.normal(size=(k, r)) @ rng.normal(size=(r, n))


@pytest.mark.parametrize(("k", "n", "r"), [(1, 7, 1), (2, 7, 2), (6, 7, 6), (6, 7, 4), (8, 7, 7), (3, 3, 2)])
def test_null_space_projector_is_symmetric_idempotent_and_annihilated(k, n, r):
    rng = np.random.default_rng(10 * k + r)
    J = _rank_deficient(rng, k, n, r)
    N = null_space(J)
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    np.testing.assert_allclose(N @ N, N, atol=1e-12)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-10)
    assert np.trace(N) == pytest.approx(n - r, abs=1e-9)  # the null space's dimension
    np.testing.assert_allclose(pinv(J), np.linalg.pinv(J, rcond=1e-9), atol=1e-9)


def test_rank_tolerance_drops_tiny_singular_values():
    J = np.diag([1.0, 1e-12, 0.0])
    np.testing.assert_allclose(pinv(J), np.diag([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(null_space(J), np.diag([0.0, 1.0, 1.0]))
    np.testing.assert_allclose(pinv(J, rank_tol=0.0), np.diag([1.0, 1e12, 0.0]))
    np.testing.assert_allclose(null_space(np.zeros((2, 3))), np.eye(3))


def _random_tasks(rng, sizes, n=N_XI):
    return [(rng.normal(size=(k, n)), rng.normal(size=k)) for k in sizes]


@pytest.mark.parametrize("seed", range(5))
def test_lower_tasks_leave_the_higher_ones_unchanged(seed):
    rng = np.random.default_rng(seed)
    tasks = _random_tasks(rng, [3, 2, 2, N_XI])
    J1, x1 = tasks[0]
    target = J1 @ pinv(J1) @ x1
    for _ in range(5):  # whatever the lower tasks ask
        tasks[1:] = _random_tasks(rng, [2, 2, N_XI])
        xi = prioritized_velocity(tasks)
        np.testing.assert_allclose(J1 @ xi, target, atol=1e-10)
        # every level keeps its own task against the levels below it (the slide's recursion)
        for (J, x), level in zip(tasks, prioritized_levels(tasks)):
            np.testing.assert_allclose(J @ level, J @ pinv(J) @ x, atol=1e-10)
    # a full-rank first task of 6 rows is met exactly
    J1 = rng.normal(size=(6, N_XI))
    xi = prioritized_velocity([(J1, x1[:1].repeat(6)), *tasks[1:]])
    np.testing.assert_allclose(J1 @ xi, x1[:1].repeat(6), atol=1e-10)


def test_rank_deficient_first_task_still_shields_it():
    rng = np.random.default_rng(7)
    J1 = _rank_deficient(rng, 6, N_XI, 4)
    x1 = rng.normal(size=6)
    for _ in range(3):
        xi = prioritized_velocity([(J1, x1), *_random_tasks(rng, [2, N_XI])])
        np.testing.assert_allclose(J1 @ xi, J1 @ pinv(J1) @ x1, atol=1e-10)


def _moment_setup(rng):
    """A target polygon seen by a camera aligned with the body, carried points moving with the
    joints through a random L_r (6 x n)."""
    xy_o = np.array([[-0.2, -0.05], [0.2, -0.04], [0.21, 0.05], [-0.19, 0.06]]) + rng.uniform(-0.05, 0.05, 2)
    Z = 1.0 + 0.1 * xy_o[:, 0]
    L_mo = moment_features_interaction(xy_o, Z)
    L_mr = rng.normal(size=(6, N_JOINTS))
    return xy_o, L_mo, L_mr


def test_error_kinematics_split_matches_the_full_twist():
    rng = np.random.default_rng(3)
    _, L_mo, L_mr = _moment_setup(rng)
    J_m, L_bar = underactuated_error_jacobian(L_mr, L_mo)
    assert J_m.shape == (6, N_XI) and L_bar.shape == (6, 2)
    q_dot, v, w = rng.normal(size=N_JOINTS), rng.normal(size=3), rng.normal(size=3)
    e_dot = L_mr @ q_dot - L_mo @ np.r_[v, w]  # e_m = s_mr - s_mo
    xi = np.r_[q_dot, v, w[2]]
    np.testing.assert_allclose(J_m @ xi - L_bar @ w[:2], e_dot, atol=1e-12)
    # with a camera turned on the body: L V_cam_body, then the same split
    V = np.kron(np.eye(2), np.linalg.qr(rng.normal(size=(3, 3)))[0])
    a, b = underactuated_split(L_mo, V)
    np.testing.assert_allclose(np.c_[a[:, :3], b, a[:, 3:]], L_mo @ V, atol=1e-14)


def test_main_task_law_gives_exponential_decrease_under_roll_and_pitch_rates():
    rng = np.random.default_rng(4)
    xy_o, L_mo, L_mr = _moment_setup(rng)
    J_m, L_bar = underactuated_error_jacobian(L_mr, L_mo)
    e_m = 0.05 * rng.normal(size=6)
    omega_bar = np.array([0.3, -0.2])
    for xi2 in (None, rng.normal(size=N_XI)):
        xi = main_task_velocity(J_m, e_m, L_bar, omega_bar, 2.0, xi2)
        np.testing.assert_allclose(J_m @ xi - L_bar @ omega_bar, -2.0 * e_m, atol=1e-10)
    assert moment_features(xy_o).shape == (6,)


def test_the_slide_laws_are_the_generic_composition():
    rng = np.random.default_rng(5)
    _, L_mo, L_mr = _moment_setup(rng)
    J_m, L_m_bar = underactuated_error_jacobian(L_mr, L_mo)
    J_c, L_c_bar = rng.normal(size=(8, N_XI)), rng.normal(size=(8, 2))
    e_m, e_c, w = rng.normal(size=6), rng.normal(size=8), rng.normal(size=2)
    J_t = rng.normal(size=(2, N_JOINTS))
    q, q_min, q_max = rng.uniform(-1, 1, N_JOINTS), -2.0 * np.ones(N_JOINTS), 1.5 * np.ones(N_JOINTS)
    q_l = dexterity_velocity(q, q_min, q_max, 0.5)
    q_g = cog_task_velocity(J_t, [0.02, -0.01], [0.0, 0.0], 1.0, q_l)
    xi3 = np.r_[q_g, np.zeros(4)]
    xi2 = points_task_velocity(J_c, e_c, L_c_bar, w, 1.5, xi3)
    xi = main_task_velocity(J_m, e_m, L_m_bar, w, 2.0, xi2)
    generic = prioritized_velocity([(J_m, -2.0 * e_m + L_m_bar @ w), (J_c, L_c_bar @ w - 1.5 * e_c), (np.eye(N_XI), xi3)])
    np.testing.assert_allclose(xi, generic, atol=1e-12)


def test_cog_task_drives_the_offset_and_keeps_dexterity_in_its_null_space():
    rng = np.random.default_rng(6)
    J_t = rng.normal(size=(2, N_JOINTS))
    t_bar, t_bar_0 = np.array([0.03, -0.02]), np.array([0.01, 0.0])
    q_l = rng.normal(size=N_JOINTS)
    q_g = cog_task_velocity(J_t, t_bar, t_bar_0, 2.0, q_l)
    np.testing.assert_allclose(J_t @ q_g, -2.0 * (t_bar - t_bar_0), atol=1e-12)
    np.testing.assert_allclose(q_g - cog_task_velocity(J_t, t_bar, t_bar_0, 2.0), null_space(J_t) @ q_l, atol=1e-12)


def test_dexterity_moves_joints_toward_mid_range():
    q_min, q_max = np.array([-1.0, 0.0, -2.5]), np.array([1.0, 2.0, 0.5])
    mid = 0.5 * (q_min + q_max)
    q = np.array([0.9, 0.1, 0.4])
    np.testing.assert_allclose(dexterity_velocity(mid, q_min, q_max, 3.0), 0.0)
    dist = [np.abs(q - mid)]
    for _ in range(50):  # Euler steps of 20 ms
        qd = dexterity_velocity(q, q_min, q_max, 3.0)
        assert np.all(qd * (q - mid) <= 0)
        q = q + 0.02 * qd
        dist.append(np.abs(q - mid))
    assert np.all(np.diff(np.array(dist), axis=0) < 0)
    np.testing.assert_allclose(dist[-1], dist[0] * 0.94**50, rtol=1e-12)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="tasks: expected at least one"):
        prioritized_velocity([])
    with pytest.raises(ValueError, match=r"tasks\[1\] J: expected a \(k, 3\) matrix"):
        prioritized_velocity([(np.eye(3), np.zeros(3)), (np.eye(2), np.zeros(2))])
    with pytest.raises(ValueError, match=r"tasks\[0\] xdot: expected shape \(3,\)"):
        prioritized_velocity([(np.eye(3), np.zeros(2))])
    with pytest.raises(ValueError, match=r"L: expected a \(k, 6\) matrix"):
        underactuated_split(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="L_r: expected 6 rows like L_o"):
        underactuated_error_jacobian(np.zeros((4, 3)), np.zeros((6, 6)))
    with pytest.raises(ValueError, match=r"e_m: expected shape \(6,\)"):
        main_task_velocity(np.zeros((6, 7)), np.zeros(5), np.zeros((6, 2)), [0, 0], 1.0)
    with pytest.raises(ValueError, match="lambda_2: expected a value >= 0"):
        points_task_velocity(np.zeros((2, 7)), np.zeros(2), np.zeros((2, 2)), [0, 0], -1.0)
    with pytest.raises(ValueError, match="q_min: expected q_min < q_max"):
        dexterity_velocity([0.0], [1.0], [0.0], 1.0)
    with pytest.raises(ValueError, match="rank_tol: expected a value >= 0"):
        null_space(np.eye(2), rank_tol=-1.0)
