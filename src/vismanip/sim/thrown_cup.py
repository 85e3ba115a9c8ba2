"""The interception task of papers/004 (Haselirad's thesis) in the lab: a thrown plastic cup,
the CRS arm's working volume, and the scoring of an interception.

Scene additions (scene hooks, :func:`cup_hook`, :func:`backdrop_hook`, :func:`volume_hook`):

- the thrown cup: a free body "thrown_cup" with one convex mesh, the outer frustum of a
  plastic tumbler (bottom radius, top radius, height; the opening is not modelled: a darker
  inside would break the uniform colour the blur analysis relies on). Contact group "ball"
  (it touches the arm, the paddle, the floor).
  Air drag ``F = -1/2 rho Cd A |v| v`` is applied by the task every step (the lab applies
  drag only to its ball). A single uniform colour: the blur analysis profiles the contrast
  against the background (papers/004, Ch. II: "the background must be clean").
- a clean backdrop: a matte wall behind the working volume as seen from the camera, beyond
  the Kinect's depth range (no depth return), so the RGB background is uniform;
- the working volume as a site of type box (group 5, never rendered, not physical), so the
  model carries the box that the task scores against.

:class:`InterceptTask` (the :class:`~vismanip.sim.tasks.Task` protocol) places the cup at its
launch state, applies the drag, reads MuJoCo's contacts every physics step and scores:

- success ("intercepted"): a contact between the paddle geom and the cup while the cup's
  centre is inside the working volume (Ch. III-IV: "the robot's working volume ... the
  end-effector is at the centre of this volume"; the issue's definition of an interception);
- "never entered the working volume": the cup's centre was never inside the box, so no
  interception is possible (the thesis' "operator error", Ch. IV);
- "hit outside the working volume": the paddle touched the cup, but only outside the box;
- "missed" (or the skill's own ``failure_reason``: "not detected", "unreachable", ...).

Metrics: contact time, miss distance (the least paddle-to-cup surface distance while the cup
was inside the volume, from ``mj_geomDistance``), time inside the volume, and the error of the
skill's first velocity estimate against the true velocity at its capture time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import mujoco
import numpy as np

from ..config import check_positive, check_range, check_vector
from ..errors import ConfigError
from ..robot.models.crs_catalyst5 import WorkingVolume
from .scene import CONTACT
from .world import World

__all__ = [
    "ThrownCupConfig",
    "CupThrow",
    "InterceptTask",
    "cup_hook",
    "backdrop_hook",
    "volume_hook",
    "render_cup_frame",
    "CUP_BODY",
    "CUP_JOINT",
    "CUP_GEOM",
    "VOLUME_SITE",
]

CUP_BODY = "thrown_cup"
CUP_JOINT = "thrown_cup_free"
CUP_GEOM = "thrown_cup_shell"
VOLUME_SITE = "working_volume"


@dataclass(frozen=True)
class ThrownCupConfig:
    """The thrown plastic cup: a frustum-shaped tumbler.

    Defaults: a 200 ml polypropylene tumbler, 80 mm tall, 65 mm across the rim and 45 mm
    across the bottom, 30 g (reusable plastic cups of this size weigh 20-40 g). Seen from the
    side it covers about 44 cm^2 (up to about 55 cm^2 tilted), end-on 16-33 cm^2: inside the
    thesis' 1600-6400 mm^2 blob range in any orientation (a 300 ml tumbler, 95 mm tall, reads
    6400-7400 mm^2 from the side and is rejected).

    top_radius_m, bottom_radius_m, height_m : outer shape, m.
    mass_kg : kg; the inertia is that of a thin shell of this shape.
    drag_coefficient : Cd of the tumbling cup (a bluff body: about 1), on ``drag_area_m2``.
    drag_area_m2 : mean projected area, m^2 (0: from the shape, the mean of side and end views).
    air_density : kg/m^3.
    rgba : colour (one uniform colour; see module doc).
    emission : MuJoCo material emission (0-1): flattens the shading so that the contrast
        against the background is nearly uniform over the cup, as under diffuse lab lighting.
    segments : facets around the circumference of the mesh.
    """

    top_radius_m: float = 0.0325
    bottom_radius_m: float = 0.0225
    height_m: float = 0.080
    mass_kg: float = 0.030
    drag_coefficient: float = 1.0
    drag_area_m2: float = 0.0
    air_density: float = 1.2
    rgba: tuple[float, float, float, float] = (0.92, 0.30, 0.10, 1.0)
    emission: float = 0.5
    segments: int = 32

    def __post_init__(self) -> None:
        check_range("cup.top_radius_m", self.top_radius_m, 0.005, 0.3)
        check_range("cup.bottom_radius_m", self.bottom_radius_m, 0.005, 0.3)
        check_range("cup.height_m", self.height_m, 0.01, 0.5)
        check_range("cup.mass_kg", self.mass_kg, 1e-3, 5.0)
        check_range("cup.drag_coefficient", self.drag_coefficient, 0.0, 3.0)
        check_range("cup.drag_area_m2", self.drag_area_m2, 0.0, 1.0)
        check_range("cup.air_density", self.air_density, 0.0, 2.0)
        check_vector("cup.rgba", self.rgba, 4)
        check_range("cup.emission", self.emission, 0.0, 1.0)
        if not isinstance(self.segments, int) or not 8 <= self.segments <= 128:
            raise ConfigError(f"cup.segments: expected an integer in [8, 128], got {self.segments!r}")

    @property
    def area_m2(self) -> float:
        """Drag reference area, m^2 (``drag_area_m2`` or the mean of side and end views)."""
        if self.drag_area_m2 > 0:
            return self.drag_area_m2
        side = (self.top_radius_m + self.bottom_radius_m) * self.height_m
        end = math.pi * self.top_radius_m**2
        return 0.5 * (side + end)

    @property
    def drag_k(self) -> float:
        """k (1/m) of ``a = g - k |v| v``: ``rho Cd A / (2 m)``."""
        return self.air_density * self.drag_coefficient * self.area_m2 / (2.0 * self.mass_kg)

    @property
    def mean_radius_m(self) -> float:
        return 0.5 * (self.top_radius_m + self.bottom_radius_m)


def _frustum_vertices(cfg: ThrownCupConfig) -> np.ndarray:
    """(2 n, 3) vertices of the cup's outer frustum, centred at mid-height (body frame, m)."""
    n = cfg.segments
    phi = 2.0 * np.pi * np.arange(n) / n
    h = cfg.height_m / 2.0
    bottom = np.stack([cfg.bottom_radius_m * np.cos(phi), cfg.bottom_radius_m * np.sin(phi), np.full(n, -h)], axis=1)
    top = np.stack([cfg.top_radius_m * np.cos(phi), cfg.top_radius_m * np.sin(phi), np.full(n, h)], axis=1)
    return np.concatenate([bottom, top])


