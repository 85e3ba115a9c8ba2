"""Render one lab throw as a video from a fixed, calibrated camera and run ``vismanip track-ball``
on it, with the truth known (issue 19).

    MUJOCO_GL=egl python tools/track_ball_demo.py --seed 0 --out /tmp/track_ball_demo

The world is the ``standard`` scenario's (Panda, cup, tennis ball, physics at 1 kHz with drag),
its hand camera replaced by one world camera beside the throw (640x480, 60 deg, 50 Hz: every
frame lands on a physics step, so a frame's video time ``index / 50`` is its true capture time).
One throw is sampled as the catch task samples it; the arm holds its ready posture; frames are
rendered until 20 ms before the nominal arrival (the ball then meets the cup). The frames go to
an FFV1 (lossless) AVI, the camera's intrinsics and optical-frame pose to a JSON in the format
of ``vismanip calibrate --json`` plus ``T_world_cam``. ``track-ball`` then detects the ball and
fits the throw; the script prints the detection count and the errors of ``p0`` and ``v0`` (at the
first detection's time) against the ball's true state, and checks that ``estimate-throw`` on the
rays CSV gives the same fit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np

from vismanip.bench.campaign import build_world
from vismanip.bench.scenario import load_scenario, task_kind
from vismanip.camera.video import camera_json_dict
from vismanip.sim.config import CameraConfig

# beside the throwing lane (launch x in [3, 4] m, arrival near x = 0.55 m), 3.2 m to its side
FIXED_CAMERA = CameraConfig(
    name="fixed", mount="world", width=640, height=480, fovy_deg=60.0, rate_hz=50.0, latency_s=0.0,
    noise_sigma=2.0, position_m=(2.2, -3.2, 1.4), look_at_m=(2.2, 0.0, 1.5),
)


@dataclass(frozen=True)
class RenderedThrow:
    """A rendered throw: the video, the camera file and the truth.

    t_s : (N,) frame times, s (frame k at k / rate_hz).
    p_true, v_true : (N, 3) the ball's true position (m) and velocity (m/s) at each frame, world.
    """

    video: Path
    camera_json: Path
    rate_hz: float
    t_s: np.ndarray
    p_true: np.ndarray
    v_true: np.ndarray
    throw: dict

    def truth_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """True position and velocity at a frame time (s)."""
        k = int(np.argmin(np.abs(self.t_s - t_s)))
        if abs(self.t_s[k] - t_s) > 1e-9:
            raise ValueError(f"t_s: expected a frame time, got {t_s!r}")
        return self.p_true[k], self.v_true[k]


def write_video(path: Path, frames_rgb: list[np.ndarray], rate_hz: float) -> Path:
    """Write RGB frames to a video OpenCV reads back: FFV1 (lossless) when the build has it,
    else MJPG; the first readable one wins."""
    h, w = frames_rgb[0].shape[:2]
    for fourcc in ("FFV1", "MJPG"):
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(rate_hz), (w, h))
        if not writer.isOpened():
            continue
        for rgb in frames_rgb:
            writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        writer.release()
        cap = cv2.VideoCapture(str(path))
        ok = cap.isOpened() and cap.read()[0]
        cap.release()
        if ok:
            return path
    raise RuntimeError(f"{path}: no video codec of this OpenCV build writes a readable file (FFV1, MJPG)")


def render_throw_video(out_dir: str | Path, seed: int = 0, camera: CameraConfig = FIXED_CAMERA) -> RenderedThrow:
    """Render one throw of ``standard`` (module doc) into ``out_dir``: ``throw.avi``, ``camera.json``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario = dataclasses.replace(load_scenario("standard"), cameras=(camera,))
    world = build_world(scenario)
    rng = np.random.default_rng(seed)
    task = task_kind(scenario).sample(scenario, rng)
    world.reset(scenario.robot.q_start, rng=np.random.default_rng(rng.integers(2**63)))
    task.reset(world, np.random.default_rng(rng.integers(2**63)))
    cam = world.cameras[camera.name]
    n_steps = round((task.throw.flight_time_s - 0.02) / world.dt)
    frames, t, p, v = [], [], [], []

    def collect(new) -> None:
        for f in new:
            frames.append(f)
            pb, vb = world.ball_state()
            t.append(f.t_capture_s)
            p.append(pb)
            v.append(vb)

    collect(cam.on_step(0, world.data, world.renderer))
    for _ in range(n_steps):
        world.step()
        collect(cam.on_step(world.step_count, world.data, world.renderer))
    T_world_cam = frames[0].T_world_cam
    world.close()
    video = write_video(out_dir / "throw.avi", [f.rgb for f in frames], camera.rate_hz)
    cam_json = out_dir / "camera.json"
    cam_json.write_text(json.dumps(camera_json_dict(frames[0].camera, T_world_cam), indent=2))
    return RenderedThrow(video, cam_json, camera.rate_hz, np.array(t), np.array(p), np.array(v), task.throw.as_dict())


