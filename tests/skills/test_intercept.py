"""The interception skills: their trajectory pieces, and one short episode of each in the lab."""

import math

import numpy as np
import pytest

from vismanip.robot.ik_crs import crs_ik_position
from vismanip.robot.kinematics import fk
from vismanip.robot.models.crs_catalyst5 import crs_catalyst5
from vismanip.skills.intercept import InterceptSkillConfig, PassThroughProfile, lab_blur_config, nearest_reachable


def test_pass_through_profile_is_eq44_and_arrives_at_the_deadline():
    # from rest: eq. 45, theta_ddot = 2 dtheta / t^2, at the target at t while moving
    p = PassThroughProfile.plan(0.1, 0.0, 0.4, 0.1, v_max=50.0, a_max=100.0)
    assert not p.saturated and p.t_hit == pytest.approx(0.1)
    q, qd, qdd = p.sample(0.1)
    assert q == pytest.approx(0.4) and qdd == pytest.approx(2 * 0.3 / 0.1**2)
    assert qd == pytest.approx(2 * 0.3 / 0.1)
    # then it brakes to rest at a_max
    q_end, qd_end, _ = p.sample(10.0)
    assert qd_end == 0.0 and q_end == pytest.approx(0.4 + 6.0**2 / (2 * 100.0))
    # eq. 44 with an initial velocity
    p = PassThroughProfile.plan(0.0, -1.0, 0.05, 0.06, v_max=50.0, a_max=100.0)
    assert p.sample(0.06)[0] == pytest.approx(0.05)
    # saturated: full acceleration, later than asked
    p = PassThroughProfile.plan(0.0, 0.0, 1.0, 0.1, v_max=50.0, a_max=100.0)
    assert p.saturated and p.t_hit == pytest.approx(math.sqrt(2 * 1.0 / 100.0))
    assert p.sample(p.t_hit)[0] == pytest.approx(1.0)
    # velocity limit: cruise
    p = PassThroughProfile.plan(0.0, 0.0, 1.0, 0.1, v_max=5.0, a_max=100.0)
    assert p.sample(p.t_hit)[0] == pytest.approx(1.0) and max(abs(p.sample(t)[1]) for t in np.linspace(0, 1, 500)) <= 5.0 + 1e-9


def test_nearest_reachable_stays_in_range_and_beats_clipping():
    spec = crs_catalyst5("table6")
    target = np.array([0.33, 0.0, 0.51])  # needs q2 < 0 with the wrist held: outside Table 3's range
    q = nearest_reachable(spec, target, spec.q_home)
    assert np.all(q >= spec.q_min - 1e-12) and np.all(q <= spec.q_max + 1e-12)
    d = np.linalg.norm(fk(spec, q)[:3, 3] - target)
    # the nearest tool point over a grid of the (q2, q3) ranges (q1 = 0 by symmetry)
    grid = [
        np.linalg.norm(fk(spec, np.array([0.0, a, b, 0.0, 0.0]))[:3, 3] - target)
        for a in np.linspace(spec.q_min[1], spec.q_max[1], 40)
        for b in np.linspace(spec.q_min[2], spec.q_max[2], 120)
    ]
    assert d <= min(grid) + 1e-4
    ik = crs_ik_position(target, spec=spec)
    assert not ik.success
    d_clipped = np.linalg.norm(fk(spec, spec.clip_q(ik.q))[:3, 3] - target)  # the thesis' saturation
    assert d < d_clipped - 0.03
    # a reachable target is reached exactly
    q_ok = nearest_reachable(spec, fk(spec, np.array([0.3, 0.2, -0.3, 0.0, 0.0]))[:3, 3], spec.q_home)
    assert np.linalg.norm(fk(spec, q_ok)[:3, 3] - fk(spec, np.array([0.3, 0.2, -0.3, 0.0, 0.0]))[:3, 3]) < 1e-6


