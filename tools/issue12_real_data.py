"""The real-data numbers of issue 12 (SAM system, papers/001) as a results file.

Usage: python tools/issue12_real_data.py docs/results/issue12_real_data.json

- SIFT + RANSAC homography graf1 -> graf3 (``vision.sift_matching.match_homography``) against the
  Oxford ground truth H1to3p: mean and max transfer error over a 20 x 20 grid of graf1.
- The sparse stereo front end (``vision.sparse_stereo.sparse_model_rectified``) on the 13 real
  rectified chessboard pairs: points inside the board and the fraction within 1 px of the board
  plane's disparity, and the model's time. The rig, rectification and ground truth are the
  tests' (tests/vision/test_sparse_stereo.py), imported from there so the numbers are theirs.
"""

from __future__ import annotations

import datetime
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    out = Path(sys.argv[1])
    sift_t = _load(ROOT / "tests/vision/test_sift_matching.py")
    stereo_t = _load(ROOT / "tests/vision/test_sparse_stereo.py")
    a, b, H_gt = sift_t.graf.__wrapped__()
    res = sift_t.match_homography(a, b)
    h, w = a.shape
    u, v = np.meshgrid(np.linspace(0, w - 1, 20), np.linspace(0, h - 1, 20))
    grid = np.c_[u.ravel(), v.ravel()]
    err = np.linalg.norm(sift_t._transfer(res.H, grid) - sift_t._transfer(H_gt, grid), axis=1)
    stereo = stereo_t.stereo.__wrapped__()
    pairs = {}
    for i in stereo_t.PAIRS:
        n, within, r = stereo_t.score_pair(stereo, i)
        pairs[str(i)] = {"points_in_board": n, "within_1px": within, "model_time_s": r.time_s}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    data = {
        "command": "python tools/issue12_real_data.py " + str(out),
        "commit": commit,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "sift_graf1_to_graf3": {"matches": int(len(res.matches.uv_ref)), "inliers": res.n_inliers, "mean_error_px": float(err.mean()),
                                "max_error_px": float(err.max()), "plain_opencv_mean_error_px": 2.1},
        "stereo_points_chessboard_pairs": pairs,
        "stereo_summary": {
            "pairs": len(pairs),
            "pairs_with_150_points": sum(p["points_in_board"] >= 150 for p in pairs.values()),
            "min_within_1px": min(p["within_1px"] for p in pairs.values()),
            "median_points": float(np.median([p["points_in_board"] for p in pairs.values()])),
            "median_model_time_s": float(np.median([p["model_time_s"] for p in pairs.values()])),
        },
    }
    out.write_text(json.dumps(data, indent=1))
    print(json.dumps({k: data[k] for k in ("sift_graf1_to_graf3", "stereo_summary")}, indent=1))


if __name__ == "__main__":
    main()
