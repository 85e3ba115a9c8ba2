"""Trials across the link: the same outcomes as in one process; real time counts missed periods."""

import threading
import time
from multiprocessing import Pipe

import numpy as np
import pytest

from vismanip.bench.arm_server import LinkedSkill
from vismanip.bench.campaign import run_campaign
from vismanip.bench.link_trial import LinkOptions
from vismanip.link import (
    ArmLink,
    CommandMessage,
    LinkCodec,
    LinkEndpoint,
    SkillLink,
    StateMessage,
)
from vismanip.robot.models import get_robot
from vismanip.runtime import ArmState, JointCommand, SkillContext

pytestmark = pytest.mark.sim

FIELDS = ("success", "outcome", "reason", "error_m", "sim_s", "clipped_commands")


def test_a_signed_linked_catch_equals_the_in_process_one():
    """catch-mono on `standard`: the skill in this process, the arm in a spawned arm-server."""
    local = run_campaign("standard", "catch-mono", trials=1, seed=4, workers=1)
    linked = run_campaign("standard", "catch-mono", trials=1, seed=4, workers=1,
                          link=LinkOptions(sign=True, scenario_args=("standard",)))
    for a, b in zip(local.per_trial, linked.per_trial, strict=True):
        assert {f: getattr(a, f) for f in FIELDS} == {f: getattr(b, f) for f in FIELDS}
        assert a.skill_report["t_catch_s"] == b.skill_report["t_catch_s"]
    stats = linked.per_trial[0].link
    assert stats["mode"] == "lock-step" and stats["cycles"] > 100 and not stats["link_lost"]
    assert stats["stale_commands"] == 0 and stats["arm_endpoint"]["dropped_total"] == 0
    assert stats["arm_endpoint"]["accepted"] == stats["cycles"]
    summary = linked.as_dict()["link"]
    assert summary["signed"] and summary["transport"] == "udp"


def test_an_oracle_cannot_run_across_the_link():
    with pytest.raises(ValueError, match="ground truth"):
        run_campaign("standard", "oracle", trials=1, link=LinkOptions(scenario_args=("standard",)))


def _linked_skill(realtime: bool, period_s: float):
    server_conn, client_conn = Pipe()
    codec = LinkCodec()
    arm = ArmLink(LinkEndpoint(codec, CommandMessage), max_age_s=period_s)
    skill_end = LinkEndpoint(codec, StateMessage, peer=arm.endpoint.address, follow_sessions=True)
    arm.endpoint.peer = skill_end.address
    linked = LinkedSkill(server_conn, arm, "catch-mono", realtime=realtime, lockstep_timeout_s=1.0)
    robot = get_robot("panda")
    linked.reset(SkillContext(robot=robot, T_world_base=np.eye(4), control_period_s=period_s))
    assert client_conn.recv()[0] == "context"
    return linked, SkillLink(skill_end), client_conn


def _answer_after(skill: SkillLink, delay_s: float, stop: threading.Event):
    while not stop.is_set():
        st = skill.receive(0.05)
        if st is not None:
            time.sleep(delay_s)
            skill.answer(st, JointCommand(qd=np.full(len(st.state.q), 0.1)))


@pytest.mark.parametrize("delay_s, expect_missed", [(0.0, False), (0.06, True)])
def test_realtime_counts_missed_periods_and_holds_on_stale_commands(delay_s, expect_missed):
    period = 0.04  # long periods keep the test robust on a loaded machine
    linked, skill, _conn = _linked_skill(realtime=True, period_s=period)
    stop = threading.Event()
    thread = threading.Thread(target=_answer_after, args=(skill, delay_s, stop))
    thread.start()
    cmds = []
    t0 = time.monotonic()
    for k in range(10):
        cmds.append(linked.step(ArmState(k * period, np.zeros(7), np.zeros(7)), []))
    wall = time.monotonic() - t0
    stop.set()
    thread.join()
    stats = linked.link_stats()
    assert wall >= 9 * period * 0.95  # paced by the wall clock
    applied = sum(c.qd is not None for c in cmds)
    if expect_missed:  # every answer comes 1.5 periods late: missed, and too old to apply
        assert stats["missed_periods"] == 10 and applied == 0 and stats["stale_commands"] > 0
    else:
        assert stats["missed_periods"] <= 2 and applied >= 8


def test_lock_step_ends_the_episode_when_the_skill_stops_answering():
    linked, _, conn = _linked_skill(realtime=False, period_s=0.002)
    t0 = time.monotonic()
    cmd = linked.step(ArmState(0.0, np.zeros(7), np.zeros(7)), [])
    assert time.monotonic() - t0 >= 0.99  # it waited its lock-step timeout (1 s here)
    assert cmd.qd is None and cmd.q is None and linked.finished and linked.link_stats()["link_lost"]
    # a skill process that disappears (its lab channel closes) ends the episode at once
    linked, _, conn = _linked_skill(realtime=False, period_s=0.002)
    conn.close()
    t0 = time.monotonic()
    cmd = linked.step(ArmState(0.0, np.zeros(7), np.zeros(7)), [])
    assert time.monotonic() - t0 < 0.9 and linked.finished and linked.link_stats()["link_lost"]


def test_a_dead_arm_server_is_a_clear_error():
    from vismanip.bench.link_trial import ArmServerProcess, run_linked_trial

    server = ArmServerProcess(LinkOptions(scenario_args=("standard",)))
    try:
        server.proc.kill()
        server.proc.wait()
        with pytest.raises(RuntimeError, match="arm-server closed the lab channel during trial 0"):
            run_linked_trial(server, "hold", 0, 0)
    finally:
        server.close()
