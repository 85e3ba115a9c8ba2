"""The lab's deformable-object sequences (issue 14): a dough disc, a MuJoCo flex with elasticity,
pressed and pushed by a finger, seen by a Kinect-like RGB-D camera, with its true node positions
recorded at every frame.

The dough is a TetGen mesh of a disc (:func:`vismanip.estimation.tet_mesh.disc_tet_mesh`) given to
MuJoCo as a ``flexcomp type="direct"`` of dimension 3 (its nodes and tetrahedra), with MuJoCo's
flex elasticity (Young's modulus, Poisson's ratio, damping). MuJoCo 4.1 refuses flex elasticity
under the implicit integrators ("set integrator='discrete', or 'Euler' with a small timestep"), so
the model uses ``integrator="discrete"`` at 1 ms. The finger is a mocap sphere (a Panda finger's
pad size); its path is scripted from the seed.

Sequences (:data:`SEQUENCES`):

- ``dough-push-occluded``: the same, the finger carried by an arm link (a 25 mm capsule) that
  rises from it toward the camera and hides the dent and much of the disc around it (the issue's
  "occlusion by the robot"); the same seed gives the same motion as ``dough-push``.
- ``sponge-squeeze``: a sponge-like block (10 x 8 x 5 cm, a structured tetrahedral grid, the same
  material) squeezed from above near its centre by a seeded 12-20 mm, held and released.
- ``dough-push``: the finger (a 15 mm sphere) comes down at a seeded point of the disc, presses it
  by a seeded depth (9-12 mm of the 15 mm), ploughs through it in a seeded direction (30-50 mm)
  and lifts. The contact is soft (MuJoCo's), the finger does not drag the whole disc along: the
  deformation is a travelling dent of up to about 12 mm, the rest of the disc stays put.

The sensor (lecture 000, slide 36/54: "RGB-D sensor"): the lab's renderer
(:class:`vismanip.sim.render.Renderer`) at 30 Hz, with the depth noise of the lab's camera model
(:class:`vismanip.sim.camera.SimCamera`: ``sigma = depth_noise_coeff z^2``, NaN outside the depth
range) and the pixel noise ``noise_sigma`` on the colour image. The truth per frame is the flex's
vertex positions (``data.flexvert_xpos``), in the order of the rest mesh's nodes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_positive
from ..estimation.next_best_view import look_at_pose
from ..estimation.tet_mesh import TetMesh, box_tet_mesh, disc_tet_mesh
from ..spatial import T_MJCAM_CAM
from .camera import optical_pose
from .render import Renderer

__all__ = ["DoughSceneConfig", "DeformableSequence", "SEQUENCES", "dough_model_xml", "record_sequence"]

SEQUENCES = ("dough-push", "dough-push-occluded", "sponge-squeeze")


@dataclass(frozen=True)
class DoughSceneConfig:
    """The dough, the finger and the camera.

    Attributes
    ----------
    radius_m, thickness_m : the disc, m.
    sections, max_volume_m3 : its TetGen mesh (the simulated truth; the tracker meshes its own).
    young_modulus_pa, poisson_ratio, damping : MuJoCo's flex elasticity (``damping`` in s).
    mass_kg : the dough's mass.
    finger_radius_m : the mocap sphere (a fingertip with its pad).
    width, height, fovy_deg, rate_hz : the camera (Kinect-like: 640 x 480 at 30 Hz).
    eye_m, target_m : where it is and what it looks at, world m.
    noise_sigma : colour noise (grey levels); depth_noise_coeff : depth noise ``coeff z^2`` (1/m).
    depth_range_m : valid depth, m (NaN outside).
    block_size_m, block_cells, block_mass_kg : the sponge's box, its grid (6 tetrahedra a cell)
        and mass.
    timestep_s : physics step.
    """

    radius_m: float = 0.125
    thickness_m: float = 0.015
    sections: int = 20
    max_volume_m3: float = 2e-6
    young_modulus_pa: float = 1e4
    poisson_ratio: float = 0.3
    damping: float = 0.002
    mass_kg: float = 0.6
    finger_radius_m: float = 0.015
    width: int = 640
    height: int = 480
    fovy_deg: float = 45.0
    rate_hz: float = 30.0
    eye_m: tuple[float, float, float] = (0.0, -0.35, 0.55)
    target_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise_sigma: float = 2.0
    depth_noise_coeff: float = 1.6e-3
    depth_range_m: tuple[float, float] = (0.3, 4.0)
    block_size_m: tuple[float, float, float] = (0.10, 0.08, 0.05)
    block_cells: tuple[int, int, int] = (5, 4, 3)
    block_mass_kg: float = 0.06
    timestep_s: float = 0.001

    def __post_init__(self) -> None:
        for name in ("radius_m", "thickness_m", "max_volume_m3", "young_modulus_pa", "mass_kg", "finger_radius_m",
                     "fovy_deg", "rate_hz", "timestep_s"):
            check_positive(f"DoughSceneConfig.{name}", getattr(self, name))
        if not 0.0 <= self.poisson_ratio < 0.5:
            raise ValueError(f"DoughSceneConfig.poisson_ratio: expected a value in [0, 0.5), got {self.poisson_ratio!r}")


@dataclass(frozen=True)
class DeformableSequence:
    """A recorded sequence.

    Attributes
    ----------
    name, seed : which one.
    mesh : the simulated dough's rest mesh (world, m): ``x_true`` rows follow its nodes.
    t_s : (T,) frame times, s.
    rgb : (T, H, W, 3) uint8; depth_m : (T, H, W) float32 m (NaN invalid).
    x_true : (T, N, 3) the flex's node positions at each frame, world, m.
    finger_m : (T, 3) the finger's centre, world, m.
    camera, T_world_cam : the sensor (fixed, calibrated).
    script : the seeded parameters of the motion.
    """

    name: str
    seed: int
    mesh: TetMesh
    t_s: np.ndarray
    rgb: np.ndarray
    depth_m: np.ndarray
    x_true: np.ndarray
    finger_m: np.ndarray
    camera: PinholeCamera
    T_world_cam: np.ndarray
    script: dict


def _fmt(a: np.ndarray) -> str:
    return " ".join(f"{v:.12g}" for v in np.asarray(a).ravel())


ARM_LINK_M = ((0.0, 0.0, 0.03), (0.0, -0.06, 0.30))  # the arm link's axis, from the finger's centre, m
ARM_LINK_RADIUS_M = 0.025


def dough_model_xml(cfg: DoughSceneConfig, mesh: TetMesh, T_world_cam: np.ndarray, arm_link: bool = False,
                    mass_kg: float | None = None) -> str:
    """The MJCF of the table, the dough flex, the mocap finger (with ``arm_link``, the capsule that
    carries it; it does not collide) and the camera ``kinect``."""
    link = ""
    if arm_link:
        a, b = ARM_LINK_M
        link = (f'<geom name="arm_link" type="capsule" fromto="{_fmt(a)} {_fmt(b)}" size="{ARM_LINK_RADIUS_M}" '
                f'contype="0" conaffinity="0" rgba="0.9 0.9 0.92 1"/>')
    R = np.asarray(T_world_cam)[:3, :3] @ T_MJCAM_CAM[:3, :3]  # MuJoCo's camera frame looks along -z
    xy = np.r_[R[:, 0], R[:, 1]]
    pos = np.asarray(T_world_cam)[:3, 3]
    return f"""
