"""Sparse stereo front end: Harris points in a user box, KLT into the second view, a sparse 3-D model.

Paper 001 (Dune et al., the SAM robot), Sec. III-A.1 "Sparse Object Model estimation": the user
draws a box around the object (two clicks); Harris points are extracted in the box of one view,
"their relatives are searched within the second view" with the KLT differential tracker, and
"thanks to the stereo rig calibration" a sparse 3-D model is built (about 100 ms in the paper).
Sec. III-A.2: during the motion the points are tracked "in each optical flow with KLT"
(:class:`StereoKLTTracker`).

What the paper leaves open, chosen as the field does it:

- Harris points: :func:`cv2.goodFeaturesToTrack` with ``useHarrisDetector=True`` (Shi-Tomasi's
  selection -- quality level relative to the best response, minimum distance -- on the Harris
  response), refined to sub-pixel with :func:`cv2.cornerSubPix`.
- Matching: pyramidal Lucas-Kanade (Bouguet's implementation, :func:`cv2.calcOpticalFlowPyrLK`)
  from left to right, then back from right to left; a point whose round trip misses its start
  by more than ``fb_max_px`` is rejected (the forward-backward check of Kalal et al., ICPR 2010).
- The calibration check: for a rectified pair the match must lie on the same row
  (``|v_l - v_r| <= epipolar_max_px``) with a disparity ``u_l - u_r`` in range; for a general
  calibrated rig the match must lie within ``epipolar_max_px`` of the epipolar line
  ``F x_l`` (``F = K_r^-T [t]x R K_l^-1`` with ``(R, t) = T_right_left``).
- Triangulation: rectified -- ``Z = f B / d``; general -- linear (DLT) triangulation,
  :func:`cv2.triangulatePoints`. Points come out in the LEFT camera frame (optical: x right,
  y down, z forward), metres.

Images are grey ``(H, W)`` uint8 or RGB ``(H, W, 3)`` uint8 (vismanip's convention), already
undistorted (and rectified for :func:`sparse_model_rectified`). Pixels use OpenCV's convention
(integer = pixel centre). Boxes are ``(u_min, v_min, u_max, v_max)`` in px, left image.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ..config import check_positive, check_range
from ..spatial import inv_T, skew
from .images import as_gray

__all__ = [
    "RectifiedRig",
    "SparseStereoConfig",
    "SparseStereoResult",
    "StereoKLTTracker",
    "StereoRig",
    "StereoTrackResult",
    "benchmark_sparse_model",
    "coarse_disparity",
    "epipolar_distance_px",
    "harris_points",
    "klt_forward_backward",
    "sparse_model_calibrated",
    "sparse_model_rectified",
]

#: Rejection reasons counted in :attr:`SparseStereoResult.n_rejected`, in the order they are tested.
REJECT_REASONS = ("klt_lost", "forward_backward", "outside_image", "epipolar", "disparity", "neighbours", "behind_camera")


@dataclass(frozen=True)
class SparseStereoConfig:
    """Parameters of the Harris/KLT front end (validated on construction).

    Attributes
    ----------
    max_points : most Harris points taken in the box.
    quality_level : Harris response threshold relative to the box's best response (0, 1).
    min_distance_px : minimum distance between two Harris points, px.
    block_size_px : Harris neighbourhood (structure tensor window), px.
    harris_k : Harris' k in ``det - k trace^2``.
    subpix_half_window_px : half side of cornerSubPix's window, px; 0 disables refinement.
    klt_window_px : side of the KLT window, px (odd).
    klt_levels : pyramid levels above the base image.
    klt_max_iter, klt_eps : KLT stopping criteria per level (iterations, px).
    fb_max_px : largest forward-backward round-trip error, px.
    epipolar_max_px : largest distance to the epipolar line (``|v_l - v_r|`` when rectified), px.
    disparity_range_px : accepted ``u_l - u_r`` of a rectified pair, px (a point in front of a
        rig whose right camera is to the right of the left one has ``d > 0``).
    neighbour_k, neighbour_max_px : rectified pairs: a point whose disparity differs by more
        than ``neighbour_max_px`` from the median of its ``neighbour_k`` nearest neighbours' (in
        the left image) is rejected -- a smoothness (disparity-gradient) check that removes KLT
        matches locked one period off on a repetitive texture; 0 (default) disables it. On the
        real chessboard pairs it removed more good points than bad ones (wrong matches come in
        clusters), so it is off by default.
    """

    max_points: int = 500
    quality_level: float = 0.001
    min_distance_px: float = 2.0
    block_size_px: int = 3
    harris_k: float = 0.04
    subpix_half_window_px: int = 3
    klt_window_px: int = 15
    klt_levels: int = 3
    klt_max_iter: int = 30
    klt_eps: float = 0.01
    fb_max_px: float = 0.5
    epipolar_max_px: float = 1.0
    disparity_range_px: tuple[float, float] = (0.5, 1000.0)
    neighbour_k: int = 0
    neighbour_max_px: float = 3.0

    def __post_init__(self) -> None:
        check_positive("max_points", self.max_points)
        check_range("quality_level", self.quality_level, 1e-6, 1.0)
        check_positive("min_distance_px", self.min_distance_px)
        check_range("block_size_px", self.block_size_px, 2, 31)
        check_range("subpix_half_window_px", self.subpix_half_window_px, 0, 31)
        check_range("klt_window_px", self.klt_window_px, 3, 101)
        check_range("klt_levels", self.klt_levels, 0, 8)
        check_positive("klt_max_iter", self.klt_max_iter)
        check_positive("klt_eps", self.klt_eps)
        check_positive("fb_max_px", self.fb_max_px)
        check_positive("epipolar_max_px", self.epipolar_max_px)
        check_range("neighbour_k", self.neighbour_k, 0, 1000)
        check_positive("neighbour_max_px", self.neighbour_max_px)
        lo, hi = self.disparity_range_px
        if not lo <= hi:
            raise ValueError(f"disparity_range_px: expected (min, max) with min <= max, got {self.disparity_range_px!r}")


@dataclass(frozen=True)
class RectifiedRig:
    """A rectified stereo pair: common focal ``f`` (px), principal point, baseline ``B`` (m).

    The right camera sits at ``+B`` along the left camera's x axis (OpenCV's stereoRectify with
    ``P2[0, 3] = -f B``), so ``Z = f B / (u_l - u_r)``.
    """

    f_px: float
    cx_px: float
    cy_px: float
    baseline_m: float

    def __post_init__(self) -> None:
        check_positive("f_px", self.f_px)
        check_positive("baseline_m", self.baseline_m)

    @classmethod
    def from_projections(cls, P1: np.ndarray, P2: np.ndarray) -> RectifiedRig:
        """From OpenCV's rectified projection matrices ``P1``, ``P2`` (3, 4) of ``stereoRectify``."""
        P1, P2 = np.asarray(P1, float), np.asarray(P2, float)
        f = P1[0, 0]
        return cls(f_px=f, cx_px=P1[0, 2], cy_px=P1[1, 2], baseline_m=-P2[0, 3] / f)


