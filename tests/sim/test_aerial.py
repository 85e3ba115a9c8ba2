"""The aerial lab (issue 15): vehicle, autopilot, arm, bar, wind and cameras."""

import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.sim.aerial import (
    AerialConfig,
    AerialWorld,
    BarConfig,
    QuadrotorConfig,
    WindConfig,
)
from vismanip.sim.quadrotor import AutopilotGains, mix, mixer_matrix
from vismanip.spatial import inv_T, transform_points

pytestmark = pytest.mark.sim

START = np.array([-1.0, 0.0, 1.45])  # about 1 m from the bar (at the origin, 1.0 m high)


@pytest.fixture(scope="module")
def world():
    w = AerialWorld()
    yield w
    w.close()


def _inside_ctrlrange(w: AerialWorld) -> bool:
    lo, hi = QuadrotorConfig().thrust_limits_n
    c, a = w.rotor_commands(), w.rotor_thrusts()
    return bool(np.all(c >= lo - 1e-9) and np.all(c <= hi + 1e-9) and np.all(a >= lo - 1e-9) and np.all(a <= hi + 1e-9))


def _step_response(t, y, target):
    """(10-90 % rise time, s; overshoot as a fraction of the step)."""
    y = np.asarray(y) / target
    return t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)], float(y.max() - 1.0)


def test_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="quadrotor.mass_kg"):
        QuadrotorConfig(mass_kg=0.0)
    with pytest.raises(ConfigError, match="quadrotor.inertia_kg_m2"):
        QuadrotorConfig(inertia_kg_m2=(0.01, -0.01, 0.02))
    with pytest.raises(ConfigError, match="bar.marker_xy_m"):
        BarConfig(marker_xy_m=((0.0, 0.1), (0.0, -0.1)))
    with pytest.raises(ConfigError, match="aerial.control_rate_hz"):
        AerialConfig(control_rate_hz=300.0)
    with pytest.raises(ConfigError, match="wind.gust_sigma_n"):
        WindConfig(gust_sigma_n=-1.0)
    with pytest.raises(ConfigError, match="autopilot.max_tilt_rad"):
        AutopilotGains(max_tilt_rad=2.0)


def test_pelican_numbers_and_mixer():
    q = QuadrotorConfig()
    assert q.thrust_limits_n[1] == pytest.approx(9.9865e-06 * 838**2)
    assert q.drag_coefficient == pytest.approx(0.016 * 9.9865e-06)
    A = mixer_matrix(q)
    T = np.array([1.0, 2.0, 3.0, 4.0])
    f, *M = A @ T
    T_back, sat = mix(q, f, np.array(M))
    assert not sat and np.allclose(T_back, T)
    # an impossible yaw moment: thrust and roll / pitch kept, yaw cut, thrusts inside limits
    T_sat, sat = mix(q, 16.0, np.array([0.1, 0.0, 5.0]))
    w = A @ T_sat
    assert sat and np.all(T_sat >= 0.0) and np.all(T_sat <= q.thrust_limits_n[1] + 1e-9)
    assert w[0] == pytest.approx(16.0) and w[1] == pytest.approx(0.1) and 0.0 < w[3] < 5.0


def test_hover_holds_altitude_without_wind(world):
    world.place(START)
    worst, inside = 0.0, True
    for _ in range(1500):  # 3 s
        world.step()
        worst = max(worst, float(np.linalg.norm(world.T_world_vehicle()[:3, 3] - START)))
        inside &= _inside_ctrlrange(world)
    assert worst < 0.02
    assert inside and world.saturated_steps == 0
    assert world.vehicle_contacts() == []
    imu = world.imu()
    assert np.linalg.norm(imu.omega_body) < 1e-2 and imu.R_world_body[2, 2] > 0.9999


def test_velocity_step_response(world):
    world.place(START)
    world.set_references((0.5, 0.0, 0.0), 0.0)
    t, v = [], []
    for _ in range(1000):  # 2 s
        world.step()
        t.append(world.t_s)
        v.append(world.vehicle_velocity()[0][0])
    rise, overshoot = _step_response(np.array(t), v, 0.5)
    assert 0.2 < rise < 0.7, rise  # measured 0.44 s
    assert overshoot < 0.15, overshoot  # measured 6 %
    assert abs(v[-1] - 0.5) < 0.02


def test_yaw_rate_step_response(world):
    world.place(START)
    world.set_references(np.zeros(3), 1.0)
    t, r = [], []
    for _ in range(1000):
        world.step()
        t.append(world.t_s)
        r.append(float((world.imu().R_world_body @ world.imu().omega_body)[2]))
    rise, overshoot = _step_response(np.array(t), r, 1.0)
    assert 0.2 < rise < 0.7, rise  # measured 0.40 s
    assert overshoot < 0.15, overshoot  # measured 4 %
    assert np.linalg.norm(world.T_world_vehicle()[:3, 3] - START) < 0.02