def compare(rendered: RenderedThrow, track_json: Path, model: str = "drag") -> dict:
    """Errors of track-ball's fit (``model``) against the truth at the fit's t0."""
    data = json.loads(Path(track_json).read_text())
    fit = data["throw"][model]
    p_true, v_true = rendered.truth_at(fit["t0_s"])
    p0, v0 = np.array(fit["p0"]), np.array(fit["v0"])
    return {
        "n_frames": data["n_frames"],
        "n_found": data["n_found"],
        "t0_s": fit["t0_s"],
        "p0_error_m": float(np.linalg.norm(p0 - p_true)),
        "v0_error_mps": float(np.linalg.norm(v0 - v_true)),
        "v0_error_rel": float(np.linalg.norm(v0 - v_true) / np.linalg.norm(v_true)),
        "speed_mps": float(np.linalg.norm(v_true)),
    }


def main(argv: list[str] | None = None) -> int:
    from vismanip.cli import main as vismanip

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0, help="the throw's seed (--seeds: several)")
    ap.add_argument("--seeds", default=None, metavar="S1,S2,...", help="several throws, one folder each under --out")
    ap.add_argument("--out", default="track_ball_demo", help="output folder")
    ap.add_argument("--json", default=None, metavar="PATH", help="write every throw's errors, the command and the commit")
    args = ap.parse_args(argv)
    seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else [args.seed]
    rows, rc = [], 0
    for seed in seeds:
        code, row = _one(vismanip, Path(args.out) / f"seed{seed}" if args.seeds else Path(args.out), seed)
        rc, rows = max(rc, code), rows + [row]
    if args.json:
        from vismanip.commands._common import git_commit

        commit = git_commit(short=False)
        cmd = "MUJOCO_GL=egl python tools/track_ball_demo.py " + " ".join(argv if argv is not None else sys.argv[1:])
        Path(args.json).write_text(json.dumps({"command": cmd, "commit": commit, "throws": rows}, indent=1))
    return rc


def _one(vismanip, out: Path, seed: int) -> tuple[int, dict]:
    """One throw: render, track-ball, estimate-throw on its rays; printed and returned."""
    rendered = render_throw_video(out, seed)
    track, rays, again = out / "track.json", out / "rays.csv", out / "estimate.json"
    rc = vismanip(["track-ball", str(rendered.video), "--camera", str(rendered.camera_json), "--json", str(track),
                   "--rays-csv", str(rays), "--no-progress"])
    rc2 = vismanip(["estimate-throw", str(rays), "--json", str(again)])
    a, b = json.loads(track.read_text())["throw"], json.loads(again.read_text())
    same = max(abs(x - y) for m in ("drag_free", "drag") for k in ("p0", "v0") for x, y in zip(a[m][k], b[m][k], strict=True))
    print(f"seed {seed}: throw {rendered.throw}")
    row = {"seed": seed, "throw": rendered.throw, "track_ball_vs_estimate_throw_max_abs_diff": same}
    for model in ("drag", "drag_free"):
        e = row[model] = compare(rendered, track, model)
        print(f"{model}: found {e['n_found']}/{e['n_frames']} frames; t0 = {e['t0_s']:.3f} s; "
              f"|p0 - true| = {1e3 * e['p0_error_m']:.1f} mm; |v0 - true| = {1e3 * e['v0_error_mps']:.1f} mm/s "
              f"({100 * e['v0_error_rel']:.2f} % of {e['speed_mps']:.2f} m/s)")
    print(f"track-ball vs estimate-throw on rays.csv: max |difference| of p0, v0 = {same:.3g}")
    return max(rc, rc2), row


if __name__ == "__main__":
    sys.exit(main())
