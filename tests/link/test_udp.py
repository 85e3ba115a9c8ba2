"""The UDP endpoint and the two ends of the link: drops counted, replays and stale commands refused."""

import socket
import threading
import time

import numpy as np
import pytest

from vismanip.link import (
    ArmLink,
    CommandMessage,
    DropReason,
    LinkCodec,
    LinkEndpoint,
    SkillLink,
    StateMessage,
)
from vismanip.runtime import ArmState, JointCommand

KEY = b"shared key of the cell 0123456789"


def _pair(key=None, max_age_s=0.02):
    codec = LinkCodec(key)
    arm_end = LinkEndpoint(codec, CommandMessage)
    skill_end = LinkEndpoint(codec, StateMessage, peer=arm_end.address, follow_sessions=True)
    arm_end.peer = skill_end.address
    arm, skill = ArmLink(arm_end, max_age_s=max_age_s), SkillLink(skill_end, max_age_s=max_age_s)
    arm.new_session()
    return arm, skill


def _state(t=0.1):
    return ArmState(t, np.zeros(7), np.zeros(7))


def _raw_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def test_endpoints_bind_to_loopback_by_default():
    arm, skill = _pair()
    assert arm.endpoint.address[0] == "127.0.0.1" and skill.endpoint.address[0] == "127.0.0.1"
    with pytest.raises(ValueError, match="port"):
        LinkEndpoint(LinkCodec(), StateMessage, port=70000)


def test_a_period_round_trip():
    arm, skill = _pair(KEY)
    sent = arm.publish(_state(), cycle=0)
    got = skill.receive(1.0)
    assert got.seq == sent.seq and got.cycle == 0
    skill.answer(got, JointCommand(qd=np.ones(7)))
    cmd = arm.admit(arm.wait_command(sent, 1.0), t_now_s=0.1)
    np.testing.assert_array_equal(cmd.qd, np.ones(7))
    assert arm.counters.accepted == 1 and arm.counters.dropped_total == 0


def test_every_bad_packet_kind_is_dropped_and_counted():
    arm, skill = _pair()
    raw = _raw_socket()
    to = skill.endpoint.address
    good = LinkCodec().encode(StateMessage(arm.session, 1, 0.0, 0, _state()))
    arm_socket_packets = [good + b"\x00" * 3000, good[:-5], good + b"x", b"\xc1\xc1", b"",
                          good.replace(b"\x01", b"\x07", 1)]  # oversized, truncated, trailing, garbage, empty, version
    for p in arm_socket_packets:
        arm.endpoint.sock.sendto(p, to)
    raw.sendto(good, to)  # from a stranger's address
    time.sleep(0.05)
    assert skill.receive(0.2) is None
    d = skill.counters.dropped
    assert d.get("oversized") == 1 and d.get("truncated", 0) + d.get("malformed", 0) + d.get("bad_version", 0) == 5
    assert d.get("unknown_peer") == 1 and skill.counters.received == 7
    # the same valid packet is then accepted once, and its replay dropped
    arm.endpoint.sock.sendto(good, to)
    arm.endpoint.sock.sendto(good, to)
    assert skill.receive(0.5).seq == 1
    assert skill.receive(0.1) is None and skill.counters.dropped["replayed"] == 1
    raw.close()


def test_out_of_order_wrong_kind_and_wrong_session_are_dropped():
    arm, skill = _pair()
    codec = LinkCodec()
    to = skill.endpoint.address
    send = lambda msg: arm.endpoint.sock.sendto(codec.encode(msg), to)
    send(StateMessage(arm.session, 5, 0.0, 0, _state()))
    send(StateMessage(arm.session, 3, 0.0, 0, _state()))  # older, never seen: out of order
    send(CommandMessage(arm.session, 6, 0.0, 1, 0.0, 0.02, JointCommand()))  # a command to the skill
    time.sleep(0.05)
    assert skill.receive(0.2).seq == 5 and skill.receive(0.1) is None
    assert skill.counters.dropped == {"out_of_order": 1, "wrong_kind": 1}
    # the arm starts a new episode: the skill follows it, and never goes back to the old one
    old = arm.session
    arm.new_session()
    arm.publish(_state(), 0)
    assert skill.receive(0.5).session == arm.session
    send(StateMessage(old, 99, 0.0, 0, _state()))
    assert skill.receive(0.1) is None and skill.counters.dropped["wrong_session"] == 1
    # the arm side takes only its own session
    skill.endpoint.send(CommandMessage(old, 50, 0.0, 1, 0.0, 0.02, JointCommand()))
    assert arm.endpoint.receive(0.2) is None and arm.counters.dropped["wrong_session"] == 1


