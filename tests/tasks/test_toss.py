"""Task kind "toss": options, cup placement, what the skill is told."""

import dataclasses
import json
import math

import numpy as np
import pytest

from vismanip.bench.scenario import load_scenario, task_kind
from vismanip.tasks.toss import options_of, sample_cup_xy, workspace_box
from vismanip.errors import ConfigError
from vismanip.robot.models import get_robot
from vismanip.robot.planar import PlanarArm

pytestmark = pytest.mark.sim  # the kind module builds MuJoCo scene hooks

SC = load_scenario("toss")
ARM = PlanarArm.from_spec(get_robot("openmanipulator-x"))


def _with_options(**kw):
    return dataclasses.replace(SC, task_options={**SC.task_options, **kw})


def test_shipped_scenario_options():
    o = options_of(SC)
    assert o.perception == "markers" and o.planner == "drag"
    assert o.beyond_reach_m == (0.1, 0.6)
    assert o.cup.rim_radius_m == pytest.approx(0.045) and o.cup.height_m == pytest.approx(0.12)
    assert len(task_kind(SC).scene_hooks(SC)) == 3


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"perception": "lidar"}, "task_options.perception"),
        ({"planner": "magic"}, "task_options.planner"),
        ({"marker_camera": "nope"}, "task_options.marker_camera: no camera 'nope'"),
        ({"beyond_reach_m": [0.6, 0.1]}, "task_options.beyond_reach_m"),
        ({"cup": {"restitution": 1.5}}, "cup.restitution"),
        ({"unknown_key": 1}, "unknown_key"),
    ],
)
def test_bad_options_are_rejected_with_the_field_named(bad, match):
    with pytest.raises(ConfigError, match=match):
        options_of(_with_options(**bad))


def test_the_arm_must_hold_a_gripper():
    sc = dataclasses.replace(SC, robot=dataclasses.replace(SC.robot, tool="cup"))
    with pytest.raises(ConfigError, match="tool = 'gripper'"):
        options_of(sc)


def test_cups_are_placed_beyond_the_reach_in_the_azimuth_range_facing_the_webcam():
    rng = np.random.default_rng(3)
    shoulder = np.asarray(ARM.p_shoulder_base)[:2]
    lo, hi = workspace_box(SC)
    beyond = []
    for _ in range(200):
        xy = sample_cup_xy(SC, rng)
        d = np.linalg.norm(xy - shoulder)
        beyond.append(d - ARM.reach)
        az = math.degrees(math.atan2(xy[1] - shoulder[1], xy[0] - shoulder[0]))
        assert -30.0 <= az <= 30.0
        assert np.all(xy > lo[:2]) and np.all(xy < hi[:2])
    assert min(beyond) >= 0.1 and max(beyond) <= 0.6
    assert min(beyond) < 0.15 and max(beyond) > 0.55  # the whole range is used
    task = task_kind(SC).sample(SC, np.random.default_rng(5))
    cam = np.array([c for c in SC.cameras if c.name == "webcam"][0].position_m)
    to_cam = cam[:2] - np.array(task.episode.cup_xy_m)
    yaw = task.episode.cup_yaw_rad
    assert np.dot([math.cos(yaw), math.sin(yaw)], to_cam / np.linalg.norm(to_cam)) == pytest.approx(1.0)
    # the same generator gives the same trial
    assert task_kind(SC).sample(SC, np.random.default_rng(5)).episode == task.episode


def test_the_skill_is_told_the_setup_but_not_where_the_cup_is():
    task = task_kind(SC).sample(SC, np.random.default_rng(7))
    extras = task_kind(SC).skill_extras(SC, task)
    t = extras["toss"]
    assert t["webcam"] == "webcam" and t["rgbd"] == "rgbd"
    assert t["cup"]["height_m"] == pytest.approx(0.12)
    assert np.asarray(t["cup"]["T_cup_marker"]).shape == (4, 4)
    text = json.dumps(extras)
    x, y = task.episode.cup_xy_m
    for v in (x, y):
        assert f"{v:.6f}"[:7] not in text  # no coordinate of this trial's cup
    assert "cup_xy" not in text and "yaw" not in text
