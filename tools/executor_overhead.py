"""What the executors cost (issue 17): the same campaign in this process, in a 2-process local pool,
and on a local Dask cluster with 1 and 2 workers.

    python tools/executor_overhead.py --trials 20 --seed 0 --json docs/results/issue17_executors.json

Every run keeps a trials file (batches of one trial, as ``vismanip bench --json`` runs), and the
four runs must give the same trials (checked, ``identical``). For each run: the campaign's wall
time (workers' start included), the time to its first result, its steady rate (seconds
between the first and the last result per trial after the first) and its CPU time per trial
(this process and its workers, their start included: the cost that does not depend on the load). Derived: the speed-up from 1 to
2 workers of each executor, and the Dask path's overhead per trial against the local executor
with the same workers (campaign wall time, steady rate, CPU time). This machine's load is recorded
beside them: the workers share its cores with whatever else runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

RUNS = (("local", 1), ("local", 2), ("dask", 1), ("dask", 2))


def _comparable(result) -> dict:
    from vismanip.commands._common import to_jsonable

    d = to_jsonable(result.as_dict())
    for k in ("wall_s", "timing_medians", "executor", "workers"):
        d.pop(k)
    d["per_trial"] = [{k: v for k, v in t.items() if k != "wall_s"} for t in d["per_trial"]]
    return d


def _cpu_s() -> float:
    import resource

    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                  resource.getrusage(resource.RUSAGE_CHILDREN)))


def _run(scenario: str, skill: str, trials: int, seed: int, executor: str, workers: int, folder: Path) -> tuple[dict, dict]:
    from vismanip.bench.campaign import run_campaign

    stamps: list[float] = []
    cpu0 = _cpu_s()
    t0 = time.perf_counter()
    res = run_campaign(scenario, skill, trials=trials, seed=seed, workers=workers, executor=executor,
                       trials_file=folder / f"{executor}-{workers}.trials.jsonl",
                       progress=lambda done, total: stamps.append(time.perf_counter() - t0))
    wall = time.perf_counter() - t0
    cpu = _cpu_s() - cpu0  # this process and its finished children (the pool's, the cluster's processes)
    episodes = [t.wall_s for t in res.per_trial]
    row = {"executor": executor, "workers": res.workers, "wall_s": wall, "first_result_s": stamps[0],
           "steady_s_per_trial": (stamps[-1] - stamps[0]) / (len(stamps) - 1) if len(stamps) > 1 else None,
           "episode_wall_s_median": statistics.median(episodes), "episode_wall_s_sum": sum(episodes),
           "cpu_s": cpu, "cpu_s_per_trial": cpu / trials, "successes": res.successes}
    return row, _comparable(res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="standard")
    ap.add_argument("--skill", default="oracle")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vismanip.commands._common import git_commit

    load_before = os.getloadavg()
    rows, outcomes = {}, []
    with tempfile.TemporaryDirectory() as folder:
        for executor, workers in RUNS:
            row, same = _run(args.scenario, args.skill, args.trials, args.seed, executor, workers, Path(folder))
            rows[f"{executor}-{workers}"] = row
            outcomes.append(same)
            print(f"{executor:5s} {workers} worker(s): campaign {row['wall_s']:6.2f} s, first result {row['first_result_s']:5.2f} s, "
                  f"steady {row['steady_s_per_trial']:.3f} s/trial, median episode {row['episode_wall_s_median']:.3f} s, "
                  f"CPU {row['cpu_s_per_trial']:.3f} s/trial")
    n = args.trials
    derived = {
        "speedup_1_to_2_workers": {e: rows[f"{e}-1"]["wall_s"] / rows[f"{e}-2"]["wall_s"] for e in ("local", "dask")},
        "speedup_1_to_2_workers_steady": {e: rows[f"{e}-1"]["steady_s_per_trial"] / rows[f"{e}-2"]["steady_s_per_trial"]
                                          for e in ("local", "dask")},
        # the Dask path against the local executor with the same workers (2: the local process pool)
        "dask_overhead_s_per_trial": {str(w): (rows[f"dask-{w}"]["wall_s"] - rows[f"local-{w}"]["wall_s"]) / n for w in (1, 2)},
        "dask_overhead_s_per_trial_steady": {str(w): rows[f"dask-{w}"]["steady_s_per_trial"] - rows[f"local-{w}"]["steady_s_per_trial"]
                                             for w in (1, 2)},
        "dask_cpu_overhead_s_per_trial": {str(w): rows[f"dask-{w}"]["cpu_s_per_trial"] - rows[f"local-{w}"]["cpu_s_per_trial"]
                                          for w in (1, 2)},
        "identical": all(o == outcomes[0] for o in outcomes[1:]),
    }
    for k, v in derived.items():
        print(f"{k}: {v}")
    out = {"command": "python tools/executor_overhead.py " + " ".join(f"--{k} {v}" for k, v in vars(args).items() if k != "json"
                                                                        and v is not None),
           "commit": git_commit(short=False), "scenario": args.scenario, "skill": args.skill, "trials": n, "seed": args.seed,
           "cpu_count": os.cpu_count(), "loadavg_1_5_15_before": list(load_before), "loadavg_1_5_15_after": list(os.getloadavg()),
           "runs": rows, **derived}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"written to {args.json}")


if __name__ == "__main__":
    main()
