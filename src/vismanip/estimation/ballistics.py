"""Point-mass flight of a ball under gravity and quadratic air drag.

Model (lecture 000, "Trajectory estimation"; drag as in FACTS.md)::

    p_dot = v
    v_dot = g - k |v| v,     k = rho Cd A / (2 m)   [1/m]

With ``k = 0`` it is the drag-free parabola ``p = p0 + v0 t + g t^2 / 2``, evaluated in
closed form. With drag there is no closed form; :meth:`BallisticModel.propagate` integrates
with classical fourth-order Runge-Kutta at a fixed maximum step (5 ms by default, error far
below a micrometre over a 1.5 s flight, checked in the tests against SciPy's solve_ivp).

``integrator="semi-implicit-euler"`` instead reproduces a physics engine's discrete flight
step for step (``v += a(v) dt; p += v dt``, the drag evaluated at the step's start velocity, as
MuJoCo's Euler and implicit-fast integrators do for a free body with an applied force). The
lab's thrower uses it so that a throw reaches its arrival point in the *simulated* world; the
continuous model differs from it by ``g T dt / 2`` (about 5 mm over 1 s at 1 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config import compiled_kernels

__all__ = ["drag_constant", "BallisticModel", "STANDARD_GRAVITY"]

STANDARD_GRAVITY = np.array([0.0, 0.0, -9.81])


def drag_constant(radius_m: float, mass_kg: float, drag_coefficient: float, air_density: float) -> float:
    """Drag constant ``k = rho Cd A / (2 m)`` (1/m) of a sphere, ``A = pi r^2``.

    The drag force is ``F = -1/2 rho Cd A |v| v``, so the deceleration is ``k |v| v``.

    A ping-pong ball (40 mm, 2.7 g, Cd 0.45) in air of 1.2 kg/m^3:

    >>> round(drag_constant(0.02, 0.0027, 0.45, 1.2), 4)
    0.1257
    """
    if radius_m <= 0 or mass_kg <= 0:
        raise ValueError(f"drag_constant: radius_m and mass_kg must be > 0, got {radius_m!r}, {mass_kg!r}")
    if drag_coefficient < 0 or air_density < 0:
        raise ValueError(
            f"drag_constant: drag_coefficient and air_density must be >= 0, got {drag_coefficient!r}, {air_density!r}"
        )
    area = math.pi * radius_m**2
    return air_density * drag_coefficient * area / (2.0 * mass_kg)


def _kernels():
    """The Numba kernels (None where Numba is missing, or switched off: the numpy code runs)."""
    return compiled_kernels(f"{__package__}._ballistic_kernels", USE_KERNELS)


USE_KERNELS = True  # False: the numpy reference loops (the kernels' tests compare the two)


@dataclass(frozen=True)
class BallisticModel:
    """Ballistic flight model with quadratic drag.

    Parameters
    ----------
    drag_k : drag constant k (1/m); 0 for the drag-free parabola.
    gravity : (3,) gravity in the world frame, m/s^2.
    max_step_s : largest Runge-Kutta step, s (the fixed step of the Euler integrator).
    integrator : "rk4" (the continuous model) or "semi-implicit-euler" (a simulator's step).
    """

    drag_k: float = 0.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    max_step_s: float = 5e-3
    integrator: str = "rk4"
    _g: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.drag_k < 0:
            raise ValueError(f"BallisticModel.drag_k: expected >= 0 (1/m), got {self.drag_k!r}")
        if self.max_step_s <= 0:
            raise ValueError(f"BallisticModel.max_step_s: expected > 0 s, got {self.max_step_s!r}")
        if self.integrator not in ("rk4", "semi-implicit-euler"):
            raise ValueError(f"BallisticModel.integrator: expected 'rk4' or 'semi-implicit-euler', got {self.integrator!r}")
        object.__setattr__(self, "_g", np.asarray(self.gravity, dtype=float))

    def acceleration(self, v: np.ndarray) -> np.ndarray:
        """Acceleration (..., 3) for velocities (..., 3), m/s^2."""
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        return self._g - self.drag_k * speed * v

    def _rk4(self, p: np.ndarray, v: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        a1 = self.acceleration(v)
        v2 = v + 0.5 * h * a1
        a2 = self.acceleration(v2)
        v3 = v + 0.5 * h * a2
        a3 = self.acceleration(v3)
        v4 = v + h * a3
        a4 = self.acceleration(v4)
        p_next = p + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v_next = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return p_next, v_next

    def propagate(self, p0: np.ndarray, v0: np.ndarray, times_s: np.ndarray | float, t0_s: float = 0.0):
        """Positions and velocities at ``times_s`` of a ball at (p0, v0) at time ``t0_s``.

        Parameters
        ----------
        p0, v0 : (3,) world position (m) and velocity (m/s) at ``t0_s``.
        times_s : scalar or (N,) query times, s; any order, before ``t0_s`` allowed
            (integrated backwards).

        Returns
        -------
        p, v : (N, 3) each (or (3,) for a scalar time).

        Examples
        --------
        Half a second of flight, without drag (the parabola) and with ``k = 0.1`` 1/m:

        >>> p0, v0 = np.zeros(3), np.array([1.0, 0.0, 2.0])
        >>> p, v = BallisticModel(drag_k=0.0).propagate(p0, v0, 0.5)
        >>> (np.round(p, 4) + 0.0).tolist(), (np.round(v, 4) + 0.0).tolist()
        ([0.5, 0.0, -0.2263], [1.0, 0.0, -2.905])
        >>> p, v = BallisticModel(drag_k=0.1).propagate(p0, v0, 0.5)
        >>> (np.round(p, 4) + 0.0).tolist()
        [0.4818, 0.0, -0.2334]
        """
        p0 = np.asarray(p0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        scalar = np.ndim(times_s) == 0
        ts = np.atleast_1d(np.asarray(times_s, dtype=float)) - t0_s
        P = np.empty((len(ts), 3))
        V = np.empty((len(ts), 3))
        if self.integrator == "semi-implicit-euler":
            return self._propagate_euler(p0, v0, ts, scalar)
        if self.drag_k == 0.0:
            P[:] = p0 + np.outer(ts, v0) + 0.5 * np.outer(ts**2, self._g)
            V[:] = v0 + np.outer(ts, self._g)
        else:
            for sign in (1.0, -1.0):
                idx = np.where(ts >= 0)[0] if sign > 0 else np.where(ts < 0)[0]
                if len(idx) == 0:
                    continue
                order = idx[np.argsort(sign * ts[idx])]
                kern = _kernels()
                if kern is not None:  # the same RK4 in a compiled loop (estimation/_ballistic_kernels.py)
                    Pk, Vk = np.empty((len(order), 3)), np.empty((len(order), 3))
                    kern.rk4_drag(p0, v0, self._g, float(self.drag_k), np.ascontiguousarray(sign * ts[order]), sign,
                                  float(self.max_step_s), Pk, Vk)
                    P[order], V[order] = Pk, Vk
                    continue
                p, v, t = p0.copy(), v0.copy(), 0.0
                for i in order:
                    target = sign * ts[i]
                    remaining = target - t
                    n = max(1, math.ceil(remaining / self.max_step_s - 1e-9)) if remaining > 0 else 0
                    for _ in range(n):
                        p, v = self._rk4(p, v, sign * remaining / n)
                    t = target
                    P[i], V[i] = p, v
        if scalar:
            return P[0], V[0]
        return P, V

    def _propagate_euler(self, p0, v0, ts, scalar):
        h = self.max_step_s
        if np.any(ts < -1e-12):
            raise ValueError("BallisticModel: the semi-implicit Euler integrator only runs forward in time")
        steps = np.rint(ts / h).astype(int)
        if np.any(np.abs(steps * h - ts) > 1e-9):
            raise ValueError(f"BallisticModel: with the Euler integrator query times must be multiples of {h} s")
        P = np.empty((len(ts), 3))
        V = np.empty((len(ts), 3))
        order = np.argsort(steps)
        p, v, k = p0.copy(), v0.copy(), 0
        for i in order:
            while k < steps[i]:
                v = v + h * self.acceleration(v)
                p = p + h * v
                k += 1
            P[i], V[i] = p, v
        if scalar:
            return P[0], V[0]
        return P, V

    def positions(self, p0: np.ndarray, v0: np.ndarray, times_s: np.ndarray, t0_s: float = 0.0) -> np.ndarray:
        """Positions (N, 3) only; see :meth:`propagate`."""
        return self.propagate(p0, v0, times_s, t0_s)[0]

    def time_to_plane(
        self, p0: np.ndarray, v0: np.ndarray, point: np.ndarray, normal: np.ndarray, horizon_s: float = 3.0
    ) -> float | None:
        """First time (s, from the state's time) at which the ball crosses the plane through
        ``point`` with ``normal`` moving against the normal, or None within ``horizon_s``."""
        normal = np.asarray(normal, dtype=float)
        ts = np.arange(0.0, horizon_s, 0.005)
        P = self.positions(p0, v0, ts)
        s = (P - point) @ normal
        crossing = np.where((s[:-1] > 0) & (s[1:] <= 0))[0]
        if len(crossing) == 0:
            return None
        i = crossing[0]
        return float(ts[i] + (ts[i + 1] - ts[i]) * s[i] / (s[i] - s[i + 1]))
