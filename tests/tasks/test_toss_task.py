"""Scoring of the tossing task: entering through the opening, rim hits, misses, staying in."""

import math

import numpy as np
import pytest

from vismanip.bench.campaign import build_world
from vismanip.bench.scenario import load_scenario
from vismanip.tasks.toss import make_toss_task
from vismanip.runtime import JointCommand
from vismanip.sim.runner import run_episode

pytestmark = pytest.mark.sim


class Hold:
    """Holds the arm where it is (the test drops the ball by hand)."""

    name = "hold"
    uses_truth = False
    uses_cameras = False

    def reset(self, context):
        pass

    def step(self, state, frames):
        return JointCommand()

    def report(self):
        return {"cup_estimate_world": [0.803, 0.0, 0.12], "cup_vision_world": [0.803, 0.0, 0.125]}


@pytest.fixture(scope="module")
def lab():
    sc = load_scenario("toss")
    return sc, build_world(sc)


def _drop(lab, offset_xy, height=0.15, v=(0.0, 0.0, 0.0)):
    sc, world = lab
    task = make_toss_task(sc, np.array([0.8, 0.0]))
    reset = task.reset

    def reset_and_drop(w, rng):
        reset(w, rng)
        rim = task.rim_center
        w.set_ball_state(rim + np.array([offset_xy[0], offset_xy[1], height]), np.asarray(v, dtype=float))

    task.reset = reset_and_drop
    ep = run_episode(world, Hold(), task, rng=np.random.default_rng(0))
    return task, ep


def test_a_ball_dropped_through_the_opening_enters_and_stays(lab):
    task, ep = _drop(lab, (0.01, -0.005))
    assert ep.success and ep.reason == "in the cup"
    m = ep.metrics
    assert m["stayed_in"] is True
    assert m["landing_offset_m"] == pytest.approx([0.01, -0.005], abs=1e-3)
    assert m["landing_error_m"] == pytest.approx(math.hypot(0.01, 0.005), abs=1e-3)
    assert m["landing_kind"] == "rim-plane crossing"
    assert ep.ended_by == "settled in the cup"
    # the skill's report is scored against the true cup (3 mm off in x; the vision 5 mm high)
    assert m["cup_position_error_mm"] == pytest.approx(3.0, abs=0.01)
    assert m["vision_position_error_3d_mm"] == pytest.approx(math.hypot(3.0, 5.0), abs=0.01)


def test_a_ball_on_the_rim_is_a_rim_hit_not_an_entry(lab):
    r = 0.045  # the rim's radius: the ball's centre above the rim wall
    task, ep = _drop(lab, (r + 0.002, 0.0))
    assert not ep.success
    assert ep.reason == "hit the rim"
    assert ep.metrics["touched_before_crossing"] == "cup"
    # it came down where it touched the rim, not where it went after the bounce
    assert ep.metrics["landing_kind"] == "first rim contact"
    assert ep.metrics["landing_offset_m"] == pytest.approx([r + 0.002, 0.0], abs=1e-3)


def test_a_ball_inside_the_rim_circle_but_too_close_to_it_does_not_count(lab):
    # its centre crosses the rim plane 30 mm from the axis: within the rim circle, but not
    # within rim radius - ball radius (25 mm), so it touches the rim on the way in
    task, ep = _drop(lab, (0.0, 0.030))
    assert not ep.success and ep.reason == "hit the rim"
    assert ep.metrics["touched_before_crossing"] == "cup"
    assert ep.metrics["landing_error_m"] == pytest.approx(0.030, abs=1e-3)


def test_a_ball_that_lands_beyond_the_cup_is_long(lab):
    task, ep = _drop(lab, (0.12, 0.0))  # 12 cm further from the base than the cup
    assert not ep.success and ep.reason == "long"
    assert ep.metrics["landing_along_m"] == pytest.approx(0.12, abs=2e-3)
    assert ep.metrics["stayed_in"] is False
    assert ep.ended_by == "floor"
    task, ep = _drop(lab, (-0.12, 0.0))
    assert ep.reason == "short"
