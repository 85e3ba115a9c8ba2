"""Run the same campaign twice, in one process and across the UDP link, and compare per trial.

    python tools/link_equivalence.py --scenario standard --skill catch-mono --trials 20 --seed 2 \
        --json docs/results/issue19_link_standard_catch-mono.json

Both campaigns run one trial after another (one worker), so the wall times compare. The JSON has
both campaigns' per-trial outcomes, whether every trial's success, outcome, reason, headline
error, simulated duration and clipped-command count are identical, and the extra wall time per
episode that the link costs (median and mean of linked minus in-process, per trial).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from vismanip.bench.campaign import run_campaign
from vismanip.bench.link_trial import LinkOptions
from vismanip.bench.scenario import load_scenario
from vismanip.commands._common import git_commit

FIELDS = ("success", "outcome", "reason", "error_m", "sim_s", "clipped_commands")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--skill", default=None)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--sign", action="store_true", help="HMAC on the link")
    ap.add_argument("--json", required=True)
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    skill = args.skill or scenario.default_skill
    local = run_campaign(scenario, skill, trials=args.trials, seed=args.seed, workers=1)
    linked = run_campaign(scenario, skill, trials=args.trials, seed=args.seed, workers=1,
                          link=LinkOptions(sign=args.sign, scenario_args=(args.scenario,)))
    rows, same = [], True
    for a, b in zip(local.per_trial, linked.per_trial, strict=True):
        diff = [f for f in FIELDS if getattr(a, f) != getattr(b, f)]
        same = same and not diff
        rows.append({"index": a.index, **{f: getattr(a, f) for f in FIELDS}, "differs_in": diff,
                     "wall_s_local": a.wall_s, "wall_s_linked": b.wall_s, "extra_wall_s": b.wall_s - a.wall_s,
                     "link": b.link})
    extra = [r["extra_wall_s"] for r in rows]
    commit = git_commit(short=False)  # the tree the package runs from
    out = {
        "command": f"python tools/link_equivalence.py --scenario {args.scenario} --skill {skill} --trials {args.trials} "
        f"--seed {args.seed}{' --sign' if args.sign else ''}",
        "commit": commit, "scenario": scenario.name, "skill": skill, "trials": args.trials, "seed": args.seed,
        "identical_outcomes": same, "successes_local": local.successes, "successes_linked": linked.successes,
        "extra_wall_s_per_episode_median": statistics.median(extra), "extra_wall_s_per_episode_mean": statistics.fmean(extra),
        "wall_s_per_episode_local_median": statistics.median(r["wall_s_local"] for r in rows),
        "wall_s_per_episode_linked_median": statistics.median(r["wall_s_linked"] for r in rows),
        "link": linked.as_dict()["link"], "per_trial": rows,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    print(f"{scenario.name} / {skill}: {args.trials} trials, seed {args.seed}: identical outcomes: {same}; "
          f"successes {local.successes} / {linked.successes}; extra wall per episode median "
          f"{out['extra_wall_s_per_episode_median'] * 1e3:.0f} ms (local {out['wall_s_per_episode_local_median']:.2f} s)")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
