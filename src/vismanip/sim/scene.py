"""Build the lab's MuJoCo model with ``mujoco.MjSpec``: floor, lights, arm, tool, ball, cameras.

The arm is generated from a :class:`~vismanip.robot.spec.RobotSpec`: one body per joint placed
at the joint's fixed transform, a hinge (or slide) joint with the spec's range, a capsule from
the joint to the next joint for collision and looks, and the spec's mass, centre of mass and
inertia as explicit inertials (so the numpy dynamics and MuJoCo describe the same arm). Each
joint is driven by a torque motor limited to the spec's torque; the joint servo that computes
the torques is :class:`vismanip.sim.drive.JointDrive`.

Contact groups (contype / conaffinity bits): the ball (1 / 2|4) touches the arm and tool (2 / 0)
and the floor and props (4 / 0); the arm does not touch itself, its tool or the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from ..robot.spec import RobotSpec, joint_motion
from ..runtime import ToolInfo
from ..spatial import T_CAM_MJCAM, R_to_quat_wxyz, look_at_R, make_T, rotz, rpy_to_R
from .config import BallConfig, CameraConfig, CupConfig, PhysicsConfig, RenderConfig, RobotConfig

__all__ = ["SceneParts", "LabScene", "build_scene", "CONTACT", "cup_tool_info"]

# contype, conaffinity of the contact groups (see module doc)
CONTACT = {
    "ball": (1, 2 | 4),
    "arm": (2, 0),
    "static": (4, 0),
    "none": (0, 0),
}

ARM_RGBA = (0.92, 0.92, 0.94, 1.0)
JOINT_RGBA = (0.25, 0.25, 0.28, 1.0)


def _pose(body_or_geom, T: np.ndarray) -> None:
    body_or_geom.pos = T[:3, 3]
    body_or_geom.quat = R_to_quat_wxyz(T[:3, :3])


def _set_contact(geom, group: str) -> None:
    geom.contype, geom.conaffinity = CONTACT[group]


@dataclass
class SceneParts:
    """Everything a scene is made of. ``hooks`` are called with the MjSpec before compiling
    (scenario-specific props: markers, target objects, ...)."""

    robot: RobotSpec
    robot_config: RobotConfig = field(default_factory=RobotConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    ball: BallConfig | None = field(default_factory=BallConfig)
    cup: CupConfig = field(default_factory=CupConfig)
    cameras: tuple[CameraConfig, ...] = ()
    render: RenderConfig = field(default_factory=RenderConfig)
    observer_eye_m: tuple[float, float, float] = (1.6, -3.2, 1.4)
    observer_target_m: tuple[float, float, float] = (1.5, 0.0, 0.7)
    hooks: list[Callable[[mujoco.MjSpec], None]] = field(default_factory=list)


@dataclass
class LabScene:
    """The compiled model and the names and frames the world needs."""

    model: mujoco.MjModel
    parts: SceneParts
    T_world_base: np.ndarray
    T_ee_tool: np.ndarray | None
    T_ee_cams: dict[str, np.ndarray]
    T_world_cams: dict[str, np.ndarray]
    joint_names: list[str]
    link_body_names: list[str]
    spec: mujoco.MjSpec | None = None
    T_link1_cams: dict[str, np.ndarray] = field(default_factory=dict)  # link1-mounted (panorama) rigs


def cup_tool_info(cup: CupConfig) -> tuple[np.ndarray, ToolInfo]:
    """``T_ee_tool`` of the cup (opening centre, +z out of the cup) and its ToolInfo."""
    T_ee_base = make_T(rpy_to_R(*np.radians(cup.mount_rpy_deg)), cup.offset_m)
    T = T_ee_base @ make_T(t=[0.0, 0.0, cup.bottom_thickness_m + cup.inner_depth_m])
    return T, ToolInfo(kind="cup", T_ee_tool=T, inner_radius_m=cup.inner_radius_m, depth_m=cup.inner_depth_m)


def _add_cup(body, cup: CupConfig, T_ee_in_body: np.ndarray) -> np.ndarray:
    """Add the cup's geoms to ``body`` (the last link); returns T_ee_tool."""
    T_ee_tool, _ = cup_tool_info(cup)
    T_body_tool = T_ee_in_body @ T_ee_tool
    r_in, depth, t_wall, t_bot = cup.inner_radius_m, cup.inner_depth_m, cup.wall_thickness_m, cup.bottom_thickness_m
    n = cup.segments
    m_bottom = cup.mass_kg * 0.4
    m_wall = cup.mass_kg * 0.6 / n

    def add(geom_type, size, T_tool_geom, mass, name=""):
        g = body.add_geom()
        g.name = name
        g.type = geom_type
        g.size = size
        _pose(g, T_body_tool @ T_tool_geom)
        g.mass = mass
        g.rgba = cup.rgba
        g.solref = cup.solref
        g.priority = 1
        g.friction = [cup.friction, 0.005, 0.0001]
        g.condim = 3
        _set_contact(g, "arm")
        return g

    # bottom plate: a cylinder below the inner volume
    # (a box, not a cylinder: MuJoCo's sphere-box contact gives the restitution that solref
    # asks for; its general convex sphere-cylinder contact was measured at 0.65 for solref
    # (0.008, 1.0), against 0.13 for the box)
    add(
        mujoco.mjtGeom.mjGEOM_BOX,
        [r_in + t_wall / 2.0, r_in + t_wall / 2.0, t_bot / 2.0],
        make_T(t=[0.0, 0.0, -depth - t_bot / 2.0]),
        m_bottom,
        "cup_bottom",
    )
    # wall: n boxes whose inner faces lie on the inner radius; each is wide enough that the
    # ring has no gap at the outer face either.
    half_w = (r_in + t_wall) * math.tan(math.pi / n) * 1.02
    for k in range(n):
        phi = 2.0 * math.pi * k / n
        T = make_T(rotz(phi), [(r_in + t_wall / 2.0) * math.cos(phi), (r_in + t_wall / 2.0) * math.sin(phi), -depth / 2.0])
        add(mujoco.mjtGeom.mjGEOM_BOX, [t_wall / 2.0, half_w, depth / 2.0 + t_bot / 2.0], T @ make_T(t=[0, 0, -t_bot / 2.0]), m_wall, f"cup_wall{k}")
    return T_ee_tool


