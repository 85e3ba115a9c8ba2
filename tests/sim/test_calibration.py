"""The lab's calibration procedure: what skills are told is measured, close to the truth, and
never the truth itself; uncalibrated cameras get nothing more."""

import dataclasses

import numpy as np
import pytest

from vismanip.bench.campaign import (
    _new_world,
    build_world,
    lab_calibration,
    run_campaign,
)
from vismanip.bench.scenario import load_scenario
from vismanip.camera.hand_eye import pose_error
from vismanip.errors import ConfigError
from vismanip.sim.calibration import calibrate_world
from vismanip.sim.runner import make_context

pytestmark = pytest.mark.sim


def _procedure(name: str):
    return dataclasses.replace(load_scenario(name), calibration="procedure")


def test_a_hand_camera_is_calibrated_with_its_hand_eye_transform(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    sc = _procedure("standard")
    cal = lab_calibration(sc, seed=3)
    c = cal.cameras["hand"]
    e = c.errors
    assert c.n_views >= 10 and c.rms_px < 0.3
    assert abs(e["fx_rel"]) < 0.01 and abs(e["cx_px"]) < 3.0 and abs(e["cy_px"]) < 3.0
    assert 0.0 < e["hand_eye_mm"] < 5.0 and e["hand_eye_deg"] < 0.5
    assert 0.0 < abs(cal.drag_k / cal.drag_k_true - 1.0) < 0.4  # a nominal value with its spread
    # cached: the same object again without a world
    assert (tmp_path / "calibration").is_dir() and lab_calibration(sc, seed=3).cameras["hand"].errors == e
    world = build_world(sc, seed=3)
    try:
        ctx = make_context(world, type("S", (), {"uses_truth": False})(), np.random.default_rng(0))
        told = ctx.cameras["hand"]
        assert told.camera == c.camera and told.camera != world.cameras["hand"].intrinsics
        np.testing.assert_array_equal(told.T_ee_cam, c.T_ee_cam)
        t_err, _ = pose_error(told.T_ee_cam, world.cameras["hand"].T_ee_cam)
        assert t_err == pytest.approx(e["hand_eye_mm"] * 1e-3)
        assert ctx.ball.drag_k == cal.drag_k
    finally:
        world.close()


def test_fixed_cameras_get_their_measured_pose_and_uncalibrated_ones_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    world = _new_world(_procedure("toss"))
    try:
        cal = calibrate_world(world, seed=1)
    finally:
        world.close()
    for name in ("webcam", "rgbd"):
        e = cal.cameras[name].errors
        assert abs(e["fx_rel"]) < 0.01 and 0.0 < e["extrinsic_mm"] < 10.0 and e["extrinsic_deg"] < 0.5, (name, e)
    # the uncalibrated stereo pair of paper 002: no procedure, no pose
    world = _new_world(_procedure("stereo-standard"))
    try:
        cal = calibrate_world(world, seed=1)
        assert set(cal.uncalibrated) == {"left", "right"} and not cal.cameras
        world.apply_calibration(cal)
        assert all(cam.info().T_world_cam is None for cam in world.cameras.values())
    finally:
        world.close()


def test_frames_carry_the_told_values_while_the_renderer_uses_the_truth(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    sc = _procedure("kinect-intercept")
    world = build_world(sc, seed=0)
    try:
        cam = world.cameras["kinect"]
        world.reset(rng=np.random.default_rng(0))
        frames = []
        while not frames:
            world.step()
            frames = cam.on_step(world.step_count, world.data, world.renderer)
        f = frames[0]
        assert f.camera == cam.told_intrinsics != cam.intrinsics
        assert not np.array_equal(f.T_world_cam, cam.T_world_cam_fixed)
        assert pose_error(f.T_world_cam, cam.T_world_cam_fixed)[0] < 0.01
    finally:
        world.close()


def test_a_campaign_records_its_calibration(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    res = run_campaign(_procedure("standard"), "hold", trials=1, seed=5).as_dict()
    assert res["calibration"]["mode"] == "procedure" and res["calibration"]["seed"] == 5
    assert "hand_eye_mm" in res["calibration"]["cameras"]["hand"]["errors"]
    assert run_campaign("standard", "hold", trials=1).as_dict()["calibration"] == {"mode": "exact"}


def test_the_scenario_names_a_bad_mode():
    with pytest.raises(ConfigError, match="calibration: expected 'exact' or 'procedure', got 'guess'"):
        dataclasses.replace(load_scenario("standard"), calibration="guess")


def test_bench_takes_the_calibration_mode_from_the_command_line(tmp_path, monkeypatch):
    import json

    from vismanip.cli import main

    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    out = tmp_path / "r.json"
    assert main(["bench", "standard", "--skill", "hold", "--trials", "1", "--workers", "1", "--quiet",
                 "--calibration", "procedure", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["calibration"]["mode"] == "procedure"
