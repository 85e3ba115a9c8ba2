"""Rigid registration (Open3D): global RANSAC on FPFH correspondences and ICP refinement
(toss report papers/003, sec. II.5.4, eq. 18)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...config import check_positive
from ._open3d import _check_points, _cloud, _o3d

__all__ = ["RegistrationResult", "RansacSettings", "IcpSettings", "register_fpfh_ransac", "refine_icp", "ICP_METHODS"]


# ---------------------------------------------------------------------------- registration
@dataclass(frozen=True)
class RegistrationResult:
    """A rigid registration ``p_target = T_target_source @ p_source``.

    Attributes
    ----------
    success : the result met the acceptance thresholds.
    reason : why not ("" on success).
    T_target_source : (4, 4), m.
    fitness : fraction of source points with a target point within the correspondence
        distance (Open3D's definition), in [0, 1].
    inlier_rmse_m : RMS distance of those correspondences, m.
    n_correspondences : their number.
    stage : which step produced it ("ransac" or "icp").
    """

    success: bool
    reason: str
    T_target_source: np.ndarray
    fitness: float
    inlier_rmse_m: float
    n_correspondences: int
    stage: str


def _from_o3d(res: Any, stage: str, min_fitness: float, max_rmse_m: float) -> RegistrationResult:
    fitness, rmse = float(res.fitness), float(res.inlier_rmse)
    n_corr = int(np.asarray(res.correspondence_set).shape[0])
    reason = ""
    if n_corr == 0:
        reason = f"{stage}: no correspondences"
    elif fitness < min_fitness:
        reason = f"{stage}: fitness {fitness:.3f} below {min_fitness}"
    elif rmse > max_rmse_m:
        reason = f"{stage}: inlier RMSE {rmse:.4f} m above {max_rmse_m} m"
    return RegistrationResult(success=reason == "", reason=reason, T_target_source=np.asarray(res.transformation).copy(),
                              fitness=fitness, inlier_rmse_m=rmse, n_correspondences=n_corr, stage=stage)


def _check_acceptance(owner: str, min_fitness: float, max_rmse_m: float) -> None:
    if not 0.0 <= min_fitness <= 1.0:
        raise ValueError(f"{owner}.min_fitness: expected a value in [0, 1], got {min_fitness!r}")
    if not max_rmse_m > 0:
        raise ValueError(f"{owner}.max_rmse_m: expected a value > 0 m, got {max_rmse_m!r}")


@dataclass(frozen=True)
class RansacSettings:
    """Tuning of :func:`register_fpfh_ransac`.

    Attributes
    ----------
    max_iterations, confidence : RANSAC stopping criteria (>= 1; in (0, 1]).
    edge_length_ratio : similarity threshold of the edge-length checker, in (0, 1).
    mutual_filter : keep only mutual nearest neighbours in feature space.
    min_fitness, max_rmse_m : acceptance thresholds for ``success`` (in [0, 1]; m, > 0).
    seed : seed of Open3D's random generator (None: not reseeded). Open3D runs RANSAC on
        several threads, so results can still vary slightly from run to run.
    """

    max_iterations: int = 100000
    confidence: float = 0.999
    edge_length_ratio: float = 0.9
    mutual_filter: bool = False
    min_fitness: float = 0.0
    max_rmse_m: float = math.inf
    seed: int | None = 0

    def __post_init__(self) -> None:
        if not self.max_iterations >= 1:
            raise ValueError(f"RansacSettings.max_iterations: expected an integer >= 1, got {self.max_iterations!r}")
        if not 0.0 < self.confidence <= 1.0:
            raise ValueError(f"RansacSettings.confidence: expected a value in (0, 1], got {self.confidence!r}")
        if not 0.0 < self.edge_length_ratio < 1.0:
            raise ValueError(f"RansacSettings.edge_length_ratio: expected a value in (0, 1), got {self.edge_length_ratio!r}")
        _check_acceptance("RansacSettings", self.min_fitness, self.max_rmse_m)


ICP_METHODS = ("point_to_point", "point_to_plane")


@dataclass(frozen=True)
class IcpSettings:
    """Tuning of :func:`refine_icp`.

    Attributes
    ----------
    method : ``"point_to_point"`` or ``"point_to_plane"`` (needs the target's normals).
    max_iterations, relative_fitness, relative_rmse : Open3D's convergence criteria (>= 1;
        >= 0; >= 0).
    min_fitness, max_rmse_m : acceptance thresholds for ``success`` (in [0, 1]; m, > 0).
    """

    method: str = "point_to_point"
    max_iterations: int = 50
    relative_fitness: float = 1e-6
    relative_rmse: float = 1e-6
    min_fitness: float = 0.0
    max_rmse_m: float = math.inf

    def __post_init__(self) -> None:
        if self.method not in ICP_METHODS:
            raise ValueError(f"IcpSettings.method: expected one of {list(ICP_METHODS)}, got {self.method!r}")
        if not self.max_iterations >= 1:
            raise ValueError(f"IcpSettings.max_iterations: expected an integer >= 1, got {self.max_iterations!r}")
        for name in ("relative_fitness", "relative_rmse"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"IcpSettings.{name}: expected a value >= 0, got {getattr(self, name)!r}")
        _check_acceptance("IcpSettings", self.min_fitness, self.max_rmse_m)


def register_fpfh_ransac(
    source: np.ndarray,
    target: np.ndarray,
    source_normals: np.ndarray,
    target_normals: np.ndarray,
    source_fpfh: np.ndarray,
    target_fpfh: np.ndarray,
    max_correspondence_m: float,
    settings: RansacSettings = RansacSettings(),
) -> RegistrationResult:
    """Global registration by RANSAC on FPFH correspondences, report sec. II.5.4 steps 1-5.

    Open3D's ``registration_ransac_based_on_feature_matching``: three source points and their
    most similar target points in FPFH space (step 1), the rigid transform of the three pairs
    by SVD (step 2), all points transformed and counted as inliers within
    ``max_correspondence_m`` (steps 3-4), repeated until ``max_iterations`` or ``confidence``
    (step 5). Candidate triples are pruned first, as is usual, by an edge-length similarity
    check (``edge_length_ratio``) and a distance check.

    Parameters
    ----------
    source, target : (N, 3) / (M, 3) points, m.
    source_normals, target_normals : their unit normals (N, 3) / (M, 3).
    source_fpfh, target_fpfh : (N, 33) / (M, 33) features of :func:`compute_fpfh`.
    max_correspondence_m : inlier distance, m (typically 1.5 voxels).
    settings : RANSAC's stopping criteria, checkers, acceptance thresholds and seed.
    """
    max_iterations, confidence = settings.max_iterations, settings.confidence
    edge_length_ratio, mutual_filter, seed = settings.edge_length_ratio, settings.mutual_filter, settings.seed
    min_fitness, max_rmse_m = settings.min_fitness, settings.max_rmse_m
    o3d = _o3d()
    reg = o3d.pipelines.registration
    src = _check_points("source", source, min_n=3)
    tgt = _check_points("target", target, min_n=3)
    for name, f, pts in (("source_fpfh", source_fpfh, src), ("target_fpfh", target_fpfh, tgt)):
        if np.shape(f) != (len(pts), 33):
            raise ValueError(f"{name}: expected shape ({len(pts)}, 33), got {np.shape(f)}")
    check_positive("max_correspondence_m", max_correspondence_m)
    if seed is not None:
        o3d.utility.random.seed(int(seed))

    def feat(f: np.ndarray) -> Any:
        ff = reg.Feature()
        ff.data = np.ascontiguousarray(np.asarray(f, dtype=float).T)
        return ff

    res = reg.registration_ransac_based_on_feature_matching(
        _cloud(src, source_normals), _cloud(tgt, target_normals), feat(source_fpfh), feat(target_fpfh),
        bool(mutual_filter), float(max_correspondence_m),
        reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(float(edge_length_ratio)),
         reg.CorrespondenceCheckerBasedOnDistance(float(max_correspondence_m))],
        reg.RANSACConvergenceCriteria(int(max_iterations), float(confidence)),
    )
    return _from_o3d(res, "ransac", min_fitness, max_rmse_m)


def refine_icp(
    source: np.ndarray,
    target: np.ndarray,
    init_T: np.ndarray,
    max_correspondence_m: float,
    settings: IcpSettings = IcpSettings(),
    *,
    target_normals: np.ndarray | None = None,
) -> RegistrationResult:
    """ICP refinement (Besl & McKay 1992), report sec. II.5.4, eq. 18 (Open3D ``registration_icp``).

    Alternates (1) nearest-neighbour correspondences ``K = {(p, q)}`` within
    ``max_correspondence_m`` under the current ``R, t`` and (2) the ``R, t`` minimising eq. 18,
    ``E(R, t) = sum ||p - R q - t||^2`` (``"point_to_point"``, closed form by SVD), or its
    point-to-plane variant ``sum ((p - R q - t) . n_p)^2`` (``"point_to_plane"``, needs
    ``target_normals``; converges faster on smooth surfaces).

    Parameters
    ----------
    source, target : (N, 3) / (M, 3), m; the result maps source into target.
    init_T : (4, 4) initial ``T_target_source`` (e.g. from :func:`register_fpfh_ransac`).
    max_correspondence_m : correspondence distance, m.
    settings : the method, Open3D's convergence criteria and the acceptance thresholds.
    target_normals : (M, 3) unit normals of the target, for point-to-plane.
    """
    method, max_iterations = settings.method, settings.max_iterations
    relative_fitness, relative_rmse = settings.relative_fitness, settings.relative_rmse
    min_fitness, max_rmse_m = settings.min_fitness, settings.max_rmse_m
    o3d = _o3d()
    reg = o3d.pipelines.registration
    src = _check_points("source", source, min_n=3)
    tgt = _check_points("target", target, min_n=3)
    T0 = np.asarray(init_T, dtype=float)
    if T0.shape != (4, 4):
        raise ValueError(f"init_T: expected a (4, 4) transform, got shape {T0.shape}")
    check_positive("max_correspondence_m", max_correspondence_m)
    if method == "point_to_plane":
        if target_normals is None:
            raise ValueError("target_normals: expected (M, 3) normals for method='point_to_plane', got None")
        est = reg.TransformationEstimationPointToPlane()
        tgt_pc = _cloud(tgt, _check_points("target_normals", target_normals))
    else:
        est = reg.TransformationEstimationPointToPoint(False)
        tgt_pc = _cloud(tgt)
    res = reg.registration_icp(
        _cloud(src), tgt_pc, float(max_correspondence_m), T0, est,
        reg.ICPConvergenceCriteria(float(relative_fitness), float(relative_rmse), int(max_iterations)),
    )
    return _from_o3d(res, "icp", min_fitness, max_rmse_m)
