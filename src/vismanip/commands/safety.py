"""``vismanip safety``: the safety campaign, many short episodes of random commands of every kind
against the lab's arms, cameras off (issue 16).

Example::

    vismanip safety --episodes 10000 --seed 0 --workers 2 --json safety.json

Each episode takes one of the lab's arms (the Panda of ``standard``, the CRS A255 of
``kinect-intercept``, the OpenManipulator-X of ``toss``) at its ready posture and sends it, every
control period, random velocity, position, trajectory, torque and empty commands (and gripper
openings), far beyond the limits. It prints what the limit stages clipped, the violations that
reached the arm (the servo's reference outside the joint range or beyond the speed or
acceleration limit, a torque beyond a motor's: the target is zero), the safety monitor's stops
by kind and by the command the arm was under, and any exception (the target is none).
"""

from __future__ import annotations

import argparse

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from ._common import check_count, console, provenance, write_json
from ._text import finish_help

NAME = "safety"
HELP = "safety campaign: random commands of every kind against the lab's arms; violations and safety stops"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=10000, metavar="N", help="episodes to run (default 10000)")
    parser.add_argument("--duration-s", type=float, default=0.2, metavar="T", help="length of each episode, s (default 0.2)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    parser.add_argument("--workers", type=int, default=1, metavar="W", help="parallel processes (default 1)")
    parser.add_argument("--torque-speed-line", action="store_true",
                        help="the motors follow their torque-speed line (drive.torque_speed_line) instead of the stall torque")
    parser.add_argument("--kinds", default="velocity,position,trajectory,torque,empty", metavar="K,K",
                        help="the command kinds drawn (comma-separated; default every kind: "
                             "velocity,position,trajectory,torque,empty)")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="write the summary and every stopped or failed episode as JSON to PATH")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    finish_help(parser, __doc__)


def run(args: argparse.Namespace) -> int:
    check_count("--episodes", args.episodes)
    check_count("--seed", args.seed, 0)
    check_count("--workers", args.workers)
    if not args.duration_s > 0:
        raise ValueError(f"--duration-s: expected a duration > 0 s, got {args.duration_s}")
    from ..bench.executors import LocalExecutor
    from ..bench.stress import StressJob, summarise

    try:
        job = StressJob(seed=args.seed, duration_s=args.duration_s, torque_speed_line=args.torque_speed_line,
                        kinds=tuple(k.strip() for k in args.kinds.split(",") if k.strip()))
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None
    episodes = []
    with Progress(TextColumn("[bold]safety campaign[/]"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), console=console, disable=args.quiet) as progress:
        bar = progress.add_task("episodes", total=args.episodes)
        with LocalExecutor(args.workers) as ex:
            for e in ex.run(job, list(range(args.episodes)), batch_size=max(1, min(50, args.episodes // (4 * args.workers)))):
                episodes.append(e)
                progress.update(bar, completed=len(episodes))
    episodes.sort(key=lambda e: e["index"])
    summary = summarise(episodes)
    console.print(_table(summary, args))
    if args.json:
        # every episode that ended otherwise than by its time (a stop, an exception) in full; the rest
        # are in the summary (a 10,000-episode file stays small)
        notable = [e for e in episodes if e["stop"] is not None or e["exception"]]
        path = write_json(args.json, {**provenance(), "seed": args.seed, "duration_s": args.duration_s, "kinds": list(job.kinds),
                                      "torque_speed_line": args.torque_speed_line, "summary": summary,
                                      "episodes_stopped_or_failed": [{k: e[k] for k in ("index", "scenario", "robot", "stop",
                                                                                         "stopped_under", "exception") if k in e}
                                                                     for e in notable]})
        console.print(f"results written to {path}", soft_wrap=True)
    return 0


def _table(s: dict, args: argparse.Namespace) -> Table:
    t = Table(title=f"safety campaign: {s['episodes']} episodes of {args.duration_s} s, seed {args.seed}")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_row("episodes by arm", ", ".join(f"{k}: {v}" for k, v in s["episodes_by_robot"].items()))
    t.add_row("simulated time", f"{s['simulated_s']:.0f} s")
    t.add_row("command segments by kind", ", ".join(f"{k}: {v}" for k, v in s["command_segments_by_kind"].items()))
    t.add_row("control periods (clipped)", f"{s['control_periods']} ({s['periods_clipped']})")
    t.add_row("clips by limit", ", ".join(f"{k}: {v}" for k, v in s["clips_by_limit"].items()) or "none")
    t.add_row("violations reaching the arm", f"{s['violations_reaching_the_arm_total']} ("
              + ", ".join(f"{k}: {v}" for k, v in s["violations_reaching_the_arm"].items()) + ")")
    t.add_row("safety stops (measured)", f"{s['safety_stops_total']} ("
              + (", ".join(f"{k}: {v}" for k, v in s["safety_stops_by_check"].items()) or "none") + ")")
    t.add_row("  under which command", ", ".join(f"{k}: {v}" for k, v in s["safety_stops_by_command_kind"].items()) or "-")
    t.add_row("exceptions", str(len(s["exceptions"])))
    t.add_row("CPU per episode (median)", f"{1e3 * s['cpu_s_per_episode_median']:.1f} ms" if s["cpu_s_per_episode_median"] else "-")
    return t
