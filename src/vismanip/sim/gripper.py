"""The OpenManipulator-X gripper in the lab: two fingers on slide joints, one position actuator.

ROBOTIS' gripper (``open_manipulator_description``, the chain URDF's ``gripper`` and
``gripper_sub`` prismatic joints; see :data:`vismanip.robot.models.openmanipulator_x.OMX_GRIPPER`)
has two fingers whose origins sit at ``(0.0817, +-0.021, 0)`` m in the last link's frame
(URDF ``link5``, the lab's last body) and that slide along ``+-y``; the e-Manual gives a
stroke of 20-75 mm between the finger pads. Here:

- each finger is a body on a slide joint (``gripper_left`` along +y, ``gripper_right`` along
  -y) carrying a box pad whose inner face is ``inner_face_at_zero_m + q`` from the gripper's
  centre plane (20 mm at q = 0: the pads touch a 40 mm ball); the joint range gives the 20-75
  mm stroke;
- the fingers are coupled (an equality ``gripper_right = gripper_left``, as the real gripper's
  single DYNAMIXEL drives both through a rack) and driven by a position actuator named
  ``"gripper"`` on a fixed tendon (their mean opening): its ``ctrlrange`` is [closed, open], so
  :meth:`vismanip.sim.world.World.command` maps ``JointCommand.gripper`` 0 -> closed and
  1 -> open;
- the pads belong to the arm's contact group (they touch the ball, not the arm or the floor);
- the held ball is kept by contact and friction only; it leaves when the fingers open.

The last link's capsule (from the wrist to the grasp centre) would sit inside a held ball: the
hook shortens it to end at the fingers' root.

:func:`gripper_hook` returns the scene hook; :func:`grasp_ball` puts the ball between the
closed fingers at the start of an episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from ..config import check_positive, check_range, check_vector
from ..errors import ConfigError
from ..robot.spec import RobotSpec
from .scene import CONTACT

__all__ = ["GripperConfig", "gripper_hook", "grasp_ball", "GRIPPER_ACTUATOR", "FINGER_JOINTS", "finger_geom_names"]

GRIPPER_ACTUATOR = "gripper"
FINGER_JOINTS = ("gripper_left", "gripper_right")


@dataclass(frozen=True)
class GripperConfig:
    """Geometry and drive of the two-finger gripper (module doc).

    Attributes
    ----------
    finger_origin_m : (3,) left finger's origin in the last link's frame, m (the right one is
        mirrored in y); ROBOTIS URDF (0.0817, 0.021, 0).
    stroke_m : (closed, open) distance between the pads, m; e-Manual 20-75 mm.
    pad_length_m : pad extent along the link's x from the finger origin, m.
    pad_height_m, pad_thickness_m : pad extent along z and y, m.
    finger_mass_kg : mass of each finger, kg (the URDF's 1 g: link5's inertial already holds the
        gripper's motor and frame).
    kp : position gain of the actuator on the tendon (the mean finger travel), N/m. With the
        closed set-point at the stroke's lower end, a ball of diameter d is squeezed with
        ``kp (d - closed) / 4`` N per finger (the tendon force splits between the two joints).
    damping : viscous damping of each finger joint, N s/m.
    friction : sliding friction coefficient of the pads (rubber on a plastic ball).
    solref, solimp : MuJoCo contact parameters of the pads. A held ball creeps along the pads
        while the hand turns (soft contacts), in proportion to the time constant: 1.4 mm in
        0.6 s of wrist rotation at 5 rad/s with 2 ms, 0.34 mm with 0.5 ms; the toss scenario
        uses one physics step (0.5 ms; below MuJoCo's two-step floor, see the hook) and an
        impedance near 1.
    rgba : pad colour.
    impratio : MuJoCo's frictional-to-normal impedance ratio, set for the whole scene with
        elliptic friction cones (MuJoCo's advice for grasping): a held ball creeps 0.02 mm/s
        under its weight instead of 0.2 mm/s, and much less under the throw's loads; 0 leaves
        the scene's pyramidal cones.
    """

    finger_origin_m: tuple[float, float, float] = (0.0817, 0.021, 0.0)
    stroke_m: tuple[float, float] = (0.020, 0.075)
    pad_length_m: float = 0.06
    pad_height_m: float = 0.024
    pad_thickness_m: float = 0.006
    finger_mass_kg: float = 0.001
    kp: float = 400.0
    damping: float = 2.0
    friction: float = 1.0
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    rgba: tuple[float, float, float, float] = (0.15, 0.15, 0.17, 1.0)
    impratio: float = 10.0

    def __post_init__(self) -> None:
        check_vector("gripper.finger_origin_m", self.finger_origin_m, 3)
        check_vector("gripper.stroke_m", self.stroke_m, 2)
        lo, hi = self.stroke_m
        if not 0.0 <= lo < hi:
            raise ConfigError(f"gripper.stroke_m: expected 0 <= closed < open (m), got {self.stroke_m!r}")
        for name in ("pad_length_m", "pad_height_m", "pad_thickness_m", "finger_mass_kg", "kp", "friction"):
            check_positive(f"gripper.{name}", getattr(self, name))
        check_range("gripper.damping", self.damping, 0.0, 1e4)
        check_vector("gripper.solref", self.solref, 2)
        check_vector("gripper.solimp", self.solimp, 3)
        check_vector("gripper.rgba", self.rgba, 4)
        check_range("gripper.impratio", self.impratio, 0.0, 1000.0)

    @property
    def travel_m(self) -> tuple[float, float]:
        """Joint range (closed, open) of each finger, m, for the configured stroke."""
        lo, hi = self.stroke_m
        z = self.inner_face_at_zero_m
        return lo / 2.0 - z, hi / 2.0 - z

    @property
    def inner_face_at_zero_m(self) -> float:
        """Distance of a pad's inner face from the centre plane at q = 0, m (the URDF finger
        origin's y less one millimetre of pad standing inward)."""
        return self.finger_origin_m[1] - 0.001


def finger_geom_names() -> tuple[str, str]:
    """Names of the two pad geoms."""
    return ("gripper_left_pad", "gripper_right_pad")


def gripper_hook(robot: RobotSpec, config: GripperConfig | None = None) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook that adds the gripper (module doc) to the last link of ``robot``.

    The grasp centre is the ee site (``robot.T_last_ee``, the URDF ``end_effector_link``).
    """
    cfg = config or GripperConfig()

    def hook(spec: mujoco.MjSpec) -> None:
        last = spec.body(f"link{robot.n}")
        if last is None:
            raise ValueError(f"gripper_hook: the scene has no body 'link{robot.n}' (last link of {robot.name})")
        _set_grip_options(spec, cfg)
        # the last link's capsule would run through a held ball: end it at the fingers' root
        g = spec.geom(f"link{robot.n}_geom")
        if g is not None and g.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
            g.fromto = [0.0, 0.0, 0.0, cfg.finger_origin_m[0] - 0.01, 0.0, 0.0]
        _add_palm(last, cfg)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            _add_finger(last, cfg, side, sign)
        _add_finger_drive(spec, cfg)

    return hook


def _set_grip_options(spec: mujoco.MjSpec, cfg: GripperConfig) -> None:
    """Elliptic friction cones with ``cfg.impratio``; let the pads' short time constant through."""
    if cfg.impratio > 0:
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = cfg.impratio
    if cfg.solref[0] > 0 and cfg.solref[0] < 2.0 * spec.option.timestep - 1e-12:
        # MuJoCo raises time constants below two steps to two steps ("refsafe"); the pads
        # ask for less on purpose (stable at one step for this light ball; the creep of a
        # held ball is proportional to it). Other contacts of the lab use longer constants
        # or direct (negative) stiffness, which refsafe does not touch.
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_REFSAFE


def _add_palm(last, cfg: GripperConfig) -> None:
    """The palm: a massless box behind the fingers' origins, in the arm's contact group."""
    ox, oy, oz = cfg.finger_origin_m
    palm = last.add_geom()
    palm.name = "gripper_palm"
    palm.type = mujoco.mjtGeom.mjGEOM_BOX
    palm.size = [0.006, oy + cfg.pad_thickness_m, cfg.pad_height_m / 2.0]
    palm.pos = [ox - 0.006, 0.0, oz]
    palm.rgba = cfg.rgba
    palm.mass = 0.0
    palm.contype, palm.conaffinity = CONTACT["arm"]


def _add_finger(last, cfg: GripperConfig, side: str, sign: float) -> None:
    """One finger (``side`` "left" along +y, sign +1; "right" along -y, sign -1): a body on a
    slide joint with the configured travel, carrying its pad."""
    ox, oy, oz = cfg.finger_origin_m
    lo, hi = cfg.travel_m
    t = cfg.pad_thickness_m
    f = last.add_body()
    f.name = f"gripper_{side}_finger"
    f.pos = [ox, sign * oy, oz]
    f.explicitinertial = True
    f.mass = cfg.finger_mass_kg
    f.ipos = [cfg.pad_length_m / 2.0, sign * (t / 2.0 - 0.001), 0.0]
    f.iquat = [1.0, 0.0, 0.0, 0.0]
    m = cfg.finger_mass_kg
    f.inertia = [m * (cfg.pad_height_m**2 + t**2) / 12, m * (cfg.pad_length_m**2 + cfg.pad_height_m**2) / 12,
                 m * (cfg.pad_length_m**2 + t**2) / 12]
    j = f.add_joint()
    j.name = f"gripper_{side}"
    j.type = mujoco.mjtJoint.mjJNT_SLIDE
    j.axis = [0.0, sign, 0.0]
    j.range = [lo, hi]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.damping = [cfg.damping, 0.0, 0.0]
    pad = f.add_geom()
    pad.name = f"gripper_{side}_pad"
    pad.type = mujoco.mjtGeom.mjGEOM_BOX
    pad.size = [cfg.pad_length_m / 2.0, t / 2.0, cfg.pad_height_m / 2.0]
    # inner face at y = sign * (oy - 0.001) in the link at q = 0
    pad.pos = [cfg.pad_length_m / 2.0, sign * (t / 2.0 - 0.001), 0.0]
    pad.rgba = cfg.rgba
    pad.friction = [cfg.friction, 0.005, 0.0001]
    pad.solref = list(cfg.solref)
    pad.solimp = [*cfg.solimp, 0.5, 2.0]
    pad.condim = 4
    pad.priority = 2
    pad.contype, pad.conaffinity = CONTACT["arm"]


def _add_finger_drive(spec: mujoco.MjSpec, cfg: GripperConfig) -> None:
    """The fingers' coupling (an equality), the opening tendon and the position actuator on it."""
    lo, hi = cfg.travel_m
    eq = spec.add_equality()
    eq.name = "gripper_coupling"
    eq.type = mujoco.mjtEq.mjEQ_JOINT
    eq.name1 = "gripper_right"
    eq.name2 = "gripper_left"
    eq.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
    ten = spec.add_tendon()
    ten.name = "gripper_opening"
    ten.wrap_joint("gripper_left", 0.5)
    ten.wrap_joint("gripper_right", 0.5)
    act = spec.add_actuator()
    act.name = GRIPPER_ACTUATOR
    act.target = "gripper_opening"
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.gainprm[0] = cfg.kp
    act.biasprm[:3] = [0.0, -cfg.kp, 0.0]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [lo, hi]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-50.0, 50.0]


def grasp_ball(world, config: GripperConfig | None = None, settle_steps: int = 0) -> None:
    """Put the ball at the grasp centre between the fingers and close them on it.

    The fingers are placed touching the ball (or closed, if the ball is smaller than the
    closed stroke) and the actuator's set-point is "closed"; ``settle_steps`` physics steps
    (arm held by its drive at the current configuration) let the grip settle.
    """
    cfg = config or GripperConfig()
    m, d = world.model, world.data
    if world.gripper_actuator < 0:
        raise ValueError("grasp_ball: the scene has no 'gripper' actuator (add gripper_hook to the scene)")
    if world.ball_body < 0:
        raise ValueError("grasp_ball: the scene has no ball")
    r = world.parts.ball.radius_m
    lo, hi = cfg.travel_m
    q_touch = float(np.clip(r - cfg.inner_face_at_zero_m, lo, hi))
    if r * 2.0 > cfg.stroke_m[1]:
        raise ValueError(f"grasp_ball: a ball of {2 * r * 1000:.0f} mm does not fit the {cfg.stroke_m[1] * 1000:.0f} mm stroke")
    for name in FINGER_JOINTS:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        d.qpos[m.jnt_qposadr[jid]] = q_touch
        d.qvel[m.jnt_dofadr[jid]] = 0.0
    d.ctrl[world.gripper_actuator] = m.actuator_ctrlrange[world.gripper_actuator][0]
    mujoco.mj_forward(m, d)
    p = world.T_world_ee()[:3, 3]
    world.set_ball_state(p, np.zeros(3))
    for _ in range(int(settle_steps)):
        world.step()