def _frustum_faces(n: int) -> np.ndarray:
    """Triangles (outward) of the closed frustum of :func:`_frustum_vertices`."""
    faces = []
    for k in range(n):
        a, b = k, (k + 1) % n
        faces += [[a, b, n + b], [a, n + b, n + a]]  # side
    for k in range(1, n - 1):
        faces.append([0, k + 1, k])  # bottom (normal -z)
        faces.append([n, n + k, n + k + 1])  # top (normal +z)
    return np.array(faces, dtype=int)


def _shell_inertia(cfg: ThrownCupConfig) -> tuple[np.ndarray, float]:
    """Principal inertia (3,) of a thin shell (side wall + bottom) of the cup's shape, kg m^2,
    about its centre of mass, and the centre of mass height above mid-height, m."""
    r0, r1, H = cfg.bottom_radius_m, cfg.top_radius_m, cfg.height_m
    slant = math.hypot(r1 - r0, H)
    a_side = math.pi * (r0 + r1) * slant
    a_bot = math.pi * r0 * r0
    m_side = cfg.mass_kg * a_side / (a_side + a_bot)
    m_bot = cfg.mass_kg - m_side
    # side wall sampled along its height (uniform area density), bottom at z = 0
    s = (np.arange(200) + 0.5) / 200
    r = r0 + (r1 - r0) * s
    z = H * s
    w = r / r.sum() * m_side  # area element grows with r
    z_com = (np.sum(w * z) + 0.0) / cfg.mass_kg
    I_axis = np.sum(w * r * r) + m_bot * r0 * r0 / 2.0
    I_perp = np.sum(w * (r * r / 2.0 + (z - z_com) ** 2)) + m_bot * (r0 * r0 / 4.0 + z_com**2)
    return np.array([I_perp, I_perp, I_axis]), z_com - H / 2.0


