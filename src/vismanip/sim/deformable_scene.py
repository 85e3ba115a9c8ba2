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

The gripping sequences (:data:`GRIP_SEQUENCES`) have two fingertips (10 mm spheres on finger
links) under a wrist and forearm (mocap, non-colliding: the robot that hides part of the dough
from the camera). The fingers come down at seeded places, press 5 mm into the dough and hold it:
the pinched dough sticks to the pads, modelled by MuJoCo ``connect`` constraints, activated at the
grip, from each node within a few millimetres of a fingertip's axis to that fingertip (soft
contact and friction alone do not hold a flex). Then:

- ``dough-pinch``: the fingers grip the top of the disc near its edge (a seeded angle, 15-25 mm
  in), 60-80 mm apart, close to 15-25 mm (the dough between them is squeezed into a ridge), lift
  the pinch by 25-40 mm and drag the whole disc by 60-90 mm in a seeded direction in 0.3 s (fast
  rigid motion, up to about 0.5 m/s).
- ``dough-stretch``: one finger holds the disc near its centre (within 0.3 radii, opposite the
  pull), the other, on the hand, grips it 20 mm inside the edge and pulls it outward by 35-55 mm
  (the disc stretches between them); then both carry it by 50-80 mm in a seeded direction in
  0.25 s.
- ``dough-lift``: both fingers (40 mm apart) grip the rim on the far half of the disc (its top
  face turns toward the camera; each holds the nodes within 24 mm of its axis) and lift the flap
  by 50-80 mm while folding it 20-50 mm toward the centre.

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

__all__ = ["DoughSceneConfig", "DeformableSequence", "SEQUENCES", "GRIP_SEQUENCES", "dough_model_xml", "grip_model_xml", "grip_nodes",
           "record_sequence"]

