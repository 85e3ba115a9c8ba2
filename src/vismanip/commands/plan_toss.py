"""``vismanip plan-toss``: drag-free vs drag-aware throw plans on random cups (report 003, III.6).

Example::

    vismanip plan-toss --trials 100 --seed 2024 --json plans.json
    vismanip plan-toss --trials 20 --track

Places cups at random ``--beyond-min-m`` .. ``--beyond-max-m`` beyond the OpenManipulator-X's
reach (distance from the yaw axis, random azimuth, opening at ``--rim-z-m`` in the base
frame), plans each cup drag-free (III.6.1, eq. 23) and drag-aware (shooting through the
quadratic-drag model), flies both release states through the drag model and reports how far
from the cup centre they cross the rim plane and whether they enter. With ``--track`` the
drag-aware throw is also executed on the numpy dynamics of the arm (robot.dynamics) by the
LQR torque controller (servo.lqr, computed-torque mode) and the achieved release is flown.
No MuJoCo: this is the planning layer on its own. Exit status 0, or 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from ..estimation.ballistics import BallisticModel
from ..planning.toss import TossConfig, compare_planners, flight_to_cup
from ..robot.dynamics import simulate
from ..robot.kinematics import fk, jacobian
from ..robot.models import get_robot
from ..robot.planar import PlanarArm
from ..servo.lqr import LQRTorqueController, bryson_weights
from ._text import finish_help

NAME = "plan-toss"
HELP = "compare drag-free and drag-aware throw plans on random cups (no simulator)"

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip plan-toss`` to ``parser``."""
    parser.add_argument("--trials", type=int, default=100, help="number of random cups (count)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (integer)")
    parser.add_argument("--beyond-min-m", type=float, default=0.1, help="smallest distance of a cup beyond the reach, m")
    parser.add_argument("--beyond-max-m", type=float, default=0.6, help="largest distance of a cup beyond the reach, m")
    parser.add_argument("--rim-z-m", type=float, default=0.12, help="height of the cup opening in the base frame, m")
    parser.add_argument("--cup-radius-m", type=float, default=0.045, help="radius of the cup opening, m")
    parser.add_argument("--ball-radius-m", type=float, default=0.02, help="ball radius, m")
    parser.add_argument("--drag-k", type=float, default=0.12, help="drag constant k = rho Cd A / (2 m), 1/m")
    parser.add_argument("--hold-s", type=float, default=0.03, help="time at the release rate before and after the release, s")
    parser.add_argument("--track", action="store_true", help="also execute the drag-aware throws with the LQR on the numpy dynamics")
    parser.add_argument("--control-period-s", type=float, default=0.002, help="LQR control period for --track, s")
    parser.add_argument("--json", metavar="PATH", default=None, help="write per-cup results and the summary as JSON to PATH")
    finish_help(parser, __doc__)


def _stats(x: list[float]) -> dict:
    """Count, mean, median and max of ``x`` (NaN when empty)."""
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return {"n": 0, "mean": math.nan, "median": math.nan, "max": math.nan}
    return {"n": int(a.size), "mean": float(a.mean()), "median": float(np.median(a)), "max": float(a.max())}


def _track(spec, plan, model, cup, dt_nominal: float, cup_r: float, ball_r: float) -> dict:
    """Execute ``plan`` with the computed-torque LQR on the numpy dynamics (release on a control
    tick near ``dt_nominal`` s) and fly the achieved release state to the cup."""
    tr = plan.trajectory
    dt = tr.t_release_s / max(1, round(tr.t_release_s / dt_nominal))  # release on a control tick
    Q, R = bryson_weights([0.01] * spec.n, [0.5] * spec.n, list(spec.torque_max))
    c = LQRTorqueController.design_for(spec, plan.joints.q, Q, R, dt=dt, mode="computed_torque")
    res = simulate(spec, tr.q_start, np.zeros(spec.n), lambda t, q, qd: c.torque(q, qd, *tr.sample(t)), tr.t_release_s + dt, dt)
    k = int(round(tr.t_release_s / dt))
    Qr = tr.sample(res.t[: k + 1])[0]
    p = fk(spec, res.q[k])[:3, 3]
    v = jacobian(spec, res.q[k])[:3] @ res.qd[k]
    e = flight_to_cup(model, p, v, cup, cup_r, ball_r)
    return {
        "max_joint_error_rad": float(np.abs(res.q[: k + 1] - Qr).max()),
        "release_position_error_m": float(np.linalg.norm(p - plan.p_release_world)),
        "release_velocity_error_m_s": float(np.linalg.norm(v - plan.v_release_world)),
        "miss_m": e.miss_m,
        "entered": e.entered,
        "saturated": bool(res.saturated[: k + 1].any()),
    }


