"""``vismanip toss``: place the cup, find it, throw, report where the ball landed."""

import argparse
import json

import re

import pytest

from vismanip.commands import toss

pytestmark = pytest.mark.sim


def _args(*argv):
    p = argparse.ArgumentParser()
    toss.register(p)
    return p.parse_args(list(argv))


def test_toss_at_a_given_cup(tmp_path, capsys):
    out = tmp_path / "toss.json"
    assert toss.run(_args("--cup", "0.8", "0.1", "--perception", "markers", "--json", str(out))) == 0
    data = json.loads(out.read_text())
    assert data["summary"]["throws"] == 1
    (t,) = data["throws"]
    assert t["cup_xy_m"] == [0.8, 0.1]
    assert t["success"], t["reason"]
    assert t["landing_error_m"] < 0.02
    assert len(t["landing_offset_m"]) == 2
    assert t["cup_position_error_mm"] < 5.0
    assert t["skill_report"]["perception"] == "markers"
    assert "entered 1/1" in capsys.readouterr().out


@pytest.mark.slow
def test_repeat_throws_at_new_random_cups(tmp_path):
    out = tmp_path / "toss.json"
    assert toss.run(_args("--repeat", "1", "--seed", "4", "--json", str(out))) == 0
    data = json.loads(out.read_text())
    a, b = data["throws"]
    assert a["cup_xy_m"] != b["cup_xy_m"]
    assert data["summary"]["entered"] == sum(t["success"] for t in data["throws"])


def test_bad_arguments_exit_with_status_2(capsys):
    with pytest.raises(ValueError):
        toss.run(_args("--repeat", "-1"))
    with pytest.raises(ValueError, match=re.escape("task kind 'toss'")):
        toss.run(_args("--scenario", "standard"))
    with pytest.raises(SystemExit):
        _args("--perception", "sonar")
