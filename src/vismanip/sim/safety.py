"""The lab arm's safety monitor: what a real controller checks on every cycle, and its stop.

A real arm controller watches what reaches its motors and what the arm does, and stops the arm
when a limit is broken: the CRS controller disconnects the arm power, Franka's reflexes stop the
robot and report which limit was violated. :class:`SafetyMonitor` does that in the lab, in two
families of checks:

- **reaching the arm** (every physics step, on what the joint servo is given after the limit
  filter of :mod:`vismanip.robot.limits`): the reference position inside the joint range, its
  velocity and acceleration within the joint limits, and a torque command within the motor's
  torque. The filter exists so that these never trip; they are the evidence that it works.
- **measured** (every control period, on the simulated arm): joint positions beyond their range,
  joint speeds beyond ``velocity_factor`` times the limit, an arm link outside the workspace box
  (when the scenario gives one), an arm link below the floor, two non-adjacent links of the arm
  closer than zero (self-collision) and an arm link inside a static prop (the table). The lab's
  contact model lets the arm pass through itself, the floor and the props (``sim/scene.py``), so
  these are geometric checks (MuJoCo's ``mj_geomDistance`` between the links' capsules and the
  props), not contacts.

The first violation is latched as :attr:`SafetyMonitor.stop`: the world then brakes the arm (a
zero-velocity command through the limit filter) and the runner ends the episode with reason
"safety stop" (:mod:`vismanip.sim.runner`). Every check is counted.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from ..config import check_nonnegative, check_positive
from ..errors import ConfigError

__all__ = ["SafetyConfig", "SafetyViolation", "SafetyMonitor", "SAFETY_CHECKS"]

# every kind of violation the monitor can report, in the order it checks them
SAFETY_CHECKS = ("command_position", "command_velocity", "command_acceleration", "command_torque",
                 "position", "velocity", "workspace", "floor", "self_collision", "prop_collision")


@dataclass(frozen=True)
class SafetyConfig:
    """The safety monitor's limits.

    Attributes
    ----------
    enabled : run the monitor (off: the ideal lab of earlier campaigns, for ablations).
    stop : end the episode at the first violation ("safety stop"); False only counts them.
    tolerance : relative slack of the command checks (rounding of the filter's arithmetic).
    position_tolerance_rad : measured joint position beyond its range by more than this, rad
        (MuJoCo's joint-range stops are soft: a joint pressed on its stop enters it a little).
    velocity_factor : measured joint speed above this times the joint's speed limit.
    workspace_min_m, workspace_max_m : the box (world frame, m) every arm joint must stay in;
        None: no box (the cell has no fence).
    floor_z_m : height of the floor; an arm link's capsule below it by ``penetration_m`` is a
        collision.
    penetration_m : how deep two bodies must overlap to count as a collision, m.
    """

    enabled: bool = True
    stop: bool = True
    tolerance: float = 1e-6
    position_tolerance_rad: float = 0.02
    velocity_factor: float = 1.2
    workspace_min_m: tuple[float, float, float] | None = None
    workspace_max_m: tuple[float, float, float] | None = None
    floor_z_m: float = 0.0
    penetration_m: float = 0.005

    def __post_init__(self) -> None:
        check_nonnegative("SafetyConfig.tolerance", self.tolerance)
        check_nonnegative("SafetyConfig.position_tolerance_rad", self.position_tolerance_rad)
        check_positive("SafetyConfig.velocity_factor", self.velocity_factor)
        check_nonnegative("SafetyConfig.penetration_m", self.penetration_m)
        if (self.workspace_min_m is None) != (self.workspace_max_m is None):
            raise ConfigError("SafetyConfig.workspace_min_m/workspace_max_m: give both corners of the box or neither")
        if self.workspace_min_m is not None and not np.all(np.asarray(self.workspace_min_m) < np.asarray(self.workspace_max_m)):
            raise ConfigError(f"SafetyConfig.workspace_min_m: expected below workspace_max_m on every axis, got "
                              f"{self.workspace_min_m} and {self.workspace_max_m}")


@dataclass(frozen=True)
class SafetyViolation:
    """One broken limit: ``check`` (one of :data:`SAFETY_CHECKS`), the time, and what broke it."""

    check: str
    t_s: float
    detail: str

    def as_dict(self) -> dict[str, Any]:
        return {"check": self.check, "t_s": self.t_s, "detail": self.detail}


@dataclass
class SafetyMonitor:
    """The checks of the module doc on one world's arm.

    Parameters
    ----------
    model : the compiled lab model.
    robot : the arm's :class:`~vismanip.robot.spec.RobotSpec`.
    link_body_names : the arm's link bodies, base to tip (``LabScene.link_body_names``).
    config : the limits.
    """

    model: mujoco.MjModel
    robot: Any
    link_body_names: list[str]
    config: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        m = self.model
        self.counts = dict.fromkeys(SAFETY_CHECKS, 0)
        self.stop: SafetyViolation | None = None
        self.checks_run = 0
        self._link_bodies = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in self.link_body_names])
        self._bodies = self._link_bodies[self._link_bodies >= 0]
        geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{b}_geom") for b in self.link_body_names]
        self._capsules = [(i, g) for i, g in enumerate(geoms) if g >= 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
        # the props a link may not enter: static geoms (contact group "static"), except planes
        # (the floor is checked analytically) and what hangs on the arm
        arm_bodies = set(self._all_arm_bodies())
        self._props = [g for g in range(m.ngeom) if m.geom_contype[g] == 4 and m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
                       and int(m.geom_bodyid[g]) not in arm_bodies and m.body_dofnum[m.geom_bodyid[g]] == 0
                       and self._is_static(int(m.geom_bodyid[g]))]
        self._pairs: list[tuple[int, int]] = []
        self._capsule_geoms = np.array([g for _, g in self._capsules], dtype=int)
        self._floor_limit = np.full(len(self._capsules), self.config.floor_z_m - self.config.penetration_m)
        # the limits as arrays once (RobotSpec builds them on every access): the checks run every step
        r, c = self.robot, self.config
        span = r.q_max - r.q_min
        self._ref_lo, self._ref_hi = r.q_min - c.tolerance * span, r.q_max + c.tolerance * span
        self._ref_v, self._ref_a = r.qd_max * (1 + c.tolerance), r.qdd_max * (1 + c.tolerance)
        self._q_lo, self._q_hi = r.q_min - c.position_tolerance_rad, r.q_max + c.position_tolerance_rad
        self._v_hi = c.velocity_factor * r.qd_max

    def _all_arm_bodies(self) -> list[int]:
        """The link bodies and every body below them (tool, hand, fingers)."""
        m = self.model
        out = [int(b) for b in self._link_bodies if b >= 0]
        for b in range(m.nbody):
            p = b
            while p > 0:
                if p in out:
                    out.append(b)
                    break
                p = int(m.body_parentid[p])
        return sorted(set(out))

    def _is_static(self, body: int) -> bool:
        m = self.model
        while body > 0:
            if m.body_dofnum[body] > 0 or m.body_mocapid[body] >= 0:
                return False
            body = int(m.body_parentid[body])
        return True

    def reset(self) -> None:
        """A new episode: no stop, every count zero (the checked pairs stay)."""
        self.counts = dict.fromkeys(SAFETY_CHECKS, 0)
        self.stop = None
        self.checks_run = 0

    def exclude_contacts_at_home(self, data: mujoco.MjData) -> None:
        """Leave out what already touches in the home posture of ``data``, as a robot's collision
        matrix leaves out the pairs that always touch: the non-adjacent link pairs that overlap
        there (a compact wrist's neighbours) are not checked for self-collision, and a link whose
        capsule already reaches below the floor there (a shoulder whose rounded end sits at the
        base) is only a floor collision when it goes lower still."""
        mujoco.mj_kinematics(self.model, data)
        c = self.config
        self._floor_limit = np.minimum(c.floor_z_m, self._lowest_z(data, self._capsule_geoms)) - c.penetration_m
        self._pairs = []
        for (i, gi), (j, gj) in itertools.combinations(self._capsules, 2):
            if j - i < 2:
                continue
            if self._distance(data, gi, gj, 0.05) > 0.0:
                self._pairs.append((gi, gj))

    def _distance(self, data: mujoco.MjData, g1: int, g2: int, distmax: float) -> float:
        return float(mujoco.mj_geomDistance(self.model, data, g1, g2, distmax, None))

    # ------------------------------------------------------------------ checks
    def check_reference(self, t_s: float, q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray) -> None:
        """The joint servo's reference this step (after the limit filter)."""
        pos = (q_ref < self._ref_lo) | (q_ref > self._ref_hi)
        vel = np.abs(qd_ref) > self._ref_v
        acc = np.abs(qdd_ref) > self._ref_a
        if not (pos.any() or vel.any() or acc.any()):
            return
        self._flag("command_position", t_s, pos, q_ref, "rad")
        self._flag("command_velocity", t_s, vel, qd_ref, "rad/s")
        self._flag("command_acceleration", t_s, acc, qdd_ref, "rad/s2")

    def check_torque(self, t_s: float, tau: np.ndarray, tau_max: np.ndarray) -> None:
        """A torque command as it reaches the motors (``tau_max``: what each motor can give)."""
        self._flag("command_torque", t_s, np.abs(tau) > tau_max * (1 + self.config.tolerance), tau, "N m")

    def check_measured(self, t_s: float, data: mujoco.MjData, q: np.ndarray, qd: np.ndarray) -> None:
        """The simulated arm's state (its joints and the link geometry at ``data``)."""
        c = self.config
        self.checks_run += 1
        self._flag("position", t_s, (q < self._q_lo) | (q > self._q_hi), q, "rad")
        self._flag("velocity", t_s, np.abs(qd) > self._v_hi, qd, "rad/s")
        bodies = self._bodies
        if c.workspace_min_m is not None and len(bodies):
            p = data.xpos[bodies]
            out = np.any((p < np.asarray(c.workspace_min_m)) | (p > np.asarray(c.workspace_max_m)), axis=1)
            if np.any(out):
                k = int(np.flatnonzero(out)[0])
                self._latch("workspace", t_s, f"{self.link_body_names[k]} at {np.round(p[k], 3).tolist()} m is outside the box "
                                               f"{list(c.workspace_min_m)}-{list(c.workspace_max_m)}")
        if self._capsules:
            g = self._capsule_geoms
            z = self._lowest_z(data, g)
            below = z < self._floor_limit
            if below.any():
                k = int(np.flatnonzero(below)[0])
                self._latch("floor", t_s, f"{self.link_body_names[self._capsules[k][0]]} reaches {z[k]:.3f} m, below the floor "
                                          f"at {c.floor_z_m} m")
        for g1, g2 in self._pairs:
            d = self._distance(data, g1, g2, 0.01)
            if d < -c.penetration_m:
                self._latch("self_collision", t_s, f"{self._name(g1)} and {self._name(g2)} overlap by {-d * 1e3:.1f} mm")
                break
        for _, g in self._capsules:
            for prop in self._props:
                d = self._distance(data, g, prop, 0.01)
                if d < -c.penetration_m:
                    self._latch("prop_collision", t_s, f"{self._name(g)} is {-d * 1e3:.1f} mm inside {self._name(prop)}")
                    return

    def _flag(self, check: str, t_s: float, bad: np.ndarray, values: np.ndarray, unit: str) -> None:
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            self._latch(check, t_s, f"joint {j + 1} ({self.robot.joints[j].name}) at {float(values[j]):.4g} {unit}")

    def _lowest_z(self, data: mujoco.MjData, g: np.ndarray) -> np.ndarray:
        """Lowest point (world z, m) of each capsule geom ``g``: its centre less the half-length
        along its axis' vertical component, less its radius."""
        return data.geom_xpos[g, 2] - np.abs(data.geom_xmat[g, 8]) * self.model.geom_size[g, 1] - self.model.geom_size[g, 0]

    def _name(self, g: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"

    def _latch(self, check: str, t_s: float, detail: str) -> None:
        self.counts[check] += 1
        if self.stop is None and self.config.stop:
            self.stop = SafetyViolation(check, float(t_s), detail)

    def as_dict(self) -> dict[str, Any]:
        return {"counts": dict(self.counts), "measured_checks": self.checks_run,
                "stop": None if self.stop is None else self.stop.as_dict()}
