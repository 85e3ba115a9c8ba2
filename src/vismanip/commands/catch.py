"""``vismanip catch``: the main job, a simulated catching campaign on the embedded lab.

Runs the best available catching skill on the ``standard`` scenario (or ``--skill``), prints a
table, and writes into an output folder: ``results.json`` (the campaign), ``episode.mp4`` (one
episode: the outside view beside the robot camera's view), ``paths.png`` (ball and cup paths
of that episode) and the skill's own plots when it has any. The folder is named at the end.
``--report DIR`` also writes ``DIR/index.html``, a page to open in a browser with the tables, the
plots, the video and links to the JSON (the files are copied beside it).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path


from ..bench.scenario import load_scenario, scenario_names
from ..skills import best_catching_skill, skill_names, skill_task_kinds, skills_for_task
from ..viz.plots import plot_curves
from ._common import (
    campaign_with_progress,
    check_campaign_args,
    console,
    make_output_folder,
    summary_table,
    write_json,
)
from ._report import campaign_report, per_trial_table, record_trial, table_from_rich
from ._text import finish_help

NAME = "catch"
HELP = "simulated catching campaign on the embedded MuJoCo lab (the main job)"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario", default="standard", metavar="SCENARIO",
        help=f"a shipped scenario ({', '.join(scenario_names())}) or a scenario TOML path (default: standard)",
    )
    parser.add_argument(
        "--skill", default=None, metavar="NAME",
        help="catching skill (default: the best vision catcher, catch-mono, on a catch scenario; on a scenario of "
        "another task kind its default skill); one of: " + ", ".join(skill_names()),
    )
    parser.add_argument("--trials", type=int, default=20, metavar="N", help="number of throws (default 20)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    parser.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1), metavar="W", help="parallel processes (default: CPUs)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default: vismanip-out/catch-<date-time>)")
    parser.add_argument("--video-trial", type=int, default=0, metavar="I", help="which trial to record as video and plots (default 0)")
    parser.add_argument("--no-video", action="store_true", help="skip the video and plots of one episode")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--report", default=None, metavar="DIR",
                        help="also write an HTML report DIR/index.html (tables, plots, the episode video, links to the "
                             "JSON; the files are copied into DIR): open it in a browser")
    finish_help(parser, __doc__)


def _choose_skill(skill: str | None, scenario) -> tuple[str, str | None]:
    """``--skill``, else the best vision catcher where it fits the scenario's task kind, else
    the scenario's default skill; with a note to print (or None)."""
    if skill:
        return skill, None
    best, note = best_catching_skill()
    kinds = skill_task_kinds(best)
    if kinds is None or scenario.task in kinds:
        return best, note
    return scenario.default_skill, (f"{scenario.name} is a {scenario.task} scenario: running its default skill "
                                    f"{scenario.default_skill} (skills that fit: {', '.join(skills_for_task(scenario.task))})")


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    skill, note = _choose_skill(args.skill, scenario)
    check_campaign_args(scenario, skill, args.trials, args.seed, args.workers)
    if not args.no_video and not 0 <= args.video_trial < args.trials:
        raise ValueError(f"--video-trial: expected a trial of this campaign, 0 to {args.trials - 1} (--trials {args.trials}), "
                         f"got {args.video_trial}")
    if note:
        console.print(f"[yellow]{note}[/]")
    out = make_output_folder(args.out or Path("vismanip-out") / time.strftime("catch-%Y%m%d-%H%M%S"))
    report = make_output_folder(args.report, "--report") if args.report else None
    result = campaign_with_progress(scenario, skill, args.trials, args.seed, args.workers, quiet=args.quiet)
    summary = summary_table(result, title=f"vismanip catch: {scenario.name}, skill {skill}")
    console.print(summary)
    data = result.as_dict()
    written = ["results.json"]
    pred = data.get("prediction")
    if pred and pred.get("by_lead"):
        written += _prediction_outputs(out, data)
    if not args.no_video:
        data["recorded_trial"], files = record_trial(scenario, skill, args.video_trial, args.seed, out)
        written += files
    write_json(out / "results.json", data)
    console.print(f"outputs in [bold]{out.resolve()}[/]: " + ", ".join(written))
    if report is not None:
        page = campaign_report(report, f"vismanip catch: {scenario.name}, skill {skill}", data,
                               [table_from_rich(summary, "Summary"), per_trial_table(data)], out, written,
                               files=[(out / f, f) for f in written if f.endswith(".json")])
        console.print(f"report: {page.resolve()}", soft_wrap=True)
    return 0


def _prediction_outputs(out: Path, data: dict) -> list[str]:
    """Catch-point prediction error against time before arrival, with its bound (JSON + plot)."""
    by = data["prediction"]["by_lead"]
    leads = sorted(by, key=float)
    curve = {
        "lead_time_s": [float(k) for k in leads],
        "error_median_m": [by[k]["error_median_m"] for k in leads],
        "error_p90_m": [by[k]["error_p90_m"] for k in leads],
        "bound_median_m": [by[k]["bound_median_m"] for k in leads],
        "detector_sigma_px": data["prediction"]["detector_sigma_px_median"],
        "per_trial": [
            {"index": t["index"], "by_lead": (t.get("metrics", {}).get("prediction") or {}).get("by_lead")}
            for t in data["per_trial"]
        ],
    }
    write_json(out / "prediction_error.json", curve)
    x = curve["lead_time_s"]
    curves = {
        "median error": (x, [1000 * v for v in curve["error_median_m"]]),
        "90th percentile error": (x, [1000 * v for v in curve["error_p90_m"]]),
        "median Cramér-Rao bound": (x, [1000 * v if v is not None else float("nan") for v in curve["bound_median_m"]]),
    }
    plot_curves(out / "prediction_error.png", curves, "time before arrival (s)", "catch-point error (mm)",
                title="catch-point prediction error vs time before arrival", logy=True, invert_x=True)
    return ["prediction_error.json", "prediction_error.png"]
