"""``vismanip estimate-throw``: fit a ball trajectory to recorded observations (lecture 000,
"3D Monocular Robotic Ball Catching", slides 15-17/54).

Example::

    vismanip estimate-throw throw.csv --fit-drag --predict-at 0.8,0.9 --json fit.json

The CSV has a header row and either rays (``t_s, cx, cy, cz, dx, dy, dz``: camera centre and ray
direction in the world frame) or 3-D points (``t_s, x, y, z``), see
:mod:`vismanip.estimation.observation_csv`. Two models are fitted: ``drag_free`` (the parabola;
linear estimate then nonlinear refinement) and ``drag`` (quadratic drag with the constant
``--drag-k``, or fitted with ``--fit-drag``). The table gives, per model, ``p0`` and ``v0`` at the
first observation's time, the drag constant, the residual RMS (rays: normalised image units,
shown in mrad; points: mm) and the predicted positions at ``--predict-at``. Exit status: 0 when both
fits succeed, 1 when a fit fails, 2 for bad arguments or a bad file.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from ..estimation.ballistic_fit import (
    BallisticEstimate,
    BallisticFitConfig,
    fit_points,
    fit_rays,
)
from ..estimation.ballistics import BallisticModel
from ..estimation.observation_csv import read_observations_csv
from ..estimation.observations import PointObservations, RayObservations

NAME = "estimate-throw"
HELP = "fit drag-free and drag ballistic models to a CSV of rays or 3-D points"

# Tennis ball (57 g, 67 mm, Cd 0.51 in free flight after Cross & Lindsey; air 1.2 kg/m^3):
# k = rho Cd A / (2 m) ≈ 0.019, about 0.02 1/m (vismanip.estimation.ballistics.drag_constant).
DEFAULT_DRAG_K = 0.02

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip estimate-throw`` to ``parser``."""
    parser.add_argument("file", metavar="FILE.csv", help="observations: header row, then t_s (s) and cx,cy,cz,dx,dy,dz (m) or x,y,z (m)")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the fits as JSON to PATH")
    add_fit_options(parser)
    parser.add_argument(
        "--predict-at", default="", metavar="T1,T2,...",
        help="times at which to predict the ball's position, s, comma-separated, on the file's clock",
    )


def add_fit_options(parser: argparse.ArgumentParser) -> None:
    """The fit's options ``--fit-drag``, ``--drag-k``, ``--gravity`` (shared with ``track-ball``)."""
    parser.add_argument("--fit-drag", action="store_true", help="estimate the drag constant k of the drag model (no unit)")
    parser.add_argument(
        "--drag-k", type=float, default=DEFAULT_DRAG_K, metavar="K",
        help=f"drag constant k = rho Cd A / (2 m) of the drag model, 1/m; the start value with --fit-drag "
        f"(default {DEFAULT_DRAG_K}: a tennis ball)",
    )
    parser.add_argument("--gravity", type=float, default=9.81, metavar="G", help="gravity, m/s^2, along the world's -z (default 9.81)")


def check_fit_options(args: argparse.Namespace) -> None:
    """Raise ValueError for a bad ``--gravity`` or ``--drag-k``."""
    if not (args.gravity > 0 and math.isfinite(args.gravity)):
        raise ValueError(f"--gravity: expected a value > 0 (m/s^2), got {args.gravity!r}")
    if not (args.drag_k >= 0 and math.isfinite(args.drag_k)):
        raise ValueError(f"--drag-k: expected a value >= 0 (1/m), got {args.drag_k!r}")


def _parse_times(text: str) -> list[float]:
    if not text.strip():
        return []
    out = []
    for part in text.split(","):
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"--predict-at: expected comma-separated times in s, got {part.strip()!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"--predict-at: expected finite times in s, got {part.strip()!r}")
        out.append(v)
    return out


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _json_list(a: np.ndarray) -> list[float | None]:
    return [_num(float(v)) for v in np.asarray(a, dtype=float).ravel()]


