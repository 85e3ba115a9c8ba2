"""Issue 15's campaigns: an aerial skill on ``aerial-bar``, and its ablation (each task switched
off in turn, on the same trials).

    python tools/aerial_campaigns.py --skill aerial-moments --trials 20 --seed 2 --workers 2 \
        --json docs/results/issue15_aerial-moments_seed2.json
    python tools/aerial_campaigns.py --skill aerial-moments --ablate use_points,use_cog,use_dexterity,use_main \
        --trials 10 --seed 2 --workers 2 --json docs/results/issue15_ablation_aerial-moments_seed2.json
    python tools/aerial_campaigns.py --table

The JSON records, for each variant (``all tasks`` and each task off), the successes, outcomes,
the medians of the convergence time, the image error at the close, the grasp offset, the
vehicle's largest tilt and the arm's largest centre-of-gravity offset, the per-trial outcomes,
the command and the commit. ``--table`` prints the README's tables from every such file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parents[1] / "docs" / "results"
METRICS = ("t_converged_s", "final_image_error_px", "grasp_offset_m", "max_tilt_deg", "rms_tilt_deg", "max_cog_offset_m",
           "mean_cog_offset_m")


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def _summary(res) -> dict:
    d = res.as_dict()
    per = d["per_trial"]
    return {"successes": d["successes"], "trials": d["trials"], "ci95": d.get("ci95"), "reasons": d["reasons"],
            "medians": {k: _median(t["metrics"].get(k) for t in per) for k in METRICS},
            "medians_successful": {k: _median(t["metrics"].get(k) for t in per if t["success"]) for k in METRICS},
            "wall_s_median": _median(t["wall_s"] for t in per),
            "per_trial": [{"index": t["index"], "success": t["success"], "reason": t["reason"],
                           **{k: t["metrics"].get(k) for k in METRICS}} for t in per]}


def run(args) -> int:
    from vismanip.bench.campaign import run_campaign
    from vismanip.commands._common import git_commit

    # an ablation runs only the variants with a task off: its "all tasks" row is the skill's own
    # campaign on the same seed (the same trials: trial i draws from SeedSequence([seed, i]))
    variants = {} if args.ablate else {"all tasks": {}}
    for name in [a for a in (args.ablate or "").split(",") if a]:
        variants[f"{name}=false"] = {name: False}
    out = {"command": "python tools/aerial_campaigns.py --skill {} {}--trials {} --seed {} --workers {}".format(
               args.skill, f"--ablate {args.ablate} " if args.ablate else "", args.trials, args.seed, args.workers),
           "commit": git_commit(short=False), "scenario": "aerial-bar", "skill": args.skill, "seed": args.seed,
           "trials": args.trials, "variants": {}}
    for label, options in variants.items():
        res = run_campaign("aerial-bar", args.skill, trials=args.trials, seed=args.seed, workers=args.workers,
                           skill_options=options or None)
        out["variants"][label] = _summary(res)
        s = out["variants"][label]
        print(f"{args.skill} {label}: {s['successes']}/{s['trials']} {s['reasons']}", flush=True)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1))  # after each variant: nothing is lost
    return 0


def _fmt(v, scale=1.0, digits=1) -> str:
    return "-" if v is None else f"{v * scale:.{digits}f}"


def _baseline(d: dict) -> dict | None:
    """The "all tasks" row of an ablation: the first trials of the skill's own campaign file."""
    f = RESULTS / f"issue15_{d['skill']}_seed{d['seed']}.json"
    if not f.is_file():
        return None
    main = json.loads(f.read_text())["variants"]["all tasks"]
    per = [t for t in main["per_trial"] if t["index"] < d["trials"]]
    if len(per) < d["trials"]:
        return None
    reasons: dict[str, int] = {}
    for t in per:
        reasons[t["reason"]] = reasons.get(t["reason"], 0) + 1
    return {"successes": sum(t["success"] for t in per), "trials": len(per), "ci95": None, "reasons": reasons,
            "medians": {k: _median(t.get(k) for t in per) for k in METRICS}}


def _grouped(reasons: dict[str, int]) -> dict[str, int]:
    """Outcomes by kind: the reason text without its detail ("lost the bar (marker(s) ...)")."""
    out: dict[str, int] = {}
    for text, n in reasons.items():
        key = text.split(" (")[0].split(" in ")[0]
        out[key] = out.get(key, 0) + n
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def table() -> None:
    files = sorted(RESULTS.glob("issue15_*.json"), key=lambda f: ("ablation" in f.name, f.name))  # campaigns first
    print("| skill (trials, seed) | variant | successes (95 % CI) | convergence time (s) | image error at the close (px) "
          "| grasp offset (mm) | max tilt (deg) | max arm CoG offset (cm) | outcomes | file |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for f in files:
        d = json.loads(f.read_text())
        rows = dict(d["variants"])
        if "ablation" in f.name and (base := _baseline(d)) is not None:
            rows = {f"all tasks (first {d['trials']} trials of the campaign above)": base, **rows}
        for label, s in rows.items():
            m = s["medians"]
            ci = s.get("ci95")
            ci_txt = f" ({ci[0]:.2f}-{ci[1]:.2f})" if ci else ""
            reasons = ", ".join(f"{k}: {v}" for k, v in _grouped(s["reasons"]).items())
            print(f"| `{d['skill']}` ({d['trials']}, seed {d['seed']}) | {label} | {s['successes']}/{s['trials']}{ci_txt} | "
                  f"{_fmt(m['t_converged_s'])} | {_fmt(m['final_image_error_px'])} | {_fmt(m['grasp_offset_m'], 1000.0)} | "
                  f"{_fmt(m['max_tilt_deg'])} | {_fmt(m['max_cog_offset_m'], 100.0)} | {reasons} | `{f.name}` |")
    commands = sorted({json.loads(f.read_text())["command"] for f in files})
    print("\n" + "; ".join(f"`{c}`" for c in commands))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--skill", default=None)
    ap.add_argument("--ablate", default=None, help="comma-separated task switches to turn off one at a time")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json")
    ap.add_argument("--table", action="store_true", help="print the README's tables from docs/results/ and exit")
    args = ap.parse_args()
    if args.table or not args.skill:
        table()
        return
    raise SystemExit(run(args))


if __name__ == "__main__":
    main()
