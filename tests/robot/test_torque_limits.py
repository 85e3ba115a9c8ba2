"""robot.limits.TorqueLimitStage: torque commands pass a limit stage and are counted (issue 16)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.robot.limits import ClipCounts, TorqueLimitStage
from vismanip.robot.models import get_robot

OMX = get_robot("openmanipulator-x")


def _stage(**kw):
    counts = ClipCounts()
    return TorqueLimitStage(OMX, counts, **kw), counts


def test_the_xm430_torque_speed_line():
    st, _ = _stage()
    assert np.all(OMX.torque_max == 4.1) and np.all(OMX.no_load_speed == 4.8)
    lo, hi = st.motor_bounds(np.array([0.0, 2.4, -2.4, 6.0]))
    np.testing.assert_allclose(hi, [4.1, 2.05, 4.1, 0.0])  # driving along the motion: the line
    np.testing.assert_allclose(lo, [-4.1, -4.1, -2.05, -4.1])  # braking: the stall torque
    flat, _ = _stage(torque_speed_line=False)
    lo, hi = flat.motor_bounds(np.array([0.0, 2.4, -2.4, 6.0]))
    np.testing.assert_allclose(hi, 4.1)
    np.testing.assert_allclose(lo, -4.1)
    assert np.all(get_robot("panda").no_load_speed == np.inf)  # the Panda: 87 / 12 N m up to its speed limits


def test_motor_clips_are_counted_and_a_command_within_the_motors_passes():
    st, counts = _stage()
    out = st.limit(np.array([1.0, 3.0, -1.0, 0.0]), np.array([0.0, 2.4, 0.0, 0.0]))
    np.testing.assert_allclose(out, [1.0, 2.05, -1.0, 0.0])
    assert counts.torque == 1 and counts.periods_clipped == 1 and counts.periods == 1
    st.limit(np.array([0.5, 0.5, 0.5, 0.5]), np.zeros(4))
    assert counts.periods_clipped == 1 and counts.periods == 2


def test_bad_torque_commands_are_named():
    st, _ = _stage()
    with pytest.raises(ValueError, match="torque command must give 4 finite values"):
        st.limit(np.array([0.0, np.nan, 0.0, 0.0]), np.zeros(4))
    with pytest.raises(ValueError, match="torque command must give 4 finite values"):
        st.limit(np.zeros(3), np.zeros(4))


@pytest.mark.sim
def test_a_torque_beyond_the_motor_is_clipped_and_counted_in_the_lab():
    from vismanip.runtime import JointCommand
    from vismanip.sim.scene import SceneParts
    from vismanip.sim.world import World

    world = World(SceneParts(robot=OMX, ball=None))
    world.reset(OMX.q_home)
    for _ in range(4):
        world.command(JointCommand(torque=np.array([6.0, 0.0, 0.0, 0.0])))
        for _ in range(world.steps_per_control):
            world.step()
    assert world.command_counts.torque >= 4 and world.command_counts.periods_clipped >= 4
    assert world.data.ctrl[world._act[0]] == pytest.approx(4.1)
