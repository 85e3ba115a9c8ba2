"""Robot self-filtering of depth images: which pixels see the arm itself.

A fixed depth camera that watches the workspace also sees the arm once it moves; its links
then form foreground blobs of their own and, where the object passes near them, merge with the
object's blob (too large, its centre wrong). Real systems remove the robot from the depth data
with its kinematic model and joint states (the ROS ``robot_self_filter`` and MoveIt's depth
self-filter do this with padded link meshes); this module does the same with the arm described
as capsules (:func:`vismanip.robot.kinematics.link_capsules`, the shapes the lab draws) plus
any extra spheres (the tool).

Only the pixels given as candidates (the foreground) are back-projected, so the cost is that of
the few thousand pixels in front of the background, not of the whole image.

What it cannot tell apart: an object closer to the arm's surface than the padding loses those
of its pixels (the side facing the arm). The caller decides what a blob next to removed pixels
means (the interception skills treat it as cut and wait for the next frame).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..camera.pinhole import PinholeCamera

__all__ = ["Capsule", "distance_to_capsules", "self_filter_mask"]

#: (start (3,), end (3,), radius) in one frame, m.
Capsule = tuple[np.ndarray, np.ndarray, float]


def distance_to_capsules(points: np.ndarray, capsules: Sequence[Capsule]) -> np.ndarray:
    """Distance (N,) from each point (N, 3) to the nearest capsule's surface (negative
    inside), m. A capsule with ``start == end`` is a sphere.

    >>> link = (np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.05)
    >>> distance_to_capsules([[0.2, 0.0, 0.5], [0.0, 0.0, 1.3], [0.0, 0.0, 0.5]], [link]).round(6).tolist()
    [0.15, 0.25, -0.05]
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    if not capsules:
        return np.full(P.shape[0], np.inf)
    best = np.full(P.shape[0], np.inf)
    for a, b, r in capsules:
        a = np.asarray(a, dtype=float)
        ab = np.asarray(b, dtype=float) - a
        L2 = float(ab @ ab)
        s = np.zeros(P.shape[0]) if L2 < 1e-18 else np.clip((P - a) @ ab / L2, 0.0, 1.0)
        d = np.linalg.norm(P - (a + s[:, None] * ab), axis=1) - float(r)
        np.minimum(best, d, out=best)
    return best


def self_filter_mask(
    depth_m: np.ndarray,
    camera: PinholeCamera,
    T_world_cam: np.ndarray,
    capsules_world: Sequence[Capsule],
    padding_m: float,
    candidates: np.ndarray | None = None,
) -> np.ndarray:
    """Pixels (H, W) bool whose depth point lies within ``padding_m`` of the arm.

    Parameters
    ----------
    depth_m : (H, W) depth along the optical axis, m (non-finite: no return).
    camera : the depth camera's intrinsics (distortion ignored, as in the thesis' eqs. 7-11).
    T_world_cam : (4, 4) the camera's optical frame in the world.
    capsules_world : the arm's links (and tool) as capsules in the world frame.
    padding_m : added to every radius: the joint-state latency, tracking error and depth noise
        that the model does not know.
    candidates : (H, W) bool, the pixels to test (default: every valid pixel).
    """
    depth = np.asarray(depth_m, dtype=float)
    if depth.ndim != 2:
        raise ValueError(f"self_filter_mask: depth_m must be (H, W), got shape {depth.shape}")
    if not padding_m >= 0:
        raise ValueError(f"self_filter_mask: padding_m must be >= 0 m, got {padding_m!r}")
    sel = np.isfinite(depth) & (depth > 0)
    if candidates is not None:
        candidates = np.asarray(candidates, dtype=bool)
        if candidates.shape != depth.shape:
            raise ValueError(f"self_filter_mask: candidates {candidates.shape} and depth_m {depth.shape} differ in shape")
        sel &= candidates
    mask = np.zeros(depth.shape, dtype=bool)
    vv, uu = np.nonzero(sel)
    if vv.size == 0 or not capsules_world:
        return mask
    z = depth[vv, uu]
    p_cam = np.stack([(uu - camera.cx) / camera.fx * z, (vv - camera.cy) / camera.fy * z, z], axis=1)
    T = np.asarray(T_world_cam, dtype=float)
    p_w = p_cam @ T[:3, :3].T + T[:3, 3]
    near = distance_to_capsules(p_w, capsules_world) <= padding_m
    mask[vv[near], uu[near]] = True
    return mask
