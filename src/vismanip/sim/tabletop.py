"""The tabletop lab: a table in front of the Panda and a library of objects to clutter it.

Every object of the library (:mod:`vismanip.sim.objects`) is in the model as a free body with
its visual mesh (textured or plain) and its convex collision pieces. A trial stands 3-6 of them
on the table at random places (:func:`sample_placement`), non-overlapping by their footprint
circles, at a random yaw, and parks the others out of sight (below the floor, collisions off,
gravity compensated); the physics then settles the clutter (:func:`settle`) before the episode
starts, so what the cameras see is a stable scene, not a drop.

Contact groups: objects collide with each other, the table and the arm (the hand's pads
grasp them); the table also stops the arm and the hand.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..config import check_interval, check_positive, check_vector
from ..errors import ConfigError
from ..spatial import R_to_quat_wxyz, rotz
from .objects import ObjectModel
from .scene import CONTACT

__all__ = [
    "OBJECT_CONTACT",
    "Placement",
    "TableConfig",
    "object_pose",
    "place_objects",
    "sample_placement",
    "settle",
    "tabletop_hook",
]

#: objects touch each other (1), the arm (2) and static props (4)
OBJECT_CONTACT = (1, 1 | 2 | 4)
_PARK_DEPTH_M = -3.0


@dataclass(frozen=True)
class TableConfig:
    """The table and where objects may stand on it.

    Attributes
    ----------
    top_height_m : world z of the table top, m.
    center_m : (x, y) world centre of the table top, m.
    size_m : (x, y) extent of the table top, m.
    region_x_m, region_y_m : (min, max) world x and y of the objects' centres, m.
    n_objects : (min, max) how many objects stand on the table in a trial.
    gap_m : free space between two objects' footprint circles, m.
    rgba : the table top's colour.
    friction : sliding friction of the top.
    """

    top_height_m: float = 0.75
    center_m: tuple[float, float] = (0.3, 0.0)
    size_m: tuple[float, float] = (1.4, 1.2)
    region_x_m: tuple[float, float] = (0.38, 0.68)
    region_y_m: tuple[float, float] = (-0.3, 0.3)
    n_objects: tuple[int, int] = (3, 6)
    gap_m: float = 0.02
    rgba: tuple[float, float, float, float] = (0.62, 0.5, 0.38, 1.0)
    friction: float = 0.8

    def __post_init__(self) -> None:
        check_positive("table.top_height_m", self.top_height_m)
        check_vector("table.center_m", self.center_m, 2)
        check_vector("table.size_m", self.size_m, 2)
        check_interval("table.region_x_m", self.region_x_m, -5.0, 5.0)
        check_interval("table.region_y_m", self.region_y_m, -5.0, 5.0)
        lo, hi = self.n_objects
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi <= 12):
            raise ConfigError(f"table.n_objects: expected integers 1 <= min <= max <= 12, got {self.n_objects!r}")
        check_positive("table.friction", self.friction)


@dataclass(frozen=True)
class Placement:
    """A trial's clutter: the objects on the table (names), their (x, y, yaw) and the target."""

    names: tuple[str, ...]
    poses: tuple[tuple[float, float, float], ...]
    target: str

    def as_dict(self) -> dict:
        return {"objects": list(self.names), "poses_xy_yaw": [list(p) for p in self.poses], "target": self.target}


def _add_table(world, cfg: TableConfig) -> None:
    g = world.add_geom()
    g.name = "table"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    h = cfg.top_height_m
    g.size = [cfg.size_m[0] / 2.0, cfg.size_m[1] / 2.0, h / 2.0]
    g.pos = [cfg.center_m[0], cfg.center_m[1], h / 2.0]
    g.rgba = cfg.rgba
    g.friction = [cfg.friction, 0.005, 0.0001]
    g.contype, g.conaffinity = CONTACT["static"][0], 2  # objects (conaffinity 4) and the arm (contype 2)


