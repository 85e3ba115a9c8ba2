"""Study of the quadric estimate against the number of views (paper 001, Sec. III-B; issue 12).

For each object a sequence of views is taken from a first view (the camera the first stage
left looking at the object: distance ``d_first_m``, elevation ``elevation_deg``, random
azimuth), and after every view the ellipsoid is fitted to all conics so far
(:func:`vismanip.estimation.quadric.fit_ellipsoid`). Three view strategies:

- ``active``: the next best view of Sec. III-B.4 (:func:`~vismanip.estimation.next_best_view.
  next_best_view`), around the *current estimate* of the centre, looking at it; if the true
  object is then not entirely inside the image, the camera is re-aimed at the object (the
  paper's centring servo acts on the tracked contour; counted as ``reaimed``);
- ``random``: uniformly random positions on the allowed shell (distance in ``[d_min, d_max]``,
  height ``>= z_min``) around the object, looking at it;
- ``circle``: the paper's stations, equal azimuth steps of 360 / ``max_views`` deg on the
  circle of the first view (constant elevation and distance), taken in order.

Objects:

- ``ellipsoid``: random ellipsoids (semi-axes uniform in ``semi_axes_range_m``, random
  rotation, resting on the table); the conic of a view is fitted to ``n_edge_points`` points of
  the exact silhouette ellipse with Gaussian noise ``sigma_px`` per axis; the truth is exact;
- ``mesh``: the YCB meshes (``<ycb_dir>/<id>/textured.obj``, read by a plain OBJ reader),
  upright on the table at a random yaw; the silhouette is rasterised (every projected
  triangle filled with ``cv2.fillConvexPoly``, 1/16 px vertex precision), its edge points come
  from :func:`vismanip.vision.contours.mask_edge_points` with noise ``sigma_px``. A mesh is not
  an ellipsoid, so its *reference ellipsoid* is defined as the fit of this same pipeline to
  exact (noise-free) silhouettes from a dense set of views (``reference_elevations_deg`` x
  ``reference_azimuths`` on the circle of radius ``d_first_m``); it is reported next to the
  mesh's oriented bounding box (PCA axes of the vertices) half-extents.

Errors: semi-axis relative error ``max_i |a_i / a_i_ref - 1|`` over the *sorted* semi-axes
(the fit's axis order is arbitrary), its mean over the three axes, and the centre error (mm).
Frames: world z up, the table at z = 0; cameras ``T_world_cam`` (optical).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from ..camera.pinhole import PinholeCamera
from ..estimation.conic_fit import conic_to_ellipse, fit_conic, sample_ellipse
from ..estimation.next_best_view import NextBestViewConfig, look_at_pose, next_best_view
from ..estimation.quadric import (
    ConicView,
    Ellipsoid,
    QuadricFitConfig,
    fit_ellipsoid,
    project_ellipsoid,
)
from ..vision.contours import mask_edge_points

__all__ = [
    "STRATEGIES",
    "YCB_IDS",
    "MeshObject",
    "QuadricStudyConfig",
    "ellipsoid_errors",
    "load_obj",
    "mesh_reference",
    "run_quadric_study",
    "run_sequence",
    "silhouette_mask",
]

STRATEGIES = ("active", "random", "circle")
YCB_IDS = ("003_cracker_box", "004_sugar_box", "005_tomato_soup_can", "006_mustard_bottle", "011_banana",
           "021_bleach_cleanser", "024_bowl", "025_mug")
DEFAULT_YCB_DIR = "/work/shared/data/ycb_objects_mujoco/ycb"


@dataclass(frozen=True)
class QuadricStudyConfig:
    """Settings of :func:`run_quadric_study` (distances m, angles deg, noise px)."""

    max_views: int = 8
    ellipsoid_trials: int = 10
    mesh_trials: int = 2
    objects: tuple[str, ...] = YCB_IDS
    ycb_dir: str = DEFAULT_YCB_DIR
    width: int = 640
    height: int = 480
    fovy_deg: float = 60.0
    sigma_px: float = 0.5
    n_edge_points: int = 300
    d_first_m: float = 0.45
    elevation_deg: float = 30.0
    semi_axes_range_m: tuple[float, float] = (0.02, 0.09)
    reference_elevations_deg: tuple[float, ...] = (10.0, 35.0, 60.0, 85.0)
    reference_azimuths: int = 12
    strategies: tuple[str, ...] = STRATEGIES
    nbv: NextBestViewConfig = field(default_factory=NextBestViewConfig)
    fit: QuadricFitConfig = field(default_factory=QuadricFitConfig)

    def __post_init__(self) -> None:
        if int(self.max_views) < 1:
            raise ValueError(f"QuadricStudyConfig.max_views: expected an integer >= 1, got {self.max_views!r}")
        if self.ellipsoid_trials < 0 or self.mesh_trials < 0:
            raise ValueError("QuadricStudyConfig.ellipsoid_trials, mesh_trials: expected counts >= 0, got "
                             f"{self.ellipsoid_trials!r}, {self.mesh_trials!r}")
        bad = [s for s in self.strategies if s not in STRATEGIES]
        if bad:
            raise ValueError(f"QuadricStudyConfig.strategies: expected names from {STRATEGIES}, got {bad}")
        if not self.sigma_px >= 0:
            raise ValueError(f"QuadricStudyConfig.sigma_px: expected a value >= 0 px, got {self.sigma_px!r}")

    def camera(self) -> PinholeCamera:
        return PinholeCamera.from_fovy(self.width, self.height, self.fovy_deg)


# ---------------------------------------------------------------------------- meshes
def load_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) (file units, m for YCB) and triangles (m, 3) (0-based) of an OBJ file;
    polygons are split into fans."""
    V, F = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                V.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(tok.split("/")[0]) for tok in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(V) + i for i in idx]
                F.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    if not V or not F:
        raise ValueError(f"path: expected an OBJ file with vertices and faces, got {len(V)} vertices and {len(F)} faces in {path}")
    return np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)


