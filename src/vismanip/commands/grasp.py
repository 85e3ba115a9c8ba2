"""``vismanip grasp``: one grasp of an object nobody modelled, on the tabletop lab, with video.

Examples::

    vismanip grasp
    vismanip grasp --skill grasp-stereo --set first_stage=epipolar --trial 3
    vismanip grasp --object my_mug.obj --texture my_mug.png --mass 0.3

Runs trial ``--trial`` of the ``tabletop`` scenario (the same clutter and target as ``vismanip
bench tabletop`` with that seed) with the best available vision grasp skill, or ``--skill``.
Prints what happened (the physical score: lifted 10 cm, held 2 s, shaken; the first stage's
in-view check), and writes into an output folder ``episode.mp4`` (the outside view beside the
wide eye-to-hand view with the person's click and the eye-in-hand view with what the skill saw:
the epipolar line, the tracked points, the projected quadric), ``result.json`` and the skill's
plots (the approach error against time, the quadric against views) when it reports them.
Exit status 0 (whatever the outcome), 2 for bad arguments.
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
from ._common import (
    add_object_options,
    check_campaign_args,
    check_count,
    console,
    make_output_folder,
    parse_options,
    report_outputs,
    scenario_with_objects,
    write_json,
)
from ._text import finish_help

NAME = "grasp"
HELP = "grasp an unmodelled object from a cluttered table after one click (SAM system, papers/001), with video"

#: vision grasp skills, best first; the oracle only when none is installed
GRASP_PREFERENCE = ("grasp-quadric", "grasp-stereo", "grasp-oracle")


def best_grasp_skill() -> tuple[str, str | None]:
    """The best installed grasp skill, and a note when it is the oracle."""
    for name in GRASP_PREFERENCE:
        if name in skill_names():
            return name, ("no vision grasp skill is installed: running the ORACLE, which reads the true mesh and pose"
                          if name == "grasp-oracle" else None)
    raise RuntimeError("no grasp skill is registered")


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="tabletop", metavar="SCENARIO", help="a grasp scenario name or TOML path (default: tabletop)")
    parser.add_argument("--skill", default=None, metavar="NAME",
                        help="grasp skill (default: the best available vision skill); one of: "
                        + ", ".join(n for n in skill_names() if n.startswith("grasp")))
    parser.add_argument("--trial", type=int, default=0, metavar="I", help="which trial of the campaign (placement and target), default 0")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a skill option (repeatable), e.g. --set first_stage=epipolar")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default: vismanip-out/grasp-<date-time>)")
    parser.add_argument("--no-video", action="store_true", help="skip the video")
    add_object_options(parser)
    finish_help(parser, __doc__)


def _table(ep, skill: str) -> Table:
    m = ep.metrics
    t = Table(title=f"vismanip grasp: skill {skill}")
    t.add_column("quantity")
    t.add_column("value")
    rows = [
        ("outcome", ("[green]" if ep.success else "[red]") + ep.reason + "[/]"),
        ("target", f"{m.get('target')} ({'textured' if m.get('target_textured') else 'plain'}), {m.get('n_objects')} objects on the table"),
        ("lifted (max)", f"{m.get('lift_max_m', 0.0) * 100:.1f} cm"),
        ("held", f"{m.get('held_s', 0.0):.2f} s"),
        ("shake (wrist swing)", f"{np.degrees(m.get('swing_rad', 0.0)):.0f} deg"),
        ("first stage: target in the hand view", str(m.get("first_stage_in_view", "n/a"))),
        ("clicks", str(m.get("clicks"))),
        ("time to lift", f"{m['time_to_lift_s']:.1f} s" if "time_to_lift_s" in m else "-"),
        ("episode (simulated / wall)", f"{ep.sim_s:.1f} s / {ep.wall_s:.1f} s"),
    ]
    if ep.skill_report.get(ReportKey.FAILURE_REASON):
        rows.append(("skill's reason", str(ep.skill_report[ReportKey.FAILURE_REASON])))
    for k, v in rows:
        t.add_row(k, v)
    return t


def _video(out: Path, scenario, ep) -> Path | None:
    from ..viz.overlays import episode_video

    opts = scenario.task_options
    rates = {c.name: c.rate_hz for c in scenario.cameras}
    names = [n for n in (opts.get("wide_camera", "wide"), opts.get("hand_camera", "hand")) if n in rates]
    return episode_video(out / "episode.mp4", ep.recording, ep.skill_report.get(ReportKey.OVERLAYS) or [],
                         [(n, rates[n]) for n in names])


def _plots(out: Path, ep) -> list[Path]:
    from ..viz.plots import plot_curves

    paths = []
    err = ep.skill_report.get(ReportKey.APPROACH_ERROR)
    if err:
        a = np.asarray(err, dtype=float)
        paths.append(plot_curves(out / "approach_error.png", {"|e| (object centre to the goal)": (a[:, 0], a[:, 1] * 1000.0)},
                                 "t (s)", "error (mm)", title="approach: exponential decrease (papers/001 Fig. 10)"))
    return paths


def run(args: argparse.Namespace) -> int:
    scenario = scenario_with_objects(load_scenario(args.scenario), args)
    if scenario.task != "grasp":
        raise ValueError(f"--scenario: {scenario.name!r} is a {scenario.task!r} scenario, not a grasp scenario")
    skill, note = (args.skill, None) if args.skill else best_grasp_skill()
    options = parse_options(args.set)
    check_campaign_args(scenario, skill, 1, args.seed, 1, options)
    check_count("--trial", args.trial, 0)
    if note:
        console.print(f"[yellow]{note}[/]")
    out = make_output_folder(args.out or Path("vismanip-out") / time.strftime("grasp-%Y%m%d-%H%M%S"))
    ep, task = run_recorded_trial(scenario, skill, args.trial, args.seed, skill_options=options)
    console.print(_table(ep, skill))
    write_json(out / "result.json", {"scenario": scenario.name, "skill": skill, "trial": args.trial, "seed": args.seed,
                                     "episode": ep.as_dict()})
    report_outputs(out, None if args.no_video else _video(out, scenario, ep), _plots(out, ep))
    return 0
