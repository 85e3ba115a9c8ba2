"""The object's outer contour in an image (paper 001, Dune et al., Sec. III-B.1).

The paper extracts the edge points of the object in each view with a parametric active
contour [2, 13] initialised from "an initial box almost surrounding the object", under two
assumptions: the object is entirely seen, and it can be segmented from the scene without a
model of its appearance. The conic of those points (eq. 6) is then fitted
(:func:`vismanip.estimation.conic_fit.fit_conic`).

- :func:`mask_edge_points`: the edge points of a binary mask (the largest outer contour, by
  ``cv2.findContours``), e.g. from a renderer's segmentation or a silhouette rasteriser;
- :func:`contour_from_box`: the contour of the object inside a box in a real image, without a
  mask. We use OpenCV's GrabCut (Rother, Kolmogorov, Blake, SIGGRAPH 2004) initialised with
  the box, then the largest outer contour of the foreground. This is not the paper's
  parametric snake; it is a region-based contour that starts from the same input (a box
  around the object) and makes the same assumption (the object separable from its
  surroundings, here by colour statistics, with no model). We chose it because an edge-driven
  snake started from a box locks onto the strongest edges inside it (texture, clutter, the
  table's edge) unless its balloon force and smoothness are tuned per scene, while a graph
  cut over colour models finds the whole region in one call; for the conic only the outer
  boundary matters, which is what the largest foreground contour gives.

Pixel coordinates ``uv`` (u right, v down); ``findContours`` returns the centres of the
boundary pixels of the mask, i.e. about half a pixel inside the true edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["ContourResult", "contour_from_box", "mask_edge_points"]


@dataclass(frozen=True)
class ContourResult:
    """Edge points of one object.

    Attributes
    ----------
    success, reason : outcome ("" on success).
    uv : (N, 2) edge points, px (empty on failure).
    mask : (H, W) bool foreground mask (None where not computed).
    """

    success: bool
    reason: str
    uv: np.ndarray
    mask: np.ndarray | None = None


def _check_mask(mask: np.ndarray) -> np.ndarray:
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask: expected a (H, W) binary image, got shape {m.shape}")
    return (m > 0).astype(np.uint8)


def mask_edge_points(mask: np.ndarray, max_points: int | None = 400) -> np.ndarray:
    """Edge points (N, 2) px of the largest outer contour of a binary ``mask`` (H, W), in
    contour order, evenly subsampled to at most ``max_points`` (None: all). Empty (0, 2) when
    the mask is empty.

    >>> m = np.zeros((40, 60), np.uint8)
    >>> m[10:30, 20:50] = 1
    >>> uv = mask_edge_points(m)
    >>> uv.min(axis=0), uv.max(axis=0), len(uv)
    (array([20., 10.]), array([49., 29.]), 96)
    """
    m = _check_mask(mask)
    if max_points is not None and int(max_points) < 3:
        raise ValueError(f"max_points: expected None or an integer >= 3, got {max_points!r}")
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2))
    c = max(contours, key=cv2.contourArea).reshape(-1, 2).astype(float)
    if max_points is not None and len(c) > max_points:
        c = c[np.linspace(0, len(c), int(max_points), endpoint=False).astype(int)]
    return c


def contour_from_box(rgb: np.ndarray, box, iterations: int = 5, max_points: int | None = 400,
                     min_area_fraction: float = 0.05) -> ContourResult:
    """The object's edge points inside ``box`` of a colour image (Sec. III-B.1, without a mask):
    GrabCut initialised with the box, then the largest foreground contour (module doc).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 image (RGB or BGR: GrabCut only uses the colour statistics).
    box : (u0, v0, u1, v1) px, the box almost surrounding the object (from the first stage's
        click(s), Sec. III-B.1).
    iterations : GrabCut iterations.
    max_points : most edge points returned.
    min_area_fraction : the smallest foreground, as a fraction of the box's area, accepted.

    Returns
    -------
    ContourResult with the edge points and the foreground mask.
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"rgb: expected a (H, W, 3) uint8 image, got shape {img.shape} and dtype {img.dtype}")
    u0, v0, u1, v1 = (round(float(x)) for x in np.asarray(box, dtype=float).reshape(4))
    h, w = img.shape[:2]
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w - 1), min(v1, h - 1)
    if u1 - u0 < 4 or v1 - v0 < 4:
        raise ValueError(f"box: expected (u0, v0, u1, v1) px with at least 4 px inside a {w}x{h} image, got {tuple(box)}")
    gc_mask = np.zeros((h, w), np.uint8)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.grabCut(np.ascontiguousarray(img), gc_mask, (u0, v0, u1 - u0, v1 - v0), bgd, fgd, int(iterations), cv2.GC_INIT_WITH_RECT)
    fg = ((gc_mask == cv2.GC_FGD) | (gc_mask == cv2.GC_PR_FGD)).astype(np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    if fg.sum() < min_area_fraction * (u1 - u0) * (v1 - v0):
        return ContourResult(False, f"foreground too small: {int(fg.sum())} px in a {u1 - u0}x{v1 - v0} px box", np.zeros((0, 2)),
                             fg.astype(bool))
    uv = mask_edge_points(fg, max_points)
    return ContourResult(True, "", uv, fg.astype(bool))
