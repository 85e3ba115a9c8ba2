"""Coloured blobs by HSV thresholding: the ball and the arm's head and wrist markers.

Reference: Deguchi, Sakurai, Ushida (papers/002), Sec. III-A: "color-based ball extraction
algorithm (details are omitted in this paper), and then the image coordinates of the ball and
the head were read out in real time" (320x240 at 30 fps). The details being omitted, we use
the common method: convert to HSV, threshold each colour's box (hue may wrap through red),
keep the largest 8-connected component inside an optional region of interest, and take its
centroid from the image moments (m10/m00, m01/m00). By default (``weighted=True``) the
moments are weighted by each blob pixel's saturation x value, which lets the anti-aliased rim
count by how much of the colour it holds: on anti-aliased discs of radius 3-10 px the mean
centroid error is 0.02-0.03 px (max 0.10 px), against 0.06-0.12 px (max 0.29 px) for plain
binary moments (tests/vision/test_color_markers.py, 200 discs per radius).

Pixel convention: integer coordinates at pixel centres, u right, v down (as camera.pinhole).
Colours: OpenCV's 8-bit HSV, H in [0, 180), S and V in [0, 255]. Input images are RGB
(``Frame.rgb``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import cv2
import numpy as np

from ..config import check_nonnegative, check_positive

__all__ = ["HSVRange", "BlobConfig", "BlobDetection", "rgb_to_hsv", "detect_color_blob", "detect_color_blobs"]


@dataclass(frozen=True)
class HSVRange:
    """A box in OpenCV HSV space (H in [0, 180), S, V in [0, 255]).

    ``h_min > h_max`` means the hue range wraps through 0 (red): H >= h_min or H <= h_max.
    """

    h_min: int
    h_max: int
    s_min: int = 80
    s_max: int = 255
    v_min: int = 60
    v_max: int = 255

    def __post_init__(self) -> None:
        for name, hi in (("h_min", 179), ("h_max", 179), ("s_min", 255), ("s_max", 255), ("v_min", 255), ("v_max", 255)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= hi:
                raise ValueError(f"HSVRange.{name}: expected an integer in [0, {hi}], got {v!r}")
        if self.s_min > self.s_max or self.v_min > self.v_max:
            raise ValueError(
                f"HSVRange: expected s_min <= s_max and v_min <= v_max, got s [{self.s_min}, {self.s_max}], v [{self.v_min}, {self.v_max}]"
            )

    @classmethod
    def around_rgb(cls, rgb: tuple[int, int, int], hue_tol: int = 12, s_min: int = 80, v_min: int = 60) -> HSVRange:
        """The range around the hue of an RGB colour (0-255 each), +-``hue_tol`` (OpenCV units)."""
        px = np.array([[rgb]], dtype=np.uint8)
        h = int(cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[0, 0, 0])
        if not 0 < hue_tol < 90:
            raise ValueError(f"HSVRange.around_rgb: expected hue_tol in (0, 90), got {hue_tol!r}")
        return cls((h - hue_tol) % 180, (h + hue_tol) % 180, s_min, 255, v_min, 255)

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """uint8 mask (H, W), 255 inside the range, of an HSV image (H, W, 3) uint8."""
        lo_sv, hi_sv = (self.s_min, self.v_min), (self.s_max, self.v_max)
        if self.h_min <= self.h_max:
            return cv2.inRange(hsv, np.array([self.h_min, *lo_sv], np.uint8), np.array([self.h_max, *hi_sv], np.uint8))
        a = cv2.inRange(hsv, np.array([self.h_min, *lo_sv], np.uint8), np.array([179, *hi_sv], np.uint8))
        b = cv2.inRange(hsv, np.array([0, *lo_sv], np.uint8), np.array([self.h_max, *hi_sv], np.uint8))
        return cv2.bitwise_or(a, b)


@dataclass(frozen=True)
class BlobConfig:
    """Blob acceptance.

    Parameters
    ----------
    min_area_px, max_area_px : accepted area of the largest component, px^2.
    weighted : weight the moments by S*V inside the blob (uses the anti-aliased rim);
        False: plain binary moments.
    """

    min_area_px: float = 4.0
    max_area_px: float = math.inf
    weighted: bool = True

    def __post_init__(self) -> None:
        check_nonnegative("BlobConfig.min_area_px", self.min_area_px)
        check_positive("BlobConfig.max_area_px", self.max_area_px)
        if self.max_area_px < self.min_area_px:
            raise ValueError(f"BlobConfig: expected min_area_px <= max_area_px, got {self.min_area_px!r} > {self.max_area_px!r}")


@dataclass(frozen=True)
class BlobDetection:
    """A coloured blob in one image.

    Attributes
    ----------
    found : whether a blob was accepted.
    reason : why not ("" when found).
    uv : (2,) centroid, px (NaN when not found).
    area_px : pixel count of the blob (of the largest candidate when rejected), px^2.
    bbox : (u0, v0, width, height) of the blob in px (integers), or None.
    n_components : connected components of the colour inside the region searched.
    """

    found: bool
    reason: str
    uv: np.ndarray
    area_px: float
    bbox: tuple[int, int, int, int] | None
    n_components: int


def _not_found(reason: str, area: float = 0.0, n: int = 0) -> BlobDetection:
    return BlobDetection(found=False, reason=reason, uv=np.full(2, np.nan), area_px=float(area), bbox=None, n_components=n)


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """HSV image (H, W, 3) uint8 (OpenCV ranges) of an RGB image (H, W, 3) uint8."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an RGB image (H, W, 3) uint8, got shape {rgb.shape} dtype {rgb.dtype}")
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)


