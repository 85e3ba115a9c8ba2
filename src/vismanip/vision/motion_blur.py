"""Velocity of a moving object from the motion blur in one RGB frame (thesis papers/004, Ch. II).

The thesis (after Lin, Li & Chang, Image and Vision Computing 2008, its ref. [47]) measures the
blur of the object found in the depth image (:mod:`vismanip.vision.depth_blobs`) and turns its
length into a speed:

- :func:`estimate_blur`, steps 1-5: intensity profiles along the axes of the blob's rectangle
  and the 5 % test (Fig. 10), the direction of motion, ``n`` random directions within the
  angle gamma of it (Fig. 11), the distances ``d_i`` and ``d_j`` to the blur's and the
  object's edges (eqs. 11-12) and the partial blur ``D`` (eq. 13), px;
- :func:`blur_velocity`, steps 6-7: the angle to the image plane (eqs. 14-15), the speed
  (eqs. 16-17 with the form of eq. 20; eqs. 21 and 22 beside it) and its in-plane components
  (eqs. 18-19), m/s;
- :func:`refine_with_second_depth`, step 8: ``v_z`` from a second depth frame (eq. 23).

Units: pixels in the image part; with the focal length ``f`` in pixels the pixel pitch is
``s_x = 1``. Speeds in m/s, depth in m, exposure ``T`` in s. Where the thesis is silent (the
intensity profiled, how edges are located, the motion's direction and sign, the width gamma,
blur longer than the object, the angle theta, the components), the choice is written in the
docstring of the helper that makes it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Literal

import cv2
import numpy as np
from scipy import ndimage

from ..camera.pinhole import PinholeCamera
from ..config import check_positive, check_range
from ..errors import ConfigError
from .depth_blobs import DepthBlob

__all__ = [
    "BlurConfig",
    "BlurFailure",
    "BlurEstimate",
    "BlurVelocity",
    "estimate_background_rgb",
    "contrast_image",
    "sample_profile",
    "ramp_edges",
    "focal_along",
    "theta_from_depth",
    "blur_speed",
    "blur_speed_small_angle",
    "lin_speed",
    "estimate_blur",
    "blur_velocity",
    "refine_with_second_depth",
    "THESIS_BLUR_THRESHOLD",
]

log = logging.getLogger(__name__)

THESIS_BLUR_THRESHOLD = 0.05  # papers/004, Ch. II: blur under 5 % of d_j is no blur
_MOMENT_LEVEL = 0.045  # pixels below this fraction of the peak contrast are left out of the moments


@dataclass(frozen=True)
class BlurConfig:
    """Parameters of the blur analysis (:func:`estimate_blur`, :func:`blur_velocity`).

    Attributes
    ----------
    n_directions : number of random directions n (eq. 13); the thesis' Table 1 uses 10.
    gamma_deg : half-angle of the sector the directions are drawn from, deg.
    blur_threshold : minimum blur / d_j ratio for a side to count as blurred (thesis: 0.05).
    sharp_edge_px : the ramp length measured on an unblurred edge (pixel footprint, bilinear
        sampling and the 3-sample smoothing of the profiles: 1.8-2.1 px), px; subtracted
        before the 5 % test.
    edge_low, edge_high : profile levels (fractions of the peak) between which the ramp is fitted.
    max_blur_px : longest blur looked for, px.
    step_px : sampling step along the profiles, px.
    refine_direction : refine the motion axis from second moments (``_moments_direction``).
    no_core_ratio : D / W above which the blur is taken to be longer than the object.
    depth_exposure_fraction : when, within the exposure, the depth frame was captured
        (0 start, 0.5 middle, 1 end); the thesis' side rule assumes 0.
    min_sign_offset_px : smallest expected depth-vs-streak offset used to decide the sign, px.
    theta_mode : "depth" (eqs. 14-15), "zero" (motion parallel to the image plane) or "edges"
        (eqs. 14-15 with the depth difference between the object's two edges along the motion
        instead of centre and edge: the same slant of a flat object, but a symmetric round
        object - a cup, a ball - no longer reads its own curvature as an angle of motion).
    theta_deadband_sigma : depth differences under this many noise sigmas (of the difference
        of the two window medians) give theta = 0.
    depth_noise_coeff : Kinect depth noise sigma = coeff * z^2 (1/m), for the dead band.
    depth_window_px : half-size of the median windows that read depths, px.
    mask_anisotropy_px2 : digitisation noise tau of the depth silhouette's covariance, px^2;
        its anisotropic part A is scaled by ``max(0, 1 - (tau / |A|)^2)`` before the direction
        is taken.
    no_core_with_moments : in the no-core regime, average ``E - W`` with the moments' blur
        length ``sqrt(12 lambda)`` (their errors are independent: the silhouette's length is
        quantised to +-1 px, the moments use every pixel).
    streak_only : profile only the streak: the connected region of visible contrast touching
        the depth silhouette (other high-contrast things along a profile - the floor's edge
        behind the object - are otherwise taken for its edges).
    """

    n_directions: int = 10
    gamma_deg: float = 10.0
    blur_threshold: float = THESIS_BLUR_THRESHOLD
    sharp_edge_px: float = 2.0
    edge_low: float = 0.15
    edge_high: float = 0.85
    max_blur_px: float = 120.0
    step_px: float = 0.25
    refine_direction: bool = True
    no_core_ratio: float = 0.85
    depth_exposure_fraction: float = 0.0
    min_sign_offset_px: float = 2.0
    theta_mode: Literal["depth", "zero", "edges"] = "depth"
    theta_deadband_sigma: float = 3.0
    depth_noise_coeff: float = 1.6e-3
    depth_window_px: int = 2
    mask_anisotropy_px2: float = 1.0
    no_core_with_moments: bool = True
    streak_only: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.n_directions, int) or self.n_directions < 1:
            raise ConfigError(f"BlurConfig.n_directions: expected an integer >= 1, got {self.n_directions!r}")
        check_range("BlurConfig.gamma_deg", self.gamma_deg, 0.0, 45.0)
        check_range("BlurConfig.blur_threshold", self.blur_threshold, 0.0, 1.0)
        check_range("BlurConfig.edge_low", self.edge_low, 0.01, 0.49)
        check_range("BlurConfig.edge_high", self.edge_high, 0.51, 0.99)
        check_positive("BlurConfig.max_blur_px", self.max_blur_px)
        check_range("BlurConfig.step_px", self.step_px, 0.01, 2.0)
        check_range("BlurConfig.no_core_ratio", self.no_core_ratio, 0.1, 1.5)
        check_range("BlurConfig.depth_exposure_fraction", self.depth_exposure_fraction, 0.0, 1.0)
        if self.theta_mode not in ("depth", "zero", "edges"):
            raise ConfigError(f"BlurConfig.theta_mode: expected 'depth' or 'zero' (or 'edges'), got {self.theta_mode!r}")
        if not isinstance(self.depth_window_px, int) or self.depth_window_px < 0:
            raise ConfigError(f"BlurConfig.depth_window_px: expected an integer >= 0, got {self.depth_window_px!r}")


class BlurFailure(Enum):
    """Why the blur or the velocity could not be measured (``failure`` of the results; their
    ``reason`` is the detail)."""

    NO_CONTRAST = "no contrast between the object and the background"
    NO_OBJECT_EDGES = "object edges not found on the rectangle's axes (steps 1-2)"
    NO_MOTION_EDGES = "blur edges not found along the motion axis (step 3)"
    NO_RAY_EDGES = "no blur edges along the random directions (steps 4-5)"
    NO_ANGLE = "no angle theta fits the depth difference (eq. 15)"
    NO_SPEED = "eq. 17 has no positive speed for theta"


@dataclass(frozen=True)
class BlurEstimate:
    """Blur parameters of one object in one RGB frame (image units: px).

    Attributes
    ----------
    success, reason : False with a reason when the streak could not be measured.
    failure : the kind of failure (None on success).
    blurred : whether any side passed the 5 % test (False: the object is taken as still).
    direction_uv : (2,) unit direction of motion in the image (u right, v down).
    sign_known : whether the sign of ``direction_uv`` was determined (``_motion_sign``).
    K_px : blur length, the object's image displacement during the exposure, px.
    D_px : eq. 13, mean d_i - mean d_j over the random directions, px.
    regime : "core" (K = D) or "no-core" (K = E - W, the blur longer than the object).
    d_i_px, d_j_px : (n,) distances from the streak centre to the blur / object edges, px.
    ray_angles_rad : (n,) the random angles off the motion axis, rad.
    streak_center_uv : (2,) the streak's centre (the object's mid-exposure position), px.
    streak_length_px : E, blur edge to blur edge along the motion axis, px.
    object_length_px : W, the depth silhouette's length along the motion axis, px.
    axis_blur_ratio : (2, 2) blur / d_j on both sides (-, +) of the rectangle's two axes.
    rect_axis : index (0 or 1) of the rectangle axis the thesis' test picks.
    direction_moments_uv : (2,) principal axis of the covariance difference (``_moments_direction``).
    K_moments_px : blur length from the covariance difference, sqrt(12 lambda), px.
    peak_contrast : the profile's peak |rgb - bg| (0-441).
    """

    success: bool
    reason: str
    blurred: bool = False
    direction_uv: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    sign_known: bool = False
    K_px: float = float("nan")
    D_px: float = float("nan")
    regime: str = ""
    d_i_px: np.ndarray = field(default_factory=lambda: np.zeros(0))
    d_j_px: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ray_angles_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    streak_center_uv: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    streak_length_px: float = float("nan")
    object_length_px: float = float("nan")
    axis_blur_ratio: np.ndarray = field(default_factory=lambda: np.full((2, 2), np.nan))
    rect_axis: int = -1
    direction_moments_uv: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    K_moments_px: float = float("nan")
    peak_contrast: float = float("nan")
    failure: BlurFailure | None = None

    @property
    def d_j_mean_px(self) -> float:
        return float(np.mean(self.d_j_px)) if self.d_j_px.size else float("nan")


@dataclass(frozen=True)
class BlurVelocity:
    """Velocity of the object from one RGB-D frame.

    Attributes
    ----------
    success, reason : as the estimate's, or why the speed could not be formed.
    failure : the kind of failure, the estimate's or NO_ANGLE / NO_SPEED (None on success).
    p_cam : (3,) position of the object in the optical camera frame, m (the blob's, eqs. 7-11).
    v_cam : (3,) velocity in the optical camera frame, m/s; v_z = 0 (Ch. II) until
        :func:`refine_with_second_depth`.
    speed_mps : V of eq. 17 (full equation), m/s.
    speed_small_angle_mps : eq. 21, m/s.
    speed_lin_mps : eq. 22 (theta = 0), m/s.
    theta_rad : the angle between motion and image plane used (eqs. 14-15), rad.
    vz_known : whether v_z comes from a second depth frame.
    estimate : the blur parameters.
    """

    success: bool
    reason: str
    p_cam: np.ndarray
    v_cam: np.ndarray
    speed_mps: float
    speed_small_angle_mps: float
    speed_lin_mps: float
    theta_rad: float
    vz_known: bool
    estimate: BlurEstimate
    failure: BlurFailure | None = None


# ---------------------------------------------------------------------------- image helpers
def _check_rgb(rgb: np.ndarray) -> np.ndarray:
    a = np.asarray(rgb)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3):
        raise ValueError(f"rgb: expected an (H, W, 3) colour or (H, W) grey image, got shape {np.asarray(rgb).shape}")
    return a.astype(np.float64)


def estimate_background_rgb(rgb: np.ndarray, center_uv: np.ndarray, r_in_px: float, r_out_px: float) -> np.ndarray:
    """Median colour (C,) over the ring ``r_in_px <= |p - center| <= r_out_px`` (px)."""
    img = _check_rgb(rgb)
    h, w = img.shape[:2]
    vv, uu = np.mgrid[0:h, 0:w]
    r2 = (uu - center_uv[0]) ** 2 + (vv - center_uv[1]) ** 2
    ring = (r2 >= r_in_px**2) & (r2 <= r_out_px**2)
    if ring.sum() < 10:
        ring = np.ones((h, w), bool)  # the object fills the image: fall back to the whole image
    return np.median(img[ring], axis=0)


def contrast_image(rgb: np.ndarray, background_rgb: np.ndarray) -> np.ndarray:
    """``|rgb - bg|`` (H, W): proportional to the object's coverage ``a`` in a blended pixel."""
    img = _check_rgb(rgb)
    return np.linalg.norm(img - np.asarray(background_rgb, dtype=float).reshape(1, 1, -1), axis=2)


def sample_profile(image: np.ndarray, start_uv: np.ndarray, direction_uv: np.ndarray, s_px: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``image`` (H, W) at ``start + s * direction`` (s (N,) px); 0 outside."""
    pts = np.asarray(start_uv, dtype=float)[None, :] + np.asarray(s_px, dtype=float)[:, None] * np.asarray(direction_uv)[None, :]
    return ndimage.map_coordinates(image, [pts[:, 1], pts[:, 0]], order=1, mode="constant", cval=0.0)


def ramp_edges(
    s_px: np.ndarray,
    c: np.ndarray,
    peak: float,
    low: float = 0.15,
    high: float = 0.85,
    method: Literal["integral", "fit"] = "integral",
    plateau: float = 0.97,
    plateau_px: int = 2,
) -> tuple[float, float] | None:
    """Object edge and blur edge (px) of the outer ramp of a profile ``c(s)`` (s ascending).

    Scanning inward from the far end, the first sample at or above ``low * peak`` and then the
    first at or above ``high * peak`` locate the ramp. Then, with ``x = c / peak``:

    - ``method="integral"`` (default): from a point ``a`` on the plateau (``plateau_px``
      inside the last sample at or above ``plateau``; x is divided by the plateau's level
      there) to a point ``b`` 1 px past the ramp's foot (x ~ 0), the ramp's
      centre is ``m = a + int_a^b x ds`` and its mean absolute deviation
      ``MAD = (m - a) - int_a^m x ds + int_m^b x ds`` (both are moments of ``-dx/ds``,
      integrated by parts); a linear ramp of length D has ``MAD = D / 4``, and so has the
      staircase left by an even number of sub-frame renders, so ``D = 4 MAD`` and the edges
      are ``m -+ D / 2``;
    - ``method="fit"``: a line fitted to the samples between ``low`` and ``high``, extended to
      x = 1 (the object's edge) and x = 0 (the blur's edge); biased by a few percent on
      staircases of 4-8 sub-frames.

    Returns (d_j, d_i), the positions of the object's and the blur's edge, or None.

    A 4 px linear ramp from the plateau (1 up to s = 5 px) down to 0 at s = 9 px:

    >>> s = np.arange(-10.0, 15.0, 0.25)
    >>> c = np.clip((9.0 - s) / 4.0, 0.0, 1.0)
    >>> [round(v, 3) for v in ramp_edges(s, c, peak=1.0)]
    [5.0, 9.0]
    >>> [round(v, 3) for v in ramp_edges(s, c, peak=1.0, method="fit")]
    [5.0, 9.0]
    """
    s = np.asarray(s_px, dtype=float)
    x = np.asarray(c, dtype=float) / peak
    above_lo = np.nonzero(x >= low)[0]
    if above_lo.size == 0:
        return None
    k_lo = int(above_lo[-1])
    above_hi = np.nonzero(x[: k_lo + 1] >= high)[0]
    if above_hi.size == 0 or k_lo + 1 >= s.size:
        return None
    k_hi = int(above_hi[-1])
    if method == "integral":
        return _ramp_by_integral(s, x, k_lo, k_hi, plateau, plateau_px)
    if method != "fit":
        raise ValueError(f"ramp_edges: method must be 'integral' or 'fit', got {method!r}")
    return _ramp_by_fit(s, x, k_lo, k_hi, low, high)


def _ramp_by_integral(s: np.ndarray, x: np.ndarray, k_lo: int, k_hi: int, plateau: float, plateau_px: int) -> tuple[float, float] | None:
    """:func:`ramp_edges`' ``"integral"`` method: the ramp's centre and mean absolute
    deviation from the integrals of ``x`` between the plateau and the ramp's foot."""
    per_px = max(1, int(round(1.0 / max(s[1] - s[0], 1e-9))))
    top = np.nonzero(x[: k_hi + 1] >= plateau)[0]
    k_top = int(top[-1]) if top.size else int(np.argmax(x[: k_hi + 1]))
    k_a = max(0, k_top - plateau_px * per_px)  # start on the plateau, not on the ramp's shoulder
    level = float(np.median(x[k_a : k_top + 1]))  # the plateau's level (1 in the core regime)
    below = np.nonzero(x[k_lo:] <= 1.0 - plateau)[0]
    k_b = k_lo + (int(below[0]) if below.size else s.size - 1 - k_lo)
    k_b = min(s.size - 1, k_b + per_px)  # 1 px past the foot
    xs = np.clip(x[k_a : k_b + 1] / max(level, 1e-12), 0.0, 1.0)
    ss = s[k_a : k_b + 1]
    if ss.size < 3:
        return None
    a = ss[0]
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (xs[1:] + xs[:-1]) * np.diff(ss))])
    m = a + cum[-1]  # the ramp's centre, m = a + int_a^b x ds
    i_m = np.interp(m, ss, cum)  # int_a^m x ds
    mad = (m - a) - i_m + (cum[-1] - i_m)
    D = 4.0 * mad  # a linear ramp of length D has MAD = D / 4
    if not D > 0:
        return None
    return float(m - 0.5 * D), float(m + 0.5 * D)


