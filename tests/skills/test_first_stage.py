"""The first stages of papers/001 Sec. II on the tabletop lab (skills/grasp/first_stage.py):
one short episode each on an easy fixed placement ends with success and the target inside the
eye-in-hand view; and the pieces they share."""

import numpy as np
import pytest

from vismanip.bench.campaign import build_world
from vismanip.bench.scenario import load_scenario
from vismanip.robot.kinematics import fk, jacobian
from vismanip.robot.models import get_robot
from vismanip.runtime import ReportKey
from vismanip.sim.runner import run_episode
from vismanip.sim.tabletop import Placement
from vismanip.skills import make_skill
from vismanip.skills.grasp.first_stage import (
    FIRST_STAGES,
    camera_twist_to_qd,
    make_first_stage,
)
from vismanip.tasks import get_task_kind
from vismanip.tasks.grasp import GraspTask, object_library, options_of


def test_registry_and_bad_name():
    assert {"none", "panoramic", "epipolar"} <= set(FIRST_STAGES)
    with pytest.raises(ValueError, match="first_stage: expected one of"):
        make_first_stage("teleport")


def test_camera_twist_to_qd_gives_the_twist():
    spec = get_robot("panda")
    q = np.array([0.1, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
    T_ee_cam = np.eye(4)
    T_ee_cam[:3, 3] = [0.035, -0.035, 0.0]
    v_cam = np.array([0.01, -0.02, 0.03, 0.05, -0.04, 0.02])
    qd = camera_twist_to_qd(spec, q, T_ee_cam, v_cam, q, damping=1e-4, k_posture=0.0, qd_frac=10.0)
    J = jacobian(spec, q, p_ee=T_ee_cam[:3, 3])
    R = (fk(spec, q) @ T_ee_cam)[:3, :3]
    tw = J @ qd
    assert np.allclose(R.T @ tw[:3], v_cam[:3], atol=1e-5) and np.allclose(R.T @ tw[3:], v_cam[3:], atol=1e-5)


def _episode(stage: str, duration_s: float):
    sc = load_scenario("tabletop-first-stage")
    kind = get_task_kind(sc.task)
    opts = options_of(sc)
    lib = object_library(opts)
    placement = Placement(names=("006_mustard_bottle", "011_banana", "024_bowl"),
                          poses=((0.50, 0.08, 0.3), (0.60, -0.22, 1.0), (0.45, 0.28, 0.0)), target="011_banana")
    # (the banana: with the wide camera across the table, the mustard bottle of this placement is
    # one of the epipolar stage's misses; the campaign's rate is in docs/results)
    task = GraspTask(opts, lib, placement, opts.hand_camera, opts.wide_camera)
    task.duration_s = duration_s
    world = build_world(sc)
    skill = make_skill("grasp-first-stage", first_stage=stage)
    try:
        return run_episode(world, skill, task, rng=np.random.default_rng(3), q0=np.array(sc.robot.q_start),
                           extras=kind.skill_extras(sc, task))
    finally:
        world.close()


@pytest.mark.sim
@pytest.mark.slow
@pytest.mark.parametrize("stage, duration_s", [("panoramic", 4.0), ("epipolar", 11.0)])
def test_stage_brings_the_target_into_view(stage, duration_s):
    ep = _episode(stage, duration_s)
    r = ep.skill_report["first_stage_result"]
    assert r["success"], r["reason"]
    assert ReportKey.FIRST_STAGE_END_S in ep.skill_report and ep.skill_report[ReportKey.FIRST_STAGE_END_S] < duration_s
    assert r["clicks"] == 1 and ep.metrics["clicks"] == 1
    assert ep.metrics["first_stage_in_view"] is True