def _add_object(spec: mujoco.MjSpec, obj: ObjectModel, index: int) -> None:
    """One object: its visual mesh (textured where it has a texture) and convex pieces."""
    mesh = spec.add_mesh()
    mesh.name = f"{obj.body_name}_visual"
    mesh.uservert = obj.vertices.astype(np.float32).ravel().tolist()
    mesh.userface = obj.faces.astype(np.int32).ravel().tolist()
    material = ""
    if obj.texture is not None and obj.uv is not None:
        mesh.usertexcoord = obj.uv.astype(np.float32).ravel().tolist()
        mesh.userfacetexcoord = obj.faces.astype(np.int32).ravel().tolist()
        tex = spec.add_texture()
        tex.name = f"{obj.body_name}_tex"
        tex.type = mujoco.mjtTexture.mjTEXTURE_2D
        h, w = obj.texture.shape[:2]
        tex.width, tex.height, tex.nchannel = w, h, 3
        tex.data = np.flipud(obj.texture).tobytes()  # MuJoCo's rows run bottom-up
        mat = spec.add_material()
        mat.name = material = f"{obj.body_name}_mat"
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    body = spec.worldbody.add_body()
    body.name = obj.body_name
    body.pos = [-10.0 - index, 0.0, _PARK_DEPTH_M]
    # parked objects float (gravity compensated) until placed; MuJoCo only applies gravcomp
    # at run time to models that had some at compile time, so every object starts with it
    body.gravcomp = 1.0
    fj = body.add_freejoint()
    fj.name = f"{obj.body_name}_free"
    vis = body.add_geom()
    vis.name = f"{obj.body_name}_visual"
    vis.type = mujoco.mjtGeom.mjGEOM_MESH
    vis.meshname = mesh.name
    vis.rgba = obj.rgba
    if material:
        vis.material = material
    vis.contype, vis.conaffinity = CONTACT["none"]
    vis.mass = 0.0
    vis.density = 0.0
    for k, part in enumerate(obj.parts):
        pm = spec.add_mesh()
        pm.name = f"{obj.body_name}_part{k}"
        pm.uservert = part.astype(np.float32).ravel().tolist()
        g = body.add_geom()
        g.name = f"{obj.body_name}_part{k}"
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = pm.name
        g.group = 3  # not drawn by default
        g.rgba = (0.2, 0.4, 0.9, 0.0)
        g.contype, g.conaffinity = OBJECT_CONTACT
        g.condim = 4
        g.friction = [0.8, 0.01, 0.001]
        g.density = 500.0  # rescaled below to the object's mass
    body.explicitinertial = False


