"""The FEM tracker against its baselines (CPD, rigid ICP) on the lab's deformable sequences
(issue 14): each sequence is recorded once per seed and tracked by all three, as
``vismanip track-deformable --sequence NAME --seed S --tracker T`` does (its ``track_sequence``).

    MUJOCO_GL=egl python tools/deformable_compare.py --sequence dough-push --seeds 0 1 \\
        --json docs/results/issue14_dough_push.json

Prints one row per (seed, tracker): the median error over frames of the visible and the occluded
true surface nodes and of the visible and the hidden nodes in the dent (moved > 2 mm), in mm,
and the median tracker
time a frame (CPU time of the thread, segmentation included); then the medians over seeds. The
JSON holds the rows (without the per-frame lists), the command, the seeds and the commit.
``--table`` prints the README's table from the committed files instead.

The campaigns (``vismanip bench SEQUENCE --skill track-T --trials N --seed S --json
docs/results/issue14_bench_<sequence>_<T>.json``) have their own views:

- ``--campaign-table``: one row per campaign file (the issue's medians over frames and trials,
  the same over the nodes in a large deformation, the tracker's ms a frame).
- ``--occlusion [--json OUT]``: the campaigns' frames binned by the fraction of the surface the
  robot hides (of the nodes the dough itself does not hide), the median errors of each tracker in
  each bin; ``--occlusion-table`` prints it from ``docs/results/issue14_error_vs_occlusion.json``.
- ``--occlusion-sweep --sequence NAME --seeds S --fractions F... [--json OUT]``: a controlled
  occluder on one recording: in every frame a grey disc (no depth) centred on the first finger's
  image hides the fraction F of the surface nodes the dough itself does not hide; each tracker
  (``--trackers``) on each; ``--occlusion-sweep-table`` prints it from
  ``docs/results/issue14_error_vs_occluder.json``.
- ``--mesh-sweep --sequence NAME --seeds S [--json OUT]``: the FEM tracker with each mesh size
  (``--meshes``) on one recording: error against tetrahedra; ``--mesh-table`` prints it from
  ``docs/results/issue14_error_vs_mesh.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
SEQUENCE_FILES = ("issue14_dough_push.json", "issue14_dough_push_occluded.json", "issue14_sponge_squeeze.json")
KEYS = ("median_visible_error_m", "median_occluded_error_m", "median_deformed_visible_error_m",
        "median_deformed_occluded_error_m", "tracker_ms_per_frame")


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.2f}"


def table() -> None:
    """The README's table: the medians over seeds of each committed comparison (docs/results)."""
    print("| sequence (seeds) | tracker | visible mm | occluded mm | dent, visible mm | dent, hidden mm | ms a frame (CPU) | file |")
    print("|---|---|---|---|---|---|---|---|")
    for name in SEQUENCE_FILES:
        f = RESULTS / name
        if not f.exists():
            continue
        d = json.loads(f.read_text())
        seeds = ", ".join(str(x) for x in d["seeds"])
        for tracker, s in d["summary_median_over_seeds"].items():
            print(f"| `{d['sequence']}` ({seeds}) | {tracker} | {_mm(s[KEYS[0]])} | {_mm(s[KEYS[1]])} | {_mm(s[KEYS[2]])} | "
                  f"{_mm(s[KEYS[3]])} | {s[KEYS[4]]:.1f} | `{name}` |")


CAMPAIGN_KEYS = ("median_visible_error_m", "median_occluded_error_m", "median_large_visible_error_m",
                 "median_large_occluded_error_m", "tracker_ms_per_frame", "max_nonrigid_displacement_m", "median_p95_error_m")
SEQUENCE_ORDER = ("dough-push", "dough-push-occluded", "dough-pinch", "dough-stretch", "dough-lift", "sponge-squeeze")
TRACKER_ORDER = ("fem", "cpd", "rigid")
OCCLUSION_BINS = (0.0, 0.05, 0.10, 0.20, 0.40, 1.0001)  # fraction of the surface the robot hides
OCCLUSION_FILE = "issue14_error_vs_occlusion.json"
MESH_FILE = "issue14_error_vs_mesh.json"
OCCLUDER_FILE = "issue14_error_vs_occluder.json"


