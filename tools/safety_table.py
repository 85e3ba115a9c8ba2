"""The README's table of the safety campaign (issue 16) from its results file.

Usage: python tools/safety_table.py [docs/results/issue16_safety_all_kinds_seed2.json ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["docs/results/issue16_safety_all_kinds_seed2.json"]


def _join(d: dict) -> str:
    return ", ".join(f"{k}: {v}" for k, v in d.items()) or "none"


def main(paths: list[str] | None = None) -> None:
    for rel in paths or DEFAULT:
        d = json.loads((ROOT / rel).read_text())
        s = d["summary"]
        print("| quantity | value |")
        print("|---|---|")
        print(f"| command | `{d['command']}` (commit {d['commit']}) |")
        print(f"| episodes (by arm) | {s['episodes']} ({_join(s['episodes_by_robot'])}), {s['simulated_s']:.0f} s simulated |")
        print(f"| command segments by kind | {_join(s['command_segments_by_kind'])} |")
        print(f"| control periods, of which clipped | {s['control_periods']}, {s['periods_clipped']} |")
        print(f"| clips by limit | {_join(s['clips_by_limit'])} |")
        first = sum(1 for e in d["episodes_stopped_or_failed"] if e["stop"] and e["stop"]["check"].startswith("command_"))
        print(f"| command checks that tripped (of what reached the arm) | {s['violations_reaching_the_arm_total']} "
              f"({_join(s['violations_reaching_the_arm'])}); episodes they stopped first: {first} |")
        print(f"| safety stops (measured violations, the arm stopped) | {s['safety_stops_total']} ({_join(s['safety_stops_by_check'])}) |")
        print(f"| ... under which command | {_join(s['safety_stops_by_command_kind'])} |")
        print(f"| exceptions | {len(s['exceptions'])} |")
        print()


if __name__ == "__main__":
    main(sys.argv[1:] or None)
