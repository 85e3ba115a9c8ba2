"""Trials with the skill in this process and the arm in another (``vismanip bench --link udp``).

:class:`ArmServerProcess` starts ``vismanip arm-server`` as a child process (the world, its arm,
cameras and scoring: :mod:`vismanip.bench.arm_server`); :func:`run_linked_trial` runs one trial
against it: it asks for the trial on the lab channel, receives the skill's context, and then
runs the skill's control loop on the link: newest state in, the frames that arrived before it,
``skill.step``, command out, until the server ends the episode and returns the scored result.
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Client, Connection, wait
from typing import Any

import numpy as np

from ..link import DEFAULT_MAX_AGE_S, LinkCodec, LinkEndpoint, SkillLink, StateMessage
from ..runtime import Frame, JointCommand
from ..skills import make_skill
from .arm_server import USER_VIA_LAB_CHANNEL, counter_delta
from .campaign import TrialResult

__all__ = ["ArmServerProcess", "LabChannelUser", "LinkOptions", "run_linked_trial"]

KEY_ENV = "VISMANIP_LINK_KEY"  # hex key handed to a spawned arm-server


@dataclass(frozen=True)
class LinkOptions:
    """How ``vismanip bench --link udp`` joins the skill and the arm.

    Attributes
    ----------
    sign : HMAC-SHA256 on every link packet (a fresh random key per campaign).
    realtime : the server paces simulated time by the wall clock (see :mod:`.arm_server`).
    max_age_s : staleness limit of a command, s.
    scenario_args : the arm-server's scenario arguments (the name or TOML path, and any
        ``--object/--texture/--mass``).
    """

    sign: bool = False
    realtime: bool = False
    max_age_s: float = DEFAULT_MAX_AGE_S
    scenario_args: tuple[str, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict[str, Any]:
        return {"transport": "udp", "signed": self.sign, "mode": "realtime" if self.realtime else "lock-step",
                "max_age_s": self.max_age_s}

    def __post_init__(self) -> None:
        if not self.max_age_s > 0.0:
            raise ValueError(f"max_age_s: expected > 0 s, got {self.max_age_s!r}")
        if not self.scenario_args:
            raise ValueError("LinkOptions.scenario_args: expected the arm-server's --scenario argument, got nothing")


class ArmServerProcess:
    """``vismanip arm-server`` as a child process, its lab channel connected (context manager)."""

    def __init__(self, options: LinkOptions, start_timeout_s: float = 120.0) -> None:
        self.key = secrets.token_bytes(32)
        cmd = [sys.executable, "-m", "vismanip", "arm-server", "--once", "--scenario", *options.scenario_args,
               "--max-age-s", repr(options.max_age_s)]
        cmd += ["--sign"] if options.sign else []
        cmd += ["--realtime"] if options.realtime else []
        env = {**os.environ, KEY_ENV: self.key.hex()}
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env, text=True)
        line = self._announcement(start_timeout_s)
        self.addresses = json.loads(line)
        self.conn: Connection = Client(tuple(self.addresses["control"]), authkey=self.key)
        codec = LinkCodec(key=self.key if options.sign else None)
        endpoint = LinkEndpoint(codec, StateMessage, peer=tuple(self.addresses["udp"]), follow_sessions=True)
        self.link = SkillLink(endpoint, max_age_s=options.max_age_s)

    def _announcement(self, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if line.startswith("{"):
                return line
            if not line and self.proc.poll() is not None:
                raise RuntimeError(f"vismanip arm-server exited with status {self.proc.returncode} before announcing its ports")
        raise RuntimeError(f"vismanip arm-server did not announce its ports within {timeout_s:.0f} s")

    def close(self) -> None:
        try:
            self.conn.send(("close",))
            self.conn.close()
        except OSError:
            pass
        self.link.endpoint.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()

    def __enter__(self) -> ArmServerProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _LabChannel:
    """The skill process's end of the lab channel: frames are buffered as they come; requests
    (the person's clicks) wait for their reply."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.frames: list[Frame] = []
        self.received = 0  # frames received this episode
        self.delivered = 0  # frames handed to the skill
        self.ended = False

    def take(self, msg: tuple) -> None:
        if msg[0] == "frames":
            self.frames.extend(msg[1])
            self.received += len(msg[1])
        elif msg[0] == "end":
            self.ended = True
        else:
            raise RuntimeError(f"arm-server: unexpected message {msg[0]!r}: {msg[1:]!r}")

    def frames_until(self, count: int) -> list[Frame]:
        """The frames sent before a state that counted ``count`` (waiting for those in transit)."""
        while self.received < count and not self.ended:
            self.take(self.conn.recv())
        n = max(0, count - self.delivered)
        out, self.frames = self.frames[:n], self.frames[n:]
        self.delivered += len(out)
        return out

    def request(self, msg: tuple) -> Any:
        self.conn.send(msg)
        while True:
            reply = self.conn.recv()
            if reply[0] == msg[0]:
                return reply[1]
            if reply[0] == "error":
                raise RuntimeError(f"arm-server: {reply[1]}")
            self.take(reply)


class LabChannelUser:
    """The person's clicks, asked of the server's simulated user over the lab channel."""

    def __init__(self, channel: _LabChannel) -> None:
        self._channel = channel

    def click(self, frame: Frame, n: int = 1) -> np.ndarray | None:
        return self._channel.request(("click", frame, n))


def run_linked_trial(server: ArmServerProcess, skill_name: str, index: int, seed: int,
                     skill_options: dict[str, Any] | None = None) -> TrialResult:
    """Trial ``index`` of a campaign with ``seed``, the skill here and the arm in ``server``."""
    try:
        return _linked_trial(server, skill_name, index, seed, skill_options)
    except (EOFError, ConnectionError) as exc:
        code = server.proc.poll()
        raise RuntimeError(f"vismanip arm-server closed the lab channel during trial {index}"
                           f"{'' if code is None else f' (exit status {code})'}: see its messages above") from exc


def _linked_trial(server: ArmServerProcess, skill_name: str, index: int, seed: int,
                  skill_options: dict[str, Any] | None) -> TrialResult:
    conn, link = server.conn, server.link
    counted_from = link.counters.as_dict()
    skill = make_skill(skill_name, **(skill_options or {}))
    conn.send(("trial", {"index": index, "seed": seed, "skill": skill_name, "skill_udp": link.endpoint.address}))
    reply = conn.recv()
    if reply[0] != "context":
        raise RuntimeError(f"arm-server refused trial {index}: {reply[1:]!r}")
    _, context, session = reply
    link.endpoint.start_session(session)
    channel = _LabChannel(conn)
    if context.user == USER_VIA_LAB_CHANNEL:
        context.user = LabChannelUser(channel)
    skill.reset(context)
    _control_loop(skill, link, channel)
    conn.send(("report", skill.report() or {}))
    reply = conn.recv()
    if reply[0] != "result":
        raise RuntimeError(f"arm-server: expected the trial's result, got {reply[0]!r}")
    _, result, stats = reply
    result.link = {**stats, "skill_endpoint": counter_delta(counted_from, link.counters.as_dict())}
    return result


def _control_loop(skill, link: SkillLink, channel: _LabChannel) -> None:
    """Newest state in, its frames, ``skill.step``, command out; until the server ends the episode.

    A state re-sent for a period already answered (a lost datagram) gets the same command again."""
    answered: tuple[int, JointCommand, bool] | None = None
    while not channel.ended:
        ready = wait([channel.conn, link.endpoint], timeout=1.0)
        if channel.conn in ready:
            channel.take(channel.conn.recv())
            continue
        state = link.receive(0.0, newest=True)
        if state is None:
            continue
        if answered is not None and answered[0] == state.cycle:
            link.answer(state, answered[1], answered[2])
            continue
        frames = channel.frames_until(state.frames_sent)
        if channel.ended:
            break
        cmd = skill.step(state.state, frames)
        if not isinstance(cmd, JointCommand):
            raise TypeError(f"skill {getattr(skill, 'name', type(skill).__name__)!r} returned {type(cmd).__name__}, "
                            "expected JointCommand")
        finished = bool(getattr(skill, "finished", False))
        link.answer(state, cmd, finished)
        answered = (state.cycle, cmd, finished)

