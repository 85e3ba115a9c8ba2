"""``vismanip stereo-plots``: the plots of the stereo catcher (papers/002, Figs. 5-8 and 11).

Example::

    vismanip stereo-plots --scenario stereo-standard --trial 0 --out plots/ --json plots/summary.json

runs trial ``--trial`` of a campaign with ``--seed`` (the same throw as ``vismanip bench``)
once with Case 1 (``catch-stereo-true-jacobian``) and once with Case 2 (``catch-stereo``),
and writes into ``--out``:

- ``u_right.png``: the u coordinate of the ball, of the head's target and of the head in the
  right image over time, Case 1 and Case 2 side by side (the paper's Figs. 7, 8 and 11);
- ``jacobian_error.png``: the relative Frobenius error of Case 2's estimated Jacobian over
  time, against the true one at the same joint positions;
- ``curves_left.png`` / ``curves_right.png``: the ball trajectory fitted by model 1 and by
  model 2 from the first n frames, for several n (Figs. 5-6), over the observed ball images
  and the true image of the path (Case 2's episode).

It prints a table of both episodes (outcome, catch error, Jacobian error after the
excitation) and writes it as JSON with ``--json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from ..bench.scenario import load_scenario, scenario_names
from ..bench.campaign import run_recorded_trial
from ..tasks.stereo_catch import camera_truth, jacobian_relative_error, options_of, true_feature_jacobian
from ..estimation.ballistics import BallisticModel, drag_constant
from ..estimation.image_trajectory import fit_model1, fit_model2, forgetting_weights
from ..runtime import ReportKey
from ..skills.catch_stereo import StereoCatchConfig
from ..viz.stereo_plots import plot_fitted_curves, plot_jacobian_error, plot_u_right
from ._common import write_json
from ._text import finish_help

NAME = "stereo-plots"
HELP = "plots of the two-camera catcher (papers/002 Figs. 5-8, 11): image u over time, Jacobian error, fitted curves"

console = Console()

CASES = (("Case 1 (true Jacobian)", "catch-stereo-true-jacobian"), ("Case 2 (estimated Jacobian)", "catch-stereo"))


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="stereo-standard", metavar="SCENARIO",
                        help=f"a stereo-catch scenario ({', '.join(scenario_names())}) or a TOML path (default stereo-standard)")
    parser.add_argument("--trial", type=int, default=0, metavar="I", help="trial index of the campaign (default 0)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    parser.add_argument("--frames", type=int, nargs="+", default=[8, 12, 16, 20, 24], metavar="N",
                        help="numbers of ball frames for the fitted-curve plots (default 8 12 16 20 24)")
    parser.add_argument("--out", default="stereo-plots", metavar="DIR", help="output folder (default stereo-plots)")
    parser.add_argument("--json", default=None, metavar="PATH", help="write the summary as JSON to PATH")
    finish_help(parser, __doc__)


def _series(history: list[dict], key: str, idx: int | None = None) -> np.ndarray:
    out = []
    for h in history:
        v = h.get(key)
        if v is None:
            out.append(np.nan)
        else:
            out.append(float(v[idx]) if idx is not None else float(v))
    return np.array(out)


def _true_image_path(scenario, task, cam: str) -> np.ndarray:
    b = scenario.ball
    model = BallisticModel(drag_constant(b.radius_m, b.mass_kg, b.drag_coefficient, b.air_density), scenario.physics.gravity)
    th = task.throw
    ts = np.linspace(0.0, th.flight_time_s, 300)
    P, _ = model.propagate(np.asarray(th.launch_position_m), np.asarray(th.launch_velocity_mps), ts)
    T, K = camera_truth(scenario)[cam]
    return np.array([K.project(T[:3, :3].T @ (p - T[:3, 3])) for p in P])


def _fits_over_frames(ball: np.ndarray, ns: list[int], cfg: StereoCatchConfig) -> dict[int, dict[int, np.ndarray | None]]:
    """Model 1 and model 2 fitted from the first n ball images, weights as in the skill."""
    tc = cfg.trajectory
    out: dict[int, dict[int, np.ndarray | None]] = {}
    for n in ns:
        if n > len(ball) or n < 3:
            continue
        uv = ball[:n]
        ages = np.arange(n)[::-1].astype(float)
        f1 = fit_model1(uv, forgetting_weights(ages, tc.forgetting_model1)) if n >= 5 else None
        f2 = fit_model2(uv, forgetting_weights(ages, tc.forgetting_model2))
        out[n] = {1: f1.curve.coeffs if f1 is not None and f1.success else None, 2: f2.curve.coeffs if f2.success else None}
    return out


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if scenario.task != "stereo-catch":
        raise ValueError(f"scenario {scenario.name!r} is not a stereo-catch scenario (task = {scenario.task!r})")
    if args.trial < 0:
        raise ValueError(f"--trial must be >= 0, got {args.trial}")
    opts = options_of(scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    panels: list[dict[str, Any]] = []
    summary: dict[str, Any] = {"scenario": scenario.name, "trial": args.trial, "seed": args.seed, "episodes": {}}
    case2: tuple[Any, Any] | None = None
    for label, skill in CASES:
        ep, task = run_recorded_trial(scenario, skill, args.trial, args.seed, skill_options={"report_history": True})
        rep = ep.skill_report
        H = rep.get(ReportKey.HISTORY, [])
        t = _series(H, "t_s")
        t_arrival = task.launch_delay_s + task.throw.flight_time_s
        panels.append({
            "label": f"{label}: {ep.reason}", "t_s": t, "u_ball": _series(H, "ball_R", 0), "u_target": _series(H, "u_d", 4),
            "u_head": _series(H, "u", 4), "t_launch_s": task.launch_delay_s, "t_arrival_s": t_arrival,
        })
        summary["episodes"][skill] = {
            "success": ep.success, "reason": ep.reason, "catch_error_m": ep.metrics.get("catch_error_m"),
            "jacobian_error_after_excitation": ep.metrics.get("jacobian_error_after_excitation"),
            "t_servo_s": rep.get(ReportKey.T_SERVO_S), "t_freeze_s": rep.get(ReportKey.T_FREEZE_S),
            "t_switch_model1_s": rep.get(ReportKey.T_SWITCH_MODEL1_S),
        }
        if skill == "catch-stereo":
            case2 = (ep, task)
    files = [plot_u_right(out / "u_right.png", panels, title=f"{scenario.name}, trial {args.trial}: u in the right image")]
    ep, task = case2
    H = ep.skill_report[ReportKey.HISTORY]
    tj, ej = [], []
    for h in H:
        if h.get("J") is None:
            continue
        tj.append(h["t_s"])
        ej.append(jacobian_relative_error(np.asarray(h["J"]), true_feature_jacobian(scenario, np.asarray(h["theta"]))))
    summary["jacobian_error_series"] = {"t_s": tj, "relative_error": ej}
    files.append(plot_jacobian_error(out / "jacobian_error.png", tj, ej, task.launch_delay_s, task.launch_delay_s + task.throw.flight_time_s,
                                     title=f"Case 2, trial {args.trial}: estimated vs true Jacobian"))
    cfg = StereoCatchConfig()
    for side, cam in (("L", opts.left_camera), ("R", opts.right_camera)):
        ball = np.array([h[f"ball_{side}"] for h in H if h["t_s"] >= task.launch_delay_s], dtype=float).reshape(-1, 2)
        ball = ball[np.all(np.isfinite(ball), axis=1)]
        K = camera_truth(scenario)[cam][1]
        files.append(plot_fitted_curves(
            out / f"curves_{'left' if side == 'L' else 'right'}.png", ball, _fits_over_frames(ball, list(args.frames), cfg),
            (K.width, K.height), _true_image_path(scenario, task, cam),
            title=f"{cam} image, trial {args.trial}: trajectories fitted from the first n frames",
        ))
    tab = Table(title=f"stereo-plots: {scenario.name}, trial {args.trial} (seed {args.seed})")
    for col in ("skill", "outcome", "catch error", "J error after excitation"):
        tab.add_column(col)
    for skill, d in summary["episodes"].items():
        je = d["jacobian_error_after_excitation"]
        ce = d["catch_error_m"]
        tab.add_row(skill, d["reason"], "-" if ce is None else f"{1000 * ce:.1f} mm", "-" if je is None else f"{100 * je:.1f} %")
    console.print(tab)
    summary["files"] = [str(f) for f in files]
    if args.json:
        write_json(args.json, summary)
    console.print(f"plots in [bold]{out.resolve()}[/]: " + ", ".join(f.name for f in files))
    return 0
