"""``vismanip blur-velocity``: velocity of a thrown object from one RGB-D frame (papers/004, Ch. II).

Example::

    vismanip blur-velocity frame.png --depth depth.png --depth-scale-m 0.001 \\
        --fx 521.509 --fy 520.271 --cx 317.675 --cy 234.552 --exposure-s 0.0167 --json v.json

finds the object in the depth image (blob area 1600-6400 mm^2 at its depth, closer than
``--background-m``), measures its blur in the colour image and prints the position and the
velocity in the camera frame (v_z = 0: one frame gives no depth velocity) with the blur
parameters. Depth images are read as written (16-bit PNG in millimetres, the Kinect's, with
``--depth-scale-m 0.001``; a float TIFF/EXR in metres with 1); 0 means no return. Without the
intrinsics options the thesis' Kinect calibration is used. Exit status: 0 when a velocity was
measured, 1 when the object or its blur was not found, 2 for bad arguments or unreadable files.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from ..camera.kinect import KINECT_EXPOSURE_S, kinect_thesis_camera
from ..camera.pinhole import PinholeCamera
from ..vision.depth_blobs import THESIS_AREA_RANGE_MM2, detect_depth_blob
from ..vision.motion_blur import BlurConfig, blur_velocity
from ._text import finish_help

NAME = "blur-velocity"
HELP = "velocity of a moving object from the motion blur in one RGB-D frame (thesis papers/004)"

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip blur-velocity`` to ``parser``."""
    parser.add_argument("image", metavar="IMAGE", help="colour image with the motion blur (any format OpenCV reads)")
    parser.add_argument("--depth", required=True, metavar="DEPTH", help="depth image registered to IMAGE")
    parser.add_argument("--depth-scale-m", type=float, default=0.001, metavar="M", help="metres per depth unit (default 0.001: 16-bit mm)")
    parser.add_argument("--fx", type=float, default=None, metavar="PX", help="focal length along u, px (default: the thesis' Kinect)")
    parser.add_argument("--fy", type=float, default=None, metavar="PX", help="focal length along v, px (default fx)")
    parser.add_argument("--cx", type=float, default=None, metavar="PX", help="principal point u, px (default: image centre)")
    parser.add_argument("--cy", type=float, default=None, metavar="PX", help="principal point v, px (default: image centre)")
    parser.add_argument("--exposure-s", type=float, default=KINECT_EXPOSURE_S, metavar="S", help="exposure time T, s (default 0.0167)")
    parser.add_argument("--background-m", type=float, default=None, metavar="M", help="background depth, m: the object is closer by --margin-m")
    parser.add_argument(
        "--background-image", default=None, metavar="IMAGE",
        help="colour image of the same view without the object (a fixed camera's frame before the throw): "
        "the blur's contrast is measured against it pixel by pixel instead of against the colour around the object",
    )
    parser.add_argument("--margin-m", type=float, default=0.10, metavar="M", help="foreground margin in front of the background, m")
    parser.add_argument("--min-depth-m", type=float, default=0.8, metavar="M", help="nearest valid depth, m")
    parser.add_argument("--max-depth-m", type=float, default=4.0, metavar="M", help="farthest valid depth, m")
    parser.add_argument(
        "--area-mm2", type=float, nargs=2, default=list(THESIS_AREA_RANGE_MM2), metavar=("MIN", "MAX"),
        help="accepted blob area at its depth, mm^2 (default 1600 6400)",
    )
    parser.add_argument(
        "--depth-fraction", type=float, default=0.0, metavar="F",
        help="when in the exposure the depth was taken, 0 start .. 1 end (no unit; the thesis: 0)",
    )
    parser.add_argument("--theta", choices=["depth", "zero"], default="depth", help="angle to the image plane from the depth difference (eqs. 14-15) or 0; no unit")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random directions; no unit")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the result as JSON to PATH")
    finish_help(parser, __doc__)


def _camera(args: argparse.Namespace, width: int, height: int) -> PinholeCamera:
    """The intrinsics of the options, or the thesis' Kinect (scaled to the image) without ``--fx``."""
    if args.fx is None:
        cam = kinect_thesis_camera()
        if (cam.width, cam.height) != (width, height):
            cam = cam.scaled(width / cam.width)
        return cam
    fy = args.fy if args.fy is not None else args.fx
    cx = args.cx if args.cx is not None else (width - 1) / 2.0
    cy = args.cy if args.cy is not None else (height - 1) / 2.0
    return PinholeCamera(width=width, height=height, fx=args.fx, fy=fy, cx=cx, cy=cy)


def _read(path: str, flags: int):
    """``(image or None, why it could not be read)`` of ``cv2.imread(path, flags)``."""
    p = Path(path)
    img = cv2.imread(str(p), flags) if p.is_file() else None
    why = "no such file" if not p.exists() else "not an image OpenCV can read"
    return img, why


@dataclass
class _Inputs:
    """The images of one run: colour (BGR, as OpenCV reads it) and depth (raw units)."""

    bgr: np.ndarray
    raw_depth: np.ndarray


