"""``vismanip ball-detector-bench``: accuracy, shading bias and speed of the ball detector.

Example::

    vismanip ball-detector-bench --distances 1,2,3 --json detector.json

On frames rendered by the lab (a fixed 640x480 camera, 60 deg vertical FOV, looking
horizontally at the lab's tennis ball in front of the sky, Gaussian pixel noise added) it
prints, per distance:

- the centroid error (px) against the projection of the ball's centre, for the detector's
  cone fit (:func:`vismanip.vision.ball_detector.detect_ball`), the same without the sub-pixel
  edge refinement, the moments of its HLS-cluster mask, and a plain HSV threshold with
  brightness floors V >= 60 and V >= 140 (:func:`vismanip.vision.color_markers.detect_color_blob`);
- the apparent-radius error (px) of the cone fit;
- the vertical bias of each method as a fraction of the radius on a ball seen from below (its
  shaded underside toward the camera), which is where a brightness threshold loses pixels;
- the CPU time per frame (median, ms) of the whole-image search and of the windowed search,
  beside HLS thresholding plus moments alone on the full frame and on a 64x64 window.

Exit status 0, or 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from ..robot.models import get_robot
from ..sim.camera import intrinsics_of
from ..sim.config import CameraConfig, RobotConfig
from ..sim.scene import SceneParts
from ..sim.world import World
from ..spatial import inv_T, transform_points
from ..vision.ball_detector import BallDetectorConfig, _window, cluster_mask, detect_ball
from ..vision.color_markers import BlobConfig, HSVRange, detect_color_blob
from ._common import args_for_json, write_json
from ._text import finish_help

NAME = "ball-detector-bench"
HELP = "accuracy, shading bias and speed of the HLS ball detector on frames rendered by the lab"

R_BALL = 0.0335
BALL_RGB = (216, 242, 38)
METHODS = ("cone-fit", "cone-fit (no sub-px edges)", "cluster moments", "plain HSV V>=60", "plain HSV V>=140")


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip ball-detector-bench`` to ``parser``."""
    parser.add_argument("--distances", default="1,2,3", metavar="M,M,...", help="ball distances from the camera, m (comma-separated; default 1,2,3)")
    parser.add_argument("--positions", type=int, default=5, metavar="N", help="ball positions per axis of the image grid (count; default 5: 25 frames per distance)")
    parser.add_argument("--noise", type=float, default=2.0, metavar="GREY", help="Gaussian pixel noise, grey levels 0-255 (default 2)")
    parser.add_argument("--repeats", type=int, default=200, metavar="N", help="timing repetitions per measurement (count; default 200)")
    parser.add_argument("--seed", type=int, default=0, metavar="SEED", help="random seed of the noise and jitter (integer)")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the numbers as JSON to PATH")
    finish_help(parser, __doc__)


