"""The same campaign without and with frame drops on every pinhole camera (issue 16: "under 20 %
frame drops every skill keeps >= 0.85 of its rate without drops").

    python tools/drop_campaign.py --scenario standard --skill catch-mono --drop 0.2 --trials 20 --seed 2 \
        --json docs/results/issue16_drops_standard_catch-mono.json

Both campaigns draw the same trials; the drops (independent, ``drop_burst_frames`` 1 unless
``--burst``) are the only difference. The JSON records both campaigns' per-trial outcomes, the
ratio of their success rates, the command and the commit. ``python tools/drop_campaign.py --table``
prints the README's table from every such file.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

RESULTS = Path(__file__).parents[1] / "docs" / "results"


def _summary(res) -> dict:
    d = res.as_dict()
    return {"successes": d["successes"], "trials": d["trials"], "reasons": d["reasons"],
            "per_trial": [{k: t[k] for k in ("index", "success", "reason")} for t in d["per_trial"]]}


def run(args) -> int:
    from vismanip.bench.campaign import run_campaign
    from vismanip.bench.scenario import load_scenario
    from vismanip.commands._common import git_commit

    base = load_scenario(args.scenario)
    skill = args.skill or base.default_skill
    knobs = {"drop_probability": args.drop, "drop_burst_frames": args.burst}
    faulty = dataclasses.replace(base, cameras=tuple(dataclasses.replace(c, **knobs) if c.kind == "pinhole" else c
                                                     for c in base.cameras))
    clean = _summary(run_campaign(base, skill, trials=args.trials, seed=args.seed, workers=args.workers))
    drops = _summary(run_campaign(faulty, skill, trials=args.trials, seed=args.seed, workers=args.workers))
    commit = git_commit(short=False)  # the tree the package runs from
    ratio = drops["successes"] / clean["successes"] if clean["successes"] else None
    out = {"command": f"python tools/drop_campaign.py --scenario {args.scenario} --skill {skill} --drop {args.drop} "
                      f"--burst {args.burst} --trials {args.trials} --seed {args.seed} --workers {args.workers}",
           "commit": commit, "scenario": base.name, "skill": skill, "seed": args.seed, "trials": args.trials,
           "drop_probability": args.drop, "drop_burst_frames": args.burst, "without_drops": clean, "with_drops": drops,
           "rate_ratio": ratio}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1))
    print(f"{base.name} / {skill}: {clean['successes']}/{args.trials} without drops, {drops['successes']}/{args.trials} "
          f"with {100 * args.drop:.0f} % drops; ratio {ratio}")
    return 0


def table() -> None:
    print("| system (seed) | command | without drops | with drops | ratio (target >= 0.85) | outcomes with drops | file |")
    print("|---|---|---|---|---|---|---|")
    for f in sorted(RESULTS.glob("issue16_drops_*.json")):
        d = json.loads(f.read_text())
        a, b = d["without_drops"], d["with_drops"]
        ratio = "-" if d["rate_ratio"] is None else f"{d['rate_ratio']:.2f}"
        reasons = ", ".join(f"{k}: {v}" for k, v in b["reasons"].items())
        print(f"| `{d['skill']}` on `{d['scenario']}` ({d['trials']} trials, seed {d['seed']}) | `{d['command']}` | "
              f"{a['successes']}/{a['trials']} | {b['successes']}/{b['trials']} | {ratio} | {reasons} | `{f.name}` |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario")
    ap.add_argument("--skill", default=None)
    ap.add_argument("--drop", type=float, default=0.2)
    ap.add_argument("--burst", type=float, default=1.0)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json")
    ap.add_argument("--table", action="store_true", help="print the README table from docs/results/ and exit")
    args = ap.parse_args()
    if args.table or not args.scenario:
        table()
        return
    run(args)


if __name__ == "__main__":
    main()
