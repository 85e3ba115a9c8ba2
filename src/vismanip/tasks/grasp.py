"""Task kind "grasp": the Panda with the Franka Hand grasps an object nobody modelled from a
cluttered table, pointed at by a person's click (the SAM system, papers/001).

Scenario ``tabletop`` (``bench/scenarios/tabletop.toml``) uses it; its ``[task_options]`` table
is :class:`GraspOptions`.

Each trial stands 3-6 objects of the library (the 8 YCB objects, and any mesh given in
``objects``) on the table at random, non-overlapping places, lets them settle
(:mod:`vismanip.sim.tabletop`), and picks the target (among ``targets``, default: the user's
meshes if any, else every object). The person (:class:`vismanip.sim.user.SimulatedUser`)
clicks on it in whatever view the skill shows them.

Scoring is physical, like the YCB grasping protocol (Calli et al. 2015): the target must be
lifted at least ``protocol.lift_m`` above where it rested, without touching the table, and held
there ``protocol.hold_s``; then the wrist is shaken (the last joint swung back and forth by the
skill, the task measures the swing) and the object must still be held at the end. Nothing is
welded or attached by code: the object is held by the pads' friction alone. The first stage is
scored alone too: when the skill reports the end of its first stage (``ReportKey.FIRST_STAGE_END_S``),
was the target entirely inside the eye-in-hand camera's view (every vertex of its mesh in front
of the camera and inside the image)?

Skill extras (``SkillContext.extras["grasp"]``): the camera roles (wide view, eye-in-hand, the
stereo rig), the hand's figures and the protocol. Not the objects, their number or the target.
The oracle reads :class:`GraspTruth` (the target's mesh and pose, every object's pose).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from enum import unique
from typing import Any

import mujoco
import numpy as np

from ..config import check_choice, check_nonnegative, check_positive, from_dict
from ..errors import ConfigError
from ..runtime import ReportKey
from ..sim.camera import optical_pose
from ..sim.franka_hand import (
    HAND_PAD_GEOMS,
    FrankaHandConfig,
    HandController,
    hand_hook,
)
from ..sim.objects import YCB_OBJECTS, ObjectModel, load_mesh_object, ycb_object
from ..sim.tabletop import (
    Placement,
    TableConfig,
    object_pose,
    place_objects,
    sample_placement,
    set_masses,
    settle,
    tabletop_hook,
)
from ..sim.user import SimulatedUser
from ..sim.world import World
from .base import OutcomeKind, TaskKind, TaskOutcome

__all__ = [
    "GraspKind",
    "GraspOptions",
    "GraspOutcome",
    "GraspProtocol",
    "GraspTask",
    "GraspTruth",
    "UserObject",
    "object_library",
    "options_of",
]


@dataclass(frozen=True)
class UserObject:
    """A user's mesh (``--object PATH``): OBJ or STL in metres, an optional PNG texture for an
    OBJ with texture coordinates, an optional mass (kg) and name."""

    path: str
    texture: str | None = None
    mass_kg: float | None = None
    name: str | None = None


@dataclass(frozen=True)
class GraspProtocol:
    """The physical test of a grasp (module doc).

    lift_m : the object's rise above its resting place that counts as lifted, m (10 cm).
    hold_s : how long it must stay lifted before the shake, s (2 s).
    shake_amplitude_rad : the swing of the last joint the skill performs, each way, rad.
    shake_cycles : back-and-forth swings.
    shake_period_s : duration of one swing, s.
    min_swing_rad : the swing the task must measure (peak to peak of the last joint while
        lifted, after the hold) for the shake to count, rad.
    grip_force_n : the grasp force per finger skills ask for by default, N.
    """

    lift_m: float = 0.10
    hold_s: float = 2.0
    shake_amplitude_rad: float = 0.6
    shake_cycles: int = 2
    shake_period_s: float = 1.0
    min_swing_rad: float = 0.8
    grip_force_n: float = 15.0

    def __post_init__(self) -> None:
        for name in ("lift_m", "hold_s", "shake_period_s", "grip_force_n"):
            check_positive(f"task_options.protocol.{name}", getattr(self, name))
        check_nonnegative("task_options.protocol.shake_amplitude_rad", self.shake_amplitude_rad)
        check_nonnegative("task_options.protocol.min_swing_rad", self.min_swing_rad)

    @property
    def shake_s(self) -> float:
        return 2 * self.shake_cycles * self.shake_period_s


@dataclass(frozen=True)
class GraspOptions:
    """``[task_options]`` of a "grasp" scenario (see module doc).

    table : the table and the clutter (:class:`~vismanip.sim.tabletop.TableConfig`).
    ycb : the YCB objects in the library.
    objects : the user's meshes in the library.
    targets : which objects may be the target (empty: the user's meshes if any, else all).
    wide_camera, hand_camera : the eye-to-hand wide view and the eye-in-hand camera.
    stereo_cameras : the eye-in-hand stereo rig (left, right); empty names: no rig.
    click_sigma_px : the person's click noise, px.
    hand : the Franka Hand (:class:`~vismanip.sim.franka_hand.FrankaHandConfig`).
    protocol : the grasp test (:class:`GraspProtocol`).
    duration_s : longest episode, s.
    settle_max_s : longest settling of the clutter before the episode, s.
    score : "grasp" (success = lifted, held and shaken) or "first_stage" (success = the target
        entirely inside the eye-in-hand view when the skill's first stage ends: the first stage
        scored alone, Sec. II).
    """

    table: TableConfig = field(default_factory=TableConfig)
    ycb: tuple[str, ...] = YCB_OBJECTS
    objects: tuple[UserObject, ...] = ()
    targets: tuple[str, ...] = ()
    wide_camera: str = "wide"
    hand_camera: str = "hand"
    stereo_cameras: tuple[str, str] = ("stereo_left", "stereo_right")
    click_sigma_px: float = 2.0
    hand: FrankaHandConfig = field(default_factory=FrankaHandConfig)
    protocol: GraspProtocol = field(default_factory=GraspProtocol)
    duration_s: float = 40.0
    settle_max_s: float = 1.5
    score: str = "grasp"

    def __post_init__(self) -> None:
        check_choice("task_options.score", self.score, ("grasp", "first_stage"))
        for name in self.ycb:
            if name not in YCB_OBJECTS:
                raise ConfigError(f"task_options.ycb: unknown YCB object {name!r}; expected some of {list(YCB_OBJECTS)}")
        check_nonnegative("task_options.click_sigma_px", self.click_sigma_px)
        check_positive("task_options.duration_s", self.duration_s)
        check_positive("task_options.settle_max_s", self.settle_max_s)


@functools.lru_cache(maxsize=64)
def _user_object(obj: UserObject) -> ObjectModel:
    return load_mesh_object(obj.path, texture=obj.texture, mass_kg=obj.mass_kg, name=obj.name)


def object_library(opts: GraspOptions) -> list[ObjectModel]:
    """The objects of the scene: the YCB ones, then the user's meshes."""
    lib = [ycb_object(n) for n in opts.ycb] + [_user_object(o) for o in opts.objects]
    names = [o.name for o in lib]
    if len(set(names)) != len(names):
        raise ConfigError(f"task_options.objects: object names must be unique, got {names}")
    return lib


def _target_names(opts: GraspOptions, lib: list[ObjectModel]) -> list[str]:
    names = [o.name for o in lib]
    if opts.targets:
        for t in opts.targets:
            if t not in names:
                raise ConfigError(f"task_options.targets: {t!r} is not in the library {names}")
        return list(opts.targets)
    if opts.objects:
        return [o.name for o in lib[len(opts.ycb):]]
    return names


def with_objects(scenario, objects: list[dict[str, Any]]):
    """A copy of the grasp ``scenario`` whose library has the user's ``objects`` (dicts of
    :class:`UserObject` fields) and whose targets are those objects."""
    import dataclasses

    opts = dict(scenario.task_options)
    opts["objects"] = list(opts.get("objects", [])) + list(objects)
    opts.pop("targets", None)
    out = dataclasses.replace(scenario, task_options=opts)
    options_of(out)  # validates (and names a bad file) now rather than in a worker
    object_library(options_of(out))
    return out


def options_of(scenario) -> GraspOptions:
    """The validated :class:`GraspOptions` of a "grasp" scenario (cameras and tool checked)."""
    opts = from_dict(GraspOptions, dict(scenario.task_options), "task_options")
    cams = {c.name: c for c in scenario.cameras}
    for attr, mount in (("wide_camera", "world"), ("hand_camera", "hand")):
        name = getattr(opts, attr)
        if name not in cams:
            raise ConfigError(f"task_options.{attr}: no camera {name!r} in [[cameras]] (have {sorted(cams)})")
        if cams[name].mount != mount:
            raise ConfigError(f"task_options.{attr}: camera {name!r} must be mounted on the {mount}, got {cams[name].mount!r}")
    for name in opts.stereo_cameras:
        if name and name not in cams:
            raise ConfigError(f"task_options.stereo_cameras: no camera {name!r} in [[cameras]] (have {sorted(cams)})")
    if scenario.robot.tool != "hand":
        raise ConfigError(f"robot.tool: a grasp scenario needs tool = 'hand', got {scenario.robot.tool!r}")
    if scenario.ball.present:
        raise ConfigError("ball.present: a grasp scenario has no ball (set present = false)")
    return opts


class GraspTruth:
    """What the grasp oracle reads (ORACLE: ground truth, never a vision result): the target's
    mesh in its frame and its pose now, and every object's pose and mesh on the table."""

    def __init__(self, world: World, task: GraspTask) -> None:
        self._world = world
        self._task = task
        self.target: ObjectModel = task.target
        self.table_height_m: float = task.opts.table.top_height_m

    def ball_state(self) -> tuple[np.ndarray, np.ndarray]:
        raise ValueError("GraspTruth: the tabletop lab has no ball")

    def T_world_target(self) -> np.ndarray:
        return object_pose(self._world.model, self._world.data, self.target)

    def objects(self) -> list[tuple[ObjectModel, np.ndarray]]:
        """Every object on the table with its pose T_world_obj."""
        m, d = self._world.model, self._world.data
        return [(o, object_pose(m, d, o)) for o in self._task.on_table]


@unique
class GraspOutcome(OutcomeKind):
    """What happened to the target (:meth:`GraspTask.outcome`)."""

    HELD = "lifted, held and shaken"
    DROPPED_IN_SHAKE = "dropped during the shake"
    NOT_SHAKEN = "held, but the wrist was not shaken"
    DROPPED = "lifted, dropped before {detail} s"
    NOT_LIFTED = "never lifted {detail}"
    TARGET_HIDDEN = "the person could not see the target"
    SKILL_GAVE_UP = "the skill gave up"
    IN_VIEW = "first stage: the target inside the eye-in-hand view"
    NOT_IN_VIEW = "first stage: the target not entirely inside the eye-in-hand view"


class GraspTask:
    """One grasping episode (module doc). Built by :meth:`GraspKind.sample`."""

    def __init__(self, opts: GraspOptions, library: list[ObjectModel], placement: Placement,
                 hand_camera: str, wide_camera: str) -> None:
        self.opts = opts
        self.library = library
        self.placement = placement
        self.target = next(o for o in library if o.name == placement.target)
        self.on_table = [o for o in library if o.name in placement.names]
        self.hand_camera = hand_camera
        self.wide_camera = wide_camera
        self.duration_s = opts.duration_s
        self.ended_by = "time"
        self._user: SimulatedUser | None = None

    # ------------------------------------------------------------------ protocol
    def reset(self, world: World, rng: np.random.Generator) -> None:
        m, d = world.model, world.data
        if world.hand is None:
            world.attach_hand(HandController(m, self.opts.hand))
        world.hand.reset()
        for name in ("hand_finger_left", "hand_finger_right"):
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = self.opts.hand.max_width_m / 2.0
        set_masses(m, self.library)
        place_objects(m, d, self.library, self.placement, self.opts.table)
        self.settled = settle(world, self.library, self.placement, max_s=self.opts.settle_max_s)
        self._target_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.target.body_name)
        self._target_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self._target_body}
        self._table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self._pads = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in HAND_PAD_GEOMS}
        self._hand_cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, self.hand_camera)
        self.T_rest = object_pose(m, d, self.target)
        self._user = SimulatedUser(world, self._target_body, np.random.default_rng(rng.integers(2**63)),
                                   sigma_px=self.opts.click_sigma_px)
        self._watch = _LiftWatch(self.opts.protocol, self.T_rest[2, 3])
        self._snapshots: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._q7: list[tuple[float, float]] = []
        self.ended_by = "time"

    def user(self, world: World) -> SimulatedUser:
        return self._user

    def truth(self, world: World) -> GraspTruth:
        return GraspTruth(world, self)

    def _contacts(self, world: World) -> tuple[bool, int]:
        """(target touches the table, number of pads touching the target)."""
        d = world.data
        table = False
        pads = set()
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            if g1 in self._target_geoms:
                other = g2
            elif g2 in self._target_geoms:
                other = g1
            else:
                continue
            if other == self._table:
                table = True
            elif other in self._pads:
                pads.add(other)
        return table, len(pads)

    def after_step(self, world: World) -> bool:
        t = world.time
        step = world.step_count
        if step % 10 == 0:  # every 10 physics steps is plenty for lift and shake
            T = object_pose(world.model, world.data, self.target)
            table, pads = self._contacts(world)
            q7 = float(world.arm_state().q[-1])
            self._q7.append((t, q7))
            if self._watch.update(t, T, table, pads, q7, world.T_world_tool()[:3, 3]):
                self.ended_by = self._watch.ended_by
                return True
        if step % 25 == 0:
            self._snapshots.append((t, self._camera_pose(world), object_pose(world.model, world.data, self.target)))
        return False

    def _camera_pose(self, world: World) -> np.ndarray:
        return optical_pose(world.data, self._hand_cam)

    def _in_hand_view(self, world: World, t: float) -> bool | None:
        """Was the target entirely inside the eye-in-hand view at ``t``? (None: no snapshot)."""
        if not self._snapshots:
            return None
        k = int(np.argmin([abs(s[0] - t) for s in self._snapshots]))
        _, T_world_cam, T_world_obj = self._snapshots[k]
        cam = world.cameras[self.hand_camera].intrinsics
        v = self.target.vertices[:: max(1, len(self.target.vertices) // 400)]
        p_world = v @ T_world_obj[:3, :3].T + T_world_obj[:3, 3]
        p_cam = (p_world - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
        if np.any(p_cam[:, 2] <= 0.01):
            return False
        u = cam.fx * p_cam[:, 0] / p_cam[:, 2] + cam.cx
        w = cam.fy * p_cam[:, 1] / p_cam[:, 2] + cam.cy
        return bool(np.all((u >= 0) & (u <= cam.width - 1) & (w >= 0) & (w <= cam.height - 1)))

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcome:
        w = self._watch
        metrics: dict[str, Any] = {
            "target": self.target.name,
            "target_textured": self.target.textured,
            "n_objects": len(self.placement.names),
            "settle_s": self.settled.settle_s,
            "lift_max_m": w.lift_max,
            "held_s": w.longest_hold,
            "swing_rad": w.swing,
            "clicks": self._user.clicks if self._user else 0,
        }
        if w.t_first_lift is not None:
            metrics["time_to_lift_s"] = w.t_first_lift
        if w.grasp_offset_m is not None:
            metrics["grasp_offset_m"] = w.grasp_offset_m
        t1 = skill_report.get(ReportKey.FIRST_STAGE_END_S)
        if t1 is not None:
            metrics["first_stage_end_s"] = float(t1)
            metrics["first_stage_in_view"] = self._in_hand_view(world, float(t1))
        if self.opts.score == "first_stage":
            kind, detail = self._first_stage_kind(skill_report, metrics.get("first_stage_in_view"))
            return TaskOutcome(success=kind is GraspOutcome.IN_VIEW, kind=kind, detail=detail, metrics=metrics)
        kind, detail = self._outcome_kind(skill_report)
        return TaskOutcome(success=kind is GraspOutcome.HELD, kind=kind, detail=detail, metrics=metrics)

    def _first_stage_kind(self, report: dict[str, Any], in_view: bool | None) -> tuple[GraspOutcome, str]:
        if in_view:
            return GraspOutcome.IN_VIEW, ""
        if in_view is None and report.get(ReportKey.FAILURE_REASON):
            return GraspOutcome.SKILL_GAVE_UP, str(report[ReportKey.FAILURE_REASON])
        return GraspOutcome.NOT_IN_VIEW, ""

    def _outcome_kind(self, report: dict[str, Any]) -> tuple[GraspOutcome, str]:
        w, p = self._watch, self.opts.protocol
        if w.held_and_shaken:
            return GraspOutcome.HELD, ""
        if w.longest_hold >= p.hold_s:
            return (GraspOutcome.DROPPED_IN_SHAKE, "") if w.dropped_after_hold else (GraspOutcome.NOT_SHAKEN, "")
        if w.t_first_lift is not None:
            return GraspOutcome.DROPPED, f"{p.hold_s:g}"
        if self._user is not None and self._user.clicks == 0 and report.get(ReportKey.FAILURE_REASON) == "no click":
            return GraspOutcome.TARGET_HIDDEN, ""
        if report.get(ReportKey.FAILURE_REASON):
            return GraspOutcome.SKILL_GAVE_UP, str(report[ReportKey.FAILURE_REASON])
        return GraspOutcome.NOT_LIFTED, f"{p.lift_m * 100:g} cm"

    def as_dict(self) -> dict[str, Any]:
        return {"kind": "grasp", **self.placement.as_dict()}


class _LiftWatch:
    """Lift, hold and shake of the target against time (the scoring of :class:`GraspTask`)."""

    def __init__(self, protocol: GraspProtocol, z_rest: float) -> None:
        self.p = protocol
        self.z_rest = z_rest
        self.lift_max = 0.0
        self.t_first_lift: float | None = None
        self.lift_since: float | None = None
        self.longest_hold = 0.0
        self.hold_done_t: float | None = None
        self.q7_after_hold: list[float] = []
        self.swing = 0.0
        self.held_and_shaken = False
        self.dropped_after_hold = False
        self.grasp_offset_m: float | None = None
        self.ended_by = "time"

    def update(self, t: float, T_obj: np.ndarray, on_table: bool, pads: int, q7: float, p_tcp: np.ndarray) -> bool:
        lift = float(T_obj[2, 3] - self.z_rest)
        self.lift_max = max(self.lift_max, lift)
        lifted = lift >= self.p.lift_m and not on_table and pads >= 1
        if lifted:
            if self.t_first_lift is None:
                self.t_first_lift = t
                self.grasp_offset_m = float(np.linalg.norm(p_tcp - T_obj[:3, 3]))
            self.lift_since = t if self.lift_since is None else self.lift_since
            self.longest_hold = max(self.longest_hold, t - self.lift_since)
            if self.hold_done_t is None and t - self.lift_since >= self.p.hold_s:
                self.hold_done_t = t
            if self.hold_done_t is not None:
                self.q7_after_hold.append(q7)
                self.swing = float(max(self.q7_after_hold) - min(self.q7_after_hold))
                if self.swing >= self.p.min_swing_rad and t - self.hold_done_t >= self.p.shake_s + 0.5:
                    self.held_and_shaken = True
                    self.ended_by = "held and shaken"
                    return True
        else:
            if self.hold_done_t is not None and self.lift_since is not None:
                self.dropped_after_hold = True
                self.ended_by = "dropped"
                return True
            self.lift_since = None
        return False


class GraspKind(TaskKind):
    """Task kind ``grasp`` (see module doc); ``[task_options]`` is :class:`GraspOptions`."""

    name = "grasp"
    description = "the Panda with the Franka Hand grasps an unmodelled object from a cluttered table after one click (papers/001)"
    options_type = GraspOptions
    error_metric = "grasp_offset_m"
    error_label = "TCP to object centre at lift"

    def options(self, scenario) -> GraspOptions:
        return options_of(scenario)

    def scene_hooks(self, scenario) -> list:
        """The hand, the table and every object of the library."""
        from ..robot.models import get_robot

        opts = options_of(scenario)
        return [hand_hook(get_robot(scenario.robot.name), opts.hand), tabletop_hook(object_library(opts), opts.table)]

    def sample(self, scenario, rng: np.random.Generator) -> GraspTask:
        """A trial: the clutter and the target (module doc)."""
        opts = options_of(scenario)
        lib = object_library(opts)
        targets = _target_names(opts, lib)
        target = targets[int(rng.integers(len(targets)))]
        placement = sample_placement(lib, opts.table, rng, target=target)
        return GraspTask(opts, lib, placement, opts.hand_camera, opts.wide_camera)

    def skill_extras(self, scenario, task) -> dict[str, Any]:
        """Camera roles, the hand and the protocol (module doc); nothing about the objects."""
        opts = options_of(scenario)
        p, h = opts.protocol, opts.hand
        return {
            "grasp": {
                "wide_camera": opts.wide_camera,
                "hand_camera": opts.hand_camera,
                "stereo_cameras": [c for c in opts.stereo_cameras if c],
                "hand": {"max_width_m": h.max_width_m, "continuous_force_n": h.continuous_force_n,
                         "max_speed_mps": h.max_speed_mps},
                "protocol": {"lift_m": p.lift_m, "hold_s": p.hold_s, "shake_amplitude_rad": p.shake_amplitude_rad,
                             "shake_cycles": p.shake_cycles, "shake_period_s": p.shake_period_s,
                             "grip_force_n": p.grip_force_n},
            }
        }

    def summary(self, per_trial_metrics: list[dict[str, Any]]) -> dict[str, Any] | None:
        """The first stage's in-view rate over all trials (a first stage that failed counts as
        not in view) and over those whose first stage ended; trials per target object."""
        ended = [m["first_stage_in_view"] for m in per_trial_metrics if m.get("first_stage_in_view") is not None]
        out: dict[str, Any] = {"first_stage_ended": len(ended)}
        if ended:
            out["first_stage_in_view_rate"] = float(np.sum(ended)) / max(len(per_trial_metrics), 1)
            out["first_stage_in_view_rate_of_ended"] = float(np.mean(ended))
        targets: dict[str, int] = {}
        for m in per_trial_metrics:
            targets[str(m.get("target"))] = targets.get(str(m.get("target")), 0) + 1
        out["trials_per_target"] = dict(sorted(targets.items()))
        return out
