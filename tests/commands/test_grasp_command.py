"""``vismanip grasp`` and ``vismanip bench tabletop --object``: one episode, a user's mesh."""

import argparse
import json

import pytest

from vismanip.commands import bench, grasp

pytestmark = [pytest.mark.sim, pytest.mark.slow]

MESHES = __import__("pathlib").Path(__file__).parents[1] / "data" / "user_meshes"


def _args(module, *argv):
    p = argparse.ArgumentParser()
    module.register(p)
    return p.parse_args(list(argv))


def test_grasp_oracle_episode(tmp_path, capsys):
    out = tmp_path / "g"
    assert grasp.run(_args(grasp, "--skill", "grasp-oracle", "--trial", "2", "--out", str(out), "--no-video")) == 0
    data = json.loads((out / "result.json").read_text())
    ep = data["episode"]
    assert ep["success"], ep["reason"]
    assert ep["metrics"]["lift_max_m"] >= 0.1
    assert "lifted, held and shaken" in capsys.readouterr().out


def test_panel_video_draws_the_skills_overlays(tmp_path):
    import imageio.v3 as iio
    import numpy as np

    from vismanip.camera.pinhole import PinholeCamera
    from vismanip.runtime import Frame
    from vismanip.viz.overlays import overlay_drawer
    from vismanip.viz.video import panel_video

    cam = PinholeCamera(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width=320, height=240)
    frames = [Frame(camera_name="hand", index=k, t_capture_s=0.1 * k, t_arrival_s=0.1 * k + 0.02,
                    rgb=np.full((240, 320, 3), 90, np.uint8), depth_m=None, camera=cam) for k in range(5)]
    overlays = [{"camera": "hand", "t_capture_s": 0.0, "kind": "click", "data": [100, 100]},
                {"camera": "hand", "t_capture_s": 0.2, "kind": "line", "data": [0.0, 1.0, -120.0]},
                {"camera": "hand", "t_capture_s": 0.3, "kind": "points", "data": [[50, 60], [70, 80]]}]
    observer = [(0.1 * k, np.zeros((240, 320, 3), np.uint8)) for k in range(5)]
    path = panel_video(tmp_path / "v.mp4", observer, [("hand camera", frames, overlay_drawer(overlays, "hand", 0.1))], height=240)
    video = iio.imread(path, index=None)
    assert video.shape[0] == 5 and video.shape[2] == 640  # outside view + one camera, 240 px tall
    last = video[4][:, 320:]
    assert last[100, 100, 0] > 150 and last[100, 100, 1] < 120  # the click, red, stays on screen
    assert np.abs(video[3][120, 320 + 160].astype(int) - 90).max() > 40  # the epipolar line on the t = 0.2 s frame


def test_bench_on_a_users_mesh(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "b.json"
    args = _args(bench, "tabletop", "--skill", "grasp-oracle", "--trials", "1", "--workers", "1", "--quiet",
                 "--object", str(MESHES / "pill_bottle.stl"), "--mass", "0.12", "--json", str(out))
    assert bench.run(args) == 0
    data = json.loads(out.read_text())
    (t,) = data["per_trial"]
    assert t["metrics"]["target"] == "pill_bottle"


def test_object_options_need_a_grasp_scenario(tmp_path):
    with pytest.raises(ValueError, match="only grasp scenarios"):
        bench.run(_args(bench, "toss", "--object", str(MESHES / "pill_bottle.stl"), "--trials", "1"))
    with pytest.raises(ValueError, match="give them after an --object"):
        bench.run(_args(bench, "tabletop", "--mass", "0.1", "--trials", "1"))
