"""The vision-to-control link across processes (papers/004, ch. III: vision and the arm
controller on two computers, joined by UDP).

- :mod:`.messages`: the schema of arm states and joint commands on the wire (msgpack, protocol
  version, session, sequence numbers, timestamps, optional HMAC-SHA256), with a decoder that
  only ever raises :class:`~.messages.PacketError`.
- :mod:`.udp`: the UDP endpoint (loopback by default) that drops and counts bad packets.
- :mod:`.arm_side`: the arm's end (publish states, admit fresh commands, hold on stale ones):
  what a user implements for a real controller.
- :mod:`.skill_side`: the skill's end (receive states, answer with commands).
- :mod:`.skill_loop`: a skill on a real cell: camera sources in threads, states from the link,
  frames re-stamped into the arm's clock.

This layer imports only the core (``runtime``); the lab's arm server and linked trials are in
:mod:`vismanip.bench.arm_server` and :mod:`vismanip.bench.link_trial`.
"""

from .arm_side import DEFAULT_MAX_AGE_S, ArmLink
from .messages import (
    PROTOCOL_VERSION,
    CommandMessage,
    DropReason,
    LinkCodec,
    PacketError,
    StateMessage,
)
from .skill_loop import SkillLoop, SkillLoopResult
from .skill_side import SkillLink
from .udp import LOOPBACK, LinkCounters, LinkEndpoint

__all__ = [
    "DEFAULT_MAX_AGE_S", "LOOPBACK", "PROTOCOL_VERSION", "ArmLink", "CommandMessage", "DropReason", "LinkCodec",
    "LinkCounters", "LinkEndpoint", "PacketError", "SkillLink", "SkillLoop",
    "SkillLoopResult", "StateMessage",
]
