"""Configuration of the simulated lab: physics, arm drive, ball, catcher cup, cameras.

Each concept is a frozen dataclass validated on construction; errors name the field, the
expected and the received value. Scenarios (``vismanip.bench.scenario``) compose them and are
loaded from TOML with :func:`vismanip.config.from_dict`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ..config import (
    check_choice,
    check_interval,
    check_nonnegative,
    check_positive,
    check_range,
    check_vector,
)
from ..errors import ConfigError

__all__ = [
    "PhysicsConfig",
    "DriveConfig",
    "BallConfig",
    "CupConfig",
    "CameraConfig",
    "RobotConfig",
    "RenderConfig",
]


@dataclass(frozen=True)
class PhysicsConfig:
    """Simulation rates.

    timestep_s : physics step, s (1 ms by default).
    control_rate_hz : rate at which the skill's controller runs, Hz; its period must be a whole
        number of physics steps.
    gravity : (3,) m/s^2.
    """

    timestep_s: float = 0.001
    control_rate_hz: float = 500.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def __post_init__(self) -> None:
        check_range("physics.timestep_s", self.timestep_s, 1e-5, 0.01)
        check_positive("physics.control_rate_hz", self.control_rate_hz)
        ratio = 1.0 / (self.control_rate_hz * self.timestep_s)
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                f"physics.control_rate_hz: the control period (1/{self.control_rate_hz} s) must be a whole "
                f"multiple of physics.timestep_s ({self.timestep_s} s), got a ratio of {ratio:.4f}"
            )
        check_vector("physics.gravity", self.gravity, 3)

    @property
    def steps_per_control(self) -> int:
        return int(round(1.0 / (self.control_rate_hz * self.timestep_s)))


@dataclass(frozen=True)
class DriveConfig:
    """The arm's low-level joint controller (inside the simulated robot).

    Computed-torque tracking of the limit-filtered reference: ``tau = M(q) (qdd_ref + kp e +
    kd e_dot) + c(q, qd)``, clipped at the joints' torque limits; as a real arm's joint servo,
    it is below the command interface and invisible to skills.

    bandwidth_hz : natural frequency of the tracking error dynamics, Hz (kp = w^2, kd = 2 w).
    torque_speed_line : torque commands get what the motors give at speed (the servo's
        torque-speed line, robot/limits.py ``TorqueLimitStage``) rather than their stall torque
        at every speed. Off by default: the toss planner does not respect the line yet; with it,
        the toss's closed-loop throw saturates and the safety monitor stops it.
    """

    bandwidth_hz: float = 30.0
    torque_speed_line: bool = False

    def __post_init__(self) -> None:
        check_range("drive.bandwidth_hz", self.bandwidth_hz, 1.0, 100.0)


@dataclass(frozen=True)
class BallConfig:
    """The thrown ball: a sphere with quadratic air drag ``F = -1/2 rho Cd A |v| v``.

    Defaults: tennis ball (ITF: 56.0-59.4 g, 65.4-68.6 mm), Cd 0.55, air at 20 C.
    ``present = false`` leaves the ball out (tasks that throw something else).
    """

    radius_m: float = 0.0335
    mass_kg: float = 0.057
    drag_coefficient: float = 0.55
    air_density: float = 1.2
    rgba: tuple[float, float, float, float] = (0.85, 0.95, 0.15, 1.0)
    friction: float = 0.8
    present: bool = True

    def __post_init__(self) -> None:
        check_range("ball.radius_m", self.radius_m, 0.002, 0.5)
        check_range("ball.mass_kg", self.mass_kg, 1e-4, 10.0)
        check_nonnegative("ball.drag_coefficient", self.drag_coefficient)
        check_nonnegative("ball.air_density", self.air_density)
        check_vector("ball.rgba", self.rgba, 4)


@dataclass(frozen=True)
class CupConfig:
    """The catcher cup on the end effector.

    The cup's frame ``tool`` has its origin at the centre of the opening (rim plane) and +z
    along the cup axis, pointing out of the opening. Its bottom's outer face is centred at
    ``offset_m`` in the ee frame, and the cup axis is the ee's +z turned by ``mount_rpy_deg``
    (roll, pitch, yaw in degrees; a bracket that tilts the cup relative to the flange).

    inner_radius_m, inner_depth_m : the inner volume, m.
    wall_thickness_m, bottom_thickness_m : m; thick walls keep fast balls from tunnelling.
    segments : number of wall boxes around the circumference.
    solref : MuJoCo contact (time constant s, damping ratio) of the padded lining; the damping
        ratio sets the restitution ((0.005, 2.0): 0.05 measured, a foam lining; bottom penetration 14 mm at 6 m/s, 24 mm at 10 m/s).
    mass_kg : total cup mass.
    """

    inner_radius_m: float = 0.055
    inner_depth_m: float = 0.08
    wall_thickness_m: float = 0.012
    bottom_thickness_m: float = 0.04
    segments: int = 20
    solref: tuple[float, float] = (0.005, 2.0)
    friction: float = 1.0
    mass_kg: float = 0.25
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.2, 0.35, 0.8, 1.0)

    def __post_init__(self) -> None:
        check_range("cup.inner_radius_m", self.inner_radius_m, 0.01, 0.5)
        check_range("cup.inner_depth_m", self.inner_depth_m, 0.01, 0.5)
        check_positive("cup.wall_thickness_m", self.wall_thickness_m)
        check_positive("cup.bottom_thickness_m", self.bottom_thickness_m)
        if not isinstance(self.segments, int) or self.segments < 6:
            raise ConfigError(f"cup.segments: expected an integer >= 6, got {self.segments!r}")
        check_vector("cup.solref", self.solref, 2)
        check_positive("cup.solref[0]", self.solref[0])
        check_positive("cup.solref[1]", self.solref[1])
        check_positive("cup.mass_kg", self.mass_kg)
        check_vector("cup.offset_m", self.offset_m, 3)
        check_vector("cup.mount_rpy_deg", self.mount_rpy_deg, 3)


@dataclass(frozen=True)
class CameraConfig:
    """A simulated camera.

    name : camera name (as the skill sees it in ``Frame.camera_name``).
    mount : "hand" (fixed to the end effector), "world" (fixed in the lab), "link1" (on the
        arm's first link: it turns with joint 1; only for ``kind = "panorama"``) or "vehicle"
        (on a floating base's body: the aerial lab's onboard camera, whose place the aerial lab
        sets, :mod:`vismanip.sim.aerial_scene`).
    kind : "pinhole" (one rendered view) or "panorama": ``n_views`` pinhole views of
        ``width`` x ``height`` and ``fovy_deg`` around a shared optical centre, stitched into one
        cylindrical panorama (:mod:`vismanip.sim.panorama_camera`, papers/001 Sec. II.A's
        omnidirectional camera); ``position_m`` / ``rpy_deg`` then place the rig frame ``pano``
        (z = the vertical axis) in the link1 frame.
    n_views : (panorama) number of views, yawed by 2 pi / n_views.
    width, height : resolution, px.
    fovy_deg : vertical field of view, degrees (MuJoCo intrinsics, principal point at the
        image centre); ignored when ``fx`` is given.
    fx, fy, cx, cy : explicit intrinsics, px (0 = derive from fovy_deg).
    rate_hz : frame rate, Hz.
    latency_s : delay from mid-exposure to delivery, s.
    exposure_s : exposure time, s; 0 renders an instantaneous frame.
    exposure_subframes : renders averaged over the exposure (motion blur).
    noise_sigma : Gaussian pixel noise, grey levels (0-255).
    drop_probability : probability that a frame is lost.
    drop_burst_frames : (fault) mean length of a burst of lost frames, frames: each loss starts
        a burst whose length is geometric with this mean (1 = independent losses).
    latency_jitter_s : (fault) extra delivery delay drawn uniformly in [0, this] per frame, s
        (frames may then arrive out of capture order, as on a loaded USB bus).
    duplicate_probability : (fault) probability that a frame is delivered a second time one
        frame period later (a stale repeat from a driver's ring buffer).
    stop_after_s : (fault) the camera delivers nothing captured after this time, s (a camera
        that dies; None: never).
    occluder_rate_hz : (fault) mean rate of occluders passing in front of the camera, Hz (a
        Poisson process): each is a dark disc of a quarter of the image height in radius that
        sweeps across the image in ``occluder_duration_s`` at a random height, 0.3 m deep in the
        depth image (a hand or a person walking past).
    occluder_duration_s : (fault) how long an occluder takes to cross the image, s.
    spurious_probability : (fault) probability that a frame holds a spurious blob: a disc of
        ``spurious_rgb`` (radius 5-25 px, anywhere in the image, at a random depth) that a colour
        detector may take for its target (a reflection, a second ball).
    spurious_rgb : (fault) the spurious blob's colour (default a tennis ball's yellow-green).
    depth : render a depth image too (metres along the optical axis).
    depth_range_m : valid depth (min, max), m; NaN outside.
    depth_noise_coeff : depth noise sigma = coeff * z^2 (Kinect: about 1.6e-3 1/m).
    position_m : camera centre; in the ee frame for "hand", in the world for "world".
    look_at_m : (world cameras) point the optical axis at this world point.
    rpy_deg : (hand cameras, or world cameras without look_at) orientation of the optical frame
        (x right, y down, z forward) as roll-pitch-yaw in the mount frame, degrees.
    calibrated : (world cameras) whether the skill is told the camera pose.
    start_s : time of the first capture, s.
    """

    name: str = "hand"
    mount: Literal["hand", "world", "link1", "vehicle"] = "hand"
    kind: Literal["pinhole", "panorama"] = "pinhole"
    n_views: int = 6
    width: int = 640
    height: int = 480
    fovy_deg: float = 60.0
    fx: float = 0.0
    fy: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    rate_hz: float = 60.0
    latency_s: float = 0.02
    exposure_s: float = 0.0
    exposure_subframes: int = 1
    noise_sigma: float = 2.0
    drop_probability: float = 0.0
    drop_burst_frames: float = 1.0
    latency_jitter_s: float = 0.0
    duplicate_probability: float = 0.0
    stop_after_s: float | None = None
    occluder_rate_hz: float = 0.0
    occluder_duration_s: float = 0.15
    spurious_probability: float = 0.0
    spurious_rgb: tuple[int, int, int] = (205, 225, 60)
    depth: bool = False
    depth_range_m: tuple[float, float] = (0.05, 20.0)
    depth_noise_coeff: float = 0.0
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    look_at_m: tuple[float, float, float] | None = None
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    calibrated: bool = True
    start_s: float = 0.0

    def __post_init__(self) -> None:
        w = f"cameras[{self.name}]"
        check_choice(f"{w}.mount", self.mount, ("hand", "world", "link1", "vehicle"))
        check_choice(f"{w}.kind", self.kind, ("pinhole", "panorama"))
        if (self.kind == "panorama") != (self.mount == "link1"):
            raise ConfigError(f"{w}.mount: a panorama rides on the first link (mount = 'link1') and only a "
                              f"panorama does, got kind = {self.kind!r} with mount = {self.mount!r}")
        if self.kind == "panorama":
            if not isinstance(self.n_views, int) or not 3 <= self.n_views <= 24:
                raise ConfigError(f"{w}.n_views: expected an integer in [3, 24], got {self.n_views!r}")
            if self.depth or self.exposure_s > 0:
                raise ConfigError(f"{w}: a panorama has no depth image and no exposure blur (set depth = false, exposure_s = 0)")
        for attr in ("width", "height"):
            v = getattr(self, attr)
            if not isinstance(v, int) or not 8 <= v <= 4096:
                raise ConfigError(f"{w}.{attr}: expected an integer number of pixels in [8, 4096], got {v!r}")
        check_range(f"{w}.fovy_deg", self.fovy_deg, 1.0, 170.0)
        check_range(f"{w}.rate_hz", self.rate_hz, 0.1, 1000.0)
        check_nonnegative(f"{w}.latency_s", self.latency_s)
        check_range(f"{w}.exposure_s", self.exposure_s, 0.0, 0.5)
        if self.exposure_s >= 1.0 / self.rate_hz:
            raise ConfigError(f"{w}.exposure_s: expected less than the frame period {1.0 / self.rate_hz:.4f} s, got {self.exposure_s!r}")
        if not isinstance(self.exposure_subframes, int) or not 1 <= self.exposure_subframes <= 64:
            raise ConfigError(f"{w}.exposure_subframes: expected an integer in [1, 64], got {self.exposure_subframes!r}")
        check_nonnegative(f"{w}.noise_sigma", self.noise_sigma)
        check_range(f"{w}.drop_probability", self.drop_probability, 0.0, 1.0)
        check_range(f"{w}.drop_burst_frames", self.drop_burst_frames, 1.0, 1000.0)
        check_range(f"{w}.latency_jitter_s", self.latency_jitter_s, 0.0, 1.0)
        check_range(f"{w}.occluder_rate_hz", self.occluder_rate_hz, 0.0, 100.0)
        check_range(f"{w}.occluder_duration_s", self.occluder_duration_s, 0.01, 5.0)
        check_range(f"{w}.spurious_probability", self.spurious_probability, 0.0, 1.0)
        if len(self.spurious_rgb) != 3 or not all(isinstance(v, int) and 0 <= v <= 255 for v in self.spurious_rgb):
            raise ConfigError(f"{w}.spurious_rgb: expected three integers in [0, 255], got {self.spurious_rgb!r}")
        check_range(f"{w}.duplicate_probability", self.duplicate_probability, 0.0, 1.0)
        if self.stop_after_s is not None:
            check_nonnegative(f"{w}.stop_after_s", self.stop_after_s)
        check_interval(f"{w}.depth_range_m", self.depth_range_m, 0.0)
        check_nonnegative(f"{w}.depth_noise_coeff", self.depth_noise_coeff)
        check_vector(f"{w}.position_m", self.position_m, 3)
        if self.look_at_m is not None:
            check_vector(f"{w}.look_at_m", self.look_at_m, 3)
            if self.mount != "world":
                raise ConfigError(f"{w}.look_at_m: only for world cameras; use rpy_deg for a {self.mount} camera")
        check_vector(f"{w}.rpy_deg", self.rpy_deg, 3)
        check_nonnegative(f"{w}.start_s", self.start_s)
        if self.fx < 0 or self.fy < 0:
            raise ConfigError(f"{w}.fx/fy: expected focal lengths >= 0 px (0 = from fovy_deg), got {self.fx!r}, {self.fy!r}")


@dataclass(frozen=True)
class RobotConfig:
    """Which arm, where, and with what tool.

    name : a built-in arm (``vismanip.robot.models.ROBOTS``) or ``menagerie:NAME``.
    base_position_m : base origin in the world, m.
    base_yaw_deg : rotation of the base about the world z, degrees.
    q_start : initial joint positions, rad (default: the model's home).
    tool : "cup" (catcher), "paddle", "gripper" (OpenManipulator-X), "hand" (Franka Hand) or "none".
    """

    name: str = "panda"
    base_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_yaw_deg: float = 0.0
    q_start: tuple[float, ...] | None = None
    tool: Literal["cup", "paddle", "gripper", "hand", "none"] = "cup"

    def __post_init__(self) -> None:
        check_vector("robot.base_position_m", self.base_position_m, 3)
        check_choice("robot.tool", self.tool, ("cup", "paddle", "gripper", "hand", "none"))


@dataclass(frozen=True)
class RenderConfig:
    """Render quality. ``fast`` turns off shadows, reflections and anti-aliasing (tests, campaigns).
    The "observer" camera of the videos stands at ``observer_eye_m`` looking at
    ``observer_target_m`` (world, m)."""

    fast: bool = True
    observer_width: int = 640
    observer_height: int = 480
    observer_eye_m: tuple[float, float, float] = (1.6, -3.2, 1.4)
    observer_target_m: tuple[float, float, float] = (1.5, 0.0, 0.7)
