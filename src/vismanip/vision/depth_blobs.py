"""Detection of a thrown object in a depth image by blob area (thesis papers/004, Ch. II and IV).

The thesis' detector (Ch. IV, "we take advantage of the area size that each object has in the
depth image"; Fig. 31), :func:`detect_depth_blob`:

1. segment the depth image (:func:`foreground_mask`);
2. take the outer contours of the foreground and keep those whose area at their depth is in
   the thesis' range 1600-6400 mm^2 ("the area size is a function of depth", :func:`blob_area_mm2`);
3. fit the kept contour inside a minimum-area rectangle: its centre is the object's position
   in the image (eq. 6), its rotation ``beta`` is used by the blur analysis (Ch. II, Fig. 10-11);
4. read the depth at the centre pixel (eqs. 46-47) and compute the position in the camera
   frame (eqs. 7-11, :func:`pixel_to_camera`; lens distortion ignored, as in the thesis).

Pixel convention: integer (u, v) are pixel centres (that of
:class:`~vismanip.camera.pinhole.PinholeCamera` and of OpenCV's contour coordinates).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..camera.pinhole import PinholeCamera

__all__ = [
    "THESIS_AREA_RANGE_MM2",
    "DepthBlob",
    "DepthDetection",
    "foreground_mask",
    "blob_area_mm2",
    "pixel_to_camera",
    "detect_depth_blob",
]

log = logging.getLogger(__name__)

THESIS_AREA_RANGE_MM2 = (1600.0, 6400.0)  # papers/004, Ch. IV


@dataclass(frozen=True)
class DepthBlob:
    """One depth blob and its fitted rectangle.

    Attributes
    ----------
    center_uv : (2,) centre of the minimum-area rectangle, px.
    size_px : (2,) the rectangle's side lengths (OpenCV's (w, h): w along ``beta``), px.
    beta_rad : rotation of the rectangle's first side (length ``size_px[0]``) from the image
        u axis towards v, rad (OpenCV's ``minAreaRect`` angle; OpenCV 5 gives [-pi/2, 0)); the
        blur analysis aligns the object by it (Fig. 10).
    area_px : pixels enclosed by the contour.
    area_mm2 : that area at the blob's depth, mm^2 (``A_px z^2 / (f_x f_y)`` x 1e6).
    depth_m : the blob's median depth, m.
    z_m : depth used for the position: the centre pixel's (eq. 46-47) or the median, m.
    z_from_center_pixel : whether ``z_m`` is the centre pixel's depth.
    p_cam : (3,) position in the optical camera frame, m (eqs. 7-11).
    contour : (N, 2) contour points, px.
    mask : (H, W) bool, the pixels of the blob.
    """

    center_uv: np.ndarray
    size_px: np.ndarray
    beta_rad: float
    area_px: float
    area_mm2: float
    depth_m: float
    z_m: float
    z_from_center_pixel: bool
    p_cam: np.ndarray
    contour: np.ndarray
    mask: np.ndarray = field(repr=False)

    @property
    def axes_uv(self) -> np.ndarray:
        """(2, 2) unit vectors of the rectangle's sides (rows), image coordinates."""
        c, s = math.cos(self.beta_rad), math.sin(self.beta_rad)
        return np.array([[c, s], [-s, c]])


@dataclass(frozen=True)
class DepthDetection:
    """Result of :func:`detect_depth_blob`.

    ``success`` (alias ``found``) when a blob in the area range was found; ``blob`` is the
    chosen one, ``candidates`` every blob in range (largest first), ``n_contours`` the number
    of contours looked at; ``reason`` says why nothing was found.
    """

    success: bool
    reason: str
    blob: DepthBlob | None
    candidates: tuple[DepthBlob, ...] = ()
    n_contours: int = 0
    rejected_areas_mm2: tuple[float, ...] = ()

    @property
    def found(self) -> bool:
        return self.success


def _check_depth(depth_m: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    d = np.asarray(depth_m)
    if d.ndim != 2:
        raise ValueError(f"depth_m: expected an (H, W) depth image in metres, got shape {d.shape}")
    if d.shape != (camera.height, camera.width):
        raise ValueError(
            f"depth_m: expected shape ({camera.height}, {camera.width}) to match the camera, got {d.shape}"
        )
    return d.astype(np.float64)


def foreground_mask(
    depth_m: np.ndarray,
    background_m: np.ndarray | float | None = None,
    margin_m: float = 0.10,
    min_depth_m: float = 0.8,
    max_depth_m: float = 4.0,
) -> np.ndarray:
    """Pixels (H, W) bool with valid depth, inside ``[min_depth_m, max_depth_m]`` and, when a
    background is given, closer than it by more than ``margin_m``.

    The object is valid depth closer than the background: the thesis accumulates "the depth
    pixels as separate contour areas" but does not write down how the pixels are selected; we
    use either a background depth (scalar or per-pixel image) minus a margin, or a depth window,
    as is usual for a fixed RGB-D camera in front of a static scene.

    Parameters
    ----------
    depth_m : (H, W) depth, m, NaN (or <= 0) where invalid.
    background_m : None, a scalar depth (m) or an (H, W) background depth image (m, NaN where
        the background has no return: any valid depth there counts as foreground).

    >>> d = np.array([[2.0, 3.5, np.nan], [0.5, 3.4, 3.0]])
    >>> foreground_mask(d, background_m=3.5).astype(int).tolist()
    [[1, 0, 0], [0, 0, 1]]
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if not margin_m >= 0:
        raise ValueError(f"foreground_mask: margin_m must be >= 0 m, got {margin_m!r}")
    if not 0 <= min_depth_m < max_depth_m:
        raise ValueError(
            f"foreground_mask: expected 0 <= min_depth_m < max_depth_m (m), got {min_depth_m!r}, {max_depth_m!r}"
        )
    with np.errstate(invalid="ignore"):
        fg = np.isfinite(d) & (d > 0) & (d >= min_depth_m) & (d <= max_depth_m)
        if background_m is not None:
            bg = np.asarray(background_m, dtype=np.float64)
            if bg.ndim not in (0, 2) or (bg.ndim == 2 and bg.shape != d.shape):
                raise ValueError(
                    f"foreground_mask: background_m must be a scalar or of shape {d.shape}, got shape {bg.shape}"
                )
            far = ~np.isfinite(bg) | (bg <= 0)
            fg &= far | (d < bg - margin_m)
    return fg


def blob_area_mm2(area_px: float, z_m: float, camera: PinholeCamera) -> float:
    """Area (mm^2) of ``area_px`` pixels of a fronto-parallel surface at depth ``z_m`` (m):
    a pixel covers ``(z / f_x) x (z / f_y)`` m^2 there (``A_mm2 = A_px (z / f_x)(z / f_y) 1e6``).

    >>> round(blob_area_mm2(400, 2.0, PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5)), 3)
    6400.0
    """
    return float(area_px) * (z_m / camera.fx) * (z_m / camera.fy) * 1e6


def pixel_to_camera(u: float, v: float, z_m: float, camera: PinholeCamera) -> np.ndarray:
    """Eqs. 7-11 of the thesis (papers/004): ``x = (u - c_x) z / f_x``, ``y = (v - c_y) z / f_y``, (3,) m
    in the optical frame (distortion ignored, as in the thesis).

    >>> pixel_to_camera(419.5, 239.5, 2.0, PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5)).tolist()
    [0.4, 0.0, 2.0]
    """
    x_i = (u - camera.cx) / camera.fx  # eq. 7
    y_i = (v - camera.cy) / camera.fy  # eq. 8
    return np.array([x_i * z_m, y_i * z_m, z_m])  # eqs. 9-11


def detect_depth_blob(
    depth_m: np.ndarray,
    camera: PinholeCamera,
    background_m: np.ndarray | float | None = None,
    margin_m: float = 0.10,
    min_depth_m: float = 0.8,
    max_depth_m: float = 4.0,
    area_range_mm2: tuple[float, float] = THESIS_AREA_RANGE_MM2,
    open_px: int = 1,
) -> DepthDetection:
    """Find the thrown object in a depth image (papers/004, Ch. IV, Fig. 31; module doc).

    Parameters
    ----------
    depth_m : (H, W) depth image, m, NaN where invalid; registered to ``camera``.
    camera : intrinsics of the (registered) depth image.
    background_m, margin_m, min_depth_m, max_depth_m : the segmentation, see
        :func:`foreground_mask`.
    area_range_mm2 : accepted blob areas at their depth, mm^2 (thesis: 1600-6400).
    open_px : radius of a morphological opening that removes isolated noisy pixels (0: off).

    Returns
    -------
    DepthDetection; ``reason`` is "no foreground pixels", "no blob in the area range ..." when
    nothing is found. With several blobs in range the largest is taken.

    A 7 x 7 cm square 2 m away (1 cm per pixel) in front of a wall at 3.5 m:

    >>> cam = PinholeCamera(160, 120, 200.0, 200.0, 79.5, 59.5)
    >>> depth = np.full((120, 160), 3.5)
    >>> depth[50:57, 70:77] = 2.0
    >>> det = detect_depth_blob(depth, cam, background_m=3.5, open_px=0)
    >>> det.success, det.blob.area_px, round(det.blob.area_mm2), np.round(det.blob.p_cam, 3).tolist()
    (True, 49.0, 4900, [-0.065, -0.065, 2.0])
    """
    d = _check_depth(depth_m, camera)
    lo, hi = (float(a) for a in area_range_mm2)
    if not 0 <= lo < hi:
        raise ValueError(f"detect_depth_blob: area_range_mm2 must be (low, high) with 0 <= low < high, got {area_range_mm2!r}")
    if not isinstance(open_px, (int, np.integer)) or open_px < 0:
        raise ValueError(f"detect_depth_blob: open_px must be an integer >= 0 (px), got {open_px!r}")
    # step 1: the foreground, cleaned of isolated noisy pixels
    fg = foreground_mask(d, background_m, margin_m, min_depth_m, max_depth_m).astype(np.uint8)
    if open_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * open_px + 1, 2 * open_px + 1))
        fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, k)
    if not fg.any():
        return DepthDetection(success=False, reason="no foreground pixels", blob=None)
    # step 2: the contours, kept by their area at their depth
    contours, _ = cv2.findContours(fg, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    blobs: list[DepthBlob] = []
    rejected: list[float] = []
    for cnt in contours:
        area = _contour_area(cnt, fg, d, camera)
        if area is None:
            continue
        mask, area_px, depth_med, area_mm2 = area
        if not lo <= area_mm2 <= hi:
            rejected.append(area_mm2)
            continue
        blobs.append(_rectangle_blob(cnt, mask, d, camera, area_px, area_mm2, depth_med))  # steps 3-4
    if not blobs:
        shown = ", ".join(f"{a:.0f}" for a in sorted(rejected)[-5:])
        return DepthDetection(
            success=False,
            reason=f"no blob in the area range {lo:.0f}-{hi:.0f} mm^2 ({len(contours)} contours; areas {shown} mm^2)",
            blob=None, candidates=(), n_contours=len(contours), rejected_areas_mm2=tuple(rejected),
        )
    blobs.sort(key=lambda b: b.area_px, reverse=True)
    if len(blobs) > 1:
        log.debug("detect_depth_blob: %d blobs in range, taking the largest", len(blobs))
    return DepthDetection(success=True, reason="ok", blob=blobs[0], candidates=tuple(blobs), n_contours=len(contours),
                          rejected_areas_mm2=tuple(rejected))


def _contour_area(
    cnt: np.ndarray, fg: np.ndarray, d: np.ndarray, camera: PinholeCamera
) -> tuple[np.ndarray, float, float, float] | None:
    """Step 2 for one contour: its pixels (mask), their number, median depth (m) and area at
    that depth (mm^2, :func:`blob_area_mm2`); None under 3 px.

    The area of a contour is the number of pixels it encloses (the thesis does not say how it
    measures it; ``cv2.contourArea`` of the pixel-centre polygon misses half a pixel all
    around, 10-15 % on a blob of 200 px); its depth is the median depth inside it.
    """
    mask8 = np.zeros_like(fg)
    cv2.drawContours(mask8, [cnt], -1, 1, thickness=cv2.FILLED)
    mask = (mask8 > 0) & (fg > 0)
    area_px = float(mask.sum())  # pixels enclosed
    if area_px < 3:
        return None
    depth_med = float(np.median(d[mask]))
    return mask, area_px, depth_med, blob_area_mm2(area_px, depth_med, camera)


def _rectangle_blob(
    cnt: np.ndarray, mask: np.ndarray, d: np.ndarray, camera: PinholeCamera, area_px: float, area_mm2: float, depth_med: float
) -> DepthBlob:
    """Steps 3-4: the contour's minimum-area rectangle, whose centre is the object's position
    in the image (eq. 6) and whose rotation ``beta`` the blur analysis uses (Ch. II, Fig.
    10-11); the depth at the centre pixel (eqs. 46-47, rounded to the nearest pixel) and the
    position in the camera frame (eqs. 7-11). When the centre pixel has no valid depth or lies
    outside the blob (a ring-shaped cup), the blob's median depth is used."""
    (cu, cv_), (w, h), angle_deg = cv2.minAreaRect(cnt.reshape(-1, 2).astype(np.float32))
    iu, iv = int(round(cu)), int(round(cv_))  # eq. 46: the centre pixel
    z_c = d[iv, iu] if (0 <= iv < d.shape[0] and 0 <= iu < d.shape[1]) else np.nan
    from_center = bool(np.isfinite(z_c) and mask[iv, iu])
    z = float(z_c) if from_center else depth_med
    return DepthBlob(
        center_uv=np.array([cu, cv_], dtype=float),
        size_px=np.array([w, h], dtype=float),
        beta_rad=math.radians(angle_deg),
        area_px=area_px,
        area_mm2=area_mm2,
        depth_m=depth_med,
        z_m=z,
        z_from_center_pixel=from_center,
        p_cam=pixel_to_camera(cu, cv_, z, camera),
        contour=cnt.reshape(-1, 2).astype(float),
        mask=mask,
    )
