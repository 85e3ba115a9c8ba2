"""``vismanip track-ball`` on a throw the lab renders from a fixed calibrated camera, truth known
(issue 19): the detections, the same fit as ``estimate-throw`` on the rays CSV, and the truth."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from vismanip.cli import main as vismanip

pytestmark = pytest.mark.sim

_TOOL = Path(__file__).resolve().parents[2] / "tools" / "track_ball_demo.py"


def _demo():
    """tools/track_ball_demo.py (the renderer of the committed demo), imported once."""
    if "track_ball_demo" not in sys.modules:
        spec = importlib.util.spec_from_file_location("track_ball_demo", _TOOL)
        mod = importlib.util.module_from_spec(spec)
        sys.modules["track_ball_demo"] = mod  # its dataclasses look their module up
        spec.loader.exec_module(mod)
    return sys.modules["track_ball_demo"]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """One throw of `standard` (seed 0) as an FFV1 video from the side camera, with its camera JSON."""
    return _demo().render_throw_video(tmp_path_factory.mktemp("throw"), seed=0)


def test_track_ball_recovers_the_throw_as_estimate_throw_does(rendered, tmp_path, capsys):
    track, rays, again = tmp_path / "track.json", tmp_path / "rays.csv", tmp_path / "estimate.json"
    rc = vismanip(["track-ball", str(rendered.video), "--camera", str(rendered.camera_json), "--json", str(track),
                   "--rays-csv", str(rays), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Ball detections in throw.avi" in text and "Ballistic fits of throw.avi" in text
    data = json.loads(track.read_text())
    n = len(rendered.t_s)
    assert data["n_frames"] == n == len(data["detections"]) and data["rate_hz"] == 50.0
    assert data["n_found"] >= 0.9 * n  # measured: 52 of 52 (seed 0)
    row = data["detections"][0]
    assert set(row) == {"index", "t_s", "found", "u", "v", "radius_px", "reason"}
    np.testing.assert_allclose([r["t_s"] for r in data["detections"]], rendered.t_s, atol=1e-12)
    # estimate-throw on the rays CSV: the same fits
    assert vismanip(["estimate-throw", str(rays), "--json", str(again)]) == 0
    fit = json.loads(again.read_text())
    throw = data["throw"]
    assert throw["n_obs"] == fit["n_obs"] == data["n_found"]
    for model in ("drag_free", "drag"):
        for key in ("p0", "v0"):
            np.testing.assert_allclose(throw[model][key], fit[model][key], rtol=0, atol=1e-9)
    # the drag model (k = 0.02 1/m; the lab's ball: 0.0204) against the true state at t0;
    # measured over seeds 0-5 (tools/track_ball_demo.py): |p0 error| <= 2.0 mm, |v0 error| <= 0.09 %
    demo = _demo()
    err = demo.compare(rendered, track, "drag")
    assert err["p0_error_m"] < 0.01 and err["v0_error_rel"] < 0.01, err
    # the parabola ignores drag: measured 66 mm and 3.5 % (seed 0)
    err = demo.compare(rendered, track, "drag_free")
    assert err["p0_error_m"] < 0.15 and err["v0_error_rel"] < 0.07, err


def test_fitted_drag(rendered, tmp_path):
    track = tmp_path / "track.json"
    rc = vismanip(["track-ball", str(rendered.video), "--camera", str(rendered.camera_json), "--json", str(track),
                   "--fit-drag", "--no-progress"])
    assert rc == 0
    drag = json.loads(track.read_text())["throw"]["drag"]
    assert drag["drag_k_fitted"] and abs(drag["drag_k"] - 0.0204) < 0.005, drag["drag_k"]


def test_without_extrinsics_detections_only(rendered, tmp_path, capsys):
    cam = json.loads(rendered.camera_json.read_text())
    del cam["T_world_cam"]
    cam_path, track, rays = tmp_path / "intrinsics.json", tmp_path / "track.json", tmp_path / "rays.csv"
    cam_path.write_text(json.dumps(cam))
    rc = vismanip(["track-ball", str(rendered.video), "--camera", str(cam_path), "--json", str(track),
                   "--rays-csv", str(rays), "--no-progress"])
    assert rc == 0
    assert "the throw needs the camera's extrinsics" in capsys.readouterr().err
    data = json.loads(track.read_text())
    assert data["throw"] is None and "T_world_cam" in data["throw_reason"] and not data["has_T_world_cam"]
    assert data["n_found"] >= 0.9 * data["n_frames"] and not rays.exists()


def test_a_video_without_the_ball_is_lost_frames_not_a_crash(rendered, tmp_path, capsys):
    video, track = tmp_path / "empty.avi", tmp_path / "track.json"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"FFV1"), 30.0, (640, 480))
    for k in range(4):
        writer.write(np.full((480, 640, 3), 40 * k, np.uint8))
    writer.release()
    rc = vismanip(["track-ball", str(video), "--camera", str(rendered.camera_json), "--json", str(track),
                   "--rate-hz", "120", "--no-progress"])
    assert rc == 1
    assert "the ball was found in 0 frame(s); a throw needs at least 3" in capsys.readouterr().err
    data = json.loads(track.read_text())
    assert data["n_found"] == 0 and data["throw"] is None and data["rate_hz"] == 120.0
    assert all(not r["found"] and r["reason"] and r["u"] is None for r in data["detections"])
    np.testing.assert_allclose([r["t_s"] for r in data["detections"]], np.arange(4) / 120.0)


def test_bad_arguments(rendered, tmp_path, capsys):
    out = str(tmp_path / "t.json")
    assert vismanip(["track-ball", str(tmp_path / "nope.avi"), "--camera", str(rendered.camera_json), "--json", out]) == 2
    assert "nope.avi': no such file" in capsys.readouterr().err
    assert vismanip(["track-ball", str(rendered.video), "--camera", str(tmp_path / "c.json"), "--json", out]) == 2
    assert "c.json: no such camera file" in capsys.readouterr().err
    assert vismanip(["track-ball", str(rendered.video), "--camera", str(rendered.camera_json), "--json", out,
                     "--ball-radius-m", "0"]) == 2
    assert "--ball-radius-m: expected a radius > 0 (m), got 0.0" in capsys.readouterr().err
    assert vismanip(["track-ball", str(rendered.video), "--camera", str(rendered.camera_json), "--json", out,
                     "--rate-hz", "-5"]) == 2
    assert "--rate-hz: expected a frame rate > 0 (Hz)" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        vismanip(["track-ball", "--help"])
    text = capsys.readouterr().out
    for option in ("--camera", "--json", "--rays-csv", "--fit-drag", "--drag-k", "--ball-radius-m", "--rate-hz", "Hz", "1/m"):
        assert option in text
