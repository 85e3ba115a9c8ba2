"""``vismanip blur-velocity`` and ``vismanip blur-synthetic``: run() on rendered frames."""

from __future__ import annotations

import argparse
import json
import math

import cv2
import numpy as np
import re

import pytest

from vismanip.camera.kinect import kinect_thesis_camera
from vismanip.commands import blur_synthetic, blur_velocity
from vismanip.vision.blur_synthetic import SyntheticSensor, render_blurred_object

CAM = kinect_thesis_camera()


def _args(module, *argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    module.register(parser)
    return parser.parse_args(list(argv))


def _write_frame(tmp_path, speed=4.0, psi=0.4, z=2.0):
    fr = render_blurred_object(
        CAM, np.array([0.05, -0.03, z]), speed * np.array([math.cos(psi), math.sin(psi), 0.0]), 0.0167,
        sensor=SyntheticSensor(16, depth_fraction=0.0),
    )
    img = tmp_path / "rgb.png"
    dep = tmp_path / "depth.png"
    cv2.imwrite(str(img), cv2.cvtColor(fr.rgb, cv2.COLOR_RGB2BGR))
    d = np.nan_to_num(fr.depth_m * 1000.0, nan=0.0)
    cv2.imwrite(str(dep), np.round(d).astype(np.uint16))
    return img, dep, fr


def test_blur_velocity_on_a_frame(tmp_path, capsys):
    img, dep, fr = _write_frame(tmp_path)
    out = tmp_path / "v.json"
    rc = blur_velocity.run(
        _args(blur_velocity, str(img), "--depth", str(dep), "--background-m", "3.4", "--depth-fraction", "0", "--json", str(out))
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "velocity (vx, vy, vz=0), camera" in text and "m/s" in text
    data = json.loads(out.read_text())
    assert data["success"] and data["direction_sign_known"]
    v = np.array(data["v_cam_mps"])
    np.testing.assert_allclose(v[:2], fr.v_cam[:2], rtol=0.05, atol=0.1)
    assert v[2] == 0.0
    assert data["area_mm2"] == pytest.approx(math.pi * 40**2, rel=0.06)
    # the same with the empty view as the background image (uniform here: the same answer)
    bg = tmp_path / "bg.png"
    cv2.imwrite(str(bg), np.full_like(cv2.imread(str(img)), (60, 50, 40)))  # the renderer's background, BGR
    out2 = tmp_path / "v2.json"
    rc = blur_velocity.run(
        _args(blur_velocity, str(img), "--depth", str(dep), "--background-m", "3.4", "--depth-fraction", "0",
              "--background-image", str(bg), "--json", str(out2))
    )
    assert rc == 0
    np.testing.assert_allclose(json.loads(out2.read_text())["v_cam_mps"][:2], fr.v_cam[:2], rtol=0.05, atol=0.1)


def test_blur_velocity_errors(tmp_path, capsys):
    img, dep, _ = _write_frame(tmp_path)
    with pytest.raises(ValueError, match=re.escape("cannot read image")):
        blur_velocity.run(_args(blur_velocity, str(tmp_path / "none.png"), "--depth", str(dep)))
    with pytest.raises(ValueError, match=re.escape("--exposure-s: expected a value > 0")):
        blur_velocity.run(_args(blur_velocity, str(img), "--depth", str(dep), "--exposure-s", "0"))
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError, match=re.escape("--background-image: expected an image of")):
        blur_velocity.run(_args(blur_velocity, str(img), "--depth", str(dep), "--background-m", "3.4", "--background-image", str(small)))
    # nothing closer than a background at 1 m: no object
    rc = blur_velocity.run(_args(blur_velocity, str(img), "--depth", str(dep), "--background-m", "1.0", "--min-depth-m", "0.5"))
    assert rc == 1
    assert "object not found" in capsys.readouterr().err


def test_blur_synthetic_command(tmp_path, capsys):
    out = tmp_path / "s.json"
    rc = blur_synthetic.run(
        _args(blur_synthetic, "--speeds-mps", "2", "6", "--direction-step-deg", "120", "--json", str(out))
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "Blur velocity error" in text and "Speed error by image direction" in text
    data = json.loads(out.read_text())
    assert len(data["rows"]) == 6
    assert data["speed_error_max"] < 0.05
    with pytest.raises(ValueError):
        blur_synthetic.run(_args(blur_synthetic, "--depth-min-m", "3", "--depth-max-m", "2"))
