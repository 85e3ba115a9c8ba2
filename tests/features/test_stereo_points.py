"""Tests of the stereo feature vector (papers/002 eq. 1) and the Case-1 Jacobian (eq. 3)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.features.stereo_points import (
    FEATURE_NAMES,
    projection_jacobian,
    project_stereo_features,
    retained_coordinates_conditioning,
    split_feature_vector,
    stereo_feature_jacobian,
    stereo_feature_vector,
    stereo_targets,
)
from vismanip.robot.kinematics import fk, jacobian, link_frames
from vismanip.robot.models import get_robot
from vismanip.spatial import look_at_R, make_T, rotx

SPEC = get_robot("panda")
T_EE_HEAD = make_T(t=[0.0, 0.0, 0.10])  # cup centre 10 cm beyond the flange
# The wrist marker on the forearm (link 4), 70% of the way from the elbow to the wrist centre:
# its distance to the head changes with joints 5-7, which J needs for rank 6 (see below).
WRIST_LINK = 3
P_WRIST_LINK = 0.7 * SPEC.link_length(3)
Q0 = np.array([0.1, -0.3, 0.05, -2.0, 0.1, 1.9, 0.8])
CAM = PinholeCamera.from_fovy(320, 240, 50.0)


def cameras():
    """Two cameras behind the arm, to the left and the right, looking at the work space."""
    target = np.array([0.5, 0.0, 0.5])
    eyes = (np.array([-0.9, 0.9, 1.1]), np.array([-0.9, -0.8, 1.0]))
    return [make_T(look_at_R(e, target), e) for e in eyes]


def link_point_jacobian(q, link, p_link):
    """Position (3,) and positional Jacobian (3, n) of a point fixed to link ``link`` (base frame)."""
    frames = link_frames(SPEC, q)
    T = frames[link]
    p = T[:3, :3] @ p_link + T[:3, 3]
    J = np.zeros((3, SPEC.n))
    for j in range(link + 1):
        z = frames[j][:3, :3] @ SPEC.joints[j].axis
        J[:, j] = np.cross(z, p - frames[j][:3, 3])
    return p, J


def markers(q):
    p_head = fk(SPEC, q, T_EE_HEAD)[:3, 3]
    J_head = jacobian(SPEC, q, T_EE_HEAD[:3, 3])[:3]
    p_wrist, J_wrist = link_point_jacobian(q, WRIST_LINK, P_WRIST_LINK)
    return p_head, J_head, p_wrist, J_wrist


def features(q, TL, TR, camL=CAM, camR=CAM):
    p_head, _, p_wrist, _ = markers(q)
    return project_stereo_features(p_head, p_wrist, TL, camL, TR, camR)


def test_link_point_jacobian_helper_matches_fk():
    # the helper used below, on the ee itself, agrees with robot.kinematics
    q = Q0
    T_last = link_frames(SPEC, q)[SPEC.n - 1]
    p_ee_in_last = np.linalg.inv(T_last) @ np.append(fk(SPEC, q)[:3, 3], 1.0)
    p, J = link_point_jacobian(q, SPEC.n - 1, p_ee_in_last[:3])
    np.testing.assert_allclose(J, jacobian(SPEC, q)[:3], atol=1e-12)


def test_feature_vector_layout_eq1():
    u = stereo_feature_vector([1, 2], [3, 4], [5, 6], [7, 8])
    np.testing.assert_array_equal(u, [1, 2, 3, 4, 5, 7])
    assert FEATURE_NAMES[4] == "u_head_R"
    parts = split_feature_vector(u)
    assert parts["u_wrist_R"] == 7.0
    np.testing.assert_array_equal(parts["wrist_L"], [3, 4])


def test_markers_are_in_both_images():
    TL, TR = cameras()
    u = features(Q0, TL, TR)
    assert np.all(np.isfinite(u))
    assert np.all((u >= 0) & (u <= 320))
    assert 0 <= u[1] <= 240 and 0 <= u[3] <= 240


@pytest.mark.parametrize("dist", [(0.0,) * 5, (-0.2, 0.05, 0.001, -0.002, 0.01)])
def test_projection_jacobian_finite_differences(dist):
    cam = PinholeCamera(320, 240, 280.0, 275.0, 160.5, 118.0, dist)
    p = np.array([0.3, -0.2, 1.4])
    J = projection_jacobian(cam, p)
    h = 1e-6
    J_fd = np.column_stack([(cam.project(p + h * e) - cam.project(p - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(J, J_fd, rtol=1e-7, atol=1e-6)


def test_projection_jacobian_behind_camera_is_nan():
    assert np.all(np.isnan(projection_jacobian(CAM, np.array([0.0, 0.0, -1.0]))))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_case1_jacobian_against_finite_differences(seed):
    """J = du/dtheta from the arm's and the cameras' geometry (Case 1) vs central differences of f(theta) (eq. 2)."""
    rng = np.random.default_rng(seed)
    q = Q0 + rng.uniform(-0.2, 0.2, 7)
    TL, TR = cameras()
    # a camera with distortion on one side, to cover the chained distortion Jacobian
    camR = PinholeCamera(320, 240, 260.0, 262.0, 158.0, 121.0, (-0.1, 0.02, 0.0005, -0.0005, 0.0))
    p_head, J_head, p_wrist, J_wrist = markers(q)
    J = stereo_feature_jacobian(p_head, J_head, p_wrist, J_wrist, TL, CAM, TR, camR)
    assert J.shape == (6, 7)
    h = 1e-6
    J_fd = np.column_stack(
        [(features(q + h * e, TL, TR, CAM, camR) - features(q - h * e, TL, TR, CAM, camR)) / (2 * h) for e in np.eye(7)]
    )
    err = np.max(np.abs(J - J_fd)) / np.max(np.abs(J))
    assert err < 1e-7, err
    # the wrist rows do not depend on joints 5-7 (the marker is on link 4)
    np.testing.assert_allclose(J[[2, 3, 5], 4:], 0.0, atol=1e-9)


def test_rank_6_at_the_ready_pose():
    """At Q0 the six features have full rank (eq. 5's assumption rank J = 6), but only just:
    the sixth direction (a change of the 3-D head-wrist distance) is reachable only through
    the wrist joints, and sigma_6 / sigma_1 is about 8e-4 here (0.006 median over random poses
    for the 3-D map): eq. 6's eps is what keeps the law usable."""
    TL, TR = cameras()
    s = np.linalg.svd(stereo_feature_jacobian(*markers(Q0), TL, CAM, TR, CAM), compute_uv=False)
    assert 1e-4 < s[-1] / s[0] < 1e-2, s


def test_rank_drops_to_5_when_head_wrist_distance_is_fixed():
    """With both markers on one rigid body (or the wrist marker at the wrist centre, which lies on
    the axes of joints 5 and 6 while the head lies on axis 7) the two 3-D points keep their
    distance, the six features move on a 5-dimensional set and rank J = 5: the paper's
    "rank J = 6" (eq. 5) then fails and only the SR-inverse (eq. 6) keeps the law defined."""
    TL, TR = cameras()
    p_head, J_head, _, _ = markers(Q0)
    p_wc, J_wc = link_point_jacobian(Q0, 5, np.zeros(3))  # wrist centre (frames 5 and 6 share it)
    s = np.linalg.svd(stereo_feature_jacobian(p_head, J_head, p_wc, J_wc, TL, CAM, TR, CAM), compute_uv=False)
    assert s[-1] / s[0] < 1e-10, s


def test_world_jacobians_with_a_moved_base():
    """Jacobians given in the world (R_world_base J_base) with the arm not at the origin."""
    T_world_base = make_T(rotx(0.0) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]), [0.2, -0.1, 0.05])
    TL, TR = cameras()

    def world_markers(q):
        p_head, J_head, p_wrist, J_wrist = markers(q)
        R, t = T_world_base[:3, :3], T_world_base[:3, 3]
        return R @ p_head + t, R @ J_head, R @ p_wrist + t, R @ J_wrist

    ph, Jh, pw, Jw = world_markers(Q0)
    J = stereo_feature_jacobian(ph, Jh, pw, Jw, TL, CAM, TR, CAM)
    h = 1e-6

    def f(q):
        a, _, b, _ = world_markers(q)
        return project_stereo_features(a, b, TL, CAM, TR, CAM)

    J_fd = np.column_stack([(f(Q0 + h * e) - f(Q0 - h * e)) / (2 * h) for e in np.eye(7)])
    np.testing.assert_allclose(J, J_fd, rtol=1e-6, atol=1e-5)


