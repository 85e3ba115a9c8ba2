"""What the executors cost (issue 17): the same campaign in this process, in a 2-process local pool,
and on a local Dask cluster with 1 and 2 workers.

    python tools/executor_overhead.py --trials 10 --rounds 2 --seed 0 --json docs/results/issue17_executors.json

Every run keeps a trials file (batches of one trial, as ``vismanip bench --json`` runs), and all
runs must give the same trials (checked: ``identical``). For each run: the campaign's wall time
(the workers' start included), the time to its first result, its steady rate (seconds between
the first and the last result, per trial after the first) and its CPU time per trial (this
process and its workers, their start included). With ``--rounds R`` the four runs are repeated
R times, interleaved (every other round in reverse order), and each figure is the median over
the rounds.

Derived: the speed-up from 1 to 2 workers of each executor; the Dask path's overhead per trial
against the local executor with the same workers (wall time, steady rate, CPU time); and the
dispatch alone, which the machine's load hardly touches: the seconds per task of
``--dispatch-tasks`` tasks whose trial costs nothing (each returns a copy of a real trial's
result) through the local pool and the Dask cluster, 2 workers each. The machine's load average
is recorded beside them: the workers share its cores with whatever else runs.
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


class CannedJob:
    """A job whose trials cost nothing: each returns a copy of one real trial's result (what an
    executor sends back per trial), so that timing it measures the executor's dispatch alone."""

    def __init__(self, trial: dict) -> None:
        self.trial = trial

    def __call__(self, indices):
        from vismanip.bench.campaign import TrialResult

        return [TrialResult(**{**self.trial, "index": i}) for i in indices]

    def run_here(self, indices):
        yield from self(list(indices))


def _dispatch(executor_name: str, workers: int, trial: dict, tasks: int) -> float:
    """Seconds per task between the first and the last result of ``tasks`` canned one-trial tasks."""
    from vismanip.bench.executors import make_executor

    stamps = []
    t0 = time.perf_counter()
    for _ in make_executor(executor_name, workers).run(CannedJob(trial), list(range(tasks)), batch_size=1):
        stamps.append(time.perf_counter() - t0)
    return (stamps[-1] - stamps[0]) / (len(stamps) - 1)


def table(path: str = "docs/results/issue17_executors.json") -> None:
    """Print the README's table from the committed results file."""
    d = json.loads((Path(__file__).parents[1] / path).read_text())
    r = d["runs"]
    print("| executor | campaign wall, 1 worker | 2 workers | speed-up 1 -> 2 (whole campaign) | speed-up (steady rate) "
          "| time to first result, 2 workers | dispatch alone, 2 workers |")
    print("|---|---|---|---|---|---|---|")
    for e in ("local", "dask"):
        print(f"| {e} | {r[f'{e}-1']['wall_s']:.1f} s | {r[f'{e}-2']['wall_s']:.1f} s | "
              f"{d['speedup_1_to_2_workers'][e]:.2f} | {d['speedup_1_to_2_workers_steady'][e]:.2f} | "
              f"{r[f'{e}-2']['first_result_s']:.1f} s | {d['dispatch_s_per_task'][f'{e}-2'] * 1e3:.2f} ms/task |")
    lb, la = d["loadavg_1_5_15_before"][0], d["loadavg_1_5_15_after"][0]
    print(f"\n`{d['command']}` (seed {d['seed']}, commit {d['commit'][:7]}; {d['cpu_count']} cores, load average "
          f"{lb:.1f} before and {la:.1f} after: the machine was shared; identical trials on every run: {d['identical']})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="standard")
    ap.add_argument("--skill", default="oracle")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=1, help="repeat the four runs, interleaved; report their medians")
    ap.add_argument("--dispatch-tasks", type=int, default=200)
    ap.add_argument("--json", default=None)
    ap.add_argument("--table", action="store_true", help="print the README's table from docs/results and stop")
    args = ap.parse_args()
    if args.table:
        table()
        return
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vismanip.commands._common import git_commit

    load_before = os.getloadavg()
    per_round: dict[str, list[dict]] = {f"{e}-{w}": [] for e, w in RUNS}
    outcomes = []
    with tempfile.TemporaryDirectory() as folder:
        for r in range(args.rounds):  # interleaved, every other round backwards: load changes hit every run alike
            for executor, workers in (RUNS if r % 2 == 0 else RUNS[::-1]):
                sub = Path(folder) / f"round{r}"
                sub.mkdir(exist_ok=True)
                row, same = _run(args.scenario, args.skill, args.trials, args.seed, executor, workers, sub)
                per_round[f"{executor}-{workers}"].append(row)
                outcomes.append(same)
                if executor == "local" and workers == 1 and r == 0:
                    trial = json.loads((sub / "local-1.trials.jsonl").read_text().splitlines()[1])
                print(f"round {r} {executor:5s} {workers} worker(s): campaign {row['wall_s']:6.2f} s, first result "
                      f"{row['first_result_s']:5.2f} s, steady {row['steady_s_per_trial']:.3f} s/trial, median episode "
                      f"{row['episode_wall_s_median']:.3f} s, CPU {row['cpu_s_per_trial']:.3f} s/trial")
    # each run's figures: the median over the rounds
    rows = {k: {f: (statistics.median(x[f] for x in v) if isinstance(v[0][f], float) else v[0][f]) for f in v[0]}
            for k, v in per_round.items()}
    dispatch = {f"{e}-2": _dispatch(e, 2, trial, args.dispatch_tasks) for e in ("local", "dask")}
    print(f"dispatch of {args.dispatch_tasks} canned one-trial tasks, 2 workers: "
          + ", ".join(f"{k} {v * 1e3:.2f} ms/task" for k, v in dispatch.items()))
    n = args.trials
    derived = {
        "startup_s": {k: r["first_result_s"] - r["episode_wall_s_median"] for k, r in rows.items()},
        "dispatch_s_per_task": dispatch,
        "dask_dispatch_overhead_s_per_task": dispatch["dask-2"] - dispatch["local-2"],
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
    out = {"command": "python tools/executor_overhead.py " + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                                                                        if k != "json" and v is not None),
           "commit": git_commit(short=False), "scenario": args.scenario, "skill": args.skill, "trials": n, "seed": args.seed,
           "cpu_count": os.cpu_count(), "loadavg_1_5_15_before": list(load_before), "loadavg_1_5_15_after": list(os.getloadavg()),
           "rounds": args.rounds, "runs": rows, "runs_per_round": per_round, **derived}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"written to {args.json}")


if __name__ == "__main__":
    main()
