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
is), visible and hidden, and over those in a large deformation (more than 10 mm from the rest
shape's best rigid fit to the true nodes: the deformation without the rigid motion). Printed: the medians over frames and the median tracker time per frame
(segmentation included); the JSON has them, each frame's, the sequence's script, the command,
seed and commit. Exit status 0 when every frame was tracked, 1 otherwise, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import logging
import time

from ..bench.deformable_tracking import (  # noqa: F401 (the scoring; named here as before)
    BLOCK_CELLS,
    DEFORMED_M,
    LARGE_M,
    MESH_SIZES,
    TRACKERS,
    nonrigid_displacement,
    track_sequence,
)
from ._text import finish_help

NAME = "track-deformable"
HELP = "track the lab's dough through a simulated RGB-D sequence (FEM tracker, CPD or rigid ICP) and score it"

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
                  f"{out['max_true_displacement_m'] * 1e3:.1f} mm, deformed up to {out['max_nonrigid_displacement_m'] * 1e3:.1f} mm "
                  f"(from its best rigid fit); in a deformation over {LARGE_M * 1e3:.0f} mm "
                  f"({out['frames_with_large_deformation']} frames): visible {_mm(out['median_large_visible_error_m'])}, "
                  f"hidden {_mm(out['median_large_occluded_error_m'])}; "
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
