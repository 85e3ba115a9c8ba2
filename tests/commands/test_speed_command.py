"""``vismanip speed`` (issue 17): the per-stage CPU table and its JSON."""

import json

import pytest

from vismanip.cli import main
from vismanip.commands.speed import STAGES

pytestmark = pytest.mark.sim


def test_speed_splits_an_episode_into_its_stages(tmp_path, capsys):
    out = tmp_path / "speed.json"
    assert main(["speed", "--episodes", "1", "--warmup", "0", "--duration-s", "0.6", "--skill", "catch-mono",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for row in ("physics", "render", "noise", "detection", "estimation", "control", "CPU / simulated time"):
        assert row in text
    d = json.loads(out.read_text())
    assert d["command"].startswith("vismanip") and "commit" in d and d["seed"] == 0
    ep = d["episodes"][0]
    st = ep["stages_cpu_s"]
    assert set(st) == set(STAGES)
    # the stages partition the episode's CPU time; a camera-using skill spends on each of these
    assert sum(st.values()) == pytest.approx(ep["cpu_s"], rel=1e-6, abs=1e-6)
    assert all(st[k] > 0 for k in ("physics", "render", "noise", "detection", "control"))
    assert st["skill"] == 0.0  # catch-mono times its own stages: no unsplit "skill" row
    assert ep["cpu_over_sim"] == pytest.approx(ep["cpu_s"] / ep["sim_s"])
    assert d["goals"]["cpu_over_sim"]["goal"] == 0.5 and d["goals"]["compute_per_frame_ms"]["goal"] == 2.0
    fp = d["median"]["frame_period_ms"]
    assert set(fp) == {"total", "detection", "estimation", "planning", "control"}
    assert fp["detection"] > 0 and fp["total"] >= fp["detection"]


def test_speed_rejects_a_negative_warmup(capsys):
    assert main(["speed", "--episodes", "1", "--warmup", "-1"]) != 0
    assert "--warmup: expected a number of episodes >= 0" in capsys.readouterr().err