def _ramp_by_fit(s: np.ndarray, x: np.ndarray, k_lo: int, k_hi: int, low: float, high: float) -> tuple[float, float] | None:
    """:func:`ramp_edges`' ``"fit"`` method: a line through the samples between ``low`` and
    ``high`` (or through the two crossings when fewer than 4), extended to x = 1 and x = 0."""

    def cross(k: int, level: float) -> float:  # s where x crosses ``level`` between k and k + 1
        x0, x1 = x[k], x[k + 1]
        return float(s[k] + (s[k + 1] - s[k]) * (x0 - level) / (x0 - x1)) if x0 != x1 else float(s[k])

    inside = np.arange(k_hi + 1, k_lo + 1)
    inside = inside[(x[inside] > low) & (x[inside] < high)]
    if inside.size >= 4:
        m_, b_ = np.polyfit(s[inside], x[inside], 1)
    else:
        s_hi, s_lo = cross(k_hi, high), cross(k_lo, low)
        if s_lo <= s_hi:
            return None
        m_ = (low - high) / (s_lo - s_hi)
        b_ = high - m_ * s_hi
    if not m_ < 0:
        return None
    return float((1.0 - b_) / m_), float(-b_ / m_)


def _mask_chord(mask: np.ndarray, center_uv: np.ndarray, e: np.ndarray, s_max: float, step: float) -> tuple[float, float] | None:
    """Distances (px) from ``center`` to the 0.5 crossings of a binary mask along +e and -e."""
    m = mask.astype(np.float64)
    s = np.arange(0.0, s_max, step)
    out = []
    for sign in (1.0, -1.0):
        prof = sample_profile(m, center_uv, sign * e, s)
        below = np.nonzero(prof < 0.5)[0]
        if below.size == 0 or below[0] == 0:
            return None
        k = int(below[0]) - 1
        x0, x1 = prof[k], prof[k + 1]
        out.append(float(s[k] + step * (x0 - 0.5) / (x0 - x1)))
    return out[0], out[1]


