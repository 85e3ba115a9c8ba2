"""The README's arm-side example (examples/arm_side.py) against a skill side on this machine."""

import importlib.util
import pathlib
import threading

import numpy as np

from vismanip.link import (
    ArmLink,
    CommandMessage,
    LinkCodec,
    LinkEndpoint,
    SkillLink,
    StateMessage,
)
from vismanip.runtime import JointCommand

EXAMPLE = pathlib.Path(__file__).parents[2] / "examples" / "arm_side.py"
KEY = b"the cell's shared key, 32 bytes!"


def _example():
    spec = importlib.util.spec_from_file_location("arm_side_example", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_example_arm_follows_fresh_commands_and_brakes_without_them():
    ex = _example()
    codec = LinkCodec(KEY)
    arm_end = LinkEndpoint(codec, CommandMessage)
    skill = SkillLink(LinkEndpoint(codec, StateMessage, peer=arm_end.address, follow_sessions=True), max_age_s=0.05)
    arm_end.peer = skill.endpoint.address
    arm = ex.ToyArm(np.zeros(2), np.full(2, -1.0), np.full(2, 1.0), np.full(2, 0.5))
    answered = []

    def skill_side():  # answers the first 30 periods with 0.2 rad/s and 9 rad/s (beyond the limit), then goes quiet
        while len(answered) < 30:
            st = skill.receive(1.0)
            if st is None:
                return
            skill.answer(st, JointCommand(qd=np.array([0.2, 9.0])))
            answered.append(st.cycle)

    thread = threading.Thread(target=skill_side)
    thread.start()
    period = 0.02
    ex.serve(arm, ArmLink(arm_end, max_age_s=0.05), period, cycles=50)
    thread.join()
    assert len(answered) == 30
    q, qd = arm.read()
    assert np.all(qd == 0.0)  # braked at the end: no fresh command
    # the 20 quiet periods, less the two in which the last command is still within its 50 ms (more
    # if an answer came late on a loaded machine)
    assert 18 <= arm.braked <= 25
    assert abs(q[0] - 0.2 * period * (50 - arm.braked)) < 1e-9  # moved only on applied commands
    assert abs(q[1] - 0.5 * period * (50 - arm.braked)) < 1e-9  # at its speed limit, not 9 rad/s
