"""``vismanip throw-bound``: benchmark of the monocular trajectory estimation (papers/000,
"3D Monocular Robotic Ball Catching").

Example::

    vismanip throw-bound --trials 100 --timing --json bound.json

On a synthetic throw nearly straight at an in-hand camera
(:mod:`vismanip.estimation.synthetic_throw`: tennis ball thrown from (3.5, 0, 1.3) m to
(0.55, 0, 0.55) m in 0.9 s, 640x480 camera with 60 deg vertical FOV 0.25 m from the arrival
point, looking at the ball) it prints, for a camera that only rotates, one that also
translates sideways, and the rotating camera with the apparent radius:

- the Cramér-Rao bound of the catch-point error (``sqrt(trace)``, m) with the frames up to
  0.3, 0.2 and 0.1 s before arrival (:func:`vismanip.estimation.crb.catch_point_crb`);
- with ``--trials N``: the RMS catch-point error of the linear estimate and of the nonlinear
  refinement over N noisy trials (same cut-offs);
- with ``--timing``: the time per frame of
  :class:`vismanip.estimation.ballistic_tracker.IncrementalBallisticEstimator` (ms; CPU time of
  this process, which a shared machine does not inflate, and the wall-clock median).

Exit status 0, or 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from ..estimation.ballistic_fit import BallisticFitConfig, fit_rays
from ..estimation.ballistic_tracker import IncrementalBallisticEstimator
from ..estimation.crb import BallFlight, CameraPath, PixelNoise, catch_point_crb
from ..estimation.synthetic_throw import MonocularThrowConfig, simulate_monocular_throw
from ._common import args_for_json
from ._text import finish_help

NAME = "throw-bound"
HELP = "Cramér-Rao bound, Monte Carlo and timing of the monocular ball-trajectory estimation"

CUTOFFS_S = (0.3, 0.2, 0.1)


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``vismanip throw-bound`` to ``parser``."""
    parser.add_argument("--sigma-px", type=float, default=0.5, metavar="PX", help="centroid noise per axis, px (default 0.5)")
    parser.add_argument("--sigma-radius-px", type=float, default=0.3, metavar="PX", help="apparent-radius noise, px (default 0.3)")
    parser.add_argument("--side-speed", type=float, default=0.5, metavar="MPS", help="sideways camera speed of the translating case, m/s (default 0.5)")
    parser.add_argument("--rate-hz", type=float, default=60.0, metavar="HZ", help="frame rate, Hz (default 60)")
    parser.add_argument("--trials", type=int, default=0, metavar="N", help="Monte-Carlo trials of the estimators per case (count; default 0: none)")
    parser.add_argument("--seed", type=int, default=0, metavar="SEED", help="random seed of the noise (integer)")
    parser.add_argument("--timing", action="store_true", help="time the frame-by-frame estimator (ms per update; no unit)")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the numbers as JSON to PATH")
    finish_help(parser, __doc__)


def _cases(args: argparse.Namespace) -> dict[str, tuple[MonocularThrowConfig, bool]]:
    """The three cases: name -> (throw and camera, whether the estimators use the apparent radius)."""
    base = MonocularThrowConfig(rate_hz=float(args.rate_hz))
    return {
        "rotate": (base, False),
        "translate": (replace(base, side_speed_mps=float(args.side_speed)), False),
        "rotate+radius": (base, True),
    }


def _timing(th, sigma_px: float, sigma_r: float | None, rng: np.random.Generator) -> dict:
    """Time per update (ms, CPU and wall clock) of the frame-by-frame estimator on one noisy throw."""
    cfg = BallisticFitConfig(ball_radius_m=th.ball_radius_m if sigma_r is not None else None)
    inc = IncrementalBallisticEstimator(th.model, cfg)
    uv = th.uv + rng.normal(0.0, sigma_px, th.uv.shape)
    ms, cpu, ok = [], [], []
    for k in range(len(th.t_s)):
        kw = {"radius_px": th.radius_px[k] + rng.normal(0.0, sigma_r), "sigma_radius_px": sigma_r} if sigma_r else {}
        t0, c0 = time.perf_counter(), time.process_time()
        est = inc.add_pixel(th.t_s[k], uv[k], th.camera, th.T_world_cam[k], sigma_px, **kw)
        if est is not None:
            ms.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
            ok.append(est.success)
    good = [c for c, s in zip(cpu, ok) if s]
    return {
        "n_frames": len(th.t_s),
        "n_updates": len(ms),
        "n_successful": len(good),
        "wall_median_ms": float(np.median(ms)),
        "cpu_median_ms": float(np.median(cpu)),
        "cpu_median_successful_ms": float(np.median(good)) if good else float("nan"),
        "cpu_p90_ms": float(np.percentile(cpu, 90)),
        "cpu_max_ms": float(np.max(cpu)),
        "cpu_last10_median_ms": float(np.median(cpu[-10:])),
    }


def _check_args(args: argparse.Namespace) -> None:
    """A ValueError naming the option when an argument is not valid."""
    for name in ("sigma_px", "sigma_radius_px", "rate_hz"):
        if not getattr(args, name) > 0:
            raise ValueError(f"--{name.replace('_', '-')}: expected a value > 0, got {getattr(args, name)!r}")
    if args.trials < 0:
        raise ValueError(f"--trials: expected a count >= 0, got {args.trials!r}")


