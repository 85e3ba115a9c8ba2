"""Ball recognition for the monocular catcher: HLS colour clustering with a dynamic window.

Reference: lecture "Vision for Robotic Manipulation" (papers/000), "3D Monocular Robotic Ball
Catching", slide "Ball Recognition" (12/54): "The whole image is elaborated until the ball is
detected, then a dynamic windowing technique, which is based on a first-order prediction
algorithm of the ball motion in the image plane, is employed after the first detection. An
equalized color-based clustering is adopted in the image processing, and it makes use of the
Hue, Lightness, and Saturation Color Space."

The slide gives no more detail; the steps, each with its choice written beside the code:

1. colour space (slide): OpenCV's 8-bit HLS, H in [0, 180), L and S in [0, 255];
2. equalised clustering (our reading): :class:`HLSCluster`;
3. the blob: outer contours of the cluster mask, the best candidate (``_blob_in_window``);
4. the sub-pixel centre (our addition): the outline's crack points, a cone fit
   (:func:`fit_sphere_cone`) or the moments of a motion-blur streak (``_detect_in_window``);
5. the dynamic window (slide): :class:`BallDetector`.

Outputs are :class:`BallDetection` objects; an absent ball is a result with ``found=False`` and
a ``reason``, never an exception. Pixel convention: integer coordinates are pixel centres
(camera.pinhole); images are RGB uint8 (``Frame.rgb``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_nonnegative, check_positive, check_range, compiled_kernels
from ..errors import ConfigError

__all__ = [
    "HLSCluster",
    "BallDetectorConfig",
    "BallDetection",
    "BallDetector",
    "cluster_mask",
    "fit_sphere_cone",
    "ConeFit",
    "detect_ball",
]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------- colour
@dataclass(frozen=True)
class HLSCluster:
    """The ball's colour cluster in OpenCV 8-bit HLS (the lecture's "equalized color-based
    clustering", papers/000 slide 12, as we read it).

    A pixel belongs to the ball's cluster when its chromaticity (hue, saturation) is close to
    the cluster's, with the two axes *equalised* by the cluster's spread,
    ``d^2 = (dH/sigma_H)^2 + (max(0, S0 - S)/sigma_S)^2 <= gate^2``; lightness is left out of
    the distance and only gates pixels too dark or too bright for a hue to exist. Hue and HLS
    saturation do not change when a colour is scaled darker (for L <= 127), so the shaded
    underside of a ball lit from above stays in the cluster, which a threshold on brightness
    (HSV's V) cuts off, biasing the centroid upward. The cluster's centre follows the ball's
    measured colour (:class:`BallDetector`: exponential forgetting, bounded around the
    configured colour) so that slow changes of illumination are tracked. Implementation:
    ``cv2.inRange`` on the cluster's bounding box in HLS (a fast superset,
    :func:`cluster_mask`), then the elliptical test on the candidate blob's pixels only.

    Parameters
    ----------
    hue : cluster centre's hue, OpenCV units [0, 180).
    saturation : cluster centre's saturation [0, 255]; pixels *more* saturated are not
        penalised (the background is the less saturated side).
    hue_sigma : spread of the hue, OpenCV units (> 0).
    saturation_sigma : spread of the saturation (> 0).
    gate : accepted normalised distance (> 0).
    lightness_min, lightness_max : lightness gate [0, 255]: hue is undefined for pixels
        near black or white.
    """

    hue: float
    saturation: float
    hue_sigma: float = 5.0
    saturation_sigma: float = 35.0
    gate: float = 3.0
    lightness_min: int = 15
    lightness_max: int = 245

    def __post_init__(self) -> None:
        check_range("HLSCluster.hue", self.hue, 0.0, 180.0)
        check_range("HLSCluster.saturation", self.saturation, 0.0, 255.0)
        check_positive("HLSCluster.hue_sigma", self.hue_sigma)
        check_positive("HLSCluster.saturation_sigma", self.saturation_sigma)
        check_positive("HLSCluster.gate", self.gate)
        if self.hue_sigma * self.gate >= 90:
            raise ConfigError(
                f"HLSCluster.hue_sigma: expected hue_sigma * gate < 90 (half the hue circle), got {self.hue_sigma * self.gate!r}"
            )
        for name in ("lightness_min", "lightness_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= 255:
                raise ConfigError(f"HLSCluster.{name}: expected an integer in [0, 255], got {v!r}")
        if self.lightness_min >= self.lightness_max:
            raise ConfigError(
                f"HLSCluster: expected lightness_min < lightness_max, got {self.lightness_min!r} >= {self.lightness_max!r}"
            )

    @classmethod
    def from_rgb(cls, rgb, **kw) -> HLSCluster:
        """The cluster around an RGB colour: three floats in [0, 1] (MuJoCo rgba) or ints 0-255.

        The colour's saturation is taken as if shaded to mid-grey lightness (L = 0.5, where
        HLS saturation is what it is for every darker shade of the colour): a rendered or
        photographed ball seldom reaches its albedo's full lightness.
        """
        c = np.asarray(rgb, dtype=float).reshape(-1)[:3]
        if c.shape != (3,) or np.any(c < 0):
            raise ValueError(f"HLSCluster.from_rgb: expected an RGB triple, got {rgb!r}")
        if np.all(c <= 1.0) and not np.issubdtype(np.asarray(rgb).dtype, np.integer):
            c = c * 255.0
        px = np.clip(np.rint(c), 0, 255).astype(np.uint8).reshape(1, 1, 3)
        h = float(cv2.cvtColor(px, cv2.COLOR_RGB2HLS)[0, 0, 0])
        mx, mn = c.max(), c.min()
        s = 0.0 if mx + mn == 0 else 255.0 * (mx - mn) / (mx + mn)  # HLS saturation below L = 0.5
        return cls(hue=h, saturation=min(s, 255.0), **kw)

    def box(self) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
        """``cv2.inRange`` bounds (one or two boxes when the hue range wraps) of the cluster's
        bounding box in HLS."""
        dh = self.gate * self.hue_sigma
        s_lo = max(0.0, self.saturation - self.gate * self.saturation_sigma)
        lo_h, hi_h = self.hue - dh, self.hue + dh
        lo_l, hi_l = self.lightness_min, self.lightness_max
        s0 = int(math.ceil(s_lo))
        boxes = []

        def b(h0, h1):
            return (np.array([max(0, math.ceil(h0)), lo_l, s0], np.uint8), np.array([min(179, math.floor(h1)), hi_l, 255], np.uint8))

        if lo_h < 0:
            boxes += [b(lo_h + 180, 179), b(0, hi_h)]
        elif hi_h > 179:
            boxes += [b(lo_h, 179), b(0, hi_h - 180)]
        else:
            boxes.append(b(lo_h, hi_h))
        return boxes, s_lo

    def distance(self, h: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Normalised chromatic distance (equalised axes) of HLS hue and saturation values."""
        dh = (np.asarray(h, dtype=np.float32) - self.hue + 90.0) % 180.0 - 90.0
        ds = np.maximum(0.0, self.saturation - np.asarray(s, dtype=np.float32))
        return np.sqrt((dh / self.hue_sigma) ** 2 + (ds / self.saturation_sigma) ** 2)


