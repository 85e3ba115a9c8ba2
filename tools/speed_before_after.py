"""`vismanip speed` of an earlier commit and of this tree, back to back (issue 17).

    python tools/speed_before_after.py --before 7843a44 --episodes 5 --skill catch-mono \
        --json docs/results/issue17_speed_before_after.json

extracts the ``src/`` of ``--before`` (``git archive``) into a temporary folder, runs its
``vismanip speed`` there and then this tree's, each in its own process (the earlier command may
lack the per-stage table), also this tree's with ``LP_NUM_THREADS`` set to each value of
``--lp-threads`` (llvmpipe's rasteriser threads; the lab's default is 0), and writes one JSON
with every run's own JSON, the load average around each run and the provenance. On a shared
machine CPU times are noisy: compare runs of the same file.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _speed(src: Path, args, out: Path, env_extra: dict[str, str]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **env_extra}
    cmd = [sys.executable, "-m", "vismanip", "speed", "--episodes", str(args.episodes), "--skill", args.skill,
           "--seed", str(args.seed), "--json", str(out)]
    load0 = os.getloadavg()
    r = subprocess.run(cmd, env=env, cwd=src.parent, capture_output=True, text=True)
    load1 = os.getloadavg()
    if r.returncode != 0:
        raise SystemExit(f"speed failed in {src}:\n{r.stderr[-2000:]}")
    return {"cmd": " ".join(cmd[1:]), "env": env_extra, "load_average_before": list(load0), "load_average_after": list(load1),
            "table": r.stdout, "result": json.loads(out.read_text())}


STAGES = ("physics", "render", "noise", "detection", "estimation", "planning", "control", "command", "other")


def table(path: Path = ROOT / "docs/results/issue17_speed_before_after.json") -> None:
    """The README's table from a committed results file: one row per run, CPU per episode over
    its simulated time, catch-mono's compute per frame and, after, the stages."""
    d = json.loads(Path(path).read_text())
    print("| run | CPU per episode | CPU / simulated time (goal 0.5) | compute per frame, median (goal 2 ms) | "
          + " | ".join(STAGES) + " | load average (1 min, before -> after) |")
    print("|---|---|---|---|" + "---|" * len(STAGES) + "---|")
    for name, run in d["runs"].items():
        med = run["result"]["median"]
        stages = med.get("stages_cpu_s") or {}
        cpf = med.get("compute_per_frame_ms_median")
        label = f"{name} ({d['before_commit'][:7]})" if name == "before" else f"{name} ({d['commit'][:7]})"
        print(f"| {label} | {med['cpu_s']:.2f} s | {med['cpu_s'] / med['sim_s']:.2f} | "
              + ("-" if cpf is None else f"{cpf:.1f} ms") + " | "
              + " | ".join(f"{stages[k]:.2f} s" if k in stages else "-" for k in STAGES)
              + f" | {run['load_average_before'][0]:.1f} -> {run['load_average_after'][0]:.1f} |")
    print()
    print(f"`{d['command']}` ({d['episodes']} episodes of {d['skill']} on `standard`, seed {d['seed']}; "
          "CPU of the process running them, medians; the 2-core machine was shared)")
    print()
    print("| the same 30 throws (seed 0), before and after | caught | median catch error | compute per frame, median of "
          "the trials' medians | detector noise (measured) | campaign wall time | file |")
    print("|---|---|---|---|---|---|---|")
    for when in ("before", "after"):
        f = ROOT / f"docs/results/issue17_speed_campaign30_{when}.json"
        c = json.loads(f.read_text())
        cpf = [t["skill_report"].get("compute_per_frame_ms_median") for t in c["per_trial"]]
        cpf = sorted(x for x in cpf if x is not None)
        med = cpf[len(cpf) // 2] if len(cpf) % 2 else 0.5 * (cpf[len(cpf) // 2 - 1] + cpf[len(cpf) // 2])
        sigma = (c.get("prediction") or {}).get("detector_sigma_px_median")
        print(f"| {when} ({str(c.get('commit', '?'))[:7]}) | {c['successes']}/{c['trials']} | {1e3 * c['error_m_median']:.1f} mm | "
              f"{med:.1f} ms | " + ("-" if sigma is None else f"{sigma:.4f} px") + f" | {c['wall_s']:.0f} s | `{f.name}` |")


def main() -> int:
    if "--table" in sys.argv[1:]:
        table()
        return 0
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--before", required=True, help="commit of the 'before' run")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--skill", default="catch-mono")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lp-threads", default="2", help="comma-separated LP_NUM_THREADS values for extra runs of this tree ('' for none)")
    p.add_argument("--json", required=True)
    a = p.parse_args()
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    before = subprocess.run(["git", "rev-parse", a.before], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    out = {"command": "python " + " ".join(sys.argv), "commit": commit, "before_commit": before, "seed": a.seed,
           "episodes": a.episodes, "skill": a.skill, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        archive = subprocess.run(["git", "archive", before, "src"], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
        env_before = {} if "LP_NUM_THREADS" not in os.environ else {"LP_NUM_THREADS": os.environ["LP_NUM_THREADS"]}
        out["runs"]["before"] = _speed(tmp / "src", a, tmp / "before.json", env_before)
        out["runs"]["after"] = _speed(ROOT / "src", a, tmp / "after.json", {})
        for n in [x for x in a.lp_threads.split(",") if x.strip()]:
            out["runs"][f"after, LP_NUM_THREADS={n}"] = _speed(ROOT / "src", a, tmp / f"after_lp{n}.json", {"LP_NUM_THREADS": n.strip()})
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1))
    for name, run in out["runs"].items():
        med = run["result"]["median"]
        print(f"{name:28s} CPU {med['cpu_s']:.3f} s, wall {med['wall_s']:.3f} s per episode; "
              f"load {run['load_average_before'][0]:.2f} -> {run['load_average_after'][0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
