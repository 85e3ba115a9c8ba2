"""Interception planning of papers/004: reachable volumes (Ch. IV), prediction (eqs. 24-26),
accelerations (eq. 45), the sigmoid blocks and their saturation (Ch. III, Figs. 28-29)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.camera.kinect import thesis_T_world_cam
from vismanip.planning.interception import (
    FRAMES_ALL_FIRST_FRAME,
    FRAMES_BLUR_ONE_FRAME,
    FRAMES_TWO_FRAME,
    InterceptionSettings,
    InterceptionTarget,
    JointState,
    RendezvousSettings,
    SigmoidProfile,
    camera_to_world,
    earliest_rendezvous,
    frames_needed_for_camera,
    plan_interception,
    predict_position,
    reachable_volume,
    thesis_joint_accelerations,
    time_to_reach,
)
from vismanip.robot.kinematics import fk
from vismanip.robot.models.crs_catalyst5 import crs_catalyst5, crs_working_volume


# ---------------------------------------------------------------------------- Ch. IV numbers
def test_thesis_volumes_as_published():
    v1 = reachable_volume(FRAMES_TWO_FRAME)
    v2 = reachable_volume(FRAMES_BLUR_ONE_FRAME)
    v3 = reachable_volume(FRAMES_ALL_FIRST_FRAME)
    # displacements of the text: 67.335, 134.67, 134.67 mm; then 150, 134.67, 300 mm
    np.testing.assert_allclose(v1.displacements_mm, [67.335, 134.67, 134.67], atol=1e-9)
    np.testing.assert_allclose(v2.displacements_mm, [150.0, 134.67, 300.0], atol=1e-9)
    np.testing.assert_allclose(v3.displacements_mm, [150.0, 300.0, 300.0], atol=1e-9)
    assert round(v1.volume_mm3, 2) == 1221188.16  # V1, printed to 0.01 mm^3
    assert round(v2.volume_mm3) == 6060150  # V2
    assert round(v3.volume_mm3) == 13500000  # "13500000 mm" if v_y were known
    assert round(v1.volume_mm3 / v2.volume_mm3, 1) == 0.2  # V1 / V2 ~ 0.2
    assert round(v1.volume_mm3 / v3.volume_mm3, 2) == 0.09  # ~ 0.09
    assert v2.volume_mm3 / v1.volume_mm3 == pytest.approx(4.96, abs=0.005)  # the abstract's 4.96


def test_volumes_without_the_thesis_rounding():
    v1 = reachable_volume(FRAMES_TWO_FRAME, round_time_s=None)
    np.testing.assert_allclose(v1.times_s, 0.1 - 1 / 30)
    np.testing.assert_allclose(v1.displacements_m, 0.5 * np.array([30.0, 60.0, 60.0]) * (0.2 / 3) ** 2)
    assert v1.volume_mm3 == pytest.approx(1185185.185, rel=1e-9)
    # a slower camera leaves less time: 15 fps, two frames
    assert reachable_volume(FRAMES_TWO_FRAME, frame_rate_hz=15.0).times_s[0] == pytest.approx(0.033)


def test_volume_input_errors():
    with pytest.raises(ValueError, match="frames_needed must be 3 integers >= 1"):
        reachable_volume((0, 1, 1))
    with pytest.raises(ValueError, match="accel_limits_mps2 must be 3 positive"):
        reachable_volume(FRAMES_TWO_FRAME, accel_limits_mps2=(30.0, 60.0))


def test_frames_needed_follow_the_camera():
    assert frames_needed_for_camera(thesis_T_world_cam()) == FRAMES_BLUR_ONE_FRAME
    assert frames_needed_for_camera(np.eye(3)) == (1, 1, 2)


# ---------------------------------------------------------------------------- state, eq. 24-26, 45
def test_camera_to_world_rotates_velocities_only():
    T = thesis_T_world_cam()
    p, v = camera_to_world(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), T)
    np.testing.assert_allclose(p, [0.533, -0.812 + 1.0, 0.431], atol=1e-12)
    np.testing.assert_allclose(v, [1.0, 0.0, 0.0], atol=1e-12)  # camera x = world x
    _, v = camera_to_world(np.zeros(3), np.array([0.0, 0.0, 2.0]), T)
    np.testing.assert_allclose(v, [0.0, 2.0, 0.0], atol=1e-12)  # camera depth = world y (Ch. II)
    with pytest.raises(ValueError, match=r"expected T_world_cam of shape \(4, 4\)"):
        camera_to_world(np.zeros(3), np.zeros(3), np.eye(3))


def test_prediction_is_eqs_24_26():
    p0 = np.array([0.3, -0.5, 0.6])
    v0 = np.array([1.0, 3.0, 2.0])
    p = predict_position(p0, v0, 0.1)
    np.testing.assert_allclose(p, [0.4, -0.2, 0.6 + 0.2 - 0.5 * 9.81 * 0.01])
    P = predict_position(p0, v0, np.array([0.0, 0.1]))
    assert P.shape == (2, 3)
    np.testing.assert_allclose(P[1], p)


def test_eq45_accelerations():
    qdd = thesis_joint_accelerations(np.zeros(3), np.array([0.1, -0.2, 0.0]), 0.1)
    np.testing.assert_allclose(qdd, [20.0, -40.0, 0.0])
    # with a start velocity (eq. 44 without the thesis' theta_dot_0 = 0)
    np.testing.assert_allclose(thesis_joint_accelerations(np.zeros(1), np.array([0.1]), 0.1, np.array([1.0])), [0.0])


# ---------------------------------------------------------------------------- the sigmoid block
@pytest.mark.parametrize(
    "q0, v0, q1, vmax, amax",
    [
        (0.0, 0.0, 1.0, 2.0, 4.0),  # triangular
        (0.0, 0.0, 3.0, 1.0, 4.0),  # cruises at v_max
        (0.5, 0.0, -1.0, 2.0, 3.0),  # negative direction
        (0.0, 1.5, 1.0, 2.0, 4.0),  # moving towards the target
        (0.0, -1.0, 1.0, 2.0, 4.0),  # moving away first
        (0.0, 3.0, 0.2, 2.0, 4.0),  # too fast: overshoots and comes back
        (0.0, 3.0, 5.0, 2.0, 4.0),  # faster than v_max: slows down first
    ],
)
def test_sigmoid_profile_respects_its_bounds_and_arrives(q0, v0, q1, vmax, amax):
    prof = SigmoidProfile.plan(q0, v0, q1, vmax, amax)
    ts = np.linspace(0.0, prof.duration_s, 2001)
    S = np.array([prof.sample(t) for t in ts])
    assert S[0, 0] == pytest.approx(q0) and S[0, 1] == pytest.approx(v0)
    assert S[-1, 0] == pytest.approx(q1, abs=1e-9) and S[-1, 1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.abs(S[:, 2]) <= amax + 1e-12)
    assert np.all(np.abs(S[:, 1]) <= max(vmax, abs(v0)) + 1e-9)
    # velocity is continuous and the integral of it is the position
    assert np.max(np.abs(np.diff(S[:, 1]))) < amax * (ts[1] - ts[0]) * 1.01
    np.testing.assert_allclose(np.diff(S[:, 0]), 0.5 * (S[1:, 1] + S[:-1, 1]) * np.diff(ts), atol=1e-6)
    assert prof.sample(prof.duration_s + 1.0) == (q1, 0.0, 0.0)


def test_rest_to_rest_times():
    # triangular: T = 2 sqrt(d / a); with a = 2 d / t^2 (eq. 45) it arrives at sqrt(2) t
    d, t = 0.3, 0.1
    prof = SigmoidProfile.plan(0.0, 0.0, d, 1e3, 2 * d / t**2)
    assert prof.duration_s == pytest.approx(math.sqrt(2) * t)
    assert not prof.velocity_saturated
    prof = SigmoidProfile.plan(0.0, 0.0, d, 1e3, 4 * d / t**2)
    assert prof.duration_s == pytest.approx(t)
    prof = SigmoidProfile.plan(0.0, 0.0, 3.0, 1.0, 4.0)
    assert prof.velocity_saturated and prof.duration_s == pytest.approx(3.0 / 1.0 + 1.0 / 4.0)
    with pytest.raises(Exception, match="SigmoidProfile.a_max: expected a value > 0"):
        SigmoidProfile.plan(0.0, 0.0, 1.0, 1.0, 0.0)


# ---------------------------------------------------------------------------- plan_interception
@pytest.fixture(scope="module")
def fast_arm():
    return crs_catalyst5("table6")


def test_plan_reaches_a_point_in_time_with_table6_limits(fast_arm):
    spec = fast_arm
    wv = crs_working_volume(spec)
    target = wv.center + np.array([0.05, 0.10, -0.05])
    plan = plan_interception(spec, JointState(spec.q_home), InterceptionTarget(target, 0.1), InterceptionSettings("arrive", wv))
    assert plan.success, plan.reason
    assert plan.in_time
    assert plan.miss_at_deadline_m < 1e-9
    np.testing.assert_allclose(fk(spec, plan.q_target)[:3, 3], target, atol=1e-12)
    np.testing.assert_allclose(plan.qdd_eq45[3:], 0.0)
    np.testing.assert_allclose(plan.qdd_used[:3], 2 * np.abs(plan.qdd_eq45[:3]))
    # the thesis' own acceleration: sqrt(2) t late
    late = plan_interception(spec, JointState(spec.q_home), InterceptionTarget(target, 0.1), InterceptionSettings("thesis", wv))
    assert not late.success and late.reason.startswith("too late: joint1 arrives at 0.141 s")
    assert late.miss_at_deadline_m > 0.01


def test_plan_saturates_at_the_a255_limits():
    spec = crs_catalyst5("a255")  # 8.7 rad/s^2, 3.67 rad/s
    wv = crs_working_volume(spec)
    target = wv.center + np.array([0.05, 0.10, -0.05])
    plan = plan_interception(spec, JointState(spec.q_home), InterceptionTarget(target, 0.1), InterceptionSettings("thesis", wv))
    assert not plan.success and "too late" in plan.reason
    assert plan.saturated["acceleration"][:3].all()
    np.testing.assert_allclose(plan.qdd_used[:3], 8.7)
    # a start from a moving state is accepted (re-planning after the second frame)
    q, qd, _ = plan.trajectory.sample(0.05)
    replan = plan_interception(spec, JointState(q, qd, 0.05), InterceptionTarget(target + [0.0, 0.02, 0.0], 0.05), InterceptionSettings("limit"))
    q2, qd2, _ = replan.trajectory.sample(0.05)
    np.testing.assert_allclose(q2, q)
    np.testing.assert_allclose(qd2, qd)


def test_plan_gives_reasons_for_misses(fast_arm):
    spec = fast_arm
    wv = crs_working_volume(spec)
    outside = plan_interception(spec, JointState(spec.q_home), InterceptionTarget(wv.center + [0.3, 0.0, 0.0], 0.1), InterceptionSettings(working_volume=wv))
    assert not outside.success and outside.reason.startswith("outside the working volume")
    assert outside.trajectory is None
    far = plan_interception(spec, JointState(spec.q_home), InterceptionTarget(np.array([1.2, 0.0, 0.5]), 0.1))
    assert not far.success and far.reason == "out of reach"
    behind = plan_interception(spec, JointState(spec.q_home), InterceptionTarget(np.array([0.33, 0.0, 0.508]), 0.1), InterceptionSettings("limit"))
    assert not behind.success and behind.reason.startswith("outside joint range (clipped): joint2")
    assert behind.saturated["position"][1]
    assert behind.q_target[1] == 0.0
    with pytest.raises(ValueError, match=r"expected current.q of shape \(5,\)"):
        plan_interception(spec, JointState(np.zeros(3)), InterceptionTarget(wv.center, 0.1))
    with pytest.raises(ValueError, match="accel must be 'thesis', 'arrive' or 'limit'"):
        InterceptionSettings(accel="max")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"JointState.qd: expected shape \(3,\)"):
        JointState(np.zeros(3), np.zeros(5))
    with pytest.raises(ValueError, match="InterceptionTarget.time_s: expected a value > 0"):
        InterceptionTarget(wv.center, 0.0)


def test_layering_of_the_interception_modules():
    """robot/ and planning/ use numpy/scipy only; the vision and camera parts no MuJoCo."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "sys.modules['mujoco'] = None\nsys.modules['open3d'] = None\nsys.modules['cv2'] = None\n"
        "import vismanip.robot.models.crs_catalyst5, vismanip.robot.ik_crs, vismanip.planning.interception\n"
        "import vismanip.camera.kinect\n"
        "sys.modules.pop('cv2')\n"
        "import vismanip.vision.depth_blobs, vismanip.vision.motion_blur, vismanip.vision.blur_synthetic\n"
        "import vismanip.commands.blur_velocity, vismanip.commands.blur_synthetic\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_one_frame_pipeline_in_the_thesis_cell():
    """Render the object in the thesis' camera, measure (blur), go to the world (eqs. 48-49),
    predict 0.1 s ahead (eqs. 24-26) and compare with the true prediction; v_y (world) is the
    camera's depth velocity, unknown from one frame (Ch. II), so the true v_y is taken as 0."""
    from vismanip.camera.kinect import kinect_thesis_camera
    from vismanip.spatial import inv_T, transform_points
    from vismanip.vision.blur_synthetic import SyntheticBackground, SyntheticObject, SyntheticSensor, render_blurred_object
    from vismanip.vision.depth_blobs import detect_depth_blob
    from vismanip.vision.motion_blur import BlurConfig, blur_velocity

    cam = kinect_thesis_camera()
    T_wc = thesis_T_world_cam()
    p_w = np.array([0.60, 0.70, 0.55])  # 1.51 m in front of the camera
    v_w = np.array([-2.5, 0.0, 1.5])  # in the image plane (world x, z)
    R_cw = T_wc[:3, :3].T
    p_c = transform_points(inv_T(T_wc), p_w)
    fr = render_blurred_object(
        cam, p_c, R_cw @ v_w, 0.0167, SyntheticObject(), SyntheticBackground(depth_m=3.5), SyntheticSensor(8, depth_fraction=0.0)
    )
    det = detect_depth_blob(fr.depth_m, cam, background_m=3.5)
    bv = blur_velocity(fr.rgb, fr.depth_m, det.blob, cam, 0.0167, BlurConfig(depth_exposure_fraction=0.0))
    assert bv.success and bv.estimate.sign_known
    p0, v0 = camera_to_world(bv.p_cam, bv.v_cam, T_wc)
    np.testing.assert_allclose(v0, v_w, atol=0.1)
    # the blob's position is the object's at the depth frame (start of the exposure)
    p_start = p_w - v_w * 0.0167 / 2
    np.testing.assert_allclose(p0[[0, 2]], p_start[[0, 2]], atol=0.005)
    pred = predict_position(p0, v0, 0.1)
    truth = predict_position(p_start, v_w, 0.1)
    assert np.linalg.norm(pred - truth) < 0.015