def test_retained_coordinates_need_a_horizontal_baseline():
    """Dropping v_R (eq. 1) is fine for left/right cameras; it loses depth when the baseline is vertical."""
    TL, TR = cameras()
    p = np.array([0.5, 0.0, 0.6])
    s = retained_coordinates_conditioning(p, TL, CAM, TR, CAM)
    assert s[-1] / s[0] > 0.1, s
    # two parallel cameras, one above the other: epipolar lines are image columns
    R = look_at_R(np.array([-1.0, 0.0, 0.6]), np.array([0.0, 0.0, 0.6]))
    T_low, T_high = make_T(R, [-1.0, 0.0, 0.4]), make_T(R, [-1.0, 0.0, 0.8])
    s_v = retained_coordinates_conditioning(p, T_low, CAM, T_high, CAM)
    assert s_v[-1] / s_v[0] < 1e-9, s_v


class _Line:
    """A horizontal image line v = v0: nearest point is straight up/down."""

    def __init__(self, v0):
        self.v0 = v0

    def nearest_point(self, uv):
        return np.array([uv[0], self.v0])


def test_stereo_targets_take_nearest_points_in_each_image():
    u = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    u_d = stereo_targets(_Line(100.0), _Line(5.0), u, v_head_R=7.0, v_wrist_R=8.0)
    np.testing.assert_array_equal(u_d, [10.0, 100.0, 30.0, 100.0, 50.0, 60.0])