@dataclass(frozen=True)
class StereoRig:
    """A calibrated (undistorted, not necessarily rectified) rig.

    ``K_left``, ``K_right`` (3, 3) intrinsics; ``T_left_right`` (4, 4) pose of the right camera
    in the left camera frame (m).
    """

    K_left: np.ndarray
    K_right: np.ndarray
    T_left_right: np.ndarray

    def __post_init__(self) -> None:
        for name in ("K_left", "K_right"):
            if np.shape(getattr(self, name)) != (3, 3):
                raise ValueError(f"{name}: expected shape (3, 3), got {np.shape(getattr(self, name))}")
        if np.shape(self.T_left_right) != (4, 4):
            raise ValueError(f"T_left_right: expected shape (4, 4), got {np.shape(self.T_left_right)}")

    @property
    def fundamental(self) -> np.ndarray:
        """``F`` (3, 3) with ``x_r^T F x_l = 0`` (pixels): ``K_r^-T [t]x R K_l^-1``, ``(R, t) = T_right_left``."""
        T_rl = inv_T(np.asarray(self.T_left_right, float))
        E = skew(T_rl[:3, 3]) @ T_rl[:3, :3]  # essential matrix, x_r^T E x_l = 0 (normalised)
        return np.linalg.inv(self.K_right).T @ E @ np.linalg.inv(self.K_left)

    def projections(self) -> tuple[np.ndarray, np.ndarray]:
        """``(P_left, P_right)`` (3, 4): ``K_l [I | 0]`` and ``K_r [R | t]`` of ``T_right_left``."""
        T_rl = inv_T(np.asarray(self.T_left_right, float))
        P_l = np.asarray(self.K_left, float) @ np.hstack([np.eye(3), np.zeros((3, 1))])
        return P_l, np.asarray(self.K_right, float) @ T_rl[:3, :]