def _weighted_cov(weights: np.ndarray, uu: np.ndarray, vv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    wsum = weights.sum()
    mu = np.array([(weights * uu).sum(), (weights * vv).sum()]) / wsum
    du, dv = uu - mu[0], vv - mu[1]
    C = np.array(
        [[(weights * du * du).sum(), (weights * du * dv).sum()], [(weights * du * dv).sum(), (weights * dv * dv).sum()]]
    )
    return mu, C / wsum


def _median_depth(depth_m: np.ndarray, uv: np.ndarray, half: int, mask: np.ndarray | None = None) -> float:
    h, w = depth_m.shape
    iu, iv = int(round(uv[0])), int(round(uv[1]))
    u0, u1 = max(0, iu - half), min(w, iu + half + 1)
    v0, v1 = max(0, iv - half), min(h, iv + half + 1)
    if u0 >= u1 or v0 >= v1:
        return float("nan")
    patch = depth_m[v0:v1, u0:u1]
    ok = np.isfinite(patch)
    if mask is not None:
        ok &= mask[v0:v1, u0:u1]
    return float(np.median(patch[ok])) if ok.any() else float("nan")


def _rot(e: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * e[0] - s * e[1], s * e[0] + c * e[1]])


# ---------------------------------------------------------------------------- the formulas
def focal_along(camera: PinholeCamera, direction_uv: np.ndarray) -> float:
    """Focal length (px) along an image direction: a displacement of K px along the unit
    ``direction_uv`` is ``K z / f_e`` metres at depth z, ``f_e = 1 / |(e_u / f_x, e_v / f_y)|``.

    >>> cam = PinholeCamera(640, 480, 500.0, 400.0, 319.5, 239.5)
    >>> focal_along(cam, [1.0, 0.0]), focal_along(cam, [0.0, 1.0])
    (500.0, 400.0)
    """
    e = np.asarray(direction_uv, dtype=float)
    return float(1.0 / math.hypot(e[0] / camera.fx, e[1] / camera.fy))