def _check_args(args: argparse.Namespace) -> None:
    """A ValueError naming the option when an argument is not valid."""
    if args.trials < 1:
        raise ValueError(f"--trials: expected at least 1, got {args.trials}")
    if not 0 <= args.beyond_min_m <= args.beyond_max_m:
        raise ValueError(f"--beyond-min-m / --beyond-max-m: expected 0 <= min <= max (m), got {args.beyond_min_m}, {args.beyond_max_m}")
    if args.drag_k < 0 or args.hold_s < 0 or not args.control_period_s > 0:
        raise ValueError("--drag-k and --hold-s must be >= 0 and --control-period-s > 0")


def _random_cups(arm: PlanarArm, args: argparse.Namespace, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``args.trials`` cups beyond the reach: their distances from the yaw axis (N,) and their
    opening centres (N, 3) in the base frame, m."""
    n = args.trials
    d = arm.reach + rng.uniform(args.beyond_min_m, args.beyond_max_m, n)
    az = rng.uniform(-math.pi, math.pi, n)
    cups = np.column_stack([arm.p_shoulder_base[0] + d * np.cos(az), arm.p_shoulder_base[1] + d * np.sin(az), np.full(n, args.rim_z_m)])
    return d, cups


def _cup_item(r, dist: float, arm: PlanarArm, spec, model: BallisticModel, args: argparse.Namespace) -> dict:
    """One cup's JSON entry: both plans and how they fly (and, with ``--track``, the tracked throw)."""
    item = {
        "cup_base_m": r.cup_world.tolist(),
        "beyond_reach_m": float(dist - arm.reach),
        "drag_free": {"success": r.free.success, "reason": r.free.reason},
        "drag_aware": {"success": r.drag.success, "reason": r.drag.reason},
    }
    if r.free_entry is not None:
        item["drag_free"].update(
            speed_m_s=float(np.linalg.norm(r.free.v_release_world)),
            miss_m=r.free_entry.miss_m,
            miss_along_m=r.free_entry.miss_along_m,
            entered=r.free_entry.entered,
        )
    if r.drag_entry is not None:
        item["drag_aware"].update(
            speed_m_s=float(np.linalg.norm(r.drag.v_release_world)),
            miss_m=r.drag_entry.miss_m,
            entered=r.drag_entry.entered,
            t_release_s=r.drag.t_release_s,
            t_gripper_open_s=r.drag.t_gripper_open_s,
            max_torque_ratio=r.drag.max_torque_ratio,
        )
        if args.track:
            item["tracked"] = _track(spec, r.drag, model, r.cup_world, args.control_period_s, args.cup_radius_m, args.ball_radius_m)
    return item


def _summary(per_cup: list[dict], n: int, drag_k: float) -> dict:
    """Counts and miss statistics of both planners (and of the tracked throws, where there are any)."""
    free_ok = [c for c in per_cup if "miss_m" in c["drag_free"]]
    drag_ok = [c for c in per_cup if "miss_m" in c["drag_aware"]]
    summary = {
        "trials": n,
        "drag_k_per_m": drag_k,
        "drag_free_plans": len(free_ok),
        "drag_free_entered_with_drag": sum(c["drag_free"]["entered"] for c in free_ok),
        "drag_free_miss_m": _stats([c["drag_free"]["miss_m"] for c in free_ok]),
        "drag_free_miss_along_m": _stats([c["drag_free"]["miss_along_m"] for c in free_ok]),
        "drag_aware_plans": len(drag_ok),
        "drag_aware_entered": sum(c["drag_aware"]["entered"] for c in drag_ok),
        "drag_aware_miss_m": _stats([c["drag_aware"]["miss_m"] for c in drag_ok]),
    }
    tracked = [c["tracked"] for c in per_cup if "tracked" in c]
    if tracked:
        summary["tracked"] = {
            "n": len(tracked),
            "entered": sum(t["entered"] for t in tracked),
            "max_joint_error_rad": _stats([t["max_joint_error_rad"] for t in tracked]),
            "release_position_error_m": _stats([t["release_position_error_m"] for t in tracked]),
            "release_velocity_error_m_s": _stats([t["release_velocity_error_m_s"] for t in tracked]),
            "miss_m": _stats([t["miss_m"] for t in tracked]),
            "saturated_runs": sum(t["saturated"] for t in tracked),
        }
    return summary


def _print_summary(out: Console, summary: dict, args: argparse.Namespace) -> None:
    """The planners' table and, for tracked throws, the LQR tracking line."""
    n = summary["trials"]
    tracked = "tracked" in summary
    table = Table(title=f"Throw plans, {n} cups {args.beyond_min_m}-{args.beyond_max_m} m beyond the reach (drag k = {args.drag_k} 1/m)")
    table.add_column("planner")
    table.add_column("plans", justify="right")
    table.add_column("entered (flown with drag)", justify="right")
    table.add_column("miss mean / median / max (mm)", justify="right")
    for label, plans, ent, st in (
        ("drag-free (III.6.1)", summary["drag_free_plans"], summary["drag_free_entered_with_drag"], summary["drag_free_miss_m"]),
        ("drag-aware (shooting)", summary["drag_aware_plans"], summary["drag_aware_entered"], summary["drag_aware_miss_m"]),
    ):
        table.add_row(label, f"{plans}/{n}", f"{ent}/{plans}", f"{st['mean'] * 1e3:.1f} / {st['median'] * 1e3:.1f} / {st['max'] * 1e3:.1f}")
    if tracked:
        t = summary["tracked"]
        table.add_row("drag-aware, LQR-tracked", f"{t['n']}/{n}", f"{t['entered']}/{t['n']}", f"{t['miss_m']['mean'] * 1e3:.1f} / {t['miss_m']['median'] * 1e3:.1f} / {t['miss_m']['max'] * 1e3:.1f}")
    out.print(table)
    if tracked:
        t = summary["tracked"]
        out.print(
            f"LQR tracking (computed torque, {args.control_period_s * 1e3:.1f} ms): max joint error "
            f"{t['max_joint_error_rad']['max'] * 1e3:.2f} mrad, release position error max "
            f"{t['release_position_error_m']['max'] * 1e3:.2f} mm, velocity error max "
            f"{t['release_velocity_error_m_s']['max'] * 1e3:.1f} mm/s, saturated runs {t['saturated_runs']}"
        )


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip plan-toss``; returns the exit status."""
    out = Console()
    _check_args(args)
    spec = get_robot("openmanipulator-x")
    arm = PlanarArm.from_spec(spec)
    rng = np.random.default_rng(args.seed)
    d, cups = _random_cups(arm, args, rng)
    model = BallisticModel(drag_k=args.drag_k)
    cfg = TossConfig(hold_before_s=args.hold_s, hold_after_s=args.hold_s)
    rows = compare_planners(spec, cups, model, cfg, cup_radius_m=args.cup_radius_m, ball_radius_m=args.ball_radius_m)
    per_cup = [_cup_item(r, dist, arm, spec, model, args) for r, dist in zip(rows, d)]
    summary = _summary(per_cup, args.trials, args.drag_k)
    _print_summary(out, summary, args)
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "cups": per_cup}, indent=2))
        out.print(f"wrote {args.json}")
    return 0