def test_planning_spec_keeps_inside_the_joint_ranges():
    from vismanip.skills.intercept import planning_spec

    spec = crs_catalyst5()
    plan = planning_spec(spec, 0.9, 0.02)
    np.testing.assert_allclose(plan.q_min, spec.q_min + 0.02)
    np.testing.assert_allclose(plan.q_max, spec.q_max - 0.02)
    np.testing.assert_allclose(plan.qd_max, 0.9 * spec.qd_max)
    np.testing.assert_allclose(plan.qdd_max, 0.9 * spec.qdd_max)
    assert spec.q_home[1] == spec.q_min[1]  # the CRS shoulder rests at its lower limit ...
    assert np.all(plan.q_home >= plan.q_min) and np.all(plan.q_home <= plan.q_max)  # ... the plan's home is inside
    with pytest.raises(ValueError, match="range_margin_rad: expected a value in"):
        InterceptSkillConfig(range_margin_rad=-0.01)


@pytest.mark.sim
def test_blur_episode_is_not_held_at_a_joint_limit():
    """Throw 1 of kinect-intercept: the first plan lowers the shoulder, which rests at its lower
    limit. Planned to the range's end, the lab's limit filter held the joint there while the plan
    went on (22 position, then 36 velocity clips); planned inside the range, neither."""
    from vismanip.bench.campaign import run_trial
    from vismanip.bench.scenario import load_scenario

    sc = load_scenario("kinect-intercept")
    _, ep = run_trial(sc, "intercept-blur", 1, 0)
    assert ep.clip_counts["position"] == 0 and ep.clip_counts["velocity"] == 0, ep.clip_counts
    _, ep0 = run_trial(sc, "intercept-blur", 1, 0, skill_options={"range_margin_rad": 0.0})
    assert ep0.clip_counts["position"] > 0  # what the margin prevents


def test_lab_blur_config_and_validation():
    cfg = lab_blur_config()
    assert cfg.depth_exposure_fraction == 0.5  # the lab's depth: the sub-frame nearest mid-exposure
    with pytest.raises(ValueError, match="InterceptSkillConfig.trajectory: expected 'sigmoid' or 'pass-through'"):
        InterceptSkillConfig(trajectory="bang")
    with pytest.raises(ValueError, match="limit_fraction: expected a value in"):
        InterceptSkillConfig(limit_fraction=2.0)
    with pytest.raises(ValueError, match="InterceptSkillConfig.first_frame_axes: expected 'all' or 'measured', got 'xy'"):
        InterceptSkillConfig(first_frame_axes="xy")
    with pytest.raises(ValueError, match="InterceptSkillConfig.first_vz: expected 'zero' or 'volume'"):
        InterceptSkillConfig(first_vz="guess")
    with pytest.raises(ValueError, match="InterceptSkillConfig.rendezvous: expected 'reaction' or 'earliest'"):
        InterceptSkillConfig(rendezvous="later")
    with pytest.raises(ValueError, match="InterceptSkillConfig.second_frame_velocity: expected 'frames' or 'blur', got 'mean'"):
        InterceptSkillConfig(second_frame_velocity="mean")


@pytest.mark.parametrize("skill_cls", ["BlurInterceptor", "TwoFrameInterceptor"])
def test_two_frame_velocity_is_the_velocity_at_the_second_frame(skill_cls):
    """Two positions of a ballistic path give its mean velocity over the interval; the skills
    return the velocity at the second instant (mean + g T / 2), exact under gravity alone."""
    from types import SimpleNamespace

    import vismanip.skills.intercept as mod

    sk = getattr(mod, skill_cls)()
    sk.gravity = np.array([0.0, 0.0, -9.81])
    p0, v0 = np.array([0.2, -0.4, 0.3]), np.array([1.5, 3.0, 2.0])
    t1, t2 = 0.1, 0.1 + 1 / 30

    def at(t):
        return SimpleNamespace(t_s=t, p_world=p0 + v0 * t + 0.5 * sk.gravity * t**2)

    v = sk._two_frame_velocity(at(t1), at(t2))
    np.testing.assert_allclose(v, v0 + sk.gravity * t2, atol=1e-12)
    mean = (at(t2).p_world - at(t1).p_world) / (t2 - t1)
    assert abs(mean[2] - (v0 + sk.gravity * t2)[2]) == pytest.approx(9.81 / 60, rel=1e-9)  # what the plain mean misses


