"""``vismanip speed``: how fast the lab runs an episode, stage by stage.

Example::

    vismanip speed --episodes 5 --skill catch-mono --json speed.json

runs episodes of the ``standard`` scenario (or ``--scenario``) with the ``hold`` skill (or
``--skill``; ``hold`` does no computation, every camera frame is still rendered and delivered) in
this process, one after the other (after ``--warmup`` untimed ones), and prints a table of where the CPU time of an episode goes
(medians over the episodes, CPU time of this process: what one core spends, whatever else the
machine is doing):

- physics: MuJoCo's steps with the lab's per-step work (the arm's torques);
- render: the OpenGL renders of the camera frames (with ``MUJOCO_GL=egl`` and no GPU: Mesa's
  llvmpipe rasteriser, whose threads ``LP_NUM_THREADS`` sets; their CPU time counts here);
- noise: the frames' pixel noise (sim/pixel_noise.py) and the rest of their finishing;
- detection, estimation, planning, control: the skill's stages, for skills that time them
  (``stage_times_s``: catch-mono); control is the rest of the skill's time (its control law,
  trajectory generation); other skills show one "skill" row;
- command: the lab's arm controller (the limit filter that applies each command);
- other: the rest (the task's watching, the runner, the frame queue).

It also prints the CPU time per episode against its simulated time (the issue 17 goal: <= 0.5),
the skill's compute per frame (its report's median, for skills that report it; goal <= 2 ms;
for catch-mono also the median of each stage's part of a frame period, over every frame) and
the load average (on a shared machine CPU times are noisy: use several episodes).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from rich.table import Table

from ..bench.campaign import build_world, trial_rng
from ..bench.scenario import load_scenario
from ..runtime import ReportKey
from ..sim.runner import run_episode
from ..skills import make_skill
from ..tasks.catch import CatchTask, EpisodeConfig, sample_throw
from ._common import console, provenance, write_json
from ._text import finish_help

NAME = "speed"
HELP = "benchmark the lab: CPU time per episode by stage (physics, render, noise, the skill's stages)"

STAGES = ("physics", "render", "noise", "detection", "estimation", "planning", "control", "skill", "command", "other")
SKILL_STAGES = ("detection", "estimation", "planning")
GOAL_CPU_OVER_SIM = 0.5  # issue 17: an episode in at most half its simulated time of CPU
GOAL_COMPUTE_PER_FRAME_MS = 2.0  # issue 17: catch-mono's compute per frame


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="standard", metavar="SCENARIO", help="scenario name or TOML path (default: standard)")
    parser.add_argument("--episodes", type=int, default=10, metavar="N", help="episodes to time (default 10)")
    parser.add_argument("--duration-s", type=float, default=1.5, metavar="T", help="length of each episode, s (default 1.5)")
    parser.add_argument("--skill", default="hold", metavar="NAME", help="skill to run (default: hold, no skill computation)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the throws (default 0)")
    parser.add_argument("--warmup", type=int, default=1, metavar="N",
                        help="untimed episodes first (default 1: the one-time costs of a process, e.g. loading Numba's kernels)")
    parser.add_argument("--json", default=None, metavar="PATH", help="write the measurements as JSON to PATH")
    finish_help(parser, __doc__)


def episode_stages(res, world, skill_stages: dict[str, float] | None, cpu_s: float) -> dict[str, float]:
    """The CPU time (s) of one episode by stage (module doc) from the runner's timings (taken
    with ``time.thread_time``), the cameras' render and noise times and the skill's stages; what
    other threads of the process spent (llvmpipe's, if ``LP_NUM_THREADS`` > 0) lands in "other"."""
    t = res.timing_s
    render = sum(c.stage_s["render"] for c in world.cameras.values())
    noise = sum(c.stage_s["noise"] for c in world.cameras.values())
    out = {k: 0.0 for k in STAGES}
    out["physics"], out["render"], out["noise"], out["command"] = t["physics"], render, noise, t.get("command", 0.0)
    if skill_stages is not None:
        for k in SKILL_STAGES:
            out[k] = skill_stages.get(k, 0.0)
        out["control"] = max(0.0, t["skill"] - sum(out[k] for k in SKILL_STAGES))
    else:
        out["skill"] = t["skill"]
    out["other"] = max(0.0, cpu_s - sum(out.values()))
    return out


def _gl_renderer(world) -> str | None:
    """The OpenGL renderer's name (e.g. Mesa's llvmpipe), best effort."""
    try:
        from OpenGL import GL

        world.renderer._gl.make_current()
        name = GL.glGetString(GL.GL_RENDERER)
        return name.decode() if isinstance(name, bytes) else None
    except Exception:  # noqa: BLE001 - PyOpenGL missing or no current context: the name is optional
        return None


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1 or not args.duration_s > 0:
        raise ValueError("--episodes must be >= 1 and --duration-s > 0")
    if args.warmup < 0:
        raise ValueError(f"--warmup: expected a number of episodes >= 0, got {args.warmup!r}")
    scenario = load_scenario(args.scenario)
    world = build_world(scenario)
    q0 = None if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start)
    for i in range(args.warmup):  # the same throws as the timed episodes' first ones
        rng = trial_rng(args.seed, i)
        throw = sample_throw(scenario, rng)
        task = CatchTask(throw, EpisodeConfig(tail_s=max(0.0, args.duration_s - throw.flight_time_s)), record_truth=False, end_on_floor=False)
        run_episode(world, make_skill(args.skill), task, rng=rng, q0=q0)
    load_before = os.getloadavg()
    rows = []
    frames_ms: list[dict[str, float]] = []  # the skill's frame periods, all episodes (stage_frames_ms)
    for i in range(args.episodes):
        rng = trial_rng(args.seed, i)
        throw = sample_throw(scenario, rng)
        # the episode lasts duration_s: the throw's arrival is moved so that tail + flight = duration
        ep_cfg = EpisodeConfig(tail_s=max(0.0, args.duration_s - throw.flight_time_s))
        task = CatchTask(throw, ep_cfg, record_truth=False, end_on_floor=False)
        skill = make_skill(args.skill)
        timed = hasattr(skill, "stage_times_s")
        if timed:
            skill.stage_times_s = {}
        cpu0 = time.process_time()
        res = run_episode(world, skill, task, rng=rng, q0=q0, clock=time.thread_time)
        cpu = time.process_time() - cpu0
        stages = episode_stages(res, world, skill.stage_times_s if timed else None, cpu)
        frames_ms += getattr(skill, "stage_frames_ms", None) or []
        frames = res.frames_delivered
        rows.append({
            "wall_s": res.wall_s, "cpu_s": cpu, "sim_s": res.sim_s, "cpu_over_sim": cpu / res.sim_s, "frames": frames,
            "stages_cpu_s": stages,
            "physics_steps_per_s": (res.sim_s / world.dt) / max(stages["physics"], 1e-9),
            "compute_per_frame_ms_median": res.skill_report.get(ReportKey.COMPUTE_PER_FRAME_MS_MEDIAN),
            "success": res.success, "reason": res.reason, "ended_by": res.ended_by,
        })
    gl = _gl_renderer(world)
    world.close()
    load_after = os.getloadavg()

    def med(values):
        v = [x for x in values if x is not None]
        return float(np.median(v)) if v else None

    summary = {k: med([r[k] for r in rows]) for k in ("wall_s", "cpu_s", "sim_s", "cpu_over_sim", "frames", "physics_steps_per_s",
                                                       "compute_per_frame_ms_median")}
    summary["stages_cpu_s"] = {k: med([r["stages_cpu_s"][k] for r in rows]) for k in STAGES}
    # per frame period (pooled over the episodes): the median of each stage's part, and of the total
    summary["frame_period_ms"] = ({k: med([f[k] for f in frames_ms]) for k in ("total", *SKILL_STAGES, "control")}
                                  if frames_ms else None)
    shown = [k for k in STAGES if any(r["stages_cpu_s"][k] > 0 for r in rows)]
    frames = summary["frames"] or 0
    cams = ", ".join(f"{c.name} {c.width}x{c.height} @ {c.rate_hz:g} Hz" for c in scenario.cameras) or "none"
    t = Table(title=f"lab speed: {scenario.name}, skill {args.skill}, {args.episodes} episodes of {args.duration_s} s "
                    f"(CPU time of this process, medians)")
    t.add_column("stage")
    t.add_column("CPU per episode", justify="right")
    t.add_column("per frame", justify="right")
    t.add_column("share", justify="right")
    total = sum(summary["stages_cpu_s"][k] for k in shown) or 1.0
    for k in shown:
        v = summary["stages_cpu_s"][k]
        t.add_row(k, f"{v:.3f} s", f"{1e3 * v / frames:.2f} ms" if frames else "-", f"{100 * v / total:.0f} %")
    t.add_row("[b]total CPU[/b]", f"[b]{summary['cpu_s']:.3f} s[/b]", f"{1e3 * summary['cpu_s'] / frames:.2f} ms" if frames else "-", "")
    console.print(t)
    s = Table(show_header=False)
    s.add_column("quantity")
    s.add_column("median", justify="right")
    s.add_row("cameras", cams)
    s.add_row("frames per episode", f"{frames:.0f}")
    s.add_row("wall time per episode", f"{summary['wall_s']:.3f} s")
    s.add_row("CPU / simulated time", f"{summary['cpu_over_sim']:.3f} (goal <= {GOAL_CPU_OVER_SIM:g})")
    s.add_row("physics rate", f"{summary['physics_steps_per_s']:.0f} steps/s of CPU")
    if summary["compute_per_frame_ms_median"] is not None:
        s.add_row(f"{args.skill} compute per frame", f"{summary['compute_per_frame_ms_median']:.2f} ms (goal <= {GOAL_COMPUTE_PER_FRAME_MS:g} ms)")
    fp = summary["frame_period_ms"]
    if fp:
        s.add_row(f"{args.skill} per frame, all {len(frames_ms)} frames",
                  f"median {fp['total']:.2f} ms; stage medians: " + ", ".join(f"{k} {fp[k]:.2f}" for k in (*SKILL_STAGES, "control")))
    s.add_row("load average (1 min) before / after", f"{load_before[0]:.2f} / {load_after[0]:.2f}")
    s.add_row("OpenGL renderer", f"{gl or 'unknown'} (LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'unset')})")
    console.print(s)
    if args.json:
        write_json(args.json, {
            **provenance(), "seed": args.seed, "scenario": scenario.name, "skill": args.skill, "episodes_run": args.episodes,
            "duration_s": args.duration_s, "warmup_episodes": args.warmup, "cameras": cams, "gl_renderer": gl, "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
            "load_average_before": list(load_before), "load_average_after": list(load_after),
            "goals": {
                "cpu_over_sim": {"goal": GOAL_CPU_OVER_SIM, "median": summary["cpu_over_sim"],
                                 "met": summary["cpu_over_sim"] <= GOAL_CPU_OVER_SIM},
                "compute_per_frame_ms": {"goal": GOAL_COMPUTE_PER_FRAME_MS, "median": summary["compute_per_frame_ms_median"],
                                         "met": None if summary["compute_per_frame_ms_median"] is None
                                         else summary["compute_per_frame_ms_median"] <= GOAL_COMPUTE_PER_FRAME_MS},
            },
            "episodes": rows, "median": summary,
        })
    return 0