def _noisy(rgb: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    """``rgb`` with Gaussian pixel noise of ``sigma`` grey levels, rounded and clipped to uint8."""
    if sigma <= 0:
        return rgb
    return np.clip(np.rint(rgb + rng.normal(0.0, sigma, rgb.shape)), 0, 255).astype(np.uint8)


def _methods(rgb: np.ndarray, cam) -> tuple[dict[str, np.ndarray], object]:
    """The centroid (px) of every method in ``METHODS`` and the cone fit's detection."""
    full = detect_ball(rgb, cam)
    nosub = detect_ball(rgb, cam, BallDetectorConfig(subpixel_edges=False))
    out = {"cone-fit": full.uv, "cone-fit (no sub-px edges)": nosub.uv, "cluster moments": full.uv_moments}
    for vmin in (60, 140):
        b = detect_color_blob(rgb, HSVRange.around_rgb(BALL_RGB, v_min=vmin), BlobConfig(weighted=False))
        out[f"plain HSV V>={vmin}"] = b.uv
    return out, full


def _cpu_ms(f, repeats: int) -> float:
    """Median CPU time of one call of ``f`` (ms), over ``repeats`` samples of 5 calls, after a warm-up call."""
    f()
    samples = []
    for _ in range(repeats):
        c0 = time.process_time()
        for _ in range(5):
            f()
        samples.append((time.process_time() - c0) / 5 * 1e3)
    return float(np.median(samples))


def _checked_distances(args: argparse.Namespace) -> list[float]:
    """The ``--distances`` (m) once all the arguments are checked; a ValueError naming the
    option that is wrong."""
    try:
        distances = [float(x) for x in str(args.distances).split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--distances: expected comma-separated distances in m, got {args.distances!r}")
    if not distances or any(not 0.3 <= d <= 10.0 for d in distances):
        raise ValueError(f"--distances: expected distances in [0.3, 10] m, got {args.distances!r}")
    if args.positions < 1 or args.repeats < 1 or args.noise < 0:
        raise ValueError(f"expected --positions >= 1, --repeats >= 1, --noise >= 0, got {args.positions}, {args.repeats}, {args.noise}")
    return distances


# the camera of the accuracy frames (looking horizontally at the ball) and the one below the ball
FIX_CAMERA = CameraConfig(name="fix", mount="world", position_m=(4.0, 0.0, 1.2), look_at_m=(0.0, 0.0, 1.2))
UP_CAMERA = CameraConfig(name="up", mount="world", position_m=(2.4, 0.0, 0.8), look_at_m=(1.0, 0.0, 2.2))
# the ball's offsets (y, z) from (1, 0, 2.2) m in the view from below, m
SHADING_OFFSETS_M = [(0.0, 0.0), (0.12, 0.05), (-0.1, -0.08), (0.05, 0.1), (-0.06, 0.04), (0.1, -0.1)]


def _lab_world() -> World:
    """The lab with the two cameras, the arm parked out of view (4 m to the side)."""
    return World(SceneParts(robot=get_robot("panda"), robot_config=RobotConfig(tool="none", base_position_m=(0.0, 4.0, 0.0)),
                            cameras=(FIX_CAMERA, UP_CAMERA)))


def _render_ball(world: World, camera_name: str, p: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    """The noisy 640x480 frame of camera ``camera_name`` with the ball at ``p`` (world, m)."""
    world.reset(None, p, np.zeros(3))
    return _noisy(world.renderer.render(world.data, camera_name, 640, 480)[0], rng, noise)


def _true_ball(T_world_cam: np.ndarray, cam, p: np.ndarray) -> tuple[np.ndarray, float]:
    """The projection (px) of the ball centre at ``p`` (world, m) and its apparent radius (px)."""
    p_cam = transform_points(inv_T(T_world_cam), p)
    uv_t = cam.project(p_cam)
    r_t = cam.fx * math.tan(math.asin(R_BALL / np.linalg.norm(p_cam)))
    return uv_t, r_t


@dataclass
class _Accuracy:
    """The accuracy rows per distance and the last frame with a detection (for the timing)."""

    rows: dict = field(default_factory=dict)
    last_rgb: np.ndarray | None = None
    last_detection: object = None


def _accuracy(world: World, cam, distances: list[float], grid: np.ndarray, rng: np.random.Generator,
              noise: float) -> _Accuracy:
    """Centroid and radius errors of every method on the image grid, per distance."""
    acc = _Accuracy()
    T = world.scene.T_world_cams["fix"]
    for d in distances:
        errs = {m: [] for m in METHODS}
        r_err = []
        misses = 0
        for gx in grid:
            for gy in grid:
                # up to 0.3 d sideways and 0.22 d up/down: about +-125 px and +-90 px in the image
                p = np.array([4.0 - d, 0.3 * d * gx, 1.2 + 0.22 * d * gy]) + rng.uniform(-0.005, 0.005, 3)
                rgb = _render_ball(world, "fix", p, rng, noise)
                uv_t, r_t = _true_ball(T, cam, p)
                uvs, res = _methods(rgb, cam)
                if not res.found:
                    misses += 1
                    continue
                for m, uv in uvs.items():
                    errs[m].append(float(np.linalg.norm(uv - uv_t)))
                r_err.append(res.radius_px - r_t)
                acc.last_rgb, acc.last_detection = rgb, res
        acc.rows[f"{d:g}"] = {
            "radius_px": float(cam.fx * math.tan(math.asin(R_BALL / d))),
            "frames": int(len(grid) ** 2), "missed": misses,
            "centroid_error_px": {m: {"mean": float(np.mean(v)), "max": float(np.max(v))} for m, v in errs.items() if v},
            "radius_error_px": {"mean": float(np.mean(r_err)), "max_abs": float(np.max(np.abs(r_err)))} if r_err else {},
        }
    return acc


def _shading_bias(world: World, rng: np.random.Generator, noise: float) -> dict[str, float]:
    """Mean vertical centroid bias of every method (fraction of the radius), the ball seen from below."""
    Tu, camu = world.scene.T_world_cams["up"], intrinsics_of(UP_CAMERA)
    bias = {m: [] for m in METHODS}
    for dy, dz in SHADING_OFFSETS_M:
        p = np.array([1.0, dy, 2.2 + dz])
        rgb = _render_ball(world, "up", p, rng, noise)
        uv_t, r_t = _true_ball(Tu, camu, p)
        uvs, _ = _methods(rgb, camu)
        for m, uv in uvs.items():
            bias[m].append(float((uv[1] - uv_t[1]) / r_t))
    return {m: float(np.mean(v)) for m, v in bias.items()}


def _timing(rgb: np.ndarray, res, cam, repeats: int) -> dict[str, float]:
    """CPU time per frame (ms, median; this process) of the searches and of thresholding alone."""
    win = _window(res.uv, max(12.0, 2.5 * res.radius_px), 640, 480)
    cl = BallDetectorConfig().cluster
    sub = np.ascontiguousarray(rgb[int(res.uv[1]) - 32 : int(res.uv[1]) + 32, int(res.uv[0]) - 32 : int(res.uv[0]) + 32])
    return {
        "full-image search": _cpu_ms(lambda: detect_ball(rgb, cam), repeats),
        f"windowed search ({win[2] - win[0]}x{win[3] - win[1]} px)": _cpu_ms(
            lambda: detect_ball(rgb, cam, window=win, prediction_uv=res.uv), repeats),
        "no ball, full image": _cpu_ms(lambda: detect_ball(np.zeros_like(rgb), cam), repeats),
        "HLS threshold + moments, full frame": _cpu_ms(
            lambda: cv2.moments(cluster_mask(cv2.cvtColor(rgb, cv2.COLOR_RGB2HLS), cl), True), repeats),
        "HLS threshold + moments, 64x64": _cpu_ms(
            lambda: cv2.moments(cluster_mask(cv2.cvtColor(sub, cv2.COLOR_RGB2HLS), cl), True), repeats),
    }


def _print_tables(out: Console, results: dict, noise: float) -> None:
    """The accuracy, shading-bias and timing tables."""
    t = Table(title=f"Centroid error on rendered 640x480 frames (px, mean / max), noise {noise:g}")
    t.add_column("distance (m)")
    t.add_column("r (px)", justify="right")
    for m in METHODS:
        t.add_column(m, justify="right")
    t.add_column("radius err (px, mean / max)", justify="right")
    for d, a in results["accuracy"].items():
        ce = a["centroid_error_px"]
        t.add_row(d, f"{a['radius_px']:.1f}", *[f"{ce[m]['mean']:.3f} / {ce[m]['max']:.3f}" if m in ce else "-" for m in METHODS],
                  f"{a['radius_error_px'].get('mean', float('nan')):+.3f} / {a['radius_error_px'].get('max_abs', float('nan')):.3f}")
    out.print(t)
    tb = Table(title="Vertical centroid bias, ball seen from below (fraction of the radius; negative = upward)")
    for m in METHODS:
        tb.add_column(m, justify="right")
    tb.add_row(*[f"{results['shading_bias'][m]:+.3f}" for m in METHODS])
    out.print(tb)
    if results["timing_ms"]:
        tt = Table(title="CPU time per frame (ms, median)")
        tt.add_column("measurement")
        tt.add_column("ms", justify="right")
        for k, v in results["timing_ms"].items():
            tt.add_row(k, f"{v:.3f}")
        out.print(tt)


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip ball-detector-bench``; returns the exit status."""
    out = Console()
    distances = _checked_distances(args)
    rng = np.random.default_rng(args.seed)
    world = _lab_world()
    cam = intrinsics_of(FIX_CAMERA)
    results: dict = {"accuracy": {}, "shading_bias": {}, "timing_ms": {}}
    try:
        grid = np.linspace(-1.0, 1.0, args.positions) if args.positions > 1 else np.zeros(1)
        acc = _accuracy(world, cam, distances, grid, rng, args.noise)
        results["accuracy"] = acc.rows
        results["shading_bias"] = _shading_bias(world, rng, args.noise)
        if acc.last_rgb is not None:
            results["timing_ms"] = _timing(acc.last_rgb, acc.last_detection, cam, args.repeats)
    finally:
        world.close()
    _print_tables(out, results, args.noise)
    if args.json:
        write_json(args.json, {"args": args_for_json(args), "results": results})
        out.print(f"wrote {args.json}")
    return 0
