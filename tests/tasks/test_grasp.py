"""Task kind "grasp": options, the physical scoring, the oracle's upper bound, user objects."""

import dataclasses

import numpy as np
import pytest

from vismanip.bench.campaign import build_world, run_trial
from vismanip.bench.scenario import load_scenario, task_kind
from vismanip.errors import ConfigError
from vismanip.sim.tabletop import Placement
from vismanip.tasks.grasp import GraspOutcome, GraspTask, object_library, options_of, with_objects

pytestmark = pytest.mark.sim

SC = load_scenario("tabletop")
MESHES = __import__("pathlib").Path(__file__).parents[1] / "data" / "user_meshes"


def _with(**kw):
    return dataclasses.replace(SC, task_options={**SC.task_options, **kw})


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"wide_camera": "nope"}, "task_options.wide_camera: no camera 'nope'"),
        ({"hand_camera": "wide"}, "must be mounted on the hand"),
        ({"ycb": ["999_anvil"]}, "unknown YCB object"),
        ({"targets": ["999_anvil"]}, "is not in the library"),
    ],
)
def test_bad_options_are_named(bad, match):
    with pytest.raises(ConfigError, match=match):
        kind = task_kind(_with(**bad))
        kind.sample(_with(**bad), np.random.default_rng(0))


def test_extras_tell_cameras_hand_and_protocol_not_objects():
    kind = task_kind(SC)
    task = kind.sample(SC, np.random.default_rng(0))
    g = kind.skill_extras(SC, task)["grasp"]
    assert g["wide_camera"] == "wide" and g["hand_camera"] == "hand" and g["stereo_cameras"] == ["stereo_left", "stereo_right"]
    assert g["protocol"]["lift_m"] == pytest.approx(0.10) and g["protocol"]["hold_s"] == pytest.approx(2.0)
    assert "target" not in str(g) and "objects" not in g


def test_a_skill_that_does_nothing_never_lifts():
    tr, _ = run_trial(_with(duration_s=1.0), "hold", 0, 0)
    assert not tr.success and tr.outcome == GraspOutcome.SKILL_GAVE_UP.name  # hold says why it gave up
    assert tr.metrics["lift_max_m"] < 0.01 and tr.metrics["held_s"] == 0.0


@pytest.mark.slow
def test_oracle_lifts_holds_and_shakes_a_can():
    opts = options_of(SC)
    lib = object_library(opts)
    place = Placement(names=("005_tomato_soup_can", "004_sugar_box"), poses=((0.5, 0.0, 0.3), (0.55, 0.2, 1.0)),
                      target="005_tomato_soup_can")
    task = GraspTask(opts, lib, place, opts.hand_camera, opts.wide_camera)
    world = build_world(SC)
    from vismanip.sim.runner import run_episode
    from vismanip.skills import make_skill

    kind = task_kind(SC)
    ep = run_episode(world, make_skill("grasp-oracle"), task, rng=np.random.default_rng(0),
                     q0=np.asarray(SC.robot.q_start), extras=kind.skill_extras(SC, task))
    assert ep.success, ep.reason
    assert ep.metrics["lift_max_m"] >= 0.10 and ep.metrics["held_s"] >= 2.0 and ep.metrics["swing_rad"] >= 0.8
    assert ep.metrics["grasp_offset_m"] < 0.05
    assert ep.ended_by == "held and shaken"
    world.close()


def test_user_objects_become_the_targets(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    sc = with_objects(SC, [{"path": str(MESHES / "pill_bottle.stl")}, {"path": str(MESHES / "doorstop.stl"), "mass_kg": 0.1}])
    kind = task_kind(sc)
    targets = {kind.sample(sc, np.random.default_rng(k)).target.name for k in range(12)}
    assert targets == {"pill_bottle", "doorstop"}
    with pytest.raises(ValueError, match="no mesh file"):
        with_objects(SC, [{"path": str(tmp_path / "missing.obj")}])
