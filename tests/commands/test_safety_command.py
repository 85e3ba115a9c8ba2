"""``vismanip safety``: the safety campaign of random commands (issue 16)."""

from __future__ import annotations

import json

import pytest

from vismanip.bench.stress import COMMAND_KINDS, StressJob, summarise
from vismanip.cli import main

pytestmark = pytest.mark.sim


def test_motion_commands_never_bring_a_violation_to_the_arm():
    eps = StressJob(seed=3, duration_s=0.05, kinds=("velocity", "position", "trajectory", "empty")).run_here(range(6))
    s = summarise(list(eps))
    assert s["episodes"] == 6 and s["periods_clipped"] > 0  # the commands were beyond the limits ...
    assert s["violations_reaching_the_arm_total"] == 0 and s["safety_stops_total"] == 0  # ... and clipped before the arm
    assert not s["exceptions"]


def test_the_command_prints_and_writes_every_episode(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["safety", "--episodes", "4", "--duration-s", "0.05", "--seed", "1", "--quiet", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "violations reaching the arm" in text and "safety stops" in text
    d = json.loads(out.read_text())
    assert d["summary"]["episodes"] == 4 and d["kinds"] == list(COMMAND_KINDS)
    assert len(d["episodes_stopped_or_failed"]) == d["summary"]["safety_stops_total"] + len(d["summary"]["exceptions"])
    for e in d["episodes_stopped_or_failed"]:
        if e["stop"] is not None:  # a stop is explained: which check, when, what, under which command
            assert e["stop"]["check"] and e["stop"]["detail"] and e["stopped_under"] in COMMAND_KINDS


@pytest.mark.parametrize("argv, message", [
    (["--kinds", "nope"], "--kinds: expected some of velocity, position, trajectory, torque, empty, got nope"),
    (["--episodes", "0"], "--episodes: expected an integer >= 1, got 0"),
    (["--duration-s", "0"], "--duration-s: expected a duration > 0 s, got 0.0"),
])
def test_bad_arguments_are_named(argv, message, capsys):
    assert main(["safety", *argv]) == 2
    assert capsys.readouterr().err.startswith(f"vismanip safety: error: {message}")
