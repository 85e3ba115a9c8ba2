"""Adding a task kind: one class (here in this file; in a package, one module) and one registry line.

The example kind "hold-still" uses the standard catching lab: the ball is parked out of the
way, and the episode succeeds when the tool has stayed within 5 mm of where it started. It is
the template docs/DESIGN.md shows.
"""

from __future__ import annotations

import dataclasses
from importlib.metadata import EntryPoint

import numpy as np
import pytest

import vismanip.tasks as tasks
from vismanip.bench.campaign import run_campaign
from vismanip.bench.scenario import load_scenario
from vismanip.errors import ConfigError
from vismanip.tasks import OutcomeKind, TaskKind, TaskOutcome, get_task_kind, register_task_kind
from vismanip.tasks.catch import CatchKind


@dataclasses.dataclass(frozen=True)
class StillOptions:
    duration_s: float = 0.2
    tolerance_m: float = 0.005


class StillOutcome(OutcomeKind):
    STILL = "held still"
    MOVED = "moved {detail} mm"


class HoldStillTask:
    """The episode task the runner drives: reset, after_step, outcome, as_dict."""

    def __init__(self, options: StillOptions) -> None:
        self.options = options
        self.duration_s = options.duration_s
        self.ended_by = "time"

    def reset(self, world, rng) -> None:
        world.set_ball_state((5.0, 5.0, 0.5), (0.0, 0.0, 0.0))
        self.start = world.T_world_tool()[:3, 3].copy()
        self.worst = 0.0

    def after_step(self, world) -> bool:
        self.worst = max(self.worst, float(np.linalg.norm(world.T_world_tool()[:3, 3] - self.start)))
        return False

    def outcome(self, world, skill_report) -> TaskOutcome:
        metrics = {"tool_drift_m": self.worst}
        if self.worst <= self.options.tolerance_m:
            return TaskOutcome(success=True, kind=StillOutcome.STILL, metrics=metrics)
        return TaskOutcome(success=False, kind=StillOutcome.MOVED, detail=f"{self.worst * 1e3:.1f}", metrics=metrics)

    def as_dict(self) -> dict:
        return {"kind": "hold-still"}


class HoldStillKind(TaskKind):
    name = "hold-still"
    options_type = StillOptions
    error_metric = "tool_drift_m"
    error_label = "tool drift"

    def sample(self, scenario, rng) -> HoldStillTask:
        return HoldStillTask(self.options(scenario))


@pytest.fixture
def hold_still_registered():
    register_task_kind("hold-still", HoldStillKind)  # the "one registry line"
    yield
    tasks._registered.pop("hold-still", None)
    tasks._instances.pop("hold-still", None)


@pytest.mark.sim
def test_a_new_kind_runs_a_campaign(hold_still_registered):
    scenario = dataclasses.replace(load_scenario("standard"), task="hold-still", task_options={"duration_s": 0.1})
    res = run_campaign(scenario, "hold", trials=2, seed=0).as_dict()
    assert res["successes"] == 2 and res["reasons"] == {"held still": 2}
    assert res["error_metric"] == "tool_drift_m" and res["error_label"] == "tool drift"
    assert all(t["outcome"] == "STILL" and t["error_m"] < 0.005 for t in res["per_trial"])


def test_a_kind_registered_at_run_time_reaches_the_worker_processes():
    register_task_kind("catch-copy", "vismanip.tasks.catch:CatchKind")
    try:
        scenario = dataclasses.replace(load_scenario("standard"), task="catch-copy")
        two = run_campaign(scenario, "oracle", trials=2, seed=3, workers=2)
        one = run_campaign(load_scenario("standard"), "oracle", trials=2, seed=3)
        assert [t.reason for t in two.per_trial] == [t.reason for t in one.per_trial]
        assert [t.error_m for t in two.per_trial] == [t.error_m for t in one.per_trial]
    finally:
        tasks._registered.pop("catch-copy", None)
        tasks._instances.pop("catch-copy", None)


def test_the_outcome_says_how_far_it_moved():
    out = TaskOutcome(success=False, kind=StillOutcome.MOVED, detail="7.5")
    assert out.reason == "moved 7.5 mm"


def test_an_unknown_kind_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"task: expected one of \['aerial-bar', 'catch', 'grasp', 'intercept', 'stereo-catch', 'toss'"):
        get_task_kind("no-such-kind")
    with pytest.raises(ConfigError, match="task: expected one of"):
        dataclasses.replace(load_scenario("standard"), task="no-such-kind")


def test_options_of_a_kind_are_validated(hold_still_registered):
    scenario = dataclasses.replace(load_scenario("standard"), task="hold-still", task_options={"duraton_s": 1.0})
    with pytest.raises(ConfigError, match="duraton_s"):
        get_task_kind("hold-still").options(scenario)


def test_a_kind_from_an_entry_point(monkeypatch):
    """A user's package declares ``[project.entry-points."vismanip.tasks"]``."""
    ep = EntryPoint(name="catch-again", value="vismanip.tasks.catch:CatchKind", group=tasks.ENTRY_POINT_GROUP)
    monkeypatch.setattr(tasks, "entry_points", lambda group: [ep] if group == tasks.ENTRY_POINT_GROUP else [])
    assert "catch-again" in tasks.task_kind_names()
    assert isinstance(get_task_kind("catch-again"), CatchKind)
    tasks._instances.pop("catch-again", None)


def test_a_registry_entry_that_is_no_task_kind():
    register_task_kind("not-a-kind", "vismanip.tasks.catch:CatchTask")
    try:
        with pytest.raises(ConfigError, match="is not a TaskKind subclass"):
            get_task_kind("not-a-kind")
    finally:
        tasks._registered.pop("not-a-kind", None)


def test_every_shipped_kind_is_a_task_kind():
    for name in tasks.TASK_KINDS:
        kind = get_task_kind(name)
        assert isinstance(kind, TaskKind) and kind.name == name
