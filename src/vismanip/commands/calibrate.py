"""``vismanip calibrate``: intrinsic calibration from chessboard photos (report 003, sec. II.1).

Example::

    vismanip calibrate left*.jpg --board 9x6 --square-m 0.025 --json left.json

prints fx, fy, cx, cy (px), the distortion (k1, k2, p1, p2, k3) and the RMS reprojection error
(px) as a table, and writes them as JSON when ``--json`` is given. Exit status: 0 on success,
1 when the board is found in too few images, 2 for bad arguments or unreadable images.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import cv2
from rich.console import Console
from rich.table import Table

from ..camera.calibration import CalibrationFlags, CalibrationResult, CornerOptions, calibrate_chessboard, parse_board
from ._text import finish_help

NAME = "calibrate"
HELP = "calibrate a camera's intrinsics from chessboard images (OpenCV)"

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip calibrate`` to ``parser``."""
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="chessboard image files (any format OpenCV reads)")
    parser.add_argument(
        "--board", required=True, metavar="COLSxROWS",
        help="number of inner corners, columns x rows (count of corners, not squares), e.g. 9x6",
    )
    parser.add_argument("--square-m", type=float, required=True, metavar="SIZE", help="side of one chessboard square, m")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the result as JSON to PATH")
    parser.add_argument(
        "--method", choices=["classic", "sb"], default="classic",
        help="corner detector: classic (findChessboardCorners + cornerSubPix) or sb (findChessboardCornersSB); no unit",
    )
    parser.add_argument(
        "--subpix-half-window", type=int, default=11, metavar="PX",
        help="cornerSubPix half window (winSize), px; classic method only (default 11, OpenCV's sample)",
    )
    parser.add_argument(
        "--fix-aspect-ratio", action="store_true",
        help="keep fx = fy (OpenCV CALIB_FIX_ASPECT_RATIO); no unit",
    )
    finish_help(parser, __doc__)


def _result_table(res: CalibrationResult, names: list[str]) -> Table:
    table = Table(title="Chessboard calibration")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    cam = res.camera
    assert cam is not None
    table.add_row("image size", f"{res.image_size[0]} x {res.image_size[1]}", "px")
    table.add_row("fx", f"{cam.fx:.4f}", "px")
    table.add_row("fy", f"{cam.fy:.4f}", "px")
    table.add_row("cx", f"{cam.cx:.4f}", "px")
    table.add_row("cy", f"{cam.cy:.4f}", "px")
    for name, v in zip(("k1", "k2", "p1", "p2", "k3"), cam.dist, strict=True):
        table.add_row(name, f"{v:.6g}", "-")
    table.add_row("RMS reprojection error", f"{res.rms_px:.4f}", "px")
    table.add_row("views used", f"{res.n_views_used} of {res.n_views_used + len(res.rejected)}", "-")
    if res.rejected:
        table.add_row("board not found in", ", ".join(names[i] for i in res.rejected), "-")
    return table


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip calibrate``; returns the exit status."""
    out = Console()
    err = Console(stderr=True, soft_wrap=True)
    try:
        board = parse_board(args.board) if isinstance(args.board, str) else tuple(args.board)
    except ValueError as exc:
        raise ValueError(f"--board: {exc}") from None
    if not (args.square_m > 0):
        raise ValueError(f"--square-m: expected a square size > 0 (m), got {args.square_m!r}")
    images, names = [], []
    for path in args.images:
        p = Path(path)
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) if p.is_file() else None
        if img is None:
            why = "no such file" if not p.exists() else "not an image OpenCV can read"
            raise ValueError(f"cannot read image {str(p)!r}: {why}")
        images.append(img)
        names.append(p.name)
    sizes = {im.shape for im in images}
    if len(sizes) > 1:
        listing = ", ".join(f"{n}: {im.shape[1]}x{im.shape[0]}" for n, im in zip(names, images, strict=True))
        raise ValueError(f"images: expected one image size, got several ({listing})")
    res = calibrate_chessboard(
        images, board, args.square_m,
        corners=CornerOptions(method=getattr(args, "method", "classic"),
                              subpix_half_window_px=getattr(args, "subpix_half_window", 11)),
        flags=CalibrationFlags(fix_aspect_ratio=getattr(args, "fix_aspect_ratio", False)),
    )
    data = res.to_dict()
    data["board_cols_rows"] = list(board)
    data["square_m"] = args.square_m
    data["images"] = names
    if args.json:
        Path(args.json).write_text(json.dumps(data, indent=2))
    if not res.success:
        err.print(f"[red]calibration failed:[/red] {res.reason}")
        return 1
    out.print(_result_table(res, names))
    if args.json:
        out.print(f"wrote {args.json}")
    return 0
