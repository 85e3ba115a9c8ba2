"""Run the same campaign with ``calibration = "exact"`` and ``"procedure"`` and compare (issue 16:
calibrated, not given).

    python tools/calibration_modes.py --scenario standard --skill catch-mono --trials 20 --seed 2 \
        --json docs/results/issue16_calibration_standard_catch-mono.json

Both campaigns draw the same trials (the throw, the noise; the seed's calibration procedure is the
only difference). The JSON records both campaigns' per-trial outcomes, their success counts and
headline errors, the calibrated values with their errors against the truth, the command and the
commit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
from pathlib import Path

from vismanip.bench.campaign import run_campaign
from vismanip.bench.scenario import load_scenario
from vismanip.commands._common import git_commit


def _summary(res) -> dict:
    d = res.as_dict()
    return {"successes": d["successes"], "trials": d["trials"], "success_rate": d["success_rate"], "ci95": d["ci95"],
            "error_m_median": d["error_m_median"], "reasons": d["reasons"],
            "per_trial": [{k: t[k] for k in ("index", "success", "reason", "error_m")} for t in d["per_trial"]]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--skill", default=None)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", required=True)
    args = ap.parse_args()
    base = load_scenario(args.scenario)
    skill = args.skill or base.default_skill
    runs = {mode: run_campaign(dataclasses.replace(base, calibration=mode), skill, trials=args.trials, seed=args.seed,
                               workers=args.workers) for mode in ("exact", "procedure")}
    ex, pr = (_summary(runs[m]) for m in ("exact", "procedure"))
    changed = [a["index"] for a, b in zip(ex["per_trial"], pr["per_trial"], strict=True) if a["success"] != b["success"]]
    commit = git_commit(short=False)  # the tree the package runs from
    cal = runs["procedure"].as_dict()["calibration"]
    out = {"command": f"python tools/calibration_modes.py --scenario {args.scenario} --skill {skill} --trials {args.trials} "
                      f"--seed {args.seed} --workers {args.workers}",
           "commit": commit, "scenario": base.name, "skill": skill, "seed": args.seed, "trials": args.trials,
           "exact": ex, "procedure": pr, "trials_whose_success_changed": changed, "calibration": cal}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    errs = {n: {k: round(v, 4) for k, v in c["errors"].items()} for n, c in cal["cameras"].items()}
    med = {m: (statistics.median(e) if (e := [t["error_m"] for t in s["per_trial"] if t["error_m"] is not None]) else None)
           for m, s in (("exact", ex), ("procedure", pr))}
    print(f"{base.name} / {skill}: exact {ex['successes']}/{args.trials}, procedure {pr['successes']}/{args.trials}; "
          f"median error {med}; changed trials {changed}; calibration errors {errs}; drag {cal.get('drag_k_error_rel')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