<mujoco model="dough">
  <option timestep="{cfg.timestep_s}" integrator="discrete" gravity="0 0 -9.81"/>
  <visual><global offwidth="{cfg.width}" offheight="{cfg.height}"/><quality offsamples="0"/>
    <map znear="0.01" zfar="50"/><headlight ambient="0.35 0.35 0.35" diffuse="0.25 0.25 0.25" specular="0 0 0"/></visual>
  <asset><material name="dough" rgba="0.92 0.84 0.67 1" specular="0" shininess="0" reflectance="0"/></asset>
  <worldbody>
    <light pos="0.3 -0.3 1.5" dir="-0.2 0.2 -1" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
    <geom name="table" type="plane" size="1 1 0.01" rgba="0.35 0.24 0.16 1"/>
    <body name="finger" mocap="true" pos="0 0 0.2">
      <geom name="finger" type="sphere" size="{cfg.finger_radius_m}" rgba="0.85 0.85 0.88 1"/>
      {link}
    </body>
    <flexcomp name="dough" type="direct" dim="3" radius="0.0005" material="dough" mass="{cfg.mass_kg if mass_kg is None else mass_kg}"
              point="{_fmt(mesh.nodes)}" element="{_fmt(mesh.tets)}">
      <contact condim="3" solref="0.002 1" selfcollide="none"/>
      <edge equality="false"/>
      <elasticity young="{cfg.young_modulus_pa}" poisson="{cfg.poisson_ratio}" damping="{cfg.damping}"/>
    </flexcomp>
    <camera name="kinect" pos="{_fmt(pos)}" xyaxes="{_fmt(xy)}" fovy="{cfg.fovy_deg}"/>
  </worldbody>
