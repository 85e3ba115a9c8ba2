"""Task kind "intercept": options, throws that follow the thesis' set-up, the lab blur study."""

import numpy as np
import pytest

from vismanip.bench.campaign import trial_rng
from vismanip.tasks.intercept import (
    TABLE7_SUCCESS,
    TABLE7_VELOCITIES_MPS,
    InterceptOptions,
    _step_backward,
    _step_forward,
    detection_camera,
    options_of,
    sample_cup_throw,
    InterceptKind,
    working_volume_of,
)
from vismanip.bench.intercept_study import throw_statistics
from vismanip.bench.scenario import load_scenario
from vismanip.config import from_dict
from vismanip.errors import ConfigError

SCEN = load_scenario("kinect-intercept")


def test_table7_is_the_thesis_84_percent():
    assert TABLE7_VELOCITIES_MPS.shape == (25, 3)
    assert TABLE7_SUCCESS.sum() == 21 and TABLE7_SUCCESS.mean() == pytest.approx(0.84)
    opt = InterceptOptions()
    assert opt.velocity_std_mps[1] > opt.velocity_std_mps[0]  # the throws vary most along y


def test_options_are_validated():
    with pytest.raises(ConfigError, match=r"task_options.reaction_s: expected a value in \[0.01, 2.0\], got 5.0"):
        from_dict(InterceptOptions, {"reaction_s": 5.0}, "task_options")
    with pytest.raises(ConfigError, match="task_options.bogus: unknown key"):
        from_dict(InterceptOptions, {"bogus": 1}, "task_options")
    with pytest.raises(ConfigError, match="cup.mass_kg: expected a value in"):
        from_dict(InterceptOptions, {"cup": {"mass_kg": 0.0}}, "task_options")


def test_backward_step_inverts_the_labs_flight_step():
    rng = np.random.default_rng(1)
    p, v = rng.normal(size=(5, 3)), rng.normal(size=(5, 3)) * 4
    g = np.array([0.0, 0.0, -9.81])
    p1, v1 = _step_forward(p, v, g, 0.09, 0.00104375)
    p0, v0 = _step_backward(p1, v1, g, 0.09, 0.00104375)
    assert np.allclose(p0, p, atol=1e-13) and np.allclose(v0, v, atol=1e-12)


def test_throws_are_deterministic_and_meet_the_conditions():
    a, info = sample_cup_throw(SCEN, trial_rng(0, 5))
    b, _ = sample_cup_throw(SCEN, trial_rng(0, 5))
    c, _ = sample_cup_throw(SCEN, trial_rng(0, 6))
    assert a == b and a != c
    opt = InterceptOptions()
    assert opt.launch_lead_s[0] - 1e-9 <= a.t_entry_s - a.launch_time_s <= opt.launch_lead_s[1] + 2e-3
    assert info["window_s"][0] == pytest.approx(a.t_target_s)
    assert np.linalg.norm(a.velocity_at_entry_mps) >= opt.speed_range_mps[0] - 1.0  # gravity acts after the reference
    stats = throw_statistics([a, c])
    assert stats["n"] == 2 and len(stats["table7_rms_mps"]) == 3
    ex = InterceptKind().skill_extras(SCEN, None)
    assert ex["reaction_s"] == 0.1 and ex["camera"] == detection_camera(SCEN).name
    assert ex["working_volume_size_m"] == pytest.approx([0.18, 0.54, 0.36])
    assert "truth" not in " ".join(ex)  # nothing but the set-up
    assert np.allclose(working_volume_of(SCEN).center, [0.413, 0.0, 0.508], atol=1e-9)


@pytest.mark.sim
def test_blur_velocity_on_lab_rendered_frames_of_known_motion():
    from vismanip.bench.intercept_study import blur_study

    rows = blur_study(SCEN, speeds_mps=(3.0, 6.0), directions_deg=(0.0, 120.0, 240.0), seed=3)
    assert len(rows) == 6
    errs = np.array([r.speed_error for r in rows])
    assert np.all(np.isfinite(errs)), [r.reason for r in rows]
    # within a few % (a shaded 3-D cup: single frames can be off by more, the median is not)
    assert np.median(np.abs(errs)) < 0.05, errs
    assert np.max(np.abs(errs)) < 0.25, errs
    assert np.median([r.direction_error_deg for r in rows]) < 3.0


