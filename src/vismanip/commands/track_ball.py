"""``vismanip track-ball``: detect a thrown ball in a recorded video and estimate its throw
(issue 19: the lab's ball detector and throw estimator on a real camera's frames).

Example::

    vismanip track-ball throw.avi --camera cam.json --json track.json --rays-csv rays.csv
    vismanip estimate-throw rays.csv          # the same fit, from the rays alone

Every frame of ``VIDEO`` (:class:`vismanip.camera.video.VideoCameraSource`: any file OpenCV
decodes) goes through the lab's ball detector (:class:`vismanip.vision.ball_detector.BallDetector`:
HLS colour cluster of a tennis ball, whole-image search until the first detection, then the
dynamic window), in time order. A frame without the ball is an expected outcome: its row says
why (``reason``).

``CALIB.json`` is what ``vismanip calibrate --json`` writes (intrinsics, distortion, image
size). When it also holds ``"T_world_cam"`` (the fixed camera's optical-frame pose in the world,
a 4x4 list of rows, m; see :mod:`vismanip.camera.video`), each detection becomes a world ray
(camera centre, direction) and the throw is estimated by exactly the code of
``vismanip estimate-throw`` (its two models, drag-free and drag, with ``--fit-drag`` /
``--drag-k`` / ``--gravity``), on the rays as ``--rays-csv`` writes them, so that
``vismanip estimate-throw RAYS.csv`` gives the same numbers. Without ``T_world_cam`` only the
detections are written, and the command says that the throw needs the camera's extrinsics.

The JSON (``--json``) holds the video's and camera's description, one row per frame (``index``,
``t_s``, ``found``, ``u``, ``v``, ``radius_px``, ``reason``) and, under ``"throw"``, the JSON of
``estimate-throw`` (``null`` with ``throw_reason`` when there is none). Times are
``t0 + index / rate`` s (the container's frame rate unless ``--rate-hz``). Exit status: 0 when the
video was read (and, with extrinsics, both fits succeeded), 1 when a throw could not be
estimated (fewer than 3 detections or a failed fit), 2 for bad arguments or unreadable files.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from collections import Counter
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from ..camera.video import T_WORLD_CAM_KEY, VideoCameraSource
from ..estimation.observation_csv import RAY_COLUMNS
from ..estimation.observations import RayObservations
from ..vision.ball_detector import BallDetection, BallDetector, BallDetectorConfig
from . import estimate_throw
from ._text import finish_help

NAME = "track-ball"
HELP = "detect a thrown ball in a video (calibrated camera) and estimate its throw as estimate-throw does"

# the lab's tennis ball (scenario `standard`: 67 mm)
DEFAULT_BALL_RADIUS_M = 0.0335
MIN_RAYS = 3

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip track-ball`` to ``parser``."""
    parser.add_argument("video", metavar="VIDEO", help="the video file (any format OpenCV decodes, e.g. .avi, .mp4, .mkv)")
    parser.add_argument(
        "--camera", required=True, metavar="CALIB.json",
        help="the camera: the JSON of `vismanip calibrate --json` (fx, fy, cx, cy in px, distortion, image size in px), "
        f"optionally with {T_WORLD_CAM_KEY!r}: the 4x4 optical-frame pose in the world (m) that the throw needs",
    )
    parser.add_argument("--json", metavar="OUT", required=True, help="write the detections per frame and the throw as JSON to OUT")
    parser.add_argument(
        "--rays-csv", metavar="PATH", default=None,
        help="write the detections' world rays (t_s in s; cx,cy,cz camera centre in m; dx,dy,dz direction) in the CSV "
        "format of `vismanip estimate-throw` (needs T_world_cam)",
    )
    estimate_throw.add_fit_options(parser)
    parser.add_argument(
        "--ball-radius-m", type=float, default=DEFAULT_BALL_RADIUS_M, metavar="R",
        help=f"the ball's radius, m: the detector's range estimate R / sin(alpha) (not used by the ray fit; default "
        f"{DEFAULT_BALL_RADIUS_M}: a tennis ball)",
    )
    parser.add_argument(
        "--rate-hz", type=float, default=None, metavar="F",
        help="the video's frame rate, Hz (frames per second of capture), overriding the container's (often wrong for "
        "slow-motion or re-encoded clips); default: the container's",
    )
    parser.add_argument("--t0-s", type=float, default=0.0, metavar="T", help="time of the video's first frame, s (default 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (no unit)")
    finish_help(parser, __doc__)


