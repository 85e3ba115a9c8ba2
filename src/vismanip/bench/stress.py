"""The safety campaign: many short episodes of random commands of every kind against the lab's
arms, cameras off, to show that no limit violation reaches the physical arm (issue 16).

Each episode picks one of the lab's arms (the scenarios of :data:`STRESS_SCENARIOS`: the Panda,
the CRS A255, the OpenManipulator-X), starts at rest at the scenario's ready posture and, every
control period, sends a command drawn at random from every kind a skill may send, each held for
1-20 periods:

- a joint-velocity command up to 3x the joint speed limits;
- a position set-point up to 0.5 rad beyond the joint ranges;
- a trajectory sample (position and velocity) around the arm's posture, velocities up to 3x;
- a torque command up to 2x the motors' torques;
- no motion (an empty command);
- where the arm has a gripper, a random opening with it.

(A non-finite command is refused by name, ``ValueError``; it is a skill's bug, not a command,
and is not drawn.) The lab's limit stages (:mod:`vismanip.robot.limits`) shape or clip every
command and count what they changed; the safety monitor (:mod:`vismanip.sim.safety`) watches
what reaches the arm and what the arm does. A **violation reaching the arm** is a command check
of the monitor that trips (the servo's reference out of range or beyond the speed or
acceleration limit, a torque beyond the motor's). A **measured violation** (a joint pressed
into its range stop or spinning past its limit, an arm link in the floor, in itself or in a
prop) stops the arm and ends the episode, as a real controller would; those are counted by kind.
An exception in an episode is counted with its message (the target is none).
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass
from typing import Any, Iterator, Sequence

import numpy as np

from ..runtime import JointCommand
from ..sim.config import DriveConfig
from .scenario import task_kind

__all__ = ["STRESS_SCENARIOS", "COMMAND_KINDS", "StressJob", "random_command", "summarise"]

STRESS_SCENARIOS = ("standard", "kinect-intercept", "toss")
COMMAND_KINDS = ("velocity", "position", "trajectory", "torque", "empty")
COMMAND_CHECKS = ("command_position", "command_velocity", "command_acceleration", "command_torque")


def random_command(kind: str, robot, q: np.ndarray, rng: np.random.Generator, gripper: bool) -> JointCommand:
    """One random command of ``kind`` (module doc) for ``robot`` at posture ``q``."""
    n = robot.n
    opening = float(rng.uniform(0.0, 1.0)) if gripper and rng.random() < 0.3 else None
    if kind == "velocity":
        return JointCommand(qd=rng.uniform(-3.0, 3.0, n) * robot.qd_max, gripper=opening)
    if kind == "position":
        return JointCommand(q=rng.uniform(robot.q_min - 0.5, robot.q_max + 0.5), gripper=opening)
    if kind == "trajectory":
        return JointCommand(q=q + rng.normal(0.0, 0.1, n), qd=rng.uniform(-3.0, 3.0, n) * robot.qd_max, gripper=opening)
    if kind == "torque":
        tau = np.where(np.isfinite(robot.torque_max), robot.torque_max, 100.0)
        return JointCommand(torque=rng.uniform(-2.0, 2.0, n) * tau, gripper=opening)
    if kind == "empty":
        return JointCommand(gripper=opening)
    raise ValueError(f"kind: expected one of {COMMAND_KINDS}, got {kind!r}")


@dataclass(frozen=True)
class StressJob:
    """Episodes ``indices`` of a safety campaign with ``seed`` (episode ``i`` draws from
    ``SeedSequence([seed, i])``); ``duration_s`` each; ``torque_speed_line``: the motors'
    torque-speed line (``DriveConfig.torque_speed_line``)."""

    seed: int
    duration_s: float = 0.2
    torque_speed_line: bool = False
    kinds: tuple[str, ...] = COMMAND_KINDS

    def __post_init__(self) -> None:
        bad = [k for k in self.kinds if k not in COMMAND_KINDS]
        if bad or not self.kinds:
            raise ValueError(f"kinds: expected some of {', '.join(COMMAND_KINDS)}, got {', '.join(self.kinds) or 'none'}")

    def __call__(self, indices: list[int]) -> list[dict[str, Any]]:
        return list(self.run_here(indices))

    def run_here(self, indices: Sequence[int]) -> Iterator[dict[str, Any]]:
        worlds: dict[str, Any] = {}
        try:
            for i in indices:
                yield self._episode(int(i), worlds)
        finally:
            for _, w in worlds.values():
                w.close()

    def _world(self, name: str, worlds: dict):
        if name not in worlds:
            from dataclasses import replace

            from .campaign import build_world
            from .scenario import load_scenario

            sc = load_scenario(name)
            # cameras off: the episodes step the world themselves, and no frame is ever rendered
            sc = replace(sc, drive=replace(sc.drive or DriveConfig(), torque_speed_line=self.torque_speed_line))
            worlds[name] = (sc, build_world(sc))
        return worlds[name]

    def _episode(self, index: int, worlds: dict) -> dict[str, Any]:
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, index]))
        name = STRESS_SCENARIOS[int(rng.integers(len(STRESS_SCENARIOS)))]
        sc, world = self._world(name, worlds)
        robot = world.robot
        out: dict[str, Any] = {"index": index, "scenario": name, "robot": robot.name, "kinds": dict.fromkeys(self.kinds, 0)}
        t0 = time.process_time()
        try:
            # the scene as a trial of the scenario sets it (the cup, the ball), then random commands
            task = task_kind(sc).sample(sc, rng)
            world.reset(None if sc.robot.q_start is None else np.asarray(sc.robot.q_start), rng=rng)
            task.reset(world, rng)
            periods = int(math.ceil(self.duration_s / world.control_period))
            gripper = world.gripper_actuator >= 0 or world.hand is not None
            hold, kind, cmd = 0, "empty", JointCommand()
            for _ in range(periods):
                if hold == 0:  # a new segment: a kind, held for 1-20 periods
                    kind = self.kinds[int(rng.integers(len(self.kinds)))]
                    hold = int(rng.integers(1, 21))
                    out["kinds"][kind] += 1
                    cmd = random_command(kind, robot, world.arm_state().q, rng, gripper)
                elif kind == "trajectory":  # a trajectory's next sample, around where the arm is
                    cmd = random_command(kind, robot, world.arm_state().q, rng, gripper)
                hold -= 1
                world.command(cmd)
                for _ in range(world.steps_per_control):
                    world.step()
                if world.safety_stop is not None:
                    out["stopped_under"] = kind  # the kind of command the arm was under
                    break
            mon = world.safety
            out.update(counts=dict(mon.counts), stop=None if mon.stop is None else mon.stop.as_dict(),
                       clips=world.command_counts.as_dict(), sim_s=float(world.time), exception=None)
        except Exception as exc:  # counted, never hidden: the campaign's target is zero
            out.update(counts={}, stop=None, clips={}, sim_s=float(world.time),
                       exception=f"{type(exc).__name__}: {exc} ({traceback.format_exc(limit=2).splitlines()[-3].strip()})")
        out["cpu_s"] = time.process_time() - t0
        return out


def summarise(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's numbers: episodes per arm, commands by kind, clips, violations reaching the
    arm, measured violations and safety stops by kind, exceptions."""
    reaching = {k: sum(e["counts"].get(k, 0) for e in episodes) for k in COMMAND_CHECKS}
    stops: dict[str, int] = {}
    under: dict[str, int] = {}
    for e in episodes:
        if e["stop"] is not None:
            stops[e["stop"]["check"]] = stops.get(e["stop"]["check"], 0) + 1
            under[e.get("stopped_under", "?")] = under.get(e.get("stopped_under", "?"), 0) + 1
    clips: dict[str, int] = {}
    for e in episodes:
        for k, v in e["clips"].items():
            clips[k] = clips.get(k, 0) + int(v)
    kinds = {k: sum(e["kinds"].get(k, 0) for e in episodes) for k in COMMAND_KINDS if any(k in e["kinds"] for e in episodes)}
    by_robot: dict[str, int] = {}
    for e in episodes:
        by_robot[e["robot"]] = by_robot.get(e["robot"], 0) + 1
    return {
        "episodes": len(episodes),
        "episodes_by_robot": by_robot,
        "simulated_s": float(sum(e["sim_s"] for e in episodes)),
        "command_segments_by_kind": kinds,
        "control_periods": clips.get("periods", 0),
        "periods_clipped": clips.get("periods_clipped", 0),
        "clips_by_limit": {k: v for k, v in clips.items() if k not in ("periods", "periods_clipped") and v},
        "violations_reaching_the_arm": reaching,
        "violations_reaching_the_arm_total": int(sum(reaching.values())),
        "safety_stops_by_check": stops,
        "safety_stops_total": int(sum(stops.values())),
        "safety_stops_by_command_kind": under,
        "exceptions": [{"index": e["index"], "scenario": e["scenario"], "exception": e["exception"]}
                       for e in episodes if e["exception"]],
        "cpu_s_per_episode_median": float(np.median([e["cpu_s"] for e in episodes])) if episodes else None,
    }