def theta_from_depth(z_center_m: float, z_edge_m: float, d_j_m: float) -> float:
    """Eqs. 14-15: ``dz = |Z_o - Z_j|``, ``theta = arcsin(dz / d_j)`` (rad), d_j in metres.

    Returns NaN when ``dz > d_j`` (no angle fits: the depth difference is not the motion's).

    >>> round(math.degrees(theta_from_depth(2.00, 2.02, 0.04)), 3)
    30.0
    >>> theta_from_depth(2.0, 2.1, 0.04)
    nan
    """
    if not d_j_m > 0:
        raise ValueError(f"theta_from_depth: d_j_m must be > 0 m, got {d_j_m!r}")
    dz = abs(z_center_m - z_edge_m)  # eq. 14
    ratio = dz / d_j_m
    return math.asin(ratio) if ratio <= 1.0 else float("nan")  # eq. 15


def blur_speed(z_m: float, D_px: float, T_s: float, f_px: float, theta_rad: float = 0.0, d_j_px: float = 0.0, s_x: float = 1.0) -> float:
    """Eq. 17 (= eq. 20): ``V = z D s_x / (T [f cos(theta) - s_x (d_j + D) sin(theta)])``, m/s.

    ``f`` and ``s_x`` in consistent units: with ``f`` in pixels, ``s_x = 1``. Returns NaN when
    the bracket is not positive (theta too large for this blur geometry).

    At theta = 0 it is Lin et al.'s eq. 22 (a 10 px blur at 2 m, f = 500 px, T = 1/60 s):

    >>> round(blur_speed(2.0, 10.0, 1 / 60, 500.0), 6), round(lin_speed(2.0, 10.0, 1 / 60, 500.0), 6)
    (2.4, 2.4)
    """
    if not T_s > 0 or not f_px > 0 or not z_m > 0:
        raise ValueError(f"blur_speed: expected z_m, T_s, f_px > 0, got {z_m!r}, {T_s!r}, {f_px!r}")
    den = T_s * (f_px * math.cos(theta_rad) - s_x * (d_j_px + D_px) * math.sin(theta_rad))
    return z_m * D_px * s_x / den if den > 0 else float("nan")


def blur_speed_small_angle(z_m: float, D_px: float, T_s: float, f_px: float, theta_rad: float = 0.0, s_x: float = 1.0) -> float:
    """Eq. 21: ``v = z D s_x / (T f cos(theta))`` (f >> s_x, theta < 45 deg), m/s."""
    return z_m * D_px * s_x / (T_s * f_px * math.cos(theta_rad))


def lin_speed(z_m: float, K_px: float, T_s: float, f_px: float, s_x: float = 1.0) -> float:
    """Eq. 22 (Lin, Li & Chang 2008): ``v = z K s_x / (T f)`` for motion parallel to the image
    plane, m/s."""
    return z_m * K_px * s_x / (T_s * f_px)


# ---------------------------------------------------------------------------- the estimator
def estimate_blur(
    rgb: np.ndarray,
    blob: DepthBlob,
    config: BlurConfig = BlurConfig(),
    rng: np.random.Generator | None = None,
    direction_hint_uv: np.ndarray | None = None,
    background_rgb: np.ndarray | None = None,
) -> BlurEstimate:
    """Blur parameters of ``blob`` in ``rgb``, steps 1-5 of the thesis (papers/004, Ch. II).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 (or float) colour image registered to the depth image of ``blob``.
    blob : the object found in depth (centre, rectangle, mask).
    config : the analysis parameters.
    rng : random generator for the n directions (default: ``np.random.default_rng(0)``).
    direction_hint_uv : (2,) an image direction the motion is known to go along (any length);
        used to fix the sign when the frame alone cannot.
    background_rgb : (H, W, 3) an image of the same view without the object (a fixed camera's
        frame before the throw), or None. With it the contrast is measured per pixel against
        it (background subtraction); without it, against the median colour of a ring around the
        object, which fails where the object is seen against a structured background (the
        floor's edge behind it, the arm).
    """
    cfg = config
    rng = np.random.default_rng(0) if rng is None else rng
    img = _check_rgb(rgb)
    if img.shape[:2] != blob.mask.shape:
        raise ValueError(f"rgb: expected an image of shape {blob.mask.shape} (the depth image's), got {img.shape[:2]}")
    c0 = np.asarray(blob.center_uv, dtype=float)
    half_diag = 0.5 * float(np.hypot(*blob.size_px))
    s_max = half_diag + cfg.max_blur_px + 4.0
    con = _object_contrast(img, blob, c0, s_max, cfg, background_rgb)
    prof = _Profiles(con, np.arange(-s_max, s_max + 0.5 * cfg.step_px, cfg.step_px), cfg)
    # steps 1-2: profiles along the rectangle's axes through the centre (Fig. 10), the 5 % test
    axes = blob.axes_uv
    test = _rectangle_axis_test(prof, c0, axes, cfg)
    if isinstance(test, BlurEstimate):
        return test
    ratios, peak, rect_axis = test.ratios, test.peak, test.rect_axis
    # the direction: the rectangle axis (thesis) refined by second moments
    e_mom, K_mom = _moments_direction(con, blob.mask, c0, s_max, peak, cfg)
    if not test.blurred:
        return BlurEstimate(
            success=True, reason=f"no blur above the {100 * cfg.blur_threshold:.0f} % threshold", blurred=False,
            K_px=0.0, D_px=0.0, streak_center_uv=c0.copy(), axis_blur_ratio=ratios, rect_axis=rect_axis,
            direction_moments_uv=e_mom, K_moments_px=K_mom, peak_contrast=peak,
        )
    e = axes[rect_axis].copy()
    if cfg.refine_direction and np.all(np.isfinite(e_mom)):
        e = e_mom / np.linalg.norm(e_mom)
    # step 3: the blur edges on both sides of the blob's centre, the streak and the sign. The
    # peak (plateau) level along the motion axis itself: the rectangle's axes may cross the
    # streak obliquely when the object is not elongated along its motion
    peak = max(peak, prof.peak(c0, e))
    streak = _streak_along(prof, blob.mask, c0, e, peak, s_max)
    if streak is None:
        return BlurEstimate(success=False, reason="blur edges not found along the motion axis",
                            failure=BlurFailure.NO_MOTION_EDGES, axis_blur_ratio=ratios, peak_contrast=peak)
    sgn, sign_known = _motion_sign(streak, e, cfg, direction_hint_uv)
    e = sgn * e
    # steps 4-5: n random directions within +-gamma of the motion axis, eqs. 11-13
    gamma = math.radians(cfg.gamma_deg)
    rays = _random_rays(prof, streak.center_uv, e, peak, gamma, rng, cfg)
    if rays is None:
        return BlurEstimate(success=False, reason="no blur edges found along the random directions",
                            failure=BlurFailure.NO_RAY_EDGES, axis_blur_ratio=ratios, peak_contrast=peak)
    d_i_a, d_j_a, used = rays
    D = float((d_i_a.sum() - d_j_a.sum()) / d_i_a.size)  # eq. 13
    K, regime = _blur_length(D, streak, K_mom, blob.mask, c0, e, s_max, gamma, cfg)
    return BlurEstimate(
        success=True, reason="ok" if sign_known else "ok (direction sign undetermined)", blurred=True,
        direction_uv=e, sign_known=sign_known, K_px=float(K), D_px=D, regime=regime,
        d_i_px=d_i_a, d_j_px=d_j_a, ray_angles_rad=np.array(used),
        streak_center_uv=streak.center_uv, streak_length_px=float(streak.E), object_length_px=streak.W,
        axis_blur_ratio=ratios, rect_axis=rect_axis, direction_moments_uv=e_mom, K_moments_px=K_mom, peak_contrast=peak,
    )


