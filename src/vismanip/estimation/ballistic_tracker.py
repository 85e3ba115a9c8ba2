"""Frame-by-frame trajectory estimation: linear start, then warm-started refinement.

Lecture 000, slide 17/54: the linear estimate is "employed as a starting point for a non-linear
estimation algorithm, that continuously refines the current estimation using new available
ball observations". :class:`IncrementalBallisticEstimator` keeps the rays seen so far; the
first time enough of them are there it runs the linear estimate and the refinement
(:func:`~vismanip.estimation.ballistic_fit.fit_rays`); afterwards every new frame re-runs only
the refinement, started from the previous solution (warm start), so that an update costs a few
Levenberg-Marquardt iterations. If a refinement fails (or, with known noise, ends with an
implausible chi-square), it is restarted from the linear estimate. While the baseline is too
short for the linear estimate (its solution hugs the camera centres or lies behind them) the
estimate stays unsuccessful, with the reason, and the next frame tries again.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace

import numpy as np

from ..camera.pinhole import PinholeCamera
from .ballistic_fit import BallisticEstimate, BallisticFitConfig, fit_rays, refine_rays
from .ballistics import BallisticModel
from .observations import RayObservations

__all__ = ["IncrementalBallisticEstimator"]

log = logging.getLogger(__name__)


class IncrementalBallisticEstimator:
    """Accumulates ray observations as frames arrive and refines the trajectory estimate.

    Parameters
    ----------
    model : gravity and drag constant (fixed, or the start of k when ``config.fit_drag``).
    config : fit settings (ball radius for the apparent-radius residuals, drag fitting, ...).
    min_observations : frames needed before the first estimate (>= 3).
    update_max_nfev : residual evaluations of a warm-started update (2: one Levenberg-Marquardt
        step per frame; the iteration continues at the next frame). The first fit and restarts
        use ``config.max_nfev``.
    chi2_restart : when the noise is known and a warm-started refinement ends with a reduced
        chi-square above this, the fit is also restarted from the linear estimate and the better
        of the two kept (a warm start can sit in a wrong minimum found from few frames).

    Attributes
    ----------
    estimate : the latest :class:`BallisticEstimate` (None before the first one).
    last_update_s : wall-clock time of the last :meth:`add` that ran an update, s.
    """

    def __init__(
        self,
        model: BallisticModel | None = None,
        config: BallisticFitConfig | None = None,
        *,
        min_observations: int = 8,
        chi2_restart: float = 9.0,
        update_max_nfev: int = 2,
    ) -> None:
        if not isinstance(min_observations, int) or min_observations < 3:
            raise ValueError(f"min_observations: expected an integer >= 3, got {min_observations!r}")
        self.model = BallisticModel() if model is None else model
        self.config = BallisticFitConfig() if config is None else config
        self.min_observations = min_observations
        self.chi2_restart = float(chi2_restart)
        if not isinstance(update_max_nfev, int) or update_max_nfev < 2:
            raise ValueError(f"update_max_nfev: expected an integer >= 2, got {update_max_nfev!r}")
        self.update_max_nfev = update_max_nfev
        self._update_config = replace(self.config, max_nfev=min(self.config.max_nfev, update_max_nfev))
        self.reset()

    def reset(self) -> None:
        """Forget all observations and the estimate."""
        self._t: list[float] = []
        self._c: list[np.ndarray] = []
        self._d: list[np.ndarray] = []
        self._sigma: list[float] = []
        self._R: list[np.ndarray] = []
        self._alpha: list[float] = []
        self._sigma_alpha: list[float] = []
        self._with_R: bool | None = None
        self._with_sigma: bool | None = None
        self.estimate: BallisticEstimate | None = None
        self.last_update_s = 0.0

    def __len__(self) -> int:
        return len(self._t)

    @property
    def observations(self) -> RayObservations:
        """All rays so far."""
        n = len(self._t)
        alpha = np.array(self._alpha) if n else np.zeros(0)
        has_alpha = bool(np.any(~np.isnan(alpha)))
        return RayObservations(
            t_s=np.array(self._t),
            origins=np.array(self._c).reshape(n, 3),
            directions=np.array(self._d).reshape(n, 3),
            sigma_xy=np.array(self._sigma) if self._with_sigma else None,
            R_world_cam=np.array(self._R).reshape(n, 3, 3) if self._with_R else None,
            angular_radius_rad=alpha if has_alpha else None,
            sigma_angular_radius_rad=np.array(self._sigma_alpha) if has_alpha else None,
        )

    def add(
        self,
        t_s: float,
        origin: np.ndarray,
        direction: np.ndarray,
        *,
        sigma_xy: float | None = None,
        R_world_cam: np.ndarray | None = None,
        angular_radius_rad: float | None = None,
        sigma_angular_radius_rad: float | None = None,
        update: bool = True,
    ) -> BallisticEstimate | None:
        """Add one ray and (with ``update``) refine the estimate.

        Parameters
        ----------
        t_s : capture time, s (any order; the reference time stays the first one's).
        origin : (3,) camera centre, world, m.
        direction : (3,) ray direction, world.
        sigma_xy : noise of the normalised image coordinates (px / focal length); all frames
            give it or none does.
        R_world_cam : (3, 3) camera orientation; all frames give it or none does.
        angular_radius_rad, sigma_angular_radius_rad : apparent radius (rad) and its noise, or None.
        update : refine now (False: only store, e.g. to batch several frames).

        Returns
        -------
        The current estimate (None while there are fewer than ``min_observations`` frames).
        """
        with_R = R_world_cam is not None
        with_sigma = sigma_xy is not None
        if self._with_R is not None and with_R != self._with_R:
            raise ValueError(f"add: R_world_cam must be given for every frame or none (first frame: {self._with_R}, now: {with_R})")
        if self._with_sigma is not None and with_sigma != self._with_sigma:
            raise ValueError(f"add: sigma_xy must be given for every frame or none (first frame: {self._with_sigma}, now: {with_sigma})")
        has_alpha = angular_radius_rad is not None and not math.isnan(angular_radius_rad)
        if has_alpha and sigma_angular_radius_rad is None:
            raise ValueError("add: sigma_angular_radius_rad is required with angular_radius_rad")
        origin = np.asarray(origin, dtype=float).reshape(3)
        direction = np.asarray(direction, dtype=float).reshape(3)
        if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(direction)) and np.linalg.norm(direction) > 0):
            raise ValueError(f"add: expected a finite origin and a non-zero finite direction, got {origin.tolist()}, {direction.tolist()}")
        self._with_R, self._with_sigma = with_R, with_sigma
        self._t.append(float(t_s))
        self._c.append(origin)
        self._d.append(direction)
        self._sigma.append(float(sigma_xy) if with_sigma else 1.0)
        if with_R:
            self._R.append(np.asarray(R_world_cam, dtype=float).reshape(3, 3))
        self._alpha.append(float(angular_radius_rad) if has_alpha else float("nan"))
        self._sigma_alpha.append(float(sigma_angular_radius_rad) if has_alpha else 1.0)
        if update:
            return self.update()
        return self.estimate

    def add_pixel(
        self,
        t_s: float,
        uv: np.ndarray,
        camera: PinholeCamera,
        T_world_cam: np.ndarray,
        sigma_px: float,
        *,
        radius_px: float | None = None,
        sigma_radius_px: float | None = None,
        update: bool = True,
    ) -> BallisticEstimate | None:
        """Add a detected centroid ``uv`` (px) seen by ``camera`` at pose ``T_world_cam`` (4, 4);
        ``sigma_px`` its noise per axis (px); optional apparent radius (px) with its noise."""
        obs = RayObservations.from_pixels(
            np.array([t_s]), np.asarray(uv, dtype=float).reshape(1, 2), camera,
            np.asarray(T_world_cam, dtype=float).reshape(4, 4), sigma_px,
            None if radius_px is None else np.array([radius_px]), sigma_radius_px,
        )
        return self.add(
            t_s, obs.origins[0], obs.directions[0], sigma_xy=float(obs.sigma_xy[0]), R_world_cam=obs.R_world_cam[0],
            angular_radius_rad=None if radius_px is None else float(obs.angular_radius_rad[0]),
            sigma_angular_radius_rad=None if radius_px is None else float(obs.sigma_angular_radius_rad[0]),
            update=update,
        )

    def update(self) -> BallisticEstimate | None:
        """Refine the estimate with all observations (warm start from the previous one)."""
        if len(self._t) < self.min_observations:
            return self.estimate
        start = time.perf_counter()
        obs = self.observations
        prev = self.estimate
        if prev is None or not prev.success:
            est = fit_rays(obs, self.model, self.config)
        else:
            est = refine_rays(obs, prev.p0, prev.v0, prev.t0_s, self.model, self._update_config,
                              drag_k0=prev.drag_k, linear=prev.linear)
            implausible = self._with_sigma and est.success and est.dof > 0 and est.chi2 / est.dof > self.chi2_restart
            if not est.success or implausible:
                log.debug("warm-started refinement %s; restarting from the linear estimate",
                          f"failed ({est.reason})" if not est.success else f"implausible (chi2/dof {est.chi2 / est.dof:.1f})")
                fresh = fit_rays(obs, self.model, self.config)
                if fresh.success and (not est.success or fresh.chi2 < est.chi2):
                    est = fresh
        self.estimate = est
        self.last_update_s = time.perf_counter() - start
        return est
