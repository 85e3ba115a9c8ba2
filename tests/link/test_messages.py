"""The link's wire format: round trips, every bad-packet kind, HMAC, and a fuzzed decoder."""

import hashlib
import hmac

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vismanip.link.messages import (
    MAC_BYTES,
    MAX_JOINTS,
    PROTOCOL_VERSION,
    CommandMessage,
    DropReason,
    LinkCodec,
    PacketError,
    StateMessage,
)
from vismanip.runtime import ArmState, HandState, JointCommand

KEY = b"k" * 32


def _state(**kw) -> StateMessage:
    s = ArmState(0.25, np.linspace(-1, 1, 7), np.full(7, 0.1), gripper=0.5, hand=HandState(0.04, 12.5, True, True))
    return StateMessage(**{"session": 2**64 - 1, "seq": 3, "stamp_s": 12.0, "cycle": 5, "state": s, "frames_sent": 9, **kw})


def _command(**kw) -> CommandMessage:
    c = JointCommand(qd=np.arange(7) * 0.1, q=np.ones(7), gripper=1.0, torque=None, grip_force_n=30.0)
    return CommandMessage(**{"session": 11, "seq": 4, "stamp_s": 1.0, "state_seq": 3, "state_t_s": 0.25,
                             "max_age_s": 0.02, "command": c, "finished": True, **kw})


def _reason(codec: LinkCodec, data: bytes) -> DropReason:
    with pytest.raises(PacketError) as info:
        codec.decode(data)
    return info.value.reason


@pytest.mark.parametrize("key", [None, KEY])
def test_state_and_command_round_trip_exactly(key):
    codec = LinkCodec(key)
    s = codec.decode(codec.encode(_state()))
    assert (s.session, s.seq, s.cycle, s.frames_sent) == (2**64 - 1, 3, 5, 9)
    np.testing.assert_array_equal(s.state.q, np.linspace(-1, 1, 7))  # float64 on the wire: bit-exact
    assert s.state.hand == HandState(0.04, 12.5, True, True) and s.state.gripper == 0.5
    c = codec.decode(codec.encode(_command()))
    np.testing.assert_array_equal(c.command.qd, np.arange(7) * 0.1)
    assert c.command.torque is None and c.command.grip_force_n == 30.0 and c.finished and c.max_age_s == 0.02


def _envelope(body=None, kind="state", version=PROTOCOL_VERSION, magic="vmlk", session=1, seq=1):
    if body is None:
        body = {"cycle": 0, "t": 0.0, "q": [0.0], "qd": [0.0], "gripper": None, "hand": None, "frames": 0}
    return msgpack.packb([magic, version, kind, session, seq, 0.0, body])


