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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequence", default="dough-push")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--trackers", nargs="+", default=["fem", "cpd", "rigid"])
    ap.add_argument("--mesh", default="m")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--table", action="store_true", help="print the README's table from docs/results and stop")
    args = ap.parse_args(argv)
    if args.table:
        table()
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
