"""Partitioned visual servoing of the monocular ball catcher.

Reference: lecture "Vision for Robotic Manipulation" (papers/000), section "3D Monocular
Robotic Ball Catching" (Lippiello & Ruggiero, ICRA 2012), slides 13/54-15/54 and 18/54.

The camera frame is taken coincident with the hand frame (slide 13: "without loss of
generality"); the rotational components of the camera motion keep the ball in view
(:func:`rotational_law`, slide 14), the positional components bring the camera to the
interception point (:func:`translational_law`, slide 15): the "partitioned approach". The law
is resolved-velocity image-based: it returns a camera twist, the joint-level controller does
the rest (see :mod:`vismanip.robot.redundancy`). The image point is a
:class:`~vismanip.features.point.PointFeature`, which owns the error and the interaction
matrix the law uses.

Notation (slide 13), all in the camera frame ``cam`` (optical, x right, y down, z forward):
``s = [X, Y]^T`` normalised image coordinates of the ball centroid; ``p_o = z [X, Y, 1]^T`` the
ball's position relative to the camera, m; ``pdot_o`` the ball's absolute velocity expressed
in ``cam``, m/s; ``v_c = [pdot_c; omega_c]`` the camera's absolute twist expressed in ``cam``.
Units: normalised image coordinates (dimensionless), m, m/s, rad/s; ``k_o`` and ``K_p`` in 1/s,
``e_b1..e_b3`` in normalised image units (1 unit = ``fx`` pixels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import check_nonnegative, check_positive, check_vector
from ..errors import ConfigError
from ..features.point import PointFeature
from ..spatial import skew
from ..types import as_vector

__all__ = [
    "PartitionedGains",
    "RotationalCommand",
    "PartitionedCommand",
    "ball_feature",
    "dead_zone",
    "gain_schedule",
    "object_angular_velocity",
    "rotational_law",
    "translational_law",
    "partitioned_twist",
]


@dataclass(frozen=True)
class PartitionedGains:
    """Gains of the partitioned law (slides 14-15/54).

    The lecture gives the shapes, not the values; the defaults are ours, for a 640x480 camera
    with ``fx`` about 415 px: a dead zone of about 2 px, the nominal gain up to about 20 px,
    growing up to about 125 px.

    Parameters
    ----------
    k_o : nominal gain of the rotational law, 1/s (> 0).
    beta_o : growth rate of the gain schedule beyond ``e_b2`` (>= 0; 0 keeps the gain at ``k_o``).
    e_b1 : dead-zone radius of ``tau_eb1``, normalised image units (>= 0).
    e_b2 : error below which the gain is ``k_o``, normalised units (> e_b1).
    e_b3 : error beyond which the gain saturates, normalised units (> e_b2).
    K_p : positional gain, 1/s: a scalar or 3 values (diagonal of ``K_p``, world axes).
    """

    k_o: float = 10.0
    beta_o: float = 1.0
    e_b1: float = 0.005
    e_b2: float = 0.05
    e_b3: float = 0.3
    K_p: float | tuple[float, float, float] = 5.0

    def __post_init__(self) -> None:
        check_positive("PartitionedGains.k_o", self.k_o)
        check_nonnegative("PartitionedGains.beta_o", self.beta_o)
        check_nonnegative("PartitionedGains.e_b1", self.e_b1)
        if not self.e_b2 > self.e_b1:
            raise ConfigError(f"PartitionedGains.e_b2: expected a value > e_b1 = {self.e_b1!r}, got {self.e_b2!r}")
        if not self.e_b3 > self.e_b2:
            raise ConfigError(f"PartitionedGains.e_b3: expected a value > e_b2 = {self.e_b2!r}, got {self.e_b3!r}")
        if np.ndim(self.K_p) == 0:
            check_nonnegative("PartitionedGains.K_p", float(self.K_p))
        else:
            check_vector("PartitionedGains.K_p", self.K_p, 3)
            if min(self.K_p) < 0:
                raise ConfigError(f"PartitionedGains.K_p: expected gains >= 0 (1/s), got {list(self.K_p)!r}")

    @property
    def K_p_matrix(self) -> np.ndarray:
        """``K_p`` as a (3, 3) diagonal matrix, 1/s."""
        return np.diag(np.broadcast_to(np.asarray(self.K_p, dtype=float), (3,)))


def dead_zone(e_s: np.ndarray, e_b1: float) -> np.ndarray:
    """The dead zone ``tau_eb1(e_s)`` (slide 14/54).

    ``0`` for ``|e_s| <= e_b1``, ``(1 - e_b1/|e_s|) e_s`` beyond: continuous, its norm is
    ``|e_s| - e_b1`` (the error's excess over the dead zone), its direction that of ``e_s``.

    Parameters
    ----------
    e_s : (2,) image error, normalised units.
    e_b1 : dead-zone radius, normalised units (>= 0).

    Examples
    --------
    >>> dead_zone([0.003, 0.004], 0.01)  # |e_s| = 0.005: inside
    array([0., 0.])
    >>> np.round(dead_zone([0.03, 0.04], 0.01), 3)  # |e_s| = 0.05: 0.04 left, same direction
    array([0.024, 0.032])
    """
    e = as_vector("e_s", e_s, 2)
    if not e_b1 >= 0:
        raise ValueError(f"e_b1: expected a radius >= 0, got {e_b1!r}")
    n = float(np.linalg.norm(e))
    if n <= e_b1:
        return np.zeros(2)
    return (1.0 - e_b1 / n) * e


def gain_schedule(e_s: np.ndarray, gains: PartitionedGains) -> float:
    """The scalar ``k`` of ``K_so(e_s) = k I_2`` (slide 14/54), 1/s::

        k = k_o                                   for |e_s| <= e_b2
        k = k_o exp(beta_o (|e_s|/e_b2 - 1))      for e_b2 < |e_s| <= e_b3
        k = k_o exp(beta_o (e_b3/e_b2 - 1))       beyond

    Our reading of the extracted slide: its middle branch is printed
    ``k_o e^{beta_o} (|e_s|/e_b2 - 1)``; read literally it drops to 0 at ``|e_s| = e_b2`` (a jump
    from ``k_o``), so we read the bracket as part of the exponent: continuous at ``e_b2``,
    growing with the error, saturated beyond ``e_b3`` (the third branch's value is the same
    expression at ``e_b3``, as printed).

    Examples
    --------
    >>> g = PartitionedGains(k_o=8.0, beta_o=1.0, e_b2=0.05, e_b3=0.2)
    >>> gain_schedule([0.03, 0.0], g), round(gain_schedule([0.1, 0.0], g), 3)
    (8.0, 21.746)
    """
    n = float(np.linalg.norm(as_vector("e_s", e_s, 2)))
    g = gains
    if n <= g.e_b2:
        return g.k_o
    if n <= g.e_b3:
        return g.k_o * math.exp(g.beta_o * (n / g.e_b2 - 1.0))
    return g.k_o * math.exp(g.beta_o * (g.e_b3 / g.e_b2 - 1.0))


def object_angular_velocity(p_o: np.ndarray, pdot_o: np.ndarray) -> np.ndarray:
    """``omega_o = (p_o x pdot_o) / |p_o|^2`` (slide 18/54), rad/s, in ``cam``.

    The angular velocity of the line of sight to the ball: ``pdot_o = omega_o x p_o`` plus a
    component along ``p_o`` (which does not move the image point).

    Parameters
    ----------
    p_o : (3,) ball position relative to the camera, in ``cam``, m (non-zero).
    pdot_o : (3,) ball velocity expressed in ``cam``, m/s.

    Examples
    --------
    A ball 2 m ahead moving sideways at 1 m/s turns the line of sight at 0.5 rad/s:

    >>> object_angular_velocity([0.0, 0.0, 2.0], [1.0, 0.0, 0.0])
    array([0. , 0.5, 0. ])
    """
    p = as_vector("p_o", p_o, 3)
    v = as_vector("pdot_o", pdot_o, 3)
    n2 = float(p @ p)
    if n2 == 0.0:
        raise ValueError("p_o: expected a ball position away from the camera centre, got the zero vector")
    return np.cross(p, v) / n2


def ball_feature(p_o_hat: np.ndarray, s: np.ndarray | None = None) -> PointFeature:
    """The ball's image point as the law uses it: the measured ``s`` (or, with no measurement
    this cycle, the projection of ``p_o_hat``) with the estimated depth ``z_hat = p_o_hat[2]``.

    Parameters
    ----------
    p_o_hat : (3,) estimated ball position relative to the camera, in ``cam``, m (z > 0).
    s : (2,) measured normalised coordinates of the ball, or None.

    Examples
    --------
    >>> f = ball_feature([0.2, -0.1, 2.0])
    >>> f.s, f.Z
    (array([ 0.1 , -0.05]), 2.0)
    """
    p = as_vector("p_o_hat", p_o_hat, 3)
    if not p[2] > 0:
        raise ValueError(f"p_o_hat: expected the ball in front of the camera (z > 0 m), got {p.tolist()}")
    return PointFeature(p[:2] / p[2] if s is None else as_vector("s", s, 2), p[2])


@dataclass(frozen=True)
class RotationalCommand:
    """Output of :func:`rotational_law`.

    Attributes
    ----------
    omega : (3,) camera angular velocity in ``cam``, rad/s.
    e_s : (2,) image error ``s_star - s``, normalised units.
    tau : (2,) ``tau_eb1(e_s)``.
    gain : the scheduled gain ``k`` of ``K_so = k I``, 1/s.
    omega_o : (3,) ``omega_o_hat``, rad/s.
    in_dead_zone : ``|e_s| <= e_b1``.
    """

    omega: np.ndarray
    e_s: np.ndarray
    tau: np.ndarray
    gain: float
    omega_o: np.ndarray
    in_dead_zone: bool


def rotational_law(
    feature: PointFeature,
    p_o_hat: np.ndarray,
    pdot_o_hat: np.ndarray,
    pdot_c: np.ndarray,
    gains: PartitionedGains,
    s_star: np.ndarray | None = None,
    feedforward: bool = True,
) -> RotationalCommand:
    """Rotational part of the partitioned law (slide 14/54)::

        omega_c = L_so^+ [ K_so(e_s) tau_eb1(e_s) - L_sp_hat (pdot_c - pdot_o_hat + S(-p_o_hat) omega_o_hat) ] + omega_o_hat

    with ``L_s = [L_sp  L_so]`` the point's interaction matrix (``feature.interaction_split()``:
    ``L_so`` from the measured ``s``, depth-free; ``L_sp_hat`` at the estimated depth), the
    error ``e_s = s_star - s`` (the lecture's sign: ``-feature.error(s_star)``), and the ball's
    "angular velocity" seen from the camera centre ``omega_o_hat`` (slide 18/54,
    :func:`object_angular_velocity`).

    Our reading of the extracted slide, where its text is garbled: the extraction lost the
    dots, and the bracket holds the ball *velocity* ``pdot_o_hat`` (it is a difference of
    velocities, and the tracking identity below only holds with it). ``s_star = 0`` keeps the
    ball at the principal point. With ``L_so L_so^+ = I_2`` the law gives exactly
    ``sdot = K_so tau_eb1(e_s)`` when the estimates are exact (the module's tests check it),
    hence ``e_s' = -K tau(e_s)``: the error decays until it enters the dead zone
    ``|e_s| <= e_b1``, where the camera stops chasing it.

    Parameters
    ----------
    feature : the ball's image point ``s`` with the estimated depth (:func:`ball_feature`).
    p_o_hat : (3,) estimated ball position relative to the camera, in ``cam``, m (z > 0).
    pdot_o_hat : (3,) estimated ball velocity (absolute, world-fixed reference) expressed in
        ``cam``, m/s.
    pdot_c : (3,) the camera's commanded linear velocity in ``cam`` (the positional part), m/s.
    gains : the law's gains.
    s_star : (2,) desired image position (default the principal point, (0, 0)).
    feedforward : False drops the estimated-motion terms (``pdot_o_hat``, ``omega_o_hat``),
        leaving the plain image-based law that compensates only the camera's own translation
        (for ablations).

    Returns
    -------
    RotationalCommand

    Examples
    --------
    A static ball right of and below the centre, a still camera: the camera turns toward it
    (``+omega_y`` moves image points toward -x, ``-omega_x`` toward -y):

    >>> p_o = np.array([0.08, 0.04, 2.0])
    >>> cmd = rotational_law(ball_feature(p_o), p_o, np.zeros(3), np.zeros(3), PartitionedGains(k_o=8.0))
    >>> np.round(cmd.omega, 3), cmd.e_s
    (array([-0.142,  0.284,  0.   ]), array([-0.04, -0.02]))
    """
    p = as_vector("p_o_hat", p_o_hat, 3)
    if not p[2] > 0:
        raise ValueError(f"p_o_hat: expected the ball in front of the camera (z > 0 m), got {p.tolist()}")
    v_o = as_vector("pdot_o_hat", pdot_o_hat, 3)
    v_c = as_vector("pdot_c", pdot_c, 3)
    s_d = np.zeros(2) if s_star is None else as_vector("s_star", s_star, 2)
    e_s = -feature.error(s_d)  # the lecture's e_s = s_star - s
    L_sp_hat, L_so = feature.interaction_split()
    tau = dead_zone(e_s, gains.e_b1)
    k = gain_schedule(e_s, gains)
    if feedforward:
        omega_o = object_angular_velocity(p, v_o)
        rel = v_c - v_o + skew(-p) @ omega_o
    else:
        omega_o = np.zeros(3)
        rel = v_c
    omega = np.linalg.pinv(L_so) @ (k * tau - L_sp_hat @ rel) + omega_o
    return RotationalCommand(
        omega=omega, e_s=e_s, tau=tau, gain=k, omega_o=omega_o, in_dead_zone=bool(np.linalg.norm(e_s) <= gains.e_b1)
    )


def translational_law(
    R_world_cam: np.ndarray,
    p_c: np.ndarray,
    p_c_d: np.ndarray,
    pdot_c_d: np.ndarray,
    gains: PartitionedGains,
) -> tuple[np.ndarray, np.ndarray]:
    """Positional part of the partitioned law (slide 15/54)::

        pdot_c = R_c^T (pdot_c_d + K_p e_p),   e_p = p_c_d - p_c

    with the desired camera position ``p_c_d`` and velocity ``pdot_c_d`` in the world (or base)
    frame from a fifth-order polynomial (:mod:`vismanip.planning.polynomial`) and
    ``R_c = R_world_cam``.

    Parameters
    ----------
    R_world_cam : (3, 3) camera orientation ``R_c`` in the world (or base) frame.
    p_c : (3,) current camera position, world, m.
    p_c_d : (3,) desired camera position (the quintic's), world, m.
    pdot_c_d : (3,) desired camera velocity, world, m/s.
    gains : ``K_p`` is used.

    Returns
    -------
    pdot_c : (3,) commanded camera linear velocity in ``cam``, m/s.
    e_p : (3,) position error ``p_c_d - p_c`` in the world, m.

    Examples
    --------
    >>> pdot_c, e_p = translational_law(np.eye(3), np.zeros(3), [0.1, 0.0, 0.0], [0.0, 0.2, 0.0], PartitionedGains(K_p=4.0))
    >>> np.round(pdot_c, 3), e_p
    (array([0.4, 0.2, 0. ]), array([0.1, 0. , 0. ]))
    """
    R = np.asarray(R_world_cam, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"R_world_cam: expected shape (3, 3), got {R.shape}")
    e_p = as_vector("p_c_d", p_c_d, 3) - as_vector("p_c", p_c, 3)
    pdot_c = R.T @ (as_vector("pdot_c_d", pdot_c_d, 3) + gains.K_p_matrix @ e_p)
    return pdot_c, e_p


@dataclass(frozen=True)
class PartitionedCommand:
    """Output of :func:`partitioned_twist`.

    Attributes
    ----------
    v_c : (6,) camera twist ``(pdot_c, omega_c)`` in ``cam``, m/s and rad/s.
    e_p : (3,) positional error ``p_c_d - p_c``, world, m.
    rotational : the rotational part's details.
    """

    v_c: np.ndarray
    e_p: np.ndarray
    rotational: RotationalCommand


def partitioned_twist(
    T_world_cam: np.ndarray,
    p_c_d: np.ndarray,
    pdot_c_d: np.ndarray,
    p_ball_hat: np.ndarray,
    pdot_ball_hat: np.ndarray,
    gains: PartitionedGains,
    s: np.ndarray | None = None,
    s_star: np.ndarray | None = None,
    feedforward: bool = True,
) -> PartitionedCommand:
    """The whole partitioned law (slides 14-15/54) from world-frame quantities.

    Parameters
    ----------
    T_world_cam : (4, 4) current camera pose (from the arm's kinematics and ``T_ee_cam``).
    p_c_d, pdot_c_d : (3,) desired camera position (m) and velocity (m/s), world.
    p_ball_hat, pdot_ball_hat : (3,) estimated ball position (m) and velocity (m/s), world.
    gains : the law's gains.
    s : (2,) measured normalised coordinates of the ball; None to use the projection of the
        estimated position (no measurement this cycle); see :func:`ball_feature`.
    s_star, feedforward : as in :func:`rotational_law`.

    Returns
    -------
    PartitionedCommand
    """
    T = np.asarray(T_world_cam, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_world_cam: expected shape (4, 4), got {T.shape}")
    R, c = T[:3, :3], T[:3, 3]
    pdot_c, e_p = translational_law(R, c, p_c_d, pdot_c_d, gains)
    p_o = R.T @ (as_vector("p_ball_hat", p_ball_hat, 3) - c)
    pdot_o = R.T @ as_vector("pdot_ball_hat", pdot_ball_hat, 3)
    rot = rotational_law(ball_feature(p_o, s), p_o, pdot_o, pdot_c, gains, s_star=s_star, feedforward=feedforward)
    return PartitionedCommand(v_c=np.concatenate([pdot_c, rot.omega]), e_p=e_p, rotational=rot)
