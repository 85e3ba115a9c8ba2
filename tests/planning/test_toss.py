"""Throw planning (report 003 III.6): release optimisation, joint-space profile, drag."""

import math

import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.estimation.ballistics import BallisticModel
from vismanip.planning.toss import (
    TossConfig,
    TrapezoidalThrow,
    flight_time,
    flight_to_cup,
    max_release_speed,
    optimize_release,
    plan_toss,
    plan_toss_drag,
    release_joint_rates,
    trapezoidal_throw,
    windup_rate_bounds,
    windup_samples,
)
from vismanip.robot.kinematics import fk, jacobian
from vismanip.robot.models import get_robot
from vismanip.robot.planar import PlanarArm, planar_jacobian
from vismanip.spatial import make_T, rotz

NO_DRAG = BallisticModel(drag_k=0.0)
PING_PONG = BallisticModel(drag_k=0.12)  # FACTS.md: 40 mm, 2.7 g, Cd ~0.45
RIM_Z = 0.12  # cup opening 12 cm above the table the arm stands on


@pytest.fixture(scope="module")
def spec():
    return get_robot("openmanipulator-x")


@pytest.fixture(scope="module")
def arm(spec):
    return PlanarArm.from_spec(spec)


def test_flight_time_is_eq22(arm):
    p = np.array([-0.2, 0.3])
    vx, vy = 2.0, 1.5
    t = flight_time(p, vy, -0.05)
    pos = NO_DRAG.positions(np.array([p[0], 0, p[1]]), np.array([vx, 0, vy]), np.array([t]))[0]
    assert pos[2] == pytest.approx(-0.05, abs=1e-12)
    assert math.isnan(flight_time(p, 0.0, 1.0))  # never gets 0.7 m higher


def test_max_release_speed_is_the_reports_sum(arm):
    l1, l2, l3 = arm.lengths
    assert max_release_speed(arm, [4.8] * 3) == pytest.approx(4.8 * ((l1 + l2 + l3) + (l2 + l3) + l3))


def test_release_optimum_satisfies_eq21_and_hits_the_target(arm):
    target = np.array([0.8, 0.04])
    v_max = max_release_speed(arm, [4.8] * 3)
    sols = optimize_release(arm, target, TossConfig(), v_max=v_max, y_min=-0.03)
    best = sols[0]
    assert best.success
    assert np.linalg.norm(best.p) == pytest.approx(arm.reach, abs=1e-6)
    assert abs(best.p @ best.v) < 1e-6  # release direction, C_eq
    assert np.linalg.norm(best.v) <= v_max + 1e-9
    assert best.cost == pytest.approx(9.81 * best.p[1] + 0.5 * best.v @ best.v)
    assert best.omega_t == pytest.approx(np.linalg.norm(best.v) / np.linalg.norm(best.p))  # eq. 24
    # the drag-free flight from the release passes through the target
    p3, v3 = np.array([best.p[0], 0, best.p[1]]), np.array([best.v[0], 0, best.v[1]])
    e = flight_to_cup(NO_DRAG, p3, v3, np.array([target[0], 0, target[1]]))
    assert e.miss_m < 1e-6
    assert e.descent_angle_rad == pytest.approx(best.descent_angle_rad, abs=1e-6)


def test_release_optimum_is_the_global_minimum_on_the_reach_circle(arm):
    """With L_min = L_max the problem is one-dimensional in phi: brute force it."""
    target = np.array([0.7, 0.0])
    g = 9.81
    r = arm.reach
    best = math.inf
    for phi in np.linspace(-0.15, math.pi - 0.05, 20001):
        p = r * np.array([math.cos(phi), math.sin(phi)])
        d = np.array([-math.sin(phi), math.cos(phi)])
        if d[0] < 0:
            d = -d
        dx, dy = target - p
        # speed s along d through the target: dy = s dy_d t - g t^2 / 2 with t = dx / (s d_x)
        denom = 2.0 * (d[1] / d[0] * dx - dy)
        if denom <= 0 or dx <= 0:
            continue
        s = dx / d[0] * math.sqrt(g / denom)
        if p[1] < -0.03 or s > 3.63:
            continue
        best = min(best, g * p[1] + 0.5 * s * s)
    sol = optimize_release(arm, target, TossConfig(), v_max=3.63, y_min=-0.03)[0]
    assert sol.cost == pytest.approx(best, rel=1e-5)


