"""Which surface nodes of a mesh the camera sees: a z-buffer of the mesh's surface triangles
(issue 14; lecture 000, slide 40/54: the correspondences are taken on the *visible* surface of the
mesh, and occluded nodes are moved by the model alone).

:func:`rasterize_depth` draws triangles into a depth buffer, vectorised over all (triangle,
pixel) candidates: each triangle's bounding box of pixel centres, the barycentric coordinates of
those centres, the depth interpolated in ``1/z`` (perspective-correct) and ``np.minimum.at``
into the buffer. At ``cell_px > 1`` the buffer is coarse (one cell per ``cell_px x cell_px``
pixels), which is all that visibility needs and costs a fraction of a millisecond; at
``cell_px = 1`` it is the depth image a noiseless depth camera would return (the synthetic data of
:mod:`.deformable_synthetic`).

:func:`visible_nodes` marks a node visible when it lies in the image, in front of the camera and
no deeper than the buffer at its cell plus a tolerance (self-occlusion by the object), and, given a
measured depth image, when the measured depth at its pixel is valid and not much nearer than the
node (occlusion by something else, e.g. the robot's finger).

Frames: points in ``world``; ``T_world_cam`` the camera's optical frame (x right, y down, z
forward); depths along the optical axis, m.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import minimum_filter

from ..camera.pinhole import PinholeCamera

__all__ = ["project_points", "rasterize_depth", "visible_nodes"]


def project_points(points_world: np.ndarray, T_world_cam: np.ndarray, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``uv`` (N, 2) px and depths ``z`` (N,) m of world points (ideal pinhole, no
    distortion) seen by a camera at ``T_world_cam`` (4, 4)."""
    p = np.asarray(points_world, dtype=float)
    T = np.asarray(T_world_cam, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points_world: expected shape (N, 3), got {p.shape}")
    if T.shape != (4, 4):
        raise ValueError(f"T_world_cam: expected shape (4, 4), got {T.shape}")
    R, t = T[:3, :3], T[:3, 3]
    pc = (p - t) @ R  # R^T (p - t): the points in cam
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([camera.fx * pc[:, 0] / z + camera.cx, camera.fy * pc[:, 1] / z + camera.cy], axis=1)
    return uv, z


def rasterize_depth(points_world: np.ndarray, faces: np.ndarray, T_world_cam: np.ndarray, camera: PinholeCamera,
                    cell_px: int = 1, cull_back_faces: bool = False, max_candidates: int = 5_000_000) -> np.ndarray:
    """The depth buffer of triangles, (ceil(H / cell_px), ceil(W / cell_px)) m, ``inf`` where
    no triangle covers a cell's centre.

    Parameters
    ----------
    points_world : (N, 3) vertices, m.
    faces : (F, 3) int triangles.
    T_world_cam, camera : the camera.
    cell_px : size of a buffer cell, px (1: the full-resolution depth image).
    cull_back_faces : draw only the triangles whose outward side (counter-clockwise vertices)
        faces the camera; for a closed, outward-oriented surface the nearest surface is always
        one of those, so the buffer is the same at half the cost.
    max_candidates : refuse (ValueError) to test more (triangle, cell) pairs than this.
    """
    if int(cell_px) < 1:
        raise ValueError(f"cell_px: expected an integer >= 1, got {cell_px!r}")
    cell = int(cell_px)
    W, H = -(-camera.width // cell), -(-camera.height // cell)
    buf = np.full((H, W), np.inf)
    uv, z = project_points(points_world, T_world_cam, camera)
    f = np.asarray(faces, dtype=np.int64)
    # cell coordinates: cell (i, j) has its centre at pixel (i cell + (cell - 1) / 2, ...)
    c = (uv - (cell - 1) / 2.0) / cell
    i0, i1, i2 = f[:, 0], f[:, 1], f[:, 2]
    ax, ay, bx, by, cx, cy = c[i0, 0], c[i0, 1], c[i1, 0], c[i1, 1], c[i2, 0], c[i2, 1]
    area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)  # > 0: counter-clockwise in the image (y down)
    keep = (z[i0] > 1e-6) & (z[i1] > 1e-6) & (z[i2] > 1e-6) & (np.abs(area2) > 1e-12)
    if cull_back_faces:
        # an outward normal facing the camera shows its vertices clockwise on the screen with y down
        keep &= area2 < 0
    sel = np.flatnonzero(keep)
    ax, ay, bx, by, cx, cy, area2 = ax[sel], ay[sel], bx[sel], by[sel], cx[sel], cy[sel], area2[sel]
    za, zb, zc = z[i0[sel]], z[i1[sel]], z[i2[sel]]
    x_lo = np.maximum(np.ceil(np.minimum(np.minimum(ax, bx), cx)), 0).astype(np.int64)
    y_lo = np.maximum(np.ceil(np.minimum(np.minimum(ay, by), cy)), 0).astype(np.int64)
    x_hi = np.minimum(np.floor(np.maximum(np.maximum(ax, bx), cx)), W - 1).astype(np.int64)
    y_hi = np.minimum(np.floor(np.maximum(np.maximum(ay, by), cy)), H - 1).astype(np.int64)
    w = np.maximum(x_hi - x_lo + 1, 0)
    h = np.maximum(y_hi - y_lo + 1, 0)
    n = w * h
    total = int(n.sum())
    if total > max_candidates:
        raise ValueError(f"rasterize_depth: {total} (triangle, cell) candidates exceed max_candidates={max_candidates}")
    if total == 0:
        return buf
    tri = np.repeat(np.arange(len(sel)), n)
    k = np.arange(total) - np.repeat(np.cumsum(n) - n, n)
    wt = w[tri]
    px = x_lo[tri] + k % wt
    py = y_lo[tri] + k // wt
    # barycentric coordinates of the cell centre (px, py) in the projected triangle
    qx, qy = px - ax[tri], py - ay[tri]
    inv = 1.0 / area2[tri]
    l1 = (qx * (cy - ay)[tri] - qy * (cx - ax)[tri]) * inv
    l2 = ((bx - ax)[tri] * qy - (by - ay)[tri] * qx) * inv
    l0 = 1.0 - l1 - l2
    eps = -1e-9
    inside = (l0 >= eps) & (l1 >= eps) & (l2 >= eps)
    t = tri[inside]
    # perspective-correct depth: 1/z is affine in the image
    depth = 1.0 / (l0[inside] / za[t] + l1[inside] / zb[t] + l2[inside] / zc[t])
    np.minimum.at(buf, (py[inside], px[inside]), depth)
    return buf


def visible_nodes(points_world: np.ndarray, faces: np.ndarray, T_world_cam: np.ndarray, camera: PinholeCamera, *,
                  cell_px: int = 4, tolerance_m: float = 0.004, measured_depth_m: np.ndarray | None = None,
                  occlusion_tolerance_m: float = 0.01, surface: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: the surface nodes (those in ``faces``) that the camera sees.

    A node is visible when it projects into the image in front of the camera and its depth is at
    most the z-buffer of ``faces`` at its cell plus ``tolerance_m`` (each node also writes its own
    depth into its cell, so that a cell no triangle centre falls in does not show what is behind).
    With ``measured_depth_m`` (H, W) m, the node must also have a valid measured depth (finite,
    > 0) at its pixel that is no nearer than ``z - occlusion_tolerance_m``: else something that is
    not the mesh (a finger, an arm) hides it. ``faces`` must be a closed, outward-oriented surface
    (back faces are culled); ``surface`` (the sorted node indices of ``faces``) saves a
    ``np.unique`` per call.
    """
    p = np.asarray(points_world, dtype=float)
    buf = rasterize_depth(p, faces, T_world_cam, camera, cell_px=cell_px, cull_back_faces=True)
    cell = int(cell_px)
    surface = np.unique(np.asarray(faces, dtype=np.int64)) if surface is None else np.asarray(surface, dtype=np.int64)
    uv, z = project_points(p[surface], T_world_cam, camera)
    in_img = (z > 1e-6) & (uv[:, 0] >= -0.5) & (uv[:, 0] < camera.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < camera.height - 0.5)
    s, uv, z = surface[in_img], uv[in_img], z[in_img]
    cx = np.clip(np.rint((uv[:, 0] - (cell - 1) / 2.0) / cell).astype(np.int64), 0, buf.shape[1] - 1)
    cy = np.clip(np.rint((uv[:, 1] - (cell - 1) / 2.0) / cell).astype(np.int64), 0, buf.shape[0] - 1)
    # a cell that no triangle centre fell in (a small triangle, or the silhouette's edge) takes the
    # nearest depth of its 3 x 3 neighbours, so that what is behind does not show through it
    ref = buf[cy, cx]
    empty = ~np.isfinite(ref)
    if empty.any():
        ref[empty] = minimum_filter(buf, size=3, mode="nearest")[cy[empty], cx[empty]]
    vis = ~np.isfinite(ref) | (z <= ref + float(tolerance_m))
    if measured_depth_m is not None:
        D = np.asarray(measured_depth_m, dtype=float)
        if D.shape != (camera.height, camera.width):
            raise ValueError(f"measured_depth_m: expected shape ({camera.height}, {camera.width}), got {D.shape}")
        u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, camera.width - 1)
        v = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, camera.height - 1)
        d = D[v, u]
        vis &= np.isfinite(d) & (d > 0) & (d >= z - float(occlusion_tolerance_m))
    out = np.zeros(len(p), dtype=bool)
    out[s[vis]] = True
    return out