def cluster_mask(hls: np.ndarray, cluster: HLSCluster) -> np.ndarray:
    """uint8 mask (H, W), 255 inside the cluster's bounding box, of an HLS image (H, W, 3) uint8.

    This is the fast superset of the cluster (its bounding box); :func:`detect_ball` applies
    the elliptical distance to the chosen blob's pixels.
    """
    boxes, _ = cluster.box()
    m = cv2.inRange(hls, boxes[0][0], boxes[0][1])
    for lo, hi in boxes[1:]:
        m = cv2.bitwise_or(m, cv2.inRange(hls, lo, hi))
    return m


_LAB_TENNIS_BALL = HLSCluster.from_rgb((0.85, 0.95, 0.15))  # the lab's ball, rgba (0.85, 0.95, 0.15)


# ---------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class BallDetectorConfig:
    """Parameters of the ball detector.

    Parameters
    ----------
    cluster : the ball's colour cluster (default: the lab's tennis ball, rgba (0.85, 0.95, 0.15)).
    ball_radius_m : the ball's radius, m, for the range estimate ``R / sin(alpha)``; 0 = unknown.
    min_radius_px, max_radius_px : accepted apparent radius of a blob, px.
    full_search_stride : the whole-image search runs on every ``stride``-th pixel (1 or 2;
        the blob is then refined at full resolution in a window).
    window_min_half_px : smallest half-size of the dynamic window, px.
    window_radius_factor : half-size at least this many apparent radii, px/px.
    window_motion_factor : plus this many times the predicted image displacement since the last
        detection (the first-order predictor's error grows with it).
    window_growth : factor by which the window grows per frame without the ball.
    max_window_misses : frames without the ball (searched in a window, growing) before the
        whole image is searched again (>= 1).
    adapt_rate : forgetting factor of the cluster centre's update, per detection (0 = fixed).
    max_adapt_sigmas : how far (in the cluster's sigmas) the adapted centre may drift.
    min_coverage : fraction of the outline (24 angular sectors) the fit must see, else the
        blob's moments are used (complete blob) or the ball is reported as too cut to fit.
    max_elongation : ratio of the blob's principal axes above which it is treated as a
        motion-blur streak.
    tukey_c_px : Tukey biweight constant of the robust fit, px.
    subpixel_edges : refine the outline points by the edge pixels' colour coverage (for
        anti-aliased or blurred images; no effect on point-sampled renders). False: crack
        midpoints.
    """

    cluster: HLSCluster = field(default_factory=lambda: _LAB_TENNIS_BALL)
    ball_radius_m: float = 0.0335
    min_radius_px: float = 1.5
    max_radius_px: float = 250.0
    full_search_stride: int = 2
    window_min_half_px: float = 12.0
    window_radius_factor: float = 2.5
    window_motion_factor: float = 0.5
    window_growth: float = 2.0
    max_window_misses: int = 3
    adapt_rate: float = 0.2
    max_adapt_sigmas: float = 2.0
    min_coverage: float = 0.35
    max_elongation: float = 1.35
    tukey_c_px: float = 2.0
    subpixel_edges: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.cluster, HLSCluster):
            raise ConfigError(f"BallDetectorConfig.cluster: expected an HLSCluster, got {type(self.cluster).__name__}")
        check_nonnegative("BallDetectorConfig.ball_radius_m", self.ball_radius_m)
        check_positive("BallDetectorConfig.min_radius_px", self.min_radius_px)
        if not self.max_radius_px > self.min_radius_px:
            raise ConfigError(
                f"BallDetectorConfig.max_radius_px: expected a value > min_radius_px = {self.min_radius_px!r}, got {self.max_radius_px!r}"
            )
        if self.full_search_stride not in (1, 2):
            raise ConfigError(f"BallDetectorConfig.full_search_stride: expected 1 or 2, got {self.full_search_stride!r}")
        check_positive("BallDetectorConfig.window_min_half_px", self.window_min_half_px)
        check_positive("BallDetectorConfig.window_radius_factor", self.window_radius_factor)
        check_nonnegative("BallDetectorConfig.window_motion_factor", self.window_motion_factor)
        if not self.window_growth > 1.0:
            raise ConfigError(f"BallDetectorConfig.window_growth: expected a factor > 1, got {self.window_growth!r}")
        if not isinstance(self.max_window_misses, int) or self.max_window_misses < 1:
            raise ConfigError(f"BallDetectorConfig.max_window_misses: expected an integer >= 1, got {self.max_window_misses!r}")
        check_range("BallDetectorConfig.adapt_rate", self.adapt_rate, 0.0, 1.0)
        check_nonnegative("BallDetectorConfig.max_adapt_sigmas", self.max_adapt_sigmas)
        check_range("BallDetectorConfig.min_coverage", self.min_coverage, 0.0, 1.0)
        if not self.max_elongation > 1.0:
            raise ConfigError(f"BallDetectorConfig.max_elongation: expected a ratio > 1, got {self.max_elongation!r}")
        check_positive("BallDetectorConfig.tukey_c_px", self.tukey_c_px)


_DEFAULT_CONFIG = BallDetectorConfig()