def test_descent_angle_constraint(arm):
    cfg = TossConfig(min_descent_angle_rad=math.radians(60))
    sol = optimize_release(arm, np.array([0.8, 0.04]), cfg, v_max=3.63, y_min=-0.03)[0]
    assert sol.success
    assert sol.descent_angle_rad >= math.radians(60) - 1e-6


def test_release_joint_rates_minimax(arm):
    theta = np.array([2.2, 0.0, 0.0])  # stretched arm
    n = np.array([math.sin(2.2), -math.cos(2.2)])  # forward normal of the arm
    v = 2.5 * n
    td, s = release_joint_rates(arm, theta, v, [4.8] * 3)
    np.testing.assert_allclose(td, td[0])  # all joints at the same rate on the stretched arm
    l1, l2, l3 = arm.lengths
    assert abs(td[0]) == pytest.approx(2.5 / ((l1 + l2 + l3) + (l2 + l3) + l3))
    np.testing.assert_allclose(planar_jacobian(arm, theta)[:2] @ td, v, atol=1e-9)
    assert s == pytest.approx(np.max(np.abs(td)) / 4.8)
    # any other exact solution is no better: perturb along J's null space
    _, _, Vt = np.linalg.svd(planar_jacobian(arm, theta)[:2])
    for k in range(2, 3):
        for eps in (-0.3, 0.3):
            alt = td + eps * Vt[k]
            assert np.max(np.abs(alt)) / 4.8 >= s - 1e-9
    # a velocity along the stretched arm cannot be produced
    _, s_bad = release_joint_rates(arm, np.array([2.2, 0.3, 0.0]), 2.5 * n, [0.5] * 3)
    assert s_bad > 1.0


def test_trapezoid_profile(spec):
    q_r = np.array([0.1, -0.8, -1.38, 0.0])
    qd_r = np.array([0.0, 4.0, -2.0, 4.0])
    cfg = TossConfig(hold_before_s=0.02, hold_after_s=0.01, gripper_delay_s=0.0)
    tr = trapezoidal_throw(spec, q_r, qd_r, cfg)
    np.testing.assert_allclose(tr.accel_times_s, np.abs(qd_r) / spec.qdd_max)
    q, qd, qdd = tr.sample(tr.t_release_s)
    np.testing.assert_allclose(q, q_r, atol=1e-12)
    np.testing.assert_allclose(qd, qd_r, atol=1e-12)
    assert np.all(np.abs(tr.sample(np.linspace(0, tr.duration_s, 500))[2]) <= spec.qdd_max + 1e-9)
    for t in (-0.01, tr.duration_s + 0.1):  # at rest before and after
        _, qd0, qdd0 = tr.sample(t)
        assert np.all(qd0 == 0) and np.all(qdd0 == 0)
    np.testing.assert_allclose(tr.sample(0.0)[0], tr.q_start, atol=1e-12)
    np.testing.assert_allclose(tr.sample(tr.duration_s + 0.1)[0], tr.q_end, atol=1e-12)
    # continuity of q and qd (no jumps) on a fine grid
    ts = np.linspace(0, tr.duration_s, 20001)
    Q, QD, _ = tr.sample(ts)
    assert np.abs(np.diff(Q, axis=0)).max() < 5.0 * (ts[1] - ts[0])
    assert np.abs(np.diff(QD, axis=0)).max() < 40.0 * (ts[1] - ts[0]) + 1e-9
    # qd is the derivative of q
    np.testing.assert_allclose(np.gradient(Q, ts, axis=0)[1:-1], QD[1:-1], atol=0.05)


def test_gripper_delay_shifts_the_start(spec):
    cfg = TossConfig(gripper_delay_s=0.5, hold_before_s=0.0, hold_after_s=0.0)
    tr = trapezoidal_throw(spec, np.zeros(4), np.array([0.0, 1.0, 1.0, 1.0]), cfg)
    assert tr.t_release_s == pytest.approx(0.5)  # the open command goes out at t = 0
    assert tr.t_start_s == pytest.approx(0.5 - 1.0 / 40.0)


