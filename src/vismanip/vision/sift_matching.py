"""SIFT matching of an image region against another image, and a homography by RANSAC.

Paper 001 (Dune et al.), Sec. II-B.2 "Bayesian object detection": "the reference and all the
candidate zones are characterized by SIFT descriptors [17], and each couple reference-candidate
view is searched for matches" -- :func:`match_region` is that building block (the matched point
pairs of a reference region and a candidate image). :func:`match_homography` adds the planar
model fitted by RANSAC (used to find a textured planar object, e.g. a box face, in a view).

Choices (the field's, where the paper says nothing):

- SIFT (Lowe 2004, :func:`cv2.SIFT_create`) with the RootSIFT descriptor (Arandjelovic &
  Zisserman, CVPR 2012: L1-normalise, square root; Euclidean distance then compares as the
  Hellinger kernel), optional (``root_sift``).
- Lowe's ratio test: keep the nearest neighbour when its distance is below ``ratio`` times the
  second nearest's.
- Homography: RANSAC (:func:`cv2.findHomography`) run at a few thresholds; the candidate with
  most matches within ``select_px`` wins, then it is refitted (least squares + Levenberg-
  Marquardt, findHomography's method 0) on the matches within ``refine_px``, twice. Why: DoG
  keypoints are not affine covariant, so under a strong viewpoint change the large-scale
  keypoints are displaced by 2-4 px; a 3 px RANSAC then prefers a consensus that includes them
  and is biased (measured on graf1 -> graf3: 2.1 px mean error with OpenCV's default recipe,
  0.55 px with this one). A tight selection threshold keeps the model on the precise keypoints.

Images: grey (H, W) or RGB (H, W, 3) uint8. Pixels: OpenCV's convention, px.
Regions: None (whole image), a box ``(u_min, v_min, u_max, v_max)`` px, or an (H, W) mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..config import check_positive, check_range
from .images import as_gray

__all__ = ["HomographyResult", "RegionMatches", "SiftConfig", "match_homography", "match_region", "region_mask"]


@dataclass(frozen=True)
class SiftConfig:
    """Parameters of the SIFT matcher (validated on construction).

    Attributes
    ----------
    n_features : SIFT's ``nfeatures`` (0 = all).
    contrast_threshold : SIFT's ``contrastThreshold``.
    root_sift : use RootSIFT descriptors.
    ratio : Lowe's ratio test threshold (0, 1).
    ransac_thresholds_px : RANSAC reprojection thresholds tried, px.
    select_px : threshold of the inlier count that picks among RANSAC's candidates, px.
    refine_px : inlier threshold of the final least-squares refits, px.
    ransac_max_iters, ransac_confidence : RANSAC's iteration cap and confidence.
    min_inliers : fewest inliers for a homography to count as found.
    """

    n_features: int = 0
    contrast_threshold: float = 0.04
    root_sift: bool = True
    ratio: float = 0.75
    ransac_thresholds_px: tuple[float, ...] = (1.0, 2.0, 3.0)
    select_px: float = 1.0
    refine_px: float = 1.5
    ransac_max_iters: int = 2000
    ransac_confidence: float = 0.999
    min_inliers: int = 10

    def __post_init__(self) -> None:
        check_range("n_features", self.n_features, 0, 10**7)
        check_positive("contrast_threshold", self.contrast_threshold)
        check_range("ratio", self.ratio, 1e-3, 1.0)
        if not self.ransac_thresholds_px or not all(t > 0 for t in self.ransac_thresholds_px):
            raise ValueError(f"ransac_thresholds_px: expected thresholds > 0 px, got {self.ransac_thresholds_px!r}")
        check_positive("select_px", self.select_px)
        check_positive("refine_px", self.refine_px)
        check_positive("ransac_max_iters", self.ransac_max_iters)
        check_range("ransac_confidence", self.ransac_confidence, 0.5, 1.0)
        check_range("min_inliers", self.min_inliers, 4, 10**7)


@dataclass(frozen=True)
class RegionMatches:
    """Ratio-test matches of a reference region into a candidate image.

    Attributes
    ----------
    uv_ref, uv_cand : (M, 2) matched keypoint pixels in the reference and candidate image, px.
    distance : (M,) descriptor distance of each match.
    size_ref, size_cand : (M,) keypoint diameters, px (their scale).
    n_ref, n_cand : keypoints found in the reference region and in the candidate image.
    """

    uv_ref: np.ndarray
    uv_cand: np.ndarray
    distance: np.ndarray
    size_ref: np.ndarray
    size_cand: np.ndarray
    n_ref: int
    n_cand: int

    @property
    def n_matches(self) -> int:
        return len(self.uv_ref)


@dataclass(frozen=True)
class HomographyResult:
    """Homography ``H`` (3, 3) mapping reference pixels to candidate pixels (``H[2, 2] = 1``).

    ``inliers`` (M,) bool over ``matches``; ``rms_px`` the inliers' transfer error;
    ``success``/``reason``: found with at least ``min_inliers`` inliers, or why not.
    """

    H: np.ndarray | None
    inliers: np.ndarray
    matches: RegionMatches
    rms_px: float
    success: bool
    reason: str

    @property
    def n_inliers(self) -> int:
        return int(np.count_nonzero(self.inliers))


def region_mask(shape: tuple[int, int], region=None) -> np.ndarray | None:
    """The uint8 mask (H, W) of ``region`` (None, a box or a mask) for an image of ``shape``.

    >>> int(region_mask((4, 6), (1, 1, 3, 2)).sum() // 255)
    6
    """
    if region is None:
        return None
    r = np.asarray(region)
    if r.shape == tuple(shape):
        return (r != 0).astype(np.uint8) * 255
    b = r.astype(float)
    if b.shape != (4,) or not np.all(np.isfinite(b)) or b[2] <= b[0] or b[3] <= b[1]:
        raise ValueError(f"region: expected None, a box (u_min, v_min, u_max, v_max) px or a {tuple(shape)} mask, got shape {r.shape}")
    m = np.zeros(shape, np.uint8)
    u0, v0 = max(int(np.ceil(b[0])), 0), max(int(np.ceil(b[1])), 0)
    m[v0 : int(np.floor(b[3])) + 1, u0 : int(np.floor(b[2])) + 1] = 255
    return m


def _describe(sift, gray: np.ndarray, mask, root: bool):
    kp, des = sift.detectAndCompute(gray, mask)
    if des is None or len(kp) == 0:
        return [], np.zeros((0, 128), np.float32)
    if root:  # RootSIFT (Arandjelovic & Zisserman 2012)
        des = np.sqrt(des / (np.abs(des).sum(axis=1, keepdims=True) + 1e-12)).astype(np.float32)
    return kp, des


def match_region(reference: np.ndarray, candidate: np.ndarray, region=None, config: SiftConfig | None = None,
                 candidate_region=None) -> RegionMatches:
    """SIFT matches of the ``region`` of ``reference`` into ``candidate`` (Lowe's ratio test).

    Sec. II-B.2: the reference (the region around the user's click) against a candidate view.

    Parameters
    ----------
    reference, candidate : grey or RGB uint8 images.
    region : the reference region (None, box or mask).
    config : SIFT and ratio-test parameters.
    candidate_region : optional region of ``candidate`` searched.

    Returns
    -------
    :class:`RegionMatches`.
    """
    cfg = config or SiftConfig()
    ref, cand = as_gray("reference", reference), as_gray("candidate", candidate)
    sift = cv2.SIFT_create(nfeatures=int(cfg.n_features), contrastThreshold=cfg.contrast_threshold)
    kr, dr = _describe(sift, ref, region_mask(ref.shape, region), cfg.root_sift)
    kc, dc = _describe(sift, cand, region_mask(cand.shape, candidate_region), cfg.root_sift)
    empty = np.zeros((0, 2))
    if len(kr) == 0 or len(kc) < 2:
        return RegionMatches(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), len(kr), len(kc))
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(dr, dc, k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < cfg.ratio * m[1].distance]
    uv_r = np.array([kr[m.queryIdx].pt for m in good], float).reshape(-1, 2)
    uv_c = np.array([kc[m.trainIdx].pt for m in good], float).reshape(-1, 2)
    return RegionMatches(
        uv_r, uv_c, np.array([m.distance for m in good], float), np.array([kr[m.queryIdx].size for m in good], float),
        np.array([kc[m.trainIdx].size for m in good], float), len(kr), len(kc),
    )


def _transfer_error(H: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    q = np.c_[a, np.ones(len(a))] @ H.T
    return np.linalg.norm(q[:, :2] / q[:, 2:3] - b, axis=1)


def match_homography(reference: np.ndarray, candidate: np.ndarray, region=None, config: SiftConfig | None = None) -> HomographyResult:
    """Homography of the ``region`` of ``reference`` into ``candidate``: SIFT, ratio test, RANSAC.

    RANSAC runs at each of ``ransac_thresholds_px``; the candidate with most matches within
    ``select_px`` is refitted (least squares + LM) twice on the matches within ``refine_px``
    (see the module notes for why).

    Returns
    -------
    :class:`HomographyResult`; ``H`` maps reference pixels to candidate pixels.

    Examples
    --------
    A random texture and its copy shifted by (7, -4) px:

    >>> rng = np.random.default_rng(0)
    >>> tex = cv2.resize(rng.integers(0, 255, (60, 80), dtype=np.uint8), (320, 240), interpolation=cv2.INTER_CUBIC)
    >>> moved = cv2.warpAffine(tex, np.float32([[1, 0, 7], [0, 1, -4]]), (320, 240))
    >>> res = match_homography(tex, moved, (40, 40, 280, 200))
    >>> res.success, np.round(res.H[:2, 2], 1)
    (True, array([ 7., -4.]))
    """
    cfg = config or SiftConfig()
    m = match_region(reference, candidate, region, cfg)
    none = np.zeros(m.n_matches, bool)
    if m.n_matches < max(4, cfg.min_inliers):
        return HomographyResult(None, none, m, np.nan, False, f"{m.n_matches} matches, fewer than {max(4, cfg.min_inliers)}")
    a, b = m.uv_ref.astype(np.float32), m.uv_cand.astype(np.float32)
    cands = [cv2.findHomography(a, b, cv2.RANSAC, t, maxIters=int(cfg.ransac_max_iters), confidence=cfg.ransac_confidence)[0]
             for t in cfg.ransac_thresholds_px]
    cands = [H for H in cands if H is not None]
    if not cands:
        return HomographyResult(None, none, m, np.nan, False, "RANSAC found no homography")
    H = max(cands, key=lambda h: int(np.count_nonzero(_transfer_error(h, m.uv_ref, m.uv_cand) < cfg.select_px)))
    for _ in range(2):
        inl = _transfer_error(H, m.uv_ref, m.uv_cand) < cfg.refine_px
        if np.count_nonzero(inl) < 4:
            break
        H_new, _ = cv2.findHomography(a[inl], b[inl], 0)
        if H_new is None:
            break
        H = H_new
    H = H / H[2, 2]
    err = _transfer_error(H, m.uv_ref, m.uv_cand)
    inl = err < cfg.refine_px
    n = int(np.count_nonzero(inl))
    rms = float(np.sqrt(np.mean(err[inl] ** 2))) if n else np.nan
    ok = n >= cfg.min_inliers
    return HomographyResult(H, inl, m, rms, ok, "" if ok else f"{n} inliers, fewer than {cfg.min_inliers}")
