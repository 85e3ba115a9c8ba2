"""The thrown cup of the interception lab (papers/004, Haselirad's thesis): the scene objects.

Scene additions (MjSpec hooks):

- :func:`cup_hook`: the thrown cup, a free body "thrown_cup" with one convex mesh, the outer
  frustum of a plastic tumbler (bottom radius, top radius, height; the opening is not
  modelled: a darker inside would break the uniform colour the blur analysis relies on).
  Contact group "ball" (it touches the arm, the paddle, the floor). One uniform colour: the
  blur analysis profiles the contrast against the background (papers/004, Ch. II: "the
  background must be clean"). The task kind applies its air drag every step.
- :func:`backdrop_hook`: a matte wall behind the working volume as seen from the camera,
  beyond the Kinect's depth range (no depth return), so the RGB background is uniform;
- :func:`volume_hook`: the working volume as a site of type box (group 5, never rendered, not
  physical), so the model carries the box that the task scores against.

:func:`render_cup_frame` renders one camera frame with the cup at a given state (the
lab-rendered blur study). The interception task itself is :mod:`vismanip.tasks.intercept`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from ..config import check_range, check_vector
from ..errors import ConfigError
from ..robot.models.crs_catalyst5 import WorkingVolume
from .scene import CONTACT
from .world import World

__all__ = [
    "ThrownCupConfig",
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
