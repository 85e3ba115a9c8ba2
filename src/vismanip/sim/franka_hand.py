"""The Franka Hand on the lab's Panda: a parallel-jaw gripper with friction pads, finger load
cells, an optical barrier between the fingers, and the hand's own force-controlled grasp.

Figures (Franka Emika, "Franka Hand" datasheet / product manual; franka_description
``hand.urdf``; FACTS.md): stroke 80 mm (each finger 0-40 mm), continuous grasping force 70 N
(140 N peak), closing speed up to 50 mm/s per finger, mass 0.73 kg; the hand is mounted on the
flange turned -45 deg about z and its TCP lies 0.1034 m along the hand's z; the finger joints sit
0.0584 m along it and slide along +-y.

Model:

- the hand body (palm box) on the last link at ``T_ee_hand``; two finger bodies on slide joints
  ``hand_finger_left`` (+y) and ``hand_finger_right`` (-y) with range [0, 40] mm, coupled by an
  equality (one motor drives both through a rack, as in the real hand); a force actuator
  ``hand`` on the tendon of their mean travel;
- the fingertips carry rubber-like pads (friction 1.2, soft contact) whose inner faces are at
  +-q from the hand's centre plane, so the jaw width is ``2 q``;
- load cells: a MuJoCo touch sensor on each pad (the normal force, N), what the paper's
  gripper measures with its load cells (Sec. III-A, Fig. 7c);
- the optical barrier: a rangefinder on the left fingertip aimed at the right one (Fig. 7b): it
  reads the jaw width when nothing is between the fingers, less when something is;
- :class:`HandController` is the hand's firmware: a width move at limited speed (position
  mode), or a grasp that closes at a set speed until the measured force reaches the asked
  force and then holds it with a PI loop on the load cells ("gripper force control closes on
  the measured force"), the motor force limited to the continuous 70 N per finger.

The skill commands it through :class:`vismanip.runtime.JointCommand` (``gripper`` opening in
[0, 1] for a move; ``grip_force_n`` for a grasp) and reads :class:`vismanip.runtime.HandState`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from ..config import check_positive, check_range
from ..robot.spec import RobotSpec
from ..runtime import HandState
from ..spatial import make_T, rotz
from .scene import CONTACT

__all__ = ["HAND_PAD_GEOMS", "T_EE_HAND", "T_EE_TCP", "T_HAND_TCP", "FrankaHandConfig", "HandController", "hand_hook"]

#: the hand on the flange: turned -45 deg about z (franka_description)
T_EE_HAND = make_T(rotz(-math.pi / 4.0))
#: the TCP (between the pads' centres) in the hand frame
T_HAND_TCP = make_T(t=[0.0, 0.0, 0.1034])
T_EE_TCP = T_EE_HAND @ T_HAND_TCP
HAND_PAD_GEOMS = ("hand_pad_left", "hand_pad_right")
_FINGER_JOINTS = ("hand_finger_left", "hand_finger_right")
_KP = 3000.0  # position servo on the travel tendon, N/m (1 mm off: 1.5 N per finger)
_KV = 40.0  # its damping, N s/m


@dataclass(frozen=True)
class FrankaHandConfig:
    """The hand's figures (module doc) and the contact model of its pads.

    Attributes
    ----------
    max_width_m : stroke, m (80 mm).
    continuous_force_n : grasp force per finger the motor can hold, N (70 N).
    max_speed_mps : closing speed of each finger, m/s (50 mm/s).
    mass_kg : mass of the hand with fingers, kg (0.73 kg).
    finger_joint_z_m : finger joints along the hand's z, m (0.0584).
    pad_size_m : (x, z) extent of a pad's face, m; its centre is at the TCP height.
    pad_friction : sliding friction of the pads (rubber on cardboard and plastic: about 1).
    pad_solref : contact time constant and damping ratio of the pads.
    force_ki : integral gain of the force loop, 1/s (the measured force follows the target
        with this bandwidth once in contact).
    contact_threshold_n : measured force that counts as contact, N.
    """

    max_width_m: float = 0.08
    continuous_force_n: float = 70.0
    max_speed_mps: float = 0.05
    mass_kg: float = 0.73
    finger_joint_z_m: float = 0.0584
    pad_size_m: tuple[float, float] = (0.02, 0.024)
    pad_friction: float = 1.2
    pad_solref: tuple[float, float] = (0.01, 1.0)
    force_ki: float = 20.0
    contact_threshold_n: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_width_m", "continuous_force_n", "max_speed_mps", "mass_kg", "finger_joint_z_m",
                     "pad_friction", "force_ki", "contact_threshold_n"):
            check_positive(f"hand.{name}", getattr(self, name))
        check_range("hand.max_width_m", self.max_width_m, 0.0, 0.3)


def hand_hook(robot: RobotSpec, config: FrankaHandConfig | None = None) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook that mounts the Franka Hand (module doc) on the last link of ``robot``."""
    cfg = config or FrankaHandConfig()

    def hook(spec: mujoco.MjSpec) -> None:
        last = spec.body(f"link{robot.n}")
        if last is None:
            raise ValueError(f"hand_hook: the scene has no body 'link{robot.n}' (last link of {robot.name})")
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # MuJoCo's advice for grasping
        spec.option.impratio = 10.0
        hand = last.add_body()
        hand.name = "hand"
        T = robot.T_last_ee @ T_EE_HAND
        hand.pos = T[:3, 3]
        from ..spatial import R_to_quat_wxyz

        hand.quat = R_to_quat_wxyz(T[:3, :3])
        _add_palm(hand, cfg)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            _add_finger(hand, cfg, side, sign)
        _add_drive(spec, cfg)

    return hook