SEQUENCES = ("dough-push", "dough-push-occluded", "sponge-squeeze", "dough-pinch", "dough-stretch", "dough-lift")
GRIP_SEQUENCES = ("dough-pinch", "dough-stretch", "dough-lift")  # two fingers that hold the dough (grip_model_xml)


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
    grip_finger_radius_m : the two fingertips of the gripping sequences (a Panda finger's pad).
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
    grip_finger_radius_m: float = 0.01

    def __post_init__(self) -> None:
        for name in ("radius_m", "thickness_m", "max_volume_m3", "young_modulus_pa", "mass_kg", "finger_radius_m",
                     "fovy_deg", "rate_hz", "timestep_s", "grip_finger_radius_m"):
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
    finger2_m : (T, 3) the second finger's centre (the gripping sequences), world, m; else None.
    finger_force_n : (T, 3) the force the fingers exert on the object (contacts and, in the
        gripping sequences, the grip's constraints: what a wrist force sensor measures, less the
        hand's weight), world, N.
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
    finger2_m: np.ndarray | None = None
    finger_force_n: np.ndarray | None = None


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


GRIP_HAND_M = 0.07  # the wrist above the fingertips, m
GRIP_ARM_M = (0.0, 0.05, 0.2)  # the forearm from the wrist, up and away from the camera, m
GRIP_ARM_RADIUS_M = 0.022
GRIP_REACH_M = 0.007  # a fingertip holds the nodes within its radius and this of its axis, m (the lift: 14 mm)


def _ring(angle: float, radius: float) -> np.ndarray:
    return radius * np.array([np.cos(angle), np.sin(angle)])


def _grip_script(name: str, cfg: DoughSceneConfig, rng: np.random.Generator, top_z: float) -> dict:
    """The seeded keyframes of a gripping sequence: times (s) and both fingertips' centres (world, m).

    The fingers come down 30 mm above their grip points, press 5 mm into the dough, grip (at
    ``grip_s``) and then move as each sequence says (module doc); between keyframes the motion
    is a smoothstep (zero velocity at each keyframe)."""
    R, rf = cfg.radius_m, cfg.grip_finger_radius_m
    press = 0.005
    z_grip = top_z + rf - press
    # the flap is lifted on the far half of the disc (its top face turns toward the camera)
    a = float(rng.uniform(np.pi / 6, 5 * np.pi / 6) if name == "dough-lift" else rng.uniform(0, 2 * np.pi))
    tangent = np.array([-np.sin(a), np.cos(a)])
    radial = np.array([np.cos(a), np.sin(a)])
    params: dict = {"grip_angle_rad": a}
    if name == "dough-pinch":
        r, gap0, gap1 = R - rng.uniform(0.015, 0.025), rng.uniform(0.06, 0.08), rng.uniform(0.015, 0.025)
        lift, drag_dir, drag = rng.uniform(0.025, 0.04), rng.uniform(0, 2 * np.pi), rng.uniform(0.06, 0.09)
        c = _ring(a, r)
        d = drag * np.array([np.cos(drag_dir), np.sin(drag_dir)])
        f1 = [c + gap0 / 2 * tangent, c + gap0 / 2 * tangent, c + gap1 / 2 * tangent, c + gap1 / 2 * tangent,
              c + gap1 / 2 * tangent + d]
        f2 = [c - gap0 / 2 * tangent, c - gap0 / 2 * tangent, c - gap1 / 2 * tangent, c - gap1 / 2 * tangent,
              c - gap1 / 2 * tangent + d]
        zs = [z_grip + 0.03, z_grip, z_grip, z_grip + lift, z_grip + lift]
        times = [0.3, 0.55, 0.95, 1.3, 1.6]
        params |= {"grip_radius_m": r, "gap_open_m": gap0, "gap_closed_m": gap1, "lift_m": lift,
                   "drag_direction_rad": drag_dir, "drag_m": drag}
        end = 1.9
    elif name == "dough-stretch":
        r1, r2 = rng.uniform(0.0, 0.3) * R, R - 0.02
        pull, move_dir, move = rng.uniform(0.035, 0.055), rng.uniform(0, 2 * np.pi), rng.uniform(0.05, 0.08)
        p1, p2 = -r1 * radial, r2 * radial
        m = move * np.array([np.cos(move_dir), np.sin(move_dir)])
        f1 = [p1, p1, p1, p1, p1 + m]
        f2 = [p2, p2, p2 + pull * radial, p2 + pull * radial, p2 + pull * radial + m]
        zs = [z_grip + 0.03, z_grip, z_grip + 0.005, z_grip + 0.005, z_grip + 0.005]
        times = [0.3, 0.55, 1.25, 1.45, 1.7]
        params |= {"anchor_radius_m": r1, "pull_radius_m": r2, "pull_m": pull, "move_direction_rad": move_dir, "move_m": move}
        end = 1.9
    elif name == "dough-lift":
        r, gap = R - 0.014, 0.04
        lift, fold = rng.uniform(0.05, 0.08), rng.uniform(0.02, 0.05)
        c = _ring(a, r)
        f1 = [c + gap / 2 * tangent, c + gap / 2 * tangent, c + gap / 2 * tangent - fold * radial]
        f2 = [c - gap / 2 * tangent, c - gap / 2 * tangent, c - gap / 2 * tangent - fold * radial]
        zs = [z_grip + 0.03, z_grip, z_grip + lift]
        times = [0.3, 0.55, 1.35]
        params |= {"grip_radius_m": r, "gap_m": gap, "lift_m": lift, "fold_m": fold, "grip_reach_m": 0.014}
        end = 1.7
    else:
        raise ValueError(f"sequence: expected one of {list(GRIP_SEQUENCES)}, got {name!r}")
    keys = [[t, *np.r_[p, z].tolist(), *np.r_[q, z].tolist()] for t, p, q, z in zip(times, f1, f2, zs)]
    params.setdefault("grip_reach_m", GRIP_REACH_M)
    return {"keyframes": [[0.0, *keys[0][1:]], *keys], "grip_s": times[1], "end_s": end, "press_depth_m": press,
            "settle_s": times[0], "hand_on_second_finger": name == "dough-stretch"} | {k: float(v) for k, v in params.items()}


def _fingers_at(t: float, keys: list) -> tuple[np.ndarray, np.ndarray]:
    """Both fingertips at time t of a gripping script (smoothstep between keyframes)."""
    k = np.asarray(keys, dtype=float)
    if t >= k[-1, 0]:
        x = k[-1, 1:]
    else:
        i = int(np.searchsorted(k[:, 0], t, side="right")) - 1
        s = (t - k[i, 0]) / (k[i + 1, 0] - k[i, 0])
        s = s * s * (3 - 2 * s)
        x = k[i, 1:] + (k[i + 1, 1:] - k[i, 1:]) * s
    return x[:3], x[3:]


def grip_nodes(mesh: TetMesh, centre_xy_m: np.ndarray, radius_m: float) -> np.ndarray:
    """The nodes a fingertip holds: those within ``radius_m`` of its axis (a vertical line through
    ``centre_xy_m``, world m), through the dough's whole thickness (the pinched dough sticks to the
    pad and is squeezed against it)."""
    return np.flatnonzero(np.linalg.norm(mesh.nodes[:, :2] - np.asarray(centre_xy_m)[None], axis=1) < radius_m)


def grip_model_xml(cfg: DoughSceneConfig, mesh: TetMesh, T_world_cam: np.ndarray, grips: tuple[np.ndarray, np.ndarray]) -> str:
    """The MJCF of a gripping sequence: :func:`dough_model_xml`'s table, dough and camera with two
    mocap fingertips (``finger``, ``finger2``: colliding spheres on non-colliding finger
    capsules), the wrist and forearm above them (mocap ``hand``, non-colliding: the robot that
    hides the dough) and, per fingertip, one inactive ``connect`` constraint for each node it will
    hold (``grips``: node indices; activated at the grip, :func:`record_sequence`)."""
    base = dough_model_xml(cfg, mesh, T_world_cam)
    rf = cfg.grip_finger_radius_m
    arm = _fmt(GRIP_ARM_M)
    bodies = "".join(
        f'<body name="{n}" mocap="true" pos="{0.05 * i} 0 0.3">'
        f'<geom name="{n}" type="sphere" size="{rf}" rgba="0.85 0.85 0.88 1"/>'
        f'<geom type="capsule" fromto="0 0 0 0 0 {GRIP_HAND_M}" size="{0.8 * rf}" contype="0" conaffinity="0" '
        f'rgba="0.85 0.85 0.88 1"/></body>' for i, n in enumerate(("finger", "finger2")))
    bodies += (f'<body name="hand" mocap="true" pos="0 0 0.4"><geom type="box" size="0.02 0.02 0.01" contype="0" '
               f'conaffinity="0" rgba="0.9 0.9 0.92 1"/><geom name="arm_link" type="capsule" fromto="0 0 0 {arm}" '
               f'size="{GRIP_ARM_RADIUS_M}" contype="0" conaffinity="0" rgba="0.9 0.9 0.92 1"/></body>')
    eqs = "".join(f'<connect body1="dough_{int(i)}" body2="{n}" anchor="0 0 0" active="false" solref="0.004 1"/>'
                  for n, nodes in zip(("finger", "finger2"), grips) for i in nodes)
    start = base.index('<body name="finger"')
    stop = base.index("</body>", start) + len("</body>")
    return base[:start] + bodies + base[stop:].replace("</worldbody>", f"</worldbody><equality>{eqs}</equality>")


def _record_grip(name: str, seed: int, cfg: DoughSceneConfig, duration_s: float | None) -> DeformableSequence:
    rng = np.random.default_rng(seed)
    mesh, obj = _object(name, cfg)
    top_z = float(mesh.nodes[:, 2].max())
    script = _grip_script(name, cfg, rng, top_z)
    keys = script["keyframes"]
    at_grip = _fingers_at(script["grip_s"], keys)
    reach = cfg.grip_finger_radius_m + script["grip_reach_m"]
    grips = tuple(grip_nodes(mesh, p[:2], reach) for p in at_grip)
    if any(len(g) == 0 for g in grips):
        raise RuntimeError(f"{name} seed {seed}: a fingertip holds no node of the dough")
    script["grip_nodes"] = [g.tolist() for g in grips]
    T_wc = look_at_pose(cfg.eye_m, cfg.target_m)
    model = mujoco.MjModel.from_xml_string(grip_model_xml(cfg, mesh, T_wc, grips))
    data = mujoco.MjData(model)
    if model.nflexvert != mesh.n_nodes:
        raise RuntimeError(f"flex has {model.nflexvert} vertices, the mesh {mesh.n_nodes}")
    mocap = {n: int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)]) for n in ("finger", "finger2", "hand")}
    eq_body = model.eq_obj1id.copy()
    duration = script["end_s"] if duration_s is None else float(duration_s)

    def place(t: float) -> None:
        p1, p2 = _fingers_at(t, keys)
        data.mocap_pos[mocap["finger"]] = p1
        data.mocap_pos[mocap["finger2"]] = p2
        wrist = p2 if script["hand_on_second_finger"] else 0.5 * (p1 + p2)
        data.mocap_pos[mocap["hand"]] = wrist + [0.0, 0.0, GRIP_HAND_M]

    def grip() -> None:  # hold each node where it is now, relative to its fingertip
        mujoco.mj_kinematics(model, data)
        for j in range(model.neq):
            finger = int(model.body_mocapid[model.eq_obj2id[j]])
            model.eq_data[j, 3:6] = data.xpos[eq_body[j]] - data.mocap_pos[finger]
        data.eq_active[:] = 1

    seq = _simulate_and_render(name, seed, cfg, mesh, model, data, duration, rng, place,
                               {int(round(script["grip_s"] / cfg.timestep_s)): grip}, second_finger=True)
    return dataclasses.replace(seq, script=dataclasses.asdict(cfg) | {"motion": script, "object": obj})


