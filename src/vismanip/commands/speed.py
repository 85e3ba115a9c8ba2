"""``vismanip speed``: how fast the lab runs an episode.

Example::

    vismanip speed --episodes 10 --duration-s 1.5 --json speed.json

runs episodes of the ``standard`` scenario (or ``--scenario``) with the ``hold`` skill (no skill
computation; every camera frame is rendered and delivered) in this process, one after the
other, and prints the median wall time per episode, the CPU time of this process per episode
(what one core spends, whatever else the machine is doing), the physics rate (steps per second
of physics time alone) and the render rate (frames per second of rendering time alone).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from rich.table import Table

from ..bench.campaign import build_world, trial_rng
from ..bench.scenario import load_scenario
from ..sim.runner import run_episode
from ..tasks.catch import CatchTask, EpisodeConfig, sample_throw
from ..skills import make_skill
from ._common import console, write_json
from ._text import finish_help

NAME = "speed"
HELP = "benchmark the lab: wall and CPU time per episode, physics and render rates"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="standard", metavar="SCENARIO", help="scenario name or TOML path (default: standard)")
    parser.add_argument("--episodes", type=int, default=10, metavar="N", help="episodes to time (default 10)")
    parser.add_argument("--duration-s", type=float, default=1.5, metavar="T", help="length of each episode, s (default 1.5)")
    parser.add_argument("--skill", default="hold", metavar="NAME", help="skill to run (default: hold, no skill computation)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the throws (default 0)")
    parser.add_argument("--json", default=None, metavar="PATH", help="write the measurements as JSON to PATH")
    finish_help(parser, __doc__)


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1 or not args.duration_s > 0:
        raise ValueError("--episodes must be >= 1 and --duration-s > 0")
    scenario = load_scenario(args.scenario)
    world = build_world(scenario)
    q0 = None if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start)
    rows = []
    for i in range(args.episodes):
        rng = trial_rng(args.seed, i)
        throw = sample_throw(scenario, rng)
        # the episode lasts duration_s: the throw's arrival is moved so that tail + flight = duration
        ep_cfg = EpisodeConfig(tail_s=max(0.0, args.duration_s - throw.flight_time_s))
        task = CatchTask(throw, ep_cfg, record_truth=False, end_on_floor=False)
        cpu0 = time.process_time()
        res = run_episode(world, make_skill(args.skill), task, rng=rng, q0=q0)
        cpu = time.process_time() - cpu0
        steps = res.sim_s / world.dt
        frames = res.frames_delivered
        rows.append({
            "wall_s": res.wall_s, "cpu_s": cpu, "sim_s": res.sim_s, "physics_s": res.timing_s["physics"],
            "render_s": res.timing_s["render"], "skill_s": res.timing_s["skill"], "frames": frames,
            "physics_steps_per_s": steps / max(res.timing_s["physics"], 1e-9),
            "render_fps": frames / max(res.timing_s["render"], 1e-9) if frames else None,
            "ended_by": res.ended_by,
        })
    world.close()

    def med(k):
        v = [r[k] for r in rows if r[k] is not None]
        return float(np.median(v)) if v else None

    summary = {k: med(k) for k in ("wall_s", "cpu_s", "sim_s", "physics_s", "render_s", "skill_s", "frames", "physics_steps_per_s", "render_fps")}
    cams = ", ".join(f"{c.name} {c.width}x{c.height} @ {c.rate_hz:g} Hz" for c in scenario.cameras) or "none"
    t = Table(title=f"lab speed: {scenario.name}, skill {args.skill}, {args.episodes} episodes of {args.duration_s} s")
    t.add_column("quantity")
    t.add_column("median", justify="right")
    t.add_row("cameras", cams)
    t.add_row("wall time per episode", f"{summary['wall_s']:.3f} s")
    t.add_row("CPU time per episode (this process)", f"{summary['cpu_s']:.3f} s")
    t.add_row("simulated time", f"{summary['sim_s']:.3f} s")
    t.add_row("physics", f"{summary['physics_s']:.3f} s  ({summary['physics_steps_per_s']:.0f} steps/s)")
    if summary["render_fps"]:
        t.add_row("rendering", f"{summary['render_s']:.3f} s  ({summary['render_fps']:.0f} frames/s, {summary['frames']:.0f} frames)")
    t.add_row("skill", f"{summary['skill_s']:.3f} s")
    console.print(t)
    if args.json:
        write_json(args.json, {"scenario": scenario.name, "skill": args.skill, "episodes": rows, "median": summary})
    return 0
