"""``vismanip blur-synthetic``: error of the blur velocity estimator on rendered streaks.

Example::

    vismanip blur-synthetic --subframes 8 --shape disc --json blur.json

renders one synthetic RGB-D frame per (speed, direction) with the thesis' Kinect intrinsics,
an 8 x 6 cm object moving parallel to the image plane at a random depth in
``--depth-min-m .. --depth-max-m`` (exposure blur by sub-frame accumulation, pixel and
Kinect-like depth noise), runs the depth-blob detector and the blur estimator on it
(:mod:`vismanip.vision.motion_blur`) and prints the speed error (median / max, %) and the
direction error (deg) by speed and by direction. Exit status 0; 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from ..camera.kinect import KINECT_EXPOSURE_S, kinect_thesis_camera
from ..vision.blur_synthetic import (
    STUDY_OBJECT,
    STUDY_SENSOR,
    BlurSweep,
    blur_error_study,
)
from ._text import finish_help

NAME = "blur-synthetic"
HELP = "error statistics of the motion-blur velocity estimator on synthetic rendered streaks"


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip blur-synthetic`` to ``parser``."""
    parser.add_argument("--speeds-mps", type=float, nargs="+", default=[2.0, 3.0, 4.0, 5.0, 6.0, 7.0], metavar="V", help="speeds, m/s")
    parser.add_argument("--direction-step-deg", type=float, default=30.0, metavar="DEG", help="step between image directions, deg")
    parser.add_argument("--depth-min-m", type=float, default=1.5, metavar="M", help="nearest object depth, m")
    parser.add_argument("--depth-max-m", type=float, default=2.5, metavar="M", help="farthest object depth, m")
    parser.add_argument("--shape", choices=["disc", "box"], default="disc", help="object shape (an 8 cm disc or an 8 x 6 cm box); no unit")
    parser.add_argument("--subframes", type=int, default=8, metavar="K", help="sub-frame renders per exposure; no unit")
    parser.add_argument("--exposure-s", type=float, default=KINECT_EXPOSURE_S, metavar="S", help="exposure time, s")
    parser.add_argument("--seed", type=int, default=0, help="random seed; no unit")
    parser.add_argument("--json", metavar="PATH", default=None, help="write every frame's errors as JSON to PATH")
    finish_help(parser, __doc__)


def _stats(x: np.ndarray) -> tuple[float, float]:
    x = np.abs(x[np.isfinite(x)])
    return (float(np.median(x)), float(np.max(x))) if x.size else (float("nan"), float("nan"))


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip blur-synthetic``; returns the exit status."""
    out = Console()
    if not 0 < args.depth_min_m <= args.depth_max_m:
        raise ValueError(f"--depth-min-m/--depth-max-m: expected 0 < min <= max (m), got {args.depth_min_m!r}, {args.depth_max_m!r}")
    if not args.direction_step_deg > 0 or not args.exposure_s > 0 or args.subframes < 1 or min(args.speeds_mps) <= 0:
        raise ValueError("expected --direction-step-deg > 0 deg, --exposure-s > 0 s, --subframes >= 1 and speeds > 0 m/s")
    dirs = tuple(float(d) for d in np.arange(0.0, 360.0, args.direction_step_deg))
    rows = blur_error_study(
        kinect_thesis_camera(), args.exposure_s, BlurSweep(tuple(args.speeds_mps), dirs, (args.depth_min_m, args.depth_max_m)),
        replace(STUDY_OBJECT, shape=args.shape), replace(STUDY_SENSOR, subframes=args.subframes), seed=args.seed,
    )
    speed_err = np.array([r.speed_error for r in rows])
    dir_err = np.array([r.direction_error_deg for r in rows])
    table = Table(title=f"Blur velocity error, {args.shape}, K = {args.subframes}, z {args.depth_min_m}-{args.depth_max_m} m")
    for col in ("speed (m/s)", "speed error median (%)", "max (%)", "direction error median (deg)", "max (deg)", "frames"):
        table.add_column(col, justify="right")
    for v in args.speeds_mps:
        sel = np.array([r.speed_mps == v for r in rows])
        m, mx = _stats(speed_err[sel])
        dm, dmx = _stats(dir_err[sel])
        table.add_row(f"{v:g}", f"{100 * m:.2f}", f"{100 * mx:.2f}", f"{dm:.2f}", f"{dmx:.2f}", str(int(sel.sum())))
    m, mx = _stats(speed_err)
    dm, dmx = _stats(dir_err)
    table.add_row("all", f"{100 * m:.2f}", f"{100 * mx:.2f}", f"{dm:.2f}", f"{dmx:.2f}", str(len(rows)))
    out.print(table)
    by_dir = Table(title="Speed error by image direction")
    by_dir.add_column("direction (deg)", justify="right")
    by_dir.add_column("median (%)", justify="right")
    by_dir.add_column("max (%)", justify="right")
    for d in dirs:
        sel = np.array([r.direction_deg == d for r in rows])
        m_d, mx_d = _stats(speed_err[sel])
        by_dir.add_row(f"{d:g}", f"{100 * m_d:.2f}", f"{100 * mx_d:.2f}")
    out.print(by_dir)
    failed = sum(1 for r in rows if not math.isfinite(r.speed_error))
    decided = [r.sign for r in rows if r.sign != 0]
    out.print(f"failures: {failed}; sign decided in {len(decided)} of {len(rows)} frames, wrong in {sum(1 for s in decided if s < 0)}")
    if args.json:
        data = {
            "shape": args.shape,
            "subframes": args.subframes,
            "exposure_s": args.exposure_s,
            "rows": [
                {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.__dict__.items()} for r in rows
            ],
            "speed_error_median": m,
            "speed_error_max": mx,
            "direction_error_median_deg": dm,
            "direction_error_max_deg": dmx,
        }
        Path(args.json).write_text(json.dumps(data, indent=2))
        out.print(f"wrote {args.json}")
    return 0
