"""The leaderboard's plot: success rates with their 95 % Wilson intervals, one row per skill and
scenario; below them, the real-data checks against their published values."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .plots import plt, save_figure

__all__ = ["plot_leaderboard"]

# the real-data panel's x axis ends here: a deviation beyond it is drawn at the edge, with its value
_DEVIATION_AXIS_END = 1.5


def plot_leaderboard(path: str | Path, rows: Sequence[dict[str, Any]], title: str = "",
                     real_data: Sequence[dict[str, Any]] = ()) -> Path:
    """Success rate (dot) and 95 % Wilson interval (bar) of each ``rows`` entry, grouped by scenario;
    with ``real_data``, a second panel of each check's ``|measured - reference| / tolerance``.

    Parameters
    ----------
    path : the PNG to write.
    rows : :func:`vismanip.bench.leaderboard.leaderboard_row` dicts (``scenario``, ``skill``,
        ``oracle``, ``trials``, ``success_rate``, ``ci95``), in the order to draw them (top down).
    title : the figure's title.
    real_data : :meth:`vismanip.bench.real_data.RealDataCheck.as_dict` dicts (``group``,
        ``quantity``, ``measured``, ``reference``, ``tolerance``, ``unit``, ``deviation``, ``passed``).
    """
    if not rows:
        raise ValueError("rows: expected at least one leaderboard row, got none")
    n, m = len(rows), len(real_data)
    heights = [1.2 + 0.32 * n] + ([0.9 + 0.32 * m] if m else [])
    fig, axes = plt.subplots(len(heights), 1, figsize=(12 if m else 8, sum(heights)), gridspec_kw={"height_ratios": heights}, squeeze=False)
    _rates_panel(axes[0, 0], rows)
    axes[0, 0].set_title(title)
    if m:
        _real_data_panel(axes[1, 0], real_data)
    fig.tight_layout()
    return save_figure(fig, path)


def _rates_panel(ax, rows: Sequence[dict[str, Any]]) -> None:
    n = len(rows)
    labels = []
    for y, r in enumerate(rows):
        lo, hi = r["ci95"]
        rate = r["success_rate"]
        colour = "tab:grey" if r["oracle"] else "tab:blue"
        ax.plot([lo, hi], [y, y], color=colour, lw=2.5, solid_capstyle="butt")
        ax.plot([rate], [y], "o", color=colour, mfc="white" if r["oracle"] else colour, ms=6, clip_on=False, zorder=3)
        ax.text(1.02, y, f"{r['successes']}/{r['trials']}", va="center", fontsize=8, transform=ax.get_yaxis_transform())
        labels.append(f"{r['scenario']} / {r['skill']}" + (" (oracle)" if r["oracle"] else ""))
        if y and rows[y - 1]["scenario"] != r["scenario"]:
            ax.axhline(y - 0.5, color="k", lw=0.5, alpha=0.4)
    ax.set_yticks(range(n), labels, fontsize=8)
    ax.set_ylim(n - 0.5, -0.5)
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("success rate (dot) and 95 % Wilson interval (bar)\ngrey, open: oracles (they read the truth)")
    ax.grid(True, axis="x", alpha=0.3)


def _real_data_panel(ax, checks: Sequence[dict[str, Any]]) -> None:
    m = len(checks)
    labels = []
    for y, c in enumerate(checks):
        dev = float(c["deviation"])
        drawn = min(dev, _DEVIATION_AXIS_END)
        colour = "tab:green" if c["passed"] else "tab:red"
        ax.barh(y, drawn, color=colour, height=0.6)
        ax.plot([drawn], [y], "|", color=colour, ms=10, mew=2)  # an exact match (0) stays visible
        unit = "" if c["unit"] == "1" else f" {c['unit']}"
        ax.text(_DEVIATION_AXIS_END * 1.02, y, f"{c['measured']:.4g} vs {c['reference']:.4g}{unit}", va="center", fontsize=7,
                transform=ax.transData, clip_on=False)
        labels.append(f"{c['group']}: {c['quantity']}")
        if y and checks[y - 1]["group"] != c["group"]:
            ax.axhline(y - 0.5, color="k", lw=0.5, alpha=0.4)
    ax.axvline(1.0, color="k", lw=1, ls="--")
    ax.set_yticks(np.arange(m), labels, fontsize=7)
    ax.set_ylim(m - 0.5, -0.5)
    ax.set_xlim(0, _DEVIATION_AXIS_END)
    ax.set_xlabel("real data: |measured - reference| / tolerance (dashed line: the tolerance; green: within it)")
    ax.grid(True, axis="x", alpha=0.3)
