"""A video of a deformable-object track (issue 14): each RGB frame with the tracked mesh's visible
surface drawn on it, its nodes coloured by their error (green 0 to red at ``max_error_m`` and
beyond)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import imageio.v2 as imageio
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..estimation.mesh_visibility import project_points
from .video import label

__all__ = ["deformable_track_video"]


def _colour(e: np.ndarray, max_error_m: float) -> np.ndarray:
    """Green (0) to yellow to red (``max_error_m``), (N, 3) uint8 RGB."""
    s = np.clip(e / max_error_m, 0.0, 1.0)
    r = np.clip(2 * s, 0, 1)
    g = np.clip(2 * (1 - s), 0, 1)
    return (np.stack([r, g, np.zeros_like(s)], axis=1) * 255).astype(np.uint8)


def deformable_track_video(path: str | Path, rgb: Sequence[np.ndarray], x_tracked: Sequence[np.ndarray], faces: np.ndarray,
                           visible: Sequence[np.ndarray], node_error_m: Sequence[np.ndarray], camera: PinholeCamera,
                           T_world_cam: np.ndarray, captions: Sequence[str] | None = None, fps: float = 30.0,
                           max_error_m: float = 0.005) -> Path:
    """Write an MP4 of the track.

    Parameters
    ----------
    rgb : the frames, (H, W, 3) uint8 each.
    x_tracked : (N, 3) tracked node positions per frame, world, m.
    faces : (F, 3) the tracked mesh's surface triangles.
    visible : (N,) bool per frame: the nodes to draw (and the faces whose nodes are all visible).
    node_error_m : (N,) per frame: each node's error, m (NaN: not drawn coloured).
    camera, T_world_cam : the calibrated camera.
    captions : a line of text per frame.
    """
    path = Path(path)
    writer = imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=8)
    try:
        for k, img in enumerate(rgb):
            out = np.ascontiguousarray(img.copy())
            x, vis, err = x_tracked[k], visible[k], node_error_m[k]
            uv, z = project_points(x, T_world_cam, camera)
            f = faces[vis[faces].all(axis=1)]
            edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
            lines = np.rint(uv[edges]).astype(np.int32)
            cv2.polylines(out, list(lines), False, (235, 235, 235), 1, cv2.LINE_AA)
            idx = np.flatnonzero(vis & np.isfinite(err))
            colours = _colour(err[idx], max_error_m)
            for i, c in zip(idx, colours):
                cv2.circle(out, (int(round(uv[i, 0])), int(round(uv[i, 1]))), 3, tuple(int(v) for v in c), -1, cv2.LINE_AA)
            if captions is not None:
                out = label(out, captions[k])
            H, W = out.shape[:2]
            writer.append_data(out[: H - H % 2, : W - W % 2])
    finally:
        writer.close()
    return path
