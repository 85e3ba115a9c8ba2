"""Model clouds of a cup: sampled on an open cylinder or frustum, or on a triangle mesh.

Cup model frame ``cup``: origin at the centre of the cup's base (the point where it stands), z
along the axis toward the opening, so the rim centre is ``(0, 0, height)``. (The toss report,
papers/003 sec. II.5.4, puts the model's origin at its centre; the base is the more useful
origin for placing and scoring a toss, and the axis is the same.) A cup is symmetric about z:
the rotation about its own axis is not observable; compare axes, not full rotations.
"""

from __future__ import annotations

import math

import numpy as np

from ...config import check_positive
from ._open3d import _check_points, _o3d

__all__ = ["cup_model_points", "model_points_from_mesh"]


# ---------------------------------------------------------------------------- cup models
def cup_model_points(
    radius_m: float,
    height_m: float,
    *,
    bottom_radius_m: float | None = None,
    n_points: int = 3000,
    with_bottom: bool = True,
    seed: int | np.random.Generator | None = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Points sampled uniformly (by area) on an open cup: the side wall and the base, no lid.

    The wall is a cylinder, or a frustum when ``bottom_radius_m`` differs from ``radius_m`` (a
    plastic cup, wider at the rim). Frame ``cup`` (module doc): base centre at the origin, z up
    the axis, the rim at ``z = height_m``.

    Parameters
    ----------
    radius_m : radius at the rim, m.
    height_m : height, m.
    bottom_radius_m : radius at the base, m (default: ``radius_m``, a cylinder).
    n_points : number of points.
    with_bottom : include the base disc.
    seed : seed or generator.

    Returns
    -------
    points : (n_points, 3) in ``cup``, m.
    normals : (n_points, 3) unit normals: outward on the wall, -z on the base (point-to-plane
        ICP ignores their sign).

    >>> pts, nrm = cup_model_points(0.04, 0.1, bottom_radius_m=0.03, n_points=500)
    >>> pts.shape, float(pts[:, 2].min()), bool(pts[:, 2].max() <= 0.1)
    ((500, 3), 0.0, True)
    >>> bool(np.allclose(np.linalg.norm(nrm, axis=1), 1.0))
    True
    """
    check_positive("radius_m", radius_m)
    check_positive("height_m", height_m)
    rb = float(radius_m if bottom_radius_m is None else bottom_radius_m)
    check_positive("bottom_radius_m", rb)
    if int(n_points) < 10:
        raise ValueError(f"n_points: expected an integer >= 10, got {n_points!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    rt, h = float(radius_m), float(height_m)
    slant = math.hypot(rt - rb, h)
    a_wall = math.pi * (rt + rb) * slant
    a_base = math.pi * rb * rb if with_bottom else 0.0
    n_base = int(round(n_points * a_base / (a_wall + a_base)))
    n_wall = int(n_points) - n_base
    # wall: the radius grows linearly with z, so area density ~ r(z); sample z by inverting
    # the CDF of r(z) (for a cylinder simply uniform)
    u = rng.random(n_wall)
    if abs(rt - rb) < 1e-12:
        z = u * h
    else:
        z = h * (np.sqrt(rb**2 + u * (rt**2 - rb**2)) - rb) / (rt - rb)
    r = rb + (rt - rb) * z / h
    th = rng.uniform(0.0, 2.0 * math.pi, n_wall)
    wall = np.column_stack([r * np.cos(th), r * np.sin(th), z])
    # outward normal of the frustum wall: radial component h, axial component (rb - rt)
    nw = np.column_stack([h * np.cos(th), h * np.sin(th), np.full(n_wall, rb - rt)]) / slant
    rr = rb * np.sqrt(rng.random(n_base))
    tb = rng.uniform(0.0, 2.0 * math.pi, n_base)
    base = np.column_stack([rr * np.cos(tb), rr * np.sin(tb), np.zeros(n_base)])
    nb = np.tile([0.0, 0.0, -1.0], (n_base, 1))
    return np.vstack([wall, base]), np.vstack([nw, nb])


def model_points_from_mesh(
    vertices: np.ndarray, triangles: np.ndarray, n_points: int = 3000, seed: int | None = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Points (and normals) sampled uniformly on a triangle mesh (Open3D), e.g. a cup's CAD model.

    Parameters
    ----------
    vertices : (V, 3) vertex positions in the model's frame, m.
    triangles : (F, 3) vertex indices.
    n_points : number of samples.
    seed : seed of Open3D's generator.

    Returns
    -------
    points, normals : (n_points, 3) each.
    """
    o3d = _o3d()
    v = _check_points("vertices", vertices, min_n=3)
    f = np.asarray(triangles)
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"triangles: expected integer indices of shape (F, 3), got {f.dtype} {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"triangles: expected indices in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]")
    if seed is not None:
        o3d.utility.random.seed(int(seed))
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32)))
    mesh.compute_triangle_normals()
    pc = mesh.sample_points_uniformly(number_of_points=int(n_points), use_triangle_normal=True)
    return np.asarray(pc.points).copy(), np.asarray(pc.normals).copy()
