"""The aerial lab's MuJoCo model (``mujoco.MjSpec``): a multirotor with an arm, a bar on a stand.

What the model holds (names in quotes are the model's):

- "vehicle": a free body with the RotorS Pelican's mass and inertia
  (:class:`~vismanip.sim.quadrotor.QuadrotorConfig`), a hub box, four arms and four rotor
  discs (bodies "rotor0".."rotor3", each with its mass); a site per rotor carries a ``general``
  actuator "thrust0".."thrust3": ``ctrl`` is the commanded thrust (N) inside the rotor's
  thrust limits, ``dyntype filter`` with the motor time constant makes the applied thrust
  ``act`` follow it to first order, and the gear ``(0, 0, 1, 0, 0, s_i c)`` turns it into a
  force along the rotor's z (the body z) and the rotor's drag moment ``s_i c T`` about it.
- the arm: the ROBOTIS OpenManipulator-X (:func:`vismanip.robot.models.openmanipulator_x`:
  URDF kinematics, masses, centres of mass and inertias; XM430-W350 limits), hung upside down
  under the vehicle (:class:`ArmConfig`), bodies "arm_base", "link1".."link4", joints
  "joint1".."joint4" driven by position servos "servo_joint1".. (kp, kv, torque limited to the
  servo's stall torque); its two-finger gripper from :mod:`vismanip.sim.gripper` (actuator
  "gripper", stroke 20-75 mm) and the site "ee" at the grasp centre.
- cameras: "onboard" on the vehicle (pitched 65 deg down, 90 deg vertical field: it
  sees the bar from about 1 m away and the workspace under the nose, where the gripper works), "hand" on the gripper (eye-in-hand, looking along the
  approach axis between the fingers), "observer" in the world (videos).
- the target: "bar" (a free body: a cylinder, two thin end plates carrying four coloured disc
  markers "bar_marker0".."bar_marker3" in a trapezoid, so that the set has no rotational
  symmetry), resting in the U-shaped cradles of two supports on a stand; it is held by contact
  and gravity only.
- the room of the other labs (floor, backdrop, light: :func:`vismanip.sim.scene._add_room`).

Contact groups (contype / conaffinity): vehicle (8 / 1|4) touches the bar and the static
world; arm and fingers (2 / 4) touch the bar and the static world; the bar (1 / 2|4) touches
the arm, the vehicle and the static world; static (4 / 0); markers (0 / 0). The vehicle does
not touch its own arm.

Frames: ``world`` z up; ``body`` (vehicle): x forward (rotor 0), z up; the arm's base frame
``arm_base`` is the OMX base frame turned by ``mount_rpy_deg`` (default roll 180 deg: its z
points down), so at q = 0 the arm reaches forward under the vehicle and ``q = (0, 0, 0, -pi/2)``
points the gripper straight down. ``bar`` frame: origin at the bar's axis midpoint, y along the
bar, z up when resting.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..config import check_positive, check_range, check_vector
from ..errors import ConfigError
from ..robot.models.openmanipulator_x import OMX_BASE_MASS, openmanipulator_x
from ..robot.spec import RobotSpec
from ..spatial import (
    T_CAM_MJCAM,
    R_to_quat_wxyz,
    look_at_R,
    make_T,
    rotx,
    rotz,
    rpy_to_R,
)
from .config import RenderConfig
from .gripper import GripperConfig, gripper_hook
from .quadrotor import AutopilotGains, QuadrotorConfig
from .scene import _add_link, _add_room

__all__ = ["ArmConfig", "BarConfig", "WindConfig", "MountedCamera", "AerialConfig", "AerialModel",
           "build_aerial_model", "AERIAL_CONTACT", "MARKER_RGBA"]

AERIAL_CONTACT = {"vehicle": (8, 1 | 4), "arm": (2, 4), "bar": (1, 2 | 4), "static": (4, 0), "none": (0, 0)}
MARKER_RGBA = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.75, 0.1, 1.0), (0.1, 0.2, 0.95, 1.0), (0.95, 0.85, 0.05, 1.0))


@dataclass(frozen=True)
class ArmConfig:
    """The arm under the vehicle: the OpenManipulator-X and its servos (module doc).

    Link lengths, masses, joint ranges and limits come from the robot model
    (:mod:`vismanip.robot.models.openmanipulator_x`): links 0.0595 + 0.017 m (base to
    shoulder), |(0.024, 0.128)| = 0.130 m, 0.124 m, 0.126 m (wrist to grasp centre); moving link
    masses 0.098, 0.139, 0.133, 0.143 kg and the base 0.079 kg; ranges j1 -pi..pi,
    j2 -2.05..pi/2, j3 -pi/2..1.53, j4 -1.8..2.0 rad; XM430-W350: 4.8 rad/s no-load, 4.1 N m stall.

    Attributes
    ----------
    mount_position_m : (3,) the arm base frame's origin in the vehicle body frame, m.
    mount_rpy_deg : (3,) its orientation in the body frame (roll, pitch, yaw), degrees.
    servo_kp : position gain of each joint servo, N m / rad.
    servo_kv : its velocity gain, N m s / rad.
    armature_kg_m2 : reflected rotor inertia added to each joint, kg m^2 (not published; a
        small value that keeps the light distal joints well conditioned).
    range_margin_rad : the lab keeps the servo set-points this far inside the joint ranges.
    finger_armature_kg : reflected inertia of the gripper's drive on each finger's slide joint,
        kg (a stand-in for the servo behind the rack: with the fingers' own 1 g, the stiff
        gripper drive oscillates through a held bar at 2 ms steps; 0.05 kg holds it).
    gripper : the two-finger gripper (:class:`vismanip.sim.gripper.GripperConfig`).
    """

    mount_position_m: tuple[float, float, float] = (0.0, 0.0, -0.035)
    mount_rpy_deg: tuple[float, float, float] = (180.0, 0.0, 0.0)
    servo_kp: float = 40.0
    servo_kv: float = 1.0
    armature_kg_m2: float = 0.002
    range_margin_rad: float = 0.02
    finger_armature_kg: float = 0.05
    gripper: GripperConfig = field(default_factory=lambda: GripperConfig(kp=2000.0, solref=(0.004, 1.0), impratio=10.0))

    def __post_init__(self) -> None:
        check_vector("arm.mount_position_m", self.mount_position_m, 3)
        check_vector("arm.mount_rpy_deg", self.mount_rpy_deg, 3)
        for name in ("servo_kp", "servo_kv"):
            check_positive(f"arm.{name}", getattr(self, name))
        check_range("arm.armature_kg_m2", self.armature_kg_m2, 0.0, 1.0)
        check_range("arm.range_margin_rad", self.range_margin_rad, 0.0, 0.5)
        check_range("arm.finger_armature_kg", self.finger_armature_kg, 0.0, 10.0)

    @property
    def robot(self) -> RobotSpec:
        """The arm's :class:`RobotSpec` (kinematics, inertials, limits)."""
        return openmanipulator_x()

    @property
    def T_body_armbase(self) -> np.ndarray:
        """(4, 4) pose of the arm's base frame in the vehicle body frame."""
        return make_T(rpy_to_R(*np.radians(self.mount_rpy_deg)), self.mount_position_m)


