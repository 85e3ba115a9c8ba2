"""ROBOTIS OpenManipulator-X (RM-X52-TNM): base yaw, then three pitch joints, 4 DoF.

Sources (numbers are repeated beside each table below):

- Kinematics and inertials: ROBOTIS ``open_manipulator_description`` (ROS 1),
  ``urdf/open_manipulator.urdf.xacro`` (the "chain" URDF): joint origins, axes, the
  ``end_effector_joint`` at 0.126 m after joint 4, link masses, centres of mass and inertia
  tensors (checked against the file in ROBOTIS-GIT/open_manipulator). The later ROS 2 URDF
  (``urdf/open_manipulator_x/open_manipulator_x.urdf``) has the same link geometry and
  inertials except joint 1 at z = 0 (its link1 mesh carries the 17 mm) and tighter limits.
- Position limits: the ROS 1 ``open_manipulator_libs`` limits collected in FACTS.md
  (j1 -pi..pi, j2 -2.05..pi/2, j3 -pi/2..1.53, j4 -1.8..2.0 rad).
- Velocity: DYNAMIXEL XM430-W350 no-load speed 46 rpm at 12 V = 4.8 rad/s (the URDF
  ``velocity="4.8"``). Torque: XM430-W350 stall torque 4.1 N m at 12 V (e-Manual).
- Acceleration: not published; derived below (``QDD_MAX``).

Frames: the base frame is URDF ``link1`` (z up, x forward). Joint i's frame sits at the URDF
joint origin; after its motion it is URDF link i+1's frame, in which mass, CoM and inertia are
given, exactly as :class:`~vismanip.robot.spec.JointSpec` expects. The ee frame is URDF
``end_effector_link``: the grasp centre between the fingertips (where the ball sits), 0.126 m
along link 5's x axis.

Planar view (report 003 III.2): joint 1 is the yaw; joints 2-4 rotate about parallel y axes
and act as the three-link planar arm with l1 = |(0.024, 0.128)| = 0.1302 m, l2 = 0.124 m,
l3 = 0.126 m (reach 0.380 m, ROBOTIS' published 380 mm); see :mod:`vismanip.robot.planar`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ...spatial import make_T
from ..spec import RobotSpec

__all__ = [
    "openmanipulator_x",
    "OMX_ORIGINS",
    "OMX_AXES",
    "OMX_LIMITS",
    "OMX_MASSES",
    "OMX_COMS",
    "OMX_INERTIAS",
    "OMX_BASE_MASS",
    "OMX_TOOL",
    "OMX_GRIPPER",
    "QDD_MAX",
    "TORQUE_MAX",
    "QD_MAX",
]

PI = math.pi

# Joint origins in the previous link's frame, m (URDF joint1..joint4 <origin xyz>, ROS 1 chain URDF).
OMX_ORIGINS = (
    (0.012, 0.0, 0.017),  # joint1: link1 (base) -> link2
    (0.0, 0.0, 0.0595),  # joint2: link2 -> link3
    (0.024, 0.0, 0.128),  # joint3: link3 -> link4
    (0.124, 0.0, 0.0),  # joint4: link4 -> link5
)
OMX_AXES = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))  # URDF <axis>
OMX_TOOL = (0.126, 0.0, 0.0)  # end_effector_joint origin in link5, m

# Gripper (URDF gripper / gripper_sub prismatic joints): finger origins in link5 at
# (0.0817, +-0.021, 0) m, each finger travels -0.010..0.019 m along +-y (ROS 1 chain URDF);
# e-Manual stroke 20-75 mm. Not part of the arm chain; the lab builds the fingers.
OMX_GRIPPER = {"finger_origin": (0.0817, 0.021, 0.0), "finger_travel": (-0.010, 0.019)}

# No-load speed of the XM430-W350 at 12 V: 46 rpm = 4.82 rad/s; the URDF uses 4.8 rad/s.
QD_MAX = 4.8
# Stall torque of the XM430-W350 at 12 V (ROBOTIS e-Manual), N m. A torque-controlled servo
# cannot give this at speed: its torque-speed line falls to 0 at the no-load speed, 4.8 rad/s
# (the lab's torque limit stage, robot/limits.py TorqueLimitStage, follows that line).
TORQUE_MAX = 4.1
NO_LOAD_SPEED = 4.8
# Acceleration limit, rad/s^2. Not published. Derived: with the inertials below the largest
# diagonal entry of M(q) over the joint ranges is 0.0214 kg m^2 (joints 1 and 2, arm
# stretched) and the largest gravity torque 0.85 N m (joint 2), so the stall torque could
# give (4.1 - 0.85) / 0.0214 = 152 rad/s^2 on the shoulder with no load and no reflected
# rotor inertia. We take about a quarter of that, 40 rad/s^2, on every joint: it leaves
# torque headroom for the feedback controller, the (unmodelled) rotor inertia behind the
# 353.5:1 gear and the Coriolis terms at speed, and still reaches 4.8 rad/s in 0.12 s.
# tests/robot/test_openmanipulator_x.py recomputes the bound from the model.
QDD_MAX = 40.0

OMX_LIMITS = {
    "q_min": (-PI, -2.05, -PI / 2, -1.8),  # ROS 1 open_manipulator_libs (FACTS.md)
    "q_max": (PI, PI / 2, 1.53, 2.0),
    "qd_max": (QD_MAX,) * 4,
    "qdd_max": (QDD_MAX,) * 4,
    "torque_max": (TORQUE_MAX,) * 4,
    "no_load_speed": (NO_LOAD_SPEED,) * 4,
}

# URDF link1 (the fixed base): 0.0791 kg; not part of the moving chain.
OMX_BASE_MASS = 7.9119962e-02
# Moving links 2..5 (after joints 1..4), kg (URDF <mass>).
OMX_MASSES = (9.8406837e-02, 1.3850917e-01, 1.3274562e-01, 1.4327573e-01)
# Centres of mass in each link frame, m (URDF <inertial><origin xyz>; link2's z is the
# xacro expression 0.018 + 2.9433464e-02).
OMX_COMS = (
    (-3.0184870e-04, 5.4043684e-04, 0.018 + 2.9433464e-02),
    (1.0308393e-02, 3.7743363e-04, 1.0170197e-01),
    (9.0909590e-02, 3.8929816e-04, 2.2413279e-04),
    (4.4206755e-02, 3.6839985e-07, 8.9142216e-03),
)
# Moments of inertia about the CoM in the link axes (ixx, iyy, izz), kg m^2 (URDF <inertia>).
# The URDF also lists products of inertia; they are dropped here (JointSpec holds three
# moments in the link frame, and the lab's MJCF uses these same three as diaginertia, so
# numpy and MuJoCo dynamics describe the same arm). The largest dropped product is link3's
# ixz = -3.85e-05 against its ixx = 3.31e-04.
OMX_INERTIAS = (
    (3.4543422e-05, 3.2689329e-05, 1.8850320e-05),
    (3.3055381e-04, 3.4290447e-04, 6.0346498e-05),
    (3.0654178e-05, 2.4230292e-04, 2.5155057e-04),
    (8.0870749e-05, 7.5980465e-05, 9.3127351e-05),
)
# ROBOTIS "home pose" (goal_joint_space_path examples: 0, -1.052, 0.377, 0.703 rad): gripper
# in front of the base, above the table.
OMX_HOME = (0.0, -1.052, 0.377, 0.703)


def openmanipulator_x() -> RobotSpec:
    """The OpenManipulator-X :class:`RobotSpec` (ee = grasp centre between the fingertips)."""
    spec = RobotSpec.from_axes(
        "openmanipulator-x",
        origins=OMX_ORIGINS,
        axes=OMX_AXES,
        limits={k: list(v) for k, v in OMX_LIMITS.items()},
        T_last_ee=make_T(t=np.array(OMX_TOOL)),
        masses=OMX_MASSES,
        link_radii=(0.025, 0.02, 0.018, 0.02),
        q_home=OMX_HOME,
        joint_names=("joint1", "joint2", "joint3", "joint4"),
        source=(
            "ROBOTIS open_manipulator_description URDF (origins, axes, masses, CoMs, inertias); "
            "open_manipulator_libs limits; XM430-W350 e-Manual (4.8 rad/s, 4.1 N m); "
            "acceleration limit derived (see QDD_MAX)"
        ),
        base_radius=0.03,
        base_height=0.017,
    )
    joints = tuple(
        replace(j, com=np.array(OMX_COMS[i]), inertia=np.array(OMX_INERTIAS[i])) for i, j in enumerate(spec.joints)
    )
    return replace(spec, joints=joints)