#: the interception paddle: a light disc, diameter 10 cm, 1 cm thick (the lab's stand-in for the
#: end effector that meets the thrown cup in the CRS Catalyst-5 thesis, papers/004)
PADDLE_RADIUS_M = 0.05
PADDLE_THICKNESS_M = 0.01


def _add_paddle(body, T_ee_in_body: np.ndarray, radius: float = PADDLE_RADIUS_M, thickness: float = PADDLE_THICKNESS_M) -> np.ndarray:
    """A light disc paddle (diameter 10 cm by default); its face is the tool frame (+z out)."""
    T_ee_tool = make_T(t=[0.0, 0.0, thickness])
    g = body.add_geom()
    g.name = "paddle"
    g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    g.size = [radius, thickness / 2.0, 0.0]
    _pose(g, T_ee_in_body @ make_T(t=[0.0, 0.0, thickness / 2.0]))
    g.mass = 0.1
    g.rgba = (0.9, 0.3, 0.2, 1.0)
    _set_contact(g, "arm")
    return T_ee_tool


def camera_mount_T(cam: CameraConfig) -> np.ndarray:
    """Pose of the optical frame in its mount frame (ee for "hand", world for "world")."""
    p = np.asarray(cam.position_m, dtype=float)
    if cam.look_at_m is not None:
        return make_T(look_at_R(p, np.asarray(cam.look_at_m, dtype=float)), p)
    return make_T(rpy_to_R(*np.radians(cam.rpy_deg)), p)