@dataclass(frozen=True)
class BarConfig:
    """The bar and its stand (module doc).

    Attributes
    ----------
    length_m, diameter_m, mass_kg : the bar (a 30 mm tube: the gripper's 20-75 mm stroke
        squeezes it), m and kg; ``mass_kg`` includes the end plates.
    center_m : (3,) the bar's axis midpoint when it rests in the cradles, world, m.
    yaw_deg : the bar lies along ``rotz(yaw) @ (0, 1, 0)``, degrees.
    support_offset_m : the two supports at +-offset along the bar from its middle, m.
    table_height_m : height of the stand's top, m (below the bar).
    friction : sliding friction of the bar.
    marker_xy_m : (4, 2) marker centres on the end plates, (x across, y along) in the bar
        frame, m: a trapezoid (wide at -y, narrow at +y).
    marker_radius_m : radius of each disc marker, m.
    """

    length_m: float = 0.4
    diameter_m: float = 0.03
    mass_kg: float = 0.2
    center_m: tuple[float, float, float] = (0.0, 0.0, 1.0)
    yaw_deg: float = 0.0
    support_offset_m: float = 0.13
    table_height_m: float = 0.9
    friction: float = 1.0
    marker_xy_m: tuple[tuple[float, float], ...] = ((-0.07, -0.09), (0.07, -0.09), (0.05, 0.09), (-0.05, 0.09))
    marker_radius_m: float = 0.012

    def __post_init__(self) -> None:
        for name in ("length_m", "diameter_m", "mass_kg", "support_offset_m", "table_height_m", "friction", "marker_radius_m"):
            check_positive(f"bar.{name}", getattr(self, name))
        check_vector("bar.center_m", self.center_m, 3)
        if len(self.marker_xy_m) < 4 or any(len(p) != 2 for p in self.marker_xy_m):
            raise ConfigError(f"bar.marker_xy_m: expected 4 or more (x, y) pairs, got {self.marker_xy_m!r}")
        if not self.support_offset_m + 0.02 < self.length_m / 2:
            raise ConfigError(f"bar.support_offset_m: expected < length_m / 2 - 0.02 = {self.length_m / 2 - 0.02}, "
                              f"got {self.support_offset_m!r}")
        if not self.table_height_m < self.center_m[2] - self.diameter_m:
            raise ConfigError(f"bar.table_height_m: expected below the bar (< {self.center_m[2] - self.diameter_m}), "
                              f"got {self.table_height_m!r}")

    @property
    def T_world_bar(self) -> np.ndarray:
        """(4, 4) the resting bar's pose."""
        return make_T(rotz(np.radians(self.yaw_deg)), self.center_m)

    @property
    def plate_top_z_m(self) -> float:
        """Height of the end plates' top face above the bar axis, m."""
        return self.diameter_m / 2 + 0.003

    @property
    def marker_points_bar(self) -> np.ndarray:
        """(N, 3) marker centres on the plates' top face, bar frame, m."""
        xy = np.asarray(self.marker_xy_m, dtype=float)
        return np.column_stack([xy, np.full(len(xy), self.plate_top_z_m + 0.0005)])