def test_the_kinect_sees_the_working_volume_in_depth_only_in_near_mode():
    """The thesis' mounting: the box's far half is in the image and in either depth range; the
    default range's 0.8 m minimum cuts off the half nearer the camera (y < -0.012 m), the near
    mode (0.4 m) sees the whole depth of the box - the thesis' "observe the whole working
    volume" (camera/kinect.py, point 3). The near top edge is above the image either way."""
    from vismanip.camera.kinect import KINECT_DEPTH_RANGE_M, KINECT_NEAR_DEPTH_RANGE_M, thesis_T_world_cam
    from vismanip.sim.camera import intrinsics_of

    cam = intrinsics_of(detection_camera(SCEN))
    T_cw = np.linalg.inv(thesis_T_world_cam())
    corners = working_volume_of(SCEN).corners()
    pc = corners @ T_cw[:3, :3].T + T_cw[:3, 3]
    z = pc[:, 2]
    far = corners[:, 1] > 0
    assert np.all(cam.in_image(cam.project(pc[far]))) and np.all((z[far] >= 0.8) & (z[far] <= 4.0))
    near_top = (corners[:, 1] < 0) & (corners[:, 2] > 0.6)
    assert not np.any(cam.in_image(cam.project(pc[near_top])))
    assert z.min() == pytest.approx(0.812 - 0.27, abs=1e-9) and z.max() == pytest.approx(0.812 + 0.27, abs=1e-9)
    assert np.mean(z >= KINECT_DEPTH_RANGE_M[0]) == 0.5
    assert np.all(z >= KINECT_NEAR_DEPTH_RANGE_M[0])
    assert tuple(detection_camera(SCEN).depth_range_m) == KINECT_NEAR_DEPTH_RANGE_M
    assert tuple(detection_camera(load_scenario("kinect-intercept-default-range")).depth_range_m) == KINECT_DEPTH_RANGE_M


def _fly(throw, scenario, until_s):
    """The lab's discrete flight from the launch to ``until_s`` (the generator's integrator)."""
    opt = options_of(scenario)
    dt = scenario.physics.timestep_s
    g = np.asarray(scenario.physics.gravity, float)
    p, v = np.array([throw.launch_position_m]), np.array([throw.launch_velocity_mps])
    for _ in range(int(round((until_s - throw.launch_time_s) / dt))):
        p, v = _step_forward(p, v, g, opt.cup.drag_k, dt)
    return p[0], v[0]


def test_throws_meet_the_thesis_condition_inside_and_within_reach():
    """Every throw of kinect-intercept is, one reaction interval after its first frame arrives,
    inside the working volume and where the arm (from rest) can be by then: the thesis' "only
    way to surely say that the interception will happen" (Ch. IV)."""
    from vismanip.planning.interception import time_to_reach
    from vismanip.robot.models import get_robot

    vol = working_volume_of(SCEN)
    spec = get_robot(SCEN.robot.name)
    opt = options_of(SCEN)
    for i in range(4):
        t, _ = sample_cup_throw(SCEN, trial_rng(0, i))
        assert t.feasible and t.reachable and t.clear_of_resting_arm and t.table7_row == -1
        p, _ = _fly(t, SCEN, t.t_target_s)
        assert vol.contains(p, margin_m=opt.volume_margin_m - 1e-9), p
        assert time_to_reach(spec, spec.q_home, None, p)[0] <= opt.reaction_s + 1e-9
        # the deadline is one reaction interval after a frame arrives (the camera's own clock)
        cam = detection_camera(SCEN)
        k = (t.t_target_s - opt.reaction_s - cam.latency_s - cam.start_s - cam.exposure_s / 2) * cam.rate_hz
        assert abs(k - round(k)) * (1.0 / cam.rate_hz) < 2 * SCEN.physics.timestep_s


def test_table7_scenario_throws_the_thesis_velocities():
    sc = load_scenario("kinect-intercept-table7")
    rows = []
    for i in range(3):
        t, _ = sample_cup_throw(sc, trial_rng(0, i))
        assert 0 <= t.table7_row < 25 and t.feasible is not None and t.reachable is not None
        # the velocity when the cup is first seen: Table 7's, to within what gravity and drag do in
        # the few tens of ms between the entry and the generator's reference
        np.testing.assert_allclose(t.velocity_at_entry_mps, TABLE7_VELOCITIES_MPS[t.table7_row], atol=0.5)
        rows.append(t.table7_row)
    with pytest.raises(ConfigError, match=r"task_options.velocity_source: expected one of \['normal', 'table7'\], got 'other'"):
        from_dict(InterceptOptions, {"velocity_source": "other"}, "task_options")