def _add_camera(parent, cam: CameraConfig, T_parent_cam: np.ndarray) -> None:
    c = parent.add_camera()
    c.name = cam.name
    _pose(c, T_parent_cam @ T_CAM_MJCAM)
    if cam.fx > 0:
        # Explicit intrinsics: MuJoCo derives the frustum from sensor size and focal/principal
        # lengths; express them in pixels on a sensor of width x height "pixels".
        fy = cam.fy if cam.fy > 0 else cam.fx
        c.resolution = [cam.width, cam.height]
        c.sensor_size = [cam.width, cam.height]
        c.focal_pixel = [cam.fx, fy]
        # MuJoCo 4 moves the rendered principal point by *minus* ``principal_pixel`` (measured
        # with a rendered sphere, tests/sim/test_camera_projection.py), so the offset from the
        # image centre is negated here to put it at (cx, cy) in our pixel-centre convention.
        c.principal_pixel = [-(cam.cx - (cam.width - 1) / 2.0), -(cam.cy - (cam.height - 1) / 2.0)]
    else:
        c.fovy = cam.fovy_deg


def _new_spec(parts: SceneParts) -> mujoco.MjSpec:
    """An empty spec with the lab's name, compiler settings, physics options and visual defaults."""
    spec = mujoco.MjSpec()
    spec.modelname = f"vismanip_lab_{parts.robot.name}"
    spec.compiler.degree = False  # joint ranges in rad (camera fovy is always degrees)
    spec.option.timestep = parts.physics.timestep_s
    spec.option.gravity = parts.physics.gravity
    # RK4: a thrown ball follows the continuous flight model to a fraction of a millimetre; the
    # first-order (implicit-fast / Euler) integrators are off by g T dt / 2 (5 mm over 1 s),
    # which is as large as the estimation errors the catching skills care about
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    # ball impacts need a few more solver iterations than resting contacts
    spec.option.iterations = 50
    _set_visual_defaults(spec, parts)
    return spec


def _set_visual_defaults(spec: mujoco.MjSpec, parts: SceneParts) -> None:
    """Offscreen buffer size, render quality, headlight, near plane and extent."""
    w = max([c.width for c in parts.cameras] + [parts.render.observer_width, 640])
    h = max([c.height for c in parts.cameras] + [parts.render.observer_height, 480])
    spec.visual.global_.offwidth = w
    spec.visual.global_.offheight = h
    if parts.render.fast:
        spec.visual.quality.offsamples = 0
        spec.visual.quality.shadowsize = 0
    # fine sphere tessellation: with MuJoCo's default 28 slices a rendered ball's silhouette is
    # a polygon whose mean radius is 0.3-0.7 % short (measured), a range bias of 1 cm at 2 m
    # for a skill that reads depth from the apparent size; 64 x 32 leaves about 0.1 %
    spec.visual.quality.numslices = 64
    spec.visual.quality.numstacks = 32
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
    spec.visual.map.znear = 0.005
    spec.stat.extent = 3.0


