"""The Numba kernels of the ball detector (vision/_ball_kernels.py, issue 17) against the numpy
code they replace: the same outline points, cone fits and detections."""

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.vision import ball_detector as bd


@pytest.fixture
def numpy_only(monkeypatch):
    def run(f):
        monkeypatch.setattr(bd, "USE_KERNELS", False)
        try:
            return f()
        finally:
            monkeypatch.setattr(bd, "USE_KERNELS", True)
    return run


def _ball_image(rng, cu, cv, r, W=160, H=120, blur=True):
    vv, uu = np.mgrid[0:H, 0:W]
    img = np.full((H, W, 3), 120.0)
    inside = np.clip(r + 0.5 - np.hypot(uu - cu, vv - cv), 0.0, 1.0) if blur else ((uu - cu) ** 2 + (vv - cv) ** 2 <= r * r)
    img = img * (1 - inside[..., None]) + np.array([216.0, 242.0, 38.0]) * inside[..., None]
    return np.clip(np.rint(img + rng.normal(0, 2.0, img.shape)), 0, 255).astype(np.uint8)


def test_crack_points_and_coverage_match_numpy(numpy_only):
    assert bd._kernels() is not None
    rng = np.random.default_rng(0)
    for _ in range(10):
        h, w = rng.integers(3, 30, 2)
        mask = (rng.random((h, w)) < 0.7).astype(np.uint8)
        u0, v0 = int(rng.integers(0, 10)), int(rng.integers(0, 10))
        W, H = int(u0 + w + rng.integers(0, 3)), int(v0 + h + rng.integers(0, 3))
        rgb = rng.integers(0, 256, (H, W, 3)).astype(np.uint8)
        for img in (None, rgb):
            p, t = bd._crack_points(mask, u0, v0, W, H, img)
            pn, tn = numpy_only(lambda: bd._crack_points(mask, u0, v0, W, H, img))
            assert t == tn
            np.testing.assert_allclose(p, pn, rtol=0, atol=1e-6)
        c = rng.normal(10, 3, 2)
        assert bd._coverage(p, c) == numpy_only(lambda: bd._coverage(p, c))


def test_cone_fit_matches_numpy_with_outliers_and_failures(numpy_only):
    rng = np.random.default_rng(1)
    th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    for _ in range(10):
        xy = rng.normal(0, 0.2, 2) + 0.04 * np.column_stack([np.cos(th), np.sin(th)]) + rng.normal(0, 0.0005, (60, 2))
        xy[:8] *= 0.9  # an occluder's edge inside the circle
        a = bd.fit_sphere_cone(xy, 500.0)
        b = numpy_only(lambda: bd.fit_sphere_cone(xy, 500.0))
        assert a.success and b.success and a.reason == b.reason
        # summation order differs: 1e-9 rad is 5e-7 px at this focal length
        np.testing.assert_allclose(a.axis, b.axis, rtol=0, atol=1e-9)
        assert a.alpha == pytest.approx(b.alpha, abs=1e-9) and np.array_equal(a.inliers, b.inliers)
    line = np.column_stack([np.linspace(0, 1, 10), np.zeros(10)])  # rays on a plane: no cone
    a, b = bd.fit_sphere_cone(line, 500.0), numpy_only(lambda: bd.fit_sphere_cone(line, 500.0))
    assert not a.success and a.reason == b.reason


def test_detections_match_numpy(numpy_only):
    rng = np.random.default_rng(2)
    cam = PinholeCamera(160, 120, 140.0, 140.0, 79.5, 59.5)
    for _ in range(12):
        img = _ball_image(rng, *rng.uniform([20, 20, 3], [140, 100, 15]), blur=bool(rng.integers(2)))
        a = bd.detect_ball(img, cam)
        b = numpy_only(lambda: bd.detect_ball(img, cam))
        assert a.found == b.found and a.method == b.method
        if a.found:
            np.testing.assert_allclose(a.uv, b.uv, rtol=0, atol=1e-6)
            assert a.radius_px == pytest.approx(b.radius_px, abs=1e-6)