def test_each_bad_packet_kind_is_named():
    codec = LinkCodec()
    good = codec.encode(_state())
    assert _reason(codec, good + b"\x00" * 4000) == DropReason.OVERSIZED
    assert _reason(codec, good[: len(good) // 2]) == DropReason.TRUNCATED
    assert _reason(codec, good + b"\x01") == DropReason.MALFORMED  # trailing bytes
    assert _reason(codec, b"\xc1garbage") == DropReason.MALFORMED  # not msgpack
    assert _reason(codec, msgpack.packb({"a": 1})) == DropReason.MALFORMED  # not our envelope
    assert _reason(codec, _envelope(magic="nope")) == DropReason.MALFORMED
    assert _reason(codec, _envelope(version=PROTOCOL_VERSION + 1)) == DropReason.BAD_VERSION
    assert _reason(codec, _envelope(kind="telemetry")) == DropReason.INVALID
    assert _reason(codec, _envelope(session=-1)) == DropReason.INVALID
    assert _reason(codec, b"") == DropReason.TRUNCATED


@pytest.mark.parametrize("field, value", [
    ("q", [float("nan")]), ("q", []), ("q", [0.0] * (MAX_JOINTS + 1)), ("q", "0"), ("qd", [0.0, 1.0]),
    ("t", float("inf")), ("t", True), ("cycle", -1), ("hand", [0.0, 1.0, 1, 0]), ("frames", 1.5),
])
def test_invalid_state_fields_are_dropped_as_invalid(field, value):
    body = {"cycle": 0, "t": 0.0, "q": [0.0], "qd": [0.0], "gripper": None, "hand": None, "frames": 0, field: value}
    with pytest.raises(PacketError, match=field.split(".")[0]) as info:
        LinkCodec().decode(_envelope(body))
    assert info.value.reason in (DropReason.INVALID, DropReason.MALFORMED)


def test_command_fields_are_checked():
    codec = LinkCodec()
    for kw, what in [({"max_age_s": -1.0}, "max_age"), ({"command": JointCommand(gripper=1.5)}, "gripper"),
                     ({"command": JointCommand(grip_force_n=-3.0)}, "grip_force"),
                     ({"command": JointCommand(qd=np.array([np.nan]))}, "qd")]:
        data = msgpack.packb(["vmlk", PROTOCOL_VERSION, "command", 1, 1, 0.0,
                              LinkCodec._command_body(_command(**kw))])
        with pytest.raises(PacketError, match=what):
            codec.decode(data)
    body = LinkCodec._command_body(_command())
    body["extra"] = 1
    with pytest.raises(PacketError, match="unknown \\['extra'\\]"):
        codec.decode(msgpack.packb(["vmlk", PROTOCOL_VERSION, "command", 1, 1, 0.0, body]))


def test_hmac_rejects_forged_unsigned_and_other_key_packets():
    signed = LinkCodec(KEY)
    good = signed.encode(_command())
    assert len(good) == len(LinkCodec().encode(_command())) + MAC_BYTES
    assert signed.decode(good).seq == 4
    forged = bytearray(good)
    forged[10] ^= 0x01  # one bit of the body changed, MAC kept
    assert _reason(signed, bytes(forged)) == DropReason.BAD_MAC
    assert _reason(signed, LinkCodec().encode(_command())) == DropReason.BAD_MAC  # sent without the key
    assert _reason(signed, LinkCodec(b"x" * 32).encode(_command())) == DropReason.BAD_MAC
    assert _reason(signed, b"short") == DropReason.BAD_MAC
    # a forger who re-computes a MAC without the key cannot: a MAC under another key fails
    body = good[:-MAC_BYTES]
    assert _reason(signed, body + hmac.new(b"guess" * 4, body, hashlib.sha256).digest()) == DropReason.BAD_MAC


def test_codec_arguments_are_checked():
    with pytest.raises(ValueError, match="at least 16 bytes"):
        LinkCodec(b"short")
    with pytest.raises(TypeError, match="expected bytes"):
        LinkCodec("a string key of many characters")
    with pytest.raises(ValueError, match="max_packet_bytes"):
        LinkCodec(max_packet_bytes=10)
    with pytest.raises(ValueError, match="exceeds max_packet_bytes"):
        LinkCodec(max_packet_bytes=64).encode(_state())
    with pytest.raises(TypeError, match="StateMessage or CommandMessage"):
        LinkCodec().encode("hello")


# ---- fuzzing: the decoder raises PacketError or returns a message, nothing else --------------
def _decodes_or_drops(codec: LinkCodec, data: bytes) -> None:
    try:
        msg = codec.decode(data)
    except PacketError as exc:
        assert isinstance(exc.reason, DropReason)
    else:
        assert isinstance(msg, StateMessage | CommandMessage)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=3000))
def test_fuzz_random_bytes(data):
    _decodes_or_drops(LinkCodec(), data)
    _decodes_or_drops(LinkCodec(KEY), data)


_leaf = st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats(allow_nan=True) | st.text(max_size=8) | st.binary(max_size=8)
_values = st.recursive(_leaf, lambda c: st.lists(c, max_size=8) | st.dictionaries(st.text(max_size=6) | st.integers(), c, max_size=8),
                       max_leaves=30)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(["state", "command", "x"]), st.integers(-5, 2**65), _values,
       st.dictionaries(st.sampled_from(["cycle", "t", "q", "qd", "gripper", "hand", "frames", "state_seq", "state_t",
                                        "max_age", "finished", "torque", "grip_force"]), _values, max_size=13))
def test_fuzz_structured_envelopes(kind, seq, stamp, body):
    try:
        data = msgpack.packb(["vmlk", PROTOCOL_VERSION, kind, 1, seq, stamp, body])
    except (OverflowError, ValueError, TypeError):  # not packable (integers beyond 64 bits): no packet to send
        return
    _decodes_or_drops(LinkCodec(), data)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 400), st.integers(0, 255), st.integers(0, 400))
def test_fuzz_mutated_valid_packets(pos, byte, cut):
    for codec, msg in [(LinkCodec(), _state()), (LinkCodec(KEY), _command())]:
        data = bytearray(codec.encode(msg))
        if pos < len(data):
            data[pos] = byte
        _decodes_or_drops(codec, bytes(data[: max(0, len(data) - cut)]))
