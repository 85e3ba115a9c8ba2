"""Real-time tracking of a deformable object from a point cloud: a rigid stage, then a
co-rotational FEM pulled toward the cloud by point-correspondence springs (issue 14).

The method is the lecture's (lecture 000, "Real-time deformable object tracking", slides 36-40/54;
Petit, Lippiello & Siciliano, "Real-time tracking of 3D elastic objects with an RGB-D sensor",
IROS 2015, and "Tracking elastic deformable objects with an RGB-D sensor for a pizza chef robot",
RAS 2017). For each segmented cloud (the slide before 40/54, :mod:`vismanip.vision.deformable_segmentation`):

1. Visibility (slide 40/54, "visible surface of the mesh"): the surface nodes the camera sees,
   by a z-buffer of the mesh's surface triangles and, given the measured depth, a test that
   nothing nearer hides them (:func:`.mesh_visibility.visible_nodes`).
2. Rigid process (slide 40/54): "Iterative Closest Point algorithm, between mesh (rigid) and
   segmented point cloud, to track fast rigid motions": a callable ``rigid_stage(source, target)
   -> T_target_source`` (4, 4) on the visible nodes and the cloud (Open3D's ICP,
   :func:`vismanip.vision.pointcloud.deformable.icp_rigid_stage`; None skips the stage); all
   nodes are moved by it and the velocities rotated. (ICP sees a flat object's slide in its own
   plane only at the rim: the interior's nearest neighbours hold it back, so it recovers such a
   slide partly; the surface error does not suffer, the node error does.)
3. Non-rigid process, ``iterations`` times (slide 40/54): external forces ``f_ext`` on the nodes
   from nearest neighbours in both directions (``scipy.spatial.cKDTree``):
   - visible mesh surface -> cloud ("compression forces"): each visible node ``x_i`` and its
     nearest cloud point ``p_j``;
   - cloud -> mesh ("stretching forces"; the slide's "segmented point cloud / segmented point
     cloud" is this): each cloud point ``p_j`` and its nearest visible node ``x_i``;
   each pair an elastic spring ``f_i += k (p_j - x_i)`` ("elastic forces between
   correspondences"; Petit et al. 2015), ``k = compression_stiffness`` for the first
   kind and ``stretching_stiffness * n_visible / n_cloud`` for the second (so that both kinds pull
   with the same total stiffness whatever the cloud's density), pairs farther than
   ``max_correspondence_m`` dropped. Then one implicit Euler step of
   ``M u'' + D u' + f = f_ext`` solved by CG (:meth:`.fem.CorotationalFem.step`), the springs'
   stiffness in the implicit matrix. Occluded nodes get no external force: the model alone moves
   them.

The tracker is quasi-static, as Petit et al.'s: a large step ``dt_s`` per iteration with mass
damping, so that one step is close to a Newton step toward the equilibrium of the elastic and
spring forces.

Frames: nodes and clouds in ``world``, m; the camera by ``T_world_cam`` (optical frame).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..camera.pinhole import PinholeCamera
from ..config import check_nonnegative, check_positive
from .fem import CorotationalFem, FemMaterial, ImplicitEulerSettings
from .mesh_visibility import visible_nodes
from .tet_mesh import TetMesh

__all__ = ["FemTrackerConfig", "FemTracker", "TrackStep", "nearest_pairs", "spring_forces", "correspondence_forces",
           "vertex_normals", "surface_distances",
           "closest_points_on_triangles", "STAGES"]

STAGES = ("visibility", "icp", "correspondences", "forces", "fem_solve")
"""The timed stages of :meth:`FemTracker.track` (segmentation is timed by the caller)."""

RigidStage = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class FemTrackerConfig:
    """Tuning of :class:`FemTracker`.

    Attributes
    ----------
    material : the FEM's material (E, nu, rho, Rayleigh damping).
    dt_s : the implicit Euler step of one iteration, s (> 0).
    iterations : non-rigid iterations (correspondences + one FEM step) per frame (>= 1).
    cg_iterations : the CG cap of each step (>= 1; SOFA's default 25).
    compression_stiffness : k of a visible-node -> cloud spring, N/m (>= 0).
    stretching_stiffness : k of the cloud -> node springs, N/m per visible node (>= 0).
    max_correspondence_m : pairs farther apart are dropped, m (> 0).
    visibility_cell_px, visibility_tolerance_m, occlusion_tolerance_m : of
        :func:`.mesh_visibility.visible_nodes` (px >= 1; m > 0; m > 0).
    max_cloud_points : the cloud is thinned to at most this many points (evenly, by index) before
        the correspondences (>= 1).
    point_to_plane : springs along the mesh's vertex normals only (:func:`correspondence_forces`);
        False: the lecture's plain point-to-point springs.
    """

    material: FemMaterial = field(default_factory=lambda: FemMaterial(young_modulus_pa=2e4, poisson_ratio=0.4,
                                                                       rayleigh_mass=2.0, rayleigh_stiffness=0.0))
    dt_s: float = 0.1
    iterations: int = 1
    cg_iterations: int = 25
    compression_stiffness: float = 20.0
    stretching_stiffness: float = 20.0
    max_correspondence_m: float = 0.03
    visibility_cell_px: int = 4
    visibility_tolerance_m: float = 0.004
    occlusion_tolerance_m: float = 0.01
    max_cloud_points: int = 3000
    point_to_plane: bool = False

    def __post_init__(self) -> None:
        check_positive("FemTrackerConfig.dt_s", self.dt_s)
        for name in ("iterations", "cg_iterations", "visibility_cell_px", "max_cloud_points"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"FemTrackerConfig.{name}: expected an integer >= 1, got {v!r}")
        check_nonnegative("FemTrackerConfig.compression_stiffness", self.compression_stiffness)
        check_nonnegative("FemTrackerConfig.stretching_stiffness", self.stretching_stiffness)
        for name in ("max_correspondence_m", "visibility_tolerance_m", "occlusion_tolerance_m"):
            check_positive(f"FemTrackerConfig.{name}", getattr(self, name))


@dataclass(frozen=True)
class TrackStep:
    """The tracker's output for one frame.

    Attributes
    ----------
    success : the frame updated the mesh (enough visible nodes and cloud points).
    reason : why not ("" on success).
    x : (N, 3) tracked node positions, world, m.
    visible : (N,) bool, the nodes that took correspondences.
    T_rigid : (4, 4) the rigid stage's motion ``x <- T x`` (identity without one).
    n_cloud : cloud points used.
    n_compression, n_stretching : springs of each kind in the last iteration.
    cg_iterations : CG iterations of each FEM step.
    timings_s : seconds spent in each of :data:`STAGES`.
    """

    success: bool
    reason: str
    x: np.ndarray
    visible: np.ndarray
    T_rigid: np.ndarray
    n_cloud: int
    n_compression: int
    n_stretching: int
    cg_iterations: tuple[int, ...]
    timings_s: dict[str, float]


def vertex_normals(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit normals (N, 3) of the nodes of an outward surface ``faces`` at ``x``
    (zero for nodes on no face)."""
    tri = x[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # 2 x area x unit normal
    n = np.zeros_like(x)
    for a in range(3):
        n[:, a] = np.bincount(faces.ravel(), weights=np.repeat(fn[:, a], 3), minlength=len(x))
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def nearest_pairs(x: np.ndarray, visible_idx: np.ndarray, cloud: np.ndarray, cloud_tree: cKDTree,
                  max_distance_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The two nearest-neighbour searches of lecture slide 40/54.

    Returns ``(i_c, j_c, i_s, j_s)``: compression pairs, visible node ``i_c`` and its nearest
    cloud point ``j_c`` (visible mesh surface -> cloud), and stretching pairs, cloud point ``j_s``
    and its nearest visible node ``i_s`` (cloud -> mesh); node indices into ``x``, pairs farther
    than ``max_distance_m`` dropped. ``cloud_tree`` is the KD-tree of ``cloud`` (P, 3) m.
    """
    xv = x[visible_idx]
    d1, j = cloud_tree.query(xv, k=1, distance_upper_bound=max_distance_m)
    ok1 = np.isfinite(d1)
    d2, i = cKDTree(xv, balanced_tree=False, compact_nodes=False).query(cloud, k=1, distance_upper_bound=max_distance_m)
    ok2 = np.isfinite(d2)
    return visible_idx[ok1], j[ok1], visible_idx[i[ok2]], np.flatnonzero(ok2)


def spring_forces(x: np.ndarray, cloud: np.ndarray, pairs: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                  k_compression: float, k_stretching_per_point: float,
                  normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The elastic forces between correspondences (lecture slide 40/54; Petit et al.
    2015): ``f_i += k (p_j - x_i)`` for each pair of :func:`nearest_pairs`.

    Parameters
    ----------
    x : (N, 3) node positions, m; ``cloud`` (P, 3) m.
    pairs : ``(i_c, j_c, i_s, j_s)`` of :func:`nearest_pairs`.
    k_compression : N/m of each compression spring; ``k_stretching_per_point`` of each
        stretching spring.
    normals : (N, 3) unit surface normals at the nodes, or None. Given, each spring pulls only
        along its node's normal, ``k n n^T (p_j - x_i)`` (point-to-plane, as in point-to-plane
        ICP, Chen & Medioni 1992): nearest neighbours are not the same material points, and this
        drops their tangential offsets.

    Returns
    -------
    f_ext : (N, 3) N; k_node : (N,) the summed spring stiffness at each node, N/m (the springs'
    ``-d f / d x``, for the implicit step).
    """
    i_c, j_c, i_s, j_s = pairs
    n = len(x)
    f = np.zeros((n, 3))
    k = np.zeros(n)
    diff1 = cloud[j_c] - x[i_c]
    diff2 = cloud[j_s] - x[i_s]
    if normals is not None:
        n1, n2 = normals[i_c], normals[i_s]
        diff1 = n1 * np.einsum("ij,ij->i", n1, diff1)[:, None]
        diff2 = n2 * np.einsum("ij,ij->i", n2, diff2)[:, None]
    f[i_c] += k_compression * diff1  # each visible node appears once
    k[i_c] += k_compression
    for a in range(3):
        f[:, a] += np.bincount(i_s, weights=k_stretching_per_point * diff2[:, a], minlength=n)
    k += np.bincount(i_s, minlength=n) * k_stretching_per_point
    return f, k


def correspondence_forces(x: np.ndarray, visible_idx: np.ndarray, cloud: np.ndarray, cloud_tree: cKDTree,
                          k_compression: float, k_stretching_per_point: float, max_distance_m: float,
                          normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int, int]:
    """:func:`nearest_pairs` then :func:`spring_forces`: ``(f_ext (N, 3) N, k_node (N,) N/m,
    n_compression, n_stretching)``."""
    pairs = nearest_pairs(x, visible_idx, cloud, cloud_tree, max_distance_m)
    f, k = spring_forces(x, cloud, pairs, k_compression, k_stretching_per_point, normals)
    return f, k, len(pairs[0]), len(pairs[2])


class FemTracker:
    """The FEM-based tracker of one object (module doc).

    Parameters
    ----------
    mesh : the object's rest shape (world, m) at the first frame's pose, or placed later by
        :meth:`reset`.
    config : tuning.
    rigid_stage : ``(source (V, 3), target (P, 3)) -> T_target_source (4, 4)``, or None.
    backend : the FEM's (``"auto"``, ``"numpy"``, ``"numba"``).
    clock : the clock of the stage timings, s (``time.perf_counter``: wall time;
        ``time.thread_time``: CPU time, which a loaded machine does not inflate).
    """

    def __init__(self, mesh: TetMesh, config: FemTrackerConfig = FemTrackerConfig(),
                 rigid_stage: RigidStage | None = None, backend: str = "auto",
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.mesh, self.config, self.rigid_stage, self._clock = mesh, config, rigid_stage, clock
        self.fem = CorotationalFem(mesh, config.material, backend=backend)
        self.settings = ImplicitEulerSettings(dt_s=config.dt_s, cg_iterations=config.cg_iterations, cg_tolerance=1e-6)
        self._surface = mesh.surface_nodes
        self.reset()

    def reset(self, x: np.ndarray | None = None) -> None:
        """Start from ``x`` (N, 3) m (default: the rest shape), at rest."""
        self.x = self.mesh.nodes.copy() if x is None else self.fem._check_x("x", x).copy()
        self.v = np.zeros_like(self.x)

    def track(self, cloud_world: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray,
              measured_depth_m: np.ndarray | None = None) -> TrackStep:
        """Update the mesh from one segmented cloud (P, 3) world m, seen by ``camera`` at
        ``T_world_cam``; ``measured_depth_m`` (H, W) m lets the visibility test see occluders."""
        cfg, clock = self.config, self._clock
        timings = dict.fromkeys(STAGES, 0.0)
        cloud = np.asarray(cloud_world, dtype=float)
        if cloud.ndim != 2 or cloud.shape[1] != 3:
            raise ValueError(f"cloud_world: expected shape (P, 3), got {cloud.shape}")
        if len(cloud) > cfg.max_cloud_points:
            cloud = cloud[np.linspace(0, len(cloud) - 1, cfg.max_cloud_points).astype(np.int64)]
        T_rigid = np.eye(4)
        t0 = clock()
        visible = visible_nodes(self.x, self.mesh.faces, T_world_cam, camera, cell_px=cfg.visibility_cell_px,
                                tolerance_m=cfg.visibility_tolerance_m, measured_depth_m=measured_depth_m,
                                occlusion_tolerance_m=cfg.occlusion_tolerance_m, surface=self._surface)
        timings["visibility"] = clock() - t0
        vis_idx = np.flatnonzero(visible)
        if len(vis_idx) < 4 or len(cloud) < 4:
            return TrackStep(success=False, reason=f"too little to match: {len(vis_idx)} visible nodes, {len(cloud)} cloud points",
                             x=self.x.copy(), visible=visible, T_rigid=T_rigid, n_cloud=len(cloud), n_compression=0,
                             n_stretching=0, cg_iterations=(), timings_s=timings)
        if self.rigid_stage is not None:
            t0 = clock()
            T_rigid = np.asarray(self.rigid_stage(self.x[vis_idx], cloud), dtype=float)
            if T_rigid.shape != (4, 4):
                raise ValueError(f"rigid_stage: expected a (4, 4) transform, got shape {T_rigid.shape}")
            self.x = self.x @ T_rigid[:3, :3].T + T_rigid[:3, 3]
            self.v = self.v @ T_rigid[:3, :3].T
            timings["icp"] = clock() - t0
        t0 = clock()
        tree = cKDTree(cloud, balanced_tree=False, compact_nodes=False)  # faster to build, as fast to query here
        timings["correspondences"] += clock() - t0
        k_s = cfg.stretching_stiffness * len(vis_idx) / len(cloud)
        cg_its = []
        n_c = n_s = 0
        for _ in range(int(cfg.iterations)):
            t0 = clock()
            pairs = nearest_pairs(self.x, vis_idx, cloud, tree, cfg.max_correspondence_m)
            t1 = clock()
            normals = vertex_normals(self.x, self.mesh.faces) if cfg.point_to_plane else None
            f_ext, k_node = spring_forces(self.x, cloud, pairs, cfg.compression_stiffness, k_s, normals)
            n_c, n_s = len(pairs[0]), len(pairs[2])
            t2 = clock()
            step = self.fem.step(self.x, self.v, f_ext, self.settings, ext_stiffness=k_node)
            t3 = clock()
            self.x, self.v = step.x, step.v
            cg_its.append(step.cg.iterations)
            timings["correspondences"] += t1 - t0
            timings["forces"] += t2 - t1
            timings["fem_solve"] += t3 - t2
        return TrackStep(success=True, reason="", x=self.x.copy(), visible=visible, T_rigid=T_rigid, n_cloud=len(cloud),
                         n_compression=n_c, n_stretching=n_s, cg_iterations=tuple(cg_its), timings_s=timings)


def closest_points_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The closest point of each triangle ``(a, b, c)`` to ``p``, all (K, 3) m (Ericson 2005,
    "Real-time collision detection", sec. 5.1.5: the Voronoi regions of the vertices, edges and
    face, vectorised)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        out = a + ab * (vb * denom)[:, None] + ac * (vc * denom)[:, None]  # inside the face
        # edge regions
        v_ab = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out[m] = a[m] + v_ab[m, None] * ab[m]
        w_ac = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out[m] = a[m] + w_ac[m, None] * ac[m]
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out[m] = b[m] + w_bc[m, None] * (c[m] - b[m])
    # vertex regions
    m = (d1 <= 0) & (d2 <= 0)
    out[m] = a[m]
    m = (d3 >= 0) & (d4 <= d3)
    out[m] = b[m]
    m = (d6 >= 0) & (d5 <= d6)
    out[m] = c[m]
    return out


def surface_distances(points: np.ndarray, x: np.ndarray, faces: np.ndarray, candidates: int = 8) -> np.ndarray:
    """Distance (P,) m from each point (P, 3) m to the surface ``faces`` at node positions ``x``:
    the exact point-to-triangle distance (:func:`closest_points_on_triangles`) to the
    ``candidates`` triangles with the nearest centroids, the smallest of them (issue 14's error:
    "true surface point to tracked surface")."""
    p = np.asarray(points, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    tri = np.asarray(x, dtype=float)[f]
    k = min(int(candidates), len(f))
    _, idx = cKDTree(tri.mean(axis=1)).query(p, k=k)
    idx = idx.reshape(len(p), k)
    pp = np.repeat(p, k, axis=0)
    t = tri[idx.ravel()]
    q = closest_points_on_triangles(pp, t[:, 0], t[:, 1], t[:, 2])
    return np.linalg.norm(q - pp, axis=1).reshape(len(p), k).min(axis=1)
