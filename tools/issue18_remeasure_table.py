"""The README's table of the campaigns re-run because their scenarios were missing from the
repository (issue 18), from their results files in docs/results/.

Usage: python tools/issue18_remeasure_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = ["issue18_oracle_stereo-standard_seed0.json", "issue18_oracle_stereo-standard-oracle-arm_seed0.json",
         "issue18_toss_e0.6_seed0.json", "issue18_toss_e0.9_seed0.json"]


def main() -> None:
    print("| scenario / skill | command | successes | outcomes | safety stops | commit | file |")
    print("|---|---|---|---|---|---|---|")
    for name in FILES:
        path = ROOT / "docs" / "results" / name
        if not path.exists():
            continue
        d = json.loads(path.read_text())
        outcomes = ", ".join(f"{k}: {v}" for k, v in d["reasons"].items())
        viol = ", ".join(f"{k} {v}" for k, v in d.get("safety_violations", {}).items())
        stops = f"{d.get('safety_stops', 0)}" + (f" ({viol})" if viol else "")
        print(f"| `{d['scenario']}` / `{d['skill']}` | `{d['command']}` | {d['successes']}/{d['trials']} | {outcomes} | {stops} | "
              f"{d['commit']} | `{name}` |")


if __name__ == "__main__":
    main()