def test_bad_shapes_raise():
    TL, TR = cameras()
    with pytest.raises(ValueError, match=r"uv_head_L: expected shape \(2,\), got \(3,\)"):
        stereo_feature_vector([1, 2, 3], [3, 4], [5, 6], [7, 8])
    with pytest.raises(ValueError, match=r"expected J_head_world and J_wrist_world of equal shape \(3, n\)"):
        stereo_feature_jacobian(np.zeros(3), np.zeros((6, 7)), np.zeros(3), np.zeros((6, 7)), TL, CAM, TR, CAM)
    with pytest.raises(ValueError, match=r"T_world_camL: expected a pose \(4, 4\)"):
        project_stereo_features(np.zeros(3), np.zeros(3), np.eye(3), CAM, TR, CAM)


def test_library_link_point_jacobian_against_finite_differences():
    from vismanip.features.stereo_points import link_point_jacobian as lib_lpj

    rng = np.random.default_rng(11)
    q = Q0 + rng.normal(0.0, 0.2, 7)
    for link in (3, 6):
        p_link = rng.normal(0.0, 0.1, 3)
        p, J = lib_lpj(SPEC, q, link, p_link)
        p_ref, J_ref = link_point_jacobian(q, link, p_link)
        np.testing.assert_allclose(p, p_ref, atol=1e-12)
        h = 1e-6
        Jn = np.column_stack([(lib_lpj(SPEC, q + h * e, link, p_link)[0] - lib_lpj(SPEC, q - h * e, link, p_link)[0]) / (2 * h) for e in np.eye(7)])
        np.testing.assert_allclose(J, Jn, atol=1e-8)
        assert np.all(J[:, link + 1:] == 0.0)
    with pytest.raises(ValueError, match=r"expected a link index in \[0, 6\]"):
        lib_lpj(SPEC, q, 7, np.zeros(3))
    with pytest.raises(ValueError, match=r"expected q of shape \(7,\)"):
        lib_lpj(SPEC, q[:6], 3, np.zeros(3))