def _object_contrast(
    img: np.ndarray, blob: DepthBlob, c0: np.ndarray, s_max: float, cfg: BlurConfig, background_rgb: np.ndarray | None
) -> np.ndarray:
    """The "intensity" profiled: ``|rgb - bg|`` (H, W), the streak only with ``streak_only``.

    A box-blurred colour image is, pixel by pixel, a blend ``(1 - a) bg + a obj`` of the
    background and object colours with ``a`` the fraction of the exposure the object covered
    the pixel; the distance ``|rgb - bg|`` to the background colour is proportional to ``a``
    for any colours, so it is the intensity profiled (the thesis does not say which it used).
    The background colour is the median over a ring around the object (the thesis requires a
    clean background), or the per-pixel ``background_rgb``.
    """
    if background_rgb is not None:
        bg_img = _check_rgb(background_rgb)
        if bg_img.shape != img.shape:
            raise ValueError(f"background_rgb: expected an image of shape {img.shape} (the frame's), got {bg_img.shape}")
        con = np.linalg.norm(img - bg_img, axis=2)
    else:
        bg = estimate_background_rgb(img, c0, s_max, s_max + 12.0)
        con = contrast_image(img, bg)
    if cfg.streak_only and blob.mask.any():
        con = _streak_only(con, blob.mask, c0, s_max)
    return con


def _streak_only(con: np.ndarray, mask: np.ndarray, c0: np.ndarray, s_max: float) -> np.ndarray:
    """``con`` with everything but the streak set to 0.

    Anything else of high contrast along a profile (the floor's edge behind the object, another
    object) would be taken for the object's edges. The streak is the connected region of
    visible contrast (against the object's own peak contrast) that touches the depth
    silhouette ``mask``, dilated to keep the ramps' feet.
    """
    con3 = ndimage.uniform_filter(con, 3)
    peak0 = float(np.max(con3[mask]))
    if not peak0 > 1e-6:
        return con
    # a level well above the background's own variation (noise, shading), or the region
    # percolates through the background to whatever else is in the image
    h0, w0 = con.shape
    vv0, uu0 = np.ogrid[0:h0, 0:w0]
    r2 = (uu0 - c0[0]) ** 2 + (vv0 - c0[1]) ** 2
    ring = (r2 >= s_max**2) & (r2 <= (s_max + 12.0) ** 2)
    noise = float(np.median(con3[ring])) if ring.any() else 0.0
    vis = (con3 >= max(_MOMENT_LEVEL * peak0, 4.0 * noise)).astype(np.uint8)
    _, lab0 = cv2.connectedComponents(vis, connectivity=8)
    keep0 = np.unique(lab0[mask & (vis > 0)])
    keep0 = keep0[keep0 > 0]
    region = np.isin(lab0, keep0).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    region = cv2.dilate(region, k) > 0
    return np.where(region, con, 0.0)


@dataclass(frozen=True)
class _Profiles:
    """Intensity profiles of the contrast image ``con`` along lines, sampled at ``s`` (px).

    The edges on a profile (the thesis does not say how its edges were located): the blurred
    edge is a ramp of the coverage from 1 (object) to 0 (background); :func:`ramp_edges`
    locates the object's edge (``d_j``) and the blur's edge (``d_i``) at its two ends, so that
    ``D`` is the ramp's full length.
    """

    con: np.ndarray
    s: np.ndarray
    cfg: BlurConfig

    def peak(self, start: np.ndarray, e: np.ndarray) -> float:
        """The plateau level of the line through ``start`` along ``e`` (5-sample mean, max)."""
        return float(np.max(ndimage.uniform_filter1d(sample_profile(self.con, start, e, self.s), 5)))

    def edges(self, start: np.ndarray, e: np.ndarray, peak: float | None):
        """Edges on both sides of the line through ``start`` along ``e``: positions (px) of
        (object edge, blur edge) along +e and along -e (the whole line is profiled, so the
        start need not be on the streak's plateau). ``peak`` None: the line's own peak."""
        s, cfg = self.s, self.cfg
        prof = ndimage.uniform_filter1d(sample_profile(self.con, start, e, s), 3)
        if peak is None:
            peak = float(np.max(ndimage.uniform_filter1d(prof, 5)))
            if not peak > 1e-6:
                return None, None
        fwd = ramp_edges(s, prof, peak, cfg.edge_low, cfg.edge_high)
        bwd = ramp_edges(-s[::-1], prof[::-1], peak, cfg.edge_low, cfg.edge_high)
        return fwd, bwd


@dataclass(frozen=True)
class _AxisTest:
    """Steps 1-2: blur / d_j on both sides of the rectangle's axes and the thesis' pick."""

    ratios: np.ndarray  # (2, 2) axis x side (-, +)
    peak: float  # the larger of the two axes' plateau levels
    rect_axis: int  # the axis with the longer blur
    blurred: bool  # it passes the 5 % test


