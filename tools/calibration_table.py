"""Print the README's table of the calibration modes (issue 16) from docs/results/issue16_calibration_*.json.

    python tools/calibration_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).parents[1] / "docs" / "results"


def _errors(cal: dict) -> str:
    parts = []
    for name, c in cal.get("cameras", {}).items():
        e = c["errors"]
        pose = (f"hand-eye {e['hand_eye_mm']:.2f} mm / {e['hand_eye_deg']:.3f} deg" if "hand_eye_mm" in e
                else f"pose {e['extrinsic_mm']:.2f} mm / {e['extrinsic_deg']:.3f} deg")
        parts.append(f"{name}: f {100 * max(abs(e['fx_rel']), abs(e['fy_rel'])):.2f} %, "
                     f"c ({e['cx_px']:+.2f}, {e['cy_px']:+.2f}) px, {pose}")
    if cal.get("drag_k_error_rel") is not None:
        parts.append(f"drag k {100 * cal['drag_k_error_rel']:+.1f} %")
    if cal.get("not_calibrated"):
        parts.append("not calibrated (as configured): " + ", ".join(cal["not_calibrated"]))
    return "; ".join(parts) or "-"


def _mm(summary: dict) -> str:
    e = summary.get("error_m_median")
    return "-" if e is None else f"{1e3 * e:.1f} mm"


def main() -> None:
    print("| system (seed) | command | exact: successes, median error | procedure: successes, median error | trials whose outcome changed | what the procedure measured (error against the truth) | file |")
    print("|---|---|---|---|---|---|---|")
    for f in sorted(RESULTS.glob("issue16_calibration_*.json")):
        d = json.loads(f.read_text())
        ex, pr = d["exact"], d["procedure"]
        print(f"| `{d['skill']}` on `{d['scenario']}` ({d['trials']} trials, seed {d['seed']}) | `{d['command']}` | "
              f"{ex['successes']}/{ex['trials']}, {_mm(ex)} | {pr['successes']}/{pr['trials']}, {_mm(pr)} | "
              f"{', '.join(map(str, d['trials_whose_success_changed'])) or 'none'} | {_errors(d['calibration'])} | `{f.name}` |")


if __name__ == "__main__":
    main()