def test_windup_samples_are_eq25_of_the_profile(spec):
    Ts = 0.002
    qd_r = np.array([0.0, 3.2, -1.6, 0.8])  # accel times 0.08, 0.04, 0.02 s: multiples of Ts
    tr = TrapezoidalThrow(np.zeros(4), qd_r, np.abs(qd_r) / 40.0)
    th, om = windup_samples(tr.q_release, qd_r, tr.alpha, Ts)
    ts = tr.t_release_s - Ts * np.arange(len(th))[::-1]
    Q, QD, _ = tr.sample(ts)
    np.testing.assert_allclose(th, Q, atol=1e-12)
    np.testing.assert_allclose(om, QD, atol=1e-9)
    assert np.all(om[0] == 0)
    with pytest.raises(ValueError, match="sign of omega"):
        windup_samples(np.zeros(1), np.array([1.0]), np.array([-1.0]), Ts)


def test_windup_rate_bounds_touch_the_limit():
    theta, lo_lim, hi_lim = np.array([0.0]), np.array([-0.2]), np.array([1.0])
    a, h = np.array([40.0]), 0.01
    lo, hi = windup_rate_bounds(theta, lo_lim, hi_lim, a, h, 0.0)
    w = hi[0]  # positive rate winds up towards the lower limit
    assert w**2 / (2 * a[0]) + w * h == pytest.approx(0.2)
    w = -lo[0]  # negative rate: stops after the release towards the lower limit (no hold after)
    assert w**2 / (2 * a[0]) == pytest.approx(0.2)


@pytest.mark.parametrize("d", [0.48, 0.7, 0.98])
def test_plan_toss_drag_free_is_consistent(spec, d):
    cup = np.array([d, 0.0, RIM_Z])
    plan = plan_toss(spec, cup)
    assert plan.success, plan.reason
    assert plan.flight_model == "drag-free"
    # the joint-space release gives the planned ball state
    np.testing.assert_allclose(fk(spec, plan.joints.q)[:3, 3], plan.p_release_world, atol=1e-9)
    np.testing.assert_allclose(jacobian(spec, plan.joints.q)[:3] @ plan.joints.qd, plan.v_release_world, atol=1e-6)
    np.testing.assert_allclose(plan.trajectory.sample(plan.t_release_s)[0], plan.joints.q, atol=1e-12)
    assert plan.t_gripper_open_s == pytest.approx(plan.t_release_s - TossConfig().gripper_delay_s)
    assert np.all(np.abs(plan.joints.qd) <= spec.qd_max + 1e-9)
    assert plan.max_torque_ratio < TossConfig().torque_margin
    for q in (plan.trajectory.q_start, plan.trajectory.q_end):
        assert np.all(q >= spec.q_min - 1e-9) and np.all(q <= spec.q_max + 1e-9)
    # drag-free, the ball drops into the cup
    e = flight_to_cup(NO_DRAG, plan.p_release_world, plan.v_release_world, cup)
    assert e.entered and e.miss_m < 1e-5


def test_drag_free_plan_falls_short_with_drag_and_drag_plan_does_not(spec):
    cup = np.array([0.0, 0.85, RIM_Z])  # to the side: the yaw turns the plane
    free = plan_toss(spec, cup)
    e_free = flight_to_cup(PING_PONG, free.p_release_world, free.v_release_world, cup)
    assert e_free.miss_along_m < -0.05 and not e_free.entered  # falls about 8 cm short
    assert abs(e_free.miss_across_m) < 1e-6
    drag = plan_toss_drag(spec, cup, PING_PONG)
    assert drag.success, drag.reason
    assert drag.flight_model == "drag"
    assert drag.psi == pytest.approx(math.pi / 2, abs=0.02)
    e = flight_to_cup(PING_PONG, drag.p_release_world, drag.v_release_world, cup)
    assert e.entered and e.miss_m < 1e-3
    assert np.linalg.norm(drag.v_release_world) > np.linalg.norm(free.v_release_world)
    np.testing.assert_allclose(jacobian(spec, drag.joints.q)[:3] @ drag.joints.qd, drag.v_release_world, atol=1e-6)