@dataclass(frozen=True)
class SparseStereoResult:
    """The sparse 3-D model of Sec. III-A.1.

    Attributes
    ----------
    points_uv_left, points_uv_right : (N, 2) matched pixels, px.
    points_cam : (N, 3) points in the LEFT camera frame, m (None without a calibration).
    disparity_px : (N,) ``u_l - u_r`` (rectified pairs; NaN otherwise).
    epipolar_error_px : (N,) distance to the epipolar line (``|v_l - v_r|`` rectified), px.
    n_candidates : Harris points found in the box.
    n_rejected : rejected points by reason (keys :data:`REJECT_REASONS`).
    time_s : wall time of detection + matching + triangulation, s.
    """

    points_uv_left: np.ndarray
    points_uv_right: np.ndarray
    points_cam: np.ndarray | None
    disparity_px: np.ndarray
    epipolar_error_px: np.ndarray
    n_candidates: int
    n_rejected: dict[str, int] = field(default_factory=dict)
    time_s: float = 0.0
    reason: str = ""

    @property
    def n_points(self) -> int:
        return len(self.points_uv_left)

    @property
    def success(self) -> bool:
        return self.n_points > 0


def _box_mask(shape: tuple[int, int], box) -> np.ndarray:
    if box is None:
        return np.full(shape, 255, np.uint8)
    b = np.asarray(box, dtype=float)
    if b.shape != (4,) or not np.all(np.isfinite(b)) or b[2] <= b[0] or b[3] <= b[1]:
        raise ValueError(f"box: expected (u_min, v_min, u_max, v_max) px with max > min, got {np.asarray(box).tolist()}")
    h, w = shape
    u0, v0 = max(int(np.ceil(b[0])), 0), max(int(np.ceil(b[1])), 0)
    u1, v1 = min(int(np.floor(b[2])), w - 1), min(int(np.floor(b[3])), h - 1)
    mask = np.zeros(shape, np.uint8)
    if u1 >= u0 and v1 >= v0:
        mask[v0 : v1 + 1, u0 : u1 + 1] = 255
    return mask


def harris_points(image: np.ndarray, box=None, config: SparseStereoConfig | None = None) -> np.ndarray:
    """Harris corners inside ``box`` of ``image`` (Sec. III-A.1: "Harris points are extracted
    from the region of interest").

    Parameters
    ----------
    image : (H, W) grey or (H, W, 3) RGB uint8.
    box : (u_min, v_min, u_max, v_max) px, inclusive; None = the whole image.
    config : detector parameters (default :class:`SparseStereoConfig`).

    Returns
    -------
    (N, 2) corner pixels (u, v), strongest first, sub-pixel refined; N <= ``max_points``.

    Examples
    --------
    A white square on black has its four corners found:

    >>> img = np.zeros((60, 60), np.uint8); img[20:40, 20:40] = 255
    >>> pts = harris_points(img)
    >>> len(pts), bool(np.all(np.abs(pts - 29.5) < 12))
    (4, True)
    """
    cfg = config or SparseStereoConfig()
    gray = as_gray("image", image)
    mask = _box_mask(gray.shape, box)
    pts = cv2.goodFeaturesToTrack(
        gray, maxCorners=int(cfg.max_points), qualityLevel=cfg.quality_level, minDistance=cfg.min_distance_px,
        mask=mask, blockSize=int(cfg.block_size_px), useHarrisDetector=True, k=cfg.harris_k,
    )
    if pts is None:
        return np.zeros((0, 2))
    if cfg.subpix_half_window_px > 0:
        half = int(cfg.subpix_half_window_px)
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
        pts = cv2.cornerSubPix(gray, pts.astype(np.float32), (half, half), (-1, -1), crit)
    return pts.reshape(-1, 2).astype(float)