def cup_hook(cfg: ThrownCupConfig) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook that adds the thrown cup (module doc)."""

    def hook(spec: mujoco.MjSpec) -> None:
        mesh = spec.add_mesh()
        mesh.name = "thrown_cup_mesh"
        mesh.uservert = _frustum_vertices(cfg).ravel().tolist()
        mesh.userface = _frustum_faces(cfg.segments).ravel().tolist()
        mat = spec.add_material()
        mat.name = "thrown_cup_mat"
        mat.rgba = cfg.rgba
        mat.emission = cfg.emission
        mat.specular = 0.1
        mat.shininess = 0.1
        body = spec.worldbody.add_body()
        body.name = CUP_BODY
        body.pos = [3.0, 3.0, 1.0]  # parked out of the way until the task places it
        fj = body.add_freejoint()
        fj.name = CUP_JOINT
        g = body.add_geom()
        g.name = CUP_GEOM
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = "thrown_cup_mesh"
        g.material = "thrown_cup_mat"
        g.friction = [0.6, 0.005, 0.0001]
        g.condim = 3
        g.contype, g.conaffinity = CONTACT["ball"]
        inertia, z_com = _shell_inertia(cfg)
        body.explicitinertial = True
        body.mass = cfg.mass_kg
        body.ipos = [0.0, 0.0, z_com]
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.inertia = inertia.tolist()

    return hook


def backdrop_hook(
    center_m: tuple[float, float, float], normal_m: tuple[float, float, float], size_m: tuple[float, float],
    rgba: tuple[float, float, float, float] = (0.70, 0.73, 0.76, 1.0),
) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook that adds a flat matte wall (a thin box, static, visual and physical)
    centred at ``center_m`` (world, m) facing ``normal_m``, ``size_m`` = (width, height), m."""
    from ..spatial import R_to_quat_wxyz, rotation_between

    n = np.asarray(normal_m, dtype=float)
    n = n / np.linalg.norm(n)

    def hook(spec: mujoco.MjSpec) -> None:
        mat = spec.add_material()
        mat.name = "backdrop_mat"
        mat.rgba = rgba
        mat.specular = 0.0
        mat.shininess = 0.0
        g = spec.worldbody.add_geom()
        g.name = "backdrop"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [size_m[0] / 2.0, size_m[1] / 2.0, 0.01]
        g.pos = list(center_m)
        g.quat = R_to_quat_wxyz(rotation_between(np.array([0.0, 0.0, 1.0]), n)).tolist()
        g.material = "backdrop_mat"
        g.contype, g.conaffinity = CONTACT["static"]

    return hook


