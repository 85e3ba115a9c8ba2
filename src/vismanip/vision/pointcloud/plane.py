"""The table plane by RANSAC, Algorithm 1 of the toss report (papers/003, sec. II.5.2)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ...config import check_positive
from ._open3d import _check_points

__all__ = ["PlaneFit", "segment_plane"]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- RANSAC plane (Algorithm 1)
@dataclass(frozen=True)
class PlaneFit:
    """Result of :func:`segment_plane`.

    Attributes
    ----------
    success : a plane with more than ``min_inliers`` inliers was found.
    reason : why not ("" on success).
    plane : (4,) ``(a, b, c, d)`` with ``a x + b y + c z + d = 0``, unit normal ``(a, b, c)``
        (sign: ``d <= 0``, i.e. the normal points away from the frame's origin, e.g. from the
        camera through the table), in the points' frame; NaN on failure.
    inlier_mask : (N,) points within ``distance_threshold_m`` of the plane.
    n_inliers : number of inliers.
    rmse_m : RMS distance of the inliers to the plane, m.
    score_m : the truncated mean distance that selected the plane (see :func:`segment_plane`), m.
    iterations : RANSAC iterations run.
    """

    success: bool
    reason: str
    plane: np.ndarray
    inlier_mask: np.ndarray
    n_inliers: int
    rmse_m: float
    score_m: float
    iterations: int

    @property
    def normal(self) -> np.ndarray:
        return self.plane[:3]

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Signed distances (N,) of points to the plane, m (positive on the normal's side)."""
        return _check_points("points", points) @ self.plane[:3] + self.plane[3]


def _fit_plane_lsq(p: np.ndarray) -> np.ndarray:
    """Least-squares plane of points (total least squares: the centroid and the direction of
    least variance), ``(a, b, c, d)`` with unit normal and ``d <= 0``."""
    c = p.mean(axis=0)
    q = p - c
    _, vecs = np.linalg.eigh(q.T @ q)  # scatter matrix; eigenvalues ascending
    n = vecs[:, 0]
    d = -float(n @ c)
    if d > 0:
        n, d = -n, -d
    return np.array([*n, d])


def segment_plane(
    points: np.ndarray,
    distance_threshold_m: float,
    *,
    num_iterations: int = 1000,
    min_inliers: int | None = None,
    probability: float = 0.999,
    seed: int | np.random.Generator | None = 0,
) -> PlaneFit:
    """Find the dominant plane (the table) by RANSAC, report sec. II.5.2, Algorithm 1
    (the iterations: ``_ransac_plane``).

    Parameters
    ----------
    points : (N, 3) points, m (any frame).
    distance_threshold_m : inlier distance ``dist``, m.
    num_iterations : maximum iterations ``k``.
    min_inliers : ``t``, the fewest inliers for a candidate plane; default ``max(3, N // 10)``.
    probability : confidence for the early stop, in (0, 1]; 1 disables it.
    seed : seed or generator of the random samples.

    Returns
    -------
    PlaneFit; ``success=False`` when no candidate had more than ``min_inliers`` inliers.

    A table at z = 1 m under some clutter:

    >>> rng = np.random.default_rng(0)
    >>> table = np.column_stack([rng.uniform(-0.5, 0.5, (200, 2)), np.ones(200)])
    >>> fit = segment_plane(np.vstack([table, rng.uniform(-0.5, 0.5, (20, 3))]), 0.01)
    >>> fit.success, (np.round(fit.plane, 3) + 0.0).tolist(), fit.n_inliers
    (True, [0.0, 0.0, 1.0, -1.0], 200)
    """
    p = _check_points("points", points, min_n=3)
    check_positive("distance_threshold_m", distance_threshold_m)
    if int(num_iterations) < 1:
        raise ValueError(f"num_iterations: expected an integer >= 1, got {num_iterations!r}")
    if not 0.0 < probability <= 1.0:
        raise ValueError(f"probability: expected a value in (0, 1], got {probability!r}")
    n = len(p)
    t = max(3, n // 10) if min_inliers is None else int(min_inliers)
    dist = float(distance_threshold_m)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    best_params, best_error, itr = _ransac_plane(p, t, dist, int(num_iterations), probability, rng)
    if best_params is None:
        return PlaneFit(success=False, reason=f"no plane with more than {t} inliers within {dist} m in {itr} iterations",
                        plane=np.full(4, np.nan), inlier_mask=np.zeros(n, bool), n_inliers=0, rmse_m=math.nan,
                        score_m=math.nan, iterations=itr)
    d_all = np.abs(p @ best_params[:3] + best_params[3])
    mask = d_all < dist
    rmse = float(np.sqrt(np.mean(d_all[mask] ** 2)))
    log.debug("plane %s: %d inliers of %d after %d iterations", np.round(best_params, 4), mask.sum(), n, itr)
    return PlaneFit(success=True, reason="", plane=best_params, inlier_mask=mask, n_inliers=int(mask.sum()), rmse_m=rmse,
                    score_m=best_error, iterations=itr)


def _ransac_plane(
    p: np.ndarray, t: int, dist: float, num_iterations: int, probability: float, rng: np.random.Generator
) -> tuple[np.ndarray | None, float, int]:
    """Algorithm 1's iterations: the best plane (None: no candidate), its score, iterations run.

    Per iteration (Algorithm 1, lines 5-20): three random points define a plane (``params``);
    every point closer than ``dist`` is an inlier (line 9 of the report compares with ``t``,
    a typo for ``dist``); with more than ``t`` inliers the plane is refit to them by least
    squares (line 14) and scored by the average distance of the points to it (line 15),
    keeping the best (lines 16-18, where "best_error = error" means ``model_error``).

    Two choices where the report is vague, both what the field does: the score is the average
    distance over *all* points truncated at ``dist`` (MSAC, Torr & Zisserman 2000), so clutter
    far from the plane does not dominate it and more inliers mean a lower score; and the loop
    stops early once ``probability`` of having drawn an all-inlier sample is reached (the
    standard adaptive RANSAC bound ``k = log(1 - p) / log(1 - w^3)``, w the inlier ratio).
    """
    n = len(p)
    best_params, best_error = None, math.inf
    k_needed, itr = num_iterations, 0
    while itr < min(num_iterations, k_needed):
        itr += 1
        sample = p[rng.choice(n, 3, replace=False)]  # line 5: three points
        normal = np.cross(sample[1] - sample[0], sample[2] - sample[0])
        norm = np.linalg.norm(normal)
        if norm < 1e-12:
            continue  # collinear sample: no plane
        normal /= norm
        params = np.array([*normal, -normal @ sample[0]])  # line 6
        inliers = np.abs(p @ params[:3] + params[3]) < dist  # lines 7-12
        if inliers.sum() <= t:  # line 13
            continue
        params = _fit_plane_lsq(p[inliers])  # line 14: least-squares refit
        d_all = np.abs(p @ params[:3] + params[3])
        model_error = float(np.mean(np.minimum(d_all, dist)))  # line 15 (MSAC-truncated)
        if model_error < best_error:  # lines 16-18
            best_params, best_error = params, model_error
            w = float(np.mean(d_all < dist))
            if probability < 1.0 and w > 0.0:
                k_needed = itr if w >= 1.0 else int(math.ceil(math.log(1 - probability) / math.log(1 - w**3)))
    return best_params, best_error, itr
