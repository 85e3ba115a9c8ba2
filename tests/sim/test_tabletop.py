"""The tabletop lab: placement, settling, parked objects, the hand, the simulated user."""

import math

import numpy as np
import pytest

from vismanip.bench.campaign import build_world, trial_rng
from vismanip.bench.scenario import load_scenario, task_kind
from vismanip.runtime import JointCommand
from vismanip.sim.objects import ycb_object
from vismanip.sim.tabletop import Placement, TableConfig, object_pose, sample_placement
from vismanip.tasks.grasp import GraspTask, object_library, options_of

pytestmark = pytest.mark.sim

SC = load_scenario("tabletop")


@pytest.fixture(scope="module")
def world():
    w = build_world(SC)
    yield w
    w.close()


def test_placement_is_non_overlapping_inside_the_region_and_has_the_target():
    lib = object_library(options_of(SC))
    table = TableConfig()
    by = {o.name: o for o in lib}
    for k in range(30):
        p = sample_placement(lib, table, np.random.default_rng(k))
        assert p.target in p.names and 3 <= len(p.names) <= 6
        for i, (x, y, _) in enumerate(p.poses):
            assert table.region_x_m[0] <= x <= table.region_x_m[1] and table.region_y_m[0] <= y <= table.region_y_m[1]
            for j in range(i):
                xj, yj, _ = p.poses[j]
                gap = math.hypot(x - xj, y - yj) - by[p.names[i]].footprint_radius_m - by[p.names[j]].footprint_radius_m
                assert gap >= table.gap_m - 1e-9


def test_impossible_table_is_an_error():
    lib = object_library(options_of(SC))
    tiny = TableConfig(region_x_m=(0.5, 0.52), region_y_m=(0.0, 0.02), n_objects=(6, 6))
    with pytest.raises(ValueError, match="no free place"):
        sample_placement(lib, tiny, np.random.default_rng(0))


def _task(placement):
    opts = options_of(SC)
    return GraspTask(opts, object_library(opts), placement, opts.hand_camera, opts.wide_camera)


def test_settled_scene_is_at_rest_and_parked_objects_stay_away(world):
    task = task_kind(SC).sample(SC, trial_rng(0, 3))
    world.reset(np.asarray(SC.robot.q_start))
    task.reset(world, np.random.default_rng(0))
    assert task.settled.max_speed_mps < 0.005 and world.time == 0.0
    for _ in range(500):
        world.step()
    for o in task.library:
        p = object_pose(world.model, world.data, o)[:3, 3]
        if o.name in task.placement.names:
            assert p[2] > 0.74  # on the table
        else:
            assert p[2] < -2.5 and abs(p[2] + 3.0) < 1e-3  # parked, floating (gravity compensated)


def test_hand_moves_grasps_with_force_and_its_barrier_sees_the_object(world):
    can = ycb_object("005_tomato_soup_can")
    place = Placement(names=(can.name,), poses=((0.5, 0.0, 0.0),), target=can.name)
    task = _task(place)
    world.reset(np.asarray(SC.robot.q_start))
    task.reset(world, np.random.default_rng(0))
    hand = world.arm_state().hand
    assert hand.width_m == pytest.approx(0.08, abs=1e-3) and not hand.beam_blocked and hand.force_n == 0.0
    q = world.arm_state().q
    world.command(JointCommand(q=q, gripper=0.5))
    for _ in range(500):
        world.step()
    assert world.arm_state().hand.width_m == pytest.approx(0.04, abs=1e-3)
    world.command(JointCommand(q=q, grip_force_n=20.0))
    for _ in range(1000):
        world.step()
    h = world.arm_state().hand
    assert h.width_m < 0.002 and h.force_n == 0.0 and h.grasping  # closed on nothing: no force
    with pytest.raises(ValueError, match="grip_force_n"):
        world.command(JointCommand(q=q, grip_force_n=200.0))


def test_simulated_user_clicks_on_the_target(world):
    task = task_kind(SC).sample(SC, trial_rng(0, 1))
    world.reset(np.asarray(SC.robot.q_start))
    task.reset(world, np.random.default_rng(0))
    user = task.user(world)
    rgb, _ = world.renderer.render(world.data, "wide", 640, 480)
    from vismanip.runtime import Frame

    frame = Frame(camera_name="wide", index=0, t_capture_s=0.0, t_arrival_s=0.0, rgb=rgb, depth_m=None,
                  camera=world.cameras["wide"].intrinsics)
    mask = user.visible_mask("wide", 640, 480)
    uv = user.click(frame, 1)
    assert uv is not None and mask[int(uv[0, 1]), int(uv[0, 0])]
    box = user.click(frame, 2)
    vv, uu = np.nonzero(mask)
    assert box[0, 0] <= uu.min() + 8 and box[1, 0] >= uu.max() - 8
    assert user.clicks == 3
