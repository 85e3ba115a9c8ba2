"""The stereo-catch task kind and the stereo-standard scenario (issue 6, papers/002)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vismanip.tasks import stereo_catch as stereo
from vismanip.bench.campaign import build_world, trial_rng
from vismanip.bench.scenario import load_scenario, task_kind
from vismanip.errors import ConfigError
from vismanip.features.stereo_points import link_point_jacobian
from vismanip.robot.models import get_robot
from vismanip.sim.runner import make_context, run_episode
from vismanip.skills import make_skill
from vismanip.vision.color_markers import BlobConfig, HSVRange, detect_color_blobs

SC = load_scenario("stereo-standard")
Q0 = np.asarray(SC.robot.q_start, dtype=float)


def _colors():
    ex = task_kind(SC).skill_extras(SC, task_kind(SC).sample(SC, np.random.default_rng(0)))
    rgb = lambda c: tuple(int(round(255 * x)) for x in c[:3])  # noqa: E731
    return {k: HSVRange.around_rgb(rgb(v), hue_tol=10, s_min=90, v_min=50) for k, v in ex["colors_rgba"].items()}


# ------------------------------------------------------------------ geometry (no MuJoCo)


def test_scenario_and_options():
    assert SC.task == "stereo-catch" and SC.default_skill == "catch-stereo"
    opts = stereo.options_of(SC)
    assert opts.launch_delay_s == 1.0
    cams = {c.name: c for c in SC.cameras}
    for name in (opts.left_camera, opts.right_camera):
        c = cams[name]
        assert (c.width, c.height, c.rate_hz, c.mount, c.calibrated) == (320, 240, 30.0, "world", False)
        assert c.position_m[0] < 0.0  # behind the arm (the arm faces +x)
    assert cams["left"].position_m[1] > 0 > cams["right"].position_m[1]


def test_bad_task_options_are_named():
    bad = dataclasses.replace(SC, task_options={**SC.task_options, "wrist_fraction": 1.5})
    with pytest.raises(ConfigError, match=r"task_options.wrist_fraction"):
        stereo.options_of(bad)
    bad = dataclasses.replace(SC, task_options={**SC.task_options, "left_camera": "nope"})
    with pytest.raises(ConfigError, match=r"camera 'nope' is not in \[\[cameras\]\]"):
        stereo.options_of(bad)
    bad = dataclasses.replace(SC, task_options={**SC.task_options, "wrist_link": 9})
    with pytest.raises(ConfigError, match=r"wrist_link: panda has links 1-7, got 9"):
        stereo.options_of(bad)


def test_true_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    q = Q0 + rng.normal(0.0, 0.1, 7)
    J = stereo.true_feature_jacobian(SC, q)
    h = 1e-6
    Jn = np.column_stack([(stereo.true_features(SC, q + h * e)[0] - stereo.true_features(SC, q - h * e)[0]) / (2 * h) for e in np.eye(7)])
    np.testing.assert_allclose(J, Jn, rtol=1e-5, atol=1e-4)


def test_wrist_on_the_forearm_gives_rank_6_and_on_the_cup_link_rank_5():
    s = np.linalg.svd(stereo.true_feature_jacobian(SC, Q0), compute_uv=False)
    assert s[5] > 1.0 and s[5] / s[0] > 0.01  # rank 6, small sixth singular value (px/rad)
    same_body = dataclasses.replace(SC, task_options={**SC.task_options, "wrist_link": 7, "wrist_offset_m": [0.0, 0.0, -0.1]})
    s7 = np.linalg.svd(stereo.true_feature_jacobian(same_body, Q0), compute_uv=False)
    assert s7[5] / s7[0] < 1e-9  # head and wrist on one rigid body: the distance is fixed


def test_markers_are_where_the_geometry_says():
    geo = stereo.marker_geometry(SC)
    spec = get_robot("panda")
    from vismanip.robot.kinematics import fk
    from vismanip.sim.scene import cup_tool_info

    p_head, _ = link_point_jacobian(spec, Q0, geo.head_link, geo.head_p_link)
    T_tool = fk(spec, Q0, cup_tool_info(SC.cup)[0])
    np.testing.assert_allclose(p_head, T_tool[:3, 3] + stereo.options_of(SC).head_offset_m * T_tool[:3, 2], atol=1e-12)
    assert geo.wrist_link == 3  # body link4, the forearm


def test_skill_extras_label_the_truth_and_give_rough_intrinsics():
    task = task_kind(SC).sample(SC, np.random.default_rng(0))
    ex = task_kind(SC).skill_extras(SC, task)
    truth_keys = [k for k in ex if "true" in k]
    assert sorted(truth_keys) == ["true_cameras_for_case1_reference", "true_markers_for_case1_reference"]
    true_K = ex["true_cameras_for_case1_reference"]["left"]["intrinsics"]
    rough = ex["rough_intrinsics"]["left"]
    assert rough.fx == pytest.approx(1.04 * true_K.fx) and rough.fx != true_K.fx
    assert ex["stereo_cameras"] == {"left": "left", "right": "right"}


def test_task_delays_the_launch():
    task = task_kind(SC).sample(SC, np.random.default_rng(1))
    assert isinstance(task, stereo.StereoCatchTask)
    assert task.duration_s == pytest.approx(1.0 + task.throw.flight_time_s + SC.episode.tail_s)
    assert task.as_dict()["kind"] == "stereo-catch" and task.as_dict()["launch_delay_s"] == 1.0


def test_jacobian_error_helper():
    J = np.arange(42.0).reshape(6, 7) + 1.0
    assert stereo.jacobian_relative_error(J, J) == 0.0
    assert stereo.jacobian_relative_error(1.1 * J, J) == pytest.approx(0.1)
    with pytest.raises(ValueError, match="shapes differ"):
        stereo.jacobian_relative_error(J[:5], J)


# ------------------------------------------------------------------ in the lab


@pytest.fixture(scope="module")
def world():
    w = build_world(SC)
    yield w
    w.close()


@pytest.mark.sim
def test_markers_and_ball_are_visible_and_detected_in_both_cameras(world):
    world.reset(Q0)
    _, full = stereo.true_features(SC, Q0)
    cams = stereo.camera_truth(SC)
    colors = _colors()
    p_ball = np.array([2.0, 0.1, 1.6])  # mid-flight
    world.set_ball_state(p_ball, np.zeros(3))
    for name, side in (("left", "L"), ("right", "R")):
        rgb, _ = world.renderer.render(world.data, name, 320, 240)
        det = detect_color_blobs(rgb, colors, BlobConfig(min_area_px=2.0))
        for k in ("head", "wrist", "ball"):
            assert det[k].found, (name, k, det[k].reason)
        # the centroids are the projections of the marker centres within 1-2.5 px (the cup's
        # body hides the lower rim of the head sphere: 1.8 px up at the ready pose)
        assert np.linalg.norm(det["head"].uv - full[f"head_{side}"]) < 2.5
        assert np.linalg.norm(det["wrist"].uv - full[f"wrist_{side}"]) < 1.5
        T, K = cams[name]
        assert np.linalg.norm(det["ball"].uv - K.project(T[:3, :3].T @ (p_ball - T[:3, 3]))) < 1.0


@pytest.mark.sim
def test_held_ball_is_out_of_view_then_launched(world):
    task = task_kind(SC).sample(SC, trial_rng(0, 0))
    world.reset(Q0)
    task.reset(world, np.random.default_rng(0))
    colors = _colors()
    n = int(round(task.launch_delay_s / world.dt))
    for _ in range(n - 1):
        world.step()
        assert not task.after_step(world)
    p, v = world.ball_state()
    np.testing.assert_allclose(p, task.hold_position_m, atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    for name in ("left", "right"):
        rgb, _ = world.renderer.render(world.data, name, 320, 240)
        assert not detect_color_blobs(rgb, colors)["ball"].found
    world.step()
    task.after_step(world)
    p, v = world.ball_state()
    np.testing.assert_allclose(p, task.throw.launch_position_m)
    np.testing.assert_allclose(v, task.throw.launch_velocity_mps)


@pytest.mark.sim
def test_cameras_are_uncalibrated_for_the_skill(world):
    ctx = make_context(world, make_skill("catch-stereo"), np.random.default_rng(0))
    assert all(info.T_world_cam is None for info in ctx.cameras.values())
    assert len(task_kind(SC).scene_hooks(SC)) == 2


class _Truncated:
    """The first ``duration_s`` of a stereo-catch episode (e.g. the excitation and the launch)."""

    def __init__(self, task, duration_s=1.1):
        self.task, self.duration_s, self.ended_by = task, duration_s, "time"

    def reset(self, world, rng):
        self.task.reset(world, rng)

    def after_step(self, world):
        return self.task.after_step(world)

    def outcome(self, world, report):
        return self.task.outcome(world, report)

    def as_dict(self):
        return self.task.as_dict()


@pytest.mark.sim
def test_jacobian_estimated_after_the_excitation_is_close_to_the_true_one(world):
    errs = []
    for i in (0, 1):
        rng = trial_rng(0, i)
        task = task_kind(SC).sample(SC, rng)
        ep = run_episode(world, make_skill("catch-stereo"), _Truncated(task, 1.1), rng=rng, q0=Q0, extras=task_kind(SC).skill_extras(SC, task))
        ae = ep.skill_report["jacobian"]["after_excitation"]
        assert ae["t_s"] == pytest.approx(1.0, abs=0.04)
        np.testing.assert_allclose(ae["q"], Q0, atol=1e-2)  # the excitation ends at rest where it began
        errs.append(ep.metrics["jacobian_error_after_excitation"])
        # the number the task reports is the relative Frobenius error against the truth
        J_true = stereo.true_feature_jacobian(SC, np.asarray(ae["q"]))
        assert errs[-1] == pytest.approx(stereo.jacobian_relative_error(np.asarray(ae["J"]), J_true))
    # campaign median is about 0.1 (README numbers); a broken estimator gives ~1
    assert max(errs) < 0.2


@pytest.mark.sim
@pytest.mark.parametrize("skill", ["catch-stereo-true-jacobian", "catch-stereo"])
def test_a_short_episode_of_each_stereo_skill(world, skill):
    """The first 1.45 s: excitation (Case 2), launch, the ball seen, servoing started."""
    rng = trial_rng(0, 0)
    task = task_kind(SC).sample(SC, rng)
    ep = run_episode(world, make_skill(skill), _Truncated(task, 1.45), rng=rng, q0=Q0, extras=task_kind(SC).skill_extras(SC, task))
    rep = ep.skill_report
    assert rep["case"] == (1 if skill.endswith("true-jacobian") else 2)
    assert rep["t_first_ball_s"] is not None and rep["t_first_ball_s"] >= 1.0  # nothing seen before the launch
    assert rep["ball_frames"]["L"] >= 10 and rep["ball_frames"]["R"] >= 10
    assert rep["t_servo_s"] is not None and rep["t_servo_s"] > rep["t_first_ball_s"]
    assert all(rep["detections"][f"{k}_{s}"] >= rep["pairs"] - 1 for k in ("head", "wrist") for s in "LR")


@pytest.mark.sim
@pytest.mark.slow
@pytest.mark.parametrize("skill", ["catch-stereo-true-jacobian", "catch-stereo"])
def test_throw_0_is_caught_by_both_cases(world, skill):
    rng = trial_rng(0, 0)
    task = task_kind(SC).sample(SC, rng)
    ep = run_episode(world, make_skill(skill), task, rng=rng, q0=Q0, extras=task_kind(SC).skill_extras(SC, task))
    assert ep.success, ep.reason
    assert ep.skill_report["t_freeze_s"] is not None and ep.skill_report["t_settle_s"] is not None


@pytest.mark.sim
def test_oracle_is_not_confused_by_the_held_ball(world):
    rng = trial_rng(0, 1)
    task = task_kind(SC).sample(SC, rng)
    ep = run_episode(world, make_skill("oracle"), _Truncated(task, 1.3), rng=rng, q0=Q0, record=True, extras=task_kind(SC).skill_extras(SC, task))
    rec = ep.recording
    t = np.asarray(rec.t_s)
    q = np.asarray(rec.q)
    before = t < task.launch_delay_s
    assert np.max(np.abs(q[before] - Q0)) < 1e-3  # no motion toward the held ball
    assert ep.skill_report["t_catch_s"] > task.launch_delay_s + 0.5  # it planned on the flying ball
    assert np.max(np.abs(q[~before] - Q0)) > 0.02  # and moves toward it