def _add_room(spec: mujoco.MjSpec, render: RenderConfig) -> None:
    """The checkered floor, the backdrop walls and ceiling, and the sun light."""
    world = spec.worldbody
    # floor with a checker texture (gives images some structure)
    tex = spec.add_texture()
    tex.name = "grid"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = [0.42, 0.44, 0.46]
    tex.rgb2 = [0.36, 0.38, 0.40]
    tex.width = 512
    tex.height = 512
    mat = spec.add_material()
    mat.name = "floor"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    mat.texrepeat = [8, 8]
    floor = world.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [8.0, 8.0, 1.0]  # 3rd: render grid spacing, m
    floor.material = "floor"
    _set_contact(floor, "static")
    floor.solref = [0.01, 0.5]

    # a backdrop of four far walls instead of a skybox: llvmpipe renders the textured skybox at
    # about 7 ms per 640x480 frame, the walls at almost nothing (measured, MuJoCo 4.0.1)
    walls = [((14, 0, 7), (0, -90, 0)), ((-14, 0, 7), (0, 90, 0)), ((0, 14, 7), (90, 0, 0)), ((0, -14, 7), (-90, 0, 0)),
             ((0, 0, 21), (180, 0, 0))]  # and a ceiling, for cameras that look up
    for k, (pos, rpy) in enumerate(walls):
        wall = world.add_geom()
        wall.name = f"backdrop{k}"
        wall.type = mujoco.mjtGeom.mjGEOM_PLANE
        wall.size = [14.0, 14.0, 7.0]  # 3rd: render grid spacing (few quads = fast)
        wall.pos = pos
        wall.quat = R_to_quat_wxyz(rpy_to_R(*np.radians(rpy)))
        wall.rgba = [0.70, 0.74, 0.80, 1.0]
        _set_contact(wall, "none")

    light = world.add_light()
    light.name = "sun"
    light.pos = [1.0, -0.5, 4.0]
    light.dir = [-0.1, 0.1, -1.0]
    light.diffuse = [0.6, 0.6, 0.6]
    light.castshadow = not render.fast


@dataclass
class _Arm:
    """What :func:`_add_arm` built: the base pose, the last link's body and the link names."""

    T_world_base: np.ndarray
    last: object  # mujoco.MjsBody of the last link
    link_body_names: list[str]


def _add_arm(world, robot: RobotSpec, rc: RobotConfig) -> _Arm:
    """The arm of ``robot`` on its pedestal at the configured base pose (module doc)."""
    T_world_base = make_T(rotz(math.radians(rc.base_yaw_deg)), rc.base_position_m)
    base = world.add_body()
    base.name = "base"
    _pose(base, T_world_base)
    ped = base.add_geom()
    ped.name = "pedestal"
    ped.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    ped.size = [robot.base_radius, robot.base_height / 2.0, 0.0]
    ped.pos = [0.0, 0.0, robot.base_height / 2.0 - 1e-3]
    ped.rgba = JOINT_RGBA
    _set_contact(ped, "arm")

    d0 = robot.joints[0].T_prev_joint[:3, 3]
    if np.linalg.norm(d0) > 1e-6:
        g0 = base.add_geom()
        g0.name = "link0_geom"
        g0.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g0.fromto = [0.0, 0.0, 0.0, *d0]
        g0.size = [robot.joints[0].link_radius * 0.8, 0.0, 0.0]
        g0.rgba = ARM_RGBA
        _set_contact(g0, "none")

    parent = base
    link_names = []
    for i in range(robot.n):
        parent = _add_link(parent, robot, i)
        link_names.append(parent.name)
    return _Arm(T_world_base=T_world_base, last=parent, link_body_names=link_names)


def _add_link(parent, robot: RobotSpec, i: int):
    """Link ``i + 1``: its body, joint, capsule (or sphere), joint cylinder and inertial."""
    joint = robot.joints[i]
    link = parent.add_body()
    link.name = f"link{i + 1}"
    # MuJoCo's body frame at q is (placement) @ (motion by q about the joint axis at the
    # body origin). A q offset (DH theta) is a constant part of the motion along the same
    # axis, so it folds into the placement: body pose = T_prev_joint @ motion(offset).
    _pose(link, joint.T_prev_joint @ joint_motion(joint, 0.0))
    jt = link.add_joint()
    jt.name = joint.name
    jt.type = mujoco.mjtJoint.mjJNT_HINGE if joint.kind == "revolute" else mujoco.mjtJoint.mjJNT_SLIDE
    jt.axis = joint.axis
    jt.range = [joint.q_min, joint.q_max]
    jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    d = robot.link_length(i)
    g = link.add_geom()
    g.name = f"link{i + 1}_geom"
    _set_contact(g, "arm")
    g.rgba = ARM_RGBA
    g.mass = 0.0
    L = float(np.linalg.norm(d))
    if L > 1e-6:
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = [0.0, 0.0, 0.0, *d]
        g.size = [joint.link_radius * 0.8, 0.0, 0.0]
    else:
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [joint.link_radius, 0.0, 0.0]
    jg = link.add_geom()
    jg.name = f"joint{i + 1}_geom"
    jg.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    jg.size = [joint.link_radius, joint.link_radius * 0.9, 0.0]
    _pose(jg, make_T(np.eye(3) if abs(joint.axis[2]) > 0.99 else _axis_R(joint.axis)))
    jg.rgba = JOINT_RGBA
    jg.mass = 0.0
    _set_contact(jg, "none")
    link.explicitinertial = True
    link.mass = joint.mass
    link.ipos = robot.link_com(i)
    link.inertia = robot.link_inertia(i)
    link.iquat = [1.0, 0.0, 0.0, 0.0]
    return link


