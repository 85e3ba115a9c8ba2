"""The interception skills' per-frame perception in depth (the thesis, papers/004, Ch. II
"Object Detection", Ch. IV).

The object is a blob in front of the background (the first frame - the empty scene when the
system is armed, the cup being held out of view - then per pixel the farthest valid depth
seen) whose area at its depth is in the thesis' 1600-6400 mm^2
(:func:`~vismanip.vision.depth_blobs.detect_depth_blob`). Blobs that touch the image border
or lie within ``near_margin_m`` of the sensor's minimum range are partly outside what the
sensor sees and are ignored (our choice: their centre is not the object's;
:func:`blob_is_whole`). The position is ``(u, v, z)`` of the rectangle's centre (eqs. 6-11);
``z`` is the blob's median depth (``depth_from``; the thesis reads the centre pixel, eqs. 46-47,
which on a spinning cup jumps between surface points) plus ``depth_to_center_m`` (the camera
sees the near surface; the centre is about one radius behind it). Once the arm has moved (it
is part of the background until then), the pixels that see it are removed first
(:func:`arm_pixels`: its links as capsules at the joint reference of the frame's capture time,
as a real robot's depth self-filter does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ...camera.pinhole import PinholeCamera
from ...robot.kinematics import fk, link_capsules
from ...robot.spec import RobotSpec
from ...runtime import Frame
from ...vision.depth_blobs import DepthBlob
from ...vision.self_filter import self_filter_mask
from .config import InterceptSkillConfig

__all__ = ["Detection", "detector_background", "update_background", "blob_is_whole", "arm_capsules", "arm_pixels"]


@dataclass
class Detection:
    """The object found in one depth frame.

    frame : the frame; blob : its depth blob; z_m : the depth used for the position, m.
    p_cam, p_world : (3,) the position in the camera (eqs. 7-11) and the world (eq. 48), m.
    t_s : when the depth image (the position) was taken, s.
    """

    frame: Frame
    blob: DepthBlob
    z_m: float
    p_cam: np.ndarray
    p_world: np.ndarray
    t_s: float  # when the depth image (the position) was taken


def detector_background(bg: np.ndarray) -> np.ndarray:
    """The background (H, W) as the blob detector takes it: NaN where there was no return
    (any valid depth there is foreground).

    >>> detector_background(np.array([[2.0, np.inf]])).tolist()
    [[2.0, nan]]
    """
    bg = bg.copy()
    bg[~np.isfinite(bg)] = np.nan  # no return: any valid depth there is foreground
    return bg


def update_background(bg: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Per pixel the farthest depth seen, from valid readings only: a pixel with no return now
    (too near: the object itself close to the camera) keeps its background.

    >>> update_background(np.array([[2.0, 2.0, 2.0]]), np.array([[1.5, 3.0, np.nan]])).tolist()
    [[2.0, 3.0, 2.0]]
    """
    return np.where(np.isfinite(depth), np.maximum(bg, depth), bg)


def blob_is_whole(
    blob: DepthBlob,
    depth: np.ndarray,
    bg: np.ndarray,
    config: InterceptSkillConfig,
    depth_range_m: tuple[float, float],
    arm: np.ndarray | None = None,
    raw: np.ndarray | None = None,
) -> bool:
    """Whether the blob is the whole object: not cut by the image border, not at the ends of
    the depth range ``(min, max)`` (m), and not next to pixels that lost their return (part of
    the object nearer than the sensor's minimum range hides the background ``bg`` there) or that
    the self-filter removed at the object's own depth (``arm``, with the unfiltered ``raw``
    depth: they may be the object's side nearest the arm, cut away; the arm seen behind or in
    front of the object, more than ``background_margin_m`` away in depth, is not a cut).
    ``depth``, ``bg``, ``arm``, ``raw``: (H, W) images, m (``arm`` bool)."""
    c = config
    min_depth, max_depth = depth_range_m
    h, w = depth.shape
    vv, uu = np.nonzero(blob.mask)
    b = c.border_px
    if uu.min() < b or vv.min() < b or uu.max() > w - 1 - b or vv.max() > h - 1 - b:
        return False
    if not (min_depth + c.near_margin_m <= blob.depth_m <= max_depth - c.near_margin_m):
        return False
    v0, v1 = max(0, vv.min() - 3), min(h, vv.max() + 4)
    u0, u1 = max(0, uu.min() - 3), min(w, uu.max() + 4)
    m = blob.mask[v0:v1, u0:u1].astype(np.uint8)
    ring = ndimage.binary_dilation(m > 0, structure=np.ones((5, 5), bool)) & (m == 0)
    lost = ~np.isfinite(depth[v0:v1, u0:u1]) & np.isfinite(bg[v0:v1, u0:u1])
    if arm is not None:
        at_object = np.abs(raw[v0:v1, u0:u1] - blob.depth_m) <= c.background_margin_m
        lost = (lost & ~arm[v0:v1, u0:u1]) | (arm[v0:v1, u0:u1] & at_object)
    return bool(np.mean(lost[ring]) <= c.max_lost_fraction) if ring.any() else True


def arm_capsules(robot: RobotSpec, tool, q: np.ndarray, T_world_base: np.ndarray) -> list:
    """The arm at joint positions ``q`` (n,) as capsules ``(a, b, radius)`` in the world (m): its
    links, and the tool (the paddle) as a sphere when it has a radius."""
    caps = link_capsules(robot, q, T_world_base)
    if tool.radius_m > 0:
        p_tool = (T_world_base @ fk(robot, q) @ tool.T_ee_tool)[:3, 3]
        caps.append((p_tool, p_tool, tool.radius_m))
    return caps


def arm_pixels(
    depth: np.ndarray,
    bg: np.ndarray,
    K: PinholeCamera,
    T_world_cam: np.ndarray,
    capsules: list,
    config: InterceptSkillConfig,
) -> np.ndarray:
    """The self-filter: the foreground pixels of ``depth`` (H, W, m; in front of ``bg`` by
    ``background_margin_m``) that see the arm's ``capsules`` (world) grown by
    ``self_filter_padding_m`` (:func:`~vismanip.vision.self_filter.self_filter_mask`)."""
    c = config
    front = np.isfinite(depth) & (~np.isfinite(bg) | (depth < bg - c.background_margin_m))
    return self_filter_mask(depth, K, T_world_cam, capsules, c.self_filter_padding_m, candidates=front)
