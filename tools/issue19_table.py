"""Print the README's table of issue 19 (the link and the camera adapter) from the committed
results files under docs/results/ (every number in the table comes from one of them).

    python tools/issue19_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).parents[1] / "docs" / "results"
SYSTEMS = [("standard", "catch-mono"), ("stereo-standard", "catch-stereo"), ("kinect-intercept", "intercept-blur"),
           ("toss", "toss"), ("tabletop-textured", "grasp-stereo")]


def _link_rows() -> list[str]:
    rows = []
    for scenario, skill in SYSTEMS:
        f = RESULTS / f"issue19_link_{scenario}_{skill}.json"
        if not f.exists():
            continue
        d = json.loads(f.read_text())
        lk = d["link"]
        same = "**identical**" if d["identical_outcomes"] else "**differ**"
        rows.append(
            f"| `{skill}` on `{scenario}`, {d['trials']} trials, seed {d['seed']}"
            f"{' (HMAC-signed)' if lk['signed'] else ''} | `{d['command']}` | per-trial success, outcome, reason, "
            f"error, simulated time, clipped commands: {same}; successes {d['successes_local']} / {d['successes_linked']}; "
            f"extra wall time per episode {d['extra_wall_s_per_episode_median'] * 1e3:.0f} ms median "
            f"(episode {d['wall_s_per_episode_local_median']:.2f} s in one process); {lk['cycles']} control periods, "
            f"round trip {lk['round_trip_ms_median']:.2f} ms median, {lk['stale_commands']} stale, "
            f"{sum(lk['dropped'].values())} packets dropped | `{f.name}` |")
    return rows


def _realtime_row() -> list[str]:
    f = RESULTS / "issue19_realtime_standard_catch-mono.json"
    if not f.exists():
        return []
    d = json.loads(f.read_text())
    lk = d["link"]
    tm = d["timing_medians"]
    return [f"| `catch-mono` on `standard` with `--realtime`, {d['trials']} trials, seed {d['seed']} | "
            f"`vismanip bench standard --skill catch-mono --trials {d['trials']} --seed {d['seed']} --link udp --realtime` | "
            f"{d['successes']}/{d['trials']} caught; of {lk['cycles']} control periods, {lk['missed_periods']} missed "
            f"(no command within half a period), {lk['overruns']} overruns (the server itself behind the wall clock), "
            f"{lk['stale_commands']} periods held on a stale command; the lab renders slower than real time here "
            f"(render {tm['render_s']:.2f} s for {tm['sim_s']:.2f} s simulated, median) | `{f.name}` |"]


def _track_ball_row() -> list[str]:
    f = RESULTS / "issue19_track_ball.json"
    if not f.exists():
        return []
    d = json.loads(f.read_text())
    th = d["throws"]
    seeds = ", ".join(str(t["seed"]) for t in th)
    found = sum(t["drag"]["n_found"] for t in th)
    frames = sum(t["drag"]["n_frames"] for t in th)
    p = max(t["drag"]["p0_error_m"] for t in th) * 1e3
    v = max(t["drag"]["v0_error_rel"] for t in th) * 100
    pf = max(t["drag_free"]["p0_error_m"] for t in th) * 1e3
    vf = max(t["drag_free"]["v0_error_rel"] for t in th) * 100
    same = max(t["track_ball_vs_estimate_throw_max_abs_diff"] for t in th)
    return [f"| `track-ball` on lab-rendered throw videos (fixed camera, lossless AVI), seeds {seeds} | `{d['command']}` | "
            f"ball found in {found}/{frames} frames; drag model p0 within {p:.1f} mm and v0 within {v:.2f} % of the truth "
            f"(worst throw; drag-free {pf:.0f} mm / {vf:.1f} %); `estimate-throw` on the rays CSV gives the same fit "
            f"(largest difference {same:.3g}) | `{f.name}` |"]


def main() -> None:
    print("| what | command | result | file |")
    print("|---|---|---|---|")
    for row in _link_rows() + _realtime_row() + _track_ball_row():
        print(row)


if __name__ == "__main__":
    main()