@dataclass(frozen=True)
class WindConfig:
    """Wind on the vehicle: a mean force plus gusts (first-order Gauss-Markov, per world axis).

    The gust force ``g`` follows ``g' = -g / tau + sigma sqrt(2 / tau) w`` (w white noise),
    stepped exactly: ``g_{k+1} = a g_k + sigma sqrt(1 - a^2) n_k``, ``a = exp(-dt / tau)``,
    n_k ~ N(0, 1): a stationary process with standard deviation ``sigma`` and correlation time
    ``tau``. This is the first-order form of the Dryden turbulence spectrum (MIL-F-8785C gives
    a velocity component the spectrum of such a filter with tau = L / V); the force is
    modelled directly instead of through a drag law.

    Attributes
    ----------
    mean_force_n : (3,) steady wind force, world frame, N.
    gust_sigma_n : standard deviation of the horizontal gust force per axis, N.
    gust_vertical_ratio : sigma of the vertical gust / sigma of a horizontal one.
    gust_time_constant_s : tau, s.
    """

    mean_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_n: float = 0.0
    gust_vertical_ratio: float = 0.5
    gust_time_constant_s: float = 0.5

    def __post_init__(self) -> None:
        check_vector("wind.mean_force_n", self.mean_force_n, 3)
        check_range("wind.gust_sigma_n", self.gust_sigma_n, 0.0, 100.0)
        check_range("wind.gust_vertical_ratio", self.gust_vertical_ratio, 0.0, 10.0)
        check_positive("wind.gust_time_constant_s", self.gust_time_constant_s)