</mujoco>
"""


def _push_script(cfg: DoughSceneConfig, rng: np.random.Generator) -> dict:
    r = rng.uniform(0.0, 0.5 * cfg.radius_m)
    a = rng.uniform(0, 2 * np.pi)
    start = np.array([r * np.cos(a), r * np.sin(a)])
    direction = rng.uniform(0, 2 * np.pi)
    return {"start_xy_m": start.tolist(), "press_depth_m": float(rng.uniform(0.009, 0.012)),
            "push_direction_rad": float(direction), "push_length_m": float(rng.uniform(0.03, 0.05)),
            "settle_s": 0.3, "descend_s": 0.4, "push_s": 0.6, "lift_s": 0.3}


def _squeeze_script(cfg: DoughSceneConfig, rng: np.random.Generator) -> dict:
    start = rng.uniform(-0.02, 0.02, size=2)
    return {"start_xy_m": start.tolist(), "press_depth_m": float(rng.uniform(0.012, 0.020)), "push_direction_rad": 0.0,
            "push_length_m": 0.0, "settle_s": 0.3, "descend_s": 0.5, "push_s": 0.4, "lift_s": 0.4}


def _object(name: str, cfg: DoughSceneConfig) -> tuple[TetMesh, dict]:
    """The simulated object's rest mesh and its description (what a tracker needs to mesh it)."""
    z0 = 0.0005  # half a millimetre above the table
    if name.startswith("sponge"):
        sx, sy, sz = cfg.block_size_m
        origin = (-sx / 2, -sy / 2, z0)
        return box_tet_mesh(cfg.block_size_m, cfg.block_cells, origin_m=origin), {
            "kind": "block", "size_m": list(cfg.block_size_m), "origin_m": list(origin)}
    mesh = disc_tet_mesh(radius_m=cfg.radius_m, thickness_m=cfg.thickness_m, centre_m=(0.0, 0.0, z0),
                         sections=cfg.sections, max_volume_m3=cfg.max_volume_m3)
    return mesh, {"kind": "disc", "radius_m": cfg.radius_m, "thickness_m": cfg.thickness_m, "bottom_z_m": z0}


def _finger_at(t: float, s: dict, top_z: float, radius: float) -> np.ndarray:
    """The finger centre at time t of a push script (piecewise linear)."""
    start = np.array(s["start_xy_m"])
    d = np.array([np.cos(s["push_direction_rad"]), np.sin(s["push_direction_rad"])])
    high, low = top_z + radius + 0.03, top_z + radius - s["press_depth_m"]
    t1 = s["settle_s"]
    t2 = t1 + s["descend_s"]
    t3 = t2 + s["push_s"]
    t4 = t3 + s["lift_s"]
    if t < t1:
        return np.r_[start, high]
    if t < t2:
        return np.r_[start, high + (low - high) * (t - t1) / s["descend_s"]]
    if t < t3:
        return np.r_[start + d * s["push_length_m"] * (t - t2) / s["push_s"], low]
    end = start + d * s["push_length_m"]
    return np.r_[end, low + (high - low) * min((t - t3) / s["lift_s"], 1.0)] if t < t4 else np.r_[end, high]


