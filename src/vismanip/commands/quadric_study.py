"""``vismanip quadric-study``: quadric error against the number of views (paper 001, Sec. III-B).

Example::

    vismanip quadric-study --seed 2 --json docs/results/issue12_quadric_views.json

runs :func:`vismanip.bench.quadric_study.run_quadric_study`: random ellipsoids (exact truth)
and the 8 YCB meshes (reference ellipsoid: the fit to exact silhouettes from a dense set of
views), each seen by a sequence of 1..``--max-views`` views chosen by the next best view
(``active``), at random (``random``) or on the paper's circular stations (``circle``), the
ellipsoid fitted after every view. It prints per family and strategy the median semi-axis
error (max over the axes, %), the median centre error (mm), the fraction of trials within the
issue's targets (<= 10 %, <= 5 mm) and the fit time, and writes everything as JSON (with the
command, seed, commit and date) and, with ``--plot``, a PNG of the curves.
Exit status 0; 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from ..bench.quadric_study import (
    DEFAULT_YCB_DIR,
    STRATEGIES,
    YCB_IDS,
    QuadricStudyConfig,
    run_quadric_study,
)
from ._common import args_for_json, git_commit, write_json
from ._text import finish_help

NAME = "quadric-study"
HELP = "quadric (ellipsoid) error against the number of views: active vs random vs circular views"


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip quadric-study`` to ``parser``."""
    parser.add_argument("--trials", type=int, default=10, metavar="N", help="random ellipsoids (count; default 10)")
    parser.add_argument("--mesh-trials", type=int, default=2, metavar="N", help="placements per YCB mesh (count; default 2; 0: none)")
    parser.add_argument("--max-views", type=int, default=8, metavar="N", help="views per sequence (count; default 8)")
    parser.add_argument("--sigma-px", type=float, default=0.5, metavar="PX", help="edge-point noise per axis, px (default 0.5)")
    parser.add_argument("--objects", nargs="+", default=list(YCB_IDS), metavar="ID", help="YCB ids (default: all 8)")
    parser.add_argument("--ycb-dir", default=DEFAULT_YCB_DIR, metavar="DIR", help="folder of <id>/textured.obj")
    parser.add_argument("--strategies", nargs="+", default=list(STRATEGIES), choices=list(STRATEGIES), help="view strategies")
    parser.add_argument("--seed", type=int, default=1, metavar="SEED", help="random seed (integer; default 1)")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the study as JSON to PATH")
    parser.add_argument("--plot", metavar="PNG", default=None, help="write the curves as a PNG to PNG")
    finish_help(parser, __doc__)


def _table(result: dict, family: str, max_views: int) -> Table:
    t = Table(title=f"{family}: median semi-axis error (%) / median centre error (mm) / within targets, by views")
    t.add_column("strategy")
    for n in range(1, max_views + 1):
        t.add_column(str(n), justify="right")
    t.add_column("fit max (s)", justify="right")
    for strategy, res in result[family].items():
        s = res["summary"]
        cells = [f"{100 * a:.1f} / {c:.1f} / {w:.2f}" for a, c, w in
                 zip(s["axis_error_max_median"], s["centre_error_mm_median"], s["within_targets"])]
        t.add_row(strategy, *cells, f"{np.nanmax(s['fit_time_s_max']):.3f}")
    return t


def plot_quadric_views(result: dict, path: str | Path) -> Path:
    """Median semi-axis error and centre error against the number of views, per family and strategy."""
    from ..viz.plots import plt, save_figure

    fams = [f for f in ("ellipsoid", "mesh") if result.get(f)]
    fig, axes = plt.subplots(len(fams), 2, figsize=(11, 4 * len(fams)), squeeze=False)
    for i, fam in enumerate(fams):
        for strategy, res in result[fam].items():
            s = res["summary"]
            axes[i, 0].plot(s["n_views"], 100 * np.asarray(s["axis_error_max_median"]), marker="o", label=strategy)
            axes[i, 1].plot(s["n_views"], s["centre_error_mm_median"], marker="o", label=strategy)
        axes[i, 0].axhline(10.0, color="grey", ls="--", lw=0.8)
        axes[i, 1].axhline(5.0, color="grey", ls="--", lw=0.8)
        for j, lab in enumerate(("median semi-axis error, max over axes (%)", "median centre error (mm)")):
            axes[i, j].set_yscale("log")
            axes[i, j].set_xlabel("views")
            axes[i, j].set_ylabel(lab)
            axes[i, j].set_title(fam)
            axes[i, j].legend()
    return save_figure(fig, path)


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip quadric-study``; returns the exit status."""
    out = Console()
    if args.trials < 0 or args.mesh_trials < 0 or args.max_views < 1 or not args.sigma_px >= 0:
        raise ValueError("expected --trials >= 0, --mesh-trials >= 0, --max-views >= 1 and --sigma-px >= 0 px, got "
                         f"{args.trials!r}, {args.mesh_trials!r}, {args.max_views!r}, {args.sigma_px!r}")
    missing = [o for o in args.objects if args.mesh_trials and not (Path(args.ycb_dir) / o / "textured.obj").is_file()]
    if missing:
        raise ValueError(f"--objects: no textured.obj under {args.ycb_dir} for {missing}")
    cfg = QuadricStudyConfig(max_views=args.max_views, ellipsoid_trials=args.trials, mesh_trials=args.mesh_trials,
                             objects=tuple(args.objects), ycb_dir=args.ycb_dir, sigma_px=args.sigma_px,
                             strategies=tuple(args.strategies))
    result = run_quadric_study(cfg, args.seed, include_meshes=args.mesh_trials > 0)
    for fam in ("ellipsoid", "mesh"):
        if result.get(fam):
            out.print(_table(result, fam, cfg.max_views))
    if result["references"]:
        rt = Table(title="mesh reference ellipsoids (fit to exact silhouettes of the dense views) vs OBB half-extents")
        for col in ("object", "views", "semi-axes (mm)", "OBB half-extents (mm)", "ratio"):
            rt.add_column(col)
        for name, r in result["references"].items():
            if r.get("success"):
                rt.add_row(name, str(r["views"]), " ".join(f"{1e3 * a:.1f}" for a in r["semi_axes_m"]),
                           " ".join(f"{1e3 * a:.1f}" for a in r["obb_half_extents_m"]), " ".join(f"{x:.2f}" for x in r["ratio_to_obb"]))
        out.print(rt)
    command = (f"vismanip {NAME} --trials {args.trials} --mesh-trials {args.mesh_trials} --max-views {args.max_views} "
               f"--sigma-px {args.sigma_px:g} --seed {args.seed}" + (f" --json {args.json}" if args.json else "")
               + (f" --plot {args.plot}" if args.plot else ""))
    result.update({"command": command,
                   "args": args_for_json(args), "commit": git_commit(),
                   "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")})
    if args.json:
        out.print(f"wrote {write_json(args.json, result)}")
    if args.plot:
        out.print(f"wrote {plot_quadric_views(result, args.plot)}")
    return 0