@dataclass(frozen=True)
class MountedCamera:
    """A camera fixed to the vehicle body ("onboard") or the gripper's last link ("hand").

    ``position_m`` and ``look_at_m`` (3,) are in the mount frame, m; ``up`` (3,) is the mount
    direction that appears upward in the image; 640 x 480 px, vertical field of view in degrees.
    """

    name: str
    position_m: tuple[float, float, float]
    look_at_m: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fovy_deg: float = 70.0
    width: int = 640
    height: int = 480

    def __post_init__(self) -> None:
        for name in ("position_m", "look_at_m", "up"):
            check_vector(f"camera {self.name}.{name}", getattr(self, name), 3)
        check_range(f"camera {self.name}.fovy_deg", self.fovy_deg, 1.0, 170.0)
        check_range(f"camera {self.name}.width", self.width, 16, 4096)
        check_range(f"camera {self.name}.height", self.height, 16, 4096)

    @property
    def T_mount_cam(self) -> np.ndarray:
        """(4, 4) the optical frame (x right, y down, z forward) in the mount frame."""
        p = np.asarray(self.position_m, dtype=float)
        return make_T(look_at_R(p, np.asarray(self.look_at_m, dtype=float), np.asarray(self.up, dtype=float)), p)


ONBOARD = MountedCamera("onboard", position_m=(0.09, 0.0, -0.04), look_at_m=(0.37, 0.0, -0.64), fovy_deg=90.0)
HAND = MountedCamera("hand", position_m=(0.0, 0.0, -0.05), look_at_m=(0.16, 0.0, 0.0), up=(0.0, 0.0, -1.0), fovy_deg=75.0)


