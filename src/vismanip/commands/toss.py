"""``vismanip toss``: the report's Coordinator (003, sec. V.2.1) on the embedded lab.

Examples::

    vismanip toss --cup 0.8 0.1 --perception markers
    vismanip toss --cup 0.8 0.1 --perception pointcloud --repeat 5 --json toss.json
    vismanip toss --perception detector --planner drag-free --repeat 20 --seed 3

Places the cup with its base centre at ``--cup X Y`` (world, m; on the floor, its tag turned
toward the webcam) or, without ``--cup``, at a random place of the scenario (0.1-0.6 m beyond
the arm's reach), puts the ball in the gripper, lets the toss skill find the cup with the
chosen perception path, plan and throw, and reports where the ball came down through the rim
plane relative to the cup's centre, whether it entered and whether it stayed in, how far the
perceived cup was from the real one and how well the arm tracked the throw. ``--repeat N``
throws N more times at new random cup positions (the report's "prepare environment for a new
throw"). Prints a table; ``--json PATH`` writes every throw. Exit status 0, or 2 for bad
arguments.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
from rich.table import Table

from ..bench.scenario import load_scenario, task_kind
from ..errors import ConfigError
from ..runtime import ReportKey
from ._common import console, write_json
from ._text import finish_help

NAME = "toss"
HELP = "toss a ping-pong ball into a cup found by vision (OpenManipulator-X, report 003)"

PERCEPTION = ("markers", "detector", "pointcloud")
PLANNERS = ("drag", "drag-free")
CONTROL = ("computed_torque", "inverse_dynamics", "gravity", "report")


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip toss`` to ``parser``."""
    parser.add_argument("--scenario", default="toss", metavar="SCENARIO", help="a toss scenario name or TOML path (default: toss)")
    parser.add_argument("--cup", nargs=2, type=float, metavar=("X", "Y"), default=None,
                        help="cup base centre in the world, m (default: random, as the scenario places it)")
    parser.add_argument("--perception", choices=PERCEPTION, default=None,
                        help="how the cup is found: ArUco tags, RGB box size, or RGB-D point cloud (default: the scenario's)")
    parser.add_argument("--planner", choices=PLANNERS, default=None,
                        help="release planner: drag-aware shooting or the report's drag-free release (default: the scenario's)")
    parser.add_argument("--control", choices=CONTROL, default="computed_torque",
                        help="LQR torque law of the throw (servo.lqr modes; 'report' is III.5.2's fixed-gain law)")
    parser.add_argument("--repeat", type=int, default=0, metavar="N", help="throw N more times at random cup positions (count)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed of the cup positions and camera noise (integer)")
    parser.add_argument("--json", metavar="PATH", default=None, help="write every throw as JSON to PATH")
    finish_help(parser, __doc__)


def _row(i: int, cup_xy: np.ndarray, ep) -> dict[str, Any]:
    m, r = ep.metrics, ep.skill_report
    out = {
        "throw": i,
        "cup_xy_m": [float(v) for v in cup_xy],
        "success": bool(ep.success),
        "reason": ep.reason,
        "stayed_in": m.get("stayed_in"),
        "landing_offset_m": m.get("landing_offset_m"),
        "landing_kind": m.get("landing_kind"),
        "landing_error_m": m.get("landing_error_m"),
        "landing_along_m": m.get("landing_along_m"),
        "landing_across_m": m.get("landing_across_m"),
        "cup_position_error_mm": m.get("cup_position_error_mm"),
        "vision_position_error_3d_mm": m.get("vision_position_error_3d_mm"),
        "pose_position_error_mm": m.get("pose_position_error_mm"),
        "pose_axis_error_deg": m.get("pose_axis_error_deg"),
        "release_speed_error_mps": m.get("release_speed_error_mps"),
        "skill_report": r,
        "wall_s": ep.wall_s,
    }
    return out


def _mm(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x * 1000.0:.{digits}f}"


def _num(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip toss``; returns the exit status."""
    from ..bench.campaign import build_world
    from ..tasks.toss import make_toss_task, options_of, sample_cup_xy
    from ..sim.runner import run_episode
    from ..skills.toss import TossSkill, TossSkillConfig

    if args.repeat < 0:
        raise ValueError(f"--repeat: expected a count >= 0, got {args.repeat}")
    scenario = load_scenario(args.scenario)  # a bad scenario or option: ConfigError, a ValueError
    if scenario.task != "toss":
        raise ConfigError(f"--scenario: expected a scenario of task kind 'toss', got {scenario.name!r} (task {scenario.task!r})")
    opts = options_of(scenario)
    rng = np.random.default_rng(args.seed)
    cups = []
    if args.cup is not None:
        cups.append(np.array(args.cup, dtype=float))
    while len(cups) < 1 + args.repeat:
        cups.append(sample_cup_xy(scenario, rng, opts))
    world = build_world(scenario, args.seed)
    q0 = None if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start, dtype=float)
    rows = []
    table = Table(title=f"vismanip toss: {scenario.name}")
    for col in ("#", "cup x, y (m)", "result", "stays in", "landing along / across (mm)", "cup error (mm)", "pose err (mm / deg)", "max track err (mrad)"):
        table.add_column(col, justify="right")
    for i, xy in enumerate(cups):
        task = make_toss_task(scenario, xy, opts)
        skill = TossSkill(args.perception, args.planner, TossSkillConfig(control_mode=args.control))
        ep = run_episode(world, skill, task, rng=np.random.default_rng(rng.integers(2**63)), q0=q0,
                         extras=task_kind(scenario).skill_extras(scenario, task))
        row = _row(i, xy, ep)
        rows.append(row)
        tr = ep.skill_report.get(ReportKey.TRACKING, {})
        table.add_row(
            str(i), f"{xy[0]:.3f}, {xy[1]:.3f}", row["reason"], {True: "yes", False: "no", None: "-"}[row["stayed_in"]],
            f"{_mm(row['landing_along_m'])} / {_mm(row['landing_across_m'])}", _num(row["cup_position_error_mm"]),
            f"{_num(row['pose_position_error_mm'])} / {_num(row['pose_axis_error_deg'], 2)}",
            _num(1000.0 * tr["max_joint_error_rad"], 2) if "max_joint_error_rad" in tr else "-",
        )
    world.close()
    console.print(table)
    n = len(rows)
    entered = sum(r["success"] for r in rows)
    stayed = sum(bool(r["stayed_in"]) for r in rows)
    errs = [r["landing_error_m"] for r in rows if r["landing_error_m"] is not None]
    summary = {
        "throws": n,
        "entered": entered,
        "stayed_in": stayed,
        "landing_error_m_median": float(np.median(errs)) if errs else None,
        "perception": rows[0]["skill_report"].get(ReportKey.PERCEPTION) if rows else None,
        "planner": rows[0]["skill_report"].get(ReportKey.PLANNER) if rows else None,
        "control": args.control,
    }
    console.print(f"entered {entered}/{n}, stayed in {stayed}/{n}"
                  + (f", median landing error {np.median(errs) * 1000:.1f} mm" if errs else ""))
    if args.json:
        path = write_json(args.json, {"summary": summary, "throws": rows})
        console.print(f"results written to {path}")
    return 0