def _add_tool(last, parts: SceneParts) -> np.ndarray | None:
    """The ee site, the configured tool (cup, paddle or none) and its site; returns T_ee_tool."""
    robot, tool = parts.robot, parts.robot_config.tool
    site = last.add_site()
    site.name = "ee"
    _pose(site, robot.T_last_ee)

    T_ee_tool = None
    if tool == "cup":
        T_ee_tool = _add_cup(last, parts.cup, robot.T_last_ee)
    elif tool == "paddle":
        T_ee_tool = _add_paddle(last, robot.T_last_ee)
    elif tool == "hand":
        from .franka_hand import T_EE_TCP  # (the hand's geoms come from its scene hook)

        T_ee_tool = T_EE_TCP
    if T_ee_tool is not None:
        ts = last.add_site()
        ts.name = "tool"
        _pose(ts, robot.T_last_ee @ T_ee_tool)
    _add_tool_mass(last, parts, T_ee_tool)
    return T_ee_tool


def _add_tool_mass(last, parts: SceneParts, T_ee_tool: np.ndarray | None) -> None:
    """Fold the tool's mass into the last link's inertial (MuJoCo ignores geom masses when the
    body has an explicit inertial), the tool approximated as a point mass at its centre."""
    robot, tool = parts.robot, parts.robot_config.tool
    if tool == "cup":
        m_tool = parts.cup.mass_kg
        T_last_tool = robot.T_last_ee @ T_ee_tool
        p_tool = T_last_tool[:3, 3] - T_last_tool[:3, 2] * (parts.cup.inner_depth_m / 2)
    elif tool == "paddle":
        m_tool, p_tool = 0.1, robot.T_last_ee[:3, 3]
    else:
        m_tool, p_tool = 0.0, np.zeros(3)
    if m_tool > 0:
        m_link = last.mass
        com = (m_link * np.asarray(last.ipos) + m_tool * p_tool) / (m_link + m_tool)
        last.mass = m_link + m_tool
        last.ipos = com
        last.inertia = np.asarray(last.inertia) + m_tool * 0.04**2


def _add_cameras(world, last, parts: SceneParts, link1=None) -> tuple[dict[str, np.ndarray], ...]:
    """The configured cameras, on the last link ("hand"), in the world, or on the first link
    ("link1": a panorama rig, its N views added by :func:`vismanip.sim.panorama_camera.add_rig_views`);
    returns (T_ee_cams, T_world_cams, T_link1_cams) keyed by camera name."""
    T_ee_cams: dict[str, np.ndarray] = {}
    T_world_cams: dict[str, np.ndarray] = {}
    T_link1_cams: dict[str, np.ndarray] = {}
    for cam in parts.cameras:
        T = camera_mount_T(cam)
        if cam.mount == "hand":
            _add_camera(last, cam, parts.robot.T_last_ee @ T)
            T_ee_cams[cam.name] = T
        elif cam.mount == "link1":
            from .panorama_camera import add_rig_views

            add_rig_views(link1, cam, T, _add_camera)
            T_link1_cams[cam.name] = T
        else:
            _add_camera(world, cam, T)
            T_world_cams[cam.name] = T
    return T_ee_cams, T_world_cams, T_link1_cams


