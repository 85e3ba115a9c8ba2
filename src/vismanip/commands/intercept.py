"""``vismanip intercept``: the thesis' comparison (papers/004, Ch. IV) on the embedded lab.

Example::

    vismanip intercept --trials 20 --workers 2 --out out/intercept

runs ``intercept-blur`` (velocity from the motion blur of the first frame, the arm moves at
once) and ``intercept-two-frame`` (velocity from two frames, the arm moves after the second)
on the same throws of the ``kinect-intercept`` scenario (same seed: the same throws), prints
the comparison and writes into the output folder:

- ``results.json``: both campaigns (per-trial outcomes, velocity errors, miss distances) and
  the comparison (success rates, their ratio);
- ``episode.mp4``: one ``intercept-blur`` episode in 8x slow motion, the outside view beside
  the Kinect's RGB image with the detected blur streak (cyan), the estimated velocity (red
  arrow: the displacement in 80 ms, projected into the image) and the predicted interception
  point (green cross) drawn on it;
- ``paths.png``: that episode's cup and paddle paths;
- ``blur_error.png``: the blur estimator's speed error on lab-rendered frames of the cup
  moving at known speeds (2-7 m/s) across the image, against speed and against direction
  (:func:`vismanip.bench.intercept_study.blur_study`), and ``blur_study.json`` with the numbers.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from ..bench.intercept_study import intercept_breakdown
from ..bench.metrics import median_or_none
from ..bench.scenario import load_scenario, scenario_names
from ..runtime import ReportKey
from ._common import campaign_with_progress, check_campaign_args, check_count, console, make_output_folder, write_json
from ._text import finish_help

NAME = "intercept"
HELP = "intercept a thrown cup from one RGB-D frame (motion blur) vs two frames, on the CRS arm (papers/004)"

SKILLS = ("intercept-blur", "intercept-two-frame")


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario", default="kinect-intercept", metavar="SCENARIO",
        help=f"a shipped scenario ({', '.join(scenario_names())}) or a scenario TOML path (default: kinect-intercept)",
    )
    parser.add_argument("--trials", type=int, default=20, metavar="N", help="throws per skill (default 20; a count, no unit)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed: both skills get the same throws (no unit)")
    parser.add_argument(
        "--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), metavar="W",
        help="parallel worker processes (a count; default: up to 2)",
    )
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default: vismanip-out/intercept-<date-time>)")
    parser.add_argument("--video-trial", type=int, default=0, metavar="I", help="trial recorded as video and path plot (an index)")
    parser.add_argument("--no-video", action="store_true", help="skip the video and the path plot")
    parser.add_argument(
        "--study-directions", type=int, default=8, metavar="N",
        help="directions per speed in the blur study (a count; 0 skips the study; speeds 2-7 m/s in 1 m/s steps)",
    )
    parser.add_argument(
        "--study-depth", type=float, nargs=2, default=(0.95, 1.6), metavar=("MIN", "MAX"),
        help="depth range of the cup in the blur study, m (default 0.95 1.6; the near half of the "
        "working volume is at 0.54-0.81 m)",
    )
    parser.add_argument("--json", metavar="PATH", default=None, help="also write results.json to PATH")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    finish_help(parser, __doc__)


def _med(values) -> float | None:
    return median_or_none([v for v in values if v is not None and math.isfinite(v)])


def _summary(result) -> dict:
    d = result.as_dict()
    trials = result.per_trial
    serr = [t.metrics.get("speed_error_measured_axes") for t in trials]
    start = [
        (t.skill_report.get(ReportKey.T_MOTION_START_S) - t.skill_report.get(ReportKey.T_FIRST_DETECTION_S))
        if t.skill_report.get(ReportKey.T_MOTION_START_S) is not None and t.skill_report.get(ReportKey.T_FIRST_DETECTION_S) is not None
        else None
        for t in trials
    ]
    return {
        "skill": result.skill,
        "trials": result.trials,
        "successes": result.successes,
        "success_rate": result.success_rate,
        "ci95": list(result.ci95),
        "reasons": result.reasons(),
        "miss_distance_m_median": _med([t.metrics.get("miss_distance_m") for t in trials]),
        "first_estimate_speed_error_abs_median": _med([abs(x) for x in serr if x is not None]),
        "motion_start_after_first_detection_s_median": _med(start),
        "clipped_commands_total": d["clipped_commands_total"],
        "wall_s": result.wall_s,
        "breakdown": intercept_breakdown(d["per_trial"]),
    }


def comparison_table(summaries: list[dict], ratio: float | None, scenario_name: str = "kinect-intercept") -> Table:
    t = Table(title=f"{scenario_name}: one frame (motion blur) vs two frames")
    t.add_column("quantity")
    for s in summaries:
        t.add_column(s["skill"], justify="right")

    def fmt(x, scale=1.0, unit="", digits=3):
        return "-" if x is None else f"{x * scale:.{digits}g}{unit}"

    t.add_row("trials", *[str(s["trials"]) for s in summaries])
    t.add_row("interceptions", *[str(s["successes"]) for s in summaries])
    t.add_row(
        "success rate (95% CI)",
        *[f"{s['success_rate']:.3f} ({s['ci95'][0]:.2f}-{s['ci95'][1]:.2f})" for s in summaries],
    )
    t.add_row("outcomes", *[", ".join(f"{k}: {v}" for k, v in s["reasons"].items()) for s in summaries])
    t.add_row("median miss distance", *[fmt(s["miss_distance_m_median"], 1000, " mm") for s in summaries])
    t.add_row("median |speed error| of the first estimate", *[fmt(s["first_estimate_speed_error_abs_median"], 100, " %") for s in summaries])
    t.add_row("median motion start after first detection", *[fmt(s["motion_start_after_first_detection_s_median"], 1000, " ms") for s in summaries])
    def subset(s, key):
        b = s["breakdown"].get(key)
        return "-" if not b or not b["trials"] else f"{b['successes']}/{b['trials']}"

    t.add_row("on throws inside the volume and in reach after t", *[subset(s, "reachable") for s in summaries])
    t.add_row("on throws that are not", *[subset(s, "not_reachable") for s in summaries])
    if "table7_rows" in summaries[0]["breakdown"]:
        t.add_row(
            "mean over Table 7's rows (thesis: 0.84)",
            *[fmt(s["breakdown"]["table7_row_mean_success_rate"]) for s in summaries],
        )
    spread = summaries[0]["breakdown"].get("velocity_spread")
    if spread:
        t.add_row(
            "throw velocity RMS x / y / z",
            " / ".join(f"{x:.1f}" for x in spread["rms_mps"]) + " m/s",
            "Table 7: " + " / ".join(f"{x:.1f}" for x in spread["table7_rms_mps"]),
        )
    t.add_row("clipped commands (all trials)", *[str(s["clipped_commands_total"]) for s in summaries])
    t.add_row("campaign wall time", *[fmt(s["wall_s"], 1, " s") for s in summaries])
    if ratio is not None:
        t.add_row("ratio of success rates (blur / two-frame)", f"{ratio:.3f}", "")
    return t


OBSERVER_RATE_HZ = 240.0  # the outside view of the recorded episode (it lasts about 0.3 s)
VIDEO_FPS = 30.0  # so the video plays 8x slower than real time


def _check_args(args: argparse.Namespace, scenario) -> None:
    """A ValueError naming the option when the scenario or an argument is not usable (before
    any folder is made or any episode runs)."""
    if scenario.task != "intercept":
        raise ValueError(f"--scenario: {scenario.name!r} is not an interception scenario (task = {scenario.task!r})")
    for skill in SKILLS:
        check_campaign_args(scenario, skill, args.trials, args.seed, args.workers)
    check_count("--study-directions", args.study_directions, 0)
    lo, hi = args.study_depth
    if not 0.0 < lo < hi:
        raise ValueError(f"--study-depth: expected 0 < MIN < MAX (m), got {lo} {hi}")
    if not args.no_video and not 0 <= args.video_trial < args.trials:
        raise ValueError(f"--video-trial: expected a trial of this campaign, 0 to {args.trials - 1} (--trials {args.trials}), "
                         f"got {args.video_trial}")


def _compare_skills(scenario, args: argparse.Namespace) -> dict:
    """Both skills' campaigns on the same throws, printed as the comparison table; the results
    document (``results.json``) without the recorded trial and the blur study."""
    results = {}
    for skill in SKILLS:
        results[skill] = campaign_with_progress(scenario, skill, args.trials, args.seed, args.workers, quiet=args.quiet)
    summaries = [_summary(results[s]) for s in SKILLS]
    rb, rt = summaries[0]["success_rate"], summaries[1]["success_rate"]
    ratio = rb / rt if rt > 0 else None
    console.print(comparison_table(summaries, ratio, scenario.name))
    return {
        "scenario": scenario.name,
        "seed": args.seed,
        "comparison": {"summaries": summaries, "ratio_blur_over_two_frame": ratio, "thesis_success_rate": 21 / 25},
        "campaigns": {s: results[s].as_dict() for s in SKILLS},
    }


def _record_episode(scenario, args: argparse.Namespace, out: Path, written: list[str]) -> dict:
    """Record trial ``--video-trial`` of ``intercept-blur``: ``episode.mp4`` and, when the
    recording has the cup and paddle paths, ``paths.png`` (appended to ``written``). Returns
    the trial's outcome for ``results.json``."""
    from ..bench.campaign import build_world, run_trial
    from ..tasks.intercept import detection_camera
    from ..sim.camera import intrinsics_of
    from ..sim.scene import camera_mount_T
    from ..viz.intercept_plots import interception_overlay
    from ..viz.video import side_by_side_video

    world = build_world(scenario, args.seed)
    # the campaign's own trial (the same throw and randomness), recorded
    tr, ep = run_trial(scenario, SKILLS[0], args.video_trial, args.seed, world, record=True, observer_rate_hz=OBSERVER_RATE_HZ)
    rec = ep.recording
    cam_cfg = detection_camera(scenario)
    frames = rec.camera_frames.get(cam_cfg.name, [])
    overlay = interception_overlay(tr.skill_report, intrinsics_of(cam_cfg), camera_mount_T(cam_cfg))
    side_by_side_video(
        out / "episode.mp4", rec.observer, frames, fps=VIDEO_FPS,
        camera_title=f"Kinect RGB, {OBSERVER_RATE_HZ / VIDEO_FPS:.0f}x slow", overlay=overlay,
    )
    truth = ep.metrics.get("truth") or {}
    if rec.tool_m and truth.get("cup_m"):
        _plot_recorded_paths(out / "paths.png", scenario, tr, rec, truth)
        written.append("paths.png")
    written.append("episode.mp4")
    world.close()
    return {"index": tr.index, "success": tr.success, "reason": tr.reason}