def volume_hook(volume: WorkingVolume) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook that adds the working volume as a box site in group 5 (never rendered by
    the lab's renderer, not physical)."""

    def hook(spec: mujoco.MjSpec) -> None:
        s = spec.worldbody.add_site()
        s.name = VOLUME_SITE
        s.type = mujoco.mjtGeom.mjGEOM_BOX
        s.pos = volume.center.tolist()
        s.size = volume.half_extents.tolist()
        s.group = 5
        s.rgba = [0.2, 0.8, 0.3, 0.15]

    return hook


@dataclass(frozen=True)
class CupThrow:
    """One throw of the cup: its state at launch (t = 0) and what the generator aimed at.

    launch_position_m, launch_velocity_mps : world frame, m and m/s.
    launch_time_s : when the cup is thrown (before it, it is parked out of sight: the system is
        armed and sees the empty scene, Ch. IV); the other times are counted from t = 0.
    launch_quat_wxyz : orientation of the cup at launch.
    launch_omega_radps : angular velocity, rad/s (world frame).
    t_entry_s : when the cup becomes detectable by the camera (in the image, in depth range).
    t_target_s : the time the generator used for its check that the cup is inside the
        working volume one reaction interval after the first frame (see bench.intercept).
    velocity_at_entry_mps : the cup's velocity at ``t_entry_s`` (the Table 7 quantity).
    feasible : whether the cup is inside the working volume one reaction interval after its
        first frame whatever the camera clock's phase (the thesis' condition for an
        interception to be possible; None: not checked).
    reachable : whether, besides, the arm (from rest at its start posture) can be at the cup's
        position by then (the rest of the thesis' condition; None: not checked).
    clear_of_resting_arm : whether the cup's flight keeps clear of the arm at its start posture
        (an arm that does not move would not touch it; None: not checked).
    table7_row : the row of the thesis' Table 7 whose velocity the throw has (0-based), or -1.
    """

    launch_position_m: tuple[float, float, float]
    launch_velocity_mps: tuple[float, float, float]
    launch_quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    launch_omega_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    launch_time_s: float = 0.0
    t_entry_s: float = float("nan")
    t_target_s: float = float("nan")
    velocity_at_entry_mps: tuple[float, float, float] = (float("nan"),) * 3
    feasible: bool | None = None
    reachable: bool | None = None
    clear_of_resting_arm: bool | None = None
    table7_row: int = -1

    def as_dict(self) -> dict[str, Any]:
        return {
            "launch_position_m": list(self.launch_position_m),
            "launch_velocity_mps": list(self.launch_velocity_mps),
            "launch_quat_wxyz": list(self.launch_quat_wxyz),
            "launch_omega_radps": list(self.launch_omega_radps),
            "launch_time_s": self.launch_time_s,
            "t_entry_s": self.t_entry_s,
            "t_target_s": self.t_target_s,
            "velocity_at_entry_mps": list(self.velocity_at_entry_mps),
            "feasible": self.feasible,
            "reachable": self.reachable,
            "clear_of_resting_arm": self.clear_of_resting_arm,
            "table7_row": self.table7_row,
        }


class InterceptTask:
    """Throw the cup; success when the paddle touches it inside the working volume.

    Parameters
    ----------
    throw : the launch state.
    volume : the working volume (world frame).
    cup : the cup's configuration (for the drag).
    duration_s : the episode's length, s.
    tail_s : the episode ends this long after the cup left the volume (or the interception).
    contact_tolerance_m : a paddle-cup pair counts as a contact at signed distance <= this, m.
    """

    def __init__(
        self,
        throw: CupThrow,
        volume: WorkingVolume,
        cup: ThrownCupConfig | None = None,
        duration_s: float = 0.6,
        tail_s: float = 0.05,
        contact_tolerance_m: float = 0.0,
        record_truth: bool = True,
    ) -> None:
        check_positive("InterceptTask.duration_s", duration_s)
        self.throw = throw
        self.volume = volume
        self.cup = cup or ThrownCupConfig()
        self.duration_s = float(duration_s)
        self.tail_s = float(tail_s)
        self.contact_tolerance_m = float(contact_tolerance_m)
        self.record_truth = record_truth
        self.ended_by = "time"

    # ------------------------------------------------------------------ setup
    def _ids(self, world: World) -> None:
        m = world.model
        self.body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, CUP_BODY)
        if self.body < 0:
            raise ValueError(f"InterceptTask: the scene has no body {CUP_BODY!r} (add vismanip.sim.intercept_task.cup_hook)")
        jnt = m.body_jntadr[self.body]
        self.qadr = int(m.jnt_qposadr[jnt])
        self.dadr = int(m.jnt_dofadr[jnt])
        self.cup_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self.body and m.geom_contype[g] != 0}
        self.shell = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, CUP_GEOM)
        self.paddle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "paddle")
        if self.paddle < 0:
            raise ValueError("InterceptTask: the scene has no paddle (robot.tool must be 'paddle')")
        arm_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in world.scene.link_body_names}
        arm_bodies.add(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base"))
        self.arm_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in arm_bodies and g != self.paddle}
        self._fromto = np.zeros(6)

    PARK_M = (0.0, 40.0, 1.0)  # far behind the backdrop: out of every camera's sight

    def _park(self, world: World) -> None:
        d = world.data
        d.qpos[self.qadr : self.qadr + 3] = self.PARK_M
        d.qpos[self.qadr + 3 : self.qadr + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[self.dadr : self.dadr + 6] = 0.0
        d.xfrc_applied[self.body, :] = 0.0

    def _launch(self, world: World) -> None:
        d = world.data
        th = self.throw
        d.qpos[self.qadr : self.qadr + 3] = th.launch_position_m
        q = np.asarray(th.launch_quat_wxyz, dtype=float)
        d.qpos[self.qadr + 3 : self.qadr + 7] = q / np.linalg.norm(q)
        d.qvel[self.dadr : self.dadr + 3] = th.launch_velocity_mps
        # free-joint angular velocity is in the body frame
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, d.qpos[self.qadr + 3 : self.qadr + 7])
        d.qvel[self.dadr + 3 : self.dadr + 6] = R.reshape(3, 3).T @ np.asarray(th.launch_omega_radps, dtype=float)
        mujoco.mj_forward(world.model, d)
        self._apply_drag(world)
        self.launched = True

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._ids(world)
        self._drag_c = 0.5 * self.cup.air_density * self.cup.drag_coefficient * self.cup.area_m2
        self._launch_step = int(round(self.throw.launch_time_s / world.dt))
        self.launched = False
        if self._launch_step <= 0:
            self._launch(world)
        else:
            self._park(world)
            mujoco.mj_forward(world.model, world.data)
        self.ended_by = "time"
        self.inside_steps = 0
        self.entered_t: float | None = None
        self.exited_t: float | None = None
        self.contact_t: float | None = None
        self.contact_p: np.ndarray | None = None
        self.contact_outside_t: float | None = None
        self.arm_contact_t: float | None = None
        self.miss_inside = math.inf
        self.miss_any = math.inf
        self.truth_t: list[float] = []
        self.truth_p: list[list[float]] = []
        self.truth_v: list[list[float]] = []
        self._record(world)

    def state(self, world: World) -> tuple[np.ndarray, np.ndarray]:
        """True cup position (3,) (body origin: the centre of the frustum) and velocity (3,),
        world frame, m and m/s."""
        d = world.data
        return d.qpos[self.qadr : self.qadr + 3].copy(), d.qvel[self.dadr : self.dadr + 3].copy()

    def _apply_drag(self, world: World) -> None:
        v = world.data.qvel[self.dadr : self.dadr + 3]
        world.data.xfrc_applied[self.body, :3] = -self._drag_c * np.linalg.norm(v) * v

    def _record(self, world: World) -> None:
        if self.record_truth:
            p, v = self.state(world)
            self.truth_t.append(world.time)
            self.truth_p.append(p.tolist())
            self.truth_v.append(v.tolist())

    # ------------------------------------------------------------------ per step
    def after_step(self, world: World) -> bool:
        d, m = world.data, world.model
        if not self.launched:
            if world.step_count >= self._launch_step:
                self._launch(world)  # the state of this step; physics moves it from the next
            else:
                self._park(world)
                mujoco.mj_forward(m, d)
            self._record(world)
            return False
        self._apply_drag(world)  # the force acts during the next step
        self._record(world)
        p, _ = self.state(world)
        t = world.time
        inside = bool(self.volume.contains(p))
        if inside:
            self.inside_steps += 1
            if self.entered_t is None:
                self.entered_t = t
        elif self.entered_t is not None and self.exited_t is None:
            self.exited_t = t
        # surface distance paddle-cup (signed; negative when they overlap)
        dist = mujoco.mj_geomDistance(m, d, self.paddle, self.shell, 0.5, self._fromto)
        if dist < 0.5:
            self.miss_any = min(self.miss_any, dist)
            if inside:
                self.miss_inside = min(self.miss_inside, dist)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self.cup_geoms or g2 in self.cup_geoms:
                other = g2 if g1 in self.cup_geoms else g1
                if c.dist > self.contact_tolerance_m:
                    continue
                if other == self.paddle:
                    if inside and self.contact_t is None:
                        self.contact_t = t
                        self.contact_p = p.copy()
                    elif not inside and self.contact_outside_t is None:
                        self.contact_outside_t = t
                elif other in self.arm_geoms and self.arm_contact_t is None:
                    self.arm_contact_t = t
        if self.contact_t is not None:
            self.ended_by = "interception"
            return True
        if p[2] < 0.02:
            self.ended_by = "floor"
            return True
        if self.exited_t is not None and t > self.exited_t + self.tail_s and not inside:
            self.ended_by = "left volume"
            return True
        return False

    # ------------------------------------------------------------------ scoring
    def truth_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """True position and velocity at ``t_s`` (linear interpolation of the per-step record)."""
        if not self.truth_t:
            raise ValueError("InterceptTask.truth_at: no truth recorded (record_truth=False)")
        ts = np.asarray(self.truth_t)
        P = np.asarray(self.truth_p)
        V = np.asarray(self.truth_v)
        p = np.array([np.interp(t_s, ts, P[:, k]) for k in range(3)])
        v = np.array([np.interp(t_s, ts, V[:, k]) for k in range(3)])
        return p, v

    def _estimate_errors(self, report: dict[str, Any]) -> dict[str, Any]:
        """Errors of the skill's first velocity estimate (``report["first_estimate"]``: t_s,
        p_world, v_world, and which world axes it measured) against the truth."""
        est = report.get("first_estimate")
        out: dict[str, Any] = {}
        if not est or not self.truth_t:
            return out
        t = float(est["t_s"])
        p_true, v_true = self.truth_at(t)
        v = np.asarray(est["v_world"], dtype=float)
        p = np.asarray(est["p_world"], dtype=float)
        known = np.asarray(est.get("axes_known", [True, True, True]), dtype=bool)
        out["first_estimate_t_s"] = t
        out["v_true_mps"] = v_true.tolist()
        out["v_est_mps"] = v.tolist()
        out["v_error_mps"] = float(np.linalg.norm(v - v_true))
        if known.any():
            vt, ve = v_true[known], v[known]
            out["v_error_measured_axes_mps"] = float(np.linalg.norm(ve - vt))
            nt = float(np.linalg.norm(vt))
            out["speed_error_measured_axes"] = float(np.linalg.norm(ve) / nt - 1.0) if nt > 0 else None
        out["p_error_m"] = float(np.linalg.norm(p - p_true))
        return out

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcomeLike:
        from .tasks import TaskOutcome

        dt = world.dt
        success = self.contact_t is not None
        if success:
            reason = "intercepted"
        elif self.entered_t is None:
            reason = "never entered the working volume"
        elif self.contact_outside_t is not None:
            reason = "hit outside the working volume"
        else:
            reason = "missed"
            if skill_report.get("failure_reason"):
                reason = str(skill_report["failure_reason"])
        if math.isfinite(self.miss_inside):
            miss, kind = max(0.0, self.miss_inside), "paddle-cup distance inside the volume"
        elif math.isfinite(self.miss_any):
            miss, kind = max(0.0, self.miss_any), "paddle-cup distance (cup never inside the volume)"
        else:
            miss, kind = None, "none (farther than 0.5 m)"
        metrics: dict[str, Any] = {
            "catch_error_m": miss,
            "catch_error_kind": kind,
            "miss_distance_m": miss,
            "contact_time_s": self.contact_t,
            "contact_position_m": None if self.contact_p is None else self.contact_p.tolist(),
            "entered_volume": self.entered_t is not None,
            "entered_volume_t_s": self.entered_t,
            "time_in_volume_s": self.inside_steps * dt,
            "paddle_contact_outside_t_s": self.contact_outside_t,
            "arm_contact_t_s": self.arm_contact_t,
        }
        metrics.update(self._estimate_errors(skill_report))
        if self.record_truth:
            step = 5
            metrics["truth"] = {"t_s": self.truth_t[::step], "cup_m": self.truth_p[::step]}
        return TaskOutcome(success, reason, metrics)

    def as_dict(self) -> dict[str, Any]:
        return {
            "kind": "intercept",
            **self.throw.as_dict(),
            "volume_center_m": self.volume.center.tolist(),
            "volume_size_m": self.volume.size.tolist(),
        }


