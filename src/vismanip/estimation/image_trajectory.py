"""The ball's trajectory in one image plane, estimated frame by frame with the model switch.

Reference: Deguchi, Sakurai, Ushida, "A Goal Oriented Just-In-Time Visual Servoing for Ball
Catching Robot Arm" (papers/002), Sec. II-D, eqs. 10-11, Figs. 3-6.
:class:`ImageTrajectoryEstimator` holds the ball's image observations and fits model 2 (the
parabola ``v(u)`` of eq. 11), then model 1 (the conic of eq. 10), following the paper's "we
employ the model 2 first, and switch to the model 1" under the explicit rule of
:class:`TrajectoryFitConfig`. The curves and their fits are in
:mod:`~vismanip.estimation.image_curve`, the nearest point of a conic (the servo's targets) in
:mod:`~vismanip.estimation.conic_geometry`; their names stay importable from here.

Pixels: u right, v down, px (integer values at pixel centres, as camera.pinhole).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..config import check_nonnegative, check_positive
from .conic_geometry import ClosestPoint, conic_matrix, nearest_point_on_conic
from .image_curve import CurveFit, ImageCurve, fit_model1, fit_model2, forgetting_weights

__all__ = [
    "TrajectoryFitConfig",
    "ImageCurve",
    "ClosestPoint",
    "CurveFit",
    "TrajectoryEstimate",
    "forgetting_weights",
    "fit_model1",
    "fit_model2",
    "conic_matrix",
    "nearest_point_on_conic",
    "ImageTrajectoryEstimator",
]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------------
# configuration
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrajectoryFitConfig:
    """Settings of the image-trajectory estimator.

    Parameters
    ----------
    forgetting_model1, forgetting_model2 : per-frame forgetting factors gamma in (0, 1]: an
        observation ``a`` frames old has weight ``gamma^a`` (1: no forgetting). The paper
        weights both fits without giving numbers. Our defaults forget slowly for the exact
        model 1 (old points still lie on the conic; they are what pins its five
        coefficients) and faster for the approximate model 2 (recent points matter most for
        where the ball goes next).
    frame_period_s : converts time stamps to frame ages, s (the paper: 33 ms).
    switch_min_frames : ball observations needed before the switch to model 1 (the paper's
        Figs. 5-6: model 1 poor at 25 frames, good at 50; model 2 better at 25).
    switch_max_rms_px : the model-1 fit must have a weighted RMS (Sampson) residual below
        this, px, to be switched to (inf: any valid fit).
    switch_latched : once on model 1, stay there (per-frame fallback to model 2 only when
        model 1's fit fails).
    switch_holdout_frames, switch_max_holdout_px : predictive check before the switch (0:
        off). Model 1 fitted without the newest ``switch_holdout_frames`` observations must
        pass within ``switch_max_holdout_px`` (Sampson distance, px) of every one of them.
        A conic from a short, noisy arc fits its own points but not the points that follow
        (with 0.12 px noise, unchecked model-1 fits in the stereo-standard scenario are a
        median 100-150 px off the final ball image until about 15 frames), and that is what
        the switch must not trust. Our addition; the paper gives no rule for the switch.
    max_points : most recent observations kept (older ones carry negligible weight anyway).
    rank_tol : a fit is rejected as under-determined when the second-smallest singular value
        of the weighted, normalised design matrix is below ``rank_tol`` times the largest
        (model 1), or the smallest below ``rank_tol`` times the largest (model 2).
    degenerate_tol : a model-1 conic with ``|det C| < degenerate_tol |C|^3`` (normalised
        coordinates, Frobenius norm) is a line pair and rejected.
    """

    forgetting_model1: float = 0.99
    forgetting_model2: float = 0.95
    frame_period_s: float = 1.0 / 30.0
    switch_min_frames: int = 25
    switch_max_rms_px: float = math.inf
    switch_latched: bool = True
    switch_holdout_frames: int = 0
    switch_max_holdout_px: float = math.inf
    max_points: int = 300
    rank_tol: float = 1e-9
    degenerate_tol: float = 1e-8

    def __post_init__(self) -> None:
        for name in ("forgetting_model1", "forgetting_model2"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"TrajectoryFitConfig.{name}: expected a value in (0, 1], got {v!r}")
        check_positive("TrajectoryFitConfig.frame_period_s", self.frame_period_s)
        if not isinstance(self.switch_min_frames, int) or self.switch_min_frames < 5:
            raise ValueError(
                f"TrajectoryFitConfig.switch_min_frames: expected an integer >= 5 (model 1 has 5 dof), got {self.switch_min_frames!r}"
            )
        check_positive("TrajectoryFitConfig.switch_max_rms_px", self.switch_max_rms_px)
        if not isinstance(self.switch_holdout_frames, int) or self.switch_holdout_frames < 0:
            raise ValueError(
                f"TrajectoryFitConfig.switch_holdout_frames: expected an integer >= 0, got {self.switch_holdout_frames!r}"
            )
        check_positive("TrajectoryFitConfig.switch_max_holdout_px", self.switch_max_holdout_px)
        if not isinstance(self.max_points, int) or self.max_points < self.switch_min_frames:
            raise ValueError(
                f"TrajectoryFitConfig.max_points: expected an integer >= switch_min_frames ({self.switch_min_frames}), got {self.max_points!r}"
            )
        check_positive("TrajectoryFitConfig.rank_tol", self.rank_tol)
        check_nonnegative("TrajectoryFitConfig.degenerate_tol", self.degenerate_tol)


# ---------------------------------------------------------------------------------------------
# the estimator with the model switch
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrajectoryEstimate:
    """The current image trajectory of the ball in one camera.

    Attributes
    ----------
    success : a curve is available.
    reason : why not, or a note (e.g. a fallback to model 2) when success.
    model : the model in use (1 or 2; 0 when none).
    curve : the curve in use (None on failure).
    n_observations : ball observations held.
    switched : whether the estimator has switched to model 1.
    fit_model1, fit_model2 : the individual fits of this update (None where not computed),
        for plots such as the paper's Figs. 5-6.
    """

    success: bool
    reason: str
    model: int
    curve: ImageCurve | None
    n_observations: int
    switched: bool
    fit_model1: CurveFit | None = None
    fit_model2: CurveFit | None = None


class ImageTrajectoryEstimator:
    """Accumulates ball observations in one image and fits model 2, then model 1 (Sec. II-D).

    Parameters
    ----------
    config : fit and switch settings.

    Notes
    -----
    The switch (papers/002, Sec. II-D: "we employ the model 2 first, and switch to the model
    1"): the paper gives no rule; its Figs. 5-6 show model 2 better at 25 frames and model 1
    good at 50. Our rule, explicit in :class:`TrajectoryFitConfig`: switch once at least
    ``switch_min_frames`` ball observations are in *and* the model-1 fit is valid (well
    determined, not a line pair, RMS residual below ``switch_max_rms_px``); once switched it
    stays on model 1 (``switch_latched``), falling back to model 2 for a frame only when that
    frame's model-1 fit fails.

    Call :meth:`add` for every frame with the ball's pixel (NaN when not found) and its
    capture time, then :meth:`estimate`. Weights are ``gamma^age`` with the age in frames
    from the time stamps (``(t_newest - t_i) / frame_period_s``), so dropped frames age
    the older data correctly.
    """

    def __init__(self, config: TrajectoryFitConfig = TrajectoryFitConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget all observations and return to model 2."""
        self._uv: list[np.ndarray] = []
        self._t: list[float] = []
        self._switched = False

    @property
    def n_observations(self) -> int:
        return len(self._uv)

    @property
    def switched(self) -> bool:
        return self._switched

    @property
    def observations(self) -> tuple[np.ndarray, np.ndarray]:
        """``(uv (N, 2) px, t_s (N,) s)`` of the held observations, oldest first."""
        return np.array(self._uv).reshape(-1, 2), np.array(self._t)

    def add(self, uv: np.ndarray, t_s: float) -> bool:
        """Add one ball observation (2,) px at capture time ``t_s``; NaN pixels are ignored.

        Returns whether it was stored. Time stamps must not decrease.
        """
        uv = np.asarray(uv, dtype=float).ravel()
        if uv.shape != (2,):
            raise ValueError(f"ImageTrajectoryEstimator.add: expected a pixel (2,), got shape {uv.shape}")
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise ValueError(f"ImageTrajectoryEstimator.add: expected a finite time, got {t_s!r}")
        if self._t and t_s < self._t[-1]:
            raise ValueError(f"ImageTrajectoryEstimator.add: time stamps must not decrease ({t_s} after {self._t[-1]})")
        if not np.all(np.isfinite(uv)):
            return False
        self._uv.append(uv)
        self._t.append(t_s)
        if len(self._uv) > self.config.max_points:
            del self._uv[0], self._t[0]
        return True

    def _weights(self, gamma: float) -> np.ndarray:
        t = np.array(self._t)
        return forgetting_weights((t[-1] - t) / self.config.frame_period_s, gamma)

    def _holdout_ok(self, uv: np.ndarray) -> bool:
        """The predictive check of the switch (see TrajectoryFitConfig)."""
        cfg = self.config
        m = cfg.switch_holdout_frames
        if m == 0:
            return True
        if len(uv) - m < 5:
            return False
        w = self._weights(cfg.forgetting_model1)
        f0 = fit_model1(uv[:-m], w[:-m], cfg.rank_tol, cfg.degenerate_tol)
        if not f0.success:
            return False
        d = f0.curve.sampson_distance(uv[-m:])
        return bool(np.all(np.isfinite(d)) and np.max(d) <= cfg.switch_max_holdout_px)

    def estimate(self) -> TrajectoryEstimate:
        """Fit the held observations and apply the model switch (see the class docstring)."""
        cfg = self.config
        n = len(self._uv)
        if n == 0:
            return TrajectoryEstimate(
                success=False, reason="no ball observations", model=0, curve=None, n_observations=0, switched=self._switched
            )
        uv = np.array(self._uv)
        f1 = None
        if self._switched or n >= cfg.switch_min_frames:
            f1 = fit_model1(uv, self._weights(cfg.forgetting_model1), cfg.rank_tol, cfg.degenerate_tol)
            valid = f1.success and f1.rms_px <= cfg.switch_max_rms_px
            if valid and not self._switched and not self._holdout_ok(uv):
                valid = False
            if valid and not self._switched:
                self._switched = True
                log.debug("image trajectory: switched to model 1 after %d observations", n)
            elif not valid and self._switched and not cfg.switch_latched:
                self._switched = False
            if self._switched and valid:
                return TrajectoryEstimate(
                    success=True, reason="", model=1, curve=f1.curve, n_observations=n, switched=True, fit_model1=f1, fit_model2=None
                )
        f2 = fit_model2(uv, self._weights(cfg.forgetting_model2), cfg.rank_tol)
        note = ""
        if self._switched:
            why = f1.reason if f1 is not None and not f1.success else f"model 1 RMS {f1.rms_px:.3g} px too large"
            note = f"model 1 fit failed this frame ({why}); using model 2"
        if not f2.success:
            why = f2.reason if not note else f"{note}; {f2.reason}"
            return TrajectoryEstimate(
                success=False, reason=why, model=0, curve=None, n_observations=n, switched=self._switched, fit_model1=f1, fit_model2=f2
            )
        return TrajectoryEstimate(
            success=True, reason=note, model=2, curve=f2.curve, n_observations=n, switched=self._switched, fit_model1=f1, fit_model2=f2
        )