def _plot_recorded_paths(path: Path, scenario, tr, rec, truth: dict) -> None:
    """:func:`vismanip.viz.intercept_plots.plot_intercept_paths` of a recorded trial, from the first recorded cup position after the
    launch (before it, the cup is parked)."""
    from ..tasks.intercept import working_volume_of
    from ..viz.intercept_plots import plot_intercept_paths

    t_launch = float(tr.task.get("launch_time_s", 0.0))
    t0 = min((t for t in truth["t_s"] if t >= t_launch - 1e-9), default=t_launch)
    ts = np.array([t for t in rec.t_s if t >= t0])
    P = np.asarray(truth["cup_m"])
    cup = np.array([[np.interp(t, truth["t_s"], P[:, k]) for k in range(3)] for t in ts])
    tool = np.array([p for t, p in zip(rec.t_s, rec.tool_m) if t >= t0])
    plot_intercept_paths(
        path, ts, cup, tool, working_volume_of(scenario),
        title=f"intercept-blur, trial {tr.index}: {tr.reason}", contact_s=tr.metrics.get("contact_time_s"),
        deadline_s=tr.skill_report.get(ReportKey.T_DEADLINE_S),
    )


def _run_blur_study(scenario, args: argparse.Namespace, out: Path, written: list[str]) -> dict:
    """The blur estimator on lab-rendered frames: ``blur_study.json`` and ``blur_error.png``
    (appended to ``written``) and a printed line; returns the study's numbers without its rows."""
    from ..bench.intercept_study import blur_study
    from ..viz.intercept_plots import plot_blur_study

    rows = blur_study(
        scenario, directions_deg=tuple(np.linspace(0.0, 360.0, args.study_directions, endpoint=False)), seed=args.seed,
        depth_range_m=tuple(args.study_depth),
    )
    errs = [r.speed_error for r in rows]
    ok = [e for e in errs if math.isfinite(e)]
    study = {
        "frames": len(rows),
        "measured": len(ok),
        "median_abs_speed_error": float(np.median(np.abs(ok))) if ok else None,
        "median_speed_error": float(np.median(ok)) if ok else None,
        "depth_range_m": list(args.study_depth),
        "rows": [r.__dict__ for r in rows],
    }
    write_json(out / "blur_study.json", study)
    plot_blur_study(out / "blur_error.png", rows)
    written += ["blur_study.json", "blur_error.png"]
    if ok:
        console.print(
            f"blur estimator on {len(rows)} lab-rendered frames (2-7 m/s): median |speed error| "
            f"{100 * study['median_abs_speed_error']:.2f} % ({len(ok)} measured)"
        )
    return {k: v for k, v in study.items() if k != "rows"}


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip intercept``; returns the exit status."""
    scenario = load_scenario(args.scenario)
    _check_args(args, scenario)
    out = make_output_folder(args.out or Path("vismanip-out") / time.strftime("intercept-%Y%m%d-%H%M%S"))
    data = _compare_skills(scenario, args)
    written = ["results.json"]
    if not args.no_video:
        data["recorded_trial"] = _record_episode(scenario, args, out, written)
    if args.study_directions > 0:
        data["blur_study"] = _run_blur_study(scenario, args, out, written)
    write_json(out / "results.json", data)
    if args.json:
        write_json(args.json, data)
    console.print(f"outputs in [bold]{out.resolve()}[/]: " + ", ".join(written))
    return 0
