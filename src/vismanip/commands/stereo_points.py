"""``vismanip stereo-points``: the sparse stereo front end on a rectified image pair (paper 001, Sec. III-A.1).

Example::

    vismanip stereo-points left.png right.png --json points.json --max-points 300 \\
        --box 150 100 500 380

finds Harris points in LEFT (inside ``--box``, default the whole image), matches each into RIGHT
with pyramidal KLT (Lucas-Kanade; started from a coarse semi-global-matching disparity unless
``--guess-disparity-px`` gives one), keeps a match when the forward-backward round trip closes
within ``--fb-max-px`` and the epipolar check of a rectified pair holds (same row:
``|v_left - v_right| <= --epipolar-max-px``; disparity within ``--disparity-range``), and writes the
JSON list ``[{"u": .., "v": .., "disparity_px": ..}, ...]`` (left pixel, disparity
``u_left - u_right``, px; OpenCV's pixel convention, integer = pixel centre). The pair must be
rectified (rows are epipolar lines), e.g. by cv2.stereoRectify + initUndistortRectifyMap. The
table printed gives the counts (candidates, kept, rejected by reason) and the time of the model
(the paper: about 100 ms). Exit status: 0 when points were kept, 1 when none passed, 2 for bad
arguments or unreadable files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
from rich.console import Console
from rich.table import Table

from ..vision.sparse_stereo import (
    SparseStereoConfig,
    SparseStereoResult,
    sparse_model_rectified,
)
from ._text import finish_help

NAME = "stereo-points"
HELP = "sparse stereo points (Harris + KLT, epipolar check) of a rectified image pair (paper 001, III-A.1)"


def _guess(text: str) -> float | str:
    """``--guess-disparity-px``: ``auto`` or a number of px."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of px or 'auto', got {text!r}") from None


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip stereo-points`` to ``parser``."""
    d = SparseStereoConfig()
    parser.add_argument("left", metavar="LEFT", help="left rectified image (any format OpenCV reads)")
    parser.add_argument("right", metavar="RIGHT", help="right rectified image, same size")
    parser.add_argument("--json", metavar="OUT", required=True, help="write the list of {u, v, disparity_px} to OUT")
    parser.add_argument("--max-points", type=int, default=d.max_points, metavar="N", help=f"most Harris points taken (default {d.max_points})")
    parser.add_argument("--box", type=float, nargs=4, default=None, metavar=("U0", "V0", "U1", "V1"),
                        help="region of LEFT searched, px (the user's box; default the whole image)")
    parser.add_argument("--quality", type=float, default=d.quality_level, metavar="Q",
                        help=f"Harris threshold relative to the best corner, no unit (default {d.quality_level})")
    parser.add_argument("--min-distance-px", type=float, default=d.min_distance_px, metavar="PX", help=f"distance between points, px (default {d.min_distance_px})")
    parser.add_argument("--fb-max-px", type=float, default=d.fb_max_px, metavar="PX", help=f"forward-backward KLT tolerance, px (default {d.fb_max_px})")
    parser.add_argument("--epipolar-max-px", type=float, default=d.epipolar_max_px, metavar="PX",
                        help=f"largest |v_left - v_right|, px (default {d.epipolar_max_px})")
    parser.add_argument("--disparity-range", type=float, nargs=2, default=list(d.disparity_range_px), metavar=("MIN", "MAX"),
                        help=f"accepted u_left - u_right, px (default {d.disparity_range_px[0]} {d.disparity_range_px[1]})")
    parser.add_argument("--guess-disparity-px", type=_guess, default="auto", metavar="PX",
                        help="KLT's starting disparity, px, or 'auto' (default): each point's from a coarse semi-global "
                        "matching of the half-size pair (KLT alone reaches a few tens of px)")
    finish_help(parser, __doc__)


def points_json(res: SparseStereoResult) -> list[dict[str, float]]:
    """The command's JSON list: one ``{"u", "v", "disparity_px"}`` per kept point (left pixel, px)."""
    return [{"u": float(u), "v": float(v), "disparity_px": float(d)}
            for (u, v), d in zip(res.points_uv_left, res.disparity_px, strict=True)]


def _table(res: SparseStereoResult) -> Table:
    table = Table(title="Sparse stereo points (paper 001, Sec. III-A.1)")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("Harris points in the box", str(res.n_candidates))
    table.add_row("kept", str(res.n_points))
    for reason, n in res.n_rejected.items():
        table.add_row(f"rejected: {reason}", str(n))
    table.add_row("sparse model time", f"{1000 * res.time_s:.1f} ms")
    return table


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip stereo-points``; returns the exit status."""
    out, err = Console(), Console(stderr=True, soft_wrap=True)
    imgs = []
    for name in ("left", "right"):
        path = Path(getattr(args, name))
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) if path.is_file() else None
        if img is None:
            raise ValueError(f"cannot read {name} image {str(path)!r}: {'no such file' if not path.exists() else 'not an image OpenCV can read'}")
        imgs.append(img)
    if imgs[0].shape != imgs[1].shape:
        raise ValueError(f"RIGHT: expected the size of LEFT {imgs[0].shape[::-1]}, got {imgs[1].shape[::-1]}")
    cfg = SparseStereoConfig(  # bad options: a ValueError naming them
        max_points=args.max_points, quality_level=args.quality, min_distance_px=args.min_distance_px,
        fb_max_px=args.fb_max_px, epipolar_max_px=args.epipolar_max_px, disparity_range_px=tuple(args.disparity_range),
    )
    res = sparse_model_rectified(imgs[0], imgs[1], args.box, None, cfg, guess_disparity_px=args.guess_disparity_px)
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(points_json(res), indent=1))
    out.print(_table(res))
    out.print(f"wrote {res.n_points} points to {path}")
    if not res.success:
        err.print(f"[red]no points:[/red] {res.reason}")
        return 1
    return 0