@pytest.mark.sim
@pytest.mark.parametrize("skill", ["intercept-blur", "intercept-two-frame"])
def test_one_episode_of_each_skill(skill):
    from vismanip.bench.campaign import run_trial
    from vismanip.bench.scenario import load_scenario

    sc = load_scenario("kinect-intercept")
    tr, ep = run_trial(sc, skill, 0, 0)
    rep = tr.skill_report
    assert isinstance(tr.success, bool) and tr.reason
    assert rep["detections"] >= 1 and rep["plans"], rep
    assert "first_estimate" in rep and tr.metrics["v_error_mps"] is not None
    frame = 1.0 / sc.cameras[0].rate_hz
    lag = rep["t_motion_start_s"] - rep["t_first_detection_s"]
    latency = sc.cameras[0].latency_s
    if skill == "intercept-blur" and not rep.get("blur", {}).get("first_frame_skipped"):
        # moves as soon as the first frame has arrived (within a control period)
        assert lag == pytest.approx(latency, abs=2.5e-3)
        assert rep["first_estimate"]["axes_known"] == [True, False, True]  # world y = the depth axis
        assert rep["blur"]["K_px"] > 0
    else:  # two frames, or a first detection too near to move on (first_frame_min_depth_m)
        assert lag == pytest.approx(latency + frame, abs=2.5e-3)
    assert tr.metrics["miss_distance_m"] is not None
    assert ep.clipped_commands >= 0


def test_volume_prior_for_the_unmeasured_depth_velocity():
    """``first_vz = "volume"``: of the depth velocities the first frame cannot tell apart, the one
    whose prediction at the deadline is inside the working volume (the smallest such |v_z|),
    with the in-plane velocity that the measured image motion then implies."""
    from vismanip.camera.kinect import thesis_T_world_cam
    from vismanip.planning.interception import predict_position
    from vismanip.robot.models.crs_catalyst5 import crs_working_volume
    from vismanip.skills.intercept.velocity import VolumePrior

    sk = VolumePrior(crs_working_volume(crs_catalyst5()), np.array([0.0, 0.0, -9.81]), 0.11)
    T_world_cam = thesis_T_world_cam()
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    # a cup 0.45 m off the optical axis, flying into the volume with 3 m/s along the camera's z
    p_w = sk.volume.center + np.array([-0.45, -0.25, 0.05])
    p_cam = R.T @ (p_w - t)
    v_true_w = (sk.volume.center - p_w - 0.5 * sk.gravity * 0.11**2) / 0.11
    v_true_c = R.T @ v_true_w
    # what the blur measures: the image motion, z u_dot / f = X_dot - (X / Z) Z_dot
    v_img = v_true_c[:2] - p_cam[:2] / p_cam[2] * v_true_c[2]
    for sign in (1.0, -1.0):  # the blur's sign may be unknown: either is accepted
        v_c, flipped = sk.vz(p_cam, sign * np.append(v_img, 0.0), 0.0, True, T_world_cam, 6.0)
        assert flipped == (sign < 0)
        np.testing.assert_allclose(v_c[:2] - p_cam[:2] / p_cam[2] * v_c[2], v_img, atol=1e-12)
        p_pred = predict_position(p_w, R @ v_c, 0.11, sk.gravity)
        assert sk.volume.contains(p_pred)
        assert abs(v_c[2]) <= abs(v_true_c[2]) + 1e-9  # the least depth motion that gets it there
    # v_z = 0 (the thesis) leaves the prediction outside the volume for this throw
    assert not sk.volume.contains(predict_position(p_w, R @ np.append(v_img, 0.0), 0.11, sk.gravity))


@pytest.mark.parametrize("skill", ["intercept-blur", "intercept-two-frame"])
def test_an_unknown_option_is_named_with_the_valid_ones(skill):
    """``--set foo=1``: the same ValueError as every skill's (skills.options.apply_options)."""
    from vismanip.skills import make_skill

    with pytest.raises(ValueError, match=rf"^{skill}: unknown option 'foo'; options: accel, area_range_mm2, .*, trajectory$"):
        make_skill(skill, foo=1)
    assert make_skill(skill, gate_m=0.2).config.gate_m == 0.2
    with pytest.raises(ValueError, match="InterceptSkillConfig.rendezvous: expected 'reaction' or 'earliest', got 'x'"):
        make_skill(skill, rendezvous="x")


@pytest.mark.parametrize("module", ["config", "perception", "velocity", "planning"])
def test_the_docstring_examples(module):
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(f"vismanip.skills.intercept.{module}"))
    assert res.attempted > 0 and res.failed == 0, res
