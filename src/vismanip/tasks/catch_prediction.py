"""Prediction error against time before arrival, and its physical limit (lecture 000, monocular catching).

For a finished catching episode of a skill that reports its estimates (``catch-mono``), this
compares, for each lead time ``dt`` before arrival, the catch point predicted by the estimate
the skill had at ``t_arrival - dt`` with the true ball position at ``t_arrival``, and computes the
Cramér-Rao bound of that prediction from the same frames
(:func:`vismanip.estimation.crb.catch_point_crb`): the true throw, the actual camera path at
the frames' capture times, and the detector's pixel noise *measured in the same episode* (the
skill's detected centroids and radii against the true projections).

``t_arrival`` is the skill's final planned catch time (where the cup meets the ball). Ground
truth is used here, by the bench, to score; skills never see it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..estimation.ballistics import BallisticModel
from ..estimation.crb import BallFlight, CameraPath, PixelNoise, catch_point_crb
from ..spatial import inv_T, transform_points

__all__ = ["LEAD_TIMES_S", "analyse_catch_episode", "summarise_predictions"]

LEAD_TIMES_S = (0.5, 0.4, 0.3, 0.2, 0.1, 0.05)


def _truth_interp(truth: dict[str, Any]):
    t = np.asarray(truth["t_s"], dtype=float)
    P = np.asarray(truth["ball_m"], dtype=float)

    def at(tq: float) -> np.ndarray:
        return np.array([np.interp(tq, t, P[:, k]) for k in range(3)])

    return at


def _robust_std(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 5:
        return float("nan")
    for _ in range(3):  # 3-sigma clipping
        s = float(np.sqrt(np.mean(x**2)))
        keep = np.abs(x) <= 3 * s + 1e-12
        if keep.all():
            break
        x = x[keep]
    return float(np.sqrt(np.mean(x**2)))


def analyse_catch_episode(
    ep, camera: PinholeCamera, camera_name: str, ball_radius_m: float, drag_k: float, gravity, use_radius: bool
) -> dict[str, Any]:
    """Errors and bounds of one episode (empty dict when the skill reported no estimates).

    Returns
    -------
    dict with ``pixel_residuals`` (u, v residuals of the detections, px), ``radius_residuals``
    (px), ``sigma_px`` / ``sigma_radius_px`` (measured), ``t_arrival_s`` and ``by_lead`` mapping
    each lead time (s, as a string) to ``{"error_m", "bound_m", "n_frames", "std_m"}``.
    """
    report = ep.skill_report or {}
    preds = report.get("predictions") or []
    detected = report.get("detected") or []
    t_arr = report.get("t_catch_s")
    truth = (ep.metrics or {}).get("truth")
    if not preds or t_arr is None or truth is None or camera_name not in ep.camera_paths or len(detected) < 5:
        return {}
    p_true = _truth_interp(truth)
    path_t, path_T = ep.camera_paths[camera_name]
    det = np.asarray(detected, dtype=float)
    # --- the detector's noise, measured on this episode
    idx = np.searchsorted(path_t, det[:, 0] - 1e-9)
    ok = (idx < len(path_t)) & (np.abs(path_t[np.minimum(idx, len(path_t) - 1)] - det[:, 0]) < 1e-6)
    det, idx = det[ok], idx[ok]
    T_det = path_T[idx]
    res_uv, res_r = [], []
    for (t, u, v, r), T in zip(det, T_det):
        p_cam = transform_points(inv_T(T), p_true(t))
        d = float(np.linalg.norm(p_cam))
        if p_cam[2] <= 0 or d <= ball_radius_m:
            continue
        uv = camera.project(p_cam)
        res_uv.append([u - uv[0], v - uv[1]])
        res_r.append(r - camera.fx * math.tan(math.asin(ball_radius_m / d)))
    res_uv = np.asarray(res_uv).reshape(-1, 2)
    sigma_px = _robust_std(res_uv.ravel())
    sigma_r = _robust_std(np.asarray(res_r))
    out: dict[str, Any] = {
        "t_arrival_s": float(t_arr),
        "sigma_px": sigma_px,
        "sigma_radius_px": sigma_r,
        "pixel_residuals_rms": float(np.sqrt(np.mean(res_uv**2))) if len(res_uv) else None,
        "by_lead": {},
    }
    if not math.isfinite(sigma_px) or sigma_px <= 0:
        return out
    task = ep.task or {}
    p0 = np.asarray(task["launch_position_m"], dtype=float)
    v0 = np.asarray(task["launch_velocity_mps"], dtype=float)
    model_true = BallisticModel(drag_k, tuple(gravity))
    p_arr = p_true(float(t_arr))
    use_r = use_radius and math.isfinite(sigma_r) and sigma_r > 0
    bound = catch_point_crb(
        BallFlight(p0=p0, v0=v0, t0_s=0.0, model=model_true), CameraPath(det[:, 0], T_det, camera),
        PixelNoise(sigma_px, ball_radius_m if use_r else None, sigma_r if use_r else None), float(t_arr),
    )
    for dt in LEAD_TIMES_S:
        t_cut = float(t_arr) - dt
        avail = [p for p in preds if p["t_s"] <= t_cut + 1e-9 and p.get("t_last_frame_s") is not None]
        if not avail:
            continue
        p = avail[-1]
        m = BallisticModel(max(0.0, float(p["drag_k"])), tuple(gravity))
        p_pred, _ = m.propagate(np.asarray(p["p0"]), np.asarray(p["v0"]), float(t_arr), t0_s=float(p["t0_s"]))
        out["by_lead"][f"{dt:.2f}"] = {
            "error_m": float(np.linalg.norm(p_pred - p_arr)),
            "bound_m": bound.bound_at(float(p["t_last_frame_s"])),
            "n_frames": int(p["n_obs"]),
            "std_m": p.get("std_m"),
        }
    return out


def summarise_predictions(per_trial_metrics: list[dict[str, Any]]) -> dict[str, Any]:
    """Campaign medians of error and bound per lead time, and the pooled detector noise."""
    by: dict[str, dict[str, list[float]]] = {}
    sig, sig_r = [], []
    for m in per_trial_metrics:
        a = (m or {}).get("prediction") or {}
        if a.get("sigma_px") is not None and math.isfinite(a["sigma_px"]):
            sig.append(a["sigma_px"])
        if a.get("sigma_radius_px") is not None and math.isfinite(a["sigma_radius_px"]):
            sig_r.append(a["sigma_radius_px"])
        for k, v in (a.get("by_lead") or {}).items():
            d = by.setdefault(k, {"error_m": [], "bound_m": []})
            d["error_m"].append(v["error_m"])
            if math.isfinite(v["bound_m"]):
                d["bound_m"].append(v["bound_m"])
    out: dict[str, Any] = {
        "detector_sigma_px_median": float(np.median(sig)) if sig else None,
        "detector_sigma_radius_px_median": float(np.median(sig_r)) if sig_r else None,
        "by_lead": {},
    }
    for k in sorted(by, key=lambda s: -float(s)):
        e = by[k]["error_m"]
        b = by[k]["bound_m"]
        out["by_lead"][k] = {
            "trials": len(e),
            "error_median_m": float(np.median(e)) if e else None,
            "error_p90_m": float(np.percentile(e, 90)) if e else None,
            "bound_median_m": float(np.median(b)) if b else None,
            "ratio_error_to_bound": float(np.median(e) / np.median(b)) if e and b and np.median(b) > 0 else None,
        }
    return out
