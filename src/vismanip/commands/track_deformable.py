"""``vismanip track-deformable``: track the lab's dough through a recorded RGB-D sequence (issue 14).

Example::

    vismanip track-deformable --sequence dough-push --seed 0 --tracker fem --json push.json --video push.mp4

The sequence (:func:`vismanip.sim.deformable_scene.record_sequence`: a MuJoCo flex disc pressed
and pushed by a finger, 640 x 480 RGB-D at 30 Hz with the lab's depth noise, the flex's true
nodes at every frame) is simulated and rendered first; then every frame goes through the
segmentation (:class:`vismanip.vision.deformable_segmentation.DoughSegmenter`) and the tracker:

- ``fem``: :class:`vismanip.estimation.deformable_tracker.FemTracker` (lecture 000, slides
  36-40/54; Petit, Lippiello & Siciliano): visibility, ICP (Open3D), nearest-neighbour springs,
  co-rotational FEM by implicit Euler + CG;
- ``rigid``: ICP only (:class:`vismanip.estimation.deformable_baselines.RigidTracker`);
- ``cpd``: coherent point drift (pycpd; :class:`vismanip.estimation.deformable_baselines.CpdTracker`).

All three start from the object's rest shape (a mesh of their own, ``--mesh``, not the
simulator's: TetGen for the disc, a finer structured grid for the block). The error of a frame is the issue's: the distance from each true surface node (the
flex's boundary vertices) to the tracked surface, its median over the nodes the camera sees
(``visible``: in front, not hidden by the dough itself or the finger) and over the others
(``occluded``), and over the nodes that moved by more than 2 mm (the dent, where the deformation
is), visible and hidden. Printed: the medians over frames and the median tracker time per frame
(segmentation included); the JSON has them, each frame's, the sequence's script, the command,
seed and commit. Exit status 0 when every frame was tracked, 1 otherwise, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

from ._text import finish_help

NAME = "track-deformable"
HELP = "track the lab's dough through a simulated RGB-D sequence (FEM tracker, CPD or rigid ICP) and score it"

# (sections, max tetrahedron volume m^3) of the tracker's disc mesh (tools/deformable_speed.py's sizes)
MESH_SIZES = {"xs": (20, 2e-6), "s": (24, 1e-6), "m": (32, 4e-7), "l": (40, 2.2e-7)}
# cells of the tracker's block mesh (6 tetrahedra a cell): 360, 1,152, 2,400 and 6,468 tetrahedra
BLOCK_CELLS = {"xs": (5, 4, 3), "s": (8, 6, 4), "m": (10, 8, 5), "l": (14, 11, 7)}
TRACKERS = ("fem", "cpd", "rigid")
DEFORMED_M = 0.002  # a true surface node moved more than this is "deformed" (the dent), m
SEQUENCES = ("dough-push", "dough-push-occluded", "sponge-squeeze", "dough-pinch", "dough-stretch", "dough-lift")  # vismanip.sim.deformable_scene.SEQUENCES, named here so that the parser does not load MuJoCo

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip track-deformable`` to ``parser``."""
    parser.add_argument("--sequence", required=True, choices=SEQUENCES, help="the lab sequence")
    parser.add_argument("--seed", type=int, default=0, help="the sequence's seed (finger placement, direction, depth)")
    parser.add_argument("--tracker", choices=TRACKERS, default="fem", help="the tracker")
    parser.add_argument("--mesh", choices=tuple(MESH_SIZES), default="m",
                        help="the tracker's mesh size (m: about 3,200 tetrahedra for the disc, 2,400 for the block)")
    parser.add_argument("--frames", type=int, default=None, metavar="N", help="track only the first N frames")
    parser.add_argument("--json", metavar="OUT", default=None, help="write the per-frame errors and timings as JSON to OUT")
    parser.add_argument("--video", metavar="MP4", default=None,
                        help="write the RGB frames with the tracked mesh's visible surface drawn on them, its nodes coloured "
                        "by their distance to the true surface (green 0 to red 5 mm)")
    finish_help(parser, __doc__)


def _make_tracker(name: str, mesh, clock):
    from ..estimation.deformable_baselines import CpdTracker, RigidTracker
    from ..estimation.deformable_tracker import FemTracker
    from ..vision.pointcloud.deformable import icp_rigid_stage

    if name == "fem":
        return FemTracker(mesh, rigid_stage=icp_rigid_stage(), clock=clock)
    if name == "rigid":
        return RigidTracker(mesh, icp_rigid_stage(), clock=clock)
    return CpdTracker(mesh, clock=clock)


