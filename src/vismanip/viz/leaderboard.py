"""The leaderboard's plot: success rates with their 95 % Wilson intervals, one row per skill and scenario."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from .plots import plt, save_figure

__all__ = ["plot_leaderboard"]


def plot_leaderboard(path: str | Path, rows: Sequence[dict[str, Any]], title: str = "") -> Path:
    """Success rate (dot) and 95 % Wilson interval (bar) of each ``rows`` entry, grouped by scenario.

    Parameters
    ----------
    path : the PNG to write.
    rows : :func:`vismanip.bench.leaderboard.leaderboard_row` dicts (``scenario``, ``skill``,
        ``oracle``, ``trials``, ``success_rate``, ``ci95``), in the order to draw them (top down).
    title : the figure's title.
    """
    if not rows:
        raise ValueError("rows: expected at least one leaderboard row, got none")
    n = len(rows)
    fig, ax = plt.subplots(figsize=(8, 1.2 + 0.32 * n))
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
    ax.set_xlabel("success rate (dot) and 95 % Wilson interval (bar); grey, open: oracles (read the truth)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title(title)
    return save_figure(fig, path)
