"""The UDP transport of the link: one socket, its peer, sequence checks and drop counters.

A :class:`LinkEndpoint` binds to 127.0.0.1 unless told otherwise (a link that faces a network
is a choice its user makes, with ``host=`` and preferably a key). Every datagram it receives is
decoded by its :class:`~vismanip.link.messages.LinkCodec`; one that is oversized, truncated,
malformed, of another version, unsigned or forged (keyed link), invalid, of the wrong kind, from
another session or peer, replayed or out of order is dropped and counted in
:class:`LinkCounters` (:class:`~vismanip.link.messages.DropReason`), never raised.
"""

from __future__ import annotations

import logging
import select
import socket
import time
from collections import deque
from dataclasses import dataclass, field

from .messages import DropReason, LinkCodec, Message, PacketError

__all__ = ["LOOPBACK", "LinkCounters", "LinkEndpoint"]

log = logging.getLogger(__name__)

LOOPBACK = "127.0.0.1"
_RECENT = 512  # sequence numbers remembered per session, to tell a replay from a late packet


@dataclass
class LinkCounters:
    """What an endpoint sent, received, accepted and dropped (by reason)."""

    sent: int = 0
    received: int = 0
    accepted: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    def drop(self, reason: DropReason) -> None:
        self.dropped[reason.value] = self.dropped.get(reason.value, 0) + 1

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def as_dict(self) -> dict:
        return {"sent": self.sent, "received": self.received, "accepted": self.accepted,
                "dropped_total": self.dropped_total, "dropped": dict(sorted(self.dropped.items()))}


class _SequenceCheck:
    """Strictly increasing sequence numbers within a session; remembers recent ones."""

    def __init__(self) -> None:
        self.newest = -1
        self.recent: deque[int] = deque(maxlen=_RECENT)
        self.seen: set[int] = set()

    def check(self, seq: int) -> DropReason | None:
        if seq in self.seen:
            return DropReason.REPLAYED
        if seq <= self.newest:
            return DropReason.OUT_OF_ORDER
        if len(self.recent) == self.recent.maxlen:
            self.seen.discard(self.recent[0])
        self.recent.append(seq)
        self.seen.add(seq)
        self.newest = seq
        return None


class LinkEndpoint:
    """One end of the link: a UDP socket that sends messages to its peer and receives the other
    kind from it.

    Parameters
    ----------
    codec : the packet format (and key).
    accepts : the message type this end receives (``StateMessage`` on the skill side,
        ``CommandMessage`` on the arm side); the other type is dropped as ``wrong_kind``.
    host, port : where to bind (default 127.0.0.1, a free port).
    peer : (host, port) to send to; None learns it from the first accepted packet. Once set,
        packets from other addresses are dropped as ``unknown_peer``.
    follow_sessions : adopt a new session from an accepted packet (the skill side follows the
        arm's episodes); a session once left is never taken back, so replayed packets of an old
        episode are dropped as ``wrong_session``. False (the arm side): only the session given
        to :meth:`start_session`.
    """

    def __init__(self, codec: LinkCodec, accepts: type, host: str = LOOPBACK, port: int = 0,
                 peer: tuple[str, int] | None = None, follow_sessions: bool = False) -> None:
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port: expected an integer in [0, 65535], got {port!r}")
        self.codec = codec
        self.accepts = accepts
        self.counters = LinkCounters()
        self.peer = None if peer is None else (socket.gethostbyname(peer[0]), int(peer[1]))
        self.follow_sessions = follow_sessions
        self.session: int | None = None
        self._old_sessions: set[int] = set()
        self._seq = 0
        self._check = _SequenceCheck()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) this end is bound to."""
        return self.sock.getsockname()

    def fileno(self) -> int:
        return self.sock.fileno()

    def start_session(self, session: int) -> None:
        """Accept only ``session`` from now on (new sequence numbering on both sides)."""
        if self.session is not None:
            self._old_sessions.add(self.session)
        self.session = int(session)
        self._check = _SequenceCheck()

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def send(self, msg: Message) -> None:
        """Send ``msg`` to the peer (which must be known)."""
        if self.peer is None:
            raise ValueError("LinkEndpoint.send: no peer yet (give peer=, or receive a packet first)")
        self.sock.sendto(self.codec.encode(msg), self.peer)
        self.counters.sent += 1

    def receive(self, timeout_s: float = 0.0) -> Message | None:
        """The next accepted message, waiting up to ``timeout_s``; None when none came.

        Bad packets on the way are dropped and counted (they do not end the wait)."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            msg = self._receive_one()
            if msg is not None:
                return msg
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not select.select([self.sock], [], [], remaining)[0]:
                return None

    def _receive_one(self) -> Message | None:
        """Drain datagrams until one is accepted or none is left."""
        while True:
            try:
                data, addr = self.sock.recvfrom(self.codec.max_packet_bytes + 1)
            except (BlockingIOError, TimeoutError):
                return None
            except OSError as exc:  # e.g. ECONNREFUSED of an earlier send on Linux
                log.debug("link receive: %s", exc)
                continue
            self.counters.received += 1
            reason = self._judge(data, addr)
            if isinstance(reason, DropReason):
                self.counters.drop(reason)
                log.debug("link: dropped a packet from %s: %s", addr, reason.value)
                continue
            return reason

    def _judge(self, data: bytes, addr: tuple[str, int]) -> Message | DropReason:
        if self.peer is not None and addr != self.peer:
            return DropReason.UNKNOWN_PEER
        try:
            msg = self.codec.decode(data)
        except PacketError as exc:
            return exc.reason
        if not isinstance(msg, self.accepts):
            return DropReason.WRONG_KIND
        if msg.session != self.session:
            if not self.follow_sessions or msg.session in self._old_sessions:
                return DropReason.WRONG_SESSION
            self.start_session(msg.session)
        bad = self._check.check(msg.seq)
        if bad is not None:
            return bad
        self.counters.accepted += 1
        if self.peer is None:
            self.peer = addr
        return msg

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> LinkEndpoint:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