def record_sequence(name: str, seed: int, cfg: DoughSceneConfig = DoughSceneConfig(), duration_s: float | None = None) -> DeformableSequence:
    """Simulate and render one sequence (module doc): ``duration_s`` defaults to the script's."""
    if name not in SEQUENCES:
        raise ValueError(f"sequence: expected one of {list(SEQUENCES)}, got {name!r}")
    rng = np.random.default_rng(seed)
    mesh, obj = _object(name, cfg)
    T_wc = look_at_pose(cfg.eye_m, cfg.target_m)
    mass = cfg.block_mass_kg if obj["kind"] == "block" else cfg.mass_kg
    model = mujoco.MjModel.from_xml_string(dough_model_xml(cfg, mesh, T_wc, arm_link=name.endswith("-occluded"), mass_kg=mass))
    data = mujoco.MjData(model)
    if model.nflexvert != mesh.n_nodes:
        raise RuntimeError(f"flex has {model.nflexvert} vertices, the mesh {mesh.n_nodes}")
    script = _squeeze_script(cfg, rng) if name == "sponge-squeeze" else _push_script(cfg, rng)
    total = script["settle_s"] + script["descend_s"] + script["push_s"] + script["lift_s"]
    duration = total if duration_s is None else float(duration_s)
    top_z = float(mesh.nodes[:, 2].max())
    renderer = Renderer(model)
    camera = PinholeCamera.from_fovy(cfg.width, cfg.height, cfg.fovy_deg)
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "kinect")
    n_steps = int(round(duration / cfg.timestep_s))
    every = max(int(round(1.0 / (cfg.rate_hz * cfg.timestep_s))), 1)
    ts, rgbs, depths, xs, fingers = [], [], [], [], []
    T_optical = None
    try:
        for k in range(n_steps + 1):
            t = k * cfg.timestep_s
            data.mocap_pos[0] = _finger_at(t, script, top_z, cfg.finger_radius_m)
            if k % every == 0:
                mujoco.mj_forward(model, data)
                rgb, depth = renderer.render(data, "kinect", cfg.width, cfg.height, depth=True)
                if T_optical is None:
                    T_optical = optical_pose(data, cam_id)
                img = rgb.astype(np.float32)
                if cfg.noise_sigma > 0:
                    img += rng.standard_normal(img.shape, dtype=np.float32) * np.float32(cfg.noise_sigma)
                rgb = (np.clip(img, 0, 255) + 0.5).astype(np.uint8)
                z = depth.astype(np.float64)
                if cfg.depth_noise_coeff > 0:  # SimCamera's model: sigma = coeff z^2
                    z = z + rng.normal(0.0, 1.0, z.shape) * cfg.depth_noise_coeff * z**2
                lo, hi = cfg.depth_range_m
                z[(z < lo) | (z > hi)] = np.nan
                ts.append(data.time)
                rgbs.append(rgb)
                depths.append(z.astype(np.float32))
                xs.append(np.array(data.flexvert_xpos).copy())
                fingers.append(np.array(data.mocap_pos[0]).copy())
            if k < n_steps:
                mujoco.mj_step(model, data)
    finally:
        renderer.close()
    return DeformableSequence(name=name, seed=int(seed), mesh=mesh, t_s=np.array(ts), rgb=np.stack(rgbs),
                              depth_m=np.stack(depths), x_true=np.stack(xs), finger_m=np.stack(fingers), camera=camera,
                              T_world_cam=T_optical, script=dataclasses.asdict(cfg) | {"motion": script, "object": obj})