@dataclass(frozen=True)
class AerialConfig:
    """Everything the aerial lab is made of.

    Attributes
    ----------
    quadrotor, arm, bar, wind, gains : the parts (see their classes).
    timestep_s : physics step, s (implicit-fast integration: the servos' velocity gains and
        the stiff cradle contacts are integrated implicitly).
    control_rate_hz : the autopilot's rate, Hz (a whole number of physics steps).
    onboard, hand : the two cameras.
    observer_eye_m, observer_target_m : (3,) the outside view's camera, world, m.
    """

    quadrotor: QuadrotorConfig = field(default_factory=QuadrotorConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    bar: BarConfig = field(default_factory=BarConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    gains: AutopilotGains = field(default_factory=AutopilotGains)
    timestep_s: float = 0.002
    control_rate_hz: float = 500.0
    onboard: MountedCamera = ONBOARD
    hand: MountedCamera = HAND
    observer_eye_m: tuple[float, float, float] = (-0.7, -1.5, 1.65)
    observer_target_m: tuple[float, float, float] = (-0.3, 0.0, 1.15)

    def __post_init__(self) -> None:
        check_range("aerial.timestep_s", self.timestep_s, 1e-4, 0.005)
        check_positive("aerial.control_rate_hz", self.control_rate_hz)
        n = 1.0 / (self.control_rate_hz * self.timestep_s)
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ConfigError(f"aerial.control_rate_hz: expected 1 / (k timestep_s) for a whole k >= 1, got {self.control_rate_hz!r}")
        check_vector("aerial.observer_eye_m", self.observer_eye_m, 3)
        check_vector("aerial.observer_target_m", self.observer_target_m, 3)


@dataclass
class AerialModel:
    """The compiled model and the frames the world needs."""

    model: mujoco.MjModel
    config: AerialConfig
    robot: RobotSpec
    T_body_onboard: np.ndarray  # (4, 4) optical frame of "onboard" in the vehicle body frame
    T_ee_hand: np.ndarray  # (4, 4) optical frame of "hand" in the ee (grasp centre) frame
    spec: mujoco.MjSpec | None = None


def _geom(body, name: str, gtype, size, pos=(0, 0, 0), R=None, rgba=(0.3, 0.3, 0.3, 1.0), group: str = "none", mass=None):
    g = body.add_geom()
    g.name, g.type, g.size, g.pos, g.rgba = name, gtype, list(size) + [0.0] * (3 - len(size)), list(pos), list(rgba)
    if R is not None:
        g.quat = R_to_quat_wxyz(R)
    g.contype, g.conaffinity = AERIAL_CONTACT[group]
    if mass is not None:
        g.mass = mass
    return g


def _add_mj_camera(body, cam: MountedCamera, T_body_cam: np.ndarray) -> None:
    c = body.add_camera()
    c.name = cam.name
    T = T_body_cam @ T_CAM_MJCAM
    c.pos, c.quat, c.fovy = T[:3, 3], R_to_quat_wxyz(T[:3, :3]), cam.fovy_deg


def _add_vehicle(world, cfg: AerialConfig):
    """The vehicle body, its rotors and rotor sites, and the onboard camera (module doc)."""
    q = cfg.quadrotor
    v = world.add_body()
    v.name = "vehicle"
    v.pos = [0.0, 0.0, 1.5]
    v.add_freejoint().name = "vehicle_free"
    v.explicitinertial, v.mass, v.ipos, v.iquat, v.inertia = True, q.mass_kg, [0, 0, 0], [1, 0, 0, 0], list(q.inertia_kg_m2)
    box = mujoco.mjtGeom.mjGEOM_BOX
    _geom(v, "vehicle_hub", box, np.asarray(q.body_size_m) / 2, rgba=(0.15, 0.15, 0.18, 1.0), group="vehicle")
    colours = ((0.85, 0.15, 0.1, 0.45), (0.2, 0.3, 0.8, 0.45), (0.2, 0.3, 0.8, 0.45), (0.2, 0.3, 0.8, 0.45))
    for i, p in enumerate(q.rotor_positions_m):
        arm = _geom(v, f"vehicle_arm{i}", mujoco.mjtGeom.mjGEOM_CAPSULE, [0.008], rgba=(0.2, 0.2, 0.22, 1.0), group="vehicle")
        arm.fromto = [0.0, 0.0, 0.0, p[0], p[1], p[2] - 0.01]
        r = v.add_body()
        r.name, r.pos = f"rotor{i}", list(p)
        m = q.rotor_mass_kg
        r.explicitinertial, r.mass, r.ipos, r.iquat = True, max(m, 1e-6), [0, 0, 0], [1, 0, 0, 0]
        r.inertia = [max(m, 1e-6) * (q.rotor_radius_m**2) / 4] * 2 + [max(m, 1e-6) * q.rotor_radius_m**2 / 2]
        _geom(r, f"rotor{i}_disc", mujoco.mjtGeom.mjGEOM_CYLINDER, [q.rotor_radius_m, 0.004], rgba=colours[i], group="vehicle")
        s = v.add_site()
        s.name, s.pos = f"rotor{i}", list(p)
    T_body_onboard = cfg.onboard.T_mount_cam
    _add_mj_camera(v, cfg.onboard, T_body_onboard)
    return v, T_body_onboard


def _add_arm(vehicle, cfg: AerialConfig, robot: RobotSpec):
    """The OMX under the vehicle: base body, links (the fixed-base lab's builder), ee site, hand camera."""
    base = vehicle.add_body()
    base.name = "arm_base"
    T = cfg.arm.T_body_armbase
    base.pos, base.quat = T[:3, 3], R_to_quat_wxyz(T[:3, :3])
    base.explicitinertial, base.mass, base.ipos, base.iquat = True, OMX_BASE_MASS, [0.0, 0.0, 0.02], [1, 0, 0, 0]
    base.inertia = [5e-5, 5e-5, 5e-5]
    _geom(base, "arm_base_geom", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.025, 0.012], pos=(0, 0, 0.012), rgba=(0.25, 0.25, 0.28, 1.0))
    parent = base
    for i in range(robot.n):
        parent = _add_link(parent, robot, i)
        j = parent.joints[0]
        j.armature = cfg.arm.armature_kg_m2
    ee = parent.add_site()
    ee.name = "ee"
    ee.pos = robot.T_last_ee[:3, 3]
    T_ee_hand = cfg.hand.T_mount_cam
    _add_mj_camera(parent, cfg.hand, robot.T_last_ee @ T_ee_hand)
    return T_ee_hand


def _add_bar_and_stand(world, b: BarConfig) -> None:
    """The stand, the two cradled supports and the bar with its plates and markers (module doc)."""
    T = b.T_world_bar
    R = T[:3, :3]
    r, box, static = b.diameter_m / 2, mujoco.mjtGeom.mjGEOM_BOX, "static"

    def place(p_bar):
        return (T @ np.array([*p_bar, 1.0]))[:3]

    zc, top = b.center_m[2], b.table_height_m
    grey, dark = (0.55, 0.5, 0.45, 1.0), (0.3, 0.28, 0.26, 1.0)
    _geom(world, "stand_top", box, [0.15, b.length_m / 2 + 0.05, 0.02], pos=place([0, 0, top - 0.02 - zc]), R=R, rgba=grey, group=static)
    _geom(world, "stand_leg", box, [0.05, 0.05, (top - 0.04) / 2], pos=place([0, 0, (top - 0.04) / 2 - zc]), R=R, rgba=dark, group=static)
    h = zc - r - top
    for k, s in enumerate((-1.0, 1.0)):
        y = s * b.support_offset_m
        _geom(world, f"support{k}", box, [0.025, 0.012, h / 2], pos=place([0, y, -r - h / 2]), R=R, rgba=dark, group=static)
        for j, sx in enumerate((-1.0, 1.0)):
            _geom(world, f"support{k}_lip{j}", box, [0.004, 0.012, r / 2], pos=place([sx * (r + 0.0045), y, -r / 2]),
                  R=R, rgba=dark, group=static)
    bar = world.add_body()
    bar.name, bar.pos, bar.quat = "bar", T[:3, 3], R_to_quat_wxyz(R)
    bar.add_freejoint().name = "bar_free"
    m_plate = 0.1 * b.mass_kg / 2
    g = _geom(bar, "bar_geom", mujoco.mjtGeom.mjGEOM_CYLINDER, [r, b.length_m / 2], R=rotx(np.pi / 2), rgba=(0.75, 0.75, 0.78, 1.0),
              group="bar", mass=0.9 * b.mass_kg)
    g.friction, g.condim = [b.friction, 0.005, 0.0001], 4
    for k, s in enumerate((-1.0, 1.0)):
        ys = [p[1] for p in b.marker_xy_m if np.sign(p[1]) == s] or [s * 0.07]
        _geom(bar, f"bar_plate{k}", box, [0.082, 0.022, 0.0015], pos=(0.0, float(np.mean(ys)), r + 0.0015),
              rgba=(0.95, 0.95, 0.95, 1.0), group="bar", mass=m_plate)
    for k, p in enumerate(b.marker_points_bar):
        _geom(bar, f"bar_marker{k}", mujoco.mjtGeom.mjGEOM_CYLINDER, [b.marker_radius_m, 0.0005], pos=p,
              rgba=MARKER_RGBA[k % len(MARKER_RGBA)], mass=0.0)


def _add_actuators(spec: mujoco.MjSpec, cfg: AerialConfig, robot: RobotSpec) -> None:
    """The rotors' thrust actuators (module doc) and the arm's position servos."""
    q = cfg.quadrotor
    lo, hi = q.thrust_limits_n
    for i, s in enumerate(q.rotor_yaw_signs):
        a = spec.add_actuator()
        a.name, a.target, a.trntype = f"thrust{i}", f"rotor{i}", mujoco.mjtTrn.mjTRN_SITE
        a.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
        a.dynprm[0] = q.motor_time_constant_s
        a.gainprm[0] = 1.0
        a.gear = [0.0, 0.0, 1.0, 0.0, 0.0, s * q.moment_constant_m]
        a.ctrllimited, a.ctrlrange = mujoco.mjtLimited.mjLIMITED_TRUE, [lo, hi]
    kp, kv = cfg.arm.servo_kp, cfg.arm.servo_kv
    for joint in robot.joints:
        a = spec.add_actuator()
        a.name, a.target, a.trntype = f"servo_{joint.name}", joint.name, mujoco.mjtTrn.mjTRN_JOINT
        a.gainprm[0] = kp
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.biasprm[:3] = [0.0, -kp, -kv]
        a.ctrllimited, a.ctrlrange = mujoco.mjtLimited.mjLIMITED_TRUE, [joint.q_min, joint.q_max]
        a.forcelimited, a.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-joint.torque_max, joint.torque_max]


