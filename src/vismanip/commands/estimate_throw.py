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
shown in mrad; points: mm) and the predicted positions at ``--predict-at``. A fitted k is kept
>= 0, and a note says when the data do not determine it; ``--fit-gravity-direction`` fits the
gravity vector too and reports its magnitude and its angle from -z. Exit status: 0 when both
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
from ._text import finish_help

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
    finish_help(parser, __doc__)


def add_fit_options(parser: argparse.ArgumentParser) -> None:
    """The fit's options ``--fit-drag``, ``--drag-k``, ``--gravity``, ``--gravity-vector`` and
    ``--fit-gravity-direction`` (shared with ``track-ball``)."""
    parser.add_argument("--fit-drag", action="store_true",
                        help="estimate the drag constant k (1/m) of the drag model, constrained to k >= 0; the table says "
                        "when the data do not determine it (k at 0, or its standard error above its value)")
    parser.add_argument(
        "--drag-k", type=float, default=DEFAULT_DRAG_K, metavar="K",
        help=f"drag constant k = rho Cd A / (2 m) of the drag model, 1/m; the start value with --fit-drag "
        f"(default {DEFAULT_DRAG_K}: a tennis ball)",
    )
    parser.add_argument("--gravity", type=float, default=9.81, metavar="G", help="gravity, m/s^2, along the world's -z (default 9.81)")
    parser.add_argument("--gravity-vector", default=None, metavar="GX,GY,GZ",
                        help="gravity as a world vector, m/s^2, instead of --gravity along -z: e.g. the vector that "
                        "--fit-gravity-direction found on a calibration throw; write --gravity-vector=GX,GY,GZ when GX < 0 (default: none)")
    parser.add_argument("--fit-gravity-direction", action="store_true",
                        help="estimate the gravity vector (3 components, m/s^2) from the data too, starting from "
                        "--gravity/--gravity-vector: on motion capture the vertical is rarely exactly gravity's; the "
                        "table gives the fitted vector, its magnitude and its angle from -z (deg)")


def check_fit_options(args: argparse.Namespace) -> None:
    """Raise ValueError for a bad ``--gravity``, ``--gravity-vector`` or ``--drag-k``."""
    if not (args.gravity > 0 and math.isfinite(args.gravity)):
        raise ValueError(f"--gravity: expected a value > 0 (m/s^2), got {args.gravity!r}")
    if not (args.drag_k >= 0 and math.isfinite(args.drag_k)):
        raise ValueError(f"--drag-k: expected a value >= 0 (1/m), got {args.drag_k!r}")
    gravity_vector(args)


def gravity_vector(args: argparse.Namespace) -> np.ndarray:
    """The fits' gravity (3,), m/s^2: ``--gravity-vector``, else ``--gravity`` along the world's -z."""
    text = getattr(args, "gravity_vector", None)
    if not text:
        return np.array([0.0, 0.0, -float(args.gravity)])
    try:
        g = np.array([float(v) for v in text.split(",")])
    except ValueError:
        g = np.array([])
    if g.shape != (3,) or not np.all(np.isfinite(g)) or not np.linalg.norm(g) > 0:
        raise ValueError(f"--gravity-vector: expected three comma-separated numbers GX,GY,GZ (m/s^2), not all 0, got {text!r}")
    return g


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
        "drag_k_at_bound": est.drag_k_at_bound if fitted_k else None,
        "drag_k_determined": (est.success and not est.drag_k_note) if fitted_k else None,
        "drag_k_note": est.drag_k_note if fitted_k else "",
        "gravity": _json_list(est.gravity),
        "gravity_fitted": est.fit_gravity,
        "gravity_std": _json_list(est.gravity_std) if est.fit_gravity else None,
        "gravity_norm_mps2": _num(float(np.linalg.norm(est.gravity))),
        "gravity_angle_from_down_deg": _num(est.gravity_angle_deg),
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
    along the world's -z or ``args.gravity_vector``, fitted too with ``args.fit_gravity_direction``."""
    g = tuple(float(v) for v in gravity_vector(args))
    fit_g = bool(getattr(args, "fit_gravity_direction", False))
    fit = fit_rays if isinstance(obs, RayObservations) else fit_points
    return {
        "drag_free": fit(obs, BallisticModel(0.0, g), BallisticFitConfig(fit_gravity=fit_g)),
        "drag": fit(obs, BallisticModel(float(args.drag_k), g), BallisticFitConfig(fit_drag=bool(args.fit_drag), fit_gravity=fit_g)),
    }


def fits_dict(obs, fits: dict[str, BallisticEstimate], args: argparse.Namespace, times: list[float], file: str) -> dict:
    """The JSON of ``estimate-throw``: the observations' kind and count, then each model."""
    is_rays = isinstance(obs, RayObservations)
    data = {"file": file, "kind": "rays" if is_rays else "points", "n_obs": len(obs), "gravity_mps2": float(args.gravity),
            "gravity_given": _json_list(gravity_vector(args)), "gravity_fitted": bool(getattr(args, "fit_gravity_direction", False))}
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
    table.add_row("k", "1/m", *[_k_text(est, model == "drag" and args.fit_drag) for model, est in fits.items()])
    if getattr(args, "fit_gravity_direction", False):
        table.add_row("g (fit)", "m/s^2", *[_fmt(est.gravity, digits=3) for est in fits.values()])
        table.add_row("|g|", "m/s^2", *[f"{np.linalg.norm(est.gravity):.3f}" for est in fits.values()])
        table.add_row("angle of g from -z", "deg", *[f"{est.gravity_angle_deg:.2f}" for est in fits.values()])
    table.add_row("residual RMS", "mrad" if is_rays else "mm", *[f"{est.residual_rms * 1e3:.3f}" for est in fits.values()])
    for t in times:
        table.add_row(f"p({t:g} s)", "m", *[_fmt(est.predict_at(t).p) if ok[model] else "-" for model, est in fits.items()])
    return table


def _k_text(est: BallisticEstimate, fitted: bool) -> str:
    if not fitted:
        return f"{est.drag_k:.4f}"
    return f"{est.drag_k:.4f} ± {est.drag_k_std:.4f} (fit" + ("; not determined)" if est.drag_k_note else ")")


def fit_notes(fits: dict[str, BallisticEstimate]) -> list[str]:
    """What the table cannot say in a cell: why a fitted k is not determined, per model."""
    return [f"{name}: {est.drag_k_note}" + ("" if est.fit_gravity else "; if the world's z is not quite vertical, try --fit-gravity-direction")
            for name, est in fits.items() if est.drag_k_note]


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip estimate-throw``; returns the exit status."""
    out = Console()
    err = Console(stderr=True, soft_wrap=True)
    times = _parse_times(getattr(args, "predict_at", "") or "")  # bad arguments: ValueError (vismanip prints it)
    check_fit_options(args)
    obs = read_observations_csv(args.file)
    fits = fit_throw(obs, args)
    data = fits_dict(obs, fits, args, times, str(args.file))
    out.print(fits_table(obs, fits, args, times, Path(args.file).name))
    for note in fit_notes(fits):
        err.print(f"[yellow]note:[/yellow] {note}")
    if args.json:
        Path(args.json).write_text(json.dumps(data, indent=2))
        out.print(f"wrote {args.json}")
    failed = [name for name, est in fits.items() if not est.success]
    if failed:
        for name in failed:
            err.print(f"[red]fit {name} failed:[/red] {fits[name].reason}")
        return 1
    return 0