def _campaigns() -> list[dict]:
    out = [json.loads(f.read_text()) for f in sorted(RESULTS.glob("issue14_bench_*.json"))]
    for d, f in zip(out, sorted(RESULTS.glob("issue14_bench_*.json"))):
        d["_file"] = f.name
    rank = {n: i for i, n in enumerate(SEQUENCE_ORDER)}
    return sorted(out, key=lambda d: (rank.get(d["sequence"], 99), TRACKER_ORDER.index(d["tracker"])))


def campaign_table() -> None:
    """The campaigns' table (docs/results/issue14_bench_*.json)."""
    print("| sequence | tracker | trials (seed) | frames | visible mm | occluded mm | large, visible mm | large, hidden mm | "
          "95th percentile mm | ms a frame (CPU) | deformed up to mm | file |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d in _campaigns():
        k = [d.get(x) for x in CAMPAIGN_KEYS]
        print(f"| `{d['sequence']}` | {d['tracker']} | {d['successes']}/{d['trials']} ({d['seed']}) | {d['frames']} | "
              f"{_mm(k[0])} | {_mm(k[1])} | {_mm(k[2])} | {_mm(k[3])} | {_mm(k[6])} | "
              f"{k[4]:.1f} | {_mm(k[5])} | `{d['_file']}` |")


def occlusion_study() -> dict:
    """The campaigns' frames binned by the fraction of the surface the robot hides."""
    frames: dict[str, list] = {t: [] for t in TRACKER_ORDER}
    files = []
    for d in _campaigns():
        files.append(d["_file"])
        for t in d["per_trial"]:
            frames[d["tracker"]].extend((d["sequence"], f) for f in t["per_frame"])
    rows = []
    for lo, hi in zip(OCCLUSION_BINS[:-1], OCCLUSION_BINS[1:]):
        for tracker in TRACKER_ORDER:
            mine = [f for _, f in frames[tracker] if lo <= f["robot_occluded_fraction"] < hi]
            med = {k: (float(np.median(v)) if (v := [f[k] for f in mine if f[k] is not None]) else None)
                   for k in ("visible_error_m", "occluded_error_m", "large_visible_error_m", "large_occluded_error_m")}
            rows.append({"robot_occluded_from": lo, "robot_occluded_to": min(hi, 1.0), "tracker": tracker,
                         "frames": len(mine), "sequences": sorted({s for s, f in frames[tracker]
                                                                  if lo <= f["robot_occluded_fraction"] < hi})} | med)
    return {"files": files, "rows": rows}


def occlusion_table(d: dict | None = None) -> None:
    """The error against the occluded fraction, from docs/results (--occlusion's JSON) or ``d``."""
    d = json.loads((RESULTS / OCCLUSION_FILE).read_text()) if d is None else d
    print("| surface hidden by the robot | tracker | frames | visible mm | occluded mm | large, visible mm | large, hidden mm |")
    print("|---|---|---|---|---|---|---|")
    for r in d["rows"]:
        if r["frames"]:
            print(f"| {r['robot_occluded_from'] * 100:.0f}-{r['robot_occluded_to'] * 100:.0f} % | {r['tracker']} | {r['frames']} | "
                  f"{_mm(r['visible_error_m'])} | {_mm(r['occluded_error_m'])} | {_mm(r['large_visible_error_m'])} | "
                  f"{_mm(r['large_occluded_error_m'])} |")


def mesh_table() -> None:
    """The FEM tracker's error against its mesh size, from docs/results (--mesh-sweep's JSON)."""
    d = json.loads((RESULTS / MESH_FILE).read_text())
    print("| sequence (seed) | mesh | tetrahedra | visible mm | occluded mm | large, visible mm | large, hidden mm | ms a frame (CPU) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in d["runs"]:
        print(f"| `{r['sequence']}` ({r['seed']}) | {r['mesh']} | {r['n_tets']} | {_mm(r['median_visible_error_m'])} | "
              f"{_mm(r['median_occluded_error_m'])} | {_mm(r['median_large_visible_error_m'])} | "
              f"{_mm(r['median_large_occluded_error_m'])} | {r['tracker_ms_per_frame']:.1f} |")


def occluded_sequence(seq, fraction: float):
    """``seq`` with a grey disc without depth over each frame (module doc: ``--occlusion-sweep``),
    hiding ``fraction`` of the true surface nodes the dough itself does not hide."""
    import dataclasses

    from vismanip.estimation.mesh_visibility import project_points, visible_nodes

    if fraction <= 0:
        return seq
    rgb, depth = seq.rgb.copy(), seq.depth_m.copy()
    vv, uu = np.mgrid[0:seq.camera.height, 0:seq.camera.width]
    s_true = seq.mesh.surface_nodes
    for k in range(len(seq.t_s)):
        shown = visible_nodes(seq.x_true[k], seq.mesh.faces, seq.T_world_cam, seq.camera)
        uv, _ = project_points(seq.x_true[k][np.intersect1d(s_true, np.flatnonzero(shown))], seq.T_world_cam, seq.camera)
        c, _ = project_points(seq.finger_m[k][None], seq.T_world_cam, seq.camera)
        r = np.quantile(np.linalg.norm(uv - c[0], axis=1), fraction)
        inside = (uu - c[0, 0]) ** 2 + (vv - c[0, 1]) ** 2 <= r * r
        rgb[k][inside] = (200, 200, 205)
        depth[k][inside] = np.nan
    return dataclasses.replace(seq, rgb=rgb, depth_m=depth)


def occluder_table() -> None:
    """The error against a controlled occluder, from docs/results (--occlusion-sweep's JSON)."""
    d = json.loads((RESULTS / OCCLUDER_FILE).read_text())
    print("| sequence (seed) | occluder hides | hidden by it (median over frames) | tracker | visible mm | occluded mm | "
          "large, visible mm | large, hidden mm |")
    print("|---|---|---|---|---|---|---|---|")
    for r in d["runs"]:
        print(f"| `{r['sequence']}` ({r['seed']}) | {r['fraction'] * 100:.0f} % | {r['median_robot_occluded_fraction'] * 100:.0f} % | "
              f"{r['tracker']} | {_mm(r['median_visible_error_m'])} | {_mm(r['median_occluded_error_m'])} | "
              f"{_mm(r['median_large_visible_error_m'])} | {_mm(r['median_large_occluded_error_m'])} |")


def _write(path: Path, argv, data: dict) -> None:
    from vismanip.commands._common import git_commit

    out = {"command": "python tools/deformable_compare.py " + shlex.join(sys.argv[1:] if argv is None else argv),
           "commit": git_commit(short=False), "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())} | data
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequence", default="dough-push")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--trackers", nargs="+", default=["fem", "cpd", "rigid"])
    ap.add_argument("--mesh", default="m")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--table", action="store_true", help="print the README's table from docs/results and stop")
    ap.add_argument("--campaign-table", action="store_true", help="print the campaigns' table (issue14_bench_*.json)")
    ap.add_argument("--occlusion", action="store_true", help="the campaigns' errors against the occluded fraction")
    ap.add_argument("--occlusion-table", action="store_true", help=f"print that table from {OCCLUSION_FILE}")
    ap.add_argument("--occlusion-sweep", action="store_true", help="the trackers under a controlled occluder")
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.5])
    ap.add_argument("--occlusion-sweep-table", action="store_true", help=f"print that table from {OCCLUDER_FILE}")
    ap.add_argument("--mesh-sweep", action="store_true", help="the FEM tracker's error against its mesh size")
    ap.add_argument("--meshes", nargs="+", default=["xs", "s", "m", "l"])
    ap.add_argument("--mesh-table", action="store_true", help=f"print that table from {MESH_FILE}")
    args = ap.parse_args(argv)
    for flag, fn in (("table", table), ("campaign_table", campaign_table), ("occlusion_table", occlusion_table),
                     ("mesh_table", mesh_table), ("occlusion_sweep_table", occluder_table)):
        if getattr(args, flag):
            fn()
            return 0
    if args.occlusion:
        study = occlusion_study()
        if args.json:
            _write(args.json, argv, study)
        occlusion_table(study)
        return 0
    if args.occlusion_sweep:
        from vismanip.commands.track_deformable import track_sequence
        from vismanip.sim.deformable_scene import record_sequence

        runs = []
        for seed in args.seeds:
            base = record_sequence(args.sequence, seed)
            for fraction in args.fractions:
                seq = occluded_sequence(base, fraction)
                for tracker in args.trackers:
                    out = track_sequence(seq, tracker, args.mesh)
                    r = {k: v for k, v in out.items() if k not in ("per_frame", "script")} | {
                        "fraction": fraction,
                        "median_robot_occluded_fraction": float(np.median([f["robot_occluded_fraction"] for f in out["per_frame"]]))}
                    runs.append(r)
                    print(f"{args.sequence} seed {seed} occluder {fraction:.2f} (hidden {r['median_robot_occluded_fraction']:.2f}) "
                          f"{tracker}: visible {_mm(r['median_visible_error_m'])} occluded {_mm(r['median_occluded_error_m'])} "
                          f"large {_mm(r['median_large_visible_error_m'])} / {_mm(r['median_large_occluded_error_m'])} mm", flush=True)
        if args.json:
            _write(args.json, argv, {"sequence": args.sequence, "seeds": args.seeds, "mesh": args.mesh, "runs": runs})
        return 0
    if args.mesh_sweep:
        from vismanip.commands.track_deformable import track_sequence
        from vismanip.sim.deformable_scene import record_sequence

        runs = []
        for seed in args.seeds:
            seq = record_sequence(args.sequence, seed)
            for mesh in args.meshes:
                out = track_sequence(seq, "fem", mesh)
                runs.append({k: v for k, v in out.items() if k not in ("per_frame", "script")})
                r = runs[-1]
                print(f"{args.sequence} seed {seed} mesh {mesh} ({r['n_tets']} tets): visible {_mm(r['median_visible_error_m'])} "
                      f"occluded {_mm(r['median_occluded_error_m'])} large {_mm(r['median_large_visible_error_m'])} / "
                      f"{_mm(r['median_large_occluded_error_m'])} mm, {r['tracker_ms_per_frame']:.1f} ms", flush=True)
        if args.json:
            _write(args.json, argv, {"sequence": args.sequence, "seeds": args.seeds, "tracker": "fem", "runs": runs})
        return 0

    from vismanip.commands._common import git_commit
    from vismanip.commands.track_deformable import track_sequence
    from vismanip.sim.deformable_scene import record_sequence

    rows = []
    print(f"{'seed':>4} {'tracker':>7} {'frames':>6} {'visible mm':>10} {'occluded mm':>11} {'dent mm':>8} {'hidden dent':>11} "
          f"{'ms/frame':>8}")
    for seed in args.seeds:
        t0 = time.perf_counter()
        seq = record_sequence(args.sequence, seed)
        print(f"# {args.sequence} seed {seed}: {len(seq.t_s)} frames recorded in {time.perf_counter() - t0:.0f} s", flush=True)
        for tracker in args.trackers:
            out = track_sequence(seq, tracker, args.mesh)
            row = {k: v for k, v in out.items() if k not in ("per_frame", "script")} | {"motion": seq.script["motion"]}
            rows.append(row)
            print(f"{seed:>4} {tracker:>7} {out['frames']:>6} {out['median_visible_error_m'] * 1e3:10.2f} "
                  f"{out['median_occluded_error_m'] * 1e3:11.2f} {_mm(out['median_deformed_visible_error_m']):>8} "
                  f"{_mm(out['median_deformed_occluded_error_m']):>11} {out['tracker_ms_per_frame']:8.1f}", flush=True)
    summary = {}
    for tracker in args.trackers:
        mine = [r for r in rows if r["tracker"] == tracker]
        summary[tracker] = {k: (float(np.median(v)) if (v := [r[k] for r in mine if r[k] is not None]) else None) for k in KEYS}
        s = summary[tracker]
        print(f"{'all':>4} {tracker:>7} {'':>6} {s[KEYS[0]] * 1e3:10.2f} {s[KEYS[1]] * 1e3:11.2f} {_mm(s[KEYS[2]]):>8} "
              f"{_mm(s[KEYS[3]]):>11} {s[KEYS[4]]:8.1f}")
    print("errors: true surface node to tracked surface, median over nodes then frames (then seeds); "
          "dent: visible nodes moved > 2 mm, hidden dent: the hidden ones; ms/frame: CPU time of the thread, "
          "segmentation included")
    if args.json:
        out = {"command": "python tools/deformable_compare.py " + shlex.join(sys.argv[1:] if argv is None else argv),
               "seeds": args.seeds, "commit": git_commit(short=False),
               "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "sequence": args.sequence,
               "mesh": args.mesh, "summary_median_over_seeds": summary, "runs": rows}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