def _rectangle_axis_test(prof: _Profiles, c0: np.ndarray, axes: np.ndarray, cfg: BlurConfig) -> _AxisTest | BlurEstimate:
    """Steps 1-2 (Fig. 10): the profiles along both rectangle axes through the centre; a side
    is blurred when its blur is at least ``blur_threshold`` (5 %) of ``d_j``, after the ramp of
    a sharp edge is taken off. A failed :class:`BlurEstimate` when no contrast or edge is seen."""
    ratios = np.full((2, 2), np.nan)
    peaks = []
    for a in range(2):
        peaks.append(prof.peak(c0, axes[a]))
    peak = max(peaks)
    if not peak > 1e-6:
        return BlurEstimate(success=False, reason="no contrast between the object and the background in the RGB image",
                            failure=BlurFailure.NO_CONTRAST)
    for a in range(2):
        fwd, bwd = prof.edges(c0, axes[a], None)  # each profile against its own plateau (Fig. 10)
        for k, edges in enumerate((bwd, fwd)):
            if edges is not None and edges[0] > 0:
                d_j, d_i = edges
                ratios[a, k] = max(0.0, (d_i - d_j) - cfg.sharp_edge_px) / d_j  # the 5 % test
    if not np.any(np.isfinite(ratios)):
        return BlurEstimate(success=False, reason="object edges not found on the rectangle's axes",
                            failure=BlurFailure.NO_OBJECT_EDGES, peak_contrast=peak, axis_blur_ratio=ratios)
    per_axis = np.array([np.nanmax(r) if np.any(np.isfinite(r)) else -1.0 for r in ratios])
    rect_axis = int(np.argmax(per_axis))
    return _AxisTest(ratios=ratios, peak=peak, rect_axis=rect_axis, blurred=bool(per_axis.max() >= cfg.blur_threshold))


def _moments_direction(
    con: np.ndarray, mask: np.ndarray, c0: np.ndarray, s_max: float, peak: float, cfg: BlurConfig
) -> tuple[np.ndarray, float]:
    """The motion axis ``e`` (2,) and blur length ``sqrt(12 lambda)`` (px) from second moments.

    The rectangle comes from the depth image, which has no blur, so its axes follow the
    object's shape, not the motion (the thesis says the method fails for spheres for this
    reason). Box blur of length ``K`` along ``e`` convolves the object's coverage with a
    segment, which adds ``K^2 / 12 e e^T`` to its covariance, so ``e`` is the principal axis of
    ``Sigma_rgb - Sigma_depth_mask`` (the silhouette's anisotropy shrunk by its digitisation
    noise, ``mask_anisotropy_px2``). The silhouette's digitisation (+-0.5 px at its border)
    limits the direction of short streaks of elongated objects (2 m/s, K ~ 7-12 px, an 8 x 6 cm
    box at 1.5-2.5 m in any orientation: median 1.5-2.5 deg, worst seen 4-11 deg; a
    least-squares fit of the blurred silhouette did no better), and a wrong direction lengthens
    the ramps measured along it (speed errors up to 6-9 % there, against under 3.5 % for
    discs). NaN when there is nothing to weigh.
    """
    h, w = mask.shape
    vv, uu = np.mgrid[0:h, 0:w]
    roi = (uu - c0[0]) ** 2 + (vv - c0[1]) ** 2 <= s_max**2
    # the streak: the connected region of visible contrast that touches the depth silhouette
    # (other things in the ring around the object do not enter the moments)
    streak = (roi & (con >= _MOMENT_LEVEL * peak)).astype(np.uint8)
    _, labels = cv2.connectedComponents(streak, connectivity=8)
    keep = np.unique(labels[mask & (streak > 0)])
    keep = keep[keep > 0]
    wts = np.where(np.isin(labels, keep), con, 0.0)
    e_mom = np.full(2, np.nan)
    K_mom = float("nan")
    if wts.sum() > 0 and mask.sum() > 2:
        _, C_rgb = _weighted_cov(wts, uu, vv)
        _, C_obj = _weighted_cov(mask.astype(float), uu, vv)
        # the binary silhouette's covariance carries a digitisation error of a few tenths of a
        # px^2 in its anisotropic part (a disc of 10 px radius: 0.25 px^2 on average, up to
        # 0.8): an anisotropy of that size is dropped (so a round object counts as round),
        # a real one (a 21 x 16 px box: 7.7 px^2) is kept nearly whole, factor 1 - (tau/|A|)^2
        iso = 0.5 * np.trace(C_obj) * np.eye(2)
        A = C_obj - iso
        a_norm = float(np.sqrt(0.5 * np.sum(A * A)))
        if a_norm > 0:
            A *= max(0.0, 1.0 - (cfg.mask_anisotropy_px2 / a_norm) ** 2)
        lam, vec = np.linalg.eigh(C_rgb - (iso + A))
        e_mom = vec[:, 1]
        K_mom = float(math.sqrt(max(0.0, 12.0 * lam[1])))
    return e_mom, K_mom


@dataclass(frozen=True)
class _Streak:
    """The streak along the (unsigned) motion axis ``e``, step 3."""

    center_uv: np.ndarray  # (2,) the midpoint of the two blur edges, px
    E: float  # blur edge to blur edge, px
    W: float  # the depth silhouette's length along e, px (NaN when not measured)
    K_axis: float  # the blur length measured on the axis (E - W when the blur is longer than W)
    d_i_plus: float  # blur edge along +e from the blob's centre, px
    d_i_minus: float  # blur edge along -e, px


def _streak_along(prof: _Profiles, mask: np.ndarray, c0: np.ndarray, e: np.ndarray, peak: float, s_max: float) -> _Streak | None:
    """The blur edges on both sides of the blob's centre ``c0`` along ``e`` (None: not found).

    Where the profiles start: the rays of steps 4-5 start at the centre of the streak (the
    midpoint of the blur edges along the motion axis), the object's mid-exposure position;
    the blob's centre from the depth frame is used for the side test of the sign.
    """
    plus, minus = prof.edges(c0, e, peak)
    if plus is None or minus is None:
        return None
    di_plus, di_minus = plus[1], minus[1]
    streak_center = c0 + 0.5 * (di_plus - di_minus) * e
    E = di_plus + di_minus  # the streak's length along the motion axis
    chord = _mask_chord(mask, c0, e, s_max, prof.cfg.step_px)
    W = float(sum(chord)) if chord is not None else float("nan")  # the object's length (depth)
    D_axis = 0.5 * ((plus[1] - plus[0]) + (minus[1] - minus[0]))
    K_axis = E - W if (np.isfinite(W) and D_axis >= prof.cfg.no_core_ratio * W) else D_axis
    return _Streak(center_uv=streak_center, E=E, W=W, K_axis=K_axis, d_i_plus=di_plus, d_i_minus=di_minus)


