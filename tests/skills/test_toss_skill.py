"""The toss skill: its three perception paths on rendered lab frames, and whole episodes."""

import math

import numpy as np
import pytest

from vismanip.bench.campaign import build_world, run_trial
from vismanip.bench.scenario import load_scenario
from vismanip.tasks.toss import TossKind, make_toss_task
from vismanip.runtime import Frame, SkillContext
from vismanip.skills import make_skill
from vismanip.skills.toss import TossSkill, cup_from_detector, cup_from_markers, cup_from_pointcloud

pytestmark = pytest.mark.sim

CUP_XY = np.array([0.78, 0.12])


@pytest.fixture(scope="module")
def lab():
    sc = load_scenario("toss")
    world = build_world(sc)
    task = make_toss_task(sc, CUP_XY)
    world.reset()
    task.reset(world, np.random.default_rng(0))
    frames = {}
    for name, cam in world.cameras.items():
        cfg = cam.cfg
        rgb, depth = world.renderer.render(world.data, name, cfg.width, cfg.height, depth=cfg.depth)
        if depth is not None:
            depth = depth.astype(np.float32)
        frames[name] = Frame(name, 0, 0.0, 0.0, rgb, depth, cam.intrinsics, cam.info().T_world_cam)
    extras = TossKind().skill_extras(sc, task)["toss"]
    infos = {name: cam.info() for name, cam in world.cameras.items()}
    return sc, world, task, frames, extras, infos


def test_markers_locate_the_cup_from_the_two_tags(lab):
    sc, world, task, frames, x, infos = lab
    est = cup_from_markers([frames["webcam"]], infos["webcam"], x["cup"], x["base_marker"], world.scene.T_world_base)
    assert est.success, est.reason
    assert np.linalg.norm(est.rim_world - task.rim_center) < 5e-3
    # eq. 8-9: the distance and angle from the base tag to the cup's centre
    d = est.details
    p_bm = world.scene.T_world_base[:3, 3] + np.asarray(x["base_marker"]["T_base_marker"])[:3, 3]
    c_marker_h = task.rim_center - [0, 0, 0.12 - np.asarray(x["cup"]["T_cup_marker"])[2, 3]]
    assert d["eq8_distance_m"] == pytest.approx(np.linalg.norm(c_marker_h - p_bm), abs=5e-3)
    v = c_marker_h - p_bm
    assert d["eq9_angle_rad"] == pytest.approx(math.acos(v[0] / np.linalg.norm(v)), abs=0.01)


def test_markers_report_what_is_missing(lab):
    sc, world, task, frames, x, infos = lab
    blank = Frame("webcam", 0, 0.0, 0.0, np.full_like(frames["webcam"].rgb, 128), None, frames["webcam"].camera)
    est = cup_from_markers([blank], infos["webcam"], x["cup"], x["base_marker"], world.scene.T_world_base)
    assert not est.success and "tags not found" in est.reason


def test_detector_path_finds_the_cup_from_its_box(lab):
    sc, world, task, frames, x, infos = lab
    est = cup_from_detector([frames["webcam"]], infos["webcam"], x["cup"])
    assert est.success, est.reason
    assert np.linalg.norm(est.rim_world[:2] - task.rim_center[:2]) < 0.02
    # the report's eq. 12 point (the box centre's ray at the width's depth) is further off
    assert np.linalg.norm(np.asarray(est.details["eq12_world"]) - task.rim_center) > np.linalg.norm(est.rim_world - task.rim_center)


def test_pointcloud_path_gives_the_cup_pose(lab):
    sc, world, task, frames, x, infos = lab
    est = cup_from_pointcloud([frames["rgbd"]], infos["rgbd"], x["cup"], x["workspace_lo_world"], x["workspace_hi_world"])
    assert est.success, est.reason
    T = est.T_world_cup
    assert np.linalg.norm(T[:3, 3] - task.T_cup[:3, 3]) < 5e-3  # the report: within 5 mm at 1 m
    assert math.degrees(math.acos(np.clip(T[:3, 2] @ [0, 0, 1], -1, 1))) < 3.0  # and 5 degrees
    assert est.details["fitness"] > 0.8


def test_the_skill_needs_its_scenario_extras(lab):
    sc, world, task, frames, x, infos = lab
    ctx = SkillContext(robot=world.robot, T_world_base=world.scene.T_world_base, control_period_s=0.001)
    with pytest.raises(ValueError, match="no 'toss' entry"):
        TossSkill().reset(ctx)
    with pytest.raises(ValueError, match=r"TossSkillConfig.perception: expected one of \('markers', 'detector', 'pointcloud'\) or None, got 'sonar'"):
        TossSkill(perception="sonar")
    assert TossSkill.uses_truth is False
    assert make_skill("toss-pointcloud").default_perception == "pointcloud"
    assert make_skill("toss-dragfree").default_planner == "drag-free"


def test_options_are_checked_as_every_skill_checks_them():
    """``--set KEY=VALUE`` (skills.options.apply_options): an unknown option is named with the
    valid ones; ``control_mode``, ``perception``, ``planner`` and the config's fields are options."""
    with pytest.raises(ValueError, match=r"^toss: unknown option 'foo'; options: approach_min_s, approach_speed_fraction, "
                       r"attempts, control_mode, frames, perception, planner, q_err_rad, qd_err_rad_s, settle_s, toss$"):
        make_skill("toss", foo=1)
    with pytest.raises(ValueError, match="^toss-markers: unknown option 'foo'"):
        make_skill("toss-markers", foo=1)
    assert make_skill("toss", control_mode="report").config.control_mode == "report"
    assert make_skill("toss", perception="detector", planner="drag-free").config.perception == "detector"
    assert make_skill("toss-markers", perception="pointcloud")._perception_arg == "pointcloud"
    assert make_skill("toss-dragfree")._planner_arg == "drag-free"
    assert make_skill("toss", frames=2).config.frames == 2
    with pytest.raises(ValueError, match="TossSkillConfig.planner: expected one of"):
        make_skill("toss", planner="lob")


def test_a_whole_toss_with_marker_perception_lands_in_the_cup():
    sc = load_scenario("toss")
    tr, ep = run_trial(sc, "toss-markers", 0, 0)
    assert tr.success, (tr.reason, tr.skill_report.get("detail"))
    m, r = tr.metrics, tr.skill_report
    assert m["landing_error_m"] < 0.015
    assert m["cup_position_error_mm"] < 5.0
    assert r["plan"]["success"] and r["plan"]["flight_model"] == "drag"
    # torque control tracked the throw: joint error below 5 mrad, hand speed within 1 % at release
    assert r["tracking"]["max_joint_error_rad"] < 5e-3
    assert abs(r["tracking"]["at_release"]["speed_error_ratio"]) < 0.01
    assert ep.clipped_commands == 0


@pytest.mark.slow
def test_a_whole_toss_with_the_point_cloud():
    sc = load_scenario("toss")
    tr, _ = run_trial(sc, "toss-pointcloud", 1, 0)
    assert tr.success, (tr.reason, tr.skill_report.get("detail"))
    assert tr.metrics["pose_position_error_mm"] < 5.0
