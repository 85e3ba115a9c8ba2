"""``vismanip aerial``: one (short) recorded episode with its video, plots and JSON."""

import argparse
import json

import pytest

from vismanip.commands import aerial

pytestmark = pytest.mark.sim


def _args(*argv):
    p = argparse.ArgumentParser()
    aerial.register(p)
    return p.parse_args(list(argv))


def test_a_short_aerial_episode_writes_its_video_plots_and_json(tmp_path, capsys):
    scenario = tmp_path / "short.toml"
    scenario.write_text('extends = "aerial-bar"\nname = "aerial-short"\n[task_options]\nduration_s = 1.0\n')
    out = tmp_path / "a"
    assert aerial.run(_args("--scenario", str(scenario), "--out", str(out), "--seed", "2")) == 0
    data = json.loads((out / "result.json").read_text())
    assert data["skill"] == "aerial-moments" and not data["episode"]["success"]
    errors = data["episode"]["skill_report"]["task_errors"]
    assert len(errors["t_s"]) >= 25 and {"moments_error", "points_error", "cog_offset_m"} <= set(errors)
    for name in ("episode.mp4", "task_errors.png", "attitude.png"):
        assert (out / name).stat().st_size > 1000, name
    assert "vismanip aerial" in capsys.readouterr().out


def test_the_aerial_command_refuses_another_kind_of_scenario(tmp_path):
    with pytest.raises(ValueError, match="not an aerial-bar scenario"):
        aerial.run(_args("--scenario", "standard", "--out", str(tmp_path / "x")))