def _add_palm(hand, cfg: FrankaHandConfig) -> None:
    """The hand's housing: a box 50 x 200 x 60 mm below the finger joints (hand.urdf's hull)."""
    g = hand.add_geom()
    g.name = "hand_palm"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [0.025, 0.1, cfg.finger_joint_z_m / 2.0]
    g.pos = [0.0, 0.0, cfg.finger_joint_z_m / 2.0]
    g.rgba = (0.93, 0.93, 0.95, 1.0)
    g.mass = cfg.mass_kg - 0.03
    g.contype, g.conaffinity = CONTACT["arm"]


def _add_finger(hand, cfg: FrankaHandConfig, side: str, sign: float) -> None:
    """One finger: body on a slide joint, a link box, the pad, the load-cell site, and on the
    left finger the optical barrier's rangefinder site."""
    z0 = cfg.finger_joint_z_m
    tip = T_HAND_TCP[2, 3] - z0 + cfg.pad_size_m[1] / 2.0  # finger length to the pad's end
    f = hand.add_body()
    f.name = f"hand_finger_{side}_body"
    f.pos = [0.0, 0.0, z0]
    j = f.add_joint()
    j.name = f"hand_finger_{side}"
    j.type = mujoco.mjtJoint.mjJNT_SLIDE
    j.axis = [0.0, sign, 0.0]
    j.range = [0.0, cfg.max_width_m / 2.0]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.damping = [1.0, 0.0, 0.0]
    j.armature = 0.05  # the motor and rack's reflected inertia (keeps the slide stiff in time)
    link = f.add_geom()
    link.name = f"hand_finger_{side}_link"
    link.type = mujoco.mjtGeom.mjGEOM_BOX
    link.size = [0.01, 0.005, tip / 2.0]
    link.pos = [0.0, sign * 0.011, tip / 2.0]  # outside the pad, behind its inner face
    link.rgba = (0.2, 0.2, 0.22, 1.0)
    link.mass = 0.015
    link.contype, link.conaffinity = CONTACT["arm"]
    pad = f.add_geom()
    pad.name = f"hand_pad_{side}"
    pad.type = mujoco.mjtGeom.mjGEOM_BOX
    half_t = 0.003
    pad.size = [cfg.pad_size_m[0] / 2.0, half_t, cfg.pad_size_m[1] / 2.0]
    pad.pos = [0.0, sign * half_t, T_HAND_TCP[2, 3] - z0]  # inner face at the joint's q
    pad.rgba = (0.1, 0.1, 0.1, 1.0)
    pad.mass = 0.005
    pad.friction = [cfg.pad_friction, 0.01, 0.001]
    pad.condim = 4
    pad.priority = 2
    pad.solref = list(cfg.pad_solref)
    pad.contype, pad.conaffinity = CONTACT["arm"]
    s = f.add_site()
    s.name = f"hand_loadcell_{side}"
    s.type = mujoco.mjtGeom.mjGEOM_BOX
    s.size = [cfg.pad_size_m[0] / 2.0 + 0.001, half_t + 0.002, cfg.pad_size_m[1] / 2.0 + 0.001]
    s.pos = list(pad.pos)
    if side == "left":
        b = f.add_site()
        b.name = "hand_barrier"
        # from the left pad's face toward the right finger (site z axis = the beam)
        b.pos = [0.0, -0.0005, T_HAND_TCP[2, 3] - z0]
        b.quat = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]  # z -> -y