def test_with_hmac_forged_and_replayed_commands_are_rejected():
    arm, skill = _pair(KEY)
    state = arm.publish(_state(), 0)
    got = skill.receive(1.0)
    answer = LinkCodec(KEY).encode(CommandMessage(arm.session, 1, 0.0, got.seq, 0.1, 0.02, JointCommand(qd=np.ones(7))))
    to = arm.endpoint.address
    forged = LinkCodec(b"a forger's guessed key 000").encode(
        CommandMessage(arm.session, 2, 0.0, got.seq, 0.1, 0.02, JointCommand(qd=np.full(7, 9.0))))
    unsigned = LinkCodec().encode(CommandMessage(arm.session, 3, 0.0, got.seq, 0.1, 0.02, JointCommand(qd=np.full(7, 9.0))))
    for p in (forged, unsigned, answer, answer):  # forged, unsigned, the real one, its replay
        skill.endpoint.sock.sendto(p, to)
    cmd = arm.wait_command(state, 1.0)
    np.testing.assert_array_equal(cmd.command.qd, np.ones(7))
    assert arm.endpoint.receive(0.1) is None
    assert arm.counters.dropped == {"bad_mac": 2, "replayed": 1}


def test_a_stale_command_is_not_applied_and_counted():
    arm, skill = _pair(max_age_s=0.02)
    state = arm.publish(_state(t=1.0), 0)
    skill.answer(skill.receive(1.0), JointCommand(qd=np.ones(7)))
    msg = arm.wait_command(state, 1.0)
    assert arm.admit(msg, t_now_s=1.015) is not None  # 15 ms old: within 20 ms
    assert arm.admit(msg, t_now_s=1.03) is None  # 30 ms old: the arm holds
    assert arm.stale_commands == 1 and arm.counters.dropped["stale"] == 1
    # the skill's own, shorter limit wins
    short = CommandMessage(msg.session, 99, 0.0, msg.state_seq, 1.0, 0.005, msg.command)
    assert arm.admit(short, t_now_s=1.01) is None and arm.stale_commands == 2
    assert arm.admit(None, 1.0) is None


def test_lock_step_resends_a_state_whose_answer_is_lost():
    arm, skill = _pair()
    seen = []

    def skill_side():  # loses its first answer (never sent), answers the re-sent state
        while len(seen) < 2:
            got = skill.receive(2.0)
            if got is None:
                return
            seen.append(got)
            if len(seen) == 2:
                skill.answer(got, JointCommand(qd=np.ones(7)))

    thread = threading.Thread(target=skill_side)
    thread.start()
    state = arm.publish(_state(), 0)
    answer = arm.wait_command(state, 3.0, resend_s=0.1)
    thread.join()
    assert [m.cycle for m in seen] == [0, 0] and seen[1].seq > seen[0].seq  # the same period, a new seq
    assert answer is not None and answer.state_seq == seen[1].seq


def test_role_arguments_are_checked():
    codec = LinkCodec()
    with pytest.raises(ValueError, match="accept CommandMessage"):
        ArmLink(LinkEndpoint(codec, StateMessage))
    with pytest.raises(ValueError, match="accept StateMessage"):
        SkillLink(LinkEndpoint(codec, CommandMessage))
    with pytest.raises(ValueError, match="max_age_s"):
        ArmLink(LinkEndpoint(codec, CommandMessage), max_age_s=-1.0)
    with pytest.raises(ValueError, match="no peer"):
        LinkEndpoint(codec, CommandMessage).send(CommandMessage(1, 1, 0.0, 1, 0.0, 0.0, JointCommand()))


def test_drop_reasons_are_all_named():
    assert {r.value for r in DropReason} >= {"oversized", "truncated", "malformed", "bad_version", "bad_mac", "invalid",
                                             "replayed", "out_of_order", "stale", "wrong_session"}
