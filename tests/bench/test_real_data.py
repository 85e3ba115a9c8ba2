"""bench.real_data: the leaderboard's second panel, the front ends on real data against published values."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.bench.real_data import REAL_DATA_GROUPS, RealDataCheck, run_real_data_checks
from vismanip.camera.calibration import read_opencv_storage
from vismanip.config import data_dir
from vismanip.viz.leaderboard import plot_leaderboard
from vismanip.vision.images import read_gray
from vismanip.vision.pointcloud import read_points


@pytest.fixture(scope="module")
def checks():
    return run_real_data_checks()


def test_every_group_is_checked_and_within_its_published_tolerance(checks):
    assert [c.group for c in checks] == ["chessboard calibration"] * 4 + ["feature matching"] + ["point-cloud registration"] * 3 \
        + ["mocap throw prediction"] * 2
    failed = [(c.quantity, c.measured, c.reference, c.tolerance) for c in checks if not c.passed]
    assert not failed, failed
    by = {c.quantity: c for c in checks}
    # OpenCV's own calibration of these photos (left_intrinsics.yml): fx 535.9 px, RMS 0.39 px
    assert by["focal length fx"].reference == pytest.approx(535.9157, abs=1e-3)
    assert by["RMS reprojection error"].reference == pytest.approx(0.3926, abs=1e-3)
    assert by["outlier removal of bun0 (0.02 m, 14 neighbours): points kept"].measured == 307
    for c in checks:
        assert c.seconds > 0 and c.reference_from and c.tolerance_from
        assert c.as_dict()["passed"] == c.passed and c.as_dict()["deviation"] == c.deviation


def test_deviation_and_pass_can_fail():
    c = RealDataCheck("g", "d", "q", "px", measured=1.5, reference=1.0, tolerance=0.25, reference_from="r", tolerance_from="t",
                      seconds=0.1)
    assert c.deviation == pytest.approx(2.0) and not c.passed
    exact = RealDataCheck("g", "d", "q", "points", 306.0, 307.0, 0.0, "r", "t", 0.1)
    assert exact.deviation == float("inf") and not exact.passed
    assert RealDataCheck("g", "d", "q", "points", 307.0, 307.0, 0.0, "r", "t", 0.1).deviation == 0.0


def test_unknown_group_is_named():
    with pytest.raises(ValueError, match="unknown real-data group 'nope'"):
        run_real_data_checks(["nope"])
    assert set(REAL_DATA_GROUPS) == {"chessboard calibration", "feature matching", "point-cloud registration", "mocap throw prediction"}


def test_the_plot_has_the_second_panel(tmp_path, checks):
    rows = [{"scenario": "standard", "skill": "oracle", "oracle": True, "trials": 4, "successes": 3, "success_rate": 0.75,
             "ci95": [0.3, 0.95]}]
    path = plot_leaderboard(tmp_path / "b.png", rows, "t", real_data=[c.as_dict() for c in checks])
    only = plot_leaderboard(tmp_path / "a.png", rows, "t")
    import matplotlib.image as mpimg

    assert mpimg.imread(path).shape[0] > mpimg.imread(only).shape[0]  # the lower panel adds height


def test_readers_name_the_bad_file(tmp_path):
    folder = data_dir("real", "opencv_features")
    H = read_opencv_storage(folder / "H1to3p.xml", ["H13"])["H13"]
    assert H.shape == (3, 3) and H[2, 2] == 1.0
    with pytest.raises(ValueError, match="has no entry 'H12'"):
        read_opencv_storage(folder / "H1to3p.xml", ["H12"])
    bad = tmp_path / "bad.yml"
    bad.write_text("not: [a, storage")
    with pytest.raises(ValueError, match="bad.yml: not a readable OpenCV FileStorage file"):
        read_opencv_storage(bad, ["x"])
    with pytest.raises(ValueError, match="no such file"):
        read_gray(tmp_path / "none.png")
    with pytest.raises(ValueError, match="not an image OpenCV can read"):
        read_gray(bad)
    assert read_gray(folder / "graf1.png").ndim == 2
    with pytest.raises(ValueError, match="no such point-cloud file"):
        read_points(tmp_path / "none.pcd")
    (tmp_path / "empty.pcd").write_text("")
    with pytest.raises(ValueError, match="no points read"):
        read_points(tmp_path / "empty.pcd")
    assert read_points(data_dir("real", "pcl_tabletop_clouds", "bun4.pcd")).shape == (361, 3)
    assert np.isfinite(read_points(data_dir("real", "pcl_tabletop_clouds", "bun0.pcd"))).all()