def test_thrust_limits_are_respected_when_saturated(world):
    world.place(START)
    world.set_references((0.0, 0.0, 4.0), 3.0)  # climb and spin harder than the rotors can
    inside = True
    for _ in range(500):
        world.step()
        inside &= _inside_ctrlrange(world)
    assert world.saturated_steps > 0 and inside


def test_gusts_keep_the_vehicle_near_its_hover_point():
    w = AerialWorld(AerialConfig(wind=WindConfig(mean_force_n=(1.0, 0.0, 0.0), gust_sigma_n=1.5)), seed=3)
    w.place(START)
    worst, tilt = 0.0, 0.0
    for _ in range(2500):  # 5 s
        w.step()
        T = w.T_world_vehicle()
        worst = max(worst, float(np.linalg.norm(T[:3, 3] - START)))
        tilt = max(tilt, float(np.degrees(np.arccos(T[2, 2]))))
    w.close()
    assert 0.01 < worst < 0.3, worst  # measured 0.17 m (seed 3)
    assert tilt < 30.0, tilt


def test_arm_joints_stay_in_their_ranges(world):
    world.place(START)
    world.set_references(np.zeros(3), 0.0, qd_arm=(10.0, -10.0, 10.0, 10.0))  # beyond the servos' speed
    q_lo, q_hi, qd_max, worst_qd = world.q_min, world.q_max, world.qd_max, 0.0
    for _ in range(750):  # 1.5 s: every joint reaches its range end
        world.step()
        s = world.arm_state()
        assert np.all(s.q >= q_lo - 1e-3) and np.all(s.q <= q_hi + 1e-3)
        worst_qd = max(worst_qd, float(np.max(np.abs(s.qd) / qd_max)))
    assert worst_qd < 1.2, worst_qd
    assert world.command_counts.periods_clipped == 1 and world.command_counts.range_steps > 0
    q = world.arm_state().q
    assert q[0] == pytest.approx(q_hi[0] - 0.02, abs=0.05) and q[1] == pytest.approx(q_lo[1] + 0.02, abs=0.1)


def test_bar_rests_on_its_supports_and_lifts_off(world):
    world.place(START)
    world.run(1.0)
    assert abs(world.bar_lift_m()) < 1e-3
    assert np.allclose(world.T_world_bar()[:3, :3], np.eye(3), atol=1e-3)
    w_bar = 0.2 * 9.81
    world.data.xfrc_applied[world.bar_body, 2] = 1.5 * w_bar  # a hand lifting it (not welded)
    world.run(0.4)
    world.data.xfrc_applied[world.bar_body, 2] = 0.0
    assert world.bar_lift_m() > 0.05


def test_cameras_render_and_markers_are_seen_onboard(world):
    world.place((0.0, -0.8, 1.5), yaw=np.pi / 2)  # an aerial-bar start: behind the bar, facing along it
    world.run(0.1)
    rgb, _ = world.render("onboard")
    hand, _ = world.render("hand")
    assert rgb.shape == (480, 640, 3) and hand.shape == (480, 640, 3) and hand.std() > 1.0
    cam = world.intrinsics("onboard")
    p_cam = transform_points(inv_T(world.T_world_camera("onboard")), world.marker_points_world())
    uv = cam.project(p_cam)
    assert np.all(cam.in_image(uv, margin_px=10.0))
    expected = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]], dtype=bool)  # red, green, blue, yellow
    for (u, v), want in zip(np.round(uv).astype(int), expected):
        px = rgb[v - 1:v + 2, u - 1:u + 2].reshape(-1, 3).mean(axis=0)
        assert np.all((px > 110) == want), (u, v, px)
    spread = uv.max(axis=0) - uv.min(axis=0)
    assert spread[0] > 20 and spread[1] > 20, spread  # the polygon is not degenerate


def test_scripted_grasp_lifts_the_bar_without_vehicle_contact(world):
    # heading along the bar: the OMX has no wrist roll, its fingers close across the arm's plane
    world.place((0.0, -0.157, 1.40), yaw=np.pi / 2, gripper=1.0)
    world.run(0.5)
    world.set_references((0.0, 0.0, -0.03), 0.0)
    world.run(1.0)
    world.set_references(np.zeros(3), 0.0, gripper=0.0)
    world.run(1.0)
    assert 0.1 < world.arm_state().gripper < 0.3  # stopped by the 30 mm bar (stroke 20-75 mm)
    world.set_references((0.0, 0.0, 0.1), 0.0)
    touched = False
    for _ in range(15):  # 3 s
        world.run(0.2)
        touched |= bool(world.vehicle_contacts())
    assert world.bar_lift_m() > 0.05, world.bar_lift_m()  # the bar's weight is not in the autopilot's mass: it climbs slowly
    assert not touched
