"""grasp-stereo (papers/001 Sec. III-A): the helpers, the options, and one lab episode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.skills.grasp.stereo import (
    GraspStereo,
    GraspStereoConfig,
    box_from_clicks,
    box_well_placed,
    clear_yaw,
    look_at_point,
    model_yaw,
)
from vismanip.spatial import inv_T, make_T


def test_box_from_clicks_orders_corners_and_checks_shape():
    assert box_from_clicks(np.array([[10.0, 50], [5, 20]])).tolist() == [5.0, 20.0, 10.0, 50.0]
    with pytest.raises(ValueError, match=r"clicks: expected two corners \(2, 2\) px, got shape \(1, 2\)"):
        box_from_clicks(np.zeros((1, 2)))


@pytest.mark.parametrize("angle", [0.0, 0.4, -1.2, 1.5])
def test_model_yaw_closes_across_the_narrow_axis(angle):
    rng = np.random.default_rng(3)
    local = np.c_[rng.uniform(-0.08, 0.08, 400), rng.uniform(-0.03, 0.03, 400), rng.uniform(0, 0.2, 400)]
    c, s = math.cos(angle), math.sin(angle)
    p = local @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    yaw, sd = model_yaw(p)
    narrow = angle + math.pi / 2  # the local y axis, the box's narrow side
    assert abs(math.sin(yaw - narrow)) < 0.05
    assert sd[0] > 2 * sd[1]
    assert -math.pi / 2 < yaw <= math.pi / 2
    with pytest.raises(ValueError, match=r"points_world: expected \(N >= 3, 3\) points"):
        model_yaw(np.zeros((2, 3)))


def test_clear_yaw_turns_the_fingers_away_from_a_tall_neighbour():
    rng = np.random.default_rng(0)
    # a tall neighbour 5.5 cm away along +x, a low one (below the pads) along +y
    tall = np.c_[rng.uniform(0.05, 0.06, 100), rng.uniform(-0.01, 0.01, 100), rng.uniform(0.24, 0.34, 100)]
    low = np.c_[rng.uniform(-0.01, 0.01, 100), rng.uniform(0.05, 0.06, 100), rng.uniform(0.0, 0.1, 100)]
    yaw, counts = clear_yaw(np.vstack([tall, low]), np.zeros(2), 0.25, np.array([0.0, math.pi / 2]))
    assert yaw == pytest.approx(math.pi / 2)
    assert counts.tolist() == [100, 0]


def test_look_at_point_centres_the_point_at_the_distance_by_the_smallest_rotation():
    rng = np.random.default_rng(7)
    for _ in range(20):
        a = rng.normal(size=3)
        a *= rng.uniform(0.1, 1.2) / np.linalg.norm(a)
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        th = np.linalg.norm(a)
        R = np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * K @ K
        T = make_T(R, rng.normal(0, 0.3, 3))
        p = T[:3, 3] + R @ np.array([*rng.uniform(-0.2, 0.2, 2), rng.uniform(0.3, 0.8)])
        d = rng.uniform(0.2, 0.7)
        Tn = look_at_point(T, p, d)
        p_cam = inv_T(Tn) @ np.append(p, 1.0)
        np.testing.assert_allclose(p_cam[:3], [0.0, 0.0, d], atol=1e-9)
        np.testing.assert_allclose(Tn[:3, :3].T @ Tn[:3, :3], np.eye(3), atol=1e-9)
        # the smallest rotation: its axis is perpendicular to both optical axes (no roll about them)
        dR = Tn[:3, :3] @ R.T
        w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        assert abs(w @ R[:, 2]) < 1e-9 and abs(w @ Tn[:3, 2]) < 1e-9
        # the new camera centre on the line from the point to the old one
        u, v = T[:3, 3] - p, Tn[:3, 3] - p
        assert np.linalg.norm(np.cross(u, v)) < 1e-9 and u @ v > 0
    with pytest.raises(ValueError, match=r"p_world: expected a point away from the camera centre"):
        look_at_point(np.eye(4), np.zeros(3), 0.5)
    with pytest.raises(ValueError, match="distance_m"):
        look_at_point(np.eye(4), np.ones(3), 0.0)


def test_box_well_placed_reasons():
    assert box_well_placed(np.array([250.0, 180, 390, 300]), 640, 480) == (True, "ok")
    assert box_well_placed(np.array([0.0, 180, 100, 300]), 640, 480) == (False, "cut by the image border")
    assert box_well_placed(np.array([100.0, 20, 540, 400]), 640, 480) == (False, "too large in the image")
    assert box_well_placed(np.array([480.0, 200, 600, 300]), 640, 480) == (False, "off-centre")
    with pytest.raises(ValueError, match="box"):
        box_well_placed(np.zeros(3), 640, 480)


def test_options_are_checked():
    with pytest.raises(ValueError, match="GraspStereoConfig.gain"):
        GraspStereoConfig(gain=0.0)
    with pytest.raises(ValueError, match="GraspStereoConfig.extra_travel_m"):
        GraspStereoConfig(extra_travel_m=0.1)
    with pytest.raises(ValueError, match="GraspStereoConfig.max_views"):
        GraspStereoConfig(max_views=0)
    with pytest.raises(ValueError, match="GraspStereoConfig.box_fill_max"):
        GraspStereoConfig(box_fill_max=1.5)
    with pytest.raises(ValueError, match="grasp-stereo: unknown option 'gian'"):
        GraspStereo(gian=1.0)


def test_first_stage_is_validated_at_reset():
    skill = GraspStereo(first_stage="teleport")  # constructs: the stages that exist are checked at reset
    with pytest.raises(ValueError, match=r"first_stage: expected one of \[.*'none'.*\], got 'teleport'"):
        skill.reset(None)


@pytest.mark.sim
@pytest.mark.slow
def test_lab_episode_reaches_the_barrier_and_lifts():
    """A soup can alone in the middle with two low neighbours far off: the box, the model (tens
    of points), the approach's error decreasing, the barrier, the closing and the lift."""
    from vismanip.bench.campaign import build_world
    from vismanip.bench.scenario import load_scenario, task_kind
    from vismanip.sim.runner import run_episode
    from vismanip.sim.tabletop import Placement
    from vismanip.tasks.grasp import GraspTask, object_library, options_of

    sc = load_scenario("tabletop-textured")
    opts = options_of(sc)
    lib = object_library(opts)
    placement = Placement(names=("005_tomato_soup_can", "024_bowl", "004_sugar_box"),
                          poses=((0.50, 0.05, 0.3), (0.45, -0.27, 0.0), (0.64, 0.27, 1.0)), target="005_tomato_soup_can")
    task = GraspTask(opts, lib, placement, opts.hand_camera, opts.wide_camera)
    task.duration_s = 10.5  # through the start of the lift; the full protocol (hold, shake) takes 17 s
    world = build_world(sc)
    try:
        ep = run_episode(world, GraspStereo(first_stage="none"), task, rng=np.random.default_rng(5),
                         q0=np.asarray(sc.robot.q_start, float), extras=task_kind(sc).skill_extras(sc, task))
    finally:
        world.close()
    r = ep.skill_report
    assert "failure_reason" not in r, r.get("failure_reason")
    assert r["first_stage_end_s"] is not None
    assert r["model_points"] >= 20
    err = np.array([e[1] for e in r["approach_error"]])
    assert err[0] > 0.1 and err[-1] < 0.005  # from ~16 cm to the 4 mm tolerance
    assert r["t_barrier_s"] is not None
    assert ep.metrics["lift_max_m"] > 0.05