TaskOutcomeLike = Any


def render_cup_frame(
    world: World, camera: str, p0: np.ndarray, v0: np.ndarray, quat_wxyz: np.ndarray, omega_radps: np.ndarray,
    rng: np.random.Generator | None = None,
):
    """The first frame of ``camera`` after placing the cup at t = 0 in the state (p0, v0) (world
    frame, m and m/s), orientation ``quat_wxyz`` and angular velocity ``omega_radps`` (body
    frame, rad/s), the arm at rest at home: physics steps until the frame is complete, rendered
    exactly as in an episode (sub-frame accumulation, noise). Returns the
    :class:`~vismanip.runtime.Frame`."""
    m, d = world.model, world.data
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, CUP_BODY)
    if body < 0:
        raise ValueError(f"render_cup_frame: the scene has no body {CUP_BODY!r}")
    if camera not in world.cameras:
        raise ValueError(f"render_cup_frame: no camera {camera!r}; cameras: {sorted(world.cameras)}")
    qa = int(m.jnt_qposadr[m.body_jntadr[body]])
    da = int(m.jnt_dofadr[m.body_jntadr[body]])
    world.reset(rng=rng or np.random.default_rng(0))
    d.qpos[qa : qa + 3] = p0
    d.qpos[qa + 3 : qa + 7] = quat_wxyz
    d.qvel[da : da + 3] = v0
    d.qvel[da + 3 : da + 6] = omega_radps
    mujoco.mj_forward(m, d)
    cam = world.cameras[camera]
    out = cam.on_step(0, d, world.renderer)
    while not out:
        world.step()
        out = cam.on_step(world.step_count, d, world.renderer)
    return out[0]