def _add_observer(world, parts: SceneParts) -> None:
    """The "observer" camera (videos): at ``observer_eye_m``, looking at ``observer_target_m``."""
    obs = world.add_camera()
    obs.name = "observer"
    eye = np.asarray(parts.observer_eye_m)
    _pose(obs, make_T(look_at_R(eye, np.asarray(parts.observer_target_m)), eye) @ T_CAM_MJCAM)
    obs.fovy = 50.0


def _add_ball(world, b: BallConfig) -> None:
    """The ball: a free body with a sphere geom and a thin spherical shell's inertia."""
    ball = world.add_body()
    ball.name = "ball"
    ball.pos = [2.0, 0.0, 1.0]
    fj = ball.add_freejoint()
    fj.name = "ball_free"
    bg = ball.add_geom()
    bg.name = "ball_geom"
    bg.type = mujoco.mjtGeom.mjGEOM_SPHERE
    bg.size = [b.radius_m, 0.0, 0.0]
    bg.rgba = b.rgba
    bg.friction = [b.friction, 0.005, 0.0001]
    bg.condim = 4
    _set_contact(bg, "ball")
    ball.explicitinertial = True
    ball.ipos = [0.0, 0.0, 0.0]  # (MjSpec does not default it to the body origin)
    ball.iquat = [1.0, 0.0, 0.0, 0.0]
    ball.mass = b.mass_kg
    i_shell = 2.0 / 3.0 * b.mass_kg * b.radius_m**2  # thin spherical shell
    ball.inertia = [i_shell, i_shell, i_shell]


def _add_motors(spec: mujoco.MjSpec, robot: RobotSpec) -> None:
    """Torque motors, one per arm joint, limited to the spec's torques where they are finite."""
    for joint in robot.joints:
        act = spec.add_actuator()
        act.name = f"motor_{joint.name}"
        act.target = joint.name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gainprm[0] = 1.0
        if math.isfinite(joint.torque_max):
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-joint.torque_max, joint.torque_max]


def build_scene(parts: SceneParts) -> LabScene:
    """Compile the lab model described by ``parts``.

    The steps, in the order their elements appear in the model: options and visual defaults,
    the room (floor, backdrop, light), the arm from its RobotSpec, the tool, the cameras and the
    observer, the ball, the scene hooks (which may change anything added before them), and the
    arm's torque motors.
    """
    spec = _new_spec(parts)
    _add_room(spec, parts.render)
    world = spec.worldbody
    arm = _add_arm(world, parts.robot, parts.robot_config)
    T_ee_tool = _add_tool(arm.last, parts)
    link1 = spec.body(arm.link_body_names[0]) if arm.link_body_names else None
    T_ee_cams, T_world_cams, T_link1_cams = _add_cameras(world, arm.last, parts, link1)
    _add_observer(world, parts)
    if parts.ball is not None:
        _add_ball(world, parts.ball)
    for hook in parts.hooks:
        hook(spec)
    _add_motors(spec, parts.robot)

    model = spec.compile()
    return LabScene(
        model=model,
        parts=parts,
        T_world_base=arm.T_world_base,
        T_ee_tool=T_ee_tool,
        T_ee_cams=T_ee_cams,
        T_world_cams=T_world_cams,
        joint_names=parts.robot.joint_names,
        link_body_names=arm.link_body_names,
        spec=spec,
        T_link1_cams=T_link1_cams,
    )


def _axis_R(axis: np.ndarray) -> np.ndarray:
    """A rotation whose z column is ``axis``."""
    from ..spatial import rotation_between

    return rotation_between(np.array([0.0, 0.0, 1.0]), axis)
