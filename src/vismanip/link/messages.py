"""The wire format of the vision-to-control link: one schema for arm states and joint commands.

The thesis' cell (papers/004, ch. III) runs vision on one computer and the arm controller on
another, joined by UDP. This module is what crosses that wire: the arm side sends
:class:`StateMessage` (an :class:`~vismanip.runtime.ArmState`), the skill side answers with
:class:`CommandMessage` (a :class:`~vismanip.runtime.JointCommand`).

A packet is one MessagePack array (msgpack: a kept, cross-language serialisation, so that an arm
side written in C++ or Rust for a real controller reads it with its own msgpack library)::

    ["vmlk", version, kind, session, seq, stamp_s, body]      (+ 32-byte HMAC-SHA256 when keyed)

``version`` is :data:`PROTOCOL_VERSION`; ``kind`` is "state" or "command"; ``session`` a random
64-bit id of the episode (the arm side draws it), so that packets of an old episode are dropped;
``seq`` the sender's sequence number (strictly increasing within a session); ``stamp_s`` the
sender's monotonic clock at sending, s (for latency statistics only: the two clocks are not
synchronised). The bodies are maps::

    state:   {"cycle": int, "t": s, "q": [rad], "qd": [rad/s], "gripper": [0,1] | nil,
              "hand": [width_m, force_n, beam_blocked, grasping] | nil, "frames": int}
    command: {"state_seq": int, "state_t": s, "max_age": s, "finished": bool,
              "q": [rad] | nil, "qd": [rad/s] | nil, "torque": [N m] | nil,
              "gripper": [0,1] | nil, "grip_force": N | nil}

``cycle`` numbers the control period (a state re-sent for the same period keeps it); ``t`` is
the arm's clock; ``frames`` counts the camera frames the lab has sent over its camera feed before
this state (the lab's lock-step; a real arm sends 0). A command names the state it answers
(``state_seq``, ``state_t``) and how long it stays valid (``max_age``): the arm side applies it
only while ``t_now - state_t <= max_age`` (and its own limit), and holds otherwise.

With a shared key the MessagePack bytes are followed by their HMAC-SHA256 (RFC 2104, Python's
``hmac``): a packet from anyone without the key fails the check and is dropped. Replays are
caught by the sequence numbers, which the MAC covers.

Decoding never raises anything but :class:`PacketError`, whose ``reason`` (a
:class:`DropReason`) the receiver counts.
"""

from __future__ import annotations

import hashlib
import hmac
import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import msgpack
import numpy as np

from ..runtime import ArmState, HandState, JointCommand

__all__ = [
    "MAC_BYTES",
    "MAGIC",
    "MAX_JOINTS",
    "MAX_PACKET_BYTES",
    "PROTOCOL_VERSION",
    "CommandMessage",
    "DropReason",
    "LinkCodec",
    "Message",
    "PacketError",
    "StateMessage",
]

PROTOCOL_VERSION = 1
MAGIC = "vmlk"
MAC_BYTES = 32  # HMAC-SHA256
MAX_JOINTS = 32  # longest q / qd / torque vector a packet may carry
# a 32-joint state is about 650 bytes; anything much larger is not ours
MAX_PACKET_BYTES = 2048


class DropReason(StrEnum):
    """Why a received packet was not used (the receiver counts each)."""

    OVERSIZED = "oversized"  # longer than the codec's max_packet_bytes
    TRUNCATED = "truncated"  # the MessagePack data ends early
    MALFORMED = "malformed"  # not MessagePack, trailing bytes, or not our envelope
    BAD_VERSION = "bad_version"  # another protocol version
    BAD_MAC = "bad_mac"  # keyed link: missing or wrong HMAC (forged, or sent without the key)
    INVALID = "invalid"  # our envelope, but a field has the wrong type, length or a non-finite value
    WRONG_KIND = "wrong_kind"  # a state where a command was expected, or the reverse
    WRONG_SESSION = "wrong_session"  # from another episode
    UNKNOWN_PEER = "unknown_peer"  # from an address other than the configured peer
    REPLAYED = "replayed"  # a sequence number already received
    OUT_OF_ORDER = "out_of_order"  # older than the newest received, never seen before
    STALE = "stale"  # a command older than its age limit (not applied; the arm holds)