def _check_args(args: argparse.Namespace) -> None:
    estimate_throw.check_fit_options(args)
    if not (math.isfinite(args.ball_radius_m) and args.ball_radius_m > 0):
        raise ValueError(f"--ball-radius-m: expected a radius > 0 (m), got {args.ball_radius_m!r}")
    if args.rate_hz is not None and not (math.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise ValueError(f"--rate-hz: expected a frame rate > 0 (Hz), got {args.rate_hz!r}")
    if not math.isfinite(args.t0_s):
        raise ValueError(f"--t0-s: expected a finite time (s), got {args.t0_s!r}")


def _row(index: int, t_s: float, det: BallDetection) -> dict:
    found = bool(det.found)
    return {
        "index": index,
        "t_s": t_s,
        "found": found,
        "u": float(det.uv[0]) if found else None,
        "v": float(det.uv[1]) if found else None,
        "radius_px": float(det.radius_px) if found and math.isfinite(det.radius_px) else None,
        "reason": det.reason,
    }


def detect_frames(src: VideoCameraSource, detector: BallDetector, progress: bool = True) -> list[dict]:
    """Run ``detector`` on every frame of ``src`` in order; one row per frame (module doc)."""
    rows = []
    columns = (TextColumn("[progress.description]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True, disable=not progress) as bar:
        task = bar.add_task("detecting the ball", total=src.frame_count)
        for f in src:
            rows.append(_row(f.index, f.t_capture_s, detector.detect(f.rgb, f.t_capture_s)))
            bar.advance(task)
    return rows


def rays_of(rows: list[dict], src: VideoCameraSource) -> RayObservations:
    """World rays of the found detections (needs ``src.T_world_cam``), as the CSV holds them:
    times, camera centres and unit directions only (no per-frame camera rotation, no noise), so
    that fitting them and fitting the CSV they write are the same computation."""
    hits = [r for r in rows if r["found"]]
    t = np.array([r["t_s"] for r in hits], dtype=float)
    uv = np.array([[r["u"], r["v"]] for r in hits], dtype=float).reshape(-1, 2)
    full = RayObservations.from_pixels(t, uv, src.camera, src.T_world_cam)
    return RayObservations(t_s=full.t_s, origins=full.origins, directions=full.directions)


def write_rays_csv(path: str | Path, obs: RayObservations) -> Path:
    """Write rays in the CSV of ``estimate-throw`` (:mod:`vismanip.estimation.observation_csv`),
    every value as the shortest decimal that reads back to the same float."""
    path = Path(path)
    lines = [",".join(RAY_COLUMNS)]
    for t, c, d in zip(obs.t_s, obs.origins, obs.directions, strict=True):
        lines.append(",".join(repr(float(v)) for v in (t, *c, *d)))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _detection_table(name: str, rows: list[dict], src: VideoCameraSource) -> Table:
    found = sum(r["found"] for r in rows)
    table = Table(title=f"Ball detections in {name}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    table.add_row("frames read", str(len(rows)), "-")
    table.add_row("frames dropped (undecodable)", str(src.frames_dropped), "-")
    table.add_row("ball found", f"{found} ({100.0 * found / max(1, len(rows)):.0f} %)", "-")
    table.add_row("frame rate", f"{src.rate_hz:.3f}" if src.rate_hz else "-", "Hz")
    if found:
        first = next(r for r in rows if r["found"])
        last = next(r for r in reversed(rows) if r["found"])
        table.add_row("first / last detection", f"{first['t_s']:.4f} / {last['t_s']:.4f}", "s")
    # lost frames grouped by the first clause of their reason
    lost = Counter(r["reason"].split(" (")[0] for r in rows if not r["found"])
    for reason, n in lost.most_common(5):
        table.add_row(f"not found: {reason}", str(n), "frames")
    return table


def _header(args: argparse.Namespace, src: VideoCameraSource, rows: list[dict]) -> dict:
    cam = src.camera
    return {
        "video": str(args.video),
        "camera_file": str(args.camera),
        "image_size_px": [cam.width, cam.height],
        "container_fps": src.container_fps,
        "rate_hz": src.rate_hz,
        "t0_s": float(args.t0_s),
        "ball_radius_m": float(args.ball_radius_m),
        "n_frames": len(rows),
        "frames_dropped": src.frames_dropped,
        "n_found": sum(r["found"] for r in rows),
        "has_T_world_cam": src.T_world_cam is not None,
    }


def _throw(args, src, rows, out: Console, err: Console) -> tuple[dict | None, str, int]:
    """The throw's JSON (estimate-throw's), the reason when there is none, the exit status."""
    if src.T_world_cam is None:
        why = (f"the camera file has no {T_WORLD_CAM_KEY!r} (the fixed camera's pose in the world): detections only; "
               "the throw needs the camera's extrinsics")
        if args.rays_csv:
            why += "; no rays written"
        err.print(f"[yellow]note:[/yellow] {why}")
        return None, why, 0
    obs = rays_of(rows, src)
    if len(obs) < MIN_RAYS:
        why = f"the ball was found in {len(obs)} frame(s); a throw needs at least {MIN_RAYS}"
        err.print(f"[red]no throw:[/red] {why}")
        return None, why, 1
    if args.rays_csv:
        write_rays_csv(args.rays_csv, obs)
    fits = estimate_throw.fit_throw(obs, args)
    label = str(args.rays_csv) if args.rays_csv else f"{args.video} (rays)"
    out.print(estimate_throw.fits_table(obs, fits, args, [], Path(args.video).name))
    for note in estimate_throw.fit_notes(fits):
        err.print(f"[yellow]note:[/yellow] {note}")
    if args.rays_csv:
        out.print(f"wrote {args.rays_csv}")
    failed = [name for name, est in fits.items() if not est.success]
    for name in failed:
        err.print(f"[red]fit {name} failed:[/red] {fits[name].reason}")
    why = "; ".join(f"fit {name} failed: {fits[name].reason}" for name in failed)
    return estimate_throw.fits_dict(obs, fits, args, [], label), why, 1 if failed else 0


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip track-ball``; returns the exit status."""
    out = Console()
    err = Console(stderr=True, soft_wrap=True)
    _check_args(args)  # bad arguments or files: ValueError, which vismanip prints as its error
    src = VideoCameraSource(args.video, args.camera, rate_hz=args.rate_hz, t0_s=args.t0_s)
    with src:
        detector = BallDetector(src.camera, BallDetectorConfig(ball_radius_m=float(args.ball_radius_m)))
        rows = detect_frames(src, detector, progress=not args.no_progress)
    out.print(_detection_table(Path(args.video).name, rows, src))
    data = _header(args, src, rows)
    data["detections"] = rows
    throw, why, status = _throw(args, src, rows, out, err)
    data["throw"], data["throw_reason"] = throw, why
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(data, indent=2))
    out.print(f"wrote {args.json}")
    return status