@dataclass(frozen=True)
class MeshObject:
    """A mesh resting upright on the table: ``vertices`` (n, 3) world m, ``faces`` (m, 3)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray

    @classmethod
    def load(cls, name: str, ycb_dir: str = DEFAULT_YCB_DIR) -> MeshObject:
        V, F = load_obj(Path(ycb_dir) / name / "textured.obj")
        V = V - np.r_[0.5 * (V[:, :2].min(0) + V[:, :2].max(0)), V[:, 2].min()]
        return cls(name, V, F)

    def placed(self, yaw: float, xy=(0.0, 0.0)) -> MeshObject:
        """The mesh turned by ``yaw`` rad about the vertical and moved to ``xy`` m on the table."""
        R = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
        return MeshObject(self.name, self.vertices @ R.T + np.r_[np.asarray(xy, dtype=float), 0.0], self.faces)

    def box_centre(self) -> np.ndarray:
        return 0.5 * (self.vertices.min(0) + self.vertices.max(0))

    def obb_half_extents(self) -> np.ndarray:
        """Half-extents (3,) m of the box along the PCA axes of the vertices, sorted ascending."""
        c = self.vertices - self.vertices.mean(0)
        _, _, Vt = np.linalg.svd(c, full_matrices=False)
        p = c @ Vt.T
        return np.sort(0.5 * (p.max(0) - p.min(0)))


def _project(points: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    pc = (points - t) @ R
    return (pc[:, :2] / pc[:, 2:3]) * np.diag(K)[:2] + K[:2, 2], pc[:, 2]


def silhouette_mask(mesh: MeshObject, K: np.ndarray, T_world_cam: np.ndarray, shape: tuple[int, int]) -> np.ndarray | None:
    """(H, W) uint8 silhouette of ``mesh`` (every projected triangle filled), or None when a
    vertex is behind the camera (< 1 cm depth)."""
    uv, z = _project(mesh.vertices, K, T_world_cam)
    if np.any(z < 0.01):
        return None
    mask = np.zeros(shape, np.uint8)
    pts = np.round(uv * 16.0).astype(np.int32)[mesh.faces]  # shift = 4: 1/16 px precision
    for tri in pts:
        cv2.fillConvexPoly(mask, tri, 1, cv2.LINE_8, 4)
    return mask


def _inside(uv: np.ndarray, cam: PinholeCamera, margin: float = 2.0) -> bool:
    return bool(np.all(uv[:, 0] >= margin) and np.all(uv[:, 0] <= cam.width - 1 - margin)
                and np.all(uv[:, 1] >= margin) and np.all(uv[:, 1] <= cam.height - 1 - margin))


def _observe(obj, T: np.ndarray, cam: PinholeCamera, cfg: QuadricStudyConfig, sigma_px: float,
             rng: np.random.Generator) -> tuple[ConicView | None, str]:
    """One view's conic: (ConicView, "") or (None, why not)."""
    K = cam.K
    if isinstance(obj, Ellipsoid):
        try:
            c, ab, ang = conic_to_ellipse(project_ellipsoid(obj, K, T))
        except ValueError as e:
            return None, f"no silhouette ellipse: {e}"
        uv = sample_ellipse(c, ab, ang, cfg.n_edge_points)
    else:
        uvv, z = _project(obj.vertices, K, T)
        if np.any(z < 0.01):
            return None, "object behind the camera"
        if not _inside(uvv, cam):
            return None, "object not entirely in the image"
        uv = mask_edge_points(silhouette_mask(obj, K, T, (cam.height, cam.width)), cfg.n_edge_points)
    if not _inside(uv, cam):
        return None, "object not entirely in the image"
    fit = fit_conic(uv + rng.normal(0.0, sigma_px, uv.shape) if sigma_px > 0 else uv)
    if not fit.success:
        return None, fit.reason
    return ConicView(fit.C, K, T), ""


