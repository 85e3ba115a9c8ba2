"""Point-cloud filters and features (Open3D): the radius outlier filter (toss report papers/003,
sec. II.5.3), voxel downsampling, normals and FPFH features (sec. II.5.4)."""

from __future__ import annotations

import numpy as np

from ...config import check_positive
from ._open3d import _check_points, _cloud, _o3d

__all__ = ["radius_outlier_mask", "voxel_downsample", "estimate_normals", "compute_fpfh"]


# ---------------------------------------------------------------------------- filters (Open3D)
def radius_outlier_mask(points: np.ndarray, radius_m: float, min_neighbors: int) -> np.ndarray:
    """Radius outlier filter, report sec. II.5.3 (Open3D ``remove_radius_outlier``).

    A point is kept when at least ``min_neighbors`` *other* points lie within ``radius_m``
    (a sphere around it). That is PCL's ``RadiusOutlierRemoval`` with ``MinNeighborsInRadius =
    min_neighbors`` (its radius search counts the point itself and keeps it when the count
    exceeds the setting), and Open3D's ``nb_points = min_neighbors``: all three keep the same
    points (tested on PCL's bun0 / milk scenes).

    Parameters
    ----------
    points : (N, 3), m.
    radius_m : sphere radius, m.
    min_neighbors : fewest other points in the sphere to keep a point.

    Returns
    -------
    (N,) bool, True for the points kept.
    """
    p = _check_points("points", points)
    check_positive("radius_m", radius_m)
    if int(min_neighbors) < 0:
        raise ValueError(f"min_neighbors: expected an integer >= 0, got {min_neighbors!r}")
    keep = np.zeros(len(p), bool)
    if len(p) == 0:
        return keep
    _, idx = _cloud(p).remove_radius_outlier(nb_points=int(min_neighbors), radius=float(radius_m))
    keep[np.asarray(idx, dtype=int)] = True
    return keep


def voxel_downsample(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Voxel-grid downsampling (Open3D): one point, the centroid, per occupied voxel; (M, 3), m."""
    p = _check_points("points", points)
    check_positive("voxel_m", voxel_m)
    if len(p) == 0:
        return p
    return np.asarray(_cloud(p).voxel_down_sample(float(voxel_m)).points)


def estimate_normals(
    points: np.ndarray,
    radius_m: float,
    max_nn: int = 30,
    viewpoint: np.ndarray | None = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Unit normals (N, 3) from local PCA over a hybrid radius / k-NN neighbourhood (Open3D).

    Parameters
    ----------
    points : (N, 3), m.
    radius_m, max_nn : neighbourhood: points within ``radius_m`` (m), at most ``max_nn``.
    viewpoint : (3,) orient every normal toward this point (the sensor: the origin of ``cam``
        for a cloud in the camera frame); None leaves Open3D's arbitrary signs.
    """
    p = _check_points("points", points)
    check_positive("radius_m", radius_m)
    o3d = _o3d()
    pc = _cloud(p)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=float(radius_m), max_nn=int(max_nn)))
    if viewpoint is not None:
        pc.orient_normals_towards_camera_location(np.asarray(viewpoint, dtype=float))
    return np.asarray(pc.normals)


def compute_fpfh(points: np.ndarray, normals: np.ndarray, radius_m: float, max_nn: int = 100) -> np.ndarray:
    """Fast Point Feature Histograms (Rusu et al. 2009), (N, 33), report sec. II.5.4 (Open3D).

    Parameters
    ----------
    points, normals : (N, 3) points (m) and their unit normals.
    radius_m, max_nn : feature neighbourhood, m (typically 5 voxels).
    """
    p = _check_points("points", points)
    nrm = _check_points("normals", normals)
    if len(nrm) != len(p):
        raise ValueError(f"normals: expected one per point ({len(p)}), got {len(nrm)}")
    o3d = _o3d()
    f = o3d.pipelines.registration.compute_fpfh_feature(
        _cloud(p, nrm), o3d.geometry.KDTreeSearchParamHybrid(radius=float(radius_m), max_nn=int(max_nn))
    )
    return np.asarray(f.data).T.copy()


def _downsample_with_normals(p: np.ndarray, n: np.ndarray, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    pc = _cloud(p, n).voxel_down_sample(float(voxel_m))
    nn = np.asarray(pc.normals)
    nn = nn / np.maximum(np.linalg.norm(nn, axis=1, keepdims=True), 1e-12)
    return np.asarray(pc.points).copy(), nn
