"""The leaderboard's second panel: the package's methods on real data nobody here made, against
the values their publishers report.

Each check runs one of the package's own front ends on a dataset shipped in
``vismanip/data/real`` (each folder has a SOURCE.md: origin, licence, the published values) and
compares one number with its reference:

- **chessboard calibration** (OpenCV's 13 ``left*.jpg`` photos): ``camera.calibration`` with the
  settings that made OpenCV's own ``left_intrinsics.yml`` (9 x 6 corners, fixed aspect ratio):
  focal length, principal point and RMS reprojection error against that file.
- **feature matching** (Oxford ``graf1`` -> ``graf3``): ``vision.sift_matching``'s homography
  against the published ground truth ``H1to3p``, mean transfer error over a 20 x 20 grid of graf1.
- **point-cloud registration** (PCL's test clouds): ICP bun0 -> bun4 against the matrix PCL's
  registration test expects; RANSAC plane of ``sac_plane_test`` against PCL's coefficients; radius
  outlier removal of bun0 against PCL's count.
- **motion-capture throw prediction** (Jugglebot, two real throws at 300 Hz): the drag model fitted
  to the first half of each flight predicts the second half; the reference is the recorded track.

The tolerance of each check is the one its publisher uses where there is one (PCL's test
tolerances), else the bound the package's tests assert (named in ``tolerance_from``). A check
passes when ``|measured - reference| <= tolerance``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..camera.calibration import (
    CalibrationFlags,
    calibrate_chessboard,
    read_opencv_storage,
)
from ..config import data_dir
from ..estimation.ballistic_fit import fit_points
from ..estimation.ballistics import BallisticModel
from ..estimation.observations import PointObservations
from ..estimation.qualisys_tsv import read_ball_track, split_flights
from ..vision.images import read_gray
from ..vision.pointcloud import (
    IcpSettings,
    radius_outlier_mask,
    read_points,
    refine_icp,
    segment_plane,
)
from ..vision.sift_matching import match_homography

__all__ = ["REAL_DATA_GROUPS", "RealDataCheck", "run_real_data_checks"]


@dataclass(frozen=True)
class RealDataCheck:
    """One number measured on real data against its published reference.

    Attributes
    ----------
    group : the panel's group ("chessboard calibration", ...).
    dataset : the folder under ``vismanip/data/real``.
    quantity : what is measured, with its frame or convention.
    unit : the unit of ``measured``, ``reference`` and ``tolerance``.
    measured, reference, tolerance : the package's value, the published one, the allowed difference.
    reference_from : where the reference is published.
    tolerance_from : whose tolerance it is.
    seconds : wall time of the group's computation (shared by its checks).
    """

    group: str
    dataset: str
    quantity: str
    unit: str
    measured: float
    reference: float
    tolerance: float
    reference_from: str
    tolerance_from: str
    seconds: float

    @property
    def deviation(self) -> float:
        """``|measured - reference| / tolerance``: 1 is the edge of the tolerance (for an exact
        check, tolerance 0: 0 when equal, else infinity)."""
        diff = abs(self.measured - self.reference)
        if self.tolerance == 0:
            return 0.0 if diff == 0 else float("inf")
        return diff / self.tolerance

    @property
    def passed(self) -> bool:
        return bool(abs(self.measured - self.reference) <= self.tolerance)

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "deviation": self.deviation, "passed": self.passed}


def _chessboard() -> list[dict]:
    folder = data_dir("real", "opencv_chessboard_stereo")
    ref = read_opencv_storage(folder / "left_intrinsics.yml", ["camera_matrix", "avg_reprojection_error"])
    K = ref["camera_matrix"]
    images = [read_gray(p) for p in sorted(folder.glob("left*.jpg"))]
    # the settings that made left_intrinsics.yml (SOURCE.md): 9x6 inner corners, 25 mm, aspect fixed at 1
    res = calibrate_chessboard(images, (9, 6), 0.025, flags=CalibrationFlags(fix_aspect_ratio=True))
    if not res.success:
        raise RuntimeError(f"chessboard calibration failed on OpenCV's photos: {res.reason}")
    cam, src = res.camera, "OpenCV samples/data/left_intrinsics.yml (its calibration sample on these photos)"
    test = "tests/camera/test_calibration.py"
    return [
        dict(quantity="focal length fx", unit="px", measured=cam.fx, reference=K[0, 0], tolerance=0.05, reference_from=src, tolerance_from=test),
        dict(quantity="principal point cx", unit="px", measured=cam.cx, reference=K[0, 2], tolerance=0.05, reference_from=src, tolerance_from=test),
        dict(quantity="principal point cy", unit="px", measured=cam.cy, reference=K[1, 2], tolerance=0.05, reference_from=src, tolerance_from=test),
        dict(quantity="RMS reprojection error", unit="px", measured=res.rms_px, reference=ref["avg_reprojection_error"],
             tolerance=2e-3, reference_from=src, tolerance_from=test),
    ]


def _transfer(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    q = np.c_[p, np.ones(len(p))] @ H.T
    return q[:, :2] / q[:, 2:3]


def _features() -> list[dict]:
    folder = data_dir("real", "opencv_features")
    a, b = read_gray(folder / "graf1.png"), read_gray(folder / "graf3.png")
    H_gt = read_opencv_storage(folder / "H1to3p.xml", ["H13"])["H13"]
    res = match_homography(a, b)
    if not res.success:
        raise RuntimeError(f"SIFT homography failed on graf1 -> graf3: {res.reason}")
    h, w = a.shape
    u, v = np.meshgrid(np.linspace(0, w - 1, 20), np.linspace(0, h - 1, 20))
    grid = np.c_[u.ravel(), v.ravel()]
    err = np.linalg.norm(_transfer(res.H, grid) - _transfer(H_gt, grid), axis=1)
    return [dict(quantity="graf1 -> graf3 homography: mean transfer error (20x20 grid)", unit="px", measured=float(err.mean()),
                 reference=0.0, tolerance=2.0, reference_from="Oxford affine-covariant features data set, ground truth H1to3p",
                 tolerance_from="issue 12's target (within 2 px of H1to3p)")]


# PCL test/registration/test_registration.cpp: the expected ICP bun0 -> bun4 (SOURCE.md item 5)
PCL_ICP_BUN0_BUN4 = np.array([[0.8806, 0.036481, -0.4724, 0.03453], [-0.02354, 0.9992, 0.03326, -0.001519],
                              [0.4732, -0.01817, 0.8808, 0.04116], [0.0, 0.0, 0.0, 1.0]])


def _point_clouds() -> list[dict]:
    folder = data_dir("real", "pcl_tabletop_clouds")
    bun0, bun4 = read_points(folder / "bun0.pcd"), read_points(folder / "bun4.pcd")
    # PCL: identity start, max correspondence 0.05 m, 50 iterations (run to the full 50)
    icp = refine_icp(bun0, bun4, np.eye(4), 0.05, IcpSettings(max_iterations=50, relative_fitness=0.0, relative_rmse=0.0))
    plane = segment_plane(read_points(folder / "sac_plane_test.pcd"), 0.03, num_iterations=1000, seed=0)
    keep = radius_outlier_mask(bun0, 0.02, 14)
    coeffs = plane.plane[:3] / plane.plane[3]
    pcl_plane = np.array([-0.8964, -0.5868, -1.208])
    return [
        dict(quantity="ICP bun0 -> bun4: largest difference from PCL's matrix", unit="1",
             measured=float(np.abs(icp.T_target_source - PCL_ICP_BUN0_BUN4).max()), reference=0.0, tolerance=1e-3,
             reference_from="PCL test/registration/test_registration.cpp", tolerance_from="PCL's test (1e-3; 1e-2 for one element)"),
        dict(quantity="plane of sac_plane_test: largest difference of (a, b, c) / d", unit="1",
             measured=float(np.abs(coeffs - pcl_plane).max()), reference=0.0, tolerance=0.1,
             reference_from="PCL test/sample_consensus/test_sample_consensus_plane_models.cpp", tolerance_from="PCL's test (0.1)"),
        dict(quantity="outlier removal of bun0 (0.02 m, 14 neighbours): points kept", unit="points",
             measured=float(keep.sum()), reference=307.0, tolerance=0.0,
             reference_from="PCL test/filters/test_filters.cpp (RadiusOutlierRemoval)", tolerance_from="PCL's test (exact)"),
    ]


def _mocap() -> list[dict]:
    out = []
    model = BallisticModel(drag_k=0.02)
    for f in sorted(data_dir("real", "jugglebot_mocap_ball_throws").glob("*.tsv")):
        track = read_ball_track(f)
        flights = split_flights(track)
        if len(flights) != 1:
            raise RuntimeError(f"{f.name}: expected one free flight, found {len(flights)}")
        a, b = flights[0]
        obs = PointObservations(track.t_s[a:b], track.points[a:b])
        half = len(obs) // 2
        first = fit_points(obs.subset(slice(0, half)), model)
        if not first.success:
            raise RuntimeError(f"{f.name}: the fit of the first half failed: {first.reason}")
        err = np.linalg.norm(first.predict(obs.t_s[half:]) - obs.points[half:], axis=1)
        span = obs.t_s[-1] - obs.t_s[half]
        out.append(dict(quantity=f"{f.stem.split('_')[0]}-throw file: RMS error, last {span:.2f} s from the first half",
                        unit="mm", measured=float(1e3 * np.sqrt(np.mean(err**2))), reference=0.0, tolerance=12.0,
                        reference_from="the recorded Qualisys track (Jugglebot, 300 Hz)",
                        tolerance_from="tests/estimation/test_ballistic_fit.py"))
    return out


REAL_DATA_GROUPS: dict[str, tuple[str, Callable[[], list[dict]]]] = {
    "chessboard calibration": ("opencv_chessboard_stereo", _chessboard),
    "feature matching": ("opencv_features", _features),
    "point-cloud registration": ("pcl_tabletop_clouds", _point_clouds),
    "mocap throw prediction": ("jugglebot_mocap_ball_throws", _mocap),
}


def run_real_data_checks(groups: list[str] | None = None) -> list[RealDataCheck]:
    """Run the real-data checks of ``groups`` (default: all of :data:`REAL_DATA_GROUPS`).

    Raises ValueError naming an unknown group; RuntimeError when a front end fails outright on its
    data (a regression, never an expected outcome).
    """
    names = list(REAL_DATA_GROUPS) if groups is None else list(groups)
    for g in names:
        if g not in REAL_DATA_GROUPS:
            raise ValueError(f"groups: unknown real-data group {g!r}; expected some of {list(REAL_DATA_GROUPS)}")
    checks = []
    for g in names:
        dataset, run = REAL_DATA_GROUPS[g]
        t0 = time.perf_counter()
        rows = run()
        dt = time.perf_counter() - t0
        checks += [RealDataCheck(group=g, dataset=dataset, seconds=dt, **{k: (float(v) if k in ("measured", "reference", "tolerance") else v)
                                                                           for k, v in r.items()}) for r in rows]
    return checks
