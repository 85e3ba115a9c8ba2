"""Depth of the clicked object by SIFT matches voting along the click's ray (Dune et al.,
papers/001, Sec. II.B.2, "Bayesian object detection").

The paper: "The visual appearance of the object is defined by the region around the user's click
in the eye-to-hand view ... The reference and all the candidate zones are characterized by SIFT
descriptors, and each couple reference-candidate view is searched for matches. Each match gives
a confidence in the underlying object depth. Finally the depth having the highest score is
associated with the object." How a match turns into a depth confidence is not written; we do
what two-view geometry allows:

1. Reference: SIFT keypoints (``cv2.SIFT_create``) of the eye-to-hand image within
   ``region_radius_px`` of the click, with their descriptors.
2. Each eye-in-hand view acquired during the scan, with its pose ``T_c2_c1`` (calibration and
   forward kinematics): SIFT in the whole view, two nearest neighbours per reference descriptor,
   Lowe's ratio test (``d1 < ratio d2``, Lowe 2004, Sec. 7.1).
3. Each surviving match is triangulated (midpoint, :func:`vismanip.camera.epipolar.
   triangulate_midpoint`). It is kept when the two rays nearly meet (``gap <= max_gap_m``: a
   match off its epipolar line is wrong) and its point lies near the click's ray: within the
   reference region's cone (the region's features are on the object around the click, not at
   the click itself: lateral distance ``<= Z r / f_1``, ``r = region_radius_px``) plus a slack
   ``max_ray_distance_m``. Its vote is the depth ``Z_k`` of its point's projection on
   the click's ray (camera 1's optical-axis depth, m), with weight ``w_k = (1 - d1/d2) exp(-gap^2
   / (2 (max_gap_m / 2)^2))`` (distinctive and geometrically consistent matches count more).
4. The votes are fused as a posterior over depth bins (the "Bayesian" reading: a uniform prior on
   ``depth_range_m``, independent matches, each with the robust likelihood
   ``p(Z_k | Z) = eps + w_k N(Z_k; Z, sigma_k)`` -- a Gaussian of width
   ``sigma_k = max(depth_sigma_rel Z_k, bin width)`` around the true depth, plus a floor ``eps``
   for a wrong match that happens to pass the tests):
   ``log p(Z | votes) = sum_k log(eps + w_k N(Z_k; Z, sigma_k)) + const``. The best depth is the
   posterior's mode, refined below the bin width by the weighted mean of the votes within
   ``2 sigma`` of it; its *score* is the posterior mass within ``+-2 sigma`` of it (1 when every
   vote agrees, near the window's share of the range when the votes are noise); ``n_votes`` counts
   the votes within ``2 sigma`` of it. A weighted histogram of the votes is returned too.

Results come back as :class:`DepthEstimate` with ``success`` and ``reason`` (no keypoints, no
view, no match, no vote near the ray, too few votes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..camera.epipolar import triangulate_midpoint
from ..camera.pinhole import PinholeCamera
from ..config import check_interval, check_positive, check_range
from ..errors import ConfigError
from ..types import as_vector
from .images import as_gray

__all__ = ["DepthEstimate", "DepthVoter", "DepthVotingConfig", "ViewVotes", "vote_depth"]


@dataclass(frozen=True)
class DepthVotingConfig:
    """Parameters of the depth vote (module doc).

    Parameters
    ----------
    region_radius_px : radius of the reference region around the click, px.
    ratio : Lowe's ratio-test threshold (0, 1).
    depth_range_m : (min, max) camera-1 depth of the object along the click's ray, m.
    n_bins : depth bins of the posterior.
    max_gap_m : largest distance between the two rays of a kept match, m.
    max_ray_distance_m : slack on the distance of a kept match's point from the click's ray
        beyond the reference region's cone, m.
    depth_sigma_rel : a vote's depth standard deviation relative to its depth.
    outlier_floor : ``eps`` of the robust likelihood, 1/m (> 0).
    min_votes : fewest votes near the best depth for a success.
    n_features : SIFT's ``nfeatures`` (0: all).
    """

    region_radius_px: float = 40.0
    ratio: float = 0.75
    depth_range_m: tuple[float, float] = (0.2, 3.0)
    n_bins: int = 280
    max_gap_m: float = 0.01
    max_ray_distance_m: float = 0.02
    depth_sigma_rel: float = 0.01
    outlier_floor: float = 0.05
    min_votes: int = 3
    n_features: int = 0

    def __post_init__(self) -> None:
        check_positive("DepthVotingConfig.region_radius_px", self.region_radius_px)
        check_range("DepthVotingConfig.ratio", self.ratio, 1e-6, 1.0)
        check_interval("DepthVotingConfig.depth_range_m", self.depth_range_m, lo=1e-6)
        if self.depth_range_m[1] <= self.depth_range_m[0]:
            raise ConfigError(f"DepthVotingConfig.depth_range_m: expected min < max, got {list(self.depth_range_m)}")
        if not isinstance(self.n_bins, int) or self.n_bins < 2:
            raise ConfigError(f"DepthVotingConfig.n_bins: expected an integer >= 2, got {self.n_bins!r}")
        for name in ("max_gap_m", "max_ray_distance_m", "depth_sigma_rel", "outlier_floor"):
            check_positive(f"DepthVotingConfig.{name}", getattr(self, name))
        if not isinstance(self.min_votes, int) or self.min_votes < 1:
            raise ConfigError(f"DepthVotingConfig.min_votes: expected an integer >= 1, got {self.min_votes!r}")

    @property
    def bins_m(self) -> np.ndarray:
        """(n_bins,) bin centres, m.

        >>> DepthVotingConfig(depth_range_m=(0.5, 1.5), n_bins=5).bins_m
        array([0.5 , 0.75, 1.  , 1.25, 1.5 ])
        """
        lo, hi = self.depth_range_m
        return np.linspace(lo, hi, self.n_bins)


@dataclass(frozen=True)
class ViewVotes:
    """What one eye-in-hand view gave: ``n_matches`` ratio-test matches, ``depths_m`` (K,) and
    ``weights`` (K,) of the kept votes, ``uv2`` (K, 2) their pixels in the view."""

    n_matches: int
    depths_m: np.ndarray
    weights: np.ndarray
    uv2: np.ndarray


@dataclass(frozen=True)
class DepthEstimate:
    """The vote's outcome.

    Attributes
    ----------
    success, reason : whether a depth was found, and why not.
    depth_m : the posterior's mode (camera-1 depth along the click's ray), m; NaN on failure.
    score : posterior mass within +-2 sigma of ``depth_m`` (0..1).
    n_votes : votes within 2 sigma of ``depth_m``; n_matches : ratio-test matches; n_kept : votes
        (near the ray); n_views : views added.
    bins_m, posterior, histogram : (n_bins,) bin centres (m), normalised posterior, weighted votes.
    point_c1 : (3,) the object point ``depth_m x_1`` in camera 1, m (NaN on failure).
    """

    success: bool
    reason: str
    depth_m: float
    score: float
    n_votes: int
    n_matches: int
    n_kept: int
    n_views: int
    bins_m: np.ndarray = field(repr=False)
    posterior: np.ndarray = field(repr=False)
    histogram: np.ndarray = field(repr=False)
    point_c1: np.ndarray = field(repr=False)


class DepthVoter:
    """Accumulates the depth votes of the eye-in-hand views of a scan (module doc).

    Parameters
    ----------
    reference : the eye-to-hand image (H, W) or (H, W, 3) uint8 (RGB).
    click_uv : (2,) the click in it, px.
    camera1 : the eye-to-hand camera's intrinsics.
    config : :class:`DepthVotingConfig`.
    """

    def __init__(self, reference: np.ndarray, click_uv, camera1: PinholeCamera,
                 config: DepthVotingConfig = DepthVotingConfig()) -> None:
        self.config, self.camera1 = config, camera1
        self.click_uv = as_vector("click_uv", click_uv, 2)
        gray = as_gray("reference", reference)
        mask = np.zeros(gray.shape, np.uint8)
        cv2.circle(mask, (round(self.click_uv[0]), round(self.click_uv[1])),
                   round(config.region_radius_px), 255, -1)
        self._sift = cv2.SIFT_create(nfeatures=config.n_features)
        kps, desc = self._sift.detectAndCompute(gray, mask)
        self.n_reference = len(kps)
        self._desc = desc
        uv_ref = np.array([k.pt for k in kps], float).reshape(-1, 2)
        self._xy1 = camera1.uv_to_xy(uv_ref).reshape(-1, 2) if len(kps) else uv_ref
        x1 = np.append(camera1.uv_to_xy(self.click_uv), 1.0)
        self._ray = x1  # click ray direction in camera 1, z = 1: points Z x1
        self._views: list[ViewVotes] = []
        self._matcher = cv2.BFMatcher(cv2.NORM_L2)

    def add_view(self, image: np.ndarray, camera2: PinholeCamera, T_c2_c1: np.ndarray) -> ViewVotes:
        """Match one eye-in-hand view (pose ``T_c2_c1``: camera 1 in camera 2, m) and keep its votes."""
        gray = as_gray("image", image)
        votes = ViewVotes(0, np.zeros(0), np.zeros(0), np.zeros((0, 2)))
        if self.n_reference >= 1:
            kps, desc = self._sift.detectAndCompute(gray, None)
            if desc is not None and len(kps) >= 2:
                votes = self._votes(kps, desc, camera2, np.asarray(T_c2_c1, dtype=float))
        self._views.append(votes)
        return votes

    def _votes(self, kps, desc, camera2: PinholeCamera, T_c2_c1: np.ndarray) -> ViewVotes:
        cfg = self.config
        pairs = [p for p in self._matcher.knnMatch(self._desc, desc, k=2) if len(p) == 2]
        good = [(a, a.distance / max(b.distance, 1e-9)) for a, b in pairs if a.distance < cfg.ratio * b.distance]
        if not good:
            return ViewVotes(0, np.zeros(0), np.zeros(0), np.zeros((0, 2)))
        i1 = np.array([m.queryIdx for m, _ in good])
        uv2 = np.array([kps[m.trainIdx].pt for m, _ in good], float)
        r = np.array([q for _, q in good])
        p1, gap = triangulate_midpoint(T_c2_c1, self._xy1[i1], camera2.uv_to_xy(uv2))
        d = self._ray / np.linalg.norm(self._ray)
        along = p1 @ d  # distance along the click's ray, m
        lateral = np.linalg.norm(p1 - along[:, None] * d, axis=1)
        Z = along / np.linalg.norm(self._ray)  # camera-1 depth of the projection on the ray
        cone = np.abs(Z) * cfg.region_radius_px / min(self.camera1.fx, self.camera1.fy)
        keep = np.isfinite(Z) & (gap <= cfg.max_gap_m) & (lateral <= cone + cfg.max_ray_distance_m) & (Z > 0)
        w = (1.0 - r) * np.exp(-0.5 * (gap / (0.5 * cfg.max_gap_m)) ** 2)
        return ViewVotes(len(good), Z[keep], w[keep], uv2[keep])

    def result(self) -> DepthEstimate:
        """The posterior over depth and its best depth (module doc, step 4)."""
        cfg = self.config
        bins = cfg.bins_m
        n_m = sum(v.n_matches for v in self._views)
        Z = np.concatenate([v.depths_m for v in self._views]) if self._views else np.zeros(0)
        w = np.concatenate([v.weights for v in self._views]) if self._views else np.zeros(0)
        in_range = (Z >= bins[0]) & (Z <= bins[-1])
        Z, w = Z[in_range], w[in_range]
        flat = np.full(cfg.n_bins, 1.0 / cfg.n_bins)

        def fail(reason: str) -> DepthEstimate:
            return DepthEstimate(False, reason, float("nan"), 0.0, 0, n_m, len(Z), len(self._views), bins, flat,
                                 np.zeros(cfg.n_bins), np.full(3, np.nan))

        if self.n_reference == 0:
            return fail(f"no SIFT keypoint within {cfg.region_radius_px:g} px of the click (a plain region)")
        if not self._views:
            return fail("no eye-in-hand view was added")
        if n_m == 0:
            return fail(f"no SIFT match passed the ratio test ({cfg.ratio:g}) in {len(self._views)} views")
        if len(Z) == 0:
            return fail(f"{n_m} matches, none near the click's ray within {cfg.depth_range_m} m")
        dz = bins[1] - bins[0]
        sig = np.maximum(cfg.depth_sigma_rel * Z, dz)
        g = np.exp(-0.5 * ((bins[None, :] - Z[:, None]) / sig[:, None]) ** 2) / (np.sqrt(2 * np.pi) * sig[:, None])
        logp = np.sum(np.log(cfg.outlier_floor + w[:, None] * g), axis=0)
        post = np.exp(logp - logp.max())
        post /= post.sum()
        hist = np.histogram(Z, bins=cfg.n_bins, range=(bins[0] - dz / 2, bins[-1] + dz / 2), weights=w)[0]
        z_mode = float(bins[int(np.argmax(post))])
        s_best = max(cfg.depth_sigma_rel * z_mode, dz)
        near_votes = np.abs(Z - z_mode) <= 2 * s_best
        n_votes = int(near_votes.sum())
        z_best = float(np.average(Z[near_votes], weights=w[near_votes] + 1e-12)) if n_votes else z_mode
        score = float(post[np.abs(bins - z_mode) <= 2 * s_best].sum())
        ok = n_votes >= cfg.min_votes
        reason = "" if ok else f"only {n_votes} votes near the best depth {z_best:.3f} m (expected >= {cfg.min_votes})"
        return DepthEstimate(ok, reason, z_best if ok else float("nan"), score, n_votes, n_m, len(Z),
                             len(self._views), bins, post, hist, z_best * self._ray if ok else np.full(3, np.nan))


def vote_depth(reference: np.ndarray, click_uv, camera1: PinholeCamera, views,
               config: DepthVotingConfig = DepthVotingConfig()) -> DepthEstimate:
    """The depth vote over a whole scan at once.

    Parameters
    ----------
    reference, click_uv, camera1, config : as :class:`DepthVoter`.
    views : iterable of ``(image, camera2, T_c2_c1)``: each eye-in-hand view, its intrinsics and
        camera 1's pose in it (4, 4), m.
    """
    voter = DepthVoter(reference, click_uv, camera1, config)
    for image, camera2, T in views:
        voter.add_view(image, camera2, T)
    return voter.result()
