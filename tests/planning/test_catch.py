"""Catch-point selection (planning.catch): the grouped inputs of replan_catch, full and local search."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.planning.catch import CatchArm, CatchPlannerConfig, JointReference, PredictedPath, ReplanSearch, plan_catch, replan_catch
from vismanip.robot.kinematics import fk
from vismanip.robot.models import get_robot
from vismanip.spatial import angle_between

SPEC = get_robot("panda")
Q0 = np.array([-0.208, -0.531, 0.267, -2.146, -0.146, 1.065, 0.136])  # the standard scenario's ready pose
# the standard scenario's cup: its opening ahead of the flange, the axis turned 135 degrees about y
_C = np.sqrt(0.5)
T_EE_TOOL = np.array([[-_C, 0.0, _C, 0.12485281374238572], [0.0, 1.0, 0.0, 0.0], [-_C, 0.0, -_C, -0.04485281374238569], [0.0, 0.0, 0.0, 1.0]])
ARM = CatchArm(SPEC, T_EE_TOOL)
G = np.array([0.0, 0.0, -9.81])


def _throw(t_hit=0.7):
    """A drag-free throw from 3 m in front of the cup's opening into it after ``t_hit`` s."""
    T = fk(SPEC, Q0) @ T_EE_TOOL
    target = T[:3, 3] + [0.05, 0.05, 0.05]
    p0 = target + 3.0 * T[:3, 2]
    v0 = (target - p0 - 0.5 * G * t_hit**2) / t_hit

    def path(t):
        t = np.asarray(t, dtype=float)[:, None]
        return p0 + v0 * t + 0.5 * G * t**2, v0 + G * t

    return path


def _at_rest(t_s=0.0):
    return JointReference(t_s=t_s, q=Q0, qd=np.zeros(7), qdd=np.zeros(7))


@pytest.fixture(scope="module")
def first_plan():
    return replan_catch(ARM, _at_rest(), PredictedPath(_throw(), horizon_s=1.0))


def test_full_search_finds_a_catch_on_the_path(first_plan):
    plan, cfg = first_plan, CatchPlannerConfig()
    assert plan.success and plan.reason == "ok"
    assert 0.05 <= plan.t_catch_s <= 1.0 and plan.slack_s >= cfg.min_slack_s
    P, V = _throw()(np.array([plan.t_catch_s]))
    np.testing.assert_allclose(plan.p_catch, P[0])
    np.testing.assert_allclose(plan.v_ball, V[0])
    assert angle_between(plan.z_catch, -V[0]) <= cfg.max_axis_tilt_rad + 1e-9  # cup axis against the ball
    np.testing.assert_allclose((fk(SPEC, plan.q) @ T_EE_TOOL)[:3, 3], plan.p_catch, atol=1e-3)


def test_replan_keeps_the_catch_time_when_it_stays_feasible(first_plan):
    again = replan_catch(ARM, _at_rest(0.01), PredictedPath(_throw(), horizon_s=1.0), previous=first_plan)
    assert again.success and again.t_catch_s == first_plan.t_catch_s
    assert again.candidates == 1  # the same time, tried first: no search


def test_late_replan_does_not_search_again(first_plan):
    # 0.1 s before a catch the arm cannot reach any more, the full search is skipped
    late = _at_rest(first_plan.t_catch_s - 0.1)
    far = JointReference(t_s=late.t_s, q=Q0 + 0.5, qd=np.zeros(7), qdd=np.zeros(7))
    out = replan_catch(ARM, far, PredictedPath(_throw(), horizon_s=1.0), previous=first_plan, search=ReplanSearch(late_s=0.25))
    assert not out.success and out.reason.startswith("unreachable")


def test_no_candidate_gives_a_reason():
    times = np.array([0.5, 0.6])
    P, V = np.full((2, 3), 5.0), np.ones((2, 3))  # far outside the reach sphere
    out = plan_catch(ARM, _at_rest(), times, P, V)
    assert not out.success and out.reason == "unreachable: ball never enters the reach sphere" and out.candidates == 0
