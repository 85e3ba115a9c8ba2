"""The aerial-bar task kind in the lab: its trials, a short episode through the runner, the
world's command checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vismanip.bench.campaign import build_world, run_trial
from vismanip.bench.scenario import load_scenario
from vismanip.runtime import BaseCommand, JointCommand
from vismanip.tasks import get_task_kind

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def scenario():
    sc = load_scenario("aerial-bar")
    return dataclasses.replace(sc, task_options={**sc.task_options, "duration_s": 1.0})


def test_trials_start_behind_the_bar_facing_it(scenario):
    kind = get_task_kind("aerial-bar")
    for i in range(20):
        task = kind.sample(scenario, np.random.default_rng(i))
        d = -task.start_m[1]  # the bar lies along y at the origin
        assert 0.6 <= d <= 0.9 and abs(task.start_m[0]) <= 0.2 and 1.45 <= task.start_m[2] <= 1.6
        assert abs(task.yaw - np.pi / 2) <= np.radians(15.0) + 1e-12
        assert np.linalg.norm(task.wind.mean_force_n) <= 0.3 + 1e-12


def test_a_short_episode_runs_through_the_runner(scenario):
    world = build_world(scenario, 2)
    tr, ep = run_trial(scenario, "aerial-moments", 0, 2, world)
    assert not tr.success and tr.outcome == "NOT_LIFTED"  # 1 s is not enough to grasp
    assert ep.frames_delivered >= 25  # the onboard camera only: the skill names the cameras it uses
    assert 0.0 < tr.metrics["max_tilt_deg"] < 30.0 and tr.metrics["max_cog_offset_m"] > 0.0
    assert "series" not in tr.metrics and "series" in ep.metrics  # campaign files stay small
    assert tr.skill_report["phases"][0] == [0.0, "approach"] or tr.skill_report["phases"][0] == (0.0, "approach")
    with pytest.raises(ValueError, match="4 finite values"):
        world.command(JointCommand(qd=np.array([0.0, np.nan, 0.0, 0.0])))
    with pytest.raises(ValueError, match="finite"):
        world.command(JointCommand(base=BaseCommand(np.array([np.inf, 0.0, 0.0]))))
    with pytest.raises(ValueError, match="no torque"):
        world.command(JointCommand(torque=np.zeros(4)))
    world.close()


def test_the_aerial_lab_refuses_a_calibration_procedure(scenario):
    with pytest.raises(ValueError, match="no calibration procedure"):
        build_world(dataclasses.replace(scenario, calibration="procedure"))
