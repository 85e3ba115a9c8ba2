"""The episode runner: steps physics, renders and delivers frames, calls the skill.

Timing (docs/DESIGN.md): physics at its own step (1 ms default); every camera frame is rendered
at its capture time(s) and handed to the skill at ``t_arrival_s``; the skill's ``step`` runs at
the control rate (500 Hz default) and its command is applied through the arm's limits until
the next call. The runner is task-agnostic: what is in the scene at the start, when the episode
ends and how it is scored is the business of the episode task it is given (the
:class:`EpisodeTask` protocol; the task kinds of :mod:`vismanip.tasks` make them).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol

import numpy as np

from ..estimation.ballistics import drag_constant
from ..runtime import BallInfo, Frame, JointCommand, Skill, SkillContext, ToolInfo
from .scene import PADDLE_RADIUS_M, cup_tool_info
from .world import World

__all__ = ["EpisodeOutcome", "EpisodeResult", "EpisodeTask", "Recording", "make_context", "run_episode"]

log = logging.getLogger(__name__)


class EpisodeOutcome(Protocol):
    """What :meth:`EpisodeTask.outcome` returns (:class:`vismanip.tasks.TaskOutcome`)."""

    success: bool
    metrics: dict[str, Any]

    @property
    def reason(self) -> str: ...

    @property
    def kind(self) -> Enum: ...  # the kind's OutcomeKind member; results record its name


class EpisodeTask(Protocol):
    """What the runner needs of one episode's task (made by a task kind, :mod:`vismanip.tasks`).

    ``duration_s`` bounds the episode; ``reset`` puts the objects in place after the world is
    reset; ``after_step`` is called after every physics step and returns True to end the
    episode early (with :attr:`ended_by` saying why); ``outcome`` scores the final state
    (``skill_report`` lets a physical miss carry the skill's own reason, e.g. "lost");
    ``as_dict`` describes the trial (the throw, the cup's place) for the results.
    """

    duration_s: float
    ended_by: str

    def reset(self, world: World, rng: np.random.Generator) -> None: ...

    def after_step(self, world: World) -> bool: ...

    def outcome(self, world: World, skill_report: dict[str, Any]) -> EpisodeOutcome: ...

    def as_dict(self) -> dict[str, Any]: ...


@dataclass
class Recording:
    """What an episode recorded for plots and videos (only when asked)."""

    t_s: list[float] = field(default_factory=list)
    ball_m: list[np.ndarray] = field(default_factory=list)
    tool_m: list[np.ndarray] = field(default_factory=list)
    tool_axis: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    observer: list[tuple[float, np.ndarray]] = field(default_factory=list)
    camera_frames: dict[str, list[Frame]] = field(default_factory=dict)


@dataclass
class EpisodeResult:
    """Outcome of one episode (JSON-friendly through :meth:`as_dict`).

    ``outcome`` is the task's outcome kind (an :class:`~vismanip.tasks.OutcomeKind` value),
    ``reason`` its text with the detail; the task's own numbers (its headline distance among
    them) are in ``metrics``.
    """

    success: bool
    reason: str
    outcome: str
    clipped_commands: int
    control_cycles: int
    clip_counts: dict[str, int]
    ended_by: str
    sim_s: float
    wall_s: float
    timing_s: dict[str, float]
    frames_delivered: int
    frames_dropped: int
    task: dict[str, Any] | None
    skill_report: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)
    recording: Recording | None = None
    camera_paths: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("recording", "camera_paths")}
        return d


class _WorldTruth:
    """Ground truth adapter, given only to oracle skills."""

    def __init__(self, world: World) -> None:
        self._world = world

    def ball_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._world.ball_state()


def make_context(world: World, skill: Skill, rng: np.random.Generator, extras: dict | None = None,
                 task: EpisodeTask | None = None) -> SkillContext:
    """The :class:`SkillContext` of ``world`` for ``skill`` (truth only if it ``uses_truth``).

    A task may add to it: ``task.truth(world)`` (the truth an oracle of that task reads, e.g.
    the target object's mesh and pose) and ``task.user(world)`` (the person who points at the
    target, :class:`vismanip.runtime.User`)."""
    truth = _truth(world, task) if getattr(skill, "uses_truth", False) else None
    user = task.user(world) if hasattr(task, "user") else None
    if hasattr(world, "skill_context"):  # a lab that tells skills its own things (the aerial lab)
        return world.skill_context(rng, extras, truth, user)
    parts = world.parts
    ball = None
    if parts.ball is not None:
        b = parts.ball
        k = drag_constant(b.radius_m, b.mass_kg, b.drag_coefficient, b.air_density)
        cal = getattr(world, "calibration", None)
        if cal is not None and cal.drag_k is not None:
            k = cal.drag_k  # the calibrated (nominal, with its spread) value, not the truth
        ball = BallInfo(b.radius_m, b.mass_kg, k)
    tool = None
    if parts.robot_config.tool == "cup":
        tool = cup_tool_info(parts.cup)[1]
    elif parts.robot_config.tool == "paddle":
        tool = ToolInfo("paddle", world.scene.T_ee_tool, radius_m=PADDLE_RADIUS_M)
    elif world.scene.T_ee_tool is not None:
        tool = ToolInfo(parts.robot_config.tool, world.scene.T_ee_tool)
    return SkillContext(
        robot=world.robot,
        T_world_base=world.scene.T_world_base,
        control_period_s=1.0 / parts.physics.control_rate_hz,
        cameras={name: cam.info() for name, cam in world.cameras.items()},
        ball=ball,
        tool=tool,
        gravity=np.asarray(parts.physics.gravity, dtype=float),
        rng=rng,
        truth=truth,
        extras=dict(extras or {}),
        user=user,
    )


def _truth(world: World, task: EpisodeTask | None):
    return task.truth(world) if hasattr(task, "truth") else _WorldTruth(world)


def run_episode(
    world: World,
    skill: Skill,
    task: EpisodeTask,
    rng: np.random.Generator | None = None,
    q0: np.ndarray | None = None,
    record: bool = False,
    observer_rate_hz: float = 30.0,
    extras: dict | None = None,
    clock=time.perf_counter,
) -> EpisodeResult:
    """Run one episode (see module doc).

    Parameters
    ----------
    world : the lab (reset here).
    skill : the skill under test.
    task : what the episode is (an :class:`EpisodeTask`, e.g. ``vismanip.tasks.catch.CatchTask``).
    rng : randomness of this episode (camera noise, drops, skill's rng).
    q0 : initial joint positions (default: the arm's home).
    record : keep trajectories, camera frames and observer images for videos and plots.
    observer_rate_hz : frame rate of the recorded outside view.
    extras : ``SkillContext.extras`` (what the task kind tells skills).
    clock : the clock of the stage timings (``EpisodeResult.timing_s``: physics, render, skill,
        command, s); ``time.thread_time`` gives this thread's CPU time (``vismanip speed``).
    """
    wall0 = time.perf_counter()
    rng = rng or np.random.default_rng(0)
    world.reset(q0, rng=np.random.default_rng(rng.integers(2**63)))
    task.reset(world, np.random.default_rng(rng.integers(2**63)))
    ctx = make_context(world, skill, np.random.default_rng(rng.integers(2**63)), extras, task)
    skill.reset(ctx)
    loop = _EpisodeLoop(world, skill, record, observer_rate_hz, clock)
    loop.run(task)
    return loop.result(task, wall0)


class _EpisodeLoop:
    """The stepping of one episode: frames in flight, control cycles, timings, recording."""

    def __init__(self, world: World, skill: Skill, record: bool, observer_rate_hz: float, clock=time.perf_counter) -> None:
        self.world = world
        self.clock = clock
        self.skill = skill
        self.rec = Recording() if record else None
        self.obs_every = max(1, int(round(1.0 / (observer_rate_hz * world.dt))))
        self.queue: list[Frame] = []
        self.timing = {"physics": 0.0, "render": 0.0, "skill": 0.0, "command": 0.0}
        self.cycles = 0
        self.delivered = 0
        # a skill that declares it never looks at images (the oracle) gets none rendered, and one
        # that names the cameras it looks at (``cameras_used``) gets only those: it saves the
        # render time in campaigns; recorded episodes always render every camera
        used = getattr(skill, "cameras_used", None)
        if not (record or getattr(skill, "uses_cameras", True)):
            self.cameras = []
        else:
            self.cameras = [c for name, c in world.cameras.items() if record or used is None or name in used]

    def run(self, task: EpisodeTask) -> None:
        world = self.world
        spc = world.steps_per_control
        n_steps = int(math.ceil(task.duration_s / world.dt - 1e-9))
        self._cameras_after_step()
        for step in range(n_steps):
            if step % spc == 0:
                self._control_cycle(world.time)
                if getattr(self.skill, "finished", False):
                    # the skill has given up (it holds still from now on): nothing left to watch
                    task.ended_by = "the skill finished"
                    break
            t0 = self.clock()
            world.step()
            self.timing["physics"] += self.clock() - t0
            self._cameras_after_step()
            if self.rec is not None and world.step_count % self.obs_every == 0:
                self._record_observer()
            if getattr(world, "safety_stop", None) is not None:
                # the arm's controller stopped it (sim/safety.py): the world brakes, the episode ends
                task.ended_by = "safety stop"
                break
            if task.after_step(world):
                break

    def _cameras_after_step(self) -> None:
        """Render the frames whose capture falls in the last step; queue them until arrival."""
        world = self.world
        if not self.cameras:
            return
        t0 = self.clock()
        for cam in self.cameras:
            for f in cam.on_step(world.step_count, world.data, world.renderer):
                self.queue.append(f)
                if self.rec is not None:
                    self.rec.camera_frames.setdefault(f.camera_name, []).append(f)
        self.timing["render"] += self.clock() - t0

    def _control_cycle(self, t: float) -> None:
        """Deliver the frames that have arrived, call the skill, apply its command."""
        world = self.world
        self.cycles += 1
        ready = [f for f in self.queue if f.t_arrival_s <= t + 1e-9]
        if ready:
            self.queue = [f for f in self.queue if f.t_arrival_s > t + 1e-9]
            self.delivered += len(ready)
        state = world.arm_state()
        t0 = self.clock()
        cmd = self.skill.step(state, ready)
        t1 = self.clock()
        self.timing["skill"] += t1 - t0
        if not isinstance(cmd, JointCommand):
            raise TypeError(f"skill {self.skill.name!r} returned {type(cmd).__name__}, expected JointCommand")
        world.command(cmd)  # the lab's arm controller: the limit filter (robot/limits.py)
        self.timing["command"] += self.clock() - t1
        if self.rec is not None:
            self._record_state(t, state.q)

    def _record_state(self, t: float, q: np.ndarray) -> None:
        rec, world = self.rec, self.world
        rec.t_s.append(t)
        if world.ball_body >= 0:
            rec.ball_m.append(world.ball_state()[0])
        if world.tool_site >= 0:
            T_tool = world.T_world_tool()
            rec.tool_m.append(T_tool[:3, 3].copy())
            rec.tool_axis.append(T_tool[:3, 2].copy())
        rec.q.append(q)

    def _record_observer(self) -> None:
        world = self.world
        t0 = self.clock()
        img, _ = world.renderer.render(world.data, "observer", *world.observer_size)
        self.rec.observer.append((world.time, img))
        self.timing["render"] += self.clock() - t0

    def result(self, task: EpisodeTask, wall0: float) -> EpisodeResult:
        world = self.world
        report = self.skill.report() or {}
        out = task.outcome(world, report)
        success, reason, outcome, metrics = out.success, out.reason, out.kind.name, dict(out.metrics)
        monitor = getattr(world, "safety", None)
        if monitor is not None:
            metrics["safety"] = monitor.as_dict()
            if monitor.stop is not None:  # whatever the task would say, the arm was stopped
                success, reason, outcome = False, "safety stop", "SAFETY_STOP"
        return EpisodeResult(
            success=success,
            reason=reason,
            outcome=outcome,
            clipped_commands=world.command_counts.periods_clipped,
            control_cycles=self.cycles,
            clip_counts=world.command_counts.as_dict(),
            ended_by=task.ended_by,
            sim_s=world.time,
            wall_s=time.perf_counter() - wall0,
            timing_s=self.timing,
            frames_delivered=self.delivered,
            frames_dropped=sum(c.frames_dropped for c in world.cameras.values()),
            task=task.as_dict(),
            skill_report=report,
            metrics=metrics,
            recording=self.rec,
            camera_paths={
                name: (np.array(c.path_t), np.array(c.path_T).reshape(-1, 4, 4)) for name, c in world.cameras.items()
            },
        )
