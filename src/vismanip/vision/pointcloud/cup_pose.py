"""The cup's pose from an RGB-D depth image (toss report papers/003, sec. II.5): segmentation,
FPFH + RANSAC + ICP against a model cloud, ``X_cup = R X_model + t`` (eq. 17)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from ...camera.pinhole import PinholeCamera
from ...errors import ConfigError
from ...spatial import inv_T, transform_points
from ._open3d import _check_points
from .conversion import crop_box, depth_to_points
from .features import _downsample_with_normals, compute_fpfh, estimate_normals, radius_outlier_mask, voxel_downsample
from .plane import PlaneFit, segment_plane
from .registration import ICP_METHODS, IcpSettings, RansacSettings, RegistrationResult, refine_icp, register_fpfh_ransac

__all__ = ["CupPoseConfig", "CupPoseResult", "estimate_cup_pose", "locate_cup_rgbd"]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- cup pose
@dataclass(frozen=True)
class CupPoseConfig:
    """Parameters of the RGB-D cup localisation (report sec. II.5).

    Attributes
    ----------
    voxel_m : voxel size for downsampling scene and model, m; sets the feature and
        correspondence radii below.
    normal_radius_voxels, fpfh_radius_voxels : normal / FPFH neighbourhood radius, in voxels.
    ransac_distance_voxels : inlier distance of the global RANSAC, in voxels.
    ransac_max_iterations, ransac_confidence : its stopping criteria.
    icp_distance_voxels : ICP correspondence distance, in voxels.
    icp_method : "point_to_plane" (default; the model's normals are exact) or "point_to_point".
    icp_max_iterations : ICP iterations.
    plane_distance_m : inlier distance of the table plane RANSAC, m.
    plane_iterations : its maximum iterations.
    plane_margin_m : after the plane fit, drop points closer than this to the table (and below
        it), m; larger than ``plane_distance_m`` to remove the table's noisy edge.
    outlier_radius_m, outlier_min_neighbors : radius outlier filter, m / count.
    min_points : fewest cup points (after filtering and downsampling) to attempt registration.
    min_fitness : fraction of scene cup points that must lie within the ICP distance of the
        posed model for success.
    max_rmse_m : largest accepted ICP inlier RMSE, m.
    max_axis_tilt_deg : reject a pose whose axis is more than this from the table normal
        (cups stand upright; a registration that lays the model on its side is wrong); used
        when a plane is known, 180 disables it.
    restarts : independent RANSAC + ICP runs (different seeds); the one with the best fitness
        (then lowest RMSE) that passes the checks wins.
    seed : base seed.
    """

    voxel_m: float = 0.005
    normal_radius_voxels: float = 2.5
    fpfh_radius_voxels: float = 5.0
    ransac_distance_voxels: float = 1.5
    ransac_max_iterations: int = 100000
    ransac_confidence: float = 0.999
    icp_distance_voxels: float = 1.0
    icp_method: str = "point_to_plane"
    icp_max_iterations: int = 50
    plane_distance_m: float = 0.005
    plane_iterations: int = 1000
    plane_margin_m: float = 0.008
    outlier_radius_m: float = 0.01
    outlier_min_neighbors: int = 4
    min_points: int = 30
    min_fitness: float = 0.8
    max_rmse_m: float = 0.004
    max_axis_tilt_deg: float = 20.0
    restarts: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("voxel_m", "normal_radius_voxels", "fpfh_radius_voxels", "ransac_distance_voxels",
                     "icp_distance_voxels", "plane_distance_m", "outlier_radius_m", "max_rmse_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"CupPoseConfig.{name}: expected a value > 0, got {v!r}")
        if self.icp_method not in ICP_METHODS:
            raise ConfigError(f"CupPoseConfig.icp_method: expected one of {list(ICP_METHODS)}, got {self.icp_method!r}")
        for name in ("ransac_max_iterations", "icp_max_iterations", "plane_iterations", "restarts", "min_points"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise ConfigError(f"CupPoseConfig.{name}: expected an integer >= 1, got {v!r}")
        if not 0.0 < self.ransac_confidence <= 1.0:
            raise ConfigError(f"CupPoseConfig.ransac_confidence: expected a value in (0, 1], got {self.ransac_confidence!r}")
        if not 0.0 <= self.min_fitness <= 1.0:
            raise ConfigError(f"CupPoseConfig.min_fitness: expected a value in [0, 1], got {self.min_fitness!r}")
        if not 0.0 < self.max_axis_tilt_deg <= 180.0:
            raise ConfigError(f"CupPoseConfig.max_axis_tilt_deg: expected a value in (0, 180], got {self.max_axis_tilt_deg!r}")
        if self.plane_margin_m < 0 or self.outlier_min_neighbors < 0:
            raise ConfigError("CupPoseConfig.plane_margin_m / outlier_min_neighbors: expected values >= 0, got "
                              f"{self.plane_margin_m!r} / {self.outlier_min_neighbors!r}")


@dataclass(frozen=True)
class CupPoseResult:
    """The cup's pose from a point cloud.

    Attributes
    ----------
    success, reason : outcome ("" on success).
    T_ref_cup : (4, 4) pose of the cup model frame (base centre, z up the axis) in the frame of
        the input cloud (``cam`` for :func:`locate_cup_rgbd` unless ``T_ref_cam`` is given), m;
        NaN when nothing was registered.
    fitness : fraction of the scene's cup points within the ICP distance of the posed model.
    inlier_rmse_m : RMS of those distances, m.
    registration : the winning ICP result (``T_target_source`` = model <- scene), or None.
    cup_points : (K, 3) the segmented, filtered cup points that were registered, m.
    plane : the table plane fit, when one was run.
    """

    success: bool
    reason: str
    T_ref_cup: np.ndarray
    fitness: float = math.nan
    inlier_rmse_m: float = math.nan
    registration: RegistrationResult | None = None
    cup_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    plane: PlaneFit | None = field(default=None, repr=False)

    @property
    def axis(self) -> np.ndarray:
        """(3,) cup axis (toward the opening) in the reference frame."""
        return self.T_ref_cup[:3, 2]

    def rim_center(self, height_m: float) -> np.ndarray:
        """(3,) centre of the opening of a cup ``height_m`` tall, in the reference frame, m."""
        return transform_points(self.T_ref_cup, np.array([0.0, 0.0, float(height_m)]))


def _fail(reason: str, cup_points: np.ndarray, plane: PlaneFit | None = None) -> CupPoseResult:
    log.info("cup pose failed: %s", reason)
    return CupPoseResult(success=False, reason=reason, T_ref_cup=np.full((4, 4), np.nan), cup_points=cup_points, plane=plane)


def estimate_cup_pose(
    cup_points: np.ndarray,
    model_points: np.ndarray,
    model_normals: np.ndarray | None = None,
    *,
    up: np.ndarray | None = None,
    viewpoint: np.ndarray | None = (0.0, 0.0, 0.0),
    config: CupPoseConfig | None = None,
) -> CupPoseResult:
    """Pose of a cup from its (partial) point cloud: FPFH + RANSAC, then ICP (sec. II.5.4).

    The segmented scene cloud is registered *onto* the model (source = scene, target =
    model) so that the fitness is the fraction of observed points the model explains, which
    is near 1 for a correct pose whatever part of the cup is visible; the pose of eq. 17,
    ``X_cup = R X_model + t``, is the inverse: ``T_ref_cup = inv(T_model_scene)``.

    Parameters
    ----------
    cup_points : (N, 3) the cup's points (table removed, filtered), m, frame ``ref``.
    model_points : (M, 3) model points in ``cup`` (e.g. :func:`cup_model_points`), m.
    model_normals : (M, 3) their unit normals; estimated when None.
    up : (3,) the table normal pointing up (toward the cup's opening) in ``ref``; when given,
        poses with the axis tilted more than ``config.max_axis_tilt_deg`` are rejected.
    viewpoint : (3,) sensor position in ``ref`` to orient the scene normals (origin of
        ``cam``); None leaves them unoriented.
    config : parameters (defaults: :class:`CupPoseConfig`).
    """
    cfg = config or CupPoseConfig()
    scene = _check_points("cup_points", cup_points)
    model = _check_points("model_points", model_points, min_n=10)
    v = cfg.voxel_m
    scene_ds = voxel_downsample(scene, v) if len(scene) else scene
    if len(scene_ds) < cfg.min_points:
        return _fail(f"{len(scene_ds)} cup points after downsampling, need {cfg.min_points}", scene)
    model_ds, model_nrm = _downsampled_model(model, model_normals, cfg)
    scene_nrm = estimate_normals(scene_ds, cfg.normal_radius_voxels * v, viewpoint=viewpoint)
    f_scene = compute_fpfh(scene_ds, scene_nrm, cfg.fpfh_radius_voxels * v)
    f_model = compute_fpfh(model_ds, model_nrm, cfg.fpfh_radius_voxels * v)
    up_u = None
    if up is not None:
        up_u = np.asarray(up, dtype=float)
        if up_u.shape != (3,) or np.linalg.norm(up_u) == 0:
            raise ValueError(f"up: expected a non-zero vector of shape (3,), got {up!r}")
        up_u = up_u / np.linalg.norm(up_u)
    icp_settings = IcpSettings(method=cfg.icp_method, max_iterations=cfg.icp_max_iterations,
                               min_fitness=cfg.min_fitness, max_rmse_m=cfg.max_rmse_m)
    best: tuple | None = None
    reasons = []
    for k in range(cfg.restarts):
        glob = register_fpfh_ransac(
            scene_ds, model_ds, scene_nrm, model_nrm, f_scene, f_model, cfg.ransac_distance_voxels * v,
            RansacSettings(max_iterations=cfg.ransac_max_iterations, confidence=cfg.ransac_confidence, seed=cfg.seed + k),
        )
        icp = refine_icp(
            scene_ds, model_ds, glob.T_target_source, cfg.icp_distance_voxels * v, icp_settings, target_normals=model_nrm,
        )
        T_ref_cup = inv_T(icp.T_target_source)
        reason = icp.reason
        if not reason and up_u is not None:
            tilt = math.degrees(math.acos(float(np.clip(T_ref_cup[:3, 2] @ up_u, -1.0, 1.0))))
            if tilt > cfg.max_axis_tilt_deg:
                reason = f"axis tilted {tilt:.1f} deg from the table normal (limit {cfg.max_axis_tilt_deg})"
        key = (reason == "", icp.fitness, -icp.inlier_rmse_m)
        log.debug("cup registration try %d: fitness %.3f rmse %.4f %s", k, icp.fitness, icp.inlier_rmse_m, reason)
        if best is None or key > best[0]:
            best = (key, T_ref_cup, icp, reason)
        reasons.append(reason)
        if reason == "" and icp.fitness > 0.97:
            break  # good enough: no need for more restarts
    assert best is not None
    _, T_ref_cup, icp, reason = best
    return CupPoseResult(success=reason == "", reason=reason, T_ref_cup=T_ref_cup, fitness=icp.fitness,
                         inlier_rmse_m=icp.inlier_rmse_m, registration=icp, cup_points=scene)


def _downsampled_model(model: np.ndarray, model_normals: np.ndarray | None, cfg: CupPoseConfig) -> tuple[np.ndarray, np.ndarray]:
    """The model cloud on the voxel grid and its normals (given ones averaged, else estimated)."""
    v = cfg.voxel_m
    if model_normals is None:
        model_ds = voxel_downsample(model, v)
        return model_ds, estimate_normals(model_ds, cfg.normal_radius_voxels * v, viewpoint=None)
    mn = _check_points("model_normals", model_normals)
    if len(mn) != len(model):
        raise ValueError(f"model_normals: expected one per model point ({len(model)}), got {len(mn)}")
    return _downsample_with_normals(model, mn, v)


def locate_cup_rgbd(
    depth_m: np.ndarray,
    camera: PinholeCamera,
    model_points: np.ndarray,
    model_normals: np.ndarray | None = None,
    *,
    workspace_lo: np.ndarray,
    workspace_hi: np.ndarray,
    T_ref_cam: np.ndarray | None = None,
    config: CupPoseConfig | None = None,
) -> CupPoseResult:
    """The whole RGB-D path of report sec. II.5, from a depth image to the cup's pose.

    depth -> points (eqs. 13-14) -> into ``ref`` (``T_ref_cam``; e.g. ``world``) -> workspace
    crop -> table plane by RANSAC (Algorithm 1) and removal of the table and everything below
    it -> radius outlier filter -> FPFH + RANSAC -> ICP (:func:`estimate_cup_pose`).

    Parameters
    ----------
    depth_m : (H, W) depth image, m (invalid: 0 or NaN).
    camera : its intrinsics.
    model_points, model_normals : the cup model in ``cup`` (see :func:`cup_model_points`), m.
    workspace_lo, workspace_hi : (3,) corners of the workspace box in ``ref``, m: it should hold
        the cup and a patch of the table around it and little else.
    T_ref_cam : (4, 4) camera pose in the reference frame (None: ``ref`` is ``cam``).
    config : parameters.

    Returns
    -------
    CupPoseResult with ``T_ref_cup``.
    """
    cfg = config or CupPoseConfig()
    pts = depth_to_points(depth_m, camera)
    T = np.eye(4) if T_ref_cam is None else np.asarray(T_ref_cam, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_ref_cam: expected a (4, 4) transform, got shape {T.shape}")
    pts = transform_points(T, pts) if len(pts) else pts
    viewpoint = T[:3, 3]
    pts = crop_box(pts, workspace_lo, workspace_hi)
    if len(pts) < 3:
        return _fail(f"{len(pts)} points in the workspace box", pts)
    plane = segment_plane(pts, cfg.plane_distance_m, num_iterations=cfg.plane_iterations, seed=cfg.seed)
    if not plane.success:
        return _fail(f"table plane: {plane.reason}", pts, plane)
    # orient the plane normal toward the camera (up, out of the table) and keep what lies above
    sd = plane.distances(pts)
    up = plane.normal if float(plane.normal @ viewpoint + plane.plane[3]) > 0 else -plane.normal
    height = sd if up @ plane.normal > 0 else -sd
    above = pts[height > cfg.plane_margin_m]
    if len(above) == 0:
        return _fail("nothing above the table plane in the workspace", above, plane)
    keep = radius_outlier_mask(above, cfg.outlier_radius_m, cfg.outlier_min_neighbors)
    cup = above[keep]
    res = estimate_cup_pose(cup, model_points, model_normals, up=up, viewpoint=viewpoint, config=cfg)
    return replace(res, cup_points=cup, plane=plane)
