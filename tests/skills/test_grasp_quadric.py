"""grasp-quadric (papers/001 Sec. III-B): the pure parts (hand mask, rim grasp, options) and one
lab episode on a fixed easy placement, checked against the truth that the skill never sees
(the reference ellipsoid of the target's mesh, bench.quadric_study.mesh_reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.estimation.quadric import Ellipsoid
from vismanip.skills.grasp.quadric import (
    GraspQuadric,
    GraspQuadricConfig,
    hand_mask,
    rim_grasp,
)


def test_config_validation():
    with pytest.raises(ValueError, match="min_views <= max_views"):
        GraspQuadricConfig(min_views=5, max_views=3)
    with pytest.raises(ValueError, match="d_max_m"):
        GraspQuadricConfig(d_min_m=0.4, d_max_m=0.3)
    assert GraspQuadric(first_stage="none").config.first_stage == "none"


def test_hand_mask_covers_the_bottom_and_fingers_only():
    m = hand_mask(480, 640, margin_px=0)
    assert m[470].all() and not m[:380].any()
    assert m[400, 100] and m[400, 540] and not m[400, 320]  # the fingers, not between them


def test_rim_grasp_on_a_wide_bowl():
    bowl = Ellipsoid([0.5, 0.1, 0.78], [0.085, 0.08, 0.03], np.eye(3))
    g = rim_grasp(bowl, 0.75)
    assert g.success and g.reason == "rim"
    # closing along the narrowest horizontal axis (y), TCP 6 mm inside the outline, below the top
    assert math.isclose(math.degrees(g.yaw_rad) % 180, 90.0, abs_tol=1e-6)
    assert np.allclose(g.p_world[:2], [0.5, 0.1 - 0.074])
    assert 0.78 < g.p_world[2] < 0.81


@pytest.mark.sim
@pytest.mark.slow
def test_episode_on_an_easy_placement():
    """A soup can alone in the middle of the table (a far neighbour): the fitted quadric is
    within 10 mm and 20 % of the mesh's reference ellipsoid, and the can is lifted and held."""
    from vismanip.bench.campaign import build_world, task_kind
    from vismanip.bench.quadric_study import (
        MeshObject,
        QuadricStudyConfig,
        ellipsoid_errors,
        mesh_reference,
    )
    from vismanip.bench.scenario import load_scenario
    from vismanip.sim.runner import run_episode
    from vismanip.sim.tabletop import Placement
    from vismanip.tasks.grasp import GraspTask, object_library

    sc = load_scenario("tabletop")
    kind = task_kind(sc)
    opts = kind.options(sc)
    placement = Placement(names=("005_tomato_soup_can", "003_cracker_box"), poses=((0.55, 0.05, 0.3), (0.5, -0.3, 0.0)),
                          target="005_tomato_soup_can")
    task = GraspTask(opts, object_library(opts), placement, opts.hand_camera, opts.wide_camera)
    world = build_world(sc)
    try:
        skill = GraspQuadric(first_stage="none", max_views=4)
        ep = run_episode(world, skill, task, rng=np.random.default_rng(3), q0=np.asarray(sc.robot.q_start, float),
                         extras=kind.skill_extras(sc, task))
    finally:
        world.close()
    rep = ep.skill_report
    assert "quadric" in rep, rep.get("failure_reason")
    obj = task.target
    T = task.T_rest
    ref, _ = mesh_reference(MeshObject(obj.name, obj.vertices @ T[:3, :3].T + T[:3, 3], obj.faces), QuadricStudyConfig())
    q = rep["quadric"]
    err = ellipsoid_errors(Ellipsoid(q["centre"], q["semi_axes"], q["R"]), ref)
    assert err["centre_error_mm"] < 10.0, err
    assert err["axis_error_max"] < 0.2, err
    assert rep["first_stage_end_s"] is not None and rep["n_views"] >= 3
    assert ep.success, ep.reason


def _descend(z_beam_world, z_plan, depth=0.015, z_min=0.0, rim=True):
    """Run DescendUntilBeam on the Panda model with a barrier that fires once the TCP is below
    ``z_beam_world``; the final TCP height and the lift line's target."""
    from vismanip.robot.kinematics import fk
    from vismanip.robot.models.panda import PANDA_HOME, panda
    from vismanip.runtime import ArmState, HandState
    from vismanip.skills.grasp.motion import ArmModel, MoveLine
    from vismanip.skills.grasp.quadric import DescendUntilBeam

    spec = panda()
    T_ee_tcp = np.eye(4)
    T_ee_tcp[2, 3] = 0.1034
    arm = ArmModel(spec, np.eye(4), T_ee_tcp, 0.01)
    q = np.asarray(PANDA_HOME, float)
    z0 = float(arm.T_world_tcp(q)[2, 3])
    lift = MoveLine(np.zeros(3), name="lift")
    ph = DescendUntilBeam(0.2, z0 + z_plan, z0 + z_min, depth, lift, 0.15, stop_at_beam=rim)
    ph.start(arm, 0.0, q, ArmState(0.0, q, np.zeros(7)))
    for k in range(400):
        z = float((fk(spec, q) @ T_ee_tcp)[2, 3])
        st = ArmState(0.01 * k, q, np.zeros(7), hand=HandState(0.08, 0.0, z < z0 + z_beam_world))
        q, _, done = ph.step(arm, 0.01 * k, st)
        if done:
            break
    assert done and not ph.failure
    z_end = float(arm.T_world_tcp(q)[2, 3]) - z0
    return z_end, lift.p_to[2] - z0


def test_descent_stops_below_the_barrier_or_at_the_plan():
    # a rim: the barrier fires 4 cm down, the pads go 1.5 cm further (the plan only bounds it)
    z_end, z_lift = _descend(-0.04, z_plan=-0.2, z_min=-0.2)
    assert abs(z_end - (-0.055)) < 0.003 and abs(z_lift - (z_end + 0.15)) < 1e-4
    # an axes grasp: the lower of the plan and the barrier's height less the depth
    z_end, _ = _descend(-0.02, z_plan=-0.03, z_min=-0.2, rim=False)
    assert abs(z_end - (-0.035)) < 0.003
    z_end, _ = _descend(-0.04, z_plan=-0.07, z_min=-0.2, rim=False)
    assert abs(z_end - (-0.07)) < 0.003
    # a silent barrier: the plan, never below z_min
    z_end, _ = _descend(-1.0, z_plan=-0.08, z_min=-0.05)
    assert abs(z_end - (-0.05)) < 0.003