def _add_drive(spec: mujoco.MjSpec, cfg: FrankaHandConfig) -> None:
    """Finger coupling, the travel tendon, the force motor and the sensors."""
    eq = spec.add_equality()
    eq.name = "hand_coupling"
    eq.type = mujoco.mjtEq.mjEQ_JOINT
    eq.name1, eq.name2 = _FINGER_JOINTS[1], _FINGER_JOINTS[0]
    eq.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
    ten = spec.add_tendon()
    ten.name = "hand_travel"
    ten.wrap_joint(_FINGER_JOINTS[0], 0.5)
    ten.wrap_joint(_FINGER_JOINTS[1], 0.5)
    # the position servo of the fingers (its damping integrated implicitly by MuJoCo, so it is
    # stable at any gain) and a force motor for the force loop, both on the travel tendon
    pos = spec.add_actuator()
    pos.name = "hand"
    pos.target = "hand_travel"
    pos.trntype = mujoco.mjtTrn.mjTRN_TENDON
    pos.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    pos.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    pos.gainprm[0] = _KP
    pos.biasprm[:3] = [0.0, -_KP, -_KV]
    pos.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    pos.ctrlrange = [0.0, cfg.max_width_m / 2.0]
    pos.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    # a tendon force F puts F/2 on each finger (coef 0.5)
    pos.forcerange = [-2.0 * cfg.continuous_force_n, 2.0 * cfg.continuous_force_n]
    mot = spec.add_actuator()
    mot.name = "hand_force"
    mot.target = "hand_travel"
    mot.trntype = mujoco.mjtTrn.mjTRN_TENDON
    mot.gainprm[0] = 1.0
    mot.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    mot.ctrlrange = [-2.0 * cfg.continuous_force_n, 2.0 * cfg.continuous_force_n]
    for side in ("left", "right"):
        s = spec.add_sensor()
        s.name = f"hand_loadcell_{side}"
        s.type = mujoco.mjtSensor.mjSENS_TOUCH
        s.objtype = mujoco.mjtObj.mjOBJ_SITE
        s.objname = f"hand_loadcell_{side}"
    r = spec.add_sensor()
    r.name = "hand_barrier"
    r.type = mujoco.mjtSensor.mjSENS_RANGEFINDER
    r.objtype = mujoco.mjtObj.mjOBJ_SITE
    r.objname = "hand_barrier"
    r.intprm[0] = 1  # MuJoCo 4: the data the rangefinder outputs (1: the distance)


