"""Baselines for the deformable tracker (issue 14): rigid registration only, and coherent point
drift, with the interface of :class:`.deformable_tracker.FemTracker` (``reset``, ``track`` ->
:class:`.deformable_tracker.TrackStep`).

- :class:`RigidTracker`: each frame, the rigid stage alone (ICP of the visible nodes onto the
  cloud, lecture 000 slide 40/54's "rigid process") moves the whole mesh; no deformation.
- :class:`CpdTracker`: non-rigid coherent point drift (Myronenko & Song 2010, "Point set
  registration: coherent point drift", PAMI, its non-rigid case: the displacement field
  ``v(z) = sum_k G(z, y_k) w_k`` with a Gaussian kernel of width ``beta`` and regularisation
  ``alpha``), by the ``pycpd`` library (imported lazily, only here). Each frame the visible
  surface nodes ``Y`` are registered to the cloud ``X`` (GMM with outlier weight ``w``); every
  node of the mesh, visible or not, then moves by the same field ``v`` evaluated at it, the
  coherent extension CPD's motion-coherence prior gives (there is no physical model behind it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_positive
from .deformable_tracker import STAGES, RigidStage, TrackStep
from .mesh_visibility import visible_nodes
from .tet_mesh import TetMesh

__all__ = ["RigidTracker", "CpdTracker", "CpdConfig"]


class _MeshTracker:
    def __init__(self, mesh: TetMesh, clock: Callable[[], float] = time.perf_counter,
                 visibility_cell_px: int = 4, visibility_tolerance_m: float = 0.004, occlusion_tolerance_m: float = 0.01) -> None:
        self.mesh, self._clock = mesh, clock
        self._vis = dict(cell_px=visibility_cell_px, tolerance_m=visibility_tolerance_m, occlusion_tolerance_m=occlusion_tolerance_m)
        self._surface = mesh.surface_nodes
        self.reset()

    def reset(self, x: np.ndarray | None = None) -> None:
        """Start from ``x`` (N, 3) m (default: the rest shape)."""
        self.x = self.mesh.nodes.copy() if x is None else np.array(x, dtype=float)

    def _visible(self, camera, T_world_cam, measured_depth_m, timings) -> np.ndarray:
        t0 = self._clock()
        vis = visible_nodes(self.x, self.mesh.faces, T_world_cam, camera, measured_depth_m=measured_depth_m,
                            surface=self._surface, **self._vis)
        timings["visibility"] = self._clock() - t0
        return vis

    def _step(self, visible, T, n_cloud, timings, ok=True, reason="") -> TrackStep:
        return TrackStep(success=ok, reason=reason, x=self.x.copy(), visible=visible, T_rigid=T, n_cloud=n_cloud,
                         n_compression=0, n_stretching=0, cg_iterations=(), timings_s=timings)


class RigidTracker(_MeshTracker):
    """The rigid stage alone (module doc): ``rigid_stage(source, target) -> T_target_source``."""

    def __init__(self, mesh: TetMesh, rigid_stage: RigidStage, clock: Callable[[], float] = time.perf_counter) -> None:
        self.rigid_stage = rigid_stage
        super().__init__(mesh, clock)

    def track(self, cloud_world: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray,
              measured_depth_m: np.ndarray | None = None) -> TrackStep:
        """Move the mesh rigidly onto the cloud (P, 3) world m."""
        timings = dict.fromkeys(STAGES, 0.0)
        cloud = np.asarray(cloud_world, dtype=float)
        vis = self._visible(camera, T_world_cam, measured_depth_m, timings)
        if vis.sum() < 4 or len(cloud) < 4:
            return self._step(vis, np.eye(4), len(cloud), timings, False, "too little to match")
        t0 = self._clock()
        T = np.asarray(self.rigid_stage(self.x[vis], cloud), dtype=float)
        self.x = self.x @ T[:3, :3].T + T[:3, 3]
        timings["icp"] = self._clock() - t0
        return self._step(vis, T, len(cloud), timings)


@dataclass(frozen=True)
class CpdConfig:
    """Tuning of :class:`CpdTracker` (Myronenko & Song 2010's symbols).

    Attributes
    ----------
    alpha : regularisation weight lambda of the field (> 0).
    beta_m : the Gaussian kernel's width, m (> 0).
    w : the outlier weight of the GMM, in [0, 1).
    max_iterations : EM iterations a frame (>= 1).
    sigma2_m2 : the initial variance a frame, m^2 (> 0; small: the mesh is already close).
    max_cloud_points : the cloud is thinned to at most this many points (>= 1).
    """

    alpha: float = 2.0
    beta_m: float = 0.04
    w: float = 0.1
    max_iterations: int = 30
    sigma2_m2: float = 1e-4
    max_cloud_points: int = 1000

    def __post_init__(self) -> None:
        check_positive("CpdConfig.alpha", self.alpha)
        check_positive("CpdConfig.beta_m", self.beta_m)
        check_positive("CpdConfig.sigma2_m2", self.sigma2_m2)
        if not 0.0 <= self.w < 1.0:
            raise ValueError(f"CpdConfig.w: expected a value in [0, 1), got {self.w!r}")
        for name in ("max_iterations", "max_cloud_points"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"CpdConfig.{name}: expected an integer >= 1, got {v!r}")


class CpdTracker(_MeshTracker):
    """Coherent point drift of the visible nodes, the field applied to all nodes (module doc)."""

    def __init__(self, mesh: TetMesh, config: CpdConfig = CpdConfig(), clock: Callable[[], float] = time.perf_counter) -> None:
        self.config = config
        super().__init__(mesh, clock)

    def track(self, cloud_world: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray,
              measured_depth_m: np.ndarray | None = None) -> TrackStep:
        """Register the visible nodes to the cloud (P, 3) world m by CPD and move every node."""
        from pycpd import DeformableRegistration  # the only pycpd import in vismanip

        cfg = self.config
        timings = dict.fromkeys(STAGES, 0.0)
        cloud = np.asarray(cloud_world, dtype=float)
        if len(cloud) > cfg.max_cloud_points:
            cloud = cloud[np.linspace(0, len(cloud) - 1, cfg.max_cloud_points).astype(np.int64)]
        vis = self._visible(camera, T_world_cam, measured_depth_m, timings)
        if vis.sum() < 4 or len(cloud) < 4:
            return self._step(vis, np.eye(4), len(cloud), timings, False, "too little to match")
        t0 = self._clock()
        Y = self.x[vis]
        reg = DeformableRegistration(X=cloud, Y=Y, alpha=cfg.alpha, beta=cfg.beta_m, w=cfg.w,
                                     max_iterations=int(cfg.max_iterations), sigma2=cfg.sigma2_m2)
        reg.register()
        _, W = reg.get_registration_parameters()
        # v(z) = sum_k exp(-|z - y_k|^2 / (2 beta^2)) w_k (Myronenko & Song 2010's Gaussian kernel, as pycpd's)
        d2 = np.sum((self.x[:, None, :] - Y[None, :, :]) ** 2, axis=2)
        self.x = self.x + np.exp(-d2 / (2 * cfg.beta_m**2)) @ W
        timings["correspondences"] = self._clock() - t0
        return self._step(vis, np.eye(4), len(cloud), timings)
