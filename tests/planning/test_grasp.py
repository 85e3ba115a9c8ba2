"""Top-down grasps from points and from an ellipsoid (planning/grasp.py)."""

import math

import numpy as np
import pytest

from vismanip.planning.grasp import JawGeometry, fill_convex, plan_top_grasp, quadric_top_grasp, tcp_rotation


def _box(sx, sy, sz, step=0.004, at=(0.0, 0.0)):
    g = np.mgrid[-sx / 2:sx / 2 + 1e-9:step, -sy / 2:sy / 2 + 1e-9:step, 0:sz + 1e-9:step].reshape(3, -1).T
    surf = (np.abs(g[:, 0]) > sx / 2 - step / 2) | (np.abs(g[:, 1]) > sy / 2 - step / 2) | (g[:, 2] > sz - step / 2)
    return g[surf] + np.array([at[0], at[1], 0.0])


def test_tcp_rotation_is_a_rotation_looking_down():
    for yaw in np.linspace(-3, 3, 7):
        R = tcp_rotation(yaw)
        assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 2], [0, 0, -1])


def test_box_grasped_across_its_narrow_side():
    corners = np.array([[x, y, z] for x in (-0.02, 0.02) for y in (-0.06, 0.06) for z in (0.0, 0.1)])
    pts = np.vstack([_box(0.04, 0.12, 0.10), fill_convex([corners])])
    g = plan_top_grasp(pts, 0.0)
    assert g.success
    closing = g.R_world_tcp[:, 1]
    assert abs(closing[0]) > 0.95  # across the 4 cm side (x), not the 12 cm one
    assert g.width_m == pytest.approx(0.04, abs=0.006)
    assert abs(g.p_world[0]) < 0.01 and abs(g.p_world[1]) < 0.03
    jaw = JawGeometry()
    assert g.p_world[2] - jaw.pad_height_m / 2 >= jaw.table_clearance_m - 1e-9


def test_too_wide_object_has_no_grasp_with_a_reason():
    corners = np.array([[x, y, z] for x in (-0.06, 0.06) for y in (-0.06, 0.06) for z in (0.0, 0.05)])
    solid = np.vstack([_box(0.12, 0.12, 0.05), fill_convex([corners])])
    g = plan_top_grasp(solid, 0.0)
    assert not g.success and g.reason == "no top-down grasp fits the jaw" and g.n_candidates > 0


def test_a_neighbour_in_the_way_moves_the_grasp():
    pts = _box(0.04, 0.12, 0.10)
    free = plan_top_grasp(pts, 0.0)
    # a tall neighbour right where the fingers would come down across x
    wall = _box(0.02, 0.16, 0.25, at=(0.075, 0.0))
    g = plan_top_grasp(pts, 0.0, obstacles_world=wall)
    assert free.success
    assert not g.success or abs(g.R_world_tcp[0, 1]) < 0.9 or g.p_world[2] > free.p_world[2]


def test_bad_points_are_named():
    with pytest.raises(ValueError, match="points_world"):
        plan_top_grasp(np.zeros((3, 3)), 0.0)


def test_quadric_grasp_closes_along_the_minor_horizontal_axis():
    R = np.array([[math.cos(0.5), -math.sin(0.5), 0], [math.sin(0.5), math.cos(0.5), 0], [0, 0, 1]])
    g = quadric_top_grasp([0.5, 0.1, 0.08], R, [0.06, 0.025, 0.08], 0.0)
    assert g.success and g.width_m == pytest.approx(0.05, abs=2e-3)
    assert abs(abs(g.R_world_tcp[:, 1] @ R[:, 1]) - 1.0) < 0.01
    wide = quadric_top_grasp([0.5, 0.1, 0.08], np.eye(3), [0.06, 0.05, 0.08], 0.0)
    assert not wide.success and "does not fit the jaw" in wide.reason