def track_sequence(seq, tracker_name: str, mesh_size: str = "m", frames: int | None = None, keep: list | None = None) -> dict:
    """Track a :class:`vismanip.sim.deformable_scene.DeformableSequence` (module doc): the summary
    and per-frame rows. ``keep``, a list, receives per frame the tracked positions, visible mask and
    each tracked surface node's distance to the true surface (for the video), and finally the mesh."""
    from ..estimation.deformable_tracker import surface_distances
    from ..estimation.mesh_visibility import visible_nodes
    from ..estimation.tet_mesh import box_tet_mesh, disc_tet_mesh
    from ..vision.deformable_segmentation import DoughSegmenter, DoughSegmenterConfig

    obj = seq.script["object"]
    if obj["kind"] == "block":
        mesh = box_tet_mesh(tuple(obj["size_m"]), BLOCK_CELLS[mesh_size], origin_m=tuple(obj["origin_m"]))
    else:
        sections, vmax = MESH_SIZES[mesh_size]
        mesh = disc_tet_mesh(radius_m=obj["radius_m"], thickness_m=obj["thickness_m"], centre_m=(0.0, 0.0, obj["bottom_z_m"]),
                             sections=sections, max_volume_m3=vmax)
    tracker = _make_tracker(tracker_name, mesh, time.thread_time)
    segmenter = DoughSegmenter(DoughSegmenterConfig(stride=4))
    s_true = seq.mesh.surface_nodes
    n = len(seq.t_s) if frames is None else min(int(frames), len(seq.t_s))
    rows, ok_all = [], True
    for k in range(n):
        rgb, depth = seq.rgb[k], seq.depth_m[k].astype(np.float64)
        w0, c0 = time.perf_counter(), time.thread_time()
        seg = segmenter.segment(rgb, depth, seq.camera, seq.T_world_cam)
        c1 = time.thread_time()
        step = tracker.track(seg.cloud_world, seq.camera, seq.T_world_cam, depth) if seg.success else None
        w2, c2 = time.perf_counter(), time.thread_time()
        ok = seg.success and step is not None and step.success
        ok_all &= ok
        x_true = seq.x_true[k]
        vis = visible_nodes(x_true, seq.mesh.faces, seq.T_world_cam, seq.camera, measured_depth_m=depth)[s_true]
        x_tracked = step.x if step is not None else tracker.x
        d = surface_distances(x_true[s_true], x_tracked, mesh.faces)
        if keep is not None:
            err = np.full(mesh.n_nodes, np.nan)
            err[mesh.surface_nodes] = surface_distances(x_tracked[mesh.surface_nodes], x_true, seq.mesh.faces)
            vis_tracked = step.visible if step is not None else np.zeros(mesh.n_nodes, dtype=bool)
            keep.append((x_tracked.copy(), vis_tracked, err))
        moved = np.linalg.norm(x_true[s_true] - seq.mesh.nodes[s_true], axis=1) > DEFORMED_M
        rows.append({
            "index": k, "t_s": float(seq.t_s[k]), "success": bool(ok),
            "reason": seg.reason if not seg.success else (step.reason if step is not None else ""),
            "visible_error_m": float(np.median(d[vis])) if vis.any() else None,
            "occluded_error_m": float(np.median(d[~vis])) if (~vis).any() else None,
            "max_error_m": float(d.max()), "n_visible_true": int(vis.sum()), "n_cloud": int(len(seg.cloud_world)),
            "deformed_visible_error_m": float(np.median(d[moved & vis])) if (moved & vis).any() else None,
            "deformed_occluded_error_m": float(np.median(d[moved & ~vis])) if (moved & ~vis).any() else None,
            "n_deformed": int(moved.sum()),
            "tracker_cpu_ms": (c2 - c0) * 1e3, "tracker_wall_ms": (w2 - w0) * 1e3, "segmentation_cpu_ms": (c1 - c0) * 1e3,
            "stage_cpu_ms": {k2: v * 1e3 for k2, v in step.timings_s.items()} if step is not None else {},
            "max_true_displacement_m": float(np.linalg.norm(x_true[s_true] - seq.mesh.nodes[s_true], axis=1).max()),
        })
    vis_e = [r["visible_error_m"] for r in rows if r["visible_error_m"] is not None]
    occ_e = [r["occluded_error_m"] for r in rows if r["occluded_error_m"] is not None]
    def_e = [r["deformed_visible_error_m"] for r in rows if r["deformed_visible_error_m"] is not None]
    def_o = [r["deformed_occluded_error_m"] for r in rows if r["deformed_occluded_error_m"] is not None]
    if keep is not None:
        keep.append(mesh)
    timed = rows[1:] or rows  # the first frame warms caches and compiles
    return {
        "sequence": seq.name, "seed": seq.seed, "tracker": tracker_name, "mesh": mesh_size, "n_tets": mesh.n_tets,
        "n_nodes": mesh.n_nodes, "frames": n, "all_tracked": bool(ok_all),
        "median_visible_error_m": float(np.median(vis_e)) if vis_e else None,
        "median_occluded_error_m": float(np.median(occ_e)) if occ_e else None,
        "max_frame_visible_error_m": float(np.max(vis_e)) if vis_e else None,
        "tracker_ms_per_frame": float(np.median([r["tracker_cpu_ms"] for r in timed])),
        "tracker_wall_ms_per_frame": float(np.median([r["tracker_wall_ms"] for r in timed])),
        "median_deformed_visible_error_m": float(np.median(def_e)) if def_e else None,
        "frames_with_deformation": len(def_e),
        "median_deformed_occluded_error_m": float(np.median(def_o)) if def_o else None,
        "frames_with_occluded_deformation": len(def_o),
        "max_true_displacement_m": float(max(r["max_true_displacement_m"] for r in rows)),
        "script": seq.script, "per_frame": rows,
    }


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.2f} mm"


