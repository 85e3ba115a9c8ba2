"""Grasps for a parallel-jaw hand from a set of surface points: top-down antipodal search.

:func:`plan_top_grasp` searches top-down grasps (the jaw's closing axis horizontal, the hand
coming straight down) over a grid of centres, yaws and heights, and keeps the candidates for
which (1) the object fills the space between the pads at that height (points within the pads'
face), no wider than the open jaw less a clearance on each side; (2) the fingers' columns at
full opening are free of points from the pads' bottom up, so the open fingers come down past
the object; (3) the palm's footprint is free of points above the palm's underside; (4) the pads
stay above the table. Among those it prefers a centre near the points' centroid, a height near
their mid-height, a symmetric closing, a narrow closing (the pads square to the faces, as an
antipodal grasp is) and more points between the pads (a larger contact); the object must span
the pads' face across the closing axis (not an edge or a tangent chord, which slip out).

This is the grasp of the ORACLE (on the true mesh) and of skills that have a point model of the
object; a skill that has a quadric aligns the jaw with the quadric's axes instead (papers/001
Sec. III-B.5): :func:`quadric_top_grasp`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..types import as_vector

__all__ = ["JawGeometry", "TopGrasp", "plan_top_grasp", "quadric_top_grasp", "tcp_rotation"]


@dataclass(frozen=True)
class JawGeometry:
    """A parallel jaw in its TCP frame (z along the approach, y the closing axis), metres.

    max_width_m : full opening (Franka Hand: 80 mm).
    clearance_m : free space kept between the object and each open pad.
    pad_width_m : pad face across the closing axis (along x).
    pad_height_m : pad face along the approach (z), centred on the TCP.
    finger_thickness_m : finger extent outward from the pad face.
    palm_below_tcp_m : distance from the TCP up to the palm's underside (Franka: 0.045).
    palm_half_m : (x, y) half extents of the palm's footprint.
    table_clearance_m : pads' lowest edge above the table.
    max_face_slope : tangent of the largest angle between a touched face and the pad (25 deg).
    """

    max_width_m: float = 0.08
    clearance_m: float = 0.004
    pad_width_m: float = 0.02
    pad_height_m: float = 0.024
    finger_thickness_m: float = 0.014
    palm_below_tcp_m: float = 0.045
    palm_half_m: tuple[float, float] = (0.03, 0.105)
    table_clearance_m: float = 0.006
    max_face_slope: float = 0.47


@dataclass(frozen=True)
class TopGrasp:
    """A top-down grasp: TCP position ``p_world`` (3,) m, ``yaw_rad`` of the closing axis from
    the world x axis, ``R_world_tcp`` (3, 3) (z down, y the closing axis), the object's width
    between the pads ``width_m``, the candidates that passed ``n_feasible`` of ``n_candidates``,
    and ``success`` / ``reason``."""

    success: bool
    reason: str
    p_world: np.ndarray
    yaw_rad: float
    R_world_tcp: np.ndarray
    width_m: float
    score: float
    n_feasible: int
    n_candidates: int


def tcp_rotation(yaw_rad: float) -> np.ndarray:
    """R_world_tcp of a top-down grasp: TCP z straight down, y (closing) at ``yaw_rad``.

    >>> R = tcp_rotation(0.0)
    >>> R[:, 2].tolist(), R[:, 1].tolist()
    ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0])
    """
    y = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def fill_convex(parts, step_m: float = 0.005) -> np.ndarray:
    """Points filling convex pieces (each a (P, 3) vertex array) on a grid of ``step_m``, with
    their vertices: surface points alone cannot tell a solid box from a thin wall, which the
    jaw could close on.

    >>> cube = np.array([[x, y, z] for x in (0, .02) for y in (0, .02) for z in (0, .02)], float)
    >>> len(fill_convex([cube], 0.005)) > 8
    True
    """
    from scipy.spatial import Delaunay

    out = []
    for part in parts:
        part = np.asarray(part, dtype=float)
        lo, hi = part.min(axis=0), part.max(axis=0)
        axes = [np.arange(lo[k] + step_m / 2, hi[k], step_m) for k in range(3)]
        out.append(part)
        if min(len(a) for a in axes) == 0:
            continue
        grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
        try:
            inside = Delaunay(part).find_simplex(grid) >= 0
        except Exception:  # noqa: BLE001 - a flat piece (qhull cannot triangulate it): its vertices only
            continue
        out.append(grid[inside])
    return np.vstack(out) if out else np.zeros((0, 3))


def _voxel_subsample(pts: np.ndarray, max_points: int, voxel_m: float = 0.003) -> np.ndarray:
    """One point per voxel, the voxel doubled until at most ``max_points`` remain (a stride
    would leave holes in the occupancy the checks rely on)."""
    while len(pts) > max_points:
        _, keep = np.unique(np.floor(pts / voxel_m).astype(np.int64), axis=0, return_index=True)
        if len(keep) <= max_points:
            return pts[np.sort(keep)]
        voxel_m *= 1.5
    return pts


def _failed(reason: str, n: int) -> TopGrasp:
    return TopGrasp(success=False, reason=reason, p_world=np.full(3, np.nan), yaw_rad=math.nan,
                    R_world_tcp=np.full((3, 3), np.nan), width_m=math.nan, score=-math.inf, n_feasible=0, n_candidates=n)


def _evaluate(pts: np.ndarray, centres: np.ndarray, yaw: float, z: float, jaw: JawGeometry,
              obstacles: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Feasibility, width, asymmetry and contact count of the grasps at ``centres`` (M, 2),
    closing axis at ``yaw``, TCP height ``z`` (module doc, checks 1-3)."""
    d = np.array([math.cos(yaw), math.sin(yaw)])
    n = np.array([-d[1], d[0]])
    rel = pts[None, :, :2] - centres[:, None, :]  # (M, N, 2)
    a = rel @ d  # along the closing axis
    b = rel @ n  # across
    h = pts[None, :, 2] - z  # above the TCP
    half_open = jaw.max_width_m / 2.0
    between = (np.abs(b) < jaw.pad_width_m / 2.0) & (np.abs(h) < jaw.pad_height_m / 2.0) & (np.abs(a) < half_open)
    count = between.sum(axis=1)
    a_in = np.where(between, a, np.nan)
    with np.errstate(all="ignore"):
        a_max = np.nanmax(np.where(count[:, None] > 0, a_in, 0.0), axis=1)
        a_min = np.nanmin(np.where(count[:, None] > 0, a_in, 0.0), axis=1)
    # the pads' whole face bears on the object: it spans the face across the closing axis (an
    # edge or a tangent chord of a round object would slip out of the jaw)
    b_in = np.where(between, b, np.nan)
    with np.errstate(all="ignore"):
        b_lo = np.nanmin(np.where(count[:, None] > 0, b_in, 0.0), axis=1)
        b_hi = np.nanmax(np.where(count[:, None] > 0, b_in, 0.0), axis=1)
    spans = (b_lo < -0.3 * jaw.pad_width_m) & (b_hi > 0.3 * jaw.pad_width_m)
    # and bears squarely (antipodal): the object's extreme along the closing axis is about the
    # same on both halves of each pad's face, i.e. the faces the pads touch are square to the
    # axis within ``max_face_slope`` (a corner cut across has faces at an angle and squeezes out)
    ext_b = _half_extents(a, b, between)
    with np.errstate(invalid="ignore"):  # a half with no point: inf - inf, not square
        slope_hi = np.abs(ext_b[1][0] - ext_b[0][0]) / (jaw.pad_width_m / 2.0)
        slope_lo = np.abs(ext_b[1][1] - ext_b[0][1]) / (jaw.pad_width_m / 2.0)
        spans &= (slope_hi < jaw.max_face_slope) & (slope_lo < jaw.max_face_slope)
    # along the pads' height: faces that lean so that the object widens upward under both pads
    # squeeze it up and out of the jaw (a round object held below its equator); leaning the
    # other way (a wedge, a bottle's shoulder) presses it onto the table, which holds
    ext_h = _half_extents(a, h, between)
    with np.errstate(invalid="ignore"):
        widen = ((ext_h[1][0] - ext_h[0][0]) + (ext_h[0][1] - ext_h[1][1])) / (jaw.pad_height_m / 2.0)
        spans &= widen < jaw.max_face_slope
    fits = (count >= 3) & spans & (np.maximum(np.abs(a_max), np.abs(a_min)) < half_open - jaw.clearance_m)
    finger_col = ((np.abs(a) >= half_open) & (np.abs(a) < half_open + jaw.finger_thickness_m)
                  & (np.abs(b) < jaw.pad_width_m / 2.0 + 0.003) & (h > -jaw.pad_height_m / 2.0))
    palm = (np.abs(b) < jaw.palm_half_m[0]) & (np.abs(a) < jaw.palm_half_m[1]) & (h > jaw.palm_below_tcp_m)
    ok = fits & ~finger_col.any(axis=1) & ~palm.any(axis=1)
    if obstacles is not None and len(obstacles):
        ok &= _hand_free(obstacles, centres, d, n, z, jaw)
    return ok, a_max - a_min, np.abs(a_max + a_min) / 2.0, count