def _monte_carlo(th, radius: bool, sig_r: float | None, args: argparse.Namespace, rng: np.random.Generator) -> dict:
    """RMS and median catch-point errors (m) of the nonlinear fit and RMS of its linear start
    over ``args.trials`` noisy trials, and the failed fits, per cut-off before arrival."""
    fit_cfg = BallisticFitConfig(ball_radius_m=th.ball_radius_m if radius else None)
    lin_err = {c: [] for c in CUTOFFS_S}
    nl_err = {c: [] for c in CUTOFFS_S}
    failed = {c: 0 for c in CUTOFFS_S}
    for _ in range(args.trials):
        for c in CUTOFFS_S:
            obs = th.rays(rng, float(args.sigma_px), sigma_radius_px=sig_r, until_s=th.t_arrival_s - c)
            est = fit_rays(obs, th.model, fit_cfg)
            if not est.success:
                failed[c] += 1
                continue
            nl_err[c].append(np.linalg.norm(est.predict_at(th.t_arrival_s).p - th.p_arrival))
            lin = est.linear
            p_lin = th.model.positions(lin.p0, lin.v0, np.array([th.t_arrival_s]), lin.t0_s)[0]
            lin_err[c].append(np.linalg.norm(p_lin - th.p_arrival))

    def rms(v):
        return float(np.sqrt(np.mean(np.square(v)))) if v else float("nan")

    def med(v):
        return float(np.median(v)) if v else float("nan")

    return {
        "nonlinear_rms_m": {f"{c:g}": rms(nl_err[c]) for c in CUTOFFS_S},
        "nonlinear_median_m": {f"{c:g}": med(nl_err[c]) for c in CUTOFFS_S},
        "linear_rms_m": {f"{c:g}": rms(lin_err[c]) for c in CUTOFFS_S},
        "failed": {f"{c:g}": failed[c] for c in CUTOFFS_S},
    }


def _case_results(cfg: MonocularThrowConfig, radius: bool, args: argparse.Namespace, rng: np.random.Generator) -> dict:
    """One case: the Cramér-Rao bound per cut-off, and the Monte Carlo errors and the timing
    where asked."""
    th = simulate_monocular_throw(cfg)
    sig_r = float(args.sigma_radius_px) if radius else None
    noise = PixelNoise(float(args.sigma_px), th.ball_radius_m if radius else None, sig_r)
    bound = catch_point_crb(BallFlight(p0=th.p0, v0=th.v0, t0_s=0.0, model=th.model), CameraPath(th.t_s, th.T_world_cam, th.camera), noise,
                            th.t_arrival_s)
    res: dict = {"crb_m": {f"{c:g}": bound.bound_before_arrival(c) for c in CUTOFFS_S}}
    if args.trials:
        res.update(_monte_carlo(th, radius, sig_r, args, rng))
    if args.timing:
        res["timing"] = _timing(th, float(args.sigma_px), sig_r, rng)
    return res


def _print_tables(out: Console, results: dict[str, dict], args: argparse.Namespace) -> None:
    """The catch-point error table (bound and estimators) and, with ``--timing``, the timing table."""
    table = Table(title=f"Catch-point error (m) before arrival, {args.sigma_px:g} px at {args.rate_hz:g} Hz")
    table.add_column("case")
    table.add_column("quantity")
    for c in CUTOFFS_S:
        table.add_column(f"{c:g} s", justify="right")
    for name, res in results.items():
        keys = [("CRB", "crb_m")]
        if args.trials:
            keys += [("nonlinear RMS", "nonlinear_rms_m"), ("nonlinear median", "nonlinear_median_m"),
                     ("linear RMS", "linear_rms_m")]
        for label, key in keys:
            table.add_row(name, label, *[f"{res[key][f'{c:g}']:.4f}" for c in CUTOFFS_S])
        if args.trials and any(res["failed"].values()):
            table.add_row(name, "failed fits", *[str(res["failed"][f"{c:g}"]) for c in CUTOFFS_S])
    out.print(table)
    if args.timing:
        tt = Table(title="Frame-by-frame estimator, CPU time per update (ms)")
        for col in ("case", "updates (ok)", "median", "median ok", "p90", "max", "last 10", "wall median"):
            tt.add_column(col, justify="right" if col != "case" else "left")
        for name, res in results.items():
            r = res["timing"]
            tt.add_row(name, f"{r['n_updates']} ({r['n_successful']})", f"{r['cpu_median_ms']:.2f}",
                       f"{r['cpu_median_successful_ms']:.2f}", f"{r['cpu_p90_ms']:.2f}", f"{r['cpu_max_ms']:.2f}",
                       f"{r['cpu_last10_median_ms']:.2f}", f"{r['wall_median_ms']:.2f}")
        out.print(tt)


def run(args: argparse.Namespace) -> int:
    """Run ``vismanip throw-bound``; returns the exit status."""
    out = Console()
    _check_args(args)
    rng = np.random.default_rng(args.seed)
    results: dict[str, dict] = {}
    for name, (cfg, radius) in _cases(args).items():
        results[name] = _case_results(cfg, radius, args, rng)
    _print_tables(out, results, args)
    if args.json:
        Path(args.json).write_text(json.dumps({"args": args_for_json(args), "results": results}, indent=2))
        out.print(f"wrote {args.json}")
    return 0
