"""Segmentation of a textureless deformable object (dough) in RGB-D, with the lecture's temporal
coherence (issue 14; lecture 000, slide 36/54: "prior segmentation of the object"; the slide
before 40/54 (39/54 by their order; its number is not in the text):
"temporal coherence by adapting frame-by-frame the segmented area to a strip around the contour
... faster").

A pixel is the object's when its colour is in an HSV box (OpenCV's H in [0, 180), S and V in
[0, 255]) and its depth is valid and within ``[min_depth_m, max_depth_m]``.

- ``mode="full"``: every pixel is classified (``cv2.inRange`` on the HSV image).
- ``mode="strip"`` (the lecture's): with the last frame's mask ``M``, only the pixels of the
  strip ``dilate(M, s) & ~erode(M, s)`` (``s = strip_px``) are classified; ``erode(M, s)`` is kept
  as it was, so the mask follows the contour as long as it moves by less than ``s`` pixels a
  frame. When the classified strip touches its own outer edge (the contour has run out of it) or
  the mask is empty, the frame is classified in full. An occluder that enters the interior
  without crossing the contour is not seen by the mask: the tracker's visibility test on the
  measured depth (:func:`vismanip.estimation.mesh_visibility.visible_nodes`) still keeps the
  nodes it hides out of the correspondences.

The image is classified on the grid of every ``stride``-th row and column only (the pixels the
cloud is made of: the mask is that grid's, ``(ceil(H / stride), ceil(W / stride))``, and the strip's
width ``strip_px`` is counted in full-resolution pixels); the cloud is the mask's pixels
back-projected (``z K^-1 (u, v, 1)``, toss report eq. 14) into ``world`` through ``T_world_cam``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_positive

__all__ = ["DoughSegmenterConfig", "DoughSegmenter", "Segmentation"]


@dataclass(frozen=True)
class DoughSegmenterConfig:
    """Tuning of :class:`DoughSegmenter`.

    Attributes
    ----------
    hsv_low, hsv_high : the object's colour box (H 0-180, S, V 0-255; inclusive).
    min_depth_m, max_depth_m : the valid depth range, m.
    mode : ``"full"`` or ``"strip"`` (module doc).
    strip_px : the strip's half-width, px (>= 1).
    stride : the classification and back-projection grid: every ``stride``-th row and column (>= 1).
    min_pixels : fewer mask pixels (on the grid) than this is a failure (the object is lost).
    """

    hsv_low: tuple[int, int, int] = (10, 30, 90)  # V down to 90: the faces turned away from the light
    hsv_high: tuple[int, int, int] = (30, 120, 255)
    min_depth_m: float = 0.1
    max_depth_m: float = 3.0
    mode: str = "full"
    strip_px: int = 6
    stride: int = 2
    min_pixels: int = 50

    def __post_init__(self) -> None:
        for name in ("hsv_low", "hsv_high"):
            v = getattr(self, name)
            if len(v) != 3 or not all(0 <= int(c) <= 255 for c in v):
                raise ValueError(f"DoughSegmenterConfig.{name}: expected three integers in [0, 255], got {v!r}")
        check_positive("DoughSegmenterConfig.max_depth_m", self.max_depth_m)
        if not 0 <= self.min_depth_m < self.max_depth_m:
            raise ValueError(f"DoughSegmenterConfig.min_depth_m: expected a value in [0, max_depth_m), got {self.min_depth_m!r}")
        if self.mode not in ("full", "strip"):
            raise ValueError(f"DoughSegmenterConfig.mode: expected 'full' or 'strip', got {self.mode!r}")
        for name in ("strip_px", "stride", "min_pixels"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"DoughSegmenterConfig.{name}: expected an integer >= 1, got {v!r}")


@dataclass(frozen=True)
class Segmentation:
    """One frame's segmentation: ``success`` / ``reason``; ``mask`` (ceil(H / stride), ceil(W /
    stride)) bool, the object's pixels on the classification grid; ``cloud_world``
    (P, 3) m; ``classified_px`` the pixels whose colour and depth were tested; ``full`` whether
    the whole frame was classified."""

    success: bool
    reason: str
    mask: np.ndarray
    cloud_world: np.ndarray
    classified_px: int
    full: bool


class DoughSegmenter:
    """Colour-and-depth segmentation with contour-strip temporal coherence (module doc)."""

    def __init__(self, config: DoughSegmenterConfig = DoughSegmenterConfig()) -> None:
        self.config = config
        self._mask: np.ndarray | None = None
        k = 2 * max(int(round(config.strip_px / config.stride)), 1) + 1  # the strip on the classification grid
        self._kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        self._rays: tuple | None = None

    def reset(self) -> None:
        """Forget the last mask (the next frame is classified in full)."""
        self._mask = None

    def _classify(self, rgb: np.ndarray, depth: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
        cfg = self.config
        if where is None:
            hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
            colour = cv2.inRange(hsv, np.array(cfg.hsv_low, np.uint8), np.array(cfg.hsv_high, np.uint8)) > 0
            with np.errstate(invalid="ignore"):
                return colour & (depth >= cfg.min_depth_m) & (depth <= cfg.max_depth_m)
        out = np.zeros(depth.shape, dtype=bool)
        v, u = np.nonzero(where)
        if len(v) == 0:
            return out
        hsv = cv2.cvtColor(rgb[v, u][None], cv2.COLOR_RGB2HSV)[0]
        lo, hi = np.array(cfg.hsv_low), np.array(cfg.hsv_high)
        d = depth[v, u]
        with np.errstate(invalid="ignore"):
            ok = np.all((hsv >= lo) & (hsv <= hi), axis=1) & (d >= cfg.min_depth_m) & (d <= cfg.max_depth_m)
        out[v[ok], u[ok]] = True
        return out

    def segment(self, rgb: np.ndarray, depth_m: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray) -> Segmentation:
        """Segment one RGB-D frame: ``rgb`` (H, W, 3) uint8, ``depth_m`` (H, W) m (NaN invalid),
        the camera and its pose ``T_world_cam`` (4, 4)."""
        cfg = self.config
        rgb = np.asarray(rgb)
        depth = np.asarray(depth_m, dtype=np.float64)
        if rgb.shape != (camera.height, camera.width, 3) or rgb.dtype != np.uint8:
            raise ValueError(f"rgb: expected ({camera.height}, {camera.width}, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if depth.shape != (camera.height, camera.width):
            raise ValueError(f"depth_m: expected shape ({camera.height}, {camera.width}), got {depth.shape}")
        st = int(cfg.stride)
        rgb_s, depth_s = rgb[::st, ::st], depth[::st, ::st]
        full = cfg.mode == "full" or self._mask is None or not self._mask.any()
        if not full:
            m8 = self._mask.astype(np.uint8)
            outer = cv2.dilate(m8, self._kernel) > 0
            inner = cv2.erode(m8, self._kernel) > 0
            strip = outer & ~inner
            hit = self._classify(rgb_s, depth_s, strip)
            edge = outer & ~(cv2.erode(outer.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
            if (hit & edge).any():  # the contour reached the strip's outer edge: start again
                full = True
            else:
                mask, classified = inner | hit, int(strip.sum())
        if full:
            mask, classified = self._classify(np.ascontiguousarray(rgb_s), depth_s), int(depth_s.size)
        self._mask = mask
        n = int(mask.sum())
        if n < cfg.min_pixels:
            return Segmentation(success=False, reason=f"object lost: {n} pixels (< {cfg.min_pixels})", mask=mask,
                                cloud_world=np.zeros((0, 3)), classified_px=classified, full=full)
        cloud = self._back_project(mask, depth_s, camera, np.asarray(T_world_cam, dtype=float))
        return Segmentation(success=True, reason="", mask=mask, cloud_world=cloud, classified_px=classified, full=full)

    def _back_project(self, mask: np.ndarray, depth: np.ndarray, camera: PinholeCamera, T: np.ndarray) -> np.ndarray:
        s = int(self.config.stride)
        if self._rays is None or self._rays[0] != (camera, s):
            v, u = np.mgrid[0:camera.height:s, 0:camera.width:s]
            self._rays = ((camera, s), (u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy)
        _, rx, ry = self._rays
        m = mask
        z = depth[m]
        pc = np.stack([rx[m] * z, ry[m] * z, z], axis=1)
        return pc @ T[:3, :3].T + T[:3, 3]
