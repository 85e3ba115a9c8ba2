"""The simulated world: MuJoCo physics of the arm, its tool and the ball, the arm's joint
servo, air drag on the ball, and the cameras.

The arm is driven like a real torque-controlled arm behind a joint command interface:
commands go through :class:`~vismanip.robot.limits.JointLimitFilter` (position, velocity,
acceleration and jerk limits) and a computed-torque joint servo tracks the filtered reference
(:class:`JointDrive`). The ball flies under gravity and quadratic drag applied as an external
force every physics step, ``F = -1/2 rho Cd A |v| v``. Nothing is welded or teleported: a catch
is contact physics between the ball and the cup mounted on the arm's last link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..robot.limits import JointLimitFilter, LimitFilterConfig, TorqueLimitStage
from ..robot.spec import RobotSpec
from ..runtime import ArmState, JointCommand
from .camera import SimCamera
from .config import DriveConfig
from .render import Renderer
from .safety import SafetyConfig, SafetyMonitor
from .scene import LabScene, SceneParts, build_scene

__all__ = ["JointDrive", "World"]

_BRAKE: dict[int, JointCommand] = {}  # the zero-velocity command of an n-joint arm (a safety stop)


@dataclass
class JointDrive:
    """Computed-torque joint servo: ``tau = M (qdd_ref + kp e + kd e_dot) + c(q, qd)``.

    ``M`` and ``c`` (Coriolis, centrifugal, gravity) come from MuJoCo's own model of the arm;
    torques are clipped at the actuators' ranges (the spec's torque limits).
    """

    config: DriveConfig = field(default_factory=DriveConfig)

    def gains(self) -> tuple[float, float]:
        w = 2.0 * math.pi * self.config.bandwidth_hz
        return w * w, 2.0 * w

    def torque(self, M: np.ndarray, bias: np.ndarray, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        kp, kd = self.gains()
        a = qdd_ref + kp * (q_ref - q) + kd * (qd_ref - qd)
        return M @ a + bias


class World:
    """The lab world built from :class:`~vismanip.sim.scene.SceneParts`.

    Parameters
    ----------
    parts : scene description (arm, tool, ball, cameras).
    drive : the arm's joint servo settings.
    limit_filter : margins of the command filter.
    safety : the safety monitor's limits (:mod:`vismanip.sim.safety`); its first violation
        brakes the arm and ends the episode.
    """

    def __init__(
        self,
        parts: SceneParts,
        drive: DriveConfig | None = None,
        limit_filter: LimitFilterConfig | None = None,
        safety: SafetyConfig | None = None,
    ) -> None:
        self.scene: LabScene = build_scene(parts)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.parts = parts
        self.robot: RobotSpec = parts.robot
        self.dt = float(self.model.opt.timestep)
        self.drive = JointDrive(drive or DriveConfig())
        self.control_period = 1.0 / parts.physics.control_rate_hz
        self.filter = JointLimitFilter(self.robot, self.control_period, limit_filter or LimitFilterConfig())
        # torque commands pass their own limit stage, counted with the motion filter's clips
        self.torque_stage = TorqueLimitStage(self.robot, self.filter.counts,
                                             torque_speed_line=(drive or DriveConfig()).torque_speed_line)
        self._torque = np.zeros(self.robot.n)
        n = self.robot.n
        self._qadr = np.array([self.model.jnt_qposadr[self._jid(j)] for j in self.robot.joint_names])
        self._dadr = np.array([self.model.jnt_dofadr[self._jid(j)] for j in self.robot.joint_names])
        self._M = np.zeros((self.model.nv, self.model.nv))
        self._ix = np.ix_(self._dadr, self._dadr)
        self.ee_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "ee")
        self.tool_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self.ball_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "ball")
        if self.ball_body >= 0:
            bj = self.model.body_jntadr[self.ball_body]
            self._ball_q = int(self.model.jnt_qposadr[bj])
            self._ball_d = int(self.model.jnt_dofadr[bj])
            b = parts.ball
            self._drag_factor = 0.5 * b.air_density * b.drag_coefficient * math.pi * b.radius_m**2
        self.cameras: dict[str, SimCamera] = {}
        for cfg in parts.cameras:
            if cfg.kind == "panorama":  # the omnidirectional camera on link1 (sim/panorama_camera.py)
                from .panorama_camera import PanoramaCamera

                self.cameras[cfg.name] = PanoramaCamera(cfg, self.dt, self.scene.T_link1_cams[cfg.name],
                                                        self.scene.link_body_names[0])
                continue
            self.cameras[cfg.name] = SimCamera(
                cfg,
                self.dt,
                T_world_cam_fixed=self.scene.T_world_cams.get(cfg.name),
                T_ee_cam=self.scene.T_ee_cams.get(cfg.name),
            )
        self._renderer: Renderer | None = None
        # the calibration procedure's results, when the scenario asks for one (sim/calibration.py)
        self.calibration = None
        self.step_count = 0
        self._cmd = JointCommand()
        self._tau = 0.0
        self._commanded = False
        # an optional actuator named "gripper" (added by a scene hook) takes JointCommand.gripper
        self.gripper_actuator = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, "gripper")
        # a hand with its own firmware (sim.franka_hand.HandController), attached by the task
        self.hand = None
        self._act = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"motor_{j}") for j in self.robot.joint_names]
        )
        assert len(self._qadr) == n
        self._tau_max = np.array([self.model.actuator_ctrlrange[a, 1] if a >= 0 and self.model.actuator_ctrllimited[a]
                                  else np.inf for a in self._act])
        self.safety_config = safety or SafetyConfig()
        self.safety: SafetyMonitor | None = None
        if self.safety_config.enabled:
            self.safety = SafetyMonitor(self.model, self.robot, list(self.scene.link_body_names), self.safety_config)
            home = mujoco.MjData(self.model)  # what already touches at home is left out
            home.qpos[self._qadr] = self.robot.q_home
            self.safety.exclude_contacts_at_home(home)

    def apply_calibration(self, calibration) -> None:
        """Tell skills the measured camera parameters and drag constant of ``calibration``
        (a :class:`vismanip.sim.calibration.LabCalibration`) instead of the truth."""
        for name, cal in calibration.cameras.items():
            if name not in self.cameras:
                raise ValueError(f"apply_calibration: no camera {name!r} in this world ({', '.join(self.cameras)})")
            self.cameras[name].tell(cal.camera, T_ee_cam=cal.T_ee_cam, T_world_cam=cal.T_world_cam)
        self.calibration = calibration

    def _jid(self, name: str) -> int:
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ValueError(f"World: joint {name!r} not in the model")
        return jid

    @property
    def renderer(self) -> Renderer:
        """The offscreen renderer, created on first use (one GL context per world)."""
        if self._renderer is None:
            self._renderer = Renderer(self.model, fast=self.parts.render.fast)
        return self._renderer

    @property
    def time(self) -> float:
        return self.step_count * self.dt

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control cycle of the skill."""
        return self.parts.physics.steps_per_control

    @property
    def observer_size(self) -> tuple[int, int]:
        """(width, height) of the recorded outside view, px."""
        return self.parts.render.observer_width, self.parts.render.observer_height

    @property
    def command_counts(self):
        """What the arm's limits did to the commands so far (``periods_clipped``, ``as_dict()``)."""
        return self.filter.counts

    # ------------------------------------------------------------------ state
    def reset(
        self,
        q0: np.ndarray | None = None,
        ball_position: np.ndarray | None = None,
        ball_velocity: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Arm at rest at ``q0`` (default home), ball at the given state, time zero."""
        mujoco.mj_resetData(self.model, self.data)
        q0 = self.robot.q_home if q0 is None else np.asarray(q0, dtype=float)
        self.filter.reset(q0)
        self.data.qpos[self._qadr] = self.filter.q
        if self.ball_body >= 0:
            p = np.array([5.0, 5.0, 1.0]) if ball_position is None else np.asarray(ball_position, dtype=float)
            self.data.qpos[self._ball_q : self._ball_q + 3] = p
            self.data.qpos[self._ball_q + 3 : self._ball_q + 7] = [1.0, 0.0, 0.0, 0.0]
            v = np.zeros(3) if ball_velocity is None else np.asarray(ball_velocity, dtype=float)
            self.data.qvel[self._ball_d : self._ball_d + 3] = v
        mujoco.mj_forward(self.model, self.data)
        self.step_count = 0
        self._cmd = JointCommand()
        self._tau = 0.0
        self._commanded = False
        rng = rng or np.random.default_rng(0)
        for cam in self.cameras.values():
            cam.reset(np.random.default_rng(rng.integers(2**63)))
        self._reset_safety()

    def _reset_safety(self) -> None:
        if self.safety is not None:
            self.safety.reset()

    @property
    def safety_stop(self):
        """The safety monitor's latched violation (:class:`~vismanip.sim.safety.SafetyViolation`), or None."""
        return None if self.safety is None else self.safety.stop

    def rewind_clock(self) -> None:
        """Set the time back to zero where the physics stands (after a scene has settled
        before its episode): the arm's command filter restarts at the measured joints."""
        s = self.arm_state()
        self.filter.reset(s.q, s.qd)
        self.data.time = 0.0
        self.step_count = 0
        self._tau = 0.0
        self._commanded = False
        self._reset_safety()

    def set_ball_state(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Place the ball (world frame, m and m/s), without spin."""
        if self.ball_body < 0:
            raise ValueError("World: this scene has no ball")
        self.data.qpos[self._ball_q : self._ball_q + 3] = position
        self.data.qpos[self._ball_q + 3 : self._ball_q + 7] = [1.0, 0.0, 0.0, 0.0]
        self.data.qvel[self._ball_d : self._ball_d + 3] = velocity
        self.data.qvel[self._ball_d + 3 : self._ball_d + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def attach_hand(self, hand) -> None:
        """Drive a hand through ``hand`` (a :class:`~vismanip.sim.franka_hand.HandController`):
        it takes ``JointCommand.gripper`` / ``grip_force_n`` and reports in ``ArmState.hand``."""
        self.hand = hand

    def arm_state(self) -> ArmState:
        """Measured joint positions and velocities (what the robot's encoders report), and the
        hand's measurements where a hand is attached."""
        hand = self.hand.state(self.data) if self.hand is not None else None
        return ArmState(t_s=self.time, q=self.data.qpos[self._qadr].copy(), qd=self.data.qvel[self._dadr].copy(), hand=hand)

    def ball_state(self) -> tuple[np.ndarray, np.ndarray]:
        """True ball position (3,) and linear velocity (3,) in the world, m and m/s."""
        p = self.data.qpos[self._ball_q : self._ball_q + 3].copy()
        v = self.data.qvel[self._ball_d : self._ball_d + 3].copy()
        return p, v

    def site_pose(self, site: int) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[site]
        return T

    def T_world_ee(self) -> np.ndarray:
        return self.site_pose(self.ee_site)

    def T_world_tool(self) -> np.ndarray:
        if self.tool_site < 0:
            raise ValueError("World: this scene has no tool")
        return self.site_pose(self.tool_site)

    def point_velocity(self, site: int, p_world: np.ndarray) -> np.ndarray:
        """Velocity (3,) of the world point ``p_world`` moving rigidly with ``site``'s body."""
        res = np.zeros(6)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_comVel(self.model, self.data)  # cvel of the current qpos, qvel
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, site, res, 0)
        w, v = res[:3], res[3:]
        return v + np.cross(w, p_world - self.data.site_xpos[site])

    # ------------------------------------------------------------------ stepping
    def command(self, cmd: JointCommand) -> bool:
        """Apply a command for the next control period (held if no new one comes).

        Returns True when the arm's limits changed the command (see
        :class:`~vismanip.robot.limits.JointLimitFilter`).
        """
        n = self.robot.n
        for name in ("q", "qd", "torque"):
            v = getattr(cmd, name)
            if v is not None and np.shape(v) != (n,):
                raise ValueError(f"JointCommand.{name}: expected {n} values for {self.robot.name}, got shape {np.shape(v)}")
        if cmd.gripper is not None and not 0.0 <= cmd.gripper <= 1.0:
            raise ValueError(f"JointCommand.gripper: expected an opening in [0, 1], got {cmd.gripper!r}")
        if self.hand is not None:
            self.hand.command(cmd.gripper, cmd.grip_force_n)
        elif cmd.grip_force_n is not None:
            raise ValueError("JointCommand.grip_force_n: this arm has no force-controlled hand")
        elif cmd.gripper is not None:
            if self.gripper_actuator < 0:
                raise ValueError("JointCommand.gripper: this arm has no gripper")
            lo, hi = self.model.actuator_ctrlrange[self.gripper_actuator]
            self.data.ctrl[self.gripper_actuator] = lo + cmd.gripper * (hi - lo)
        if self.safety is not None:
            s = self.arm_state()
            self.safety.check_measured(self.data.time, self.data, s.q, s.qd)
            if self.safety.stop is not None:
                cmd = _BRAKE.get(n) or _BRAKE.setdefault(n, JointCommand(qd=np.zeros(n)))  # the stop: brake to rest
        self._cmd = cmd
        self._tau = 0.0
        self._commanded = True
        if cmd.torque is not None:
            # a torque command passes the torque stage (the motors' torque: robot/limits.py; the
            # joint speeds and ranges are the safety monitor's); the motion filter follows the
            # arm so that a later motion command starts from where the arm is
            s = self.arm_state()
            counts = self.torque_stage.counts = self.filter.counts  # (a new episode's counts after a reset)
            before = counts.periods_clipped
            self._torque = self.torque_stage.limit(cmd.torque, s.qd)
            self.filter.reset(s.q, s.qd, keep_counts=True)
            return counts.periods_clipped > before
        return self.filter.step(cmd.q, cmd.qd)

    def step(self) -> None:
        """One physics step: the servo tracks the filtered reference, drag acts on the ball."""
        if not self._commanded or self._tau >= self.control_period - 1e-12:
            self.command(self._cmd)  # no new command this period: repeat the last one
        d = self.data
        if self._cmd.torque is not None:
            tau = self._torque
            if self.safety is not None:
                self.safety.check_torque(d.time, tau, self._tau_max)
        else:
            q_ref, qd_ref, qdd_ref = self.filter.sample(self._tau)
            if self.safety is not None:
                self.safety.check_reference(d.time, q_ref, qd_ref, qdd_ref)
            mujoco.mj_fullM(self.model, d, self._M)
            q = d.qpos[self._qadr]
            qd = d.qvel[self._dadr]
            tau = self.drive.torque(self._M[self._ix], d.qfrc_bias[self._dadr], q, qd, q_ref, qd_ref, qdd_ref)
        d.ctrl[self._act] = tau
        if self.hand is not None:
            self.hand.apply(d, self.dt)
        if self.ball_body >= 0:
            v = d.qvel[self._ball_d : self._ball_d + 3]
            d.xfrc_applied[self.ball_body, :3] = -self._drag_factor * np.linalg.norm(v) * v
        mujoco.mj_step(self.model, d)
        # mj_step leaves the body and site poses at the step's start; refresh them so that
        # T_world_tool(), site poses and renders agree with qpos at the new time
        mujoco.mj_kinematics(self.model, d)
        self.step_count += 1
        self._tau += self.dt

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
