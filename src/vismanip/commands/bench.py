"""``vismanip bench``: a campaign of one skill on one scenario.

Example::

    vismanip bench standard --skill oracle --trials 100 --seed 0 --workers 2 --json oracle.json

runs the episodes in parallel processes with a progress bar, prints a summary table and writes
JSON with scenario, skill, task, trials, seed, successes, success_rate, ci95 (Wilson), wall_s,
reasons, the task kind's headline distance (error_metric, error_label, error_m_median: the
catch error, the miss distance, the landing error), per_trial (index, seed, success, reason,
outcome, error_m, clipped_commands, skill_report, task, metrics) and timing medians. The same
seed gives the same numbers whatever the worker count or executor.

With ``--json OUT``, every finished trial is appended to ``OUT.trials.jsonl`` as it finishes.
Ctrl-C (or a kill) stops the campaign and keeps the finished trials (exit status 130); the same
command with ``--resume`` continues it and writes the same JSON as a run that was never stopped
(apart from the wall times). The trials file is removed once ``OUT`` is written (atomically).

``--executor dask`` runs the trials as Dask distributed tasks: on a local cluster on 127.0.0.1
with ``--workers`` processes, or with ``--scheduler tcp://HOST:PORT`` on a running cluster
(every worker with the same vismanip installed; ``MUJOCO_GL=egl`` for skills that render)::

    vismanip bench standard --skill catch-mono --trials 1000 --executor dask --scheduler tcp://10.0.0.5:8786 --json mono.json
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from ..bench.executors import EXECUTORS
from ..bench.journal import trials_file_for
from ..bench.scenario import load_scenario, scenario_names
from ..skills import SKILLS, skill_names
from ._common import (
    add_calibration_option,
    add_object_options,
    campaign_with_progress,
    check_campaign_args,
    console,
    parse_options,
    provenance,
    scenario_with_objects,
    summary_table,
    with_calibration,
    write_json,
)
from ._text import finish_help

NAME = "bench"
HELP = "run a campaign of one skill on a scenario and report success rates"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", metavar="SCENARIO",
        help=f"a shipped scenario ({', '.join(scenario_names())}) or the path of a scenario TOML file",
    )
    parser.add_argument(
        "--skill", default=None, metavar="NAME",
        help="skill to run (default: the scenario's default_skill); one of: "
        + ", ".join(f"{n} ({SKILLS[n][2]})" for n in skill_names()),
    )
    parser.add_argument("--trials", type=int, default=100, metavar="N", help="number of episodes (default 100)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed; trial i uses SeedSequence([S, i]) (default 0)")
    parser.add_argument(
        "--workers", type=int, default=max(1, (os.cpu_count() or 1)), metavar="W",
        help="parallel worker processes (default: the number of CPUs)",
    )
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="write the full results as JSON to PATH; finished trials are kept in PATH's .trials.jsonl "
                        "as they finish (see --resume)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the interrupted campaign kept beside --json PATH (the same scenario, skill, "
                        "seed, trials and options); its finished trials are not run again")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="local: this process (--workers 1) or local worker processes; dask: Dask distributed "
                        "tasks (default local)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                        help="with --executor dask: the scheduler of a running cluster (its workers run the trials, "
                        "--workers is ignored); default: a local cluster on 127.0.0.1 with --workers processes")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a skill option (repeatable), e.g. --set use_radius=false --set translate=false (ablations); "
        "values are JSON (numbers, true/false) or strings",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_calibration_option(parser)
    parser.add_argument(
        "--link", choices=("none", "udp"), default="none",
        help="udp: run the skill in this process and the arm in a `vismanip arm-server` process, joined by the UDP "
        "link (lock-step: the same outcomes as in one process; trials one after another, --workers ignored)",
    )
    parser.add_argument("--sign", action="store_true", help="with --link udp: HMAC-SHA256 on every link packet")
    parser.add_argument("--realtime", action="store_true",
                        help="with --link udp: the arm server paces simulated time by the wall clock and counts missed periods")
    parser.add_argument("--max-age-s", type=float, default=0.02, metavar="S",
                        help="with --link udp: a command older than this is not applied, the arm holds (default 0.02 s)")
    add_object_options(parser)
    finish_help(parser, __doc__)


def _link_options(args: argparse.Namespace):
    if args.link == "none":
        if args.sign or args.realtime:
            raise ValueError("--sign/--realtime: only with --link udp")
        return None
    from ..bench.link_trial import LinkOptions

    objects = [x for i, p in enumerate(args.object) for x in
               ("--object", p, *(("--texture", args.texture[i]) if i < len(args.texture) else ()),
                *(("--mass", repr(args.mass[i])) if i < len(args.mass) else ()))]
    return LinkOptions(sign=args.sign, realtime=args.realtime, max_age_s=args.max_age_s,
                       scenario_args=(args.scenario, *objects,
                                      *(("--calibration", args.calibration) if args.calibration else ())))


def _campaign_options(args: argparse.Namespace, link) -> dict:
    """``executor``, ``scheduler``, ``trials_file`` and ``resume`` of :func:`run_campaign`, checked."""
    if args.scheduler is not None and args.executor != "dask":
        raise ValueError(f"--scheduler: only with --executor dask, got {args.scheduler!r} with --executor {args.executor}")
    if args.executor == "dask" and link is not None:
        raise ValueError("--executor dask: not with --link udp (a campaign across the link runs its trials here, one after another)")
    if args.resume and not args.json:
        raise ValueError("--resume: give the --json PATH of the campaign to continue (its trials are kept in PATH's .trials.jsonl)")
    if args.executor == "dask":
        from ..bench.executors import DaskExecutor

        try:
            executor = DaskExecutor(args.workers, args.scheduler)
        except ValueError as exc:
            raise ValueError(f"--{exc}" if str(exc).startswith("scheduler:") else f"--executor dask: {exc}") from None
    else:
        executor = args.executor
    return {"executor": executor, "trials_file": trials_file_for(args.json) if args.json else None,
            "resume": args.resume}


def _interrupted(exc: KeyboardInterrupt, trials_file) -> int:
    done, total = getattr(exc, "done", None), getattr(exc, "total", None)
    stopped = f"after {done} of {total} trials" if done is not None else "before any trial finished"
    if trials_file is None:
        console.print(f"interrupted {stopped}; nothing was kept (give --json PATH to keep the finished trials)")
        return 130
    argv = sys.argv[1:] if "bench" in sys.argv[1:] else None
    again = ("vismanip " + shlex.join([*argv, *([] if "--resume" in argv else ["--resume"])])) if argv \
        else "the same vismanip bench command with --resume"
    console.print(f"interrupted {stopped}; the finished trials are kept in {trials_file}\ncontinue with: {again}",
                  soft_wrap=True)
    return 130


def run(args: argparse.Namespace) -> int:
    scenario = with_calibration(scenario_with_objects(load_scenario(args.scenario), args), args)
    skill = args.skill or scenario.default_skill
    options = parse_options(args.set)
    check_campaign_args(scenario, skill, args.trials, args.seed, args.workers, options)
    link = _link_options(args)
    campaign = _campaign_options(args, link)
    try:
        result = campaign_with_progress(scenario, skill, args.trials, args.seed, args.workers, quiet=args.quiet,
                                        skill_options=options, link=link, **campaign)
    except KeyboardInterrupt as exc:  # Ctrl-C: the campaign stopped its workers; the finished trials are kept
        return _interrupted(exc, campaign["trials_file"])
    console.print(summary_table(result))
    if args.json:
        path = write_json(args.json, {**provenance(), **result.as_dict()})
        campaign["trials_file"].unlink(missing_ok=True)  # every trial is in the results now
        console.print(f"results written to {path}")
    return 0
