"""Behaviour fingerprint: per-trial outcomes of every shipped scenario with each of its skills.

Used to check that a refactoring changes no outcome (docs/DESIGN.md, "Behaviour unchanged"):
run it before and after, then compare the two JSON files with ``--compare``.

    python tools/behaviour_fingerprint.py --trials 20 --seed 0 --json before.json
    python tools/behaviour_fingerprint.py --compare before.json after.json

Each trial records its success, reason, catch error (or the task's distance metric) and number
of clipped commands; floats are rounded to 1e-9 so that only real changes differ.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

# every shipped scenario with the skills that apply to it
MATRIX = {
    "standard": ["catch-mono", "oracle", "hold"],
    "stereo-standard": ["catch-stereo", "catch-stereo-true-jacobian", "oracle", "hold"],
    "kinect-intercept": ["intercept-blur", "intercept-two-frame", "hold"],
    "kinect-intercept-a255": ["intercept-blur", "intercept-two-frame", "hold"],
    "kinect-intercept-default-range": ["intercept-blur", "intercept-two-frame", "hold"],
    "kinect-intercept-table7": ["intercept-blur", "intercept-two-frame", "hold"],
    "toss": ["toss", "toss-markers", "toss-detector", "toss-pointcloud", "toss-dragfree", "hold"],
}


def _round(x):
    if isinstance(x, float):
        return round(x, 9)
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_round(v) for v in x]
    return x


def _trial_fingerprint(t: dict) -> dict:
    metrics = dict(t.get("metrics") or {})
    metrics.pop("prediction", None)  # derived from the skill report, kept separately
    error = t.get("catch_error_m", metrics.get("catch_error_m"))
    return _round({
        "success": t["success"],
        "reason": t["reason"],
        "catch_error_m": error,
        "clipped_commands": t.get("clipped_commands"),
        "metrics": {k: v for k, v in metrics.items() if not k.endswith("wall_s") and k != "truth"},
    })


def run(trials: int, seed: int, workers: int, only: list[str] | None) -> dict:
    from vismanip.bench.campaign import run_campaign

    out = {"trials": trials, "seed": seed, "campaigns": {}}
    try:
        out["commit"] = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        out["commit"] = None
    for scenario, skills in MATRIX.items():
        if only and scenario not in only:
            continue
        for skill in skills:
            t0 = time.perf_counter()
            res = run_campaign(scenario, skill, trials=trials, seed=seed, workers=workers).as_dict()
            out["campaigns"][f"{scenario}/{skill}"] = {
                "successes": res["successes"],
                "per_trial": [_trial_fingerprint(t) for t in res["per_trial"]],
            }
            print(f"{scenario:32s} {skill:28s} {res['successes']:3d}/{trials}  {time.perf_counter() - t0:6.1f} s", flush=True)
    return out


# campaigns that differ from run to run of the same code: Open3D's RANSAC registration is
# multi-threaded (the point-cloud toss path's cup pose changes in its last digits, and the
# throw with it, by < 1e-5 m). Their success and reason are compared exactly, numbers to NUM_TOL.
NONDETERMINISTIC = {"toss/toss-pointcloud"}
NUM_TOL = 1e-5


def _close(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= NUM_TOL
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    return a == b


def compare(a_path: str, b_path: str, summary_path: str | None = None) -> int:
    fa, fb = json.load(open(a_path)), json.load(open(b_path))
    a, b = fa["campaigns"], fb["campaigns"]
    bad = 0
    rows = {}
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"{key}: only in {'first' if key in a else 'second'} file")
            bad += 1
            continue
        loose = key in NONDETERMINISTIC
        differ = exact = 0
        for i, (ta, tb) in enumerate(zip(a[key]["per_trial"], b[key]["per_trial"])):
            exact += ta == tb
            if (not loose and ta != tb) or (loose and not _close(ta, tb)):
                bad += 1
                differ += 1
                print(f"{key} trial {i}:\n  before {ta}\n  after  {tb}")
        rows[key] = {
            "successes_before": a[key]["successes"], "successes_after": b[key]["successes"],
            "trials": len(a[key]["per_trial"]), "identical_bit_for_bit": exact, "differing": differ,
            "compared": f"numbers to {NUM_TOL:g} (run-to-run nondeterministic)" if loose else "exactly",
        }
    if summary_path:
        with open(summary_path, "w") as f:
            json.dump({
                "command": f"python tools/behaviour_fingerprint.py --compare {a_path} {b_path}",
                "before": {k: fa.get(k) for k in ("commit", "trials", "seed")},
                "after": {k: fb.get(k) for k in ("commit", "trials", "seed")},
                "differences": bad, "campaigns": rows,
            }, f, indent=1)
    loose = sorted(NONDETERMINISTIC & set(a) & set(b))
    print(f"{len(set(a) & set(b))} campaigns compared, {bad} differences"
          + (f" ({', '.join(loose)}: numbers to {NUM_TOL:g}, see NONDETERMINISTIC)" if loose else ""))
    return 1 if bad else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--only", nargs="*", help="scenario names to run (default: all)")
    p.add_argument("--json", help="write the fingerprint here")
    p.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"), help="compare two fingerprint files")
    p.add_argument("--summary", help="with --compare: write a per-campaign summary (JSON) here")
    a = p.parse_args()
    if a.compare:
        return compare(*a.compare, summary_path=a.summary)
    out = run(a.trials, a.seed, a.workers, a.only)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
