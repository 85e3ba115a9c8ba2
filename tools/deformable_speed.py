"""Speed and accuracy of the FEM deformable tracker on one CPU core (issue 14, step 3).

    python tools/deformable_speed.py --seed 0 --json docs/results/issue14_speed.json

The truth is a finely meshed dough disc (25 cm x 1.5 cm, TetGen) whose far edge is lifted 30 mm
while the whole slides 4.5 mm a frame (:func:`vismanip.estimation.deformable_synthetic.flap_lift_sequence`,
the FEM's static equilibrium each frame), rendered by a noiseless 640 x 480 RGB-D camera
(``--depth-noise-m`` adds Gaussian depth noise, seeded by ``--seed``). Trackers with coarser
meshes of the same disc (a different TetGen mesh each, so the tracker's model is not the
truth's) track it from its rest shape: segmentation (:class:`vismanip.vision.deformable_segmentation.DoughSegmenter`),
visibility, ICP (Open3D), correspondences, FEM solve (:class:`vismanip.estimation.deformable_tracker.FemTracker`).

The process is pinned to one core (``os.sched_setaffinity``) and every thread pool (OpenMP,
BLAS, Numba, Open3D) is set to one thread before the imports. Printed per mesh size: the median
time of each stage and of the whole loop over the frames after the first (the first compiles
and warms caches), in CPU time of the thread (``time.thread_time``: what the loop costs the
core, whatever else runs on the machine) and the loop's wall-clock time, frames per second
(1 / median loop time) of each, and the median error, true surface
point (the truth's surface nodes) to tracked surface, over the visible and the occluded ones and
over all frames. The JSON has the command, seed, commit and every number printed. ``--table``
prints the README's table from the committed JSON instead.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import json
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

# (sections, max tetrahedron volume m^3) of the trackers' disc meshes, coarse to fine
MESH_SIZES = {"xs": (20, 2e-6), "s": (24, 1e-6), "m": (32, 4e-7), "l": (40, 2.2e-7)}
TRUTH_MESH = (48, 1.5e-7)


RESULT = Path(__file__).resolve().parents[1] / "docs" / "results" / "issue14_speed.json"


def table() -> None:
    """The README's table from docs/results/issue14_speed.json: stage times and fps per mesh."""
    d = json.loads(RESULT.read_text())
    load = d["machine"].get("load_average_1_5_15_min_at_start", [float("nan")])[0]
    print(f"| segmentation | tetrahedra | segmentation | visibility | ICP | correspondences | forces | FEM solve | "
          f"whole loop ms (CPU) | fps (CPU) | fps (wall) | visible mm | occluded mm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in d["meshes"]:
        st = r["median_stage_cpu_ms"]
        print(f"| {r.get('segmentation', 'full')} | {r['n_tets']} | " + " | ".join(f"{st[k]:.1f}" for k in (
            "segmentation", "visibility", "icp", "correspondences", "forces", "fem_solve")) +
            f" | {r['median_total_cpu_ms']:.1f} | {r['fps_cpu']:.0f} | {r['fps_wall']:.0f} | "
            f"{r['median_visible_error_m'] * 1e3:.2f} | {r['median_occluded_error_m'] * 1e3:.2f} |")
    print(f"\n`{d['command']}` (seed {d['seed']}, commit {d['commit'][:7]}; one core of {d['machine'].get('cores', '?')}, "
          f"load average {load:.1f} at the start)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--sizes", default="xs,s,m,l", help=f"mesh sizes among {list(MESH_SIZES)}")
    ap.add_argument("--iterations", type=int, default=None, help="non-rigid iterations per frame (default: the tracker's)")
    ap.add_argument("--cg-iterations", type=int, default=None)
    ap.add_argument("--segmentation", default="full",
                    help="segmentation modes to time, comma-separated among full, strip (each mesh runs once per mode)")
    ap.add_argument("--depth-noise-m", type=float, default=0.0)
    ap.add_argument("--core", type=int, default=0, help="the CPU core to pin to")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--table", action="store_true", help="print the README's table from docs/results and stop")
    args = ap.parse_args(argv)
    if args.table:
        table()
        return 0
    os.sched_setaffinity(0, {args.core})
    load_start = os.getloadavg()

    import dataclasses

    from vismanip.commands._common import git_commit
    from vismanip.estimation.deformable_synthetic import default_camera, flap_lift_sequence, render_rgbd
    from vismanip.estimation.deformable_tracker import STAGES, FemTracker, FemTrackerConfig, surface_distances
    from vismanip.estimation.mesh_visibility import visible_nodes
    from vismanip.estimation.tet_mesh import disc_tet_mesh
    from vismanip.vision.deformable_segmentation import DoughSegmenter, DoughSegmenterConfig
    from vismanip.vision.pointcloud._open3d import _o3d
    from vismanip.vision.pointcloud.deformable import icp_rigid_stage

    _o3d().utility.set_verbosity_level(_o3d().utility.VerbosityLevel.Error)
    rng = np.random.default_rng(args.seed)
    camera, T_world_cam = default_camera(640, 480, fovy_deg=45.0, eye_m=(0.0, -0.35, 0.55))
    t0 = time.perf_counter()
    truth_mesh = disc_tet_mesh(sections=TRUTH_MESH[0], max_volume_m3=TRUTH_MESH[1])
    seq = flap_lift_sequence(truth_mesh, n_frames=args.frames, lift_m=0.03, rigid_step_m=(0.004, 0.002, 0.0),
                             camera=(camera, T_world_cam))
    frames = []
    for x in seq.x_true:
        fr = render_rgbd(x, truth_mesh.faces, camera, T_world_cam)
        if args.depth_noise_m > 0:
            noisy = fr.depth_m + rng.normal(scale=args.depth_noise_m, size=fr.depth_m.shape)
            fr = dataclasses.replace(fr, depth_m=noisy)
        frames.append(fr)
    s_true = truth_mesh.surface_nodes
    vis_true = [visible_nodes(x, truth_mesh.faces, T_world_cam, camera)[s_true] for x in seq.x_true]
    print(f"truth: {truth_mesh.n_tets} tetrahedra, {args.frames} frames ({seq.description}), built in "
          f"{time.perf_counter() - t0:.1f} s")

    base = FemTrackerConfig()
    over = {}
    if args.iterations is not None:
        over["iterations"] = args.iterations
    if args.cg_iterations is not None:
        over["cg_iterations"] = args.cg_iterations
    config = dataclasses.replace(base, **over)
    rows = []
    stages = ("segmentation",) + STAGES
    header = f"{'seg':>5} {'mesh':>4} {'tets':>6} {'nodes':>6} " + " ".join(f"{s[:8]:>8}" for s in stages) + \
        f" {'total':>7} {'fps':>6} {'wall':>7} {'fps':>6} {'vis mm':>7} {'occ mm':>7}"
    print(header)
    modes = args.segmentation.split(",")
    if not set(modes) <= {"full", "strip"}:
        raise SystemExit(f"--segmentation: expected full and/or strip, got {args.segmentation!r}")
    for mode, name in [(m, n) for m in modes for n in args.sizes.split(",")]:
        sections, vmax = MESH_SIZES[name]
        mesh = disc_tet_mesh(sections=sections, max_volume_m3=vmax)
        tracker = FemTracker(mesh, config, rigid_stage=icp_rigid_stage(), clock=time.thread_time)
        segmenter = DoughSegmenter(DoughSegmenterConfig(mode=mode, stride=4))
        times, err_vis, err_occ = [], [], []
        for k, fr in enumerate(frames):
            w_a, t_a = time.perf_counter(), time.thread_time()
            seg = segmenter.segment(fr.rgb, fr.depth_m, camera, T_world_cam)
            t_b = time.thread_time()
            step = tracker.track(seg.cloud_world, camera, T_world_cam, fr.depth_m)
            w_c, t_c = time.perf_counter(), time.thread_time()
            if not (seg.success and step.success):
                raise RuntimeError(f"frame {k}: {seg.reason or step.reason}")
            if k > 0:
                times.append({"segmentation": t_b - t_a, **step.timings_s, "total": t_c - t_a, "wall": w_c - w_a})
            d = surface_distances(seq.x_true[k][s_true], step.x, mesh.faces)
            err_vis.append(float(np.median(d[vis_true[k]])))
            err_occ.append(float(np.median(d[~vis_true[k]])))
        med = {s: float(np.median([t[s] for t in times])) for s in stages + ("total", "wall")}
        row = {"segmentation": mode, "mesh": name, "n_tets": mesh.n_tets, "n_nodes": mesh.n_nodes, "n_surface_nodes": int(len(mesh.surface_nodes)),
               "median_stage_cpu_ms": {s: med[s] * 1e3 for s in stages}, "median_total_cpu_ms": med["total"] * 1e3,
               "fps_cpu": 1.0 / med["total"], "median_total_wall_ms": med["wall"] * 1e3, "fps_wall": 1.0 / med["wall"],
               "median_visible_error_m": float(np.median(err_vis)),
               "median_occluded_error_m": float(np.median(err_occ)), "max_frame_visible_error_m": float(np.max(err_vis)),
               "per_frame_visible_error_m": err_vis, "per_frame_occluded_error_m": err_occ}
        rows.append(row)
        print(f"{mode:>5} {name:>4} {mesh.n_tets:>6} {mesh.n_nodes:>6} " + " ".join(f"{med[s] * 1e3:8.2f}" for s in stages) +
              f" {med['total'] * 1e3:7.2f} {1 / med['total']:6.1f} {med['wall'] * 1e3:7.2f} {1 / med['wall']:6.1f} "
              f"{row['median_visible_error_m'] * 1e3:7.2f} "
              f"{row['median_occluded_error_m'] * 1e3:7.2f}")
    print(f"load average (1, 5, 15 min) at the start {load_start}, at the end {os.getloadavg()} on {os.cpu_count()} cores")
    print("times: ms per frame, median over frames 1..N-1: each stage and 'total' in CPU time of the one thread "
          "(time.thread_time), 'wall' the same loop's wall-clock time (inflated when other processes share the core); "
          "fps = 1 / median time; errors: true surface node to tracked surface, median over nodes, then frames")
    if args.json:
        out = {"command": "python tools/deformable_speed.py " + shlex.join(sys.argv[1:] if argv is None else argv),
               "seed": args.seed, "commit": git_commit(short=False), "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "machine": {"cpu": platform.processor() or platform.machine(), "pinned_core": args.core, "threads": 1,
                           "cores": os.cpu_count(), "load_average_1_5_15_min_at_start": list(load_start),
                           "load_average_1_5_15_min_at_end": list(os.getloadavg())},
               "truth": {"n_tets": truth_mesh.n_tets, "description": seq.description, "frames": args.frames,
                         "camera": {"width": camera.width, "height": camera.height, "fovy_deg": 45.0},
                         "depth_noise_m": args.depth_noise_m},
               "tracker": {k: (dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v)
                           for k, v in dataclasses.asdict(config).items()},
               "segmentation_modes": modes, "meshes": rows}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