def _set_arm_contacts(spec: mujoco.MjSpec, robot: RobotSpec, finger_armature_kg: float) -> None:
    """Arm links and fingers in the aerial "arm" group (they also touch the stand and floor);
    the fingers' slide joints get ``finger_armature_kg`` (module doc)."""
    for name in ("gripper_left", "gripper_right"):
        spec.joint(name).armature = finger_armature_kg
    names = {f"link{i + 1}" for i in range(robot.n)} | {"gripper_left_finger", "gripper_right_finger"}
    for body in spec.bodies:
        if body.name in names:
            for g in body.geoms:
                if g.contype or g.conaffinity:
                    g.contype, g.conaffinity = AERIAL_CONTACT["arm"]


def build_aerial_model(cfg: AerialConfig | None = None) -> AerialModel:
    """Compile the aerial lab (module doc) for ``cfg`` (default :class:`AerialConfig`)."""
    cfg = cfg or AerialConfig()
    robot = cfg.arm.robot
    spec = mujoco.MjSpec()
    spec.modelname = "vismanip_aerial"
    spec.compiler.degree = False
    spec.option.timestep = cfg.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations = 50
    spec.visual.global_.offwidth = max(cfg.onboard.width, cfg.hand.width, 640)
    spec.visual.global_.offheight = max(cfg.onboard.height, cfg.hand.height, 480)
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
    spec.visual.map.znear = 0.005
    spec.stat.extent = 3.0
    _add_room(spec, RenderConfig(fast=True))
    world = spec.worldbody
    vehicle, T_body_onboard = _add_vehicle(world, cfg)
    T_ee_hand = _add_arm(vehicle, cfg, robot)
    gripper_hook(robot, cfg.arm.gripper)(spec)
    _set_arm_contacts(spec, robot, cfg.arm.finger_armature_kg)
    _add_bar_and_stand(world, cfg.bar)
    obs = world.add_camera()
    obs.name = "observer"
    eye = np.asarray(cfg.observer_eye_m, dtype=float)
    T = make_T(look_at_R(eye, np.asarray(cfg.observer_target_m, dtype=float)), eye) @ T_CAM_MJCAM
    obs.pos, obs.quat, obs.fovy = T[:3, 3], R_to_quat_wxyz(T[:3, :3]), 55.0
    _add_actuators(spec, cfg, robot)
    return AerialModel(model=spec.compile(), config=cfg, robot=robot, T_body_onboard=T_body_onboard, T_ee_hand=T_ee_hand, spec=spec)