def _roi_slices(shape: tuple[int, int], roi: tuple[int, int, int, int] | None) -> tuple[int, int, int, int]:
    H, W = shape
    if roi is None:
        return 0, 0, W, H
    u0, v0, u1, v1 = (int(x) for x in roi)
    u0, v0, u1, v1 = max(0, u0), max(0, v0), min(W, u1), min(H, v1)
    return u0, v0, u1, v1


def _detect_in_hsv(
    hsv: np.ndarray, color: HSVRange, config: BlobConfig, roi: tuple[int, int, int, int] | None
) -> BlobDetection:
    u0, v0, u1, v1 = _roi_slices(hsv.shape[:2], roi)
    if u1 <= u0 or v1 <= v0:
        return _not_found(f"region of interest {roi!r} is empty inside the {hsv.shape[1]}x{hsv.shape[0]} image")
    sub = hsv[v0:v1, u0:u1]
    mask = color.mask(sub)
    if cv2.countNonZero(mask) == 0:
        return _not_found("no pixel in the colour range")
    n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    k = int(np.argmax(areas)) + 1
    area = float(stats[k, cv2.CC_STAT_AREA])
    if area < config.min_area_px:
        return _not_found(f"largest blob has {area:.0f} px, below min_area_px = {config.min_area_px:g}", area, n_labels - 1)
    if area > config.max_area_px:
        return _not_found(f"largest blob has {area:.0f} px, above max_area_px = {config.max_area_px:g}", area, n_labels - 1)
    x, y, w, h = (int(stats[k, i]) for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    blob = (labels[y : y + h, x : x + w] == k).astype(np.float32)
    if config.weighted:
        s = sub[y : y + h, x : x + w, 1].astype(np.float32)
        v = sub[y : y + h, x : x + w, 2].astype(np.float32)
        blob = blob * s * v
    # image moments m00, m10, m01 with numpy: cv2.moments would read an (N, 2) or (2, N)
    # float array (a blob 2 px wide or high) as a list of N points, not as an image
    m00 = float(blob.sum(dtype=np.float64))
    if m00 <= 0:
        return _not_found("blob has zero mass", area, n_labels - 1)
    m10 = float(blob.sum(axis=0, dtype=np.float64) @ np.arange(w))
    m01 = float(blob.sum(axis=1, dtype=np.float64) @ np.arange(h))
    uv = np.array([u0 + x + m10 / m00, v0 + y + m01 / m00])
    return BlobDetection(found=True, reason="", uv=uv, area_px=area, bbox=(u0 + x, v0 + y, w, h), n_components=n_labels - 1)


def detect_color_blob(
    rgb: np.ndarray,
    color: HSVRange,
    config: BlobConfig = BlobConfig(),
    roi: tuple[int, int, int, int] | None = None,
) -> BlobDetection:
    """The largest blob of one colour.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 RGB image.
    color : its HSV range.
    config : area limits and moment weighting.
    roi : optional search window ``(u0, v0, u1, v1)`` px (u1, v1 exclusive), clipped to the
        image: a dynamic window around the predicted position keeps the search fast and
        ignores look-alikes elsewhere.

    Returns
    -------
    BlobDetection (centroid in full-image pixels).

    A red 6 x 4 px patch on grey:

    >>> img = np.full((40, 60, 3), 128, np.uint8)
    >>> img[10:14, 20:26] = (220, 20, 20)
    >>> det = detect_color_blob(img, HSVRange(170, 10), BlobConfig(min_area_px=4))
    >>> det.found, det.uv.round(2).tolist(), det.area_px, det.bbox
    (True, [22.5, 11.5], 24.0, (20, 10, 6, 4))
    """
    return _detect_in_hsv(rgb_to_hsv(rgb), color, config, roi)


def detect_color_blobs(
    rgb: np.ndarray,
    colors: Mapping[str, HSVRange],
    config: BlobConfig | Mapping[str, BlobConfig] = BlobConfig(),
    rois: Mapping[str, tuple[int, int, int, int] | None] | None = None,
) -> dict[str, BlobDetection]:
    """Several colours at once (one HSV conversion): e.g. ``{"ball": ..., "head": ..., "wrist": ...}``.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 RGB image.
    colors : name -> HSV range.
    config : one BlobConfig for all, or name -> BlobConfig.
    rois : name -> search window (u0, v0, u1, v1) px or None.

    Returns
    -------
    name -> BlobDetection
    """
    hsv = rgb_to_hsv(rgb)
    out = {}
    for name, color in colors.items():
        cfg = config[name] if isinstance(config, Mapping) else config
        roi = None if rois is None else rois.get(name)
        out[name] = _detect_in_hsv(hsv, color, cfg, roi)
    return out
