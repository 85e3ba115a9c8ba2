"""A skill on a real cell: frames from camera sources, states from the link, commands back.

The hardware counterpart of the lab's episode runner (:mod:`vismanip.sim.runner`): each camera
source (any iterable of :class:`~vismanip.runtime.Frame`, e.g.
:class:`vismanip.camera.video.VideoCameraSource` on a USB camera) is read by a thread of its
own; each state that arrives on the link is one control cycle: the frames that arrived since the
last cycle go to :meth:`~vismanip.runtime.Skill.step` with the state, and the command goes back.

Clocks. A skill relates frame times to joint-state times (an eye-in-hand camera's pose at
capture), so both must be on one clock. The arm stamps states with its clock; a live camera
stamps frames with this computer's ``time.monotonic()``. With ``frame_clock="local"`` the loop
estimates the offset between the clocks as the smallest (receive time - state time) seen (the
one-way delay's lower envelope, as NTP-style filters do; it errs by the smallest network delay,
tens of microseconds on a direct link) and re-stamps each frame into the arm's clock. Frames
already on the arm's clock (a recording made with it) use ``frame_clock="arm"``.
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from ..runtime import Frame, JointCommand, Skill, SkillContext
from .skill_side import SkillLink

__all__ = ["SkillLoop", "SkillLoopResult"]

log = logging.getLogger(__name__)


@dataclass
class SkillLoopResult:
    """What a :meth:`SkillLoop.run` did: control cycles, frames per camera, why it stopped, the
    skill's report and the link's counters."""

    cycles: int = 0
    frames_delivered: dict[str, int] = field(default_factory=dict)
    stopped_by: str = ""
    clock_offset_s: float | None = None
    report: dict[str, Any] = field(default_factory=dict)
    link: dict[str, Any] = field(default_factory=dict)


class SkillLoop:
    """Run ``skill`` against an arm across ``link`` with frames from ``sources`` (module doc).

    Parameters
    ----------
    skill : the skill (reset here with ``context``).
    context : what the skill is told: the robot, the base pose, the cameras (their names must be
        the sources' ``Frame.camera_name``), the control period, ...
    link : the skill's end of the link.
    sources : camera sources, each an iterable of frames (read in its own thread).
    frame_clock : "local" (frames stamped with this computer's monotonic clock) or "arm".
    """

    def __init__(self, skill: Skill, context: SkillContext, link: SkillLink, sources: Sequence[Iterable[Frame]] = (),
                 frame_clock: Literal["local", "arm"] = "local") -> None:
        if frame_clock not in ("local", "arm"):
            raise ValueError(f"frame_clock: expected 'local' or 'arm', got {frame_clock!r}")
        self.skill, self.context, self.link = skill, context, link
        self.sources = list(sources)
        self.frame_clock = frame_clock
        self._frames: queue.Queue[Frame] = queue.Queue()
        self._stop = threading.Event()
        self._offset: float | None = None  # local monotonic - arm clock (lower envelope)

    def _read(self, source: Iterable[Frame]) -> None:
        for frame in source:
            if self._stop.is_set():
                break
            self._frames.put(frame)

    def _to_arm_clock(self, frame: Frame) -> Frame:
        if self.frame_clock == "arm" or self._offset is None:
            return frame
        return dataclasses.replace(frame, t_capture_s=frame.t_capture_s - self._offset,
                                   t_arrival_s=frame.t_arrival_s - self._offset)

    def _arrived(self, pending: list[Frame]) -> list[Frame]:
        while True:
            try:
                pending.append(self._frames.get_nowait())
            except queue.Empty:
                break
        if self.frame_clock == "local" and self._offset is None:
            return []  # no state yet: the frames wait until the clocks are related
        out = [self._to_arm_clock(f) for f in pending]
        pending.clear()
        return out

    def run(self, duration_s: float | None = None, idle_timeout_s: float = 1.0,
            stop: threading.Event | None = None) -> SkillLoopResult:
        """Control cycles until ``duration_s`` (wall clock) has passed, no state came for
        ``idle_timeout_s`` after the first, the skill is ``finished``, or ``stop`` is set."""
        result = SkillLoopResult(frames_delivered={})
        self.skill.reset(self.context)
        threads = [threading.Thread(target=self._read, args=(s,), daemon=True) for s in self.sources]
        for t in threads:
            t.start()
        t_end = None if duration_s is None else time.monotonic() + duration_s
        pending: list[Frame] = []
        try:
            result.stopped_by = self._cycles(result, pending, t_end, idle_timeout_s, stop)
        finally:
            self._stop.set()
        result.clock_offset_s = self._offset
        result.report = self.skill.report() or {}
        result.link = self.link.counters.as_dict()
        return result

    def _cycles(self, result: SkillLoopResult, pending: list[Frame], t_end: float | None, idle_timeout_s: float,
                stop: threading.Event | None) -> str:
        while True:
            if stop is not None and stop.is_set():
                return "stopped"
            if t_end is not None and time.monotonic() >= t_end:
                return "duration"
            state = self.link.receive(idle_timeout_s if result.cycles else max(idle_timeout_s, 10.0), newest=True)
            if state is None:
                return "no state from the arm"
            offset = time.monotonic() - state.state.t_s
            self._offset = offset if self._offset is None else min(self._offset, offset)
            frames = self._arrived(pending)
            for f in frames:
                result.frames_delivered[f.camera_name] = result.frames_delivered.get(f.camera_name, 0) + 1
            cmd = self.skill.step(state.state, frames)
            if not isinstance(cmd, JointCommand):
                raise TypeError(f"skill {getattr(self.skill, 'name', '?')!r} returned {type(cmd).__name__}, expected JointCommand")
            finished = bool(getattr(self.skill, "finished", False))
            self.link.answer(state, cmd, finished)
            result.cycles += 1
            if finished:
                return "the skill finished"
