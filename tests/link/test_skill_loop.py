"""SkillLoop: a skill with a live camera and an arm across the link (the example's toy arm)."""

import importlib.util
import pathlib
import threading
import time

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.link import ArmLink, CommandMessage, LinkCodec, LinkEndpoint, SkillLink, StateMessage
from vismanip.link.skill_loop import SkillLoop
from vismanip.robot.models import get_robot
from vismanip.runtime import Frame, JointCommand, SkillContext

EXAMPLE = pathlib.Path(__file__).parents[2] / "examples" / "arm_side.py"


def _toy_arm_module():
    spec = importlib.util.spec_from_file_location("arm_side_example", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class RecordingSkill:
    name = "recording"
    uses_truth = False

    def reset(self, context):
        self.frames, self.states = [], []

    def step(self, state, frames):
        self.states.append(state)
        self.frames.extend(frames)
        return JointCommand(qd=np.full(len(state.q), 0.1))

    def report(self):
        return {"frames": len(self.frames)}


def _live_camera(n: int, rate_hz: float):
    """A camera that stamps frames with this computer's monotonic clock, as a USB camera does."""
    cam = PinholeCamera.from_fovy(64, 48, 60.0)
    for i in range(n):
        time.sleep(1.0 / rate_hz)
        t = time.monotonic()
        yield Frame("usb", i, t, t, np.zeros((48, 64, 3), np.uint8), None, cam)


def test_a_skill_drives_the_toy_arm_with_live_frames_on_the_arms_clock():
    ex = _toy_arm_module()
    codec = LinkCodec(b"0123456789abcdef0123")
    arm_end = LinkEndpoint(codec, CommandMessage)
    skill_link = SkillLink(LinkEndpoint(codec, StateMessage, peer=arm_end.address, follow_sessions=True), max_age_s=0.05)
    arm_end.peer = skill_link.endpoint.address
    arm = ex.ToyArm(np.zeros(7), np.full(7, -2.0), np.full(7, 2.0), np.full(7, 1.0))
    period, cycles = 0.01, 100
    arm_thread = threading.Thread(target=ex.serve, args=(arm, ArmLink(arm_end, max_age_s=0.05), period, cycles))
    skill = RecordingSkill()
    ctx = SkillContext(robot=get_robot("panda"), T_world_base=np.eye(4), control_period_s=period)
    loop = SkillLoop(skill, ctx, skill_link, sources=[_live_camera(20, 30.0)])
    arm_thread.start()
    result = loop.run(idle_timeout_s=0.3)
    arm_thread.join()
    assert result.stopped_by == "no state from the arm"
    assert result.cycles >= 0.8 * cycles and result.frames_delivered == {"usb": 20}
    assert [f.index for f in skill.frames] == list(range(20))
    # frames re-stamped into the arm's clock: between the first and last state times (the arm
    # started its clock at 0), to within a few control periods
    t_states = [s.t_s for s in skill.states]
    for f in skill.frames:
        assert t_states[0] - 3 * period <= f.t_capture_s <= t_states[-1] + 3 * period
    q, _ = arm.read()
    assert np.all(q > 0.05)  # moved at 0.1 rad/s for most of the second
    assert result.report == {"frames": 20}


def test_skill_loop_checks_its_clock_option():
    with pytest.raises(ValueError, match="frame_clock"):
        SkillLoop(RecordingSkill(), None, None, frame_clock="gps")