def test_stereo_pairs_run_forward_in_time():
    """A pair that arrives after a newer one (latency jitter) or the same capture again (a
    repeated frame) is not used: KLT tracks forward."""
    from vismanip.camera.pinhole import PinholeCamera
    from vismanip.runtime import Frame
    from vismanip.skills.grasp.stereo import GraspStereo

    skill = GraspStereo()
    skill.left, skill.right = "L", "R"
    skill._frames = {"L": {}, "R": {}}
    skill._t_last_pair_s, skill.pairs_late = -np.inf, 0
    cam = PinholeCamera.from_fovy(8, 8, 60.0)

    def f(name, i):
        return Frame(name, i, 0.1 * i, 0.1 * i + 0.02, None, None, cam)

    got = skill._pairs([f("L", 2), f("R", 2), f("L", 1), f("R", 1)])  # pair 1 arrived after pair 2
    assert [p[0].index for p in got] == [1, 2]  # within one batch: sorted by capture time
    assert [p[0].index for p in skill._pairs([f("L", 4), f("R", 4)])] == [4]
    assert skill._pairs([f("L", 3), f("R", 3)]) == [] and skill.pairs_late == 1  # overtaken by pair 4
    assert skill._pairs([f("L", 4), f("R", 4)]) == [] and skill.pairs_late == 2  # pair 4 again