def test_drag_plan_with_angle_reoptimisation_is_no_worse(spec):
    cup = np.array([0.7, 0.0, RIM_Z])
    a = plan_toss_drag(spec, cup, PING_PONG)
    b = plan_toss_drag(spec, cup, PING_PONG, reoptimize_angle=True)
    assert a.success and b.success
    assert b.release.cost <= a.release.cost + 1e-9
    assert flight_to_cup(PING_PONG, b.p_release_world, b.v_release_world, cup).entered


def test_world_frame_base(spec):
    T = make_T(rotz(0.4), [1.0, -0.5, 0.8])
    cup_base = np.array([0.75, 0.1, RIM_Z])
    cup_world = T[:3, :3] @ cup_base + T[:3, 3]
    plan_w = plan_toss(spec, cup_world, T_world_base=T)
    plan_b = plan_toss(spec, cup_base)
    np.testing.assert_allclose(plan_w.joints.q, plan_b.joints.q, atol=1e-9)
    np.testing.assert_allclose(plan_w.p_release_world, T[:3, :3] @ plan_b.p_release_world + T[:3, 3], atol=1e-9)
    with pytest.raises(ValueError, match="base z axis vertical"):
        plan_toss(spec, cup_world, T_world_base=make_T(np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]])))


def test_failures_come_back_with_reasons(spec):
    far = plan_toss(spec, np.array([3.0, 0.0, RIM_Z]))
    assert not far.success and "cup too far" in far.reason
    slow = plan_toss(spec, np.array([0.9, 0.0, RIM_Z]), TossConfig(v_max_m_s=5.0))
    assert slow.success  # V_max above the stretched-arm bound: joint limits still decide
    weak = plan_toss(spec, np.array([0.9, 0.0, RIM_Z]), TossConfig(torque_margin=0.05))
    assert not weak.success and "torque over limits" in weak.reason
    too_far_drag = plan_toss_drag(spec, np.array([1.2, 0.0, RIM_Z]), PING_PONG)
    assert not too_far_drag.success


def test_flight_to_cup_scoring():
    cup = np.array([0.0, 0.0, 0.0])
    # dropped from above the centre: enters
    e = flight_to_cup(PING_PONG, np.array([0.0, 0.0, 0.3]), np.zeros(3), cup)
    assert e.entered and e.miss_m < 1e-9 and e.descent_angle_rad == pytest.approx(math.pi / 2)
    # dropped onto the rim: touches it
    e = flight_to_cup(NO_DRAG, np.array([0.03, 0.0, 0.3]), np.zeros(3), cup)
    assert not e.entered and "touches the rim" in e.reason
    e = flight_to_cup(NO_DRAG, np.array([0.2, 0.0, 0.3]), np.zeros(3), cup)
    assert not e.entered and "crosses the rim plane" in e.reason
    e = flight_to_cup(NO_DRAG, np.array([0.0, 0.0, -0.3]), np.array([1.0, 0, 0]), cup)
    assert not e.entered and "never comes down" in e.reason
    with pytest.raises(ValueError, match="cup_center must have shape"):
        flight_to_cup(NO_DRAG, np.zeros(3), np.zeros(3), np.zeros(2))


def test_config_validation():
    with pytest.raises(ConfigError, match="TossConfig.l_min_ratio"):
        TossConfig(l_min_ratio=1.0, l_max_ratio=0.9)
    with pytest.raises(ConfigError, match="TossConfig.gripper_delay_s"):
        TossConfig(gripper_delay_s=-0.1)
    with pytest.raises(ConfigError, match="TossConfig.starts"):
        TossConfig(starts=())
    with pytest.raises(ValueError, match="target must be"):
        optimize_release(PlanarArm(lengths=(0.1, 0.1, 0.1)), np.zeros(3), v_max=1.0)


def test_shoot_speed_says_when_the_cup_is_too_near_instead_of_raising():
    """A cup nearer than the slowest release along the direction lands: a reason, not brentq's
    'f(a) and f(b) must have different signs'."""
    from vismanip.estimation.ballistics import BallisticModel
    from vismanip.planning.toss_flight import shoot_speed

    model = BallisticModel(0.12, (0.0, 0.0, -9.81))
    s, reason = shoot_speed(model, np.array([0.0, 0.0, 0.3]), np.array([1.0, 0.0, 0.0]), np.array([0.01, 0.0, 0.0]), 3.0, 8.0)
    assert math.isnan(s) and reason.startswith("cup too near along this direction")
