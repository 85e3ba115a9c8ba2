"""``vismanip calibrate``: run() on OpenCV's chessboard photos, errors on bad input."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from vismanip.commands import calibrate
from vismanip.config import data_dir

DATA = data_dir("real", "opencv_chessboard_stereo")


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    calibrate.register(parser)
    return parser.parse_args(list(argv))


def test_calibrate_writes_json(tmp_path, capsys):
    images = [str(p) for p in sorted(DATA.glob("left*.jpg"))]
    out = tmp_path / "cal.json"
    rc = calibrate.run(_args(*images, "--board", "9x6", "--square-m", "0.025", "--fix-aspect-ratio", "--json", str(out)))
    assert rc == 0
    text = capsys.readouterr().out
    assert "fx" in text and "535.9" in text and "RMS reprojection error" in text
    data = json.loads(out.read_text())
    assert data["success"] and data["n_views_used"] == 13
    assert data["fx"] == pytest.approx(535.9157, abs=0.05)
    assert data["cx"] == pytest.approx(342.2832, abs=0.05)
    assert data["cy"] == pytest.approx(235.5708, abs=0.05)
    assert len(data["dist_k1_k2_p1_p2_k3"]) == 5
    assert data["rms_px"] == pytest.approx(0.3926, abs=2e-3)
    assert data["board_cols_rows"] == [9, 6] and data["square_m"] == 0.025


def test_bad_board_string(capsys):
    with pytest.raises(ValueError, match=re.escape("expected COLSxROWS")):
        calibrate.run(_args(str(DATA / "left01.jpg"), "--board", "9by6", "--square-m", "0.025"))


def test_unreadable_images(tmp_path, capsys):
    with pytest.raises(ValueError, match=re.escape("missing.jpg")):
        calibrate.run(_args(str(tmp_path / "missing.jpg"), "--board", "9x6", "--square-m", "0.025"))
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(b"not an image")
    with pytest.raises(ValueError, match=re.escape("not an image OpenCV can read")):
        calibrate.run(_args(str(junk), "--board", "9x6", "--square-m", "0.025"))


def test_bad_square_size(capsys):
    with pytest.raises(ValueError, match=re.escape("--square-m")):
        calibrate.run(_args(str(DATA / "left01.jpg"), "--board", "9x6", "--square-m", "-1"))


def test_too_few_views_fails_with_status_1(tmp_path, capsys):
    out = tmp_path / "cal.json"
    rc = calibrate.run(_args(str(DATA / "left01.jpg"), "--board", "9x6", "--square-m", "0.025", "--json", str(out)))
    assert rc == 1
    assert "need at least 3" in capsys.readouterr().err
    assert json.loads(out.read_text())["success"] is False
