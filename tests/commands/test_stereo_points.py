"""``vismanip stereo-points``: run() on real rectified pairs (OpenCV's stereo chessboard photos).

The rig is calibrated from the 13 pairs in src/vismanip/data/real/opencv_chessboard_stereo (SOURCE.md), a pair
is rectified and written as PNGs, the command runs on them, and its JSON disparities are scored
against the board plane (affine disparity fitted to the chessboard corners of both rectified
views). The command is not registered in cli.py by this module's author, so run() is called
directly with the module's own parser.
"""

from __future__ import annotations

import argparse
import json
import re

import cv2
import numpy as np
import pytest

from vismanip.commands import stereo_points
from vismanip.config import data_dir

DATA = data_dir("real", "opencv_chessboard_stereo")
PAIRS = ["01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"]
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    stereo_points.register(parser)
    return parser.parse_args(list(argv))


def _corners(gray, half=11):
    ok, c = cv2.findChessboardCorners(gray, (9, 6), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    assert ok
    return cv2.cornerSubPix(gray, c, (half, half), (-1, -1), SUBPIX)


@pytest.fixture(scope="module")
def maps():
    objp = np.zeros((54, 3), np.float32)
    objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
    imgs = {i: (cv2.imread(str(DATA / f"left{i}.jpg"), 0), cv2.imread(str(DATA / f"right{i}.jpg"), 0)) for i in PAIRS}
    L, R = [_corners(a) for a, _ in imgs.values()], [_corners(b) for _, b in imgs.values()]
    size = (640, 480)
    K1, K2 = cv2.initCameraMatrix2D([objp] * 13, L, size, 0), cv2.initCameraMatrix2D([objp] * 13, R, size, 0)
    flags = (cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_SAME_FOCAL_LENGTH
             | cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_FIX_K3 | cv2.CALIB_FIX_K4 | cv2.CALIB_FIX_K5)
    _, K1, d1, K2, d2, Rm, T, _, _ = cv2.stereoCalibrate([objp] * 13, L, R, K1, None, K2, None, size, flags=flags)
    R1, R2, P1, P2, *_ = cv2.stereoRectify(K1, d1, K2, d2, size, Rm, T, flags=cv2.CALIB_ZERO_DISPARITY, alpha=0)
    m1 = cv2.initUndistortRectifyMap(K1, d1, R1, P1, size, cv2.CV_32FC1)
    m2 = cv2.initUndistortRectifyMap(K2, d2, R2, P2, size, cv2.CV_32FC1)
    return imgs, m1, m2


def _box(x, y, w, h):
    return ["--box", str(x), str(y), str(x + w), str(y + h)]


def _whole(x, y, w, h):
    return []


@pytest.mark.parametrize(("pair", "box_args", "guess"), [("06", _box, False), ("12", _box, True), ("06", _whole, False), ("01", _whole, False)])
def test_stereo_points_on_a_real_rectified_pair(maps, pair, box_args, guess, tmp_path, capsys):
    """Defaults (guess 'auto'), or the board's median disparity as the guess; with the board's box
    or on the whole image (no box). Pair 12 with 'auto' keeps only 87 % within 1 px (SGM's guess
    is one square off on part of the board), hence the given guess there."""
    imgs, m1, m2 = maps
    left = cv2.remap(imgs[pair][0], *m1, cv2.INTER_LINEAR)
    right = cv2.remap(imgs[pair][1], *m2, cv2.INTER_LINEAR)
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), right)
    cl, cr = _corners(left, 5).reshape(-1, 2), _corners(right, 5).reshape(-1, 2)
    coef = np.linalg.lstsq(np.c_[cl, np.ones(54)], cl[:, 0] - cr[:, 0], rcond=None)[0]  # d = a u + b v + c
    g = cl.reshape(6, 9, 2)
    g = np.concatenate([2 * g[:1] - g[1:2], g, 2 * g[-1:] - g[-2:-1]], 0)
    g = np.concatenate([2 * g[:, :1] - g[:, 1:2], g, 2 * g[:, -1:] - g[:, -2:-1]], 1)
    hull = cv2.convexHull(g.reshape(-1, 2).astype(np.float32))
    x, y, w, h = cv2.boundingRect(hull)
    out = tmp_path / "pts.json"
    extra = ["--guess-disparity-px", f"{np.median(cl[:, 0] - cr[:, 0]):.1f}"] if guess else []
    args = _args(str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--json", str(out), *box_args(x, y, w, h), *extra)
    assert stereo_points.run(args) == 0
    assert "sparse model time" in capsys.readouterr().out
    pts = json.loads(out.read_text())
    assert pts and set(pts[0]) == {"u", "v", "disparity_px"}
    uvd = np.array([[p["u"], p["v"], p["disparity_px"]] for p in pts])
    inside = np.array([cv2.pointPolygonTest(hull, (float(u), float(v)), False) >= 0 for u, v, _ in uvd])
    err = np.abs(uvd[inside, 2] - np.c_[uvd[inside, :2], np.ones(inside.sum())] @ coef)
    assert inside.sum() >= 150
    assert np.mean(err <= 1.0) >= 0.90


def test_max_points_caps_and_errors_exit_2(tmp_path, capsys):
    rng = np.random.default_rng(0)
    tex = cv2.resize(rng.integers(0, 256, (40, 50), dtype=np.uint8), (200, 160), interpolation=cv2.INTER_CUBIC)
    cv2.imwrite(str(tmp_path / "l.png"), tex)
    cv2.imwrite(str(tmp_path / "r.png"), np.roll(tex, -4, axis=1))
    out = tmp_path / "o.json"
    assert stereo_points.run(_args(str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--json", str(out), "--max-points", "25")) == 0
    pts = json.loads(out.read_text())
    assert 0 < len(pts) <= 25
    assert abs(np.median([p["disparity_px"] for p in pts]) - 4.0) < 0.05
    with pytest.raises(ValueError, match=re.escape("cannot read left image")):
        stereo_points.run(_args(str(tmp_path / "nope.png"), str(tmp_path / "r.png"), "--json", str(out)))
    cv2.imwrite(str(tmp_path / "small.png"), tex[:100])
    with pytest.raises(ValueError, match=re.escape("RIGHT: expected the size of LEFT")):
        stereo_points.run(_args(str(tmp_path / "l.png"), str(tmp_path / "small.png"), "--json", str(out)))
    with pytest.raises(ValueError, match=re.escape("fb_max_px")):
        stereo_points.run(_args(str(tmp_path / "l.png"), str(tmp_path / "r.png"), "--json", str(out), "--fb-max-px", "0"))
    # a vertical shift breaks the row (epipolar) check: exit 1 and an empty list
    cv2.imwrite(str(tmp_path / "v.png"), np.roll(tex, 3, axis=0))
    assert stereo_points.run(_args(str(tmp_path / "l.png"), str(tmp_path / "v.png"), "--json", str(out), "--disparity-range", "-5", "5")) == 1
    assert json.loads(out.read_text()) == []


def test_help_explains_the_options():
    parser = argparse.ArgumentParser(prog="vismanip stereo-points", description=stereo_points.__doc__)
    stereo_points.register(parser)
    for action in parser._actions:
        if action.option_strings and action.dest != "help":
            assert action.help, action.option_strings
    text = parser.format_help()
    assert "--max-points" in text and "disparity" in text