def _motion_sign(streak: _Streak, e: np.ndarray, cfg: BlurConfig, direction_hint_uv: np.ndarray | None) -> tuple[float, bool]:
    """The sign of the motion along ``e`` (+1 / -1) and whether it was decided.

    A box-blurred streak is symmetric: which way the object went is only seen from where the
    unblurred object (the depth frame) sits inside the streak. The thesis (after Lin et al.,
    who take the object's starting position as the centre) chooses the side with the longer
    blur from the centre; that is right when depth is captured at the start of the exposure.
    With the depth frame at the fraction ``f = depth_exposure_fraction`` of the exposure, the
    blob's centre sits at (f - 1/2) K along the motion from the streak's centre, so
    d_i(+) - d_i(-) = (1 - 2 f) K (the thesis' rule is f = 0). The sign is decided from the
    measured offset when the expected one is at least ``min_sign_offset_px``, else from
    ``direction_hint_uv`` if given, else left undetermined (the velocity's axis is still right
    and the second frame decides).
    """
    expected = (1.0 - 2.0 * cfg.depth_exposure_fraction) * streak.K_axis
    measured = streak.d_i_plus - streak.d_i_minus
    if abs(expected) >= cfg.min_sign_offset_px and abs(measured) >= 0.5 * abs(expected):
        return math.copysign(1.0, measured * expected), True
    if direction_hint_uv is not None:
        hint = np.asarray(direction_hint_uv, dtype=float)
        if hint.shape != (2,) or not np.linalg.norm(hint) > 0:
            raise ValueError(f"direction_hint_uv: expected a non-zero (2,) image direction, got {hint.tolist()!r}")
        return (1.0 if float(hint @ e) >= 0 else -1.0), True
    return 1.0, False


def _random_rays(
    prof: _Profiles, start: np.ndarray, e: np.ndarray, peak: float, gamma: float, rng: np.random.Generator, cfg: BlurConfig
) -> tuple[np.ndarray, np.ndarray, list[float]] | None:
    """Steps 4-5: ``d_i`` (eq. 11) and ``d_j`` (eq. 12) along ``n`` random directions within
    ``+-gamma`` (rad) of the motion axis ``e`` from the streak's centre; (d_i, d_j, angles) of
    the rays whose edges were found, or None.

    The quarter width: the thesis' gamma (Fig. 11) is not given. ``D`` along a ray at angle
    ``alpha`` off the motion axis is ``K cos(alpha)`` for a disc and ``K / cos(alpha)`` for a
    box, so the rays are drawn within +-10 deg (bias under 0.5 %) by default.
    """
    angles = rng.uniform(-gamma, gamma, cfg.n_directions)
    d_i, d_j, used = [], [], []
    for alpha in angles:
        edges, _ = prof.edges(start, _rot(e, float(alpha)), peak)
        if edges is None:
            continue
        d_j.append(edges[0])  # eq. 12 (distance to the object's edge)
        d_i.append(edges[1])  # eq. 11 (distance to the blur's edge)
        used.append(alpha)
    if not d_i:
        return None
    return np.array(d_i), np.array(d_j), used


def _blur_length(
    D: float, streak: _Streak, K_mom: float, mask: np.ndarray, c0: np.ndarray, e: np.ndarray, s_max: float,
    gamma: float, cfg: BlurConfig,
) -> tuple[float, str]:
    """The blur length K (px) and its regime: ``("core")`` K = D of eq. 13, or ``("no-core")``.

    Blur longer than the object: when the object moves more than its own length during the
    exposure, no pixel is covered all the time: the profile's plateau drops to ``W / K`` of the
    object's contrast, each ramp is ``W`` long and eq. 13 returns ``W``, not ``K``. The depth
    frame (no blur) gives the object's length ``W`` along the motion; when ``D`` reaches
    ``no_core_ratio`` (85 %) of ``W`` the blur length is the streak's full length
    ``E = W + K`` minus the object's, ``K = E - W`` (exact for any ``K`` with a box blur; near
    the switch ``K ~ D ~ W``, so the threshold matters little). The ramps themselves are not
    used there: with few sub-frame renders they are staircases of an odd or small number of
    steps. ``E - W`` is averaged with the moments' ``sqrt(12 lambda)``
    (``no_core_with_moments``): W from the binary silhouette is only good to about +-1 px.

    The random rays pass up to (E / 2) sin(gamma) beside the axis; where the object is shorter
    there (an oblique box's corners) its ramps are cut short too, so the regime is decided on
    the shortest chord the rays see.
    """
    E, W = streak.E, streak.W
    regime = "core"
    K = D
    e_perp = np.array([-e[1], e[0]])
    off = 0.5 * E * math.sin(gamma)
    W_min = W
    for o in (-off, off):
        ch = _mask_chord(mask, c0 + o * e_perp, e, s_max, cfg.step_px)
        if ch is not None:
            W_min = min(W_min, float(sum(ch)))
    if np.isfinite(W) and D >= cfg.no_core_ratio * W_min:
        regime = "no-core"
        K = E - W
        if cfg.no_core_with_moments and np.isfinite(K_mom) and K_mom > 0:
            K = 0.5 * (K + K_mom)
    return K, regime


# ---------------------------------------------------------------------------- the velocity
def blur_velocity(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    blob: DepthBlob,
    camera: PinholeCamera,
    exposure_s: float,
    config: BlurConfig = BlurConfig(),
    rng: np.random.Generator | None = None,
    direction_hint_uv: np.ndarray | None = None,
    background_rgb: np.ndarray | None = None,
) -> BlurVelocity:
    """Position and velocity (camera frame) of ``blob`` from one RGB-D frame (papers/004, Ch. II).

    The blur of :func:`estimate_blur` (steps 1-5), the angle to the image plane (eqs. 14-15,
    :func:`theta_from_depth`), the speed (eq. 17; eqs. 21 and 22 are reported beside it) and
    its in-plane components (eqs. 18-19); ``v_z = 0`` until :func:`refine_with_second_depth`.

    Parameters
    ----------
    rgb : (H, W, 3) colour image with the exposure blur.
    depth_m : (H, W) depth image (m, NaN invalid), registered to ``rgb``, without blur.
    blob : the detection in ``depth_m``.
    camera : the (shared) intrinsics; f_x, f_y in px.
    exposure_s : RGB exposure time T, s (thesis' Kinect: 0.0167).
    background_rgb : the view without the object, or None (:func:`estimate_blur`).
    """
    check_positive("exposure_s", exposure_s)
    d = np.asarray(depth_m, dtype=np.float64)
    if d.shape != blob.mask.shape:
        raise ValueError(f"depth_m: expected shape {blob.mask.shape}, got {d.shape}")
    est = estimate_blur(rgb, blob, config, rng, direction_hint_uv, background_rgb)
    p = np.asarray(blob.p_cam, dtype=float)
    z = float(blob.z_m)
    if not est.success:
        return _failed_velocity(est.reason, est.failure, p, est)
    if not est.blurred or est.K_px <= 0:
        return BlurVelocity(success=True, reason=est.reason, p_cam=p, v_cam=np.zeros(3), speed_mps=0.0,
                            speed_small_angle_mps=0.0, speed_lin_mps=0.0, theta_rad=0.0, vz_known=False, estimate=est)
    e = est.direction_uv
    f_e = focal_along(camera, e)
    m = np.array([e[0] / camera.fx, e[1] / camera.fy]) * f_e  # unit metric direction
    theta = _motion_theta(d, blob, est, z, f_e, config)  # eqs. 14-15
    d_j_px = est.d_j_mean_px
    if not np.isfinite(theta):
        return _failed_velocity("depth difference across the object larger than its size (eq. 15 has no angle)",
                                BlurFailure.NO_ANGLE, p, est)
    V = blur_speed(z, est.K_px, exposure_s, f_e, theta, d_j_px)  # eq. 17
    V_small = blur_speed_small_angle(z, est.K_px, exposure_s, f_e, theta)  # eq. 21
    V_lin = lin_speed(z, est.K_px, exposure_s, f_e)  # eq. 22
    if not np.isfinite(V):
        return _failed_velocity("eq. 17 has no positive speed for this theta", BlurFailure.NO_SPEED, p, est,
                                speed_small_angle_mps=V_small, speed_lin_mps=V_lin, theta_rad=theta)
    # Eqs. 18-19 write v_x = v cos(theta), v_y = v sin(theta) with the same symbol as the
    # out-of-plane angle; we read them as the projection of the in-plane speed V cos(theta) on
    # the image direction of the blur, (v_x, v_y) = V cos(theta) m, with m the unit metric
    # direction of the streak (for f_x != f_y the pixel direction is rescaled by 1/f_x, 1/f_y)
    v_xy = V * math.cos(theta) * m
    v = np.array([v_xy[0], v_xy[1], 0.0])  # v_z = 0 until the second depth frame (Ch. II)
    return BlurVelocity(success=True, reason=est.reason, p_cam=p, v_cam=v, speed_mps=float(V),
                        speed_small_angle_mps=float(V_small), speed_lin_mps=float(V_lin), theta_rad=float(theta),
                        vz_known=False, estimate=est)


