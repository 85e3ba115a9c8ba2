"""Scenario loading and validation errors that name the field, the expected and the received."""

import pytest

from vismanip.bench.scenario import load_scenario, scenario_names
from vismanip.tasks.catch import sample_throw
from vismanip.errors import ConfigError
from vismanip.sim.config import CameraConfig, CupConfig, PhysicsConfig


def test_standard_scenario_loads():
    s = load_scenario("standard")
    assert "standard" in scenario_names()
    assert s.robot.name == "panda" and s.cameras[0].rate_hz == 60.0
    assert s.cameras[0].width == 640 and s.cameras[0].fovy_deg == 60.0
    assert s.cameras[0].latency_s == pytest.approx(0.02) and s.cameras[0].noise_sigma == 2.0
    assert s.throw.flight_time_s == (0.8, 1.1)


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_unknown_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"robot\.bogus: unknown key"):
        load_scenario(_write(tmp_path, "[robot]\nbogus = 1\n"))


def test_wrong_type_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"throw\.arrival_radius_m: expected a number, got 'far'"):
        load_scenario(_write(tmp_path, "[throw]\narrival_radius_m = 'far'\n"))


def test_out_of_range_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"cameras\[hand\]\.rate_hz: expected a value in \[0.1, 1000.0\], got -5"):
        load_scenario(_write(tmp_path, "[[cameras]]\nname = 'hand'\nrate_hz = -5.0\n"))


def test_interval_order_is_checked(tmp_path):
    with pytest.raises(ConfigError, match=r"throw\.flight_time_s: expected \[min, max\]"):
        load_scenario(_write(tmp_path, "[throw]\nflight_time_s = [1.2, 0.9]\n"))


def test_control_period_must_be_a_whole_number_of_steps():
    with pytest.raises(ConfigError, match=r"physics\.control_rate_hz: the control period"):
        PhysicsConfig(timestep_s=0.001, control_rate_hz=300.0)


def test_exposure_longer_than_the_frame_is_rejected():
    with pytest.raises(ConfigError, match=r"exposure_s: expected less than the frame period"):
        CameraConfig(rate_hz=60.0, exposure_s=0.02)


def test_cup_segments_must_be_an_integer():
    with pytest.raises(ConfigError, match=r"cup\.segments: expected an integer >= 6, got 3"):
        CupConfig(segments=3)


def test_unknown_scenario_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match=r"unknown scenario 'nope'.*standard"):
        load_scenario("nope")


def test_toml_syntax_error_names_the_file(tmp_path):
    with pytest.raises(ConfigError, match=r"s\.toml: invalid TOML"):
        load_scenario(_write(tmp_path, "[robot\nname = 1"))


def test_sampled_throws_follow_the_distribution():
    import numpy as np

    s = load_scenario("standard")
    rng = np.random.default_rng(0)
    for _ in range(20):
        t = sample_throw(s, rng)
        assert 0.8 <= t.flight_time_s <= 1.1
        assert 3.0 <= t.launch_position_m[0] <= 4.0
        assert np.linalg.norm(np.subtract(t.arrival_position_m, s.throw.arrival_center_m)) <= 0.2 + 1e-12


def test_a_scenario_extends_another(tmp_path):
    base = load_scenario("kinect-intercept")
    # a shipped variant: one camera field and the robot changed, the rest inherited
    dr = load_scenario("kinect-intercept-default-range")
    assert dr.cameras[0].depth_range_m == (0.8, 4.0) and base.cameras[0].depth_range_m == (0.4, 3.5)
    assert dr.cameras[0].fx == base.cameras[0].fx and dr.physics == base.physics and dr.robot == base.robot
    assert dr.name == "kinect-intercept-default-range" and dr.description != base.description
    # a user's file, extending a file beside it that extends a shipped scenario
    (tmp_path / "mid.toml").write_text('extends = "kinect-intercept"\n[robot]\nname = "crs-catalyst5-a255"\n')
    p = _write(tmp_path, 'extends = "mid.toml"\n[task_options]\nreaction_s = 0.2\n')
    s = load_scenario(p)
    assert s.robot.name == "crs-catalyst5-a255" and s.task_options["reaction_s"] == 0.2
    assert s.task_options["component_max_mps"] == base.task_options["component_max_mps"]
    assert s.description == "" and s.name == "s"


def test_extends_errors_are_named(tmp_path):
    with pytest.raises(ConfigError, match="extends: expected a scenario name or path"):
        load_scenario(_write(tmp_path, "extends = 3\n"))
    with pytest.raises(ConfigError, match="unknown scenario 'nowhere'"):
        load_scenario(_write(tmp_path, 'extends = "nowhere"\n'))
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ConfigError, match="extends: a cycle through"):
        load_scenario(tmp_path / "a.toml")