class HandController:
    """The hand's firmware (module doc): width moves and force-controlled grasps.

    Parameters
    ----------
    model : the compiled model with the hand (:func:`hand_hook`).
    config : the hand's figures.
    """

    def __init__(self, model: mujoco.MjModel, config: FrankaHandConfig | None = None) -> None:
        self.cfg = config or FrankaHandConfig()
        self.model = model
        self.actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "hand")
        self.motor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "hand_force")
        if self.actuator < 0 or self.motor < 0:
            raise ValueError("HandController: the model has no 'hand' actuators (add hand_hook to the scene)")
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in _FINGER_JOINTS]
        self._q = [int(model.jnt_qposadr[j]) for j in jids]
        self._d = [int(model.jnt_dofadr[j]) for j in jids]
        self._cells = [self._sensor_adr(model, f"hand_loadcell_{s}") for s in ("left", "right")]
        self._barrier = self._sensor_adr(model, "hand_barrier")
        self.reset()

    @staticmethod
    def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            raise ValueError(f"HandController: the model has no sensor {name!r}")
        return int(model.sensor_adr[sid])

    def reset(self, width_m: float | None = None) -> None:
        """Open (or at ``width_m``), position mode, the force loop cleared."""
        self.mode = "move"
        self.width_target = self.cfg.max_width_m if width_m is None else float(width_m)
        self.setpoint = self.width_target / 2.0  # the servo's travel set-point, m
        self.force_target = 0.0
        self._integral = 0.0
        self.in_contact = False
        self._resync = False  # a move after a grasp starts from where the fingers are

    def command(self, opening: float | None, grip_force_n: float | None) -> None:
        """A move to ``opening`` (fraction of the stroke) or a grasp with ``grip_force_n`` per finger."""
        if grip_force_n is not None:
            if not 0.0 < grip_force_n <= self.cfg.continuous_force_n:
                raise ValueError(
                    f"JointCommand.grip_force_n: expected (0, {self.cfg.continuous_force_n:g}] N per finger, got {grip_force_n!r}"
                )
            if self.mode != "grasp" or self.force_target != grip_force_n:
                self.mode, self.force_target = "grasp", float(grip_force_n)
        elif opening is not None:
            self._resync = self._resync or self.mode == "grasp"
            self.mode = "move"
            self.width_target = float(opening) * self.cfg.max_width_m
            self._integral = 0.0
            self.in_contact = False

    def width(self, data: mujoco.MjData) -> float:
        return float(data.qpos[self._q[0]] + data.qpos[self._q[1]])

    def measured_force(self, data: mujoco.MjData) -> float:
        """Grasp force per finger from the load cells, N (the mean of the two)."""
        return float(0.5 * (data.sensordata[self._cells[0]] + data.sensordata[self._cells[1]]))

    def beam_blocked(self, data: mujoco.MjData) -> bool:
        """True when something lies between the fingertips (the beam ends short of the far pad)."""
        r = float(data.sensordata[self._barrier])
        return 0.0 <= r < self.width(data) - 0.002

    def apply(self, data: mujoco.MjData, dt: float) -> None:
        """Set the servo's set-point and the motor force for the next physics step."""
        c = self.cfg
        travel = 0.5 * self.width(data)
        step = c.max_speed_mps * dt
        f_motor = 0.0
        servo_limit = 2.0 * c.continuous_force_n
        if self._resync:
            self.setpoint, self._resync = travel, False
        if self.mode == "move":
            # a speed-limited move of the set-point toward the target
            self.setpoint += float(np.clip(self.width_target / 2.0 - self.setpoint, -step, step))
        else:
            f_meas = self.measured_force(data)
            self.in_contact = self.in_contact or f_meas >= c.contact_threshold_n
            if not self.in_contact:
                # close at the set speed, the servo pushing with at most the asked force
                self.setpoint = max(0.0, self.setpoint - step)
                servo_limit = 2.0 * self.force_target
            else:
                # the force loop on the load cells: the servo lets go (its set-point follows the
                # fingers), the motor pushes the target force plus the integrated error
                self.setpoint = travel
                self._integral += c.force_ki * (self.force_target - f_meas) * dt
                self._integral = float(np.clip(self._integral, -self.force_target, c.continuous_force_n))
                f_motor = -2.0 * float(np.clip(self.force_target + self._integral, 0.0, c.continuous_force_n))
        self.model.actuator_forcerange[self.actuator] = [-servo_limit, servo_limit]
        data.ctrl[self.actuator] = self.setpoint
        data.ctrl[self.motor] = f_motor

    def state(self, data: mujoco.MjData) -> HandState:
        return HandState(
            width_m=self.width(data),
            force_n=self.measured_force(data),
            beam_blocked=self.beam_blocked(data),
            grasping=self.mode == "grasp",
        )
