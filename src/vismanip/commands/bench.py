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

    vismanip bench standard --skill catch-mono --trials 1000 --executor dask --scheduler tcp://scheduler-host:8786 --json mono.json

``--all`` is the leaderboard: every installed skill on every shipped scenario it applies to (the
oracles included and labelled), the same trials for every skill of a scenario; one table (success
with its Wilson interval, the task's median headline distance, compute per frame, wall time per
episode) and, with ``--json OUT.json``, the plot of the rates ``OUT.png`` (``--only`` picks
entries by ``SCENARIO/SKILL`` patterns). Its second panel (a second table, ``real_data`` in the
JSON, the plot's lower panel) checks the package's front ends on the real datasets it ships
against their published values: chessboard calibration against OpenCV's, SIFT homography against
the Oxford ground truth, ICP, plane RANSAC and outlier removal against PCL's tests, and throw
prediction on motion-capture throws (``--no-real-data`` leaves it out)::

    vismanip bench --all --trials 20 --seed 0 --workers 2 --json leaderboard.json
    vismanip bench --all --only 'standard/*' --only '*/oracle' --trials 5

A deformable sequence (``dough-push``, ``dough-lift``, ...) with ``--skill track-fem``, ``track-cpd``
or ``track-rigid`` is a tracking campaign (:mod:`vismanip.commands.bench_tracking`)::

    vismanip bench dough-lift --skill track-fem --trials 3 --seed 2 --json lift-fem.json
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from rich.table import Table

from ..bench.executors import EXECUTORS
from ..bench.journal import trials_file_for
from ..bench.scenario import load_scenario, scenario_names
from ..skills import SKILLS, skill_names
from ._common import (
    add_calibration_option,
    add_object_options,
    campaign_with_progress,
    check_campaign_args,
    check_count,
    console,
    make_output_folder,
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
        "scenario", metavar="SCENARIO", nargs="?", default=None,
        help=f"a shipped scenario ({', '.join(scenario_names())}) or the path of a scenario TOML file",
    )
    parser.add_argument("--report", default=None, metavar="DIR",
                        help="also write an HTML report DIR/index.html: the summary and per-trial tables, one trial "
                             "recorded as video and plots (--video-trial), a link to the JSON (with --all: the leaderboard, "
                             "the real-data checks and the plot); open it in a browser")
    parser.add_argument("--video-trial", type=int, default=0, metavar="I",
                        help="with --report: the trial recorded as the report's video and plots (default 0; run again in "
                             "this process)")
    parser.add_argument("--no-video", action="store_true", help="with --report: no recorded trial")
    parser.add_argument("--no-real-data", action="store_true",
                        help="with --all: leave out the second panel (the real-data checks against published values, about 5 s)")
    parser.add_argument("--all", action="store_true",
                        help="the leaderboard: every installed skill on every shipped scenario it applies to (oracles "
                        "included and labelled), the same trials for every skill of a scenario; one table, and with "
                        "--json PATH a plot of the success rates beside it (PATH with .png)")
    parser.add_argument("--only", action="append", default=[], metavar="SCENARIO/SKILL",
                        help="with --all: only the entries matching this shell pattern (repeatable), e.g. 'standard/*', "
                        "'*/oracle'")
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
    if args.all:
        return _run_all(args)
    if args.only:
        raise ValueError(f"--only: only with --all, got {args.only[0]!r}")
    if args.no_real_data:
        raise ValueError("--no-real-data: only with --all")
    if args.scenario is None:
        raise ValueError("SCENARIO: expected a scenario name or TOML path (or --all for every scenario), got none")
    from .bench_tracking import is_tracking_campaign, run_tracking

    if is_tracking_campaign(args):  # a deformable sequence tracked by track-fem/-cpd/-rigid (issue 14)
        return run_tracking(args)
    scenario = with_calibration(scenario_with_objects(load_scenario(args.scenario), args), args)
    skill = args.skill or scenario.default_skill
    options = parse_options(args.set)
    check_campaign_args(scenario, skill, args.trials, args.seed, args.workers, options)
    link = _link_options(args)
    campaign = _campaign_options(args, link)
    report = _report_folder(args)
    try:
        result = campaign_with_progress(scenario, skill, args.trials, args.seed, args.workers, quiet=args.quiet,
                                        skill_options=options, link=link, **campaign)
    except KeyboardInterrupt as exc:  # Ctrl-C: the campaign stopped its workers; the finished trials are kept
        return _interrupted(exc, campaign["trials_file"])
    summary = summary_table(result)
    console.print(summary)
    path = None
    if args.json:
        path = write_json(args.json, {**provenance(), **result.as_dict()})
        campaign["trials_file"].unlink(missing_ok=True)  # every trial is in the results now
        console.print(f"results written to {path}")
    if report is not None:
        _campaign_report(report, scenario, skill, options, args, result, summary, path)
    return 0


def _campaign_report(report: Path, scenario, skill: str, options: dict, args: argparse.Namespace, result, summary,
                     json_path: Path | None) -> None:
    """``--report DIR``: the campaign's tables, trial ``--video-trial`` recorded (video and plots)
    in this process, and a link to the JSON."""
    from ._report import campaign_report, per_trial_table, record_trial, table_from_rich

    data = result.as_dict()
    media: list[str] = []
    if not args.no_video:
        _, media = record_trial(scenario, skill, args.video_trial, args.seed, report, options)
    page = campaign_report(report, f"vismanip bench: {scenario.name}, skill {skill}", data,
                           [table_from_rich(summary, "Summary"), per_trial_table(data)], report, media,
                           files=[] if json_path is None else [(json_path, f"{json_path.name} (the campaign)")])
    console.print(f"report: {page.resolve()}", soft_wrap=True)


def _report_folder(args: argparse.Namespace) -> Path | None:
    """``--report DIR``, created before any trial runs (None without it); checks ``--video-trial``."""
    if args.report is None:
        if args.video_trial != 0 or args.no_video:
            raise ValueError("--video-trial/--no-video: only with --report DIR")
        return None
    if not args.all and not args.no_video and not 0 <= args.video_trial < args.trials:
        raise ValueError(f"--video-trial: expected a trial of this campaign, 0 to {args.trials - 1} (--trials {args.trials}), "
                         f"got {args.video_trial}")
    return make_output_folder(args.report, "--report")


def _run_all(args: argparse.Namespace) -> int:
    """``vismanip bench --all``: the leaderboard (:mod:`vismanip.bench.leaderboard`)."""
    from ..bench.leaderboard import leaderboard_entries, leaderboard_row

    if args.scenario is not None:
        raise ValueError(f"--all: runs every shipped scenario, expected no SCENARIO, got {args.scenario!r} "
                         "(--only SCENARIO/SKILL picks entries)")
    for option, given in (("--skill", args.skill is not None), ("--set", bool(args.set)), ("--link", args.link != "none"),
                          ("--object", bool(args.object))):
        if given:
            raise ValueError(f"{option}: not with --all (every skill runs with its defaults, with the arm in this process)")
    check_count("--trials", args.trials)
    check_count("--seed", args.seed, 0)
    check_count("--workers", args.workers)
    try:
        entries = leaderboard_entries(args.only)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None
    folder = trials_folder_for(args.json) if args.json else None
    campaign = _campaign_options(args, None)
    report = _report_folder(args)
    if folder is not None and not args.resume and folder.is_dir() and any(folder.iterdir()):
        raise ValueError(f"--all: {str(folder)!r} holds the trials of an interrupted leaderboard: continue it with "
                         "--resume, or delete the folder to start again")
    executor = campaign["executor"]
    if isinstance(executor, str):
        from ..bench.executors import make_executor

        executor = make_executor(executor, args.workers)
    rows, per_trial = [], {}
    with executor:
        for entry in entries:
            scenario = with_calibration(load_scenario(entry.scenario), args)
            trials_file = None if folder is None else folder / f"{entry.scenario}--{entry.skill}.trials.jsonl"
            try:
                result = campaign_with_progress(scenario, entry.skill, args.trials, args.seed, args.workers,
                                                quiet=args.quiet, executor=executor, trials_file=trials_file,
                                                resume=bool(args.resume and trials_file is not None and trials_file.exists()))
            except KeyboardInterrupt as exc:
                console.print(f"{entry.name}:", end=" ")
                return _interrupted(exc, folder)
            rows.append(leaderboard_row(entry, result))
            per_trial[entry.name] = [{k: t[k] for k in ("index", "success", "reason", "outcome", "error_m")}
                                     for t in result.as_dict()["per_trial"]]
    board = leaderboard_table(rows, args.trials, args.seed)
    console.print(board)
    checks, real = [], None
    if not args.no_real_data:
        from ..bench.real_data import run_real_data_checks

        checks = [c.as_dict() for c in run_real_data_checks()]
        real = real_data_table(checks)
        console.print(real)
    title = f"vismanip bench --all: {args.trials} trials per entry, seed {args.seed}"
    plot = path = None
    if args.json or report is not None:
        from ..viz.leaderboard import plot_leaderboard

        plot = plot_leaderboard(Path(args.json).with_suffix(".png") if args.json else report / "leaderboard.png", rows,
                                title=title, real_data=checks)
    if args.json:
        path = write_json(args.json, {**provenance(), "trials": args.trials, "seed": args.seed,
                                      "executor": executor.as_dict(), "plot": plot.name, "leaderboard": rows,
                                      "real_data": checks, "per_trial": per_trial})
        for entry in entries:  # every trial is in the results now
            (folder / f"{entry.scenario}--{entry.skill}.trials.jsonl").unlink(missing_ok=True)
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
        console.print(f"results written to {path}, plot to {plot}")
    if report is not None:
        from ..viz.report import write_html_report
        from ._report import table_from_rich

        tables = [table_from_rich(board, "Leaderboard")] + ([table_from_rich(real, "Real data")] if real is not None else [])
        page = write_html_report(report, title, meta=provenance(), tables=tables,
                                 images=[(plot, "success rates with their 95 % Wilson intervals; below: the real-data checks")],
                                 files=[] if path is None else [(path, f"{path.name} (the leaderboard)")])
        console.print(f"report: {page.resolve()}", soft_wrap=True)
    return 0


def trials_folder_for(json_path) -> Path:
    """Where ``--all --json OUT.json`` keeps each entry's trials file: ``OUT.trials/``."""
    p = Path(json_path)
    return p.with_name((p.stem if p.suffix == ".json" else p.name) + ".trials")


def real_data_table(checks: list[dict]) -> Table:
    """The leaderboard's second panel as a table: each real-data check's measured value against
    its published reference (:mod:`vismanip.bench.real_data`)."""
    t = Table(title="real data: the package's front ends against published values")
    t.caption = ("pass: |measured - reference| <= tolerance (the publisher's, else the package tests' bound); "
                 "where each reference is published: the JSON's real_data")
    for name, justify in (("check", "left"), ("measured", "right"), ("reference", "right"), ("tolerance", "right"),
                          ("pass", "center")):
        t.add_column(name, justify=justify)
    for c in checks:
        unit = "" if c["unit"] == "1" else f" {c['unit']}"
        t.add_row(f"{c['group']}: {c['quantity']}", f"{c['measured']:.5g}{unit}", f"{c['reference']:.5g}{unit}",
                  f"{c['tolerance']:.3g}{unit}", "yes" if c["passed"] else "NO")
    return t


def leaderboard_table(rows: list[dict], trials: int, seed: int) -> Table:
    """The leaderboard as a table: success with its Wilson interval, the task's headline distance,
    the skill's compute per frame and the wall time per episode."""
    t = Table(title=f"leaderboard: {trials} trials per entry (the same for every skill of a scenario), seed {seed}")
    t.caption = "success: rate (95 % Wilson interval); error: median of the task's headline distance"
    for name, justify in (("scenario", "left"), ("skill", "left"), ("success", "right"), ("error", "right"),
                          ("compute/frame", "right"), ("wall/episode", "right")):
        t.add_column(name, justify=justify)
    for r in rows:
        lo, hi = r["ci95"]
        err = "-" if r["error_m_median"] is None else f"{r['error_m_median'] * 1e3:.3g} mm ({r['error_label']})"
        cpf = "-" if r["compute_per_frame_ms_median"] is None else f"{r['compute_per_frame_ms_median']:.2f} ms"
        wall = "-" if r["wall_s_per_episode_median"] is None else f"{r['wall_s_per_episode_median']:.2f} s"
        t.add_row(r["scenario"], r["skill"] + (" (oracle)" if r["oracle"] else ""),
                  f"{r['successes']}/{r['trials']} {r['success_rate']:.2f} ({lo:.2f}-{hi:.2f})", err, cpf, wall)
    return t