# ---------------------------------------------------------------------------- rendezvous
def test_time_to_reach_is_the_slowest_joints_time_optimal_profile():
    spec = crs_catalyst5()  # A255 joint speeds, Table 6 accelerations
    wv = crs_working_volume(spec)
    home = fk(spec, spec.q_home)[:3, 3]
    assert time_to_reach(spec, spec.q_home, None, home)[0] < 1e-6  # the IK is exact to ~1e-14 rad
    target = wv.center + np.array([0.0, 0.15, -0.05])
    t, q = time_to_reach(spec, spec.q_home, None, target)
    np.testing.assert_allclose(fk(spec, q)[:3, 3], target, atol=1e-12)
    expect = max(SigmoidProfile.plan(0.0, 0.0, q[i], spec.qd_max[i], spec.qdd_max[i]).duration_s for i in range(3))
    assert t == pytest.approx(expect)
    # joint 1 turns 0.35 rad: beyond what 3.67 rad/s allows in 0.1 s, within reach of Table 6's speeds
    assert t > 0.1 and time_to_reach(crs_catalyst5("table6"), spec.q_home, None, target)[0] < 0.1
    # outside the joint ranges (q2 < 0 with the wrist held): not reachable
    t_out, q_out = time_to_reach(spec, spec.q_home, None, np.array([0.33, 0.0, 0.51]))
    assert t_out == math.inf and q_out is None


