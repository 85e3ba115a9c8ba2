"""Object contours (paper 001, Sec. III-B.1)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vismanip.estimation.conic_fit import conic_to_ellipse, fit_conic
from vismanip.vision.contours import contour_from_box, mask_edge_points


def test_mask_edge_points_of_an_ellipse_give_its_conic():
    m = np.zeros((240, 320), np.uint8)
    cv2.ellipse(m, (160, 120), (70, 40), 30, 0, 360, 1, -1)
    uv = mask_edge_points(m, max_points=200)
    assert len(uv) == 200
    c, ab, ang = conic_to_ellipse(fit_conic(uv).C)
    np.testing.assert_allclose(c, (160, 120), atol=0.3)
    np.testing.assert_allclose(ab, (70, 40), atol=1.0)  # boundary pixel centres: ~0.5 px inside
    assert abs(np.degrees(ang) - 30) < 1.0
    assert mask_edge_points(np.zeros((10, 10))).shape == (0, 2)
    with pytest.raises(ValueError, match=r"mask: expected a \(H, W\) binary image"):
        mask_edge_points(np.zeros((4, 4, 3)))


def test_contour_from_box_without_mask():
    rng = np.random.default_rng(0)
    img = rng.integers(80, 150, (240, 320, 3)).astype(np.uint8)  # textured grey background
    cv2.rectangle(img, (0, 200), (319, 239), (60, 90, 60), -1)  # a 'table' edge inside nothing
    cv2.ellipse(img, (170, 110), (55, 35), -20, 0, 360, (200, 50, 40), -1)
    r = contour_from_box(img, (100, 60, 240, 160))
    assert r.success, r.reason
    c, ab, _ang = conic_to_ellipse(fit_conic(r.uv).C)
    np.testing.assert_allclose(c, (170, 110), atol=1.0)
    np.testing.assert_allclose(ab, (55, 35), atol=1.5)
    with pytest.raises(ValueError, match=r"box: expected \(u0, v0, u1, v1\) px"):
        contour_from_box(img, (10, 10, 12, 12))
    with pytest.raises(ValueError, match=r"rgb: expected a \(H, W, 3\) uint8 image"):
        contour_from_box(img[..., 0], (10, 10, 50, 50))