# ---------------------------------------------------------------------------------- result
@dataclass(frozen=True)
class BallDetection:
    """The ball in one frame.

    Attributes
    ----------
    found : whether a ball was accepted.
    reason : why not ("" when found).
    t_s : the frame's time, s.
    uv : (2,) projection of the ball's centre, px (sub-pixel; NaN when not found).
    xy : (2,) the same in normalised coordinates ``s = (X, Y)`` (undistorted; NaN when not found).
    radius_px : apparent radius ``fx tan(alpha)``, px (NaN when not found).
    angular_radius_rad : ``alpha``, the half-angle of the ball's viewing cone, rad.
    distance_m : ``R / sin(alpha)``, the range to the ball's centre, m (NaN without ``ball_radius_m``).
    confidence : in [0, 1]: outline coverage x fit quality x (1 / elongation for a streak).
    window : (u0, v0, u1, v1) the region searched last (pixel indices, end exclusive).
    search : "full", "window" or "grown" (a window enlarged after misses).
    uv_moments : (2,) centroid of the blob's pixels, px (NaN when no blob).
    area_px : blob area, px^2.
    coverage : fraction of the outline seen by the fit (24 sectors).
    fit_rms_px : RMS of the fit's inlier residuals, px.
    cut_by_border : the blob touches the image border.
    streak : the blob is elongated (motion blur); its centre is the moments centroid.
    method : "cone-fit", "moments" or "" (not found).
    colour_hs : median HLS hue and saturation of the ball's pixels (OpenCV units; hue as an
        offset from the cluster's, wrapped, added back), for the cluster's adaptation.
    """

    found: bool
    reason: str
    t_s: float
    uv: np.ndarray
    xy: np.ndarray
    radius_px: float
    angular_radius_rad: float
    distance_m: float
    confidence: float
    window: tuple[int, int, int, int]
    search: str
    uv_moments: np.ndarray
    area_px: float = 0.0
    coverage: float = 0.0
    fit_rms_px: float = math.nan
    cut_by_border: bool = False
    streak: bool = False
    method: str = ""
    colour_hs: tuple[float, float] = (math.nan, math.nan)


def _nan2() -> np.ndarray:
    return np.full(2, np.nan)


def _not_found(reason: str, t_s: float, window, search: str, uv_m=None, area: float = 0.0, cut: bool = False) -> BallDetection:
    return BallDetection(
        found=False, reason=reason, t_s=float(t_s), uv=_nan2(), xy=_nan2(), radius_px=math.nan,
        angular_radius_rad=math.nan, distance_m=math.nan, confidence=0.0, window=tuple(int(x) for x in window),
        search=search, uv_moments=_nan2() if uv_m is None else uv_m, area_px=float(area), cut_by_border=cut,
    )


# ---------------------------------------------------------------------------------- cone fit
@dataclass(frozen=True)
class ConeFit:
    """Result of :func:`fit_sphere_cone`.

    Attributes
    ----------
    success, reason : whether the fit converged to a plausible cone.
    axis : (3,) unit ray to the sphere's centre, in ``cam``.
    alpha : half-angle of the cone, rad.
    inliers : (N,) bool, the points kept by the robust weights.
    residual_px : (N,) angular residuals times ``fx``, px.
    rms_px : RMS of the inlier residuals, px.
    """

    success: bool
    reason: str
    axis: np.ndarray
    alpha: float
    inliers: np.ndarray
    residual_px: np.ndarray
    rms_px: float


def _cone_failure(reason: str, axis: np.ndarray, alpha: float, inliers: np.ndarray, residual_px: np.ndarray) -> ConeFit:
    return ConeFit(success=False, reason=reason, axis=axis, alpha=alpha, inliers=inliers, residual_px=residual_px, rms_px=math.nan)


USE_KERNELS = True  # False: the numpy reference code (the kernels' tests compare the two)
_NO_RGB = np.zeros((1, 1, 3), np.uint8)


def _kernels():
    """The Numba kernels of the outline and the cone fit (None where switched off or missing)."""
    return compiled_kernels(f"{__package__}._ball_kernels", USE_KERNELS)


def _solve3(A: np.ndarray, bvec: np.ndarray) -> np.ndarray | None:
    """``A^-1 b`` for a 3 x 3 system by Cramer's rule on Python floats (np.linalg.solve's
    overhead dominates at this size); None when singular."""
    (a, b_, c), (d, e, f), (g, h, k) = A.tolist()
    r0, r1, r2 = bvec.tolist()
    co0, co1, co2 = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * co0 + b_ * co1 + c * co2
    if not abs(det) > 1e-300:
        return None
    return np.array([
        r0 * co0 + b_ * (f * r2 - r1 * k) + c * (r1 * h - e * r2),
        a * (r1 * k - f * r2) + r0 * co1 + c * (d * r2 - r1 * g),
        a * (e * r2 - r1 * h) + b_ * (r1 * g - d * r2) + r0 * co2,
    ]) / det