def test_earliest_rendezvous_waits_for_the_object_where_the_arm_can_be_first():
    spec = crs_catalyst5()
    wv = crs_working_volume(spec)
    g = np.array([0.0, 0.0, -9.81])
    # an object crossing the volume along -y, 0.05 m in front of home, from y = +0.5 m
    p0, v0 = wv.center + np.array([0.0, 0.5, 0.05]), np.array([0.0, -3.0, 0.0])
    times = 0.005 * np.arange(1, 120)
    rv = earliest_rendezvous(spec, JointState(spec.q_home, np.zeros(5)), lambda t: predict_position(p0, v0, t, g), times, RendezvousSettings(wv))
    assert rv.success and rv.reason == "ok"
    t_arr, _ = time_to_reach(spec, spec.q_home, None, rv.p_world)
    assert t_arr <= rv.t_s  # the arm is there first
    # and no earlier candidate inside the volume would do
    for t in times[times < rv.t_s - 1e-12]:
        p = predict_position(p0, v0, t, g)
        if wv.contains(p):
            assert time_to_reach(spec, spec.q_home, None, p)[0] > t
    np.testing.assert_allclose(rv.p_world, predict_position(p0, v0, rv.t_s, g))
    # the A255's 8.7 rad/s^2: too slow for this one; the least late point is returned, with a reason
    slow = earliest_rendezvous(
        crs_catalyst5("a255"), JointState(spec.q_home, np.zeros(5)), lambda t: predict_position(p0, v0, t, g), times[:40], RendezvousSettings(wv)
    )
    assert not slow.success and slow.reason.startswith("late by") and np.isfinite(slow.t_s)
    # an object that never enters the volume
    none = earliest_rendezvous(spec, JointState(spec.q_home, np.zeros(5)), lambda t: p0 + np.array([2.0, 0.0, 0.0]), times, RendezvousSettings(wv))
    assert not none.success and none.q_target is None and "no predicted point" in none.reason
