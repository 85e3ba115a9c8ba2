"""The lab's arm behind the link: ``vismanip arm-server`` runs the world and its arm as a process
of its own, and a skill in another process drives it over UDP (papers/004, ch. III).

Two channels join the processes:

- the **link** (:mod:`vismanip.link`): UDP, msgpack, sequence numbers, staleness limit, optional
  HMAC. It carries only :class:`~vismanip.runtime.ArmState` (server -> skill) and
  :class:`~vismanip.runtime.JointCommand` (skill -> server), as between a vision computer and
  an arm controller.
- the **lab channel**: a loopback TCP connection (``multiprocessing.connection``, authenticated
  by a shared key) that stands in for what a real cell has on its vision computer without a
  network: the camera driver (the rendered :class:`~vismanip.runtime.Frame` objects, too large
  for datagrams), the configuration (the :class:`~vismanip.runtime.SkillContext`), the person's
  clicks, and the trial bookkeeping (which trial, the skill's report, the scored result). It
  carries Python objects (pickle), so it binds to loopback only and refuses clients without the
  key; it is not part of what a real robot needs.

Lock-step (the default): the server publishes the state of each control period and waits for
its command before stepping physics on, so the skill sees exactly the states and frames it would
see in-process and outcomes are the same. ``realtime``: the server paces simulated time by the
wall clock; a command not back within half a control period of its state is a missed period (the newest
command received, answering an earlier state, is applied if still fresh, else the arm holds);
periods the server itself falls behind in are counted as overruns.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from multiprocessing import AuthenticationError
from multiprocessing.connection import Connection, Listener
from typing import Any

from ..link import ArmLink, CommandMessage, LinkCodec, LinkEndpoint
from ..runtime import ArmState, Frame, JointCommand, SkillContext
from ..skills import skill_class
from .campaign import build_world, run_trial
from .scenario import Scenario

__all__ = ["USER_VIA_LAB_CHANNEL", "ArmServer", "LinkedSkill", "counter_delta"]

log = logging.getLogger(__name__)

# what the context's ``user`` becomes on its way to the skill process (the clicks come back
# over the lab channel: vismanip.bench.link_trial.LabChannelUser)
USER_VIA_LAB_CHANNEL = "user via the lab channel"


class LinkedSkill:
    """Stands in for the skill inside the server's episode loop (:func:`vismanip.sim.runner.run_episode`).

    ``step`` sends the frames that arrived (lab channel) and the state (link), and returns the
    command that came back, or a hold when none came or it was stale. ``finished`` follows the
    skill's own flag; a skill that stops answering in lock-step ends the episode ("link lost").
    """

    uses_truth = False

    def __init__(self, conn: Connection, arm: ArmLink, skill_name: str, realtime: bool = False,
                 lockstep_timeout_s: float = 60.0) -> None:
        self.conn, self.arm, self.name = conn, arm, skill_name
        self.uses_cameras = getattr(skill_class(skill_name), "uses_cameras", True)
        self.realtime = realtime
        self.lockstep_timeout_s = lockstep_timeout_s
        self.finished = False

    # ---- the Skill protocol -----------------------------------------------------------------
    def reset(self, context: SkillContext) -> None:
        self.user = context.user
        self.period_s = context.control_period_s
        sent = dataclasses.replace(context, truth=None, user=USER_VIA_LAB_CHANNEL if context.user is not None else None)
        self.conn.send(("context", sent, self.arm.new_session()))
        self.cycle, self.frames_sent = 0, 0
        self.sent_at: dict[int, float] = {}  # state seq -> monotonic time it was sent
        self.stats = {"missed_periods": 0, "overruns": 0, "link_lost": False, "round_trip_ms": []}
        self.wall0: float | None = None
        self.counted_from = (self.arm.stale_commands, self.arm.counters.as_dict())

    def step(self, state: ArmState, frames: list[Frame]) -> JointCommand:
        if self.stats["link_lost"]:
            return JointCommand.hold()
        if frames:
            self.conn.send(("frames", list(frames)))
            self.frames_sent += len(frames)
        if self.realtime:
            self._pace(state.t_s)
        msg = self.arm.publish(state, self.cycle, self.frames_sent)
        self.sent_at[msg.seq] = msg.stamp_s
        self.sent_at.pop(msg.seq - 64, None)
        self.cycle += 1
        if self.realtime:
            # the skill has half a period from the state's sending (the server's own lateness
            # is counted apart, as overruns)
            answer = self.arm.wait_command(msg, 0.5 * self.period_s, resend_s=math.inf, idle=self._serve)
            if answer is None:  # not back in time: the newest earlier command, if still fresh
                self.stats["missed_periods"] += 1
        else:
            answer = self.arm.wait_command(msg, self.lockstep_timeout_s, idle=self._serve)
            if answer is None and not self.stats["link_lost"]:
                log.warning("link lost: no command for %.1f s; the arm holds and the episode ends", self.lockstep_timeout_s)
                self.stats["link_lost"] = self.finished = True
            if self.stats["link_lost"]:
                return JointCommand.hold()
        if answer is not None:
            self.stats["round_trip_ms"].append(1e3 * (time.monotonic() - msg.stamp_s))
        return self._admitted(state, answer if answer is not None else self.arm.newest)

    def _admitted(self, state: ArmState, ans: CommandMessage | None) -> JointCommand:
        if ans is None:
            return JointCommand.hold()
        # the arm's clock at the time of applying: in lock-step, the state's own time; in real
        # time, the answered state's time plus the wall time since it was sent
        t_now = state.t_s
        if self.realtime:
            t_now = ans.state_t_s + (time.monotonic() - self.sent_at.get(ans.state_seq, -math.inf))
        cmd = self.arm.admit(ans, t_now)
        self.finished = self.finished or ans.finished
        return JointCommand.hold() if cmd is None else cmd

    def _pace(self, t_s: float) -> None:
        now = time.monotonic()
        if self.wall0 is None:
            self.wall0 = now - t_s
        late = now - (self.wall0 + t_s)
        if late < 0.0:
            time.sleep(-late)
        elif late > self.period_s:
            self.stats["overruns"] += 1

    def _serve(self) -> bool:
        """Answer the skill process's requests (the person's clicks) while waiting; False once
        the skill process is gone."""
        while not self.stats["link_lost"] and self.conn.poll():
            try:
                req = self.conn.recv()
            except (EOFError, OSError):  # the skill process is gone: nothing will answer
                log.warning("arm-server: the skill process closed the lab channel; the arm holds")
                self.stats["link_lost"] = self.finished = True
                return False
            if req[0] == "click" and self.user is not None:
                self.conn.send(("click", self.user.click(req[1], req[2])))
            else:
                self.conn.send(("error", f"unexpected request {req[0]!r} during an episode"))
        return not self.stats["link_lost"]

    def report(self) -> dict[str, Any]:
        self.conn.send(("end",))
        while True:
            reply = self.conn.recv()
            if reply[0] == "report":
                return reply[1]
            if reply[0] == "click":  # a click request that crossed the end
                self.conn.send(("click", None))

    def link_stats(self) -> dict[str, Any]:
        rt = sorted(self.stats["round_trip_ms"])
        return {
            "mode": "realtime" if self.realtime else "lock-step",
            "cycles": self.cycle,
            "stale_commands": self.arm.stale_commands - self.counted_from[0],
            "missed_periods": self.stats["missed_periods"],
            "overruns": self.stats["overruns"],
            "link_lost": self.stats["link_lost"],
            "round_trip_ms_median": rt[len(rt) // 2] if rt else None,
            "round_trip_ms_max": rt[-1] if rt else None,
            "arm_endpoint": counter_delta(self.counted_from[1], self.arm.counters.as_dict()),
        }


def counter_delta(before: dict[str, Any], after: dict[str, Any]) -> dict[str, Any]:
    """What a :class:`vismanip.link.LinkCounters` dict counted between two snapshots."""
    dropped = {k: v - before["dropped"].get(k, 0) for k, v in after["dropped"].items()}
    dropped = {k: v for k, v in dropped.items() if v}
    return {**{k: after[k] - before[k] for k in ("sent", "received", "accepted")},
            "dropped_total": sum(dropped.values()), "dropped": dropped}


class ArmServer:
    """``vismanip arm-server``: the lab's world and arm of ``scenario`` behind the link.

    Parameters
    ----------
    scenario : the lab scenario whose world this server runs.
    authkey : key of the lab channel (and of the link's HMAC when ``sign``).
    host : address both channels bind to (default 127.0.0.1; the link may face a network, the
        lab channel should not).
    control_port, udp_port : ports (0: free ones; see :attr:`addresses`).
    sign : sign the link's packets with HMAC-SHA256 under ``authkey``.
    realtime : pace simulated time by the wall clock (see module doc).
    max_age_s : the arm's staleness limit for commands, s.
    """

    def __init__(self, scenario: Scenario, authkey: bytes, host: str = "127.0.0.1", control_port: int = 0,
                 udp_port: int = 0, sign: bool = False, realtime: bool = False, max_age_s: float = 0.02) -> None:
        self.scenario = scenario
        self.realtime = realtime
        self.listener = Listener((host, control_port), authkey=authkey)
        codec = LinkCodec(key=authkey if sign else None)
        self.arm = ArmLink(LinkEndpoint(codec, CommandMessage, host=host, port=udp_port), max_age_s=max_age_s)
        self.world, self.world_seed = None, None

    @property
    def addresses(self) -> dict[str, Any]:
        return {"control": list(self.listener.address), "udp": list(self.arm.endpoint.address),
                "signed": self.arm.endpoint.codec.signed, "realtime": self.realtime}

    def serve(self, once: bool = False) -> None:
        """Serve clients one after another (``once``: only the first)."""
        while True:
            try:
                conn = self.listener.accept()
            except (AuthenticationError, EOFError, OSError) as exc:  # a client without the key: refuse it, go on
                log.warning("arm-server: refused a lab-channel client: %s", exc)
                continue
            with conn:
                self._serve_client(conn)
            if once:
                return

    def _serve_client(self, conn: Connection) -> None:
        while True:
            try:
                req = conn.recv()
            except (EOFError, OSError):
                return
            if req[0] == "close":
                return
            if req[0] != "trial":
                conn.send(("error", f"expected a 'trial' or 'close' request, got {req[0]!r}"))
                continue
            conn.send(("result", *self._trial(conn, **req[1])))

    def _trial(self, conn: Connection, index: int, seed: int, skill: str, skill_udp: tuple[str, int]):
        if self.world is None or self.world_seed != seed:  # a procedure-calibrated world is the seed's
            if self.world is not None:
                self.world.close()
            self.world, self.world_seed = build_world(self.scenario, seed), seed
        self.arm.endpoint.peer = (skill_udp[0], int(skill_udp[1]))
        linked = LinkedSkill(conn, self.arm, skill, realtime=self.realtime)
        t0 = time.perf_counter()
        tr, _ = run_trial(self.scenario, skill, index, seed, self.world, skill=linked)
        return tr, {**linked.link_stats(), "server_wall_s": time.perf_counter() - t0}

    def close(self) -> None:
        self.listener.close()
        self.arm.endpoint.close()
        if self.world is not None:
            self.world.close()
