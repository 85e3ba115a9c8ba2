"""Fifth-order (quintic) polynomial trajectories in R^d, re-plannable on line.

Reference: lecture "Vision for Robotic Manipulation" (papers/000), "3D Monocular Robotic Ball
Catching", slide 15/54: "Fifth-order polynomial vector to compute the desired trajectory for
the camera on-line in the 3D Cartesian space". The lecture does not give the boundary
conditions; we use the standard ones (Siciliano, Sciavicco, Villani, Oriolo, *Robotics:
Modelling, Planning and Control*, Springer 2009, Sec. 4.2.1, eq. 4.9 ff.): position, velocity
and acceleration at both ends, which makes the polynomial unique:

    p(tau) = a0 + a1 tau + a2 tau^2 + a3 tau^3 + a4 tau^4 + a5 tau^5,   tau = t - t0 in [0, T]

    a0 = p0,  a1 = v0,  a2 = a0_acc / 2,
    [a3, a4, a5] solve  [[T^3,   T^4,    T^5],      [p1 - (p0 + v0 T + a0_acc T^2 / 2)]
                         [3T^2,  4T^3,   5T^4],  =  [v1 - (v0 + a0_acc T)]
                         [6T,    12T^2,  20T^3]]    [a1_acc - a0_acc]

Re-planning (the lecture's "on-line", as the catch-point estimate improves): a new quintic
starts at the *current* time from the old trajectory's position, velocity and acceleration
there (:meth:`Quintic.replanned`), so the reference stays C^2 across the switch whatever the
new goal.

Beyond ``t0 + T`` the trajectory continues at the final velocity with zero acceleration
(``p1 + v1 (t - t0 - T)``); before ``t0`` it holds the initial state's position (a reference
that is queried early should not extrapolate backwards). Units: SI (m, m/s, m/s^2 for a
Cartesian path; any consistent unit otherwise), times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..types import as_vector

__all__ = ["Quintic", "quintic"]


@dataclass(frozen=True)
class Quintic:
    """A quintic polynomial vector ``p(t)`` on ``[t0, t0 + T]``.

    Attributes
    ----------
    t0 : start time, s.
    T : duration, s (> 0).
    coeffs : (6, d) coefficients ``a0 .. a5`` of ``tau = t - t0`` (row k multiplies tau^k).
    """

    t0: float
    T: float
    coeffs: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.coeffs, dtype=float)
        if c.ndim != 2 or c.shape[0] != 6:
            raise ValueError(f"Quintic.coeffs: expected shape (6, d), got {c.shape}")
        if not (np.isfinite(self.T) and self.T > 0):
            raise ValueError(f"Quintic.T: expected a duration > 0 s, got {self.T!r}")
        object.__setattr__(self, "coeffs", c)

    @property
    def dim(self) -> int:
        return int(self.coeffs.shape[1])

    @property
    def t_end(self) -> float:
        return self.t0 + self.T

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (each (d,)) at time ``t`` (s)."""
        c = self.coeffs
        if t >= self.t_end:
            p1, v1, _ = self._eval_tau(self.T)
            return p1 + v1 * (t - self.t_end), v1, np.zeros(self.dim)
        if t < self.t0:
            return c[0].copy(), np.zeros(self.dim), np.zeros(self.dim)
        return self._eval_tau(float(t) - self.t0)

    def _eval_tau(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.coeffs
        tp = tau ** np.arange(6)
        p = tp @ c
        v = (np.arange(1, 6) * tp[:5]) @ c[1:]
        a = (np.array([2.0, 6.0, 12.0, 20.0]) * tp[:4]) @ c[2:]
        return p, v, a

    def replanned(
        self, t: float, p1: np.ndarray, T: float, v1: np.ndarray | None = None, a1: np.ndarray | None = None
    ) -> Quintic:
        """A new quintic from this one's state at ``t`` to the new goal, reached at ``t + T``.

        Parameters
        ----------
        t : switch time, s (the current time).
        p1, v1, a1 : (d,) new final position, velocity, acceleration (default zero v1, a1).
        T : new duration from ``t``, s (> 0).
        """
        p, v, a = self.evaluate(t)
        return quintic(p, p1, T, v0=v, v1=v1, a0=a, a1=a1, t0=t)


def quintic(
    p0: np.ndarray,
    p1: np.ndarray,
    T: float,
    v0: np.ndarray | None = None,
    v1: np.ndarray | None = None,
    a0: np.ndarray | None = None,
    a1: np.ndarray | None = None,
    t0: float = 0.0,
) -> Quintic:
    """The quintic with the given boundary conditions (Siciliano et al. 2009, Sec. 4.2.1).

    Parameters
    ----------
    p0, p1 : (d,) initial and final positions (every vector has p0's length d).
    T : duration, s (> 0).
    v0, v1 : (d,) initial and final velocities (default zero).
    a0, a1 : (d,) initial and final accelerations (default zero).
    t0 : start time, s.

    Returns
    -------
    Quintic

    Examples
    --------
    Rest to rest over 1 m in 2 s: halfway at mid-time, with the peak speed 15/8 of the mean.

    >>> q = quintic([0.0], [1.0], 2.0)
    >>> p, v, a = q.evaluate(1.0)
    >>> [round(float(x[0]), 9) + 0.0 for x in (p, v, a)]
    [0.5, 0.9375, 0.0]
    >>> [round(float(x[0]), 9) + 0.0 for x in q.evaluate(q.t_end)]
    [1.0, 0.0, 0.0]
    """
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"quintic: expected a duration T > 0 s, got {T!r}")
    # every vector has p0's length d (a scalar is a vector of length 1)
    p0 = as_vector("p0", np.atleast_1d(np.asarray(p0, dtype=float)))
    d = p0.shape[0]
    p1 = as_vector("p1", np.atleast_1d(np.asarray(p1, dtype=float)), d)
    z = np.zeros(d)
    v0 = z if v0 is None else as_vector("v0", np.atleast_1d(np.asarray(v0, dtype=float)), d)
    v1 = z if v1 is None else as_vector("v1", np.atleast_1d(np.asarray(v1, dtype=float)), d)
    a0 = z if a0 is None else as_vector("a0", np.atleast_1d(np.asarray(a0, dtype=float)), d)
    a1 = z if a1 is None else as_vector("a1", np.atleast_1d(np.asarray(a1, dtype=float)), d)
    T = float(T)
    M = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    rhs = np.vstack([p1 - (p0 + v0 * T + 0.5 * a0 * T * T), v1 - (v0 + a0 * T), a1 - a0])
    a345 = np.linalg.solve(M, rhs)
    coeffs = np.vstack([p0, v0, 0.5 * a0, a345])
    return Quintic(t0=float(t0), T=T, coeffs=coeffs)
