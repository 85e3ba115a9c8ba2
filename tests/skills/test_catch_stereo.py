"""catch-stereo / catch-stereo-true-jacobian: configuration, required context, the control law."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.tasks import stereo_catch as stereo
from vismanip.bench.scenario import load_scenario, task_kind
from vismanip.robot.models import get_robot
from vismanip.runtime import ArmState, CameraInfo, SkillContext
from vismanip.skills import make_skill
from vismanip.skills.catch_stereo import StereoCatchConfig, StereoCatcher, StereoCatcherTrueJacobian

SC = load_scenario("stereo-standard")
Q0 = np.asarray(SC.robot.q_start, dtype=float)


def _context(extras=None):
    from vismanip.sim.scene import cup_tool_info

    task = task_kind(SC).sample(SC, np.random.default_rng(0))
    ex = task_kind(SC).skill_extras(SC, task) if extras is None else extras
    cams = {n: CameraInfo(n, "world", K, 30.0) for n, (_, K) in stereo.camera_truth(SC).items()}
    return SkillContext(robot=get_robot("panda"), T_world_base=np.eye(4), control_period_s=0.002, cameras=cams,
                        tool=cup_tool_info(SC.cup)[1], rng=np.random.default_rng(0), extras=ex)


def test_registered_names():
    assert isinstance(make_skill("catch-stereo"), StereoCatcher)
    assert isinstance(make_skill("catch-stereo-true-jacobian"), StereoCatcherTrueJacobian)
    assert StereoCatcher.uses_truth is False and StereoCatcherTrueJacobian.uses_truth is False


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match=r"StereoCatchConfig.lambda_"):
        StereoCatchConfig(lambda_=0.0)
    with pytest.raises(ValueError, match=r"min_ball_frames: expected an integer >= 3"):
        StereoCatchConfig(min_ball_frames=2)
    with pytest.raises(ValueError, match=r"hue_tol: expected an integer in \(0, 90\)"):
        StereoCatchConfig(hue_tol=0)
    assert make_skill("catch-stereo", lambda_=7.0).config.lambda_ == 7.0


@pytest.mark.parametrize("name", ["catch-stereo", "catch-stereo-true-jacobian"])
def test_unknown_option_is_named(name):
    with pytest.raises(ValueError, match=rf"{name}: unknown option 'bogus'; options: .*lambda_"):
        make_skill(name, bogus=1)


def test_missing_extras_are_explained():
    with pytest.raises(ValueError, match=r"extras\['stereo_cameras'\]"):
        make_skill("catch-stereo").reset(_context(extras={}))
    ex = task_kind(SC).skill_extras(SC, task_kind(SC).sample(SC, np.random.default_rng(0)))
    ex = {k: v for k, v in ex.items() if not k.startswith("true_")}
    make_skill("catch-stereo").reset(_context(extras=ex))  # Case 2 needs no truth
    with pytest.raises(ValueError, match=r"Case 1 needs the true camera poses"):
        make_skill("catch-stereo-true-jacobian").reset(_context(extras=ex))


def test_case1_jacobian_is_the_bench_truth():
    sk = make_skill("catch-stereo-true-jacobian")
    sk.reset(_context())
    q = Q0 + 0.05
    np.testing.assert_allclose(sk.true_jacobian(q), stereo.true_feature_jacobian(SC, q), rtol=1e-12, atol=1e-9)


def test_case2_excites_for_one_second_and_returns_to_rest():
    sk = make_skill("catch-stereo")
    sk.reset(_context())
    cmd = sk.step(ArmState(0.0, Q0.copy(), np.zeros(7)), [])
    assert cmd.q is not None and cmd.qd is not None
    prof = sk.state.profile
    t = np.linspace(0.0, 1.0, 501)
    assert np.max(np.abs(prof.q_at(t) - Q0)) > 0.05  # it moves
    np.testing.assert_allclose(prof.q_at(1.0), Q0, atol=1e-12)
    assert np.all(np.abs(prof.qd_at(t)) <= get_robot("panda").qd_max + 1e-9)
    # after the second, with no ball seen, it holds the ready posture
    cmd = sk.step(ArmState(1.2, Q0.copy(), np.zeros(7)), [])
    np.testing.assert_allclose(cmd.q, Q0)
    assert sk.report()["failure_reason"] == "lost"


def test_case1_holds_still_without_a_ball():
    sk = make_skill("catch-stereo-true-jacobian")
    sk.reset(_context())
    for t in (0.0, 0.5, 1.0):
        cmd = sk.step(ArmState(t, Q0.copy(), np.zeros(7)), [])
        np.testing.assert_allclose(cmd.q, Q0)
        np.testing.assert_allclose(cmd.qd, 0.0)
