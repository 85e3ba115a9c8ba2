"""``vismanip aerial``: one aerial grasp of the bar, with video and plots.

Examples::

    vismanip aerial
    vismanip aerial --skill aerial-pbvs --trial 3 --seed 2
    vismanip aerial --set use_cog=false --out cog-off

Runs trial ``--trial`` of the ``aerial-bar`` scenario (the same start, wind and gusts as
``vismanip bench aerial-bar`` with that seed): a multirotor carrying an OpenManipulator-X
grasps a bar on two supports from its onboard camera and lifts it (papers/000, "Aerial Visual
Manipulation"). Prints the physical score (both fingers on the bar, lifted 5 cm for 0.5 s, the
vehicle never touching anything) and writes into an output folder ``episode.mp4`` (the outside
view beside the onboard camera, with the detected markers as dots and the carried points the
servo drives onto them as rings, and the hand camera), ``task_errors.png`` (every task's
error against time), ``attitude.png`` (the vehicle's tilt and the arm's centre-of-gravity
offset from the vehicle's axis) and ``result.json``. Exit status 0 (whatever the outcome), 2
for bad arguments.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from ..bench.campaign import run_recorded_trial
from ..bench.scenario import load_scenario
from ..runtime import ReportKey
from ..skills import skill_names
from ._common import (check_campaign_args, check_count, console, make_output_folder, parse_options, report_outputs,
                      write_json)
from ._text import finish_help

NAME = "aerial"
HELP = "a multirotor with an arm grasps a bar from its onboard camera (papers/000, ARCAS), with video and plots"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="aerial-bar", metavar="SCENARIO", help="an aerial-bar scenario name or TOML path")
    parser.add_argument("--skill", default="aerial-moments", metavar="NAME",
                        help="aerial skill: " + ", ".join(n for n in skill_names() if n.startswith("aerial")))
    parser.add_argument("--trial", type=int, default=0, metavar="I", help="which trial of the campaign (start and wind), default 0")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a skill option (repeatable), e.g. --set use_cog=false for an ablation")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default: vismanip-out/aerial-<date-time>)")
    parser.add_argument("--no-video", action="store_true", help="skip the video")
    finish_help(parser, __doc__)


def _table(ep, skill: str) -> Table:
    m, r = ep.metrics, ep.skill_report
    t = Table(title=f"vismanip aerial: skill {skill}")
    t.add_column("quantity")
    t.add_column("value")

    def fmt(v, scale=1.0, unit=""):
        return "-" if v is None else f"{v * scale:.1f}{unit}"

    rows = [
        ("outcome", ("[green]" if ep.success else "[red]") + ep.reason + "[/]"),
        ("phases (start time, s)", ", ".join(f"{p} {tt:.1f}" for tt, p in r.get("phases", []))),
        ("bar lifted (max)", fmt(m.get("lift_m"), 100.0, " cm")),
        ("grasp offset at the close", fmt(m.get("grasp_offset_m"), 1000.0, " mm")),
        ("image error at the close", fmt(r.get("final_image_error_px"), 1.0, " px")),
        ("vehicle tilt, max / RMS", f"{m['max_tilt_deg']:.1f} / {m['rms_tilt_deg']:.1f} deg"),
        ("arm CoG offset from the axis, max / mean", f"{m['max_cog_offset_m'] * 100:.1f} / {m['mean_cog_offset_m'] * 100:.1f} cm"),
        ("episode (simulated / wall)", f"{ep.sim_s:.1f} s / {ep.wall_s:.1f} s"),
    ]
    if r.get(ReportKey.FAILURE_REASON):
        rows.append(("skill's reason", str(r[ReportKey.FAILURE_REASON])))
    for k, v in rows:
        t.add_row(k, v)
    return t


def _video(out: Path, scenario, ep) -> Path | None:
    from ..viz.overlays import episode_video

    return episode_video(out / "episode.mp4", ep.recording, ep.skill_report.get(ReportKey.OVERLAYS) or [],
                         [(c.name, c.rate_hz) for c in scenario.cameras])


def _plots(out: Path, ep) -> list[Path]:
    from ..viz.plots import plot_curves

    paths = []
    E = ep.skill_report.get("task_errors") or {}
    if E.get("t_s"):
        t = np.asarray(E["t_s"])
        curves = {k: (t, np.asarray(v, dtype=float) / max(np.nanmax(np.abs(v)), 1e-12)) for k, v in E.items() if k != "t_s"}
        paths.append(plot_curves(out / "task_errors.png", curves, "t (s)", "error / its largest value",
                                 title="every task's error (each scaled by its largest value)"))
    s = ep.metrics.get("series")
    if s:
        t = np.asarray(s["t_s"])
        paths.append(plot_curves(out / "attitude.png", {"vehicle tilt (deg)": (t, np.asarray(s["tilt_deg"])),
                                                        "arm CoG offset (cm)": (t, 100.0 * np.asarray(s["cog_offset_m"]))},
                                 "t (s)", "deg / cm", title="vehicle attitude and the arm's centre-of-gravity offset"))
    return paths


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if scenario.task != "aerial-bar":
        raise ValueError(f"--scenario: {scenario.name!r} is a {scenario.task!r} scenario, not an aerial-bar scenario")
    options = parse_options(args.set)
    check_campaign_args(scenario, args.skill, 1, args.seed, 1, options)
    check_count("--trial", args.trial, 0)
    out = make_output_folder(args.out or Path("vismanip-out") / time.strftime("aerial-%Y%m%d-%H%M%S"))
    ep, _ = run_recorded_trial(scenario, args.skill, args.trial, args.seed, skill_options={"record_errors": True, **options})
    console.print(_table(ep, args.skill))
    d = ep.as_dict()
    d["skill_report"] = {k: v for k, v in d["skill_report"].items() if k != ReportKey.OVERLAYS}
    write_json(out / "result.json", {"scenario": scenario.name, "skill": args.skill, "trial": args.trial, "seed": args.seed,
                                     "episode": d})
    report_outputs(out, None if args.no_video else _video(out, scenario, ep), _plots(out, ep))
    return 0
