"""vision.sift_matching: SIFT + ratio test + RANSAC homography on OpenCV's real sample photos.

Data: src/vismanip/data/real/opencv_features (SOURCE.md): graf1/graf3 with the Oxford ground truth H1to3p,
and box / box_in_scene.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vismanip.config import data_dir
from vismanip.errors import ConfigError
from vismanip.vision.sift_matching import (
    SiftConfig,
    match_homography,
    match_region,
    region_mask,
)

DATA = data_dir("real", "opencv_features")


def _transfer(H, p):
    q = np.c_[p, np.ones(len(p))] @ H.T
    return q[:, :2] / q[:, 2:3]


@pytest.fixture(scope="module")
def graf():
    a = cv2.imread(str(DATA / "graf1.png"), cv2.IMREAD_GRAYSCALE)
    b = cv2.imread(str(DATA / "graf3.png"), cv2.IMREAD_GRAYSCALE)
    fs = cv2.FileStorage(str(DATA / "H1to3p.xml"), cv2.FILE_STORAGE_READ)
    H = fs.getNode("H13").mat()
    fs.release()
    return a, b, H


def test_graf_homography_within_2px_of_the_ground_truth(graf):
    """Issue 12: within 2 px of H1to3p on average over graf1 (a 20x20 grid); plain OpenCV 2.1 px.
    Measured when written: 0.55 px (327 inliers of 561 matches)."""
    a, b, H_gt = graf
    res = match_homography(a, b)
    assert res.success and res.n_inliers > 200
    h, w = a.shape
    u, v = np.meshgrid(np.linspace(0, w - 1, 20), np.linspace(0, h - 1, 20))
    grid = np.c_[u.ravel(), v.ravel()]
    err = np.linalg.norm(_transfer(res.H, grid) - _transfer(H_gt, grid), axis=1)
    assert err.mean() < 1.0
    assert err.max() < 3.0
    assert res.rms_px < 1.0


def test_box_found_in_the_cluttered_scene():
    box = cv2.imread(str(DATA / "box.png"), cv2.IMREAD_GRAYSCALE)
    scene = cv2.imread(str(DATA / "box_in_scene.png"), cv2.IMREAD_GRAYSCALE)
    res = match_homography(box, scene)
    assert res.success and res.n_inliers >= 40
    h, w = box.shape
    q = _transfer(res.H, np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1.0]]))
    H_s, W_s = scene.shape
    assert np.all((q >= 0) & (q < [W_s, H_s]))  # inside the scene
    quad = q.astype(np.float32)
    assert cv2.isContourConvex(quad)
    area = cv2.contourArea(quad)
    assert 0.05 * W_s * H_s < area < 0.3 * W_s * H_s  # the box is about a tenth of the scene
    # corners as measured when written (SOURCE.md), to a few px
    np.testing.assert_allclose(q, [[119, 161], [284, 175], [267, 298], [90, 272]], atol=4.0)
    assert np.linalg.det(res.H[:2, :2]) > 0  # not mirrored


def test_region_matches_stay_in_the_region_and_a_wrong_image_fails(graf):
    a, b, _ = graf
    box = (300, 200, 500, 400)
    m = match_region(a, b, box)
    assert m.n_matches > 20 and m.uv_ref.shape == m.uv_cand.shape == (m.n_matches, 2)
    assert np.all((m.uv_ref[:, 0] >= 299) & (m.uv_ref[:, 0] <= 501) & (m.uv_ref[:, 1] >= 199) & (m.uv_ref[:, 1] <= 401))
    mask = np.zeros(a.shape, bool)
    mask[200:401, 300:501] = True
    assert match_region(a, b, mask).n_matches == m.n_matches
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, a.shape, dtype=np.uint8)
    res = match_homography(a, noise, box)
    assert not res.success and res.reason


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="region: expected None, a box"):
        region_mask((10, 10), (5, 5, 2, 8))
    with pytest.raises(ValueError, match="reference: expected a uint8 image"):
        match_region(np.zeros((10, 10)), np.zeros((10, 10), np.uint8))
    with pytest.raises(ConfigError, match="ratio: expected a value in"):
        SiftConfig(ratio=1.5)
    with pytest.raises(ValueError, match="ransac_thresholds_px: expected thresholds > 0 px"):
        SiftConfig(ransac_thresholds_px=())