def _klt(prev: np.ndarray, nxt: np.ndarray, pts: np.ndarray, guess: np.ndarray | None, cfg: SparseStereoConfig):
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, int(cfg.klt_max_iter), cfg.klt_eps)
    win = (int(cfg.klt_window_px), int(cfg.klt_window_px))
    p0 = pts.astype(np.float32).reshape(-1, 1, 2)
    flags = 0
    p1 = None
    if guess is not None:
        p1 = guess.astype(np.float32).reshape(-1, 1, 2).copy()
        flags = cv2.OPTFLOW_USE_INITIAL_FLOW
    p1, st, _ = cv2.calcOpticalFlowPyrLK(prev, nxt, p0, p1, winSize=win, maxLevel=int(cfg.klt_levels), criteria=crit, flags=flags)
    return p1.reshape(-1, 2).astype(float), st.reshape(-1).astype(bool)


def klt_forward_backward(
    image_a: np.ndarray, image_b: np.ndarray, uv_a: np.ndarray, config: SparseStereoConfig | None = None,
    guess_b: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pyramidal KLT of ``uv_a`` from ``image_a`` into ``image_b``, and back (forward-backward check).

    Parameters
    ----------
    image_a, image_b : grey or RGB uint8 images of the same size.
    uv_a : (N, 2) pixels in ``image_a``.
    config : KLT parameters.
    guess_b : (N, 2) initial positions in ``image_b`` (default: ``uv_a``).

    Returns
    -------
    uv_b : (N, 2) tracked pixels in ``image_b``.
    found : (N,) bool, KLT converged both ways.
    fb_error_px : (N,) distance from ``uv_a`` to the back-tracked point, px (inf where lost).
    """
    cfg = config or SparseStereoConfig()
    a, b = as_gray("image_a", image_a), as_gray("image_b", image_b)
    if a.shape != b.shape:
        raise ValueError(f"image_b: expected the size of image_a {a.shape}, got {b.shape}")
    uv_a = np.asarray(uv_a, float).reshape(-1, 2)
    if len(uv_a) == 0:
        return np.zeros((0, 2)), np.zeros(0, bool), np.zeros(0)
    uv_b, st_f = _klt(a, b, uv_a, guess_b, cfg)
    back, st_b = _klt(b, a, uv_b, uv_a, cfg)
    found = st_f & st_b
    fb = np.where(found, np.linalg.norm(back - uv_a, axis=1), np.inf)
    return uv_b, found, fb


def epipolar_distance_px(F: np.ndarray, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
    """Distance (px) of each right pixel to the epipolar line ``F x_l`` of its left pixel.

    >>> F = np.array([[0.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # rectified pair: same row
    >>> epipolar_distance_px(F, [[10.0, 20.0]], [[5.0, 22.5]])
    array([2.5])
    """
    F = np.asarray(F, float)
    xl = np.hstack([np.asarray(uv_left, float).reshape(-1, 2), np.ones((len(np.reshape(uv_left, (-1, 2))), 1))])
    xr = np.hstack([np.asarray(uv_right, float).reshape(-1, 2), np.ones((len(xl), 1))])
    lines = xl @ F.T  # rows: l = F x_l
    return np.abs(np.sum(lines * xr, axis=1)) / np.hypot(lines[:, 0], lines[:, 1])


def _reject(keep: np.ndarray, bad: np.ndarray, reason: str, counts: dict[str, int]) -> None:
    """Count the still-kept points that fail a check under ``reason`` and drop them."""
    hit = keep & bad
    counts[reason] = int(np.count_nonzero(hit))
    keep &= ~bad


def coarse_disparity(left: np.ndarray, right: np.ndarray, max_disparity_px: float = 256.0, scale: float = 0.5) -> np.ndarray:
    """Dense coarse disparity (H, W) of a rectified pair, px at full resolution, NaN where unknown.

    Semi-global matching (Hirschmueller 2008, :class:`cv2.StereoSGBM`) on the pair downscaled
    by ``scale``: only the starting point of the KLT match of each Harris point (KLT alone
    converges from a few tens of px at most, and locks onto the wrong square of a repetitive
    texture such as a chessboard; SGM's smoothness term resolves that).
    """
    gl, gr = as_gray("left", left), as_gray("right", right)
    check_positive("max_disparity_px", max_disparity_px)
    check_range("scale", scale, 0.05, 1.0)
    ls = cv2.resize(gl, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    rs = cv2.resize(gr, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    bs = 5
    nd = max(16, int(np.ceil(max_disparity_px * scale / 16.0)) * 16)
    # SGBM leaves the leftmost numDisparities columns unmatched: pad both images on the left
    # (replicated border) and crop the padding off the result.
    ls = cv2.copyMakeBorder(ls, 0, 0, nd, 0, cv2.BORDER_REPLICATE)
    rs = cv2.copyMakeBorder(rs, 0, 0, nd, 0, cv2.BORDER_REPLICATE)
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=bs, P1=8 * bs * bs, P2=32 * bs * bs,
                                 uniquenessRatio=10, speckleWindowSize=50, speckleRange=2)
    d = sgbm.compute(ls, rs)[:, nd:].astype(np.float32) / 16.0
    d[d < 0] = np.nan
    return cv2.resize(d / scale, (gl.shape[1], gl.shape[0]), interpolation=cv2.INTER_NEAREST)


def _guess(gl, gr, uv_l, guess, cfg: SparseStereoConfig) -> np.ndarray | None:
    """KLT's starting points in the right image: ``u - guess`` (a number), or from :func:`coarse_disparity` ("auto")."""
    if len(uv_l) == 0:
        return None
    if isinstance(guess, str):
        if guess != "auto":
            raise ValueError(f"guess_disparity_px: expected a number of px or 'auto', got {guess!r}")
        D = coarse_disparity(gl, gr, cfg.disparity_range_px[1] if cfg.disparity_range_px[1] < 1000 else 256.0)
        ij = np.clip(np.round(uv_l).astype(int), 0, [gl.shape[1] - 1, gl.shape[0] - 1])
        d = D[ij[:, 1], ij[:, 0]]
        fallback = float(np.nanmedian(d)) if np.any(np.isfinite(d)) else 0.0
        d = np.where(np.isfinite(d), d, fallback)
    else:
        d = np.full(len(uv_l), float(guess))
    return uv_l - np.c_[d, np.zeros(len(d))]


def _match(left, right, box, cfg: SparseStereoConfig, guess_disparity):
    """Harris in left, KLT into right with the forward-backward and image checks."""
    gl, gr = as_gray("left", left), as_gray("right", right)
    if gl.shape != gr.shape:
        raise ValueError(f"right: expected the size of left {gl.shape}, got {gr.shape}")
    uv_l = harris_points(gl, box, cfg)
    counts = {r: 0 for r in REJECT_REASONS}
    guess = _guess(gl, gr, uv_l, guess_disparity, cfg)
    uv_r, found, fb = klt_forward_backward(gl, gr, uv_l, cfg, guess)
    keep = np.ones(len(uv_l), bool)
    _reject(keep, ~found, "klt_lost", counts)
    _reject(keep, ~(fb <= cfg.fb_max_px), "forward_backward", counts)
    h, w = gl.shape
    inside = (uv_r[:, 0] >= 0) & (uv_r[:, 0] <= w - 1) & (uv_r[:, 1] >= 0) & (uv_r[:, 1] <= h - 1)
    _reject(keep, ~inside, "outside_image", counts)
    return uv_l, uv_r, keep, counts


def _neighbour_consistent(uv: np.ndarray, d: np.ndarray, keep: np.ndarray, cfg: SparseStereoConfig) -> np.ndarray:
    """(N,) bool: the kept point's disparity is within ``neighbour_max_px`` of its neighbours' median."""
    ok = np.ones(len(uv), bool)
    k = int(cfg.neighbour_k)
    idx = np.flatnonzero(keep)
    if k == 0 or len(idx) <= k:
        return ok
    _, nn = cKDTree(uv[idx]).query(uv[idx], k=k + 1)
    med = np.median(d[idx][nn[:, 1:]], axis=1)
    ok[idx] = np.abs(d[idx] - med) <= cfg.neighbour_max_px
    return ok


def sparse_model_rectified(
    left: np.ndarray, right: np.ndarray, box=None, rig: RectifiedRig | None = None,
    config: SparseStereoConfig | None = None, guess_disparity_px: float | str = 0.0,
) -> SparseStereoResult:
    """Sparse model of a RECTIFIED pair (Sec. III-A.1): Harris in ``box`` of ``left``, KLT into
    ``right``, kept when ``|v_l - v_r| <= epipolar_max_px`` and ``u_l - u_r`` in ``disparity_range_px``.

    Parameters
    ----------
    left, right : rectified images (grey or RGB uint8), same size.
    box : (u_min, v_min, u_max, v_max) px in ``left``; None = whole image.
    rig : the rectified calibration; with it ``points_cam`` = ``(u - cx, v - cy, f) B / d``
        in the left (rectified) camera frame, m; without it ``points_cam`` is None.
    config : front-end parameters.
    guess_disparity_px : KLT's starting shift ``u_r = u_l - guess``, px; ``"auto"``: each point's
        from :func:`coarse_disparity` (SGM on the half-size pair; for disparities beyond KLT's
        reach of a few tens of px, i.e. near objects or wide baselines).

    Returns
    -------
    :class:`SparseStereoResult`.

    Examples
    --------
    A random texture shifted 6 px to the left in the right view:

    >>> rng = np.random.default_rng(0)
    >>> tex = cv2.resize(rng.integers(0, 255, (30, 40), dtype=np.uint8), (160, 120), interpolation=cv2.INTER_CUBIC)
    >>> res = sparse_model_rectified(tex, np.roll(tex, -6, axis=1), box=(30, 20, 130, 100))
    >>> res.n_points > 20, round(float(np.median(res.disparity_px)), 2)
    (True, 6.0)
    """
    cfg = config or SparseStereoConfig()
    t0 = time.perf_counter()
    uv_l, uv_r, keep, counts = _match(left, right, box, cfg, guess_disparity_px)
    epi = np.abs(uv_l[:, 1] - uv_r[:, 1])
    _reject(keep, ~(epi <= cfg.epipolar_max_px), "epipolar", counts)
    d = uv_l[:, 0] - uv_r[:, 0]
    lo, hi = cfg.disparity_range_px
    _reject(keep, ~((d >= lo) & (d <= hi)), "disparity", counts)
    _reject(keep, ~_neighbour_consistent(uv_l, d, keep, cfg), "neighbours", counts)
    uv_l, uv_r, d, epi = uv_l[keep], uv_r[keep], d[keep], epi[keep]
    p = None
    if rig is not None:
        Z = rig.f_px * rig.baseline_m / d
        p = np.column_stack([(uv_l[:, 0] - rig.cx_px) * Z / rig.f_px, (uv_l[:, 1] - rig.cy_px) * Z / rig.f_px, Z])
    n0 = len(keep)
    return SparseStereoResult(
        points_uv_left=uv_l, points_uv_right=uv_r, points_cam=p, disparity_px=d, epipolar_error_px=epi,
        n_candidates=n0, n_rejected=counts, time_s=time.perf_counter() - t0,
        reason="" if len(uv_l) else ("no Harris points in the box" if n0 == 0 else "no point passed the checks"),
    )


def sparse_model_calibrated(
    left: np.ndarray, right: np.ndarray, rig: StereoRig, box=None, config: SparseStereoConfig | None = None,
    guess_disparity_px: float = 0.0,
) -> SparseStereoResult:
    """Sparse model of a general calibrated (undistorted) rig (Sec. III-A.1).

    As :func:`sparse_model_rectified`, but the calibration check is the distance to the
    epipolar line of ``rig.fundamental`` and the points are triangulated linearly (DLT,
    :func:`cv2.triangulatePoints`) in the LEFT camera frame; a point behind either camera is
    rejected (``"behind_camera"``). ``disparity_px`` is NaN.
    """
    cfg = config or SparseStereoConfig()
    t0 = time.perf_counter()
    uv_l, uv_r, keep, counts = _match(left, right, box, cfg, guess_disparity_px)
    epi = epipolar_distance_px(rig.fundamental, uv_l, uv_r) if len(uv_l) else np.zeros(0)
    _reject(keep, ~(epi <= cfg.epipolar_max_px), "epipolar", counts)
    P_l, P_r = rig.projections()
    p = np.zeros((0, 3))
    if np.any(keep):
        X = cv2.triangulatePoints(P_l, P_r, uv_l[keep].T.astype(float), uv_r[keep].T.astype(float))
        p = (X[:3] / X[3]).T
        p_r = (inv_T(np.asarray(rig.T_left_right, float)) @ np.vstack([p.T, np.ones(len(p))]))[:3].T
        ok = (p[:, 2] > 0) & (p_r[:, 2] > 0)
        front = np.zeros(len(keep), bool)
        front[keep] = ok
        _reject(keep, ~front, "behind_camera", counts)
        p = p[ok]
    n0 = len(uv_l)
    return SparseStereoResult(
        points_uv_left=uv_l[keep], points_uv_right=uv_r[keep], points_cam=p, disparity_px=np.full(int(keep.sum()), np.nan),
        epipolar_error_px=epi[keep], n_candidates=n0, n_rejected=counts, time_s=time.perf_counter() - t0,
        reason="" if keep.any() else ("no Harris points in the box" if n0 == 0 else "no point passed the checks"),
    )


@dataclass(frozen=True)
class StereoTrackResult:
    """One frame of :class:`StereoKLTTracker`.

    Attributes
    ----------
    uv_left, uv_right : (N0, 2) pixels of all N0 initial points, NaN where lost, px.
    valid : (N0,) bool, the point is still tracked in both views.
    n_lost : points lost in THIS frame by reason (``klt_lost``, ``forward_backward``,
        ``outside_image``, ``epipolar``).
    time_s : wall time of the update, s.
    """

    uv_left: np.ndarray
    uv_right: np.ndarray
    valid: np.ndarray
    n_lost: dict[str, int]
    time_s: float

    @property
    def n_valid(self) -> int:
        return int(np.count_nonzero(self.valid))

    @property
    def success(self) -> bool:
        return self.n_valid > 0


class StereoKLTTracker:
    """KLT tracking of the model's points in both views, frame to frame (Sec. III-A.2: "the
    points are tracked in each optical flow with KLT").

    Each view is tracked from its previous frame with the forward-backward check; a point lost
    in either view, or whose new pair breaks the stereo check (``|v_l - v_r|`` when
    ``rectified``, the distance to the epipolar line of ``F`` when given), is dropped for good.
    Indices stay those of the initial points, so the VVS keeps the model's correspondences.

    Parameters
    ----------
    left, right : the images the points were found in.
    uv_left, uv_right : (N0, 2) the matched points (e.g. of :class:`SparseStereoResult`).
    config : KLT parameters (``fb_max_px``, ``epipolar_max_px``, window, levels).
    rectified : check ``|v_l - v_r|``.
    F : (3, 3) fundamental matrix for the epipolar check of an unrectified rig.
    """

    def __init__(self, left, right, uv_left, uv_right, config: SparseStereoConfig | None = None,
                 rectified: bool = False, F: np.ndarray | None = None) -> None:
        self.config = config or SparseStereoConfig()
        self._l, self._r = as_gray("left", left), as_gray("right", right)
        ul, ur = np.asarray(uv_left, float).reshape(-1, 2), np.asarray(uv_right, float).reshape(-1, 2)
        if ul.shape != ur.shape:
            raise ValueError(f"uv_right: expected the shape of uv_left {ul.shape}, got {ur.shape}")
        self.uv_left, self.uv_right = ul.copy(), ur.copy()
        self.valid = np.all(np.isfinite(ul), axis=1) & np.all(np.isfinite(ur), axis=1)
        self.rectified, self.F = bool(rectified), None if F is None else np.asarray(F, float)
        self.n_lost_total = {r: 0 for r in ("klt_lost", "forward_backward", "outside_image", "epipolar")}

    def _track_view(self, prev, new, uv, idx, keep, counts):
        out, found, fb = klt_forward_backward(prev, new, uv[idx], self.config)
        bad_lost = np.zeros(len(keep), bool)
        bad_lost[idx] = ~found
        _reject(keep, bad_lost, "klt_lost", counts)
        bad_fb = np.zeros(len(keep), bool)
        bad_fb[idx] = ~(fb <= self.config.fb_max_px)
        _reject(keep, bad_fb, "forward_backward", counts)
        h, w = new.shape
        res = np.full_like(uv, np.nan)
        res[idx] = out
        return res, (res[:, 0] >= 0) & (res[:, 0] <= w - 1) & (res[:, 1] >= 0) & (res[:, 1] <= h - 1)

    def update(self, left, right) -> StereoTrackResult:
        """Track the valid points into the new ``left``, ``right`` images."""
        t0 = time.perf_counter()
        gl, gr = as_gray("left", left), as_gray("right", right)
        idx = np.flatnonzero(self.valid)
        keep = self.valid.copy()
        counts = {r: 0 for r in self.n_lost_total}
        c_l, c_r = dict(counts), dict(counts)
        new_l, in_l = self._track_view(self._l, gl, self.uv_left, idx, keep, c_l)
        new_r, in_r = self._track_view(self._r, gr, self.uv_right, idx, keep, c_r)
        for r in ("klt_lost", "forward_backward"):
            counts[r] = c_l[r] + c_r[r]
        _reject(keep, ~(in_l & in_r), "outside_image", counts)
        if self.rectified or self.F is not None:
            epi = np.full(len(keep), np.inf)
            if keep.any():
                epi[keep] = (np.abs(new_l[keep, 1] - new_r[keep, 1]) if self.rectified
                             else epipolar_distance_px(self.F, new_l[keep], new_r[keep]))
            _reject(keep, ~(epi <= self.config.epipolar_max_px), "epipolar", counts)
        new_l[~keep], new_r[~keep] = np.nan, np.nan
        self.uv_left, self.uv_right, self.valid = new_l, new_r, keep
        self._l, self._r = gl, gr
        for r, n in counts.items():
            self.n_lost_total[r] += n
        return StereoTrackResult(new_l.copy(), new_r.copy(), keep.copy(), counts, time.perf_counter() - t0)


def benchmark_sparse_model(left, right, box=None, rig: RectifiedRig | StereoRig | None = None,
                           config: SparseStereoConfig | None = None, repeats: int = 20) -> dict[str, float]:
    """Wall time of building the sparse model (Sec. III-A.1: "around 100 ms" in the paper).

    Runs :func:`sparse_model_calibrated` (``rig`` a :class:`StereoRig`) or
    :func:`sparse_model_rectified` ``repeats`` times after one warm-up run; returns
    ``{"median_s", "min_s", "max_s", "n_points"}``.
    """
    check_positive("repeats", repeats)

    def once():
        if isinstance(rig, StereoRig):
            return sparse_model_calibrated(left, right, rig, box, config)
        return sparse_model_rectified(left, right, box, rig, config)

    res = once()
    times = []
    for _ in range(int(repeats)):
        t0 = time.perf_counter()
        once()
        times.append(time.perf_counter() - t0)
    return {"median_s": float(np.median(times)), "min_s": float(np.min(times)), "max_s": float(np.max(times)),
            "n_points": float(res.n_points)}
