"""The aerial lab: a multirotor with an arm in front of a bar (papers/000, "Aerial Visual
Manipulation"; Lippiello et al., RA-L 2016), as one small world.

:class:`AerialWorld` owns the MuJoCo model of :mod:`vismanip.sim.aerial_scene` and runs the
vehicle's autopilot inside the physics loop, as a real autopilot runs on its own board
(:class:`vismanip.sim.quadrotor.GeometricAutopilot`, at ``control_rate_hz``): the visual servo
gives it a velocity reference (world frame, m/s) and a yaw-rate reference (rad/s, about the
world z) through :meth:`AerialWorld.command`, together with the arm's joint rates or positions
and the gripper. The arm's servos follow set-points that the world moves toward the command
within the XM430's speed (4.8 rad/s) and inside the joint ranges (less a margin).

What a skill may read: :meth:`AerialWorld.imu` (attitude and body angular rate, as an IMU and
its attitude filter give them), :meth:`AerialWorld.arm_state` (joints and gripper) and the two
cameras (:meth:`AerialWorld.render`: plain renders; the lab's latency / noise / exposure
model, :class:`vismanip.sim.camera.SimCamera`, is tied to the fixed-base ``World`` and is not
used here yet). What only the bench reads: the truth accessors (vehicle pose and velocity, the
bar's pose and lift, contacts of the vehicle, rotor thrusts).

Wind: :class:`GustModel` (see :class:`~vismanip.sim.aerial_scene.WindConfig`) applied as
``xfrc_applied`` at the vehicle's centre of mass each physics step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..robot.dynamics import center_of_mass
from ..runtime import ArmState, BaseState, JointCommand, SkillContext
from ..spatial import R_to_quat_wxyz, make_T, quat_wxyz_to_R
from ..types import as_vector
from .camera import SimCamera
from .config import CameraConfig
from .aerial_scene import (
    AerialConfig,
    AerialModel,
    ArmConfig,
    BarConfig,
    MountedCamera,
    WindConfig,
    build_aerial_model,
)
from .quadrotor import AutopilotGains, GeometricAutopilot, QuadrotorConfig, mix
from .render import Renderer

__all__ = ["AerialWorld", "AerialCommandCounts", "ImuState", "GustModel", "AerialConfig", "ArmConfig", "BarConfig", "WindConfig",
           "MountedCamera", "QuadrotorConfig", "AutopilotGains", "ARM_JOINTS", "ROTOR_ACTUATORS", "Q_ARM_DOWN"]

ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4")
ROTOR_ACTUATORS = ("thrust0", "thrust1", "thrust2", "thrust3")
#: the arm's configuration with the gripper pointing straight down under the vehicle's nose
Q_ARM_DOWN = (0.0, 0.0, 0.0, -math.pi / 2)


@dataclass(frozen=True)
class ImuState:
    """What the vehicle's IMU and attitude filter report at ``t_s``: ``quat_wxyz`` (4,) and
    ``R_world_body`` (3, 3) the attitude (world z up), ``omega_body`` (3,) the angular rate in
    the body frame, rad/s."""

    t_s: float
    quat_wxyz: np.ndarray
    R_world_body: np.ndarray
    omega_body: np.ndarray


@dataclass
class AerialCommandCounts:
    """What the lab's limits did to the skill's commands (the runner's ``command_counts``):
    ``periods_clipped`` control periods whose joint rates exceeded the servos' speed (clipped to
    it), ``range_steps`` physics steps at which a servo set-point was held at its joint range
    (less the margin)."""

    periods_clipped: int = 0
    range_steps: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"periods_clipped": self.periods_clipped, "range_steps": self.range_steps}


class GustModel:
    """Wind force on the vehicle: mean plus first-order Gauss-Markov gusts (``WindConfig`` doc).

    >>> g = GustModel(WindConfig(gust_sigma_n=1.0, gust_time_constant_s=0.01), 0.002, np.random.default_rng(0))
    >>> f = np.array([g.step() for _ in range(20000)])
    >>> print(np.round(f.std(axis=0), 1))
    [1.  1.  0.5]
    """

    def __init__(self, config: WindConfig, dt: float, rng: np.random.Generator) -> None:
        self.config, self.rng = config, rng
        self.a = math.exp(-dt / config.gust_time_constant_s)
        s = config.gust_sigma_n
        self.sigma = np.array([s, s, s * config.gust_vertical_ratio])
        self.mean = np.asarray(config.mean_force_n, dtype=float)
        self.gust = self.sigma * rng.standard_normal(3)  # start from the stationary distribution

    def step(self) -> np.ndarray:
        """Advance one step; the force (3,), world frame, N."""
        self.gust = self.a * self.gust + self.sigma * math.sqrt(1.0 - self.a**2) * self.rng.standard_normal(3)
        return self.mean + self.gust


def _id(model, kind, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"aerial model: no {kind.name} named {name!r}")
    return i


class AerialWorld:
    """The aerial lab (module doc).

    Parameters
    ----------
    config : :class:`AerialConfig` (default: the Pelican with the OMX arm, no wind).
    seed : seed of the wind's generator.

    Examples
    --------
    ``world = AerialWorld(); world.reset((-1.0, 0.0, 1.45)); world.command((0.2, 0, 0), 0.0);
    world.run(1.0); world.T_world_vehicle()`` (needs MuJoCo; tests/sim/test_aerial.py).
    """

    def __init__(self, config: AerialConfig | None = None, seed: int = 0,
                 cameras: Sequence[CameraConfig] = (), servo_rate_hz: float = 100.0) -> None:
        self.scene: AerialModel = build_aerial_model(config)
        self.config = self.scene.config
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.robot = self.scene.robot
        m, J, B, A = self.model, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_ACTUATOR
        self.vehicle_body = _id(m, B, "vehicle")
        self.bar_body = _id(m, B, "bar")
        fj = _id(m, J, "vehicle_free")
        self._vq, self._vd = int(m.jnt_qposadr[fj]), int(m.jnt_dofadr[fj])
        bj = _id(m, J, "bar_free")
        self._bq, self._bd = int(m.jnt_qposadr[bj]), int(m.jnt_dofadr[bj])
        jids = [_id(m, J, n) for n in ARM_JOINTS]
        self._aq = np.array([m.jnt_qposadr[j] for j in jids])
        self._ad = np.array([m.jnt_dofadr[j] for j in jids])
        self._rotors = np.array([_id(m, A, n) for n in ROTOR_ACTUATORS])
        self._rotor_act = np.array([m.actuator_actadr[i] for i in self._rotors])
        self._servos = np.array([_id(m, A, f"servo_{n}") for n in ARM_JOINTS])
        self._gripper = _id(m, A, "gripper")
        self._ee_site = _id(m, mujoco.mjtObj.mjOBJ_SITE, "ee")
        self._finger_bodies = {_id(m, B, f"gripper_{side}_finger"): side for side in ("left", "right")}
        vb = {self.vehicle_body} | {_id(m, B, f"rotor{i}") for i in range(4)}
        self._vehicle_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in vb}
        self.q_min = np.array([j.q_min for j in self.robot.joints])
        self.q_max = np.array([j.q_max for j in self.robot.joints])
        self.qd_max = np.array([j.qd_max for j in self.robot.joints])
        self._ctrl_every = int(round(1.0 / (self.config.control_rate_hz * self.config.timestep_s)))
        self.dt = self.config.timestep_s
        ratio = 1.0 / (float(servo_rate_hz) * self.dt)
        if not (abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1):
            raise ValueError(f"servo_rate_hz: expected 1 / (k timestep_s) for a whole k >= 1 "
                             f"(timestep_s = {self.dt}), got {servo_rate_hz!r}")
        self.steps_per_control = int(round(ratio))
        self.observer_size = (640, 480)
        self.ball_body = self.tool_site = -1  # nothing of the fixed-base lab's recording applies
        self.cameras: dict[str, SimCamera] = {c.name: self._sim_camera(c) for c in cameras}
        self._renderer: Renderer | None = None
        self._seed = seed
        self.place((0.0, -1.0, 1.5))

    def _sim_camera(self, cfg: CameraConfig) -> SimCamera:
        """The lab's camera model (latency, noise, drops, exposure: :mod:`vismanip.sim.camera`)
        on the onboard ("vehicle" mount) or the hand ("hand" mount) camera of the model."""
        mounted = {"onboard": (self.config.onboard, "vehicle"), "hand": (self.config.hand, "hand")}
        if cfg.name not in mounted:
            raise ValueError(f"aerial camera: expected a camera named 'onboard' or 'hand', got {cfg.name!r}")
        cam, mount = mounted[cfg.name]
        if cfg.mount != mount:
            raise ValueError(f"camera {cfg.name}.mount: the aerial lab's {cfg.name} camera is on the "
                             f"{mount} mount, got {cfg.mount!r}")
        if (cfg.width, cfg.height) != (cam.width, cam.height) or abs(cfg.fovy_deg - cam.fovy_deg) > 1e-9:
            raise ValueError(f"camera {cfg.name}: expected the model's {cam.width} x {cam.height} px and "
                             f"{cam.fovy_deg} deg, got {cfg.width} x {cfg.height} px and {cfg.fovy_deg} deg")
        if cfg.depth or cfg.kind != "pinhole":
            raise ValueError(f"camera {cfg.name}: the aerial lab's cameras are RGB pinhole cameras (depth = false)")
        if mount == "vehicle":
            return SimCamera(cfg, self.dt, T_body_cam=self.scene.T_body_onboard)
        return SimCamera(cfg, self.dt, T_ee_cam=self.scene.T_ee_hand)

    # ------------------------------------------------------------------ reset and commands
    def reset(self, q0: np.ndarray | None = None, rng: np.random.Generator | None = None) -> None:
        """The runner's reset (:func:`vismanip.sim.runner.run_episode`): the default start pose
        with the arm at ``q0`` (default ``Q_ARM_DOWN``) and each camera's noise and drops drawn
        from ``rng``. The episode's task then :meth:`place` s the vehicle where its trial says."""
        self.place((0.0, -1.0, 1.5), q_arm=q0)
        rng = rng or np.random.default_rng(0)
        for cam in self.cameras.values():
            cam.reset(np.random.default_rng(rng.integers(2**63)))

    def place(self, position_m, yaw: float = 0.0, q_arm=None, gripper: float = 1.0, seed: int | None = None,
              wind: WindConfig | None = None) -> None:
        """Put the vehicle at ``position_m`` (3,) (world, m; the body origin) level with heading
        ``yaw`` (rad), at rest and hovering; the arm at ``q_arm`` (4,) (rad; default
        ``Q_ARM_DOWN``), the gripper at ``gripper`` (0 closed .. 1 open); the bar resting in its
        cradles; the wind ``wind`` (default: the configuration's) with gusts drawn from ``seed``. The autopilot holds this pose until commanded otherwise; its attitude
        integral starts trimmed for the arm's weight (as after a while of hovering)."""
        m, d = self.model, self.data
        p = as_vector("position_m", position_m, 3)
        q_arm = np.array(Q_ARM_DOWN) if q_arm is None else as_vector("q_arm", q_arm, 4)
        mujoco.mj_resetData(m, d)
        d.qpos[self._vq:self._vq + 3] = p
        d.qpos[self._vq + 3:self._vq + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        self.q_ref = np.clip(q_arm, self.q_min + self.config.arm.range_margin_rad, self.q_max - self.config.arm.range_margin_rad)
        d.qpos[self._aq] = self.q_ref
        T_bar = self.config.bar.T_world_bar
        d.qpos[self._bq:self._bq + 3] = T_bar[:3, 3]
        d.qpos[self._bq + 3:self._bq + 7] = R_to_quat_wxyz(T_bar[:3, :3])
        self._set_gripper_now(gripper)
        mujoco.mj_forward(m, d)
        self._make_autopilot()
        rot = slice(self._vd + 3, self._vd + 6)
        trim = d.qfrc_bias[rot].copy()
        self.autopilot.reset(p, yaw, moment_trim_nm=trim)
        T0, _ = mix(self.config.quadrotor, self.total_mass_kg * 9.81, trim)
        d.ctrl[self._rotors] = T0
        d.act[self._rotor_act] = T0
        d.ctrl[self._servos] = self.q_ref
        self._qd_cmd = np.zeros(4)
        self._q_target: np.ndarray | None = None
        self.wind = GustModel(wind or self.config.wind, self.config.timestep_s,
                              np.random.default_rng(self._seed if seed is None else seed))
        self.steps = 0
        self.saturated_steps = 0
        self.command_counts = AerialCommandCounts()
        mujoco.mj_forward(m, d)

    def _make_autopilot(self) -> None:
        """The autopilot with the whole vehicle's mass and inertia about the body origin at the
        current arm configuration (what an identification at the start pose would give)."""
        m, d = self.model, self.data
        self.total_mass_kg = float(m.body_subtreemass[self.vehicle_body])
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        J = M[self._vd + 3:self._vd + 6, self._vd + 3:self._vd + 6]
        self.autopilot = GeometricAutopilot(self.config.quadrotor, self.total_mass_kg, np.diag(np.diag(J)), self.config.gains)

    def _set_gripper_now(self, gripper: float) -> None:
        lo, hi = self.model.actuator_ctrlrange[self._gripper]
        g = float(np.clip(gripper, 0.0, 1.0))
        self.data.ctrl[self._gripper] = lo + g * (hi - lo)
        for name in ("gripper_left", "gripper_right"):
            j = _id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            self.data.qpos[self.model.jnt_qposadr[j]] = lo + g * (hi - lo)

    def command(self, cmd: JointCommand) -> bool:
        """The runner's command (a :class:`~vismanip.runtime.JointCommand`), held until the next
        one: ``base`` to the autopilot (None: hover, zero velocity), ``qd`` or ``q`` to the arm's
        servos (not both; none: hold the joints), ``gripper`` (0 closed .. 1 open). Returns True
        when the joint rates were clipped to the servos' speed."""
        if cmd.torque is not None or cmd.grip_force_n is not None:
            raise ValueError("JointCommand: the aerial lab's arm takes q or qd and a gripper opening "
                             "(no torque, no grip force)")
        for name in ("q", "qd"):
            v = getattr(cmd, name)
            if v is not None and (np.shape(v) != (4,) or not np.all(np.isfinite(v))):
                raise ValueError(f"JointCommand.{name}: expected 4 finite values, got {v!r}")
        if cmd.gripper is not None and not 0.0 <= cmd.gripper <= 1.0:
            raise ValueError(f"JointCommand.gripper: expected an opening in [0, 1], got {cmd.gripper!r}")
        v_ref, yaw_rate = np.zeros(3), 0.0
        if cmd.base is not None:
            v_ref, yaw_rate = np.asarray(cmd.base.v_world, dtype=float), float(cmd.base.yaw_rate)
            if v_ref.shape != (3,) or not np.all(np.isfinite(v_ref)) or not math.isfinite(yaw_rate):
                raise ValueError(f"BaseCommand: expected a finite (3,) velocity and yaw rate, got "
                                 f"{cmd.base.v_world!r}, {cmd.base.yaw_rate!r}")
        if cmd.q is not None and cmd.qd is not None:
            raise ValueError("JointCommand: the aerial lab's servos take q or qd, not both")
        before = self.command_counts.periods_clipped
        if cmd.q is not None:
            self.set_references(v_ref, yaw_rate, q_arm=cmd.q, gripper=cmd.gripper)
        else:  # no joint command: the joints hold where their set-points are
            self.set_references(v_ref, yaw_rate, qd_arm=np.zeros(4) if cmd.qd is None else cmd.qd, gripper=cmd.gripper)
        return self.command_counts.periods_clipped > before

    def set_references(self, v_ref, yaw_rate_ref: float = 0.0, qd_arm=None, q_arm=None, gripper: float | None = None) -> None:
        """The references, held until the next ones.

        Parameters
        ----------
        v_ref : (3,) vehicle velocity reference, **world** frame (z up), m/s.
        yaw_rate_ref : heading rate reference about the world z, rad/s.
        qd_arm : (4,) joint rates, rad/s (clipped to 4.8 rad/s); or
        q_arm : (4,) joint positions, rad, reached at up to 4.8 rad/s (not both).
        gripper : 0 (closed) .. 1 (open); None keeps the last.
        """
        self.autopilot.set_reference(as_vector("v_ref", v_ref, 3), float(yaw_rate_ref))
        if qd_arm is not None and q_arm is not None:
            raise ValueError("command: give qd_arm or q_arm, not both")
        if qd_arm is not None:
            qd = as_vector("qd_arm", qd_arm, 4)
            self.command_counts.periods_clipped += int(np.any(np.abs(qd) > self.qd_max))
            self._qd_cmd, self._q_target = np.clip(qd, -self.qd_max, self.qd_max), None
        elif q_arm is not None:
            self._q_target, self._qd_cmd = as_vector("q_arm", q_arm, 4).copy(), np.zeros(4)
        if gripper is not None:
            lo, hi = self.model.actuator_ctrlrange[self._gripper]
            self.data.ctrl[self._gripper] = lo + float(np.clip(gripper, 0.0, 1.0)) * (hi - lo)

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """``n`` physics steps: autopilot (at its rate), arm set-points, wind, ``mj_step``."""
        m, d, dt = self.model, self.data, self.config.timestep_s
        margin = self.config.arm.range_margin_rad
        for _ in range(int(n)):
            if self.steps % self._ctrl_every == 0:
                x, v, R, om = self._vehicle_state()
                out = self.autopilot.update(dt * self._ctrl_every, x, v, R, om)
                d.ctrl[self._rotors] = out.T
                self.saturated_steps += int(out.saturated)
            if self._q_target is not None:
                step = np.clip(self._q_target - self.q_ref, -self.qd_max * dt, self.qd_max * dt)
            else:
                step = self._qd_cmd * dt
            target = self.q_ref + step
            self.q_ref = np.clip(target, self.q_min + margin, self.q_max - margin)
            self.command_counts.range_steps += int(np.any(self.q_ref != target))
            d.ctrl[self._servos] = self.q_ref
            d.xfrc_applied[self.vehicle_body, :3] = self.wind.step()
            mujoco.mj_step(m, d)
            # mj_step leaves body, site and camera poses at the step's start (as World.step does)
            mujoco.mj_kinematics(m, d)
            self.steps += 1

    def run(self, duration_s: float) -> None:
        """Step for ``duration_s`` seconds (rounded to physics steps)."""
        self.step(int(round(duration_s / self.config.timestep_s)))

    @property
    def t_s(self) -> float:
        """Simulated time since the reset, s."""
        return float(self.data.time)

    @property
    def time(self) -> float:
        """Simulated time since the reset, s (the runner's name)."""
        return self.steps * self.dt

    @property
    def step_count(self) -> int:
        """Physics steps since the reset."""
        return self.steps

    @property
    def renderer(self) -> Renderer:
        """The offscreen renderer, created on first use (fast settings)."""
        if self._renderer is None:
            self._renderer = Renderer(self.model, fast=True)
        return self._renderer

    def skill_context(self, rng: np.random.Generator, extras: dict | None, truth, user) -> SkillContext:
        """What a skill is told (the runner's :func:`~vismanip.sim.runner.make_context`): the arm,
        the cameras, the control period; ``extras["T_body_base"]`` (4, 4) the arm's base in the
        vehicle's body frame. ``T_world_base`` is NaN: a floating base's place is not known."""
        return SkillContext(
            robot=self.robot,
            T_world_base=np.full((4, 4), np.nan),
            control_period_s=self.steps_per_control * self.dt,
            cameras={name: cam.info() for name, cam in self.cameras.items()},
            gravity=np.array([0.0, 0.0, -9.81]),
            rng=rng,
            truth=truth,
            extras={"T_body_base": self.config.arm.T_body_armbase, **dict(extras or {})},
            user=user,
        )

    def _vehicle_state(self):
        d = self.data
        x = d.qpos[self._vq:self._vq + 3].copy()
        R = quat_wxyz_to_R(d.qpos[self._vq + 3:self._vq + 7])
        v = d.qvel[self._vd:self._vd + 3].copy()  # free joint: linear velocity in the world frame
        om = d.qvel[self._vd + 3:self._vd + 6].copy()  # angular velocity in the body frame
        return x, v, R, om

    # ------------------------------------------------------------------ what a skill reads
    def imu(self) -> ImuState:
        """The vehicle's attitude and body angular rate (no IMU noise or bias yet)."""
        _, _, R, om = self._vehicle_state()
        return ImuState(t_s=self.t_s, quat_wxyz=self.data.qpos[self._vq + 3:self._vq + 7].copy(), R_world_body=R, omega_body=om)

    def arm_state(self) -> ArmState:
        """Joint positions (rad) and rates (rad/s) of the arm, and the gripper's opening (0..1)."""
        lo, hi = self.model.actuator_ctrlrange[self._gripper]
        j = _id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "gripper_left")
        g = (self.data.qpos[self.model.jnt_qposadr[j]] - lo) / (hi - lo)
        _, _, R, om = self._vehicle_state()
        return ArmState(t_s=self.time, q=self.data.qpos[self._aq].copy(), qd=self.data.qvel[self._ad].copy(), gripper=float(g),
                        base=BaseState(R_world_body=R, omega_body=om))

    def intrinsics(self, camera: str) -> PinholeCamera:
        """The true intrinsics of "onboard" or "hand" (principal point at the image centre)."""
        cam = self._camera(camera)
        return PinholeCamera.from_fovy(cam.width, cam.height, cam.fovy_deg)

    def _camera(self, camera: str) -> MountedCamera:
        cams = {"onboard": self.config.onboard, "hand": self.config.hand}
        if camera not in cams:
            raise ValueError(f"camera: expected 'onboard' or 'hand', got {camera!r}")
        return cams[camera]

    def render(self, camera: str, width: int | None = None, height: int | None = None, depth: bool = False):
        """Render "onboard", "hand" or "observer": (H, W, 3) uint8 RGB and (H, W) depth (m) or None."""
        cam = self._camera(camera) if camera != "observer" else MountedCamera("observer", (0, 0, 0), (1, 0, 0))
        return self.renderer.render(self.data, camera, width or cam.width, height or cam.height, depth=depth)

    # ------------------------------------------------------------------ truth (the bench)
    def T_world_vehicle(self) -> np.ndarray:
        """(4, 4) the vehicle body's pose."""
        x, _, R, _ = self._vehicle_state()
        return make_T(R, x)

    def vehicle_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(v (3,) world frame, m/s; omega (3,) body frame, rad/s) of the vehicle."""
        _, v, _, om = self._vehicle_state()
        return v, om

    def T_world_bar(self) -> np.ndarray:
        """(4, 4) the bar's pose (``BarConfig`` frame)."""
        d = self.data
        return make_T(quat_wxyz_to_R(d.qpos[self._bq + 3:self._bq + 7]), d.qpos[self._bq:self._bq + 3])

    def bar_lift_m(self) -> float:
        """Height of the bar's centre above its resting height, m."""
        return float(self.data.qpos[self._bq + 2] - self.config.bar.center_m[2])

    def marker_points_world(self) -> np.ndarray:
        """(N, 3) the bar's marker centres now, world frame, m."""
        T = self.T_world_bar()
        return self.config.bar.marker_points_bar @ T[:3, :3].T + T[:3, 3]

    def T_world_ee(self) -> np.ndarray:
        """(4, 4) the grasp centre (site "ee", the OMX ``end_effector_link``)."""
        d = self.data
        return make_T(d.site_xmat[self._ee_site].reshape(3, 3), d.site_xpos[self._ee_site])

    def T_world_camera(self, camera: str) -> np.ndarray:
        """(4, 4) optical frame (x right, y down, z forward) of "onboard" or "hand" now."""
        if self._camera(camera).name == "onboard":
            return self.T_world_vehicle() @ self.scene.T_body_onboard
        return self.T_world_ee() @ self.scene.T_ee_hand

    def vehicle_contacts(self) -> list[tuple[str, str]]:
        """(vehicle geom, other geom) names of every contact of the vehicle's hub, arms or rotors."""
        m, d, out = self.model, self.data, []
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._vehicle_geoms or g2 in self._vehicle_geoms:
                a, b = (g1, g2) if g1 in self._vehicle_geoms else (g2, g1)
                out.append((m.geom(a).name, m.geom(b).name))
        return out

    def gripper_command(self) -> float:
        """The gripper's commanded opening (0 closed .. 1 open)."""
        lo, hi = self.model.actuator_ctrlrange[self._gripper]
        return float((self.data.ctrl[self._gripper] - lo) / (hi - lo))

    def bar_finger_contacts(self) -> set[str]:
        """The fingers ("left", "right") touching the bar now."""
        m, d, out = self.model, self.data, set()
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            for a, b in ((b1, b2), (b2, b1)):
                if a == self.bar_body and b in self._finger_bodies:
                    out.add(self._finger_bodies[b])
        return out

    def arm_cog_offset_m(self) -> np.ndarray:
        """(2,) the arm's centre of mass in the vehicle's body frame, x and y (m): its offset
        from the vehicle's vertical axis (papers/000's t_bar of task 3, with t_bar_0 = 0)."""
        c, _ = center_of_mass(self.robot, self.data.qpos[self._aq])
        return (self.config.arm.T_body_armbase[:3, :3] @ c + self.config.arm.T_body_armbase[:3, 3])[:2]

    def rotor_commands(self) -> np.ndarray:
        """(4,) the commanded rotor thrusts (actuator ctrl), N."""
        return self.data.ctrl[self._rotors].copy()

    def rotor_thrusts(self) -> np.ndarray:
        """(4,) the rotor thrusts acting now (the motor filters' states), N."""
        return self.data.act[self._rotor_act].copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
