"""The skill side of the link: receive the arm's state, answer with a command.

On the vision computer, a skill's loop is: take the newest state (:meth:`SkillLink.receive`),
the frames its cameras delivered since the last one, call :meth:`vismanip.runtime.Skill.step`,
and :meth:`SkillLink.answer`. The lab's trials do exactly this (:mod:`vismanip.bench.link_trial`).
"""

from __future__ import annotations

import time

from ..runtime import JointCommand
from .arm_side import DEFAULT_MAX_AGE_S
from .messages import CommandMessage, StateMessage
from .udp import LinkEndpoint

__all__ = ["SkillLink"]


class SkillLink:
    """The skill end of the link.

    Parameters
    ----------
    endpoint : a :class:`LinkEndpoint` accepting ``StateMessage`` (``follow_sessions=True``
        follows the arm's episodes).
    max_age_s : how long each command stays valid after the state it answers, s (the arm
        applies the smaller of this and its own limit).
    """

    def __init__(self, endpoint: LinkEndpoint, max_age_s: float = DEFAULT_MAX_AGE_S) -> None:
        if endpoint.accepts is not StateMessage:
            raise ValueError("SkillLink: the endpoint must accept StateMessage (accepts=StateMessage)")
        if not max_age_s >= 0.0:
            raise ValueError(f"max_age_s: expected >= 0 s, got {max_age_s!r}")
        self.endpoint = endpoint
        self.max_age_s = float(max_age_s)

    @property
    def counters(self):
        return self.endpoint.counters

    def receive(self, timeout_s: float = 0.0, newest: bool = False) -> StateMessage | None:
        """The next state (``newest``: the newest waiting, older ones skipped), waiting up to
        ``timeout_s`` for the first; None when none came."""
        msg = self.endpoint.receive(timeout_s)
        while newest and msg is not None and (later := self.endpoint.receive(0.0)) is not None:
            msg = later
        return msg

    def answer(self, state: StateMessage, command: JointCommand, finished: bool = False) -> CommandMessage:
        """Send ``command`` as the answer to ``state``; returns the message sent."""
        msg = CommandMessage(state.session, self.endpoint.next_seq(), time.monotonic(), state.seq, state.state.t_s,
                             self.max_age_s, command, bool(finished))
        self.endpoint.send(msg)
        return msg