def tabletop_hook(objects: Sequence[ObjectModel], table: TableConfig) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook: the table and every object of ``objects`` (parked until placed)."""
    objs = list(objects)

    def hook(spec: mujoco.MjSpec) -> None:
        # semi-implicit Euler: a quarter of RK4's cost (the lab's RK4 is for ballistic flight, which
        # this lab has none of); implicit-fast was tried first and blew up objects squeezed in the
        # hand (3 of the first 12 oracle trials; those trials are stable with Euler and RK4)
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        _add_table(spec.worldbody, table)
        for i, obj in enumerate(objs):
            _add_object(spec, obj, i)

    return hook


def set_masses(model: mujoco.MjModel, objects: Sequence[ObjectModel]) -> None:
    """Scale each object body's inertia to its published mass (the pieces' density is a placeholder)."""
    for obj in objects:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.body_name)
        s = obj.mass_kg / float(model.body_mass[b])
        model.body_mass[b] *= s
        model.body_inertia[b] *= s


def sample_placement(objects: Sequence[ObjectModel], table: TableConfig, rng: np.random.Generator,
                     target: str | None = None, candidates: Sequence[str] | None = None) -> Placement:
    """3-6 objects (``table.n_objects``) at random non-overlapping places and yaws.

    ``target`` (default: random among ``candidates``, default all) is always among them.
    Rejection sampling of the footprint circles (radius + ``gap_m``); raises ValueError when
    the region cannot hold them (an impossible table, not an unlucky draw: 200 tries each).
    """
    by_name = {o.name: o for o in objects}
    cands = list(candidates) if candidates is not None else list(by_name)
    if target is None:
        target = cands[int(rng.integers(len(cands)))]
    if target not in by_name:
        raise ValueError(f"sample_placement: target {target!r} is not among the objects {sorted(by_name)}")
    n = int(rng.integers(table.n_objects[0], table.n_objects[1] + 1))
    others = [k for k in by_name if k != target]
    n = min(n, len(others) + 1)
    chosen = [target] + [others[i] for i in rng.permutation(len(others))[: n - 1]]
    placed: list[tuple[float, float, float]] = []
    for name in chosen:
        r = by_name[name].footprint_radius_m
        for _ in range(200):
            x, y = rng.uniform(*table.region_x_m), rng.uniform(*table.region_y_m)
            ok = all(math.hypot(x - px, y - py) >= r + by_name[pn].footprint_radius_m + table.gap_m
                     for (px, py, _), pn in zip(placed, chosen))
            if ok:
                placed.append((float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
                break
        else:
            raise ValueError(f"sample_placement: no free place for {name!r} on the table region "
                             f"{table.region_x_m} x {table.region_y_m} after 200 tries")
    return Placement(names=tuple(chosen), poses=tuple(placed), target=target)


def _free_adr(model: mujoco.MjModel, obj: ObjectModel) -> tuple[int, int, int]:
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.body_name)
    j = int(model.body_jntadr[b])
    return b, int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])


def place_objects(model: mujoco.MjModel, data: mujoco.MjData, objects: Sequence[ObjectModel], placement: Placement,
                  table: TableConfig) -> None:
    """Stand the placement's objects on the table (lowest point 2 mm above it) and park the rest."""
    on_table = dict(zip(placement.names, placement.poses))
    for i, obj in enumerate(objects):
        b, qa, da = _free_adr(model, obj)
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b and model.geom_group[g] == 3]
        data.qvel[da:da + 6] = 0.0
        if obj.name in on_table:
            x, y, yaw = on_table[obj.name]
            data.qpos[qa:qa + 3] = [x, y, table.top_height_m - obj.z_min + 0.002]
            data.qpos[qa + 3:qa + 7] = R_to_quat_wxyz(rotz(yaw))
            model.body_gravcomp[b] = 0.0
            for g in geoms:
                model.geom_contype[g], model.geom_conaffinity[g] = OBJECT_CONTACT
        else:
            data.qpos[qa:qa + 3] = [-10.0 - i, 0.0, _PARK_DEPTH_M]
            data.qpos[qa + 3:qa + 7] = [1.0, 0.0, 0.0, 0.0]
            model.body_gravcomp[b] = 1.0
            for g in geoms:
                model.geom_contype[g], model.geom_conaffinity[g] = 0, 0
    mujoco.mj_forward(model, data)


def object_pose(model: mujoco.MjModel, data: mujoco.MjData, obj: ObjectModel) -> np.ndarray:
    """(4, 4) T_world_obj of ``obj`` now."""
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.body_name)
    T = np.eye(4)
    T[:3, :3] = data.xmat[b].reshape(3, 3)
    T[:3, 3] = data.xpos[b]
    return T


@dataclass
class SettleReport:
    """How the clutter settled: time taken and the largest object speed at the end."""

    settle_s: float
    max_speed_mps: float
    moved_m: dict[str, float] = field(default_factory=dict)


def settle(world, objects: Sequence[ObjectModel], placement: Placement, max_s: float = 1.5,
           speed_tol_mps: float = 0.005) -> SettleReport:
    """Let the placed objects come to rest (the arm held at its pose), then rewind the clock.

    Steps until every placed object moves slower than ``speed_tol_mps`` (after at least
    0.2 s) or ``max_s``; the world's time is then set back to zero, so the episode starts
    on a settled scene.
    """
    model, data = world.model, world.data
    placed = [o for o in objects if o.name in placement.names]
    adr = [_free_adr(model, o) for o in placed]
    start = {o.name: object_pose(model, data, o)[:3, 3].copy() for o in placed}
    n_max = int(max_s / world.dt)
    n_min = int(0.2 / world.dt)
    speed = math.inf
    k = 0
    for k in range(1, n_max + 1):
        world.step()
        if k >= n_min and k % 10 == 0:
            speed = max(float(np.linalg.norm(data.qvel[da:da + 3])) for _, _, da in adr)
            if speed < speed_tol_mps:
                break
    moved = {o.name: float(np.linalg.norm(object_pose(model, data, o)[:3, 3] - start[o.name])) for o in placed}
    world.rewind_clock()
    return SettleReport(settle_s=k * world.dt, max_speed_mps=speed, moved_m=moved)
