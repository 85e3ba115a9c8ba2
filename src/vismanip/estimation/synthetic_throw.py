"""Synthetic monocular throws: true flight, camera path and pixel measurements.

For tests and benchmarks of the trajectory estimators and the Cramér-Rao bound. The default
geometry is a ball thrown nearly straight at an in-hand camera, the hard case of the lecture's
catcher (lecture 000, "3D Monocular Robotic Ball Catching"), with which the bound comes out at
about 39 cm 0.3 s before arrival for a camera that only rotates, about 3 cm when it also
translates sideways at 0.5 m/s, and 2-6 mm at 0.1 s (0.5 px centroid noise at 60 Hz): launch
at (3.5, 0, 1.3) m, arrival at (0.55, 0, 0.55) m after 0.9 s (a tennis ball, k = 0.02 1/m), a
640x480 camera with a 60 deg vertical field of view (fx = 415.7 px) whose centre starts 0.25 m
from the arrival point, 30 deg below the horizontal on the thrower's side, always looking at
the ball (orientation from ``look_at``), optionally translating sideways (along world y) at
``side_speed_mps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_positive, check_vector
from ..spatial import look_at_R, make_T
from .ballistics import BallisticModel
from .flight_sensitivity import propagate_with_sensitivity
from .observations import RayObservations

__all__ = ["MonocularThrowConfig", "SyntheticThrow", "launch_velocity", "simulate_monocular_throw"]


@dataclass(frozen=True)
class MonocularThrowConfig:
    """Geometry of a synthetic throw seen by one moving camera.

    Parameters
    ----------
    launch_m, arrival_m : (3,) world launch and arrival points, m.
    flight_time_s : launch-to-arrival time, s.
    drag_k : true drag constant, 1/m.
    gravity : (3,) world gravity, m/s^2.
    camera_offset_m : (3,) camera centre at t = 0 relative to the arrival point, m.
    side_speed_mps : camera translation speed along world y, m/s (0: the camera only rotates).
    rate_hz : frame rate, Hz; frames at ``k / rate_hz`` for ``0 <= t < flight_time_s``.
    width, height, fovy_deg : image size (px) and vertical field of view (deg).
    ball_radius_m : ball radius, m (tennis ball 0.0335 m).
    """

    launch_m: tuple[float, float, float] = (3.5, 0.0, 1.3)
    arrival_m: tuple[float, float, float] = (0.55, 0.0, 0.55)
    flight_time_s: float = 0.9
    drag_k: float = 0.02
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    camera_offset_m: tuple[float, float, float] = (
        -0.25 * math.cos(math.radians(30.0)), 0.0, -0.25 * math.sin(math.radians(30.0)),
    )
    side_speed_mps: float = 0.0
    rate_hz: float = 60.0
    width: int = 640
    height: int = 480
    fovy_deg: float = 60.0
    ball_radius_m: float = 0.0335

    def __post_init__(self) -> None:
        for name in ("launch_m", "arrival_m", "gravity", "camera_offset_m"):
            check_vector(f"MonocularThrowConfig.{name}", getattr(self, name), 3)
        for name in ("flight_time_s", "rate_hz", "ball_radius_m"):
            check_positive(f"MonocularThrowConfig.{name}", getattr(self, name))


@dataclass(frozen=True)
class SyntheticThrow:
    """A simulated throw (noiseless measurements).

    Attributes
    ----------
    p0, v0 : (3,) true launch position (m) and velocity (m/s) at t = 0.
    model : true flight model.
    t_arrival_s : arrival time, s.
    p_arrival : (3,) true arrival point, m.
    t_s : (N,) frame times, s.
    p_true : (N, 3) true ball centres, world, m.
    T_world_cam : (N, 4, 4) camera poses.
    camera : intrinsics.
    uv : (N, 2) projected ball centres, px.
    radius_px : (N,) image radii ``f R / sqrt(d^2 - R^2)``, px.
    ball_radius_m : ball radius, m.
    """

    p0: np.ndarray
    v0: np.ndarray
    model: BallisticModel
    t_arrival_s: float
    p_arrival: np.ndarray
    t_s: np.ndarray
    p_true: np.ndarray
    T_world_cam: np.ndarray
    camera: PinholeCamera
    uv: np.ndarray
    radius_px: np.ndarray
    ball_radius_m: float

    def rays(
        self,
        rng: np.random.Generator | None = None,
        sigma_px: float = 0.5,
        *,
        sigma_radius_px: float | None = None,
        until_s: float | None = None,
    ) -> RayObservations:
        """Ray observations with Gaussian pixel noise (``rng`` None: noiseless, noise model kept).

        Parameters
        ----------
        rng : random generator for the noise; None for exact measurements.
        sigma_px : centroid noise per axis, px (also the ``sigma_xy`` given to the estimator).
        sigma_radius_px : noise of the apparent radius, px; None leaves the radius out.
        until_s : keep frames captured at or before this time, s.
        """
        keep = np.ones(len(self.t_s), dtype=bool) if until_s is None else self.t_s <= until_s + 1e-12
        uv = self.uv[keep].copy()
        r = self.radius_px[keep].copy()
        if rng is not None:
            uv += rng.normal(0.0, sigma_px, uv.shape)
            if sigma_radius_px is not None:
                r += rng.normal(0.0, sigma_radius_px, r.shape)
        return RayObservations.from_pixels(
            self.t_s[keep], uv, self.camera, self.T_world_cam[keep], sigma_px,
            r if sigma_radius_px is not None else None, sigma_radius_px,
        )


def launch_velocity(
    model: BallisticModel, p_launch: np.ndarray, p_arrival: np.ndarray, flight_time_s: float, *, tol_m: float = 1e-10
) -> np.ndarray:
    """Launch velocity (3,) m/s reaching ``p_arrival`` after ``flight_time_s`` (Newton shooting
    from the drag-free solution, with the analytic Jacobian ``dp(T)/dv0``)."""
    p_l = np.asarray(p_launch, dtype=float)
    p_a = np.asarray(p_arrival, dtype=float)
    g = np.asarray(model.gravity, dtype=float)
    T = float(flight_time_s)
    v = (p_a - p_l - 0.5 * g * T**2) / T
    for _ in range(30):
        fs = propagate_with_sensitivity(p_l, v, model.drag_k, g, np.array([T]), 0.0, step_s=1e-3, need_k=False)
        miss = fs.p[0] - p_a
        if np.linalg.norm(miss) < tol_m:
            break
        v = v - np.linalg.solve(fs.dp[0][:, 3:6], miss)
    return v


def simulate_monocular_throw(config: MonocularThrowConfig | None = None) -> SyntheticThrow:
    """Simulate the throw and the camera of ``config`` (see module doc); measurements noiseless."""
    cfg = MonocularThrowConfig() if config is None else config
    model = BallisticModel(drag_k=cfg.drag_k, gravity=tuple(cfg.gravity), max_step_s=1e-3)
    p0 = np.asarray(cfg.launch_m, dtype=float)
    arrival = np.asarray(cfg.arrival_m, dtype=float)
    v0 = launch_velocity(model, p0, arrival, cfg.flight_time_s)
    n = int(math.ceil(cfg.flight_time_s * cfg.rate_hz - 1e-9))
    t = np.arange(n) / cfg.rate_hz
    P = model.positions(p0, v0, t)
    p_arr = model.positions(p0, v0, np.array([cfg.flight_time_s]))[0]
    camera = PinholeCamera.from_fovy(cfg.width, cfg.height, cfg.fovy_deg)
    c0 = arrival + np.asarray(cfg.camera_offset_m, dtype=float)
    T = np.empty((n, 4, 4))
    for i, (ti, p) in enumerate(zip(t, P)):
        c = c0 + np.array([0.0, cfg.side_speed_mps * ti, 0.0])
        T[i] = make_T(look_at_R(c, p), c)
    q = np.einsum("nji,nj->ni", T[:, :3, :3], P - T[:, :3, 3])
    uv = camera.project(q)
    d = np.linalg.norm(P - T[:, :3, 3], axis=1)
    f = 0.5 * (camera.fx + camera.fy)
    radius_px = f * cfg.ball_radius_m / np.sqrt(d**2 - cfg.ball_radius_m**2)
    return SyntheticThrow(
        p0=p0,
        v0=v0,
        model=model,
        t_arrival_s=float(cfg.flight_time_s),
        p_arrival=p_arr,
        t_s=t,
        p_true=P,
        T_world_cam=T,
        camera=camera,
        uv=uv,
        radius_px=radius_px,
        ball_radius_m=cfg.ball_radius_m,
    )
