"""Issue 14's stretch: the contact force estimated from the tracked deformation against MuJoCo's,
and Young's modulus identified from it (Petit, Lippiello & Siciliano 2017;
:mod:`vismanip.estimation.deformable_force`).

    MUJOCO_GL=egl python tools/deformable_force.py --sequences dough-push dough-lift --seed 2 \\
        --json docs/results/issue14_contact_force.json

Each sequence is recorded (``vismanip track-deformable``'s lab) and tracked by the FEM tracker;
in every frame the nodes of the tracked mesh near the fingertips (the robot's kinematics: the
scripted finger centres; within the pad's radius and ``--margin-mm``, or the grip's reach for the
gripping sequences) give the force the tracked shape implies (the sum of their co-rotational
elastic forces with the tracker's material, E = 2e4 Pa). It is compared with the force the
fingers exert in MuJoCo (``DeformableSequence.finger_force_n``: contacts and grip constraints)
on the frames where that is above ``--min-force-n``: the median error of the vector, of the
vertical component, and the correlation of the magnitudes. Young's modulus is the least-squares
scale of the model's E that best explains the measured forces (the wrist sensor a real robot has)
against the simulated dough's 1e4 Pa (MuJoCo's flex on its own, coarser mesh). ``--table`` prints
the README table from the JSON.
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
FILE = "issue14_contact_force.json"


def table() -> None:
    """The README's table from docs/results (this tool's JSON)."""
    d = json.loads((RESULTS / FILE).read_text())
    print("| sequence (seed) | frames in contact | true force, median N | error, median N | vertical error, median N | "
          "correlation of magnitudes | E identified Pa (true 1e4) | fit residual |")
    print("|---|---|---|---|---|---|---|---|")
    for r in d["runs"]:
        print(f"| `{r['sequence']}` ({r['seed']}) | {r['frames_in_contact']} | {r['median_true_force_n']:.2f} | "
              f"{r['median_force_error_n']:.2f} | {r['median_vertical_error_n']:.2f} | {r['magnitude_correlation']:.2f} | "
              f"{r['young_modulus_identified_pa']:.3g} | {r['fit_relative_residual']:.2f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", nargs="+", default=["dough-push", "dough-lift"])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--mesh", default="m")
    ap.add_argument("--margin-mm", type=float, default=3.0)
    ap.add_argument("--min-force-n", type=float, default=0.2)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--table", action="store_true")
    args = ap.parse_args(argv)
    if args.table:
        table()
        return 0

    from vismanip.bench.deformable_tracking import track_sequence
    from vismanip.commands._common import git_commit
    from vismanip.estimation.deformable_force import contact_force, contact_nodes, identify_young_modulus
    from vismanip.estimation.deformable_tracker import FemTrackerConfig
    from vismanip.estimation.fem import CorotationalFem
    from vismanip.sim.deformable_scene import GRIP_SEQUENCES, record_sequence

    material = FemTrackerConfig().material
    runs = []
    for name in args.sequences:
        seq = record_sequence(name, args.seed)
        keep: list = []
        out = track_sequence(seq, "fem", args.mesh, keep=keep)
        mesh = keep.pop()
        fem = CorotationalFem(mesh, material)
        grip = name in GRIP_SEQUENCES
        radius = seq.script["grip_finger_radius_m"] if grip else seq.script["finger_radius_m"]
        margin = seq.script["motion"]["grip_reach_m"] + 0.005 if grip else args.margin_mm * 1e-3
        est, true = [], []
        for k, (x, _, _) in enumerate(keep):
            centres = np.vstack([seq.finger_m[k], seq.finger2_m[k]]) if seq.finger2_m is not None else seq.finger_m[k][None]
            est.append(contact_force(fem, x, contact_nodes(x, centres, radius, margin)))
            true.append(seq.finger_force_n[k])
        est, true = np.array(est), np.array(true)
        on = np.linalg.norm(true, axis=1) > args.min_force_n
        E, res = identify_young_modulus(est[on], true[on], material.young_modulus_pa)
        mag_t, mag_e = np.linalg.norm(true[on], axis=1), np.linalg.norm(est[on], axis=1)
        r = {"sequence": name, "seed": args.seed, "mesh": args.mesh, "n_tets": mesh.n_tets, "frames": len(keep),
             "frames_in_contact": int(on.sum()), "median_true_force_n": float(np.median(mag_t)),
             "median_estimated_force_n": float(np.median(mag_e)),
             "median_force_error_n": float(np.median(np.linalg.norm(est[on] - true[on], axis=1))),
             "median_vertical_error_n": float(np.median(np.abs(est[on, 2] - true[on, 2]))),
             "magnitude_correlation": float(np.corrcoef(mag_t, mag_e)[0, 1]) if on.sum() > 2 else float("nan"),
             "young_modulus_model_pa": material.young_modulus_pa, "young_modulus_identified_pa": E,
             "young_modulus_true_pa": float(seq.script["young_modulus_pa"]), "fit_relative_residual": res,
             "median_visible_error_m": out["median_visible_error_m"],
             "per_frame": [{"t_s": float(seq.t_s[k]), "true_n": true[k].tolist(), "estimated_n": est[k].tolist()}
                           for k in range(len(keep))]}
        runs.append(r)
        print(f"{name} seed {args.seed}: {r['frames_in_contact']} frames in contact, true force median "
              f"{r['median_true_force_n']:.2f} N, estimated {r['median_estimated_force_n']:.2f} N, error median "
              f"{r['median_force_error_n']:.2f} N (vertical {r['median_vertical_error_n']:.2f} N), correlation "
              f"{r['magnitude_correlation']:.2f}; E identified {E:.3g} Pa (true {r['young_modulus_true_pa']:.3g}, "
              f"residual {res:.2f})", flush=True)
    if args.json:
        d = {"command": "python tools/deformable_force.py " + shlex.join(sys.argv[1:] if argv is None else argv),
             "seed": args.seed, "commit": git_commit(short=False),
             "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "runs": runs}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(d, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