def _read_inputs(args: argparse.Namespace) -> _Inputs:
    """The checked images and options; a ValueError saying what is wrong."""
    bgr, why = _read(args.image, cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"cannot read image {args.image!r}: {why}")
    raw, why = _read(args.depth, cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise ValueError(f"cannot read depth image {args.depth!r}: {why}")
    if raw.ndim != 2 or raw.shape != bgr.shape[:2]:
        raise ValueError(f"--depth: expected a one-channel image of {bgr.shape[1]}x{bgr.shape[0]} px, got shape {raw.shape}")
    for name in ("depth_scale_m", "exposure_s"):
        if not getattr(args, name) > 0:
            raise ValueError(f"--{name.replace('_', '-')}: expected a value > 0, got {getattr(args, name)!r}")
    if not 0.0 <= args.depth_fraction <= 1.0:
        raise ValueError(f"--depth-fraction: expected a value in [0, 1], got {args.depth_fraction!r}")
    return _Inputs(bgr=bgr, raw_depth=raw)


def _read_background(args: argparse.Namespace, bgr: np.ndarray) -> np.ndarray | None:
    """The ``--background-image`` as RGB (None without one); a ValueError when it is unusable."""
    if not args.background_image:
        return None
    bg_bgr, why = _read(args.background_image, cv2.IMREAD_COLOR)
    if bg_bgr is None:
        raise ValueError(f"cannot read background image {args.background_image!r}: {why}")
    if bg_bgr.shape != bgr.shape:
        raise ValueError(f"--background-image: expected an image of {bgr.shape[1]}x{bgr.shape[0]} px, got {bg_bgr.shape[1]}x{bg_bgr.shape[0]}")
    return cv2.cvtColor(bg_bgr, cv2.COLOR_BGR2RGB)


def _velocity_data(det, bv) -> dict:
    """The JSON fields of a blur measurement (camera frame, SI; pixels where named)."""
    est = bv.estimate
    return {
        "success": bv.success,
        "reason": bv.reason,
        "center_uv_px": det.blob.center_uv.tolist(),
        "area_mm2": det.blob.area_mm2,
        "p_cam_m": bv.p_cam.tolist(),
        "v_cam_mps": [None if not math.isfinite(x) else x for x in bv.v_cam.tolist()],
        "speed_mps": bv.speed_mps,
        "speed_small_angle_mps": bv.speed_small_angle_mps,
        "speed_lin_mps": bv.speed_lin_mps,
        "theta_rad": bv.theta_rad,
        "blurred": est.blurred,
        "direction_uv": est.direction_uv.tolist(),
        "direction_sign_known": est.sign_known,
        "blur_length_px": est.K_px,
        "D_px": est.D_px,
        "regime": est.regime,
    }


def _velocity_table(det, bv) -> Table:
    """The measured position, velocity and blur parameters, with the thesis' equation numbers."""
    est = bv.estimate
    table = Table(title="Velocity from motion blur (papers/004)")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    table.add_row("object centre (u, v)", f"{det.blob.center_uv[0]:.1f}, {det.blob.center_uv[1]:.1f}", "px")
    table.add_row("blob area at its depth", f"{det.blob.area_mm2:.0f}", "mm^2")
    table.add_row("position (x, y, z), camera", ", ".join(f"{x:.3f}" for x in bv.p_cam), "m")
    table.add_row("velocity (vx, vy, vz=0), camera", ", ".join(f"{x:.3f}" for x in bv.v_cam), "m/s")
    table.add_row("speed, eq. 17 / eq. 21 / eq. 22", f"{bv.speed_mps:.3f} / {bv.speed_small_angle_mps:.3f} / {bv.speed_lin_mps:.3f}", "m/s")
    table.add_row("theta (eqs. 14-15)", f"{math.degrees(bv.theta_rad):.2f}", "deg")
    table.add_row("blur length K / D (eq. 13)", f"{est.K_px:.2f} / {est.D_px:.2f}", "px")
    table.add_row("regime", est.regime or "-", "-")
    table.add_row("direction sign", "known" if est.sign_known else "undetermined (one frame)", "-")
    return table


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip blur-velocity``; returns the exit status."""
    out = Console()
    err = Console(stderr=True, soft_wrap=True)
    inputs = _read_inputs(args)
    bgr = inputs.bgr
    depth = inputs.raw_depth.astype(np.float64) * args.depth_scale_m
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    cam = _camera(args, bgr.shape[1], bgr.shape[0])
    det = detect_depth_blob(
        depth, cam, background_m=args.background_m, margin_m=args.margin_m, min_depth_m=args.min_depth_m,
        max_depth_m=args.max_depth_m, area_range_mm2=tuple(args.area_mm2),
    )
    data: dict = {"image": args.image, "depth": args.depth, "detected": det.success, "reason": det.reason}
    if not det.success:
        if args.json:
            Path(args.json).write_text(json.dumps(data, indent=2))
        err.print(f"[red]object not found:[/red] {det.reason}")
        return 1
    cfg = BlurConfig(depth_exposure_fraction=args.depth_fraction, theta_mode=args.theta)
    bg_rgb = _read_background(args, bgr)
    bv = blur_velocity(rgb, depth, det.blob, cam, args.exposure_s, cfg, rng=np.random.default_rng(args.seed), background_rgb=bg_rgb)
    data.update(_velocity_data(det, bv))
    data = json.loads(json.dumps(data, default=float).replace("NaN", "null"))
    if args.json:
        Path(args.json).write_text(json.dumps(data, indent=2))
    if not bv.success:
        err.print(f"[red]blur not measured:[/red] {bv.reason}")
        return 1
    out.print(_velocity_table(det, bv))
    if args.json:
        out.print(f"wrote {args.json}")
    return 0