def fit_sphere_cone(
    xy: np.ndarray, f_px: float, tukey_c_px: float = 2.0, iterations: int = 8, w0: np.ndarray | None = None
) -> ConeFit:
    """Fit the viewing cone of a sphere to outline points given in normalised coordinates.

    The rays ``r_i = [x_i, y_i, 1] / |.|`` tangent to a sphere satisfy ``r_i . w = 1`` with
    ``w = a / cos(alpha)`` (``a`` the unit ray to the centre, ``alpha`` the angular radius):
    linear least squares in ``w``, re-weighted by Tukey's biweight of the angular residuals
    ``f (angle(r_i, a) - alpha)`` (px; threshold ``max(tukey_c_px, 4.685 * 1.4826 MAD)``, the MAD
    of the current inliers' residuals), until the solution settles (0.002 px).

    Parameters
    ----------
    xy : (N, 2) undistorted normalised coordinates of the outline, N >= 5.
    f_px : focal length, px (scales the residuals into pixels).
    tukey_c_px : smallest Tukey threshold, px.
    iterations : re-weighting passes.
    w0 : (N,) initial weights in [0, 1] (default all 1: the plain least-squares fit first).

    The outline of a sphere seen 2.86 deg wide straight ahead:

    >>> th = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    >>> fit = fit_sphere_cone(0.05 * np.column_stack([np.cos(th), np.sin(th)]), f_px=500.0)
    >>> fit.success, (np.round(fit.axis, 6) + 0.0).tolist(), round(math.degrees(fit.alpha), 4)
    (True, [0.0, 0.0, 1.0], 2.8624)
    """
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy: expected outline points of shape (N, 2), got {xy.shape}")
    n = len(xy)
    if n < 5:
        return _cone_failure(f"too few outline points ({n} < 5)", np.full(3, np.nan), math.nan, np.zeros(n, bool), np.full(n, np.nan))
    R = np.column_stack([xy, np.ones(n)])
    R /= np.sqrt(np.einsum("ij,ij->i", R, R))[:, None]
    if w0 is None:
        w = np.ones(n)
    else:
        w = np.asarray(w0, dtype=float).reshape(-1)
        if w.shape != (n,):
            raise ValueError(f"w0: expected ({n},) initial weights, got shape {w.shape}")
    kern = _kernels()
    if kern is not None:  # the same loop compiled (vision/_ball_kernels.py)
        status, axis, alpha, w, res = kern.cone_irls(R, w, float(f_px), float(tukey_c_px), int(iterations))
        if status == kern.SINGULAR or status == kern.DEGENERATE:
            return _cone_failure("degenerate outline (no cone fits)", axis, alpha, np.zeros(n, bool), res)
        if status == kern.REJECTED:
            return _cone_failure("robust fit rejected the outline", axis, alpha, w > 0, res)
        return _cone_result(axis, alpha, w, res)
    axis = np.full(3, np.nan)
    alpha = math.nan
    axis_prev, alpha_prev = axis, alpha
    res = np.full(n, np.nan)
    for it in range(iterations + 1):
        # weighted normal equations of r_i . w = 1 (3 x 3)
        Rw = R * w[:, None]
        A = Rw.T @ R
        bvec = Rw.sum(axis=0)
        sol = _solve3(A, bvec)
        if sol is None:
            return _cone_failure("degenerate outline (no cone fits)", axis, alpha, np.zeros(n, bool), res)
        nw = math.sqrt(float(sol @ sol))
        if not math.isfinite(nw) or nw < 1.0:
            return _cone_failure("degenerate outline (no cone fits)", np.full(3, np.nan), math.nan, np.zeros(n, bool), res)
        axis = sol / nw
        alpha = math.acos(1.0 / nw)
        res = f_px * (np.arccos(np.minimum(R @ axis, 1.0)) - alpha)
        # the robust scale: Tukey's 4.685 sigma, sigma from the MAD of the current inliers
        r_in = res[w > 0]
        mad = float(np.median(np.abs(r_in - np.median(r_in))))
        c = max(tukey_c_px, 4.685 * 1.4826 * mad)
        u = res / c
        w_new = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
        if np.count_nonzero(w_new) < 5:
            return _cone_failure("robust fit rejected the outline", axis, alpha, w_new > 0, res)
        w = w_new
        # settled: the centre ray and the radius moved by less than 0.002 px
        if it > 0 and f_px * (float(np.abs(axis - axis_prev).max()) + abs(alpha - alpha_prev)) < 2e-3:
            break
        axis_prev, alpha_prev = axis, alpha
    return _cone_result(axis, alpha, w, res)


def _cone_result(axis: np.ndarray, alpha: float, w: np.ndarray, res: np.ndarray) -> ConeFit:
    """The settled fit (its weights ``w``, residuals ``res``), unless the axis is behind the camera."""
    inl = w > 0
    if axis[2] <= 0:
        return _cone_failure("cone axis behind the camera", axis, float(alpha), inl, res)
    return ConeFit(success=True, reason="", axis=axis, alpha=float(alpha), inliers=inl, residual_px=res,
                   rms_px=float(np.sqrt(np.mean(res[inl] ** 2))))