# ---------------------------------------------------------------------------- errors, reference
def ellipsoid_errors(estimate: Ellipsoid | None, reference: Ellipsoid) -> dict[str, float]:
    """Semi-axis relative errors (max and mean over the sorted axes) and the centre error (mm)."""
    if estimate is None:
        return {"axis_error_max": float("nan"), "axis_error_mean": float("nan"), "centre_error_mm": float("nan")}
    rel = np.abs(np.sort(estimate.semi_axes) / np.sort(reference.semi_axes) - 1.0)
    return {"axis_error_max": float(rel.max()), "axis_error_mean": float(rel.mean()),
            "centre_error_mm": float(1e3 * np.linalg.norm(estimate.centre - reference.centre))}


def _shell_point(centre: np.ndarray, d: float, elevation: float, azimuth: float) -> np.ndarray:
    ce = np.cos(elevation)
    return centre + d * np.array([ce * np.cos(azimuth), ce * np.sin(azimuth), np.sin(elevation)])


def mesh_reference(mesh: MeshObject, cfg: QuadricStudyConfig) -> tuple[Ellipsoid | None, int]:
    """The mesh's reference ellipsoid: the fit to exact silhouettes from the dense views of
    ``cfg`` (module doc); returns it (None on failure) and the number of views used."""
    cam = cfg.camera()
    c = mesh.box_centre()
    rng = np.random.default_rng(0)
    views = []
    for el in cfg.reference_elevations_deg:
        for k in range(cfg.reference_azimuths):
            T = look_at_pose(_shell_point(c, cfg.d_first_m, np.radians(el), 2 * np.pi * k / cfg.reference_azimuths), c)
            v, _ = _observe(mesh, T, cam, cfg, 0.0, rng)
            if v is not None:
                views.append(v)
    fit = fit_ellipsoid(views, cfg.fit)
    return (fit.ellipsoid if fit.success else None), len(views)