def _half_extents(a: np.ndarray, coord: np.ndarray, between: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(max a, min a) of the points between the pads on each half of the pads' face split by
    ``coord`` (negative half first): (M,) arrays, -inf / inf where a half holds no point."""
    out = []
    for side in (coord < 0, coord >= 0):
        sel = between & side
        out.append((np.where(sel, a, -np.inf).max(axis=1), np.where(sel, a, np.inf).min(axis=1)))
    return out


def _hand_free(obstacles: np.ndarray, centres: np.ndarray, d: np.ndarray, n: np.ndarray, z: float, jaw: JawGeometry) -> np.ndarray:
    """(M,) True where no obstacle point lies in the volume the descending hand sweeps: the
    open jaw and its fingers from the pads' bottom up, and the palm's footprint above its
    underside (module doc, checks 2-3 applied to the other objects)."""
    rel = obstacles[None, :, :2] - centres[:, None, :]
    a = np.abs(rel @ d)
    b = np.abs(rel @ n)
    h = obstacles[None, :, 2] - z
    jaw_zone = (a < jaw.max_width_m / 2.0 + jaw.finger_thickness_m + jaw.clearance_m) & (b < jaw.pad_width_m / 2.0 + 0.005) & (h > -jaw.pad_height_m / 2.0 - 0.003)
    palm = (b < jaw.palm_half_m[0] + 0.005) & (a < jaw.palm_half_m[1] + 0.005) & (h > jaw.palm_below_tcp_m - 0.005)
    return ~(jaw_zone | palm).any(axis=1)


def plan_top_grasp(points_world: np.ndarray, table_height_m: float, jaw: JawGeometry = JawGeometry(),
                   yaw_step_deg: float = 15.0, grid_step_m: float = 0.01, n_heights: int = 6,
                   max_points: int = 2500, obstacles_world: np.ndarray | None = None) -> TopGrasp:
    """The best top-down grasp of an object given as surface points (module doc).

    Parameters
    ----------
    points_world : (N, 3) points on the object's surface, world frame (z up), m.
    table_height_m : world z of the surface the object stands on, m.
    jaw : the hand's jaw.
    yaw_step_deg : yaw grid of the closing axis over [0, 180) deg.
    grid_step_m : grid of the TCP's horizontal position, m.
    n_heights : TCP heights tried between the lowest allowed and the object's top.
    max_points : the points are thinned to at most this many (one per voxel).
    obstacles_world : (K, 3) points of other objects nearby, world, m: the hand's swept volume
        must stay clear of them.

    Examples
    --------
    A 5 x 5 x 10 cm box standing on a table at z = 0 is grasped across one of its faces:

    >>> g = np.mgrid[-0.025:0.0251:0.005, -0.025:0.0251:0.005, 0:0.1001:0.005].reshape(3, -1).T
    >>> box = g[(np.abs(g[:, 0]) > 0.024) | (np.abs(g[:, 1]) > 0.024) | (g[:, 2] > 0.099)]
    >>> grasp = plan_top_grasp(box, 0.0)
    >>> grasp.success, bool(0.049 < grasp.width_m < 0.072), bool(np.linalg.norm(grasp.p_world[:2]) < 0.011)
    (True, True, True)
    """
    pts = np.asarray(points_world, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4 or not np.all(np.isfinite(pts)):
        raise ValueError(f"points_world: expected (N >= 4, 3) finite points in m, got shape {pts.shape}")
    pts = _voxel_subsample(pts, max_points)
    obs = None
    if obstacles_world is not None and len(obstacles_world):
        obs = np.asarray(obstacles_world, dtype=float).reshape(-1, 3)
        # only what is near enough to matter: within the palm's reach of the object
        near = np.linalg.norm(obs[:, :2] - pts[:, :2].mean(axis=0), axis=1) < float(np.ptp(pts[:, :2], axis=0).max()) / 2 + 0.16
        obs = _voxel_subsample(obs[near], max_points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    xs = np.arange(lo[0], hi[0] + 1e-9, grid_step_m)
    ys = np.arange(lo[1], hi[1] + 1e-9, grid_step_m)
    centres = np.array(np.meshgrid(xs, ys, indexing="ij")).reshape(2, -1).T
    z_lo = table_height_m + jaw.table_clearance_m + jaw.pad_height_m / 2.0
    z_hi = hi[2] - 0.3 * jaw.pad_height_m
    heights = np.linspace(z_lo, max(z_lo, z_hi), n_heights)
    yaws = np.radians(np.arange(0.0, 180.0, yaw_step_deg))
    c0 = pts[:, :2].mean(axis=0)
    z_mid = 0.5 * (lo[2] + hi[2])
    size = max(float(np.ptp(pts[:, :2], axis=0).max()), 1e-3)
    best, n_ok, n_all = None, 0, 0
    for z in heights:
        for yaw in yaws:
            ok, width, asym, count = _evaluate(pts, centres, float(yaw), float(z), jaw, obs)
            n_all += len(ok)
            n_ok += int(ok.sum())
            if not ok.any():
                continue
            score = (-np.linalg.norm(centres - c0, axis=1) / size - 0.5 * abs(z - z_mid) / max(hi[2] - lo[2], 1e-3)
                     - 2.0 * asym / jaw.max_width_m - 0.5 * width / jaw.max_width_m + 0.2 * np.minimum(count, 50) / 50.0)
            score = np.where(ok, score, -np.inf)
            k = int(np.argmax(score))
            if best is None or score[k] > best[0]:
                best = (float(score[k]), centres[k], float(yaw), float(z), float(width[k]))
    if best is None:
        return _failed("no top-down grasp fits the jaw", n_all)
    score, c, yaw, z, width = best
    return TopGrasp(success=True, reason="ok", p_world=np.array([c[0], c[1], z]), yaw_rad=yaw, R_world_tcp=tcp_rotation(yaw),
                    width_m=width, score=score, n_feasible=n_ok, n_candidates=n_all)


def quadric_top_grasp(centre_world: np.ndarray, axes_world: np.ndarray, semi_axes_m: np.ndarray, table_height_m: float,
                      jaw: JawGeometry = JawGeometry()) -> TopGrasp:
    """A top-down grasp from an ellipsoid (papers/001 Sec. III-B.5: the jaw closes along the
    object's minor axis, perpendicular to its major axis).

    The horizontal axis of the ellipsoid with the smallest horizontal extent becomes the closing
    axis; the TCP goes to the centre's height (or the lowest height that keeps the pads above
    the table). Fails when that extent does not fit the open jaw.

    Parameters
    ----------
    centre_world : (3,) ellipsoid centre, m.
    axes_world : (3, 3) its axes as columns (unit vectors), world frame.
    semi_axes_m : (3,) semi-axis lengths along those columns, m.
    table_height_m : world z of the support, m.

    >>> g = quadric_top_grasp([0.5, 0, 0.1], np.eye(3), [0.02, 0.05, 0.1], 0.0)
    >>> g.success, round(g.width_m, 3), round(math.degrees(g.yaw_rad) % 180, 1)
    (True, 0.04, 0.0)
    """
    c = as_vector("centre_world", centre_world, 3)
    A = np.asarray(axes_world, dtype=float)
    s = as_vector("semi_axes_m", semi_axes_m, 3)
    if A.shape != (3, 3):
        raise ValueError(f"axes_world: expected a (3, 3) matrix of axis columns, got shape {A.shape}")
    # horizontal half-extent of the ellipsoid along a horizontal unit direction u: sqrt(u^T M u)
    # with M = A diag(s^2) A^T (the support function of the ellipsoid)
    M = A @ np.diag(s**2) @ A.T
    yaws = np.radians(np.arange(0.0, 180.0, 5.0))
    ext = np.array([math.sqrt(max(float(np.array([math.cos(y), math.sin(y), 0.0]) @ M @ np.array([math.cos(y), math.sin(y), 0.0])), 0.0))
                    for y in yaws])
    k = int(np.argmin(ext))
    width = 2.0 * float(ext[k])
    if width > jaw.max_width_m - 2.0 * jaw.clearance_m:
        return _failed(f"the object's narrowest horizontal extent {width * 1000:.0f} mm does not fit the jaw", len(yaws))
    z = max(float(c[2]), table_height_m + jaw.table_clearance_m + jaw.pad_height_m / 2.0)
    return TopGrasp(success=True, reason="ok", p_world=np.array([c[0], c[1], z]), yaw_rad=float(yaws[k]),
                    R_world_tcp=tcp_rotation(float(yaws[k])), width_m=width, score=0.0, n_feasible=1, n_candidates=len(yaws))