def record_sequence(name: str, seed: int, cfg: DoughSceneConfig = DoughSceneConfig(), duration_s: float | None = None) -> DeformableSequence:
    """Simulate and render one sequence (module doc): ``duration_s`` defaults to the script's."""
    if name not in SEQUENCES:
        raise ValueError(f"sequence: expected one of {list(SEQUENCES)}, got {name!r}")
    if name in GRIP_SEQUENCES:
        return _record_grip(name, seed, cfg, duration_s)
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

    def place(t: float) -> None:
        data.mocap_pos[0] = _finger_at(t, script, top_z, cfg.finger_radius_m)

    seq = _simulate_and_render(name, seed, cfg, mesh, model, data, duration, rng, place, {})
    return dataclasses.replace(seq, script=dataclasses.asdict(cfg) | {"motion": script, "object": obj})


def finger_force(model, data, finger_geoms: set) -> np.ndarray:
    """The force (3,) N, world, that the ``finger_geoms`` exert on the object: their contacts
    (``mj_contactForce``: the force on the contact's second geom, in its frame) and the active
    ``connect`` constraints of the grip (their ``efc_force`` rows: the force on ``body1``, the
    object's node, in world axes)."""
    total = np.zeros(3)
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        sign = 1.0 if c.geom1 in finger_geoms else (-1.0 if c.geom2 in finger_geoms else 0.0)
        if sign != 0.0:
            mujoco.mj_contactForce(model, data, i, f6)
            total += sign * (np.asarray(c.frame).reshape(3, 3).T @ f6[:3])
    rows = np.flatnonzero(np.asarray(data.efc_type[:data.nefc]) == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    if rows.size:
        total += np.asarray(data.efc_force[rows]).reshape(-1, 3).sum(axis=0)
    return total


def _simulate_and_render(name: str, seed: int, cfg: DoughSceneConfig, mesh: TetMesh, model, data, duration: float,
                         rng: np.random.Generator, place, events: dict, second_finger: bool = False) -> DeformableSequence:
    """Step the physics for ``duration`` s (``place(t)`` moves the mocap bodies before each step,
    ``events[k]()`` runs before step k), rendering a noisy RGB-D frame at the camera's rate."""
    renderer = Renderer(model)
    camera = PinholeCamera.from_fovy(cfg.width, cfg.height, cfg.fovy_deg)
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "kinect")
    f2 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "finger2") if second_finger else -1
    f2 = int(model.body_mocapid[f2]) if f2 >= 0 else -1
    n_steps = int(round(duration / cfg.timestep_s))
    every = max(int(round(1.0 / (cfg.rate_hz * cfg.timestep_s))), 1)
    tips = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in (("finger", "finger2") if second_finger else ("finger",))}
    ts, rgbs, depths, xs, fingers, fingers2, forces = [], [], [], [], [], [], []
    T_optical = None
    try:
        for k in range(n_steps + 1):
            t = k * cfg.timestep_s
            place(t)
            if k in events:
                events[k]()
            if k % every == 0:
                mujoco.mj_forward(model, data)
                forces.append(finger_force(model, data, tips))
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
                if f2 >= 0:
                    fingers2.append(np.array(data.mocap_pos[f2]).copy())
            if k < n_steps:
                mujoco.mj_step(model, data)
    finally:
        renderer.close()
    return DeformableSequence(name=name, seed=int(seed), mesh=mesh, t_s=np.array(ts), rgb=np.stack(rgbs),
                              depth_m=np.stack(depths), x_true=np.stack(xs), finger_m=np.stack(fingers), camera=camera,
                              T_world_cam=T_optical, script={}, finger2_m=np.stack(fingers2) if fingers2 else None,
                              finger_force_n=np.stack(forces))