class PacketError(ValueError):
    """A packet that cannot be used; ``reason`` says why (a :class:`DropReason`)."""

    def __init__(self, reason: DropReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class StateMessage:
    """Arm -> skill: the measured state of control period ``cycle`` (see module doc)."""

    session: int
    seq: int
    stamp_s: float
    cycle: int
    state: ArmState
    frames_sent: int = 0


@dataclass(frozen=True)
class CommandMessage:
    """Skill -> arm: the command answering state ``state_seq`` (taken at arm time ``state_t_s``),
    valid for ``max_age_s``; ``finished`` says the skill has given up and only holds from now on
    (:attr:`vismanip.runtime.Skill.finished`)."""

    session: int
    seq: int
    stamp_s: float
    state_seq: int
    state_t_s: float
    max_age_s: float
    command: JointCommand
    finished: bool = False


Message = StateMessage | CommandMessage

_ENVELOPE_LEN = 7
_U64 = 2**64


def _vec(value: np.ndarray | None) -> list[float] | None:
    return None if value is None else [float(x) for x in np.asarray(value, dtype=float).ravel()]


def _opt_float(value: float | None) -> float | None:
    return None if value is None else float(value)


class LinkCodec:
    """Encode and decode link messages, signed with HMAC-SHA256 when given a ``key``.

    Parameters
    ----------
    key : shared secret (bytes, at least 16), or None for an unsigned link.
    max_packet_bytes : longest packet accepted (default :data:`MAX_PACKET_BYTES`).

    Examples
    --------
    >>> import numpy as np
    >>> from vismanip.runtime import ArmState
    >>> codec = LinkCodec(key=b"0123456789abcdef")
    >>> msg = StateMessage(7, 1, 0.0, 0, ArmState(0.5, np.zeros(2), np.ones(2)))
    >>> back = codec.decode(codec.encode(msg))
    >>> back.state.t_s, back.state.qd.tolist()
    (0.5, [1.0, 1.0])
    >>> LinkCodec(key=b"another key 1234").decode(codec.encode(msg))
    Traceback (most recent call last):
    ...
    vismanip.link.messages.PacketError: bad_mac: HMAC-SHA256 does not match (forged, or signed with another key)
    """

    def __init__(self, key: bytes | None = None, max_packet_bytes: int = MAX_PACKET_BYTES) -> None:
        if key is not None:
            if not isinstance(key, bytes | bytearray):
                raise TypeError(f"LinkCodec key: expected bytes or None, got {type(key).__name__}")
            if len(key) < 16:
                raise ValueError(f"LinkCodec key: expected at least 16 bytes, got {len(key)}")
        if not isinstance(max_packet_bytes, int) or not 64 <= max_packet_bytes <= 65507:
            raise ValueError(f"max_packet_bytes: expected an integer in [64, 65507] (UDP payload), got {max_packet_bytes!r}")
        self.key = None if key is None else bytes(key)
        self.max_packet_bytes = max_packet_bytes

    @property
    def signed(self) -> bool:
        return self.key is not None

    # ---- encoding -------------------------------------------------------------------------
    def encode(self, msg: Message) -> bytes:
        """The packet of ``msg`` (raises ValueError if it would exceed ``max_packet_bytes``)."""
        if isinstance(msg, StateMessage):
            kind, body = "state", self._state_body(msg)
        elif isinstance(msg, CommandMessage):
            kind, body = "command", self._command_body(msg)
        else:
            raise TypeError(f"LinkCodec.encode: expected a StateMessage or CommandMessage, got {type(msg).__name__}")
        data = msgpack.packb([MAGIC, PROTOCOL_VERSION, kind, int(msg.session), int(msg.seq), float(msg.stamp_s), body])
        if self.key is not None:
            data += hmac.new(self.key, data, hashlib.sha256).digest()
        if len(data) > self.max_packet_bytes:
            raise ValueError(f"LinkCodec.encode: packet of {len(data)} bytes exceeds max_packet_bytes={self.max_packet_bytes}")
        return data

    @staticmethod
    def _state_body(msg: StateMessage) -> dict[str, Any]:
        s = msg.state
        hand = None if s.hand is None else [float(s.hand.width_m), float(s.hand.force_n), bool(s.hand.beam_blocked), bool(s.hand.grasping)]
        return {"cycle": int(msg.cycle), "t": float(s.t_s), "q": _vec(s.q), "qd": _vec(s.qd),
                "gripper": _opt_float(s.gripper), "hand": hand, "frames": int(msg.frames_sent)}

    @staticmethod
    def _command_body(msg: CommandMessage) -> dict[str, Any]:
        c = msg.command
        return {"state_seq": int(msg.state_seq), "state_t": float(msg.state_t_s), "max_age": float(msg.max_age_s),
                "finished": bool(msg.finished), "q": _vec(c.q), "qd": _vec(c.qd), "torque": _vec(c.torque),
                "gripper": _opt_float(c.gripper), "grip_force": _opt_float(c.grip_force_n)}

    # ---- decoding -------------------------------------------------------------------------
    def decode(self, data: bytes) -> Message:
        """The message in ``data``; raises :class:`PacketError` (and nothing else) otherwise."""
        if not isinstance(data, bytes | bytearray | memoryview):
            raise PacketError(DropReason.MALFORMED, f"expected bytes, got {type(data).__name__}")
        data = bytes(data)
        if len(data) > self.max_packet_bytes:
            raise PacketError(DropReason.OVERSIZED, f"{len(data)} bytes > max_packet_bytes={self.max_packet_bytes}")
        if self.key is not None:
            if len(data) <= MAC_BYTES:
                raise PacketError(DropReason.BAD_MAC, f"{len(data)} bytes: too short to carry an HMAC")
            data, mac = data[:-MAC_BYTES], data[-MAC_BYTES:]
            if not hmac.compare_digest(mac, hmac.new(self.key, data, hashlib.sha256).digest()):
                raise PacketError(DropReason.BAD_MAC, "HMAC-SHA256 does not match (forged, or signed with another key)")
        env = self._unpack(data)
        if len(env) != _ENVELOPE_LEN or env[0] != MAGIC:
            raise PacketError(DropReason.MALFORMED, "not a vismanip link envelope")
        _, version, kind, session, seq, stamp, body = env
        if version != PROTOCOL_VERSION:
            raise PacketError(DropReason.BAD_VERSION, f"protocol version {version!r}, expected {PROTOCOL_VERSION}")
        session = _int("session", session, _U64)
        seq = _int("seq", seq, 2**63)
        stamp = _float("stamp", stamp)
        if not isinstance(body, dict):
            raise PacketError(DropReason.INVALID, f"body: expected a map, got {type(body).__name__}")
        if kind == "state":
            return _decode_state(session, seq, stamp, body)
        if kind == "command":
            return _decode_command(session, seq, stamp, body)
        raise PacketError(DropReason.INVALID, f"kind: expected 'state' or 'command', got {kind!r}")

    def _unpack(self, data: bytes) -> list:
        unpacker = msgpack.Unpacker(
            raw=False, max_buffer_size=self.max_packet_bytes, max_str_len=64, max_bin_len=0, max_ext_len=0,
            max_array_len=2 * MAX_JOINTS, max_map_len=16, strict_map_key=True, use_list=True,
        )
        try:
            unpacker.feed(data)
            env = unpacker.unpack()
        except msgpack.OutOfData:
            raise PacketError(DropReason.TRUNCATED, f"MessagePack data ends early ({len(data)} bytes)") from None
        except (ValueError, TypeError, msgpack.UnpackException) as exc:
            raise PacketError(DropReason.MALFORMED, f"not MessagePack: {exc}") from None
        if unpacker.tell() != len(data):
            raise PacketError(DropReason.MALFORMED, f"{len(data) - unpacker.tell()} bytes after the message")
        if not isinstance(env, list):
            raise PacketError(DropReason.MALFORMED, f"expected an array, got {type(env).__name__}")
        return env


# ---- field checks (each raises PacketError(INVALID) naming the field) ---------------------------
def _int(name: str, v: Any, bound: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < bound:
        raise PacketError(DropReason.INVALID, f"{name}: expected an integer in [0, {bound}), got {v!r}")
    return v


def _float(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise PacketError(DropReason.INVALID, f"{name}: expected a finite number, got {v!r}")
    return float(v)


def _opt(name: str, v: Any) -> float | None:
    return None if v is None else _float(name, v)


def _array(name: str, v: Any, optional: bool = True) -> np.ndarray | None:
    if v is None and optional:
        return None
    if not isinstance(v, list) or not 1 <= len(v) <= MAX_JOINTS:
        raise PacketError(DropReason.INVALID, f"{name}: expected a list of 1 to {MAX_JOINTS} numbers, got {v!r}")
    return np.array([_float(f"{name}[{i}]", x) for i, x in enumerate(v)], dtype=float)


def _fields(kind: str, body: dict, names: tuple[str, ...]) -> None:
    missing = [n for n in names if n not in body]
    extra = sorted(str(k) for k in body if k not in names)
    if missing or extra:
        raise PacketError(DropReason.INVALID, f"{kind} body: missing {missing}, unknown {extra}")


_STATE_FIELDS = ("cycle", "t", "q", "qd", "gripper", "hand", "frames")
_COMMAND_FIELDS = ("state_seq", "state_t", "max_age", "finished", "q", "qd", "torque", "gripper", "grip_force")


def _decode_state(session: int, seq: int, stamp: float, body: dict) -> StateMessage:
    _fields("state", body, _STATE_FIELDS)
    q, qd = _array("q", body["q"], optional=False), _array("qd", body["qd"], optional=False)
    if len(q) != len(qd):
        raise PacketError(DropReason.INVALID, f"q and qd: expected the same length, got {len(q)} and {len(qd)}")
    hand = body["hand"]
    if hand is not None:
        if not isinstance(hand, list) or len(hand) != 4 or not all(isinstance(b, bool) for b in hand[2:]):
            raise PacketError(DropReason.INVALID, f"hand: expected [width_m, force_n, beam_blocked, grasping], got {hand!r}")
        hand = HandState(_float("hand.width_m", hand[0]), _float("hand.force_n", hand[1]), hand[2], hand[3])
    state = ArmState(_float("t", body["t"]), q, qd, gripper=_opt("gripper", body["gripper"]), hand=hand)
    return StateMessage(session, seq, stamp, _int("cycle", body["cycle"], 2**63), state,
                        _int("frames", body["frames"], 2**63))


def _decode_command(session: int, seq: int, stamp: float, body: dict) -> CommandMessage:
    _fields("command", body, _COMMAND_FIELDS)
    if not isinstance(body["finished"], bool):
        raise PacketError(DropReason.INVALID, f"finished: expected true or false, got {body['finished']!r}")
    max_age = _float("max_age", body["max_age"])
    if max_age < 0.0:
        raise PacketError(DropReason.INVALID, f"max_age: expected >= 0 s, got {max_age!r}")
    gripper = _opt("gripper", body["gripper"])
    if gripper is not None and not 0.0 <= gripper <= 1.0:
        raise PacketError(DropReason.INVALID, f"gripper: expected an opening in [0, 1], got {gripper!r}")
    force = _opt("grip_force", body["grip_force"])
    if force is not None and force < 0.0:
        raise PacketError(DropReason.INVALID, f"grip_force: expected >= 0 N, got {force!r}")
    cmd = JointCommand(qd=_array("qd", body["qd"]), q=_array("q", body["q"]), gripper=gripper,
                       torque=_array("torque", body["torque"]), grip_force_n=force)
    return CommandMessage(session, seq, stamp, _int("state_seq", body["state_seq"], 2**63),
                          _float("state_t", body["state_t"]), max_age, cmd, body["finished"])