# ---------------------------------------------------------------------------- view strategies
def _random_pose(centre: np.ndarray, cfg: QuadricStudyConfig, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random direction and distance on the allowed shell around ``centre``."""
    for _ in range(1000):
        u = rng.normal(size=3)
        p = centre + rng.uniform(cfg.nbv.d_min_m, cfg.nbv.d_max_m) * u / np.linalg.norm(u)
        if p[2] >= cfg.nbv.z_min_m:
            return look_at_pose(p, centre, cfg.nbv.up)
    raise RuntimeError("no allowed random view found in 1000 draws")  # cannot happen for a sane shell


def _next_pose(strategy: str, k: int, fit, T_now: np.ndarray, obj_centre: np.ndarray, az0: float,
               cfg: QuadricStudyConfig, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Pose of view ``k`` (0-based, k >= 1) for ``strategy``, and the next-best-view time (s)."""
    if strategy == "circle":
        el = np.radians(cfg.elevation_deg)
        return look_at_pose(_shell_point(obj_centre, cfg.d_first_m, el, az0 + 2 * np.pi * k / cfg.max_views), obj_centre), 0.0
    if strategy == "random" or not fit.success:
        return _random_pose(obj_centre, cfg, rng), 0.0
    nbv = next_best_view(fit, cfg.camera().K, T_now, cfg.nbv)
    return nbv.T_world_cam, nbv.time_s


def _reaim(obj, T: np.ndarray, centre: np.ndarray, cam: PinholeCamera, cfg: QuadricStudyConfig, rng: np.random.Generator):
    """The camera turned toward the object (the centring servo on the tracked contour), and if
    the object still does not fit in the image, moved back along the line to it (to
    ``d_first_m``, then ``d_max_m``): the paper's assumption that every view sees it entirely."""
    p = T[:3, 3]
    d = (p - centre) / np.linalg.norm(p - centre)
    for dist in (None, cfg.d_first_m, cfg.nbv.d_max_m):
        q = p if dist is None else centre + dist * d
        if dist is not None and q[2] < cfg.nbv.z_min_m:
            continue
        T = look_at_pose(q, centre, cfg.nbv.up)
        v, why = _observe(obj, T, cam, cfg, cfg.sigma_px, rng)
        if v is not None:
            break
    return T, v, why


def run_sequence(obj, reference: Ellipsoid, strategy: str, cfg: QuadricStudyConfig, rng: np.random.Generator,
                 az0: float) -> list[dict]:
    """One sequence of up to ``max_views`` views of ``obj`` (an Ellipsoid or a MeshObject) with
    ``strategy``; one row per number of views: errors against ``reference``, fit and NBV times."""
    cam = cfg.camera()
    centre = reference.centre if isinstance(obj, Ellipsoid) else obj.box_centre()
    T = look_at_pose(_shell_point(centre, cfg.d_first_m, np.radians(cfg.elevation_deg), az0), centre)
    views, rows, nbv_s, reaimed, skipped = [], [], 0.0, 0, 0
    fit = None
    for k in range(cfg.max_views):
        if k > 0:
            T, nbv_s = _next_pose(strategy, k, fit, T, centre, az0, cfg, rng)
        v, why = _observe(obj, T, cam, cfg, cfg.sigma_px, rng)
        if v is None and strategy == "active":  # Sec. III-B.1 (i): active vision keeps the object entirely seen
            T, v, why = _reaim(obj, T, centre, cam, cfg, rng)
            reaimed += 1
        if v is None:
            skipped += 1
        else:
            views.append(v)
        if views:
            fit = fit_ellipsoid(views, cfg.fit)
        row = {"n_views": k + 1, "n_conics": len(views), "fit_success": bool(fit is not None and fit.success),
               "fit_time_s": fit.time_s if fit is not None else float("nan"), "nbv_time_s": nbv_s,
               "reaimed": reaimed, "skipped": skipped, "last_skip_reason": why}
        row.update(ellipsoid_errors(fit.ellipsoid if fit is not None and fit.success else None, reference))
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------- the study
def _random_ellipsoid(cfg: QuadricStudyConfig, rng: np.random.Generator) -> Ellipsoid:
    """Random ellipsoid resting on the table (its lowest point at z = 0)."""
    a = rng.uniform(*cfg.semi_axes_range_m, size=3)
    R = Rotation.from_quat(rng.normal(size=4)).as_matrix()
    z = float(np.sqrt(np.sum((R[2] * a) ** 2)))  # half-height of the rotated ellipsoid
    return Ellipsoid(np.r_[rng.uniform(-0.05, 0.05, 2), z], a, R)


def _summary(rows_by_trial: list[list[dict]], max_views: int) -> dict:
    """Per number of views: median and 90th percentile of the errors, the fraction of trials
    within the issue's targets (semi-axes <= 10 %, centre <= 5 mm), fit time statistics."""
    out: dict[str, list] = {k: [] for k in ("n_views", "axis_error_max_median", "axis_error_max_p90", "axis_error_mean_median",
                                            "centre_error_mm_median", "centre_error_mm_p90", "within_targets", "fit_time_s_median",
                                            "fit_time_s_max", "nbv_time_s_median")}
    for n in range(max_views):
        rs = [t[n] for t in rows_by_trial]
        ax = np.array([r["axis_error_max"] for r in rs], dtype=float)
        ce = np.array([r["centre_error_mm"] for r in rs], dtype=float)
        ok = np.isfinite(ax) & np.isfinite(ce)
        ax_f, ce_f = np.where(ok, ax, np.inf), np.where(ok, ce, np.inf)
        out["n_views"].append(n + 1)
        out["axis_error_max_median"].append(float(np.median(ax_f)))
        out["axis_error_max_p90"].append(float(np.percentile(ax_f, 90)))
        out["axis_error_mean_median"].append(float(np.median([r["axis_error_mean"] for r in rs])))
        out["centre_error_mm_median"].append(float(np.median(ce_f)))
        out["centre_error_mm_p90"].append(float(np.percentile(ce_f, 90)))
        out["within_targets"].append(float(np.mean((ax_f <= 0.10) & (ce_f <= 5.0))))
        ft = np.array([r["fit_time_s"] for r in rs], dtype=float)
        out["fit_time_s_median"].append(float(np.nanmedian(ft)) if np.any(np.isfinite(ft)) else float("nan"))
        out["fit_time_s_max"].append(float(np.nanmax(ft)) if np.any(np.isfinite(ft)) else float("nan"))
        out["nbv_time_s_median"].append(float(np.median([r["nbv_time_s"] for r in rs])))
    out["reaimed_total"] = int(sum(t[-1]["reaimed"] for t in rows_by_trial))
    out["skipped_total"] = int(sum(t[-1]["skipped"] for t in rows_by_trial))
    return out


def _family(objects: list[tuple[str, object, Ellipsoid]], cfg: QuadricStudyConfig, rng: np.random.Generator,
            progress=None) -> dict:
    """All strategies on the same objects and first views; per strategy the summary and trials."""
    res: dict = {}
    az0s = rng.uniform(0.0, 2 * np.pi, len(objects))
    seeds = rng.integers(0, 2**31, len(objects))
    for strategy in cfg.strategies:
        trials = []
        for (name, obj, ref), az0, sd in zip(objects, az0s, seeds):
            rows = run_sequence(obj, ref, strategy, cfg, np.random.default_rng(int(sd)), float(az0))
            trials.append({"object": name, "rows": rows})
            if progress is not None:
                progress(strategy, name)
        res[strategy] = {"summary": _summary([t["rows"] for t in trials], cfg.max_views), "trials": trials}
    return res


def run_quadric_study(cfg: QuadricStudyConfig, seed: int, include_meshes: bool = True, progress=None) -> dict:
    """The study of the module doc: ``{"config", "ellipsoid", "mesh", "references", "timing"}``.

    ``ellipsoid`` and ``mesh`` map each strategy to its ``summary`` (curves against the number
    of views) and ``trials`` (per view count rows); ``references`` describes each mesh's
    reference ellipsoid against its bounding box.
    """
    rng = np.random.default_rng(seed)
    out: dict = {"config": asdict(cfg), "seed": int(seed)}
    t0 = time.perf_counter()
    ell = [(f"ellipsoid_{i}", e, e) for i, e in enumerate(_random_ellipsoid(cfg, rng) for _ in range(cfg.ellipsoid_trials))]
    out["ellipsoid"] = _family(ell, cfg, rng, progress) if ell else {}
    out["references"], meshes = {}, []
    if include_meshes and cfg.mesh_trials > 0:
        for name in cfg.objects:
            base = MeshObject.load(name, cfg.ycb_dir)
            ref0, n_ref = mesh_reference(base, cfg)
            if ref0 is None:
                out["references"][name] = {"success": False}
                continue
            out["references"][name] = {"success": True, "views": n_ref, "semi_axes_m": np.sort(ref0.semi_axes).tolist(),
                                       "centre_m": ref0.centre.tolist(), "obb_half_extents_m": base.obb_half_extents().tolist(),
                                       "ratio_to_obb": (np.sort(ref0.semi_axes) / base.obb_half_extents()).tolist()}
            for _ in range(cfg.mesh_trials):
                yaw, xy = float(rng.uniform(0, 2 * np.pi)), rng.uniform(-0.05, 0.05, 2)
                Rz = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
                ref = Ellipsoid(Rz @ ref0.centre + np.r_[xy, 0.0], ref0.semi_axes, Rz @ ref0.R_world_quadric)
                meshes.append((name, base.placed(yaw, xy), ref))
    out["mesh"] = _family(meshes, cfg, rng, progress) if meshes else {}
    out["time_s"] = time.perf_counter() - t0
    return out