def _model_dict(est: BallisticEstimate, fitted_k: bool, times: list[float], rms_unit: str) -> dict:
    std = np.sqrt(np.clip(np.diag(est.covariance), 0.0, None)) if est.success else np.full(est.n_params, np.nan)
    predicted = []
    for t in times:
        pr = est.predict_at(t)
        predicted.append({"t_s": t, "p": _json_list(pr.p), "std_m": _num(pr.std_m) if pr.success else None})
    return {
        "success": est.success,
        "reason": est.reason,
        "t0_s": est.t0_s,
        "p0": _json_list(est.p0),
        "v0": _json_list(est.v0),
        "p0_std": _json_list(std[:3]),
        "v0_std": _json_list(std[3:6]),
        "drag_k": _num(est.drag_k),
        "drag_k_fitted": fitted_k,
        "drag_k_std": _num(float(std[6])) if fitted_k else None,
        "residual_rms": _num(est.residual_rms),
        "residual_rms_unit": rms_unit,
        "n_obs": est.n_obs,
        "predicted": predicted,
    }


def _fmt(v: np.ndarray, scale: float = 1.0, digits: int = 3) -> str:
    return "(" + ", ".join(f"{x * scale:.{digits}f}" for x in v) + ")"


def fit_throw(obs: RayObservations | PointObservations, args: argparse.Namespace) -> dict[str, BallisticEstimate]:
    """The two fits of ``estimate-throw`` on ``obs``: ``drag_free`` (the parabola) and ``drag``
    (constant ``args.drag_k``, or fitted with ``args.fit_drag``), gravity ``args.gravity``
    along the world's -z."""
    g = (0.0, 0.0, -float(args.gravity))
    fit = fit_rays if isinstance(obs, RayObservations) else fit_points
    return {
        "drag_free": fit(obs, BallisticModel(0.0, g), BallisticFitConfig()),
        "drag": fit(obs, BallisticModel(float(args.drag_k), g), BallisticFitConfig(fit_drag=bool(args.fit_drag))),
    }


def fits_dict(obs, fits: dict[str, BallisticEstimate], args: argparse.Namespace, times: list[float], file: str) -> dict:
    """The JSON of ``estimate-throw``: the observations' kind and count, then each model."""
    is_rays = isinstance(obs, RayObservations)
    data = {"file": file, "kind": "rays" if is_rays else "points", "n_obs": len(obs), "gravity_mps2": float(args.gravity)}
    for name, est in fits.items():
        data[name] = _model_dict(est, name == "drag" and bool(args.fit_drag), times, "rad" if is_rays else "m")
    return data


def fits_table(obs, fits: dict[str, BallisticEstimate], args: argparse.Namespace, times: list[float], name: str) -> Table:
    """The table of ``estimate-throw`` for people: per model p0, v0, k, residual RMS, predictions."""
    is_rays = isinstance(obs, RayObservations)
    kind = "rays" if is_rays else "points"
    table = Table(title=f"Ballistic fits of {name}: {len(obs)} {kind}, t0 = {obs.t_s.min():.4f} s")
    table.add_column("quantity")
    table.add_column("unit")
    for model in fits:
        table.add_column(model, justify="right")
    ok = {model: est.success for model, est in fits.items()}
    table.add_row("status", "-", *["ok" if est.success else "failed" for est in fits.values()])
    table.add_row("p0", "m", *[_fmt(est.p0) for est in fits.values()])
    table.add_row("v0", "m/s", *[_fmt(est.v0) for est in fits.values()])
    table.add_row("k", "1/m", *[f"{est.drag_k:.4f}" + (" (fit)" if model == "drag" and args.fit_drag else "")
                                for model, est in fits.items()])
    table.add_row("residual RMS", "mrad" if is_rays else "mm", *[f"{est.residual_rms * 1e3:.3f}" for est in fits.values()])
    for t in times:
        table.add_row(f"p({t:g} s)", "m", *[_fmt(est.predict_at(t).p) if ok[model] else "-" for model, est in fits.items()])
    return table


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip estimate-throw``; returns the exit status."""
    out = Console()
    err = Console(stderr=True, soft_wrap=True)
    try:
        times = _parse_times(getattr(args, "predict_at", "") or "")
        check_fit_options(args)
        obs = read_observations_csv(args.file)
    except ValueError as exc:
        err.print(f"[red]error:[/red] {exc}")
        return 2
    fits = fit_throw(obs, args)
    data = fits_dict(obs, fits, args, times, str(args.file))
    out.print(fits_table(obs, fits, args, times, Path(args.file).name))
    if args.json:
        Path(args.json).write_text(json.dumps(data, indent=2))
        out.print(f"wrote {args.json}")
    failed = [name for name, est in fits.items() if not est.success]
    if failed:
        for name in failed:
            err.print(f"[red]fit {name} failed:[/red] {fits[name].reason}")
        return 1
    return 0