def _failed_velocity(
    reason: str, failure: BlurFailure | None, p: np.ndarray, est: BlurEstimate, *, speed_small_angle_mps: float = float("nan"),
    speed_lin_mps: float = float("nan"), theta_rad: float = float("nan"),
) -> BlurVelocity:
    nan = float("nan")
    return BlurVelocity(success=False, reason=reason, failure=failure, p_cam=p, v_cam=np.full(3, np.nan), speed_mps=nan,
                        speed_small_angle_mps=speed_small_angle_mps, speed_lin_mps=speed_lin_mps, theta_rad=theta_rad,
                        vz_known=False, estimate=est)


def _motion_theta(d: np.ndarray, blob: DepthBlob, est: BlurEstimate, z: float, f_e: float, config: BlurConfig) -> float:
    """Eqs. 14-15: the angle (rad) between the motion and the image plane, from the depth image.

    Eqs. 14-15 measure the depth difference across the object, which is the object's slant as
    much as its motion; depths are medians over small windows (read inside the silhouette) and
    differences below ``theta_deadband_sigma`` noise sigmas are taken as 0. ``theta_mode``:
    "depth" (the thesis: centre and the object's edge along the motion), "edges" (the object's
    two edges along the motion) or "zero" (motion parallel to the image plane, Lin et al.).
    NaN when no angle fits (eq. 15).
    """
    e = est.direction_uv
    c_uv = np.asarray(blob.center_uv, float)
    if config.theta_mode == "edges":
        chord = _mask_chord(blob.mask, c_uv, e, est.object_length_px + 8.0, config.step_px)
        if chord is not None:
            a_in = max(chord[0] - 1.5 - config.depth_window_px, 0.0)
            b_in = max(chord[1] - 1.5 - config.depth_window_px, 0.0)
            z_a = _median_depth(d, c_uv + a_in * e, config.depth_window_px, blob.mask)
            z_b = _median_depth(d, c_uv - b_in * e, config.depth_window_px, blob.mask)
            span_m = (a_in + b_in) * z / f_e
            if np.isfinite(z_a) and np.isfinite(z_b) and span_m > 0:
                if abs(z_a - z_b) > config.theta_deadband_sigma * _depth_difference_sigma(config, z):
                    return theta_from_depth(z_a, z_b, span_m)  # eqs. 14-15 across the object
    if config.theta_mode == "depth":
        chord = _mask_chord(blob.mask, c_uv, e, est.object_length_px + 8.0, config.step_px)
        if chord is not None:
            inside = max(chord[0] - 1.5 - config.depth_window_px, 0.0)  # read the edge depth inside the silhouette
            uv_edge = c_uv + inside * e
            z_o = _median_depth(d, c_uv, config.depth_window_px, blob.mask)
            z_j = _median_depth(d, uv_edge, config.depth_window_px, blob.mask)
            d_j_m = inside * z / f_e
            if np.isfinite(z_o) and np.isfinite(z_j) and d_j_m > 0:
                if abs(z_o - z_j) > config.theta_deadband_sigma * _depth_difference_sigma(config, z):
                    return theta_from_depth(z_o, z_j, d_j_m)
    return 0.0


def _depth_difference_sigma(config: BlurConfig, z: float) -> float:
    """Noise sigma (m) of the difference of two depth medians over (2h + 1)^2 pixels at depth z:
    Kinect sigma ``coeff z^2`` per pixel, a median's 1.2533 / sqrt(n) of it, sqrt(2) for the
    difference."""
    n_win = (2 * config.depth_window_px + 1) ** 2
    return math.sqrt(2.0) * 1.2533 * config.depth_noise_coeff * z * z / math.sqrt(n_win)


def refine_with_second_depth(
    first: BlurVelocity,
    z2_m: float,
    dt_s: float,
    p2_cam: np.ndarray | None = None,
    correct_perspective: bool = True,
) -> BlurVelocity:
    """Eq. 23: ``v_z = (z_2 - z_1) / T`` from the second depth frame ``dt_s`` later.

    Parameters
    ----------
    first : the one-frame estimate (its ``p_cam[2]`` is z_1).
    z2_m : the object's depth in the second frame, m.
    dt_s : time between the two depth frames, s (1/30 for the Kinect).
    p2_cam : (3,) the second position, m; when given, its position replaces the first one.
    correct_perspective : also remove the image motion caused by v_z (an object off the
        optical axis moving in depth also moves across the image: ``X_dot = Z u_dot / f +
        (X / Z) Z_dot``); the thesis keeps the blur's in-plane velocity as it is.

    >>> one = BlurVelocity(success=True, reason="ok", p_cam=np.array([0.0, 0.0, 2.0]),
    ...                    v_cam=np.array([3.0, 0.0, 0.0]), speed_mps=3.0, speed_small_angle_mps=3.0,
    ...                    speed_lin_mps=3.0, theta_rad=0.0, vz_known=False, estimate=BlurEstimate(True, "ok"))
    >>> two = refine_with_second_depth(one, z2_m=1.9, dt_s=0.05)
    >>> np.round(two.v_cam, 3).tolist(), two.vz_known
    ([3.0, 0.0, -2.0], True)
    """
    check_positive("dt_s", dt_s)
    z1 = float(first.p_cam[2])
    vz = (float(z2_m) - z1) / dt_s  # eq. 23
    v = first.v_cam.copy()
    if correct_perspective and first.success:
        v[0] += first.p_cam[0] / z1 * vz
        v[1] += first.p_cam[1] / z1 * vz
    v[2] = vz
    p = first.p_cam.copy() if p2_cam is None else np.asarray(p2_cam, dtype=float)
    return replace(first, p_cam=p, v_cam=v, vz_known=True)
