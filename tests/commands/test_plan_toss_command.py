"""``vismanip plan-toss``: run() on a few random cups, JSON output, errors on bad input."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from vismanip.commands import plan_toss


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    plan_toss.register(parser)
    return parser.parse_args(list(argv))


def test_plan_toss_writes_json(tmp_path, capsys):
    out = tmp_path / "plans.json"
    rc = plan_toss.run(_args("--trials", "3", "--seed", "1", "--beyond-min-m", "0.3", "--track", "--json", str(out)))
    assert rc == 0
    text = capsys.readouterr().out
    assert "drag-free" in text and "drag-aware" in text and "LQR tracking" in text
    data = json.loads(out.read_text())
    s = data["summary"]
    assert s["trials"] == 3 and len(data["cups"]) == 3
    assert s["drag_aware_plans"] == 3 and s["drag_aware_entered"] == 3
    assert s["drag_free_entered_with_drag"] == 0  # 0.3-0.6 m beyond the reach the drag-free throw falls short
    assert s["drag_free_miss_along_m"]["max"] < -0.03
    assert s["tracked"]["entered"] == 3
    assert s["tracked"]["release_velocity_error_m_s"]["max"] < 0.02
    for c in data["cups"]:
        assert 0.3 <= c["beyond_reach_m"] <= 0.6
        assert c["drag_aware"]["t_gripper_open_s"] < c["drag_aware"]["t_release_s"]


def test_bad_arguments(capsys):
    with pytest.raises(ValueError, match=re.escape("--trials")):
        plan_toss.run(_args("--trials", "0"))
    with pytest.raises(ValueError, match=re.escape("--beyond-min-m")):
        plan_toss.run(_args("--beyond-min-m", "0.5", "--beyond-max-m", "0.2"))