def run(args: argparse.Namespace) -> int:
    from ..sim.deformable_scene import record_sequence
    from ._common import console, provenance, write_json

    if args.frames is not None and args.frames < 1:
        raise ValueError(f"--frames: expected an integer >= 1, got {args.frames!r}")
    t0 = time.perf_counter()
    seq = record_sequence(args.sequence, args.seed)
    log.info("recorded %s (seed %d): %d frames in %.1f s", args.sequence, args.seed, len(seq.t_s), time.perf_counter() - t0)
    keep: list | None = [] if args.video else None
    out = track_sequence(seq, args.tracker, args.mesh, args.frames, keep=keep)
    console.print(f"{args.sequence} seed {args.seed}, tracker {args.tracker} ({out['n_tets']} tetrahedra), {out['frames']} frames: "
                  f"median error visible {out['median_visible_error_m'] * 1e3:.2f} mm, occluded "
                  f"{out['median_occluded_error_m'] * 1e3:.2f} mm (largest frame median, visible: "
                  f"{out['max_frame_visible_error_m'] * 1e3:.2f} mm); on the visible nodes moved by more than "
                  f"{DEFORMED_M * 1e3:.0f} mm ({out['frames_with_deformation']} frames): "
                  f"{_mm(out['median_deformed_visible_error_m'])}, hidden ones ({out['frames_with_occluded_deformation']} frames): "
                  f"{_mm(out['median_deformed_occluded_error_m'])}; the true surface moved up to "
                  f"{out['max_true_displacement_m'] * 1e3:.1f} mm; "
                  f"{out['tracker_ms_per_frame']:.1f} ms a frame (CPU), {out['tracker_wall_ms_per_frame']:.1f} ms (wall)")
    if args.json:
        write_json(args.json, provenance() | out)
        console.print(f"wrote {args.json}")
    if args.video:
        from ..viz.deformable_video import deformable_track_video

        mesh = keep.pop()
        captions = [f"{args.tracker}  t = {r['t_s']:.3f} s  visible {_mm(r['visible_error_m'])}  "
                    f"occluded {_mm(r['occluded_error_m'])}" for r in out["per_frame"]]
        deformable_track_video(args.video, seq.rgb[: out["frames"]], [k[0] for k in keep], mesh.faces, [k[1] for k in keep],
                               [k[2] for k in keep], seq.camera, seq.T_world_cam, captions, fps=float(seq.script["rate_hz"]))
        console.print(f"wrote {args.video}")
    return 0 if out["all_tracked"] else 1
