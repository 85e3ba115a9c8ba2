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


def test_grasp_oracle_episode_with_video(tmp_path, capsys):
    out = tmp_path / "g"
    assert grasp.run(_args(grasp, "--skill", "grasp-oracle", "--trial", "2", "--out", str(out))) == 0
    data = json.loads((out / "result.json").read_text())
    ep = data["episode"]
    assert ep["success"], ep["reason"]
    assert ep["metrics"]["lift_max_m"] >= 0.1
    assert (out / "episode.mp4").stat().st_size > 10_000
    assert "lifted, held and shaken" in capsys.readouterr().out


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
