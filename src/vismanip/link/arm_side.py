"""The arm side of the link: publish the measured state, take the skill's command, hold when stale.

This is the part a user writes for a real arm (in Python with this class, or in any language
with a msgpack library and :mod:`vismanip.link.messages`' schema): every control period, read
the joints, :meth:`ArmLink.publish` them, take the command (:meth:`ArmLink.wait_command`, a
short wait or none; :attr:`ArmLink.newest` holds the newest received) and apply it only if
:meth:`ArmLink.admit` says it is fresh; otherwise hold (decelerate to rest) and say so.
The lab's ``vismanip arm-server`` (:mod:`vismanip.bench.arm_server`) is this loop around the
simulated arm.
"""

from __future__ import annotations

import logging
import secrets
import time
from collections.abc import Callable

from ..runtime import ArmState, JointCommand
from .messages import CommandMessage, DropReason, StateMessage
from .udp import LinkEndpoint

__all__ = ["DEFAULT_MAX_AGE_S", "ArmLink"]

log = logging.getLogger(__name__)

# A command answering a state older than this is not applied. 20 ms is ten periods of the
# lab's 500 Hz control: a skill that far behind the arm no longer controls it. (The thesis'
# cell ran vision at camera rate and the CRS controller on its own clock, ch. III; a real
# cell sets this from its controller's period and the servo's latency budget.)
DEFAULT_MAX_AGE_S = 0.02


class ArmLink:
    """The arm end of the link (see module doc).

    Parameters
    ----------
    endpoint : a :class:`LinkEndpoint` accepting ``CommandMessage`` (with the skill as peer).
    max_age_s : the arm's own staleness limit, s; a command is applied only while
        ``t_now - state_t <= min(max_age_s, command.max_age)`` on the arm's clock.
    """

    def __init__(self, endpoint: LinkEndpoint, max_age_s: float = DEFAULT_MAX_AGE_S) -> None:
        if endpoint.accepts is not CommandMessage:
            raise ValueError("ArmLink: the endpoint must accept CommandMessage (accepts=CommandMessage)")
        if not max_age_s >= 0.0:
            raise ValueError(f"max_age_s: expected >= 0 s, got {max_age_s!r}")
        self.endpoint = endpoint
        self.max_age_s = float(max_age_s)
        self.stale_commands = 0
        self.session = 0
        self.newest: CommandMessage | None = None  # the newest command accepted this session

    @property
    def counters(self):
        return self.endpoint.counters

    def new_session(self) -> int:
        """Start an episode: a fresh random 64-bit session id; packets of others are dropped."""
        self.session = secrets.randbits(64)
        self.endpoint.start_session(self.session)
        self.newest = None
        return self.session

    def _note(self, msg: CommandMessage | None) -> CommandMessage | None:
        if msg is not None and (self.newest is None or msg.seq > self.newest.seq):
            self.newest = msg
        return msg

    def publish(self, state: ArmState, cycle: int, frames_sent: int = 0) -> StateMessage:
        """Send the state of control period ``cycle``; returns the message sent."""
        msg = StateMessage(self.session, self.endpoint.next_seq(), time.monotonic(), int(cycle), state, int(frames_sent))
        self.endpoint.send(msg)
        return msg

    def wait_command(self, state: StateMessage, timeout_s: float, resend_s: float = 1.0,
                     idle: Callable[[], bool] | None = None, idle_every_s: float = 0.005) -> CommandMessage | None:
        """Lock-step: wait up to ``timeout_s`` for the command answering ``state``.

        The state is re-sent (same ``cycle``, new ``seq``) every ``resend_s`` in case a datagram
        was lost; answers to older states are not returned (but kept in :attr:`newest`). ``idle`` is called whenever nothing came
        for ``idle_every_s`` (the lab serves its camera and user requests there); it returns False
        to stop waiting. None when no answer came in time."""
        deadline = time.monotonic() + timeout_s
        asked = {state.seq}
        next_resend = time.monotonic() + resend_s
        while (now := time.monotonic()) < deadline:
            msg = self._note(self.endpoint.receive(min(idle_every_s, deadline - now)))
            if msg is not None and msg.state_seq in asked:
                return msg
            if msg is None and idle is not None and not idle():
                return None
            if time.monotonic() >= next_resend:
                asked.add(self.publish(state.state, state.cycle, state.frames_sent).seq)
                next_resend = time.monotonic() + resend_s
        return None

    def admit(self, msg: CommandMessage | None, t_now_s: float) -> JointCommand | None:
        """``msg``'s command if it is fresh at arm time ``t_now_s``; None (hold) when there is
        none or it is stale (counted in :attr:`stale_commands` and the drop counters)."""
        if msg is None:
            return None
        age = t_now_s - msg.state_t_s
        if age > min(self.max_age_s, msg.max_age_s) + 1e-12:
            self.stale_commands += 1
            self.endpoint.counters.drop(DropReason.STALE)
            log.debug("link: stale command (age %.4f s > limit) not applied; the arm holds", age)
            return None
        return msg.command