# ---------------------------------------------------------------------------------- helpers
def _check_rgb(rgb: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        got = f"shape {getattr(rgb, 'shape', None)} dtype {getattr(rgb, 'dtype', type(rgb).__name__)}"
        raise ValueError(f"rgb: expected an RGB image (H, W, 3) uint8, got {got}")
    if rgb.shape[:2] != (camera.height, camera.width):
        raise ValueError(f"rgb: expected {camera.width}x{camera.height} like the camera, got {rgb.shape[1]}x{rgb.shape[0]}")
    return rgb


def _crack_points(
    mask: np.ndarray, u0: int, v0: int, W: int, H: int, rgb: np.ndarray | None = None, min_contrast: float = 20.0
) -> tuple[np.ndarray, bool]:
    """Boundary points (N, 2), image px, of a filled binary mask placed at (u0, v0).

    Each crack between a ball pixel ``a`` and a 4-neighbour ``b`` outside gives one point, at
    the crack's midpoint ``a + d/2`` (``d`` the unit step from a to b): unbiased for a
    point-sampled (aliased) image. With ``rgb``, anti-aliased and blurred edges are refined by
    the pixels' coverage: with ``in2 = a - d`` and ``out2 = b + d`` as the local ball and
    background colours, ``alpha`` and ``beta`` the fractions of ball colour in ``a`` and ``b``
    (projection of the RGB value on the ``out2 -> in2`` segment), a straight edge across the
    pair lies at ``a + (alpha + beta - 1/2) d``; the shift from the midpoint is clipped to
    +-0.5 px and skipped where the local contrast is below ``min_contrast`` grey levels.
    Cracks on the image border are dropped (the other side is unknown). Also returns whether
    the mask touches the image border.
    """
    kern = _kernels()
    if kern is not None:  # the same points compiled (vision/_ball_kernels.py), in the same order
        use_rgb = rgb is not None
        pts, touches = kern.crack_points(mask, int(u0), int(v0), int(W), int(H), rgb if use_rgb else _NO_RGB, use_rgb,
                                         float(min_contrast))
        return pts, bool(touches)
    m = np.pad(mask.astype(bool), 1)
    h, w = mask.shape
    # horizontal neighbours (padded columns c, c+1 = mask columns c-1, c)
    dh = m[1:-1, :-1] != m[1:-1, 1:]
    ih, ch = np.nonzero(dh)
    left_in = m[1:-1, :-1][ih, ch]
    ua_h = np.where(left_in, ch - 1, ch) + u0
    va_h = ih + v0
    du_h = np.where(left_in, 1, -1)
    # vertical neighbours
    dv = m[:-1, 1:-1] != m[1:, 1:-1]
    rv, jv = np.nonzero(dv)
    top_in = m[:-1, 1:-1][rv, jv]
    ua_v = jv + u0
    va_v = np.where(top_in, rv - 1, rv) + v0
    dv_v = np.where(top_in, 1, -1)
    ua = np.concatenate([ua_h, ua_v])
    va = np.concatenate([va_h, va_v])
    du = np.concatenate([du_h, np.zeros_like(dv_v)])
    dvv = np.concatenate([np.zeros_like(du_h), dv_v])
    ub, vb = ua + du, va + dvv
    keep = (ub >= 0) & (ub < W) & (vb >= 0) & (vb < H)
    ua, va, du, dvv, ub, vb = ua[keep], va[keep], du[keep], dvv[keep], ub[keep], vb[keep]
    shift = np.zeros(len(ua))
    if rgb is not None and len(ua):
        ui, vi = np.minimum(np.maximum(ua - du, 0), W - 1), np.minimum(np.maximum(va - dvv, 0), H - 1)
        uo, vo = np.minimum(np.maximum(ub + du, 0), W - 1), np.minimum(np.maximum(vb + dvv, 0), H - 1)
        c_in = rgb[vi, ui].astype(np.float32)
        c_out = rgb[vo, uo].astype(np.float32)
        seg = c_in - c_out
        n2 = np.einsum("ij,ij->i", seg, seg)
        ok = n2 >= min_contrast**2
        n2 = np.where(ok, n2, 1.0)
        alpha = np.einsum("ij,ij->i", rgb[va, ua].astype(np.float32) - c_out, seg) / n2
        beta = np.einsum("ij,ij->i", rgb[vb, ub].astype(np.float32) - c_out, seg) / n2
        frac = np.minimum(np.maximum(alpha, 0.0), 1.0) + np.minimum(np.maximum(beta, 0.0), 1.0) - 1.0
        shift = np.where(ok, np.minimum(np.maximum(frac, -0.5), 0.5), 0.0)
    off = 0.5 + shift
    pts = np.column_stack([ua + off * du, va + off * dvv])
    touches = bool(
        (u0 == 0 and mask[:, 0].any()) or (v0 == 0 and mask[0, :].any())
        or (u0 + w == W and mask[:, -1].any()) or (v0 + h == H and mask[-1, :].any())
    )
    return pts, touches


def _coverage(uv: np.ndarray, center: np.ndarray, sectors: int = 24) -> float:
    if len(uv) == 0:
        return 0.0
    kern = _kernels()
    if kern is not None:
        return float(kern.coverage(np.ascontiguousarray(uv, dtype=float), float(center[0]), float(center[1]), int(sectors)))
    ang = np.arctan2(uv[:, 1] - center[1], uv[:, 0] - center[0])
    k = np.floor((ang + math.pi) / (2 * math.pi) * sectors).astype(int) % sectors
    return len(np.unique(k)) / sectors


@dataclass
class _Blob:
    contour: np.ndarray  # in window coordinates
    area: float


def _find_blobs(mask: np.ndarray, min_area: float) -> list[_Blob]:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = []
    for c in contours:
        a = cv2.contourArea(c) + 0.5 * len(c)  # the contour runs through pixel centres: add the half-pixel rim
        if a >= min_area:
            out.append(_Blob(c, a))
    return out


def _window(center: np.ndarray, half: float, W: int, H: int) -> tuple[int, int, int, int]:
    u0 = int(max(0, math.floor(center[0] - half)))
    v0 = int(max(0, math.floor(center[1] - half)))
    u1 = int(min(W, math.ceil(center[0] + half) + 1))
    v1 = int(min(H, math.ceil(center[1] + half) + 1))
    return u0, v0, max(u1, u0), max(v1, v0)


# ---------------------------------------------------------------------------------- stateless
def detect_ball(
    rgb: np.ndarray,
    camera: PinholeCamera,
    config: BallDetectorConfig | None = None,
    window: tuple[int, int, int, int] | None = None,
    t_s: float = 0.0,
    prediction_uv: np.ndarray | None = None,
    cluster: HLSCluster | None = None,
    search: str | None = None,
) -> BallDetection:
    """Find the ball in one image (no tracking state).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 RGB image of ``camera``.
    camera : intrinsics (px).
    config : detector parameters.
    window : (u0, v0, u1, v1) region to search, px (end exclusive); None for the whole image.
    t_s : the frame's time, s (copied into the result).
    prediction_uv : (2,) predicted position, px: among several blobs, the one nearest wins.
    cluster : colour cluster to use (default ``config.cluster``).
    search : label for the result ("full" / "window" / "grown"; default from ``window``).

    Returns
    -------
    BallDetection

    A disc of the lab ball's colour, radius 10 px, centred at (40.3, 30.7) px:

    >>> cam = PinholeCamera(80, 60, 70.0, 70.0, 39.5, 29.5)
    >>> img = np.full((60, 80, 3), 120, np.uint8)
    >>> vv, uu = np.mgrid[0:60, 0:80]
    >>> img[(uu - 40.3) ** 2 + (vv - 30.7) ** 2 <= 10.0**2] = (216, 242, 38)
    >>> det = detect_ball(img, cam)
    >>> det.found, np.round(det.uv, 1).tolist(), round(det.radius_px, 1), det.method
    (True, [40.3, 30.7], 10.0, 'cone-fit')
    """
    cfg = config or _DEFAULT_CONFIG
    cl = cluster or cfg.cluster
    rgb = _check_rgb(rgb, camera)
    H, W = rgb.shape[:2]
    full = window is None
    label = search or ("full" if full else "window")
    if full:
        # Whole-image search, on a decimated image when stride = 2; the blob is then refined
        # at full resolution in a window around it.
        st = cfg.full_search_stride
        small = cv2.resize(rgb, (W // st, H // st), interpolation=cv2.INTER_NEAREST) if st > 1 else rgb
        m = cluster_mask(cv2.cvtColor(small, cv2.COLOR_RGB2HLS), cl)
        min_a = max(1.0, math.pi * cfg.min_radius_px**2 / (st * st) * 0.5)
        blobs = _find_blobs(m, min_a)
        if not blobs:
            return _not_found("no blob of the ball's colour in the image", t_s, (0, 0, W, H), label)
        best = max(blobs, key=lambda b: b.area)
        x, y, bw, bh = cv2.boundingRect(best.contour)
        c = np.array([(x + 0.5 * (bw - 1)) * st, (y + 0.5 * (bh - 1)) * st])
        half = 0.5 * max(bw, bh) * st + 2 * st + 3
        win = _window(c, half, W, H)
        return _detect_in_window(rgb, camera, cfg, cl, win, t_s, label, c)
    u0, v0, u1, v1 = (int(v) for v in window)
    if not (0 <= u0 < u1 <= W and 0 <= v0 < v1 <= H):
        raise ValueError(f"window: expected (u0, v0, u1, v1) inside the {W}x{H} image with u0 < u1, v0 < v1, got {window!r}")
    return _detect_in_window(rgb, camera, cfg, cl, (u0, v0, u1, v1), t_s, label, prediction_uv)


def _detect_in_window(rgb, camera, cfg: BallDetectorConfig, cl: HLSCluster, win, t_s, label, pred) -> BallDetection:
    """The ball in the window ``win`` (module doc, steps 2-4): the blob, the equalised
    clustering on its pixels, and its sub-pixel centre.

    The sub-pixel centre (needed for the 0.5 px target and for balls cut by the image border
    or occluded): the blob's boundary as crack points (``_crack_points``), back-projected to
    rays, and a cone fit (:func:`fit_sphere_cone`), started from the weights of the outline's
    smallest enclosing circle. It gives the *projection of the ball's centre* (not the centre
    of its elliptical image, which differs off-axis) and the angular radius ``alpha``, exactly
    for a sphere seen through a pinhole (lens distortion is removed by the back-projection).
    Crack points on the image border are left out, and the robust weights reject an
    occluder's edge (which lies *inside* the ball's circle) when most of the outline is
    visible. A blob that is elongated *and* has outline points well *outside* the fitted
    circle is a motion-blur streak: its centre comes from the blob's moments (the
    mid-exposure position of a uniform streak) and ``streak`` is set. Blur also lowers the
    ``confidence`` (the fit's residuals grow). Known limit: with strong shading, blur mixes
    the dark underside into the background first, which biases the centre toward the lit
    side (about 1 px for a 9 px ball blurred over 10 px, in the tests).
    """
    H, W = rgb.shape[:2]
    win, wb = _blob_in_window(rgb, cfg, cl, win, pred)
    if wb is None:
        return _not_found("no blob of the ball's colour in the window", t_s, win, label)
    x, y, bw, bh = wb.box
    # filled blob (holes such as a highlight closed) in its bounding box, 1 px margin
    u0, v0, _, _ = win
    bx0, by0 = u0 + x, v0 + y
    members = _cluster_members(wb, cl, math.pi * cfg.min_radius_px**2 * 0.5)
    if members.blob is None:
        return _not_found("blob rejected by the colour cluster's distance", t_s, win, label, area=float(members.n_inside))
    blob = members.blob
    mom = cv2.moments(blob, binaryImage=True)
    area = float(mom["m00"])
    if area < math.pi * cfg.min_radius_px**2 * 0.5:
        return _not_found(f"blob too small ({area:.0f} px^2)", t_s, win, label, area=area)
    uv_m, lam2, elong = _moment_shape(mom, area, bx0, by0)
    pts, cut = _crack_points(blob, bx0, by0, W, H, rgb if cfg.subpixel_edges else None)
    fit = _outline_cone_fit(pts, camera, cfg)
    # A motion-blur streak: elongated, and (unlike an occluded or cut ball, whose hidden part
    # leaves outline points *inside* the fitted circle) with outline points well *outside*
    # the best circle.
    streak = False
    if elong > cfg.max_elongation and not cut:
        if fit is None or not fit.success:
            streak = True
        else:
            streak = float(np.mean(fit.residual_px > 2.0 * cfg.tukey_c_px)) > 0.1
    centre = _ball_centre(camera, cfg, pts, fit, streak, cut, uv_m, lam2, elong)
    if isinstance(centre, str):
        return _not_found(centre, t_s, win, label, uv_m, area, cut=cut)
    fx = camera.fx
    alpha = centre.alpha
    dist = cfg.ball_radius_m / math.sin(alpha) if cfg.ball_radius_m > 0 and alpha > 0 else math.nan
    return BallDetection(
        found=True, reason="", t_s=float(t_s), uv=np.asarray(centre.uv, dtype=float), xy=np.asarray(centre.xy, dtype=float),
        radius_px=float(fx * math.tan(alpha)), angular_radius_rad=float(alpha), distance_m=float(dist),
        confidence=float(np.clip(centre.confidence, 0.0, 1.0)), window=tuple(int(v) for v in win), search=label,
        uv_moments=uv_m, area_px=area, coverage=float(centre.coverage), fit_rms_px=float(centre.rms_px),
        cut_by_border=bool(cut), streak=bool(streak), method=centre.method, colour_hs=members.colour_hs,
    )


@dataclass(frozen=True)
class _WindowBlob:
    """The chosen blob of the cluster mask in a window."""

    hls: np.ndarray  # (h, w, 3) the window's HLS image
    contour: np.ndarray  # the blob's outer contour, window coordinates
    box: tuple[int, int, int, int]  # x, y, w, h: its bounding box in the window


def _blob_in_window(rgb, cfg: BallDetectorConfig, cl: HLSCluster, win, pred) -> tuple[tuple[int, int, int, int], _WindowBlob | None]:
    """Step 3: the best blob of the cluster's mask in ``win`` (the largest; with a prediction,
    large and near it) and the window searched last: a blob cut by the *window* (not the
    image) edge grows the window around it and is searched again (3 tries at most)."""
    H, W = rgb.shape[:2]
    for _attempt in range(3):
        u0, v0, u1, v1 = win
        hls = cv2.cvtColor(rgb[v0:v1, u0:u1], cv2.COLOR_RGB2HLS)
        m = cluster_mask(hls, cl)
        blobs = _find_blobs(m, math.pi * cfg.min_radius_px**2 * 0.5)
        if not blobs:
            return win, None
        if pred is not None and len(blobs) > 1:
            p = np.asarray(pred, dtype=float) - (u0, v0)

            def score(b: _Blob) -> float:
                d = float(np.min(np.linalg.norm(b.contour[:, 0, :] - p, axis=1)))
                return b.area / (1.0 + (d / max(3.0, math.sqrt(b.area / math.pi))) ** 2)

            best = max(blobs, key=score)
        else:
            best = max(blobs, key=lambda b: b.area)
        x, y, bw, bh = cv2.boundingRect(best.contour)
        cut_l, cut_t = x == 0 and u0 > 0, y == 0 and v0 > 0
        cut_r, cut_b = x + bw == u1 - u0 and u1 < W, y + bh == v1 - v0 and v1 < H
        if not (cut_l or cut_t or cut_r or cut_b):
            break
        c = np.array([u0 + x + 0.5 * (bw - 1), v0 + y + 0.5 * (bh - 1)])
        win = _window(c, max(bw, bh) + 4, W, H)
        pred = c
    return win, _WindowBlob(hls=hls, contour=best.contour, box=(x, y, bw, bh))


@dataclass(frozen=True)
class _Members:
    """The blob's pixels that pass the equalised clustering (step 2)."""

    blob: np.ndarray | None  # (h, w) uint8 filled mask of the members; None: too few
    n_inside: int  # pixels of the filled contour
    colour_hs: tuple[float, float]  # their median hue and saturation


def _cluster_members(wb: _WindowBlob, cl: HLSCluster, min_area: float) -> _Members:
    """Step 2: the elliptical chromatic distance on the blob's pixels; the members' outer shape
    refilled (holes such as a highlight closed) and their median colour."""
    x, y, bw, bh = wb.box
    blob = np.zeros((bh, bw), np.uint8)
    cv2.drawContours(blob, [wb.contour - np.array([[x, y]])], -1, 1, thickness=cv2.FILLED)
    sub = wb.hls[y : y + bh, x : x + bw]
    inside = blob.astype(bool)
    d = cl.distance(sub[..., 0], sub[..., 2])
    member = inside & (d <= cl.gate)
    n_member = int(np.count_nonzero(member))
    n_inside = int(np.count_nonzero(inside))
    if n_member < min_area:
        return _Members(blob=None, n_inside=n_inside, colour_hs=(math.nan, math.nan))
    hs = sub[member]
    dh_med = float(np.median((hs[:, 0].astype(np.float32) - cl.hue + 90.0) % 180.0 - 90.0))
    colour_hs = ((cl.hue + dh_med) % 180.0, float(np.median(hs[:, 2])))
    if n_member < n_inside:
        # refill after the elliptical test (keep the component's outer shape)
        cnts, _ = cv2.findContours(member.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        big = max(cnts, key=cv2.contourArea)
        blob = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(blob, [big], -1, 1, thickness=cv2.FILLED)
    return _Members(blob=blob, n_inside=n_inside, colour_hs=colour_hs)


def _moment_shape(mom: dict, area: float, bx0: int, by0: int) -> tuple[np.ndarray, float, float]:
    """The blob's centroid (2,) in image px, the smaller eigenvalue of its covariance (px^2) and
    its elongation ``sqrt(lambda_1 / lambda_2)``, from ``cv2.moments``."""
    uv_m = np.array([bx0 + mom["m10"] / area, by0 + mom["m01"] / area])
    mu20, mu02, mu11 = mom["mu20"] / area, mom["mu02"] / area, mom["mu11"] / area
    tr, det = mu20 + mu02, mu20 * mu02 - mu11 * mu11
    disc = math.sqrt(max(0.0, tr * tr / 4 - det))
    lam1, lam2 = tr / 2 + disc, max(tr / 2 - disc, 1e-12)
    return uv_m, lam2, math.sqrt(lam1 / lam2)


def _outline_cone_fit(pts: np.ndarray, camera: PinholeCamera, cfg: BallDetectorConfig) -> ConeFit | None:
    """Step 4's cone fit of the outline ``pts`` (N, 2) px, None with fewer than 5 points.

    Initial weights from the smallest enclosing circle of the outline: with less than half of
    the ball hidden (occluder, border) it is the ball's circle, and the occluder's edge lies
    inside it."""
    if len(pts) < 5:
        return None
    (cu, cv), rc = cv2.minEnclosingCircle(pts.astype(np.float32))
    d0 = np.hypot(pts[:, 0] - cu, pts[:, 1] - cv) - rc
    c0 = max(2.0 * cfg.tukey_c_px, 0.15 * rc)
    w0 = np.where(np.abs(d0) < c0, (1.0 - (d0 / c0) ** 2) ** 2, 0.0)
    if np.count_nonzero(w0) < 5:
        w0 = None
    return fit_sphere_cone(camera.uv_to_xy(pts), camera.fx, cfg.tukey_c_px, w0=w0)


@dataclass(frozen=True)
class _Centre:
    """The ball's centre and angular radius, and how they were found."""

    uv: np.ndarray
    xy: np.ndarray
    alpha: float
    coverage: float
    rms_px: float
    confidence: float
    method: str


def _ball_centre(camera: PinholeCamera, cfg: BallDetectorConfig, pts: np.ndarray, fit: ConeFit | None, streak: bool,
                 cut: bool, uv_m: np.ndarray, lam2: float, elong: float) -> _Centre | str:
    """The cone fit's centre when it sees enough of the outline and is plausible, else the
    blob's moments (a streak, a failed fit); or the reason the ball is not accepted."""
    fx = camera.fx
    method = "moments" if (streak or fit is None or not fit.success) else "cone-fit"
    if method == "cone-fit":
        uv_fit = camera.project(fit.axis)
        cov = _coverage(pts[fit.inliers], uv_fit)
        r_px = fx * math.tan(fit.alpha)
        plausible = cfg.min_radius_px <= r_px <= cfg.max_radius_px and np.all(np.isfinite(uv_fit))
        if cov < cfg.min_coverage or not plausible:
            if cut:
                return "ball cut by the image border: too little of its outline is visible to fit" if plausible else "implausible circle fit on a ball cut by the border"
            method = "moments"
    if method == "moments":
        if cut:
            return "ball cut by the image border and its outline fit failed"
        r_px = 2.0 * math.sqrt(lam2)  # minor semi-axis of the blob (a disc of radius r: lambda = r^2 / 4)
        if not cfg.min_radius_px <= r_px <= cfg.max_radius_px:
            return f"blob radius {r_px:.1f} px outside [{cfg.min_radius_px}, {cfg.max_radius_px}] px"
        return _Centre(uv=uv_m, xy=camera.uv_to_xy(uv_m), alpha=math.atan(r_px / fx), coverage=1.0, rms_px=math.nan,
                       confidence=1.0 / elong if streak else 0.5, method=method)
    rms = fit.rms_px
    return _Centre(uv=uv_fit, xy=fit.axis[:2] / fit.axis[2], alpha=fit.alpha, coverage=cov, rms_px=rms,
                   confidence=min(1.0, cov) * math.exp(-((rms / 1.0) ** 2)), method=method)


# ---------------------------------------------------------------------------------- tracker
class BallDetector:
    """Ball recognition with the lecture's dynamic window (papers/000, slide 12).

    After the first detection only a window is searched, centred on the first-order
    prediction ``uv(t) = uv_k + (uv_k - uv_{k-1}) (t - t_k) / (t_k - t_{k-1})`` with the
    frames' own times (a dropped frame lengthens ``t - t_k``), sized by the ball's apparent
    radius plus the distance the ball moves in the image during ``t - t_k``. When the ball is
    not found in the window, the window grows (factor ``window_growth`` per missed frame);
    after ``max_window_misses`` misses the whole image is searched again.

    Parameters
    ----------
    camera : intrinsics of the images it will see.
    config : parameters.

    Call :meth:`detect` once per frame, in time order, with the frame's capture time.
    """

    def __init__(self, camera: PinholeCamera, config: BallDetectorConfig | None = None) -> None:
        if not isinstance(camera, PinholeCamera):
            raise TypeError(f"camera: expected a PinholeCamera, got {type(camera).__name__}")
        self.camera = camera
        self.config = config or _DEFAULT_CONFIG
        self.reset()

    def reset(self) -> None:
        """Forget the track (next frame: whole-image search) and the adapted colour."""
        self.cluster = self.config.cluster
        self._hist: list[tuple[float, np.ndarray, float]] = []  # (t, uv, radius_px) of detections
        self.misses = 0
        self.t_last: float | None = None

    @property
    def tracking(self) -> bool:
        """Whether the next frame is searched in a window (the ball was seen recently)."""
        return bool(self._hist) and self.misses < self.config.max_window_misses

    def predict(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """First-order prediction ``(uv, velocity_uv)`` at time ``t_s`` (px, px/s); NaN when no track."""
        if not self._hist:
            return _nan2(), _nan2()
        t1, uv1, _ = self._hist[-1]
        vel = np.zeros(2)
        if len(self._hist) >= 2:
            t0, uv0, _ = self._hist[-2]
            if t1 > t0:
                vel = (uv1 - uv0) / (t1 - t0)
        return uv1 + vel * (t_s - t1), vel

    def window_for(self, t_s: float) -> tuple[tuple[int, int, int, int] | None, np.ndarray]:
        """The window to search at ``t_s`` and the predicted position (None: whole image)."""
        if not self.tracking:
            return None, _nan2()
        c = self.config
        uv, vel = self.predict(t_s)
        t1, uv1, r = self._hist[-1]
        dt = max(0.0, t_s - t1)
        half = max(c.window_min_half_px, c.window_radius_factor * r) + c.window_motion_factor * float(np.linalg.norm(vel)) * dt
        half *= c.window_growth**self.misses
        W, H = self.camera.width, self.camera.height
        if half >= 0.5 * max(W, H):
            return None, uv
        win = _window(uv, half, W, H)
        if win[2] - win[0] < 2 or win[3] - win[1] < 2:  # prediction left the image
            return None, uv
        return win, uv

    def detect(self, rgb: np.ndarray, t_s: float) -> BallDetection:
        """Detect the ball in the frame captured at ``t_s`` (s); updates the track.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 image of the detector's camera.
        t_s : capture time, s; not earlier than the previous call's.
        """
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise ValueError(f"t_s: expected a finite time in s, got {t_s!r}")
        if self.t_last is not None and t_s < self.t_last:
            raise ValueError(f"t_s: expected frames in time order (>= {self.t_last!r} s), got {t_s!r}")
        self.t_last = t_s
        win, pred = self.window_for(t_s)
        if win is None:
            res = detect_ball(rgb, self.camera, self.config, None, t_s, cluster=self.cluster, search="full")
        else:
            label = "grown" if self.misses > 0 else "window"
            res = detect_ball(rgb, self.camera, self.config, win, t_s, prediction_uv=pred, cluster=self.cluster, search=label)
            if not res.found:
                res = replace(res, reason=f"{res.reason} (lost for {self.misses + 1} frame(s); window grows)")
        if res.found:
            self._hist = (self._hist + [(t_s, res.uv.copy(), res.radius_px)])[-2:]
            self.misses = 0
            if res.confidence >= 0.5 and self.config.adapt_rate > 0:
                self._adapt(res)
        elif self._hist:
            self.misses += 1
            if self.misses >= self.config.max_window_misses:
                self._hist = []
                self.misses = 0
        return res

    def _adapt(self, res: BallDetection) -> None:
        """Move the cluster centre toward the median colour of the ball's pixels (bounded
        to ``max_adapt_sigmas`` of the configured cluster)."""
        h, s = res.colour_hs
        if not (math.isfinite(h) and math.isfinite(s)):
            return
        cl, base = self.cluster, self.config.cluster
        dh = (h - base.hue + 90.0) % 180.0 - 90.0
        ds = s - base.saturation
        k, lim = self.config.adapt_rate, self.config.max_adapt_sigmas
        cur_dh = (cl.hue - base.hue + 90.0) % 180.0 - 90.0
        cur_ds = cl.saturation - base.saturation
        new_dh = min(max((1 - k) * cur_dh + k * dh, -lim * base.hue_sigma), lim * base.hue_sigma)
        new_ds = min(max((1 - k) * cur_ds + k * ds, -lim * base.saturation_sigma), lim * base.saturation_sigma)
        self.cluster = replace(cl, hue=(base.hue + new_dh) % 180.0, saturation=min(max(base.saturation + new_ds, 0.0), 255.0))
