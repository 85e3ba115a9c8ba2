"""Pictures of the interception command (papers/004, Ch. IV): the overlay of the Kinect video,
the blur study's error plot and a recorded episode's cup and paddle paths."""

from __future__ import annotations

from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from ..camera.pinhole import PinholeCamera
from ..runtime import ReportKey
from .plots import save_figure

__all__ = ["interception_overlay", "plot_blur_study", "plot_intercept_paths"]


def interception_overlay(report: dict, camera: PinholeCamera, T_world_cam: np.ndarray):
    """``overlay(frame, rgb)`` for :func:`vismanip.viz.video.side_by_side_video`: draws the first
    frame's blur streak (cyan), the estimated velocity (red arrow: the displacement in 80 ms)
    and the predicted interception point (green cross) of an interception skill's ``report``
    on the detection camera's image (``camera`` intrinsics, ``T_world_cam`` (4, 4) its pose)."""
    blur = report.get(ReportKey.BLUR) or {}
    est = report.get(ReportKey.FIRST_ESTIMATE) or {}
    first_idx = report.get(ReportKey.FIRST_DETECTION_FRAME)
    plans = report.get(ReportKey.PLANS) or []
    R_cw = T_world_cam[:3, :3].T
    t_cw = -R_cw @ T_world_cam[:3, 3]

    def project(p_w):
        pc = R_cw @ np.asarray(p_w, dtype=float) + t_cw
        if pc[2] <= 0.05:
            return None
        uv = camera.project(pc[None])[0]
        return int(round(uv[0])), int(round(uv[1]))

    def overlay(frame, rgb):
        img = np.ascontiguousarray(rgb.copy())
        if first_idx is not None and frame.index >= first_idx and est:
            if frame.index == first_idx and blur.get("success") and np.all(np.isfinite(blur.get("streak_center_uv", [np.nan]))):
                c = np.asarray(blur["streak_center_uv"])
                e = np.asarray(blur["direction_uv"])
                K = float(blur.get("K_px") or 0.0)
                a, b = c - 0.5 * K * e, c + 0.5 * K * e
                cv2.line(img, tuple(int(x) for x in a), tuple(int(x) for x in b), (0, 255, 255), 2, cv2.LINE_AA)
                cv2.circle(img, tuple(int(x) for x in c), 3, (0, 255, 255), -1)
                cv2.putText(img, f"blur {K:.1f} px  |v| {blur.get('speed_mps', float('nan')):.2f} m/s", (8, 470),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 0), 1, cv2.LINE_AA)
            p0, v = np.asarray(est["p_world"]), np.asarray(est["v_world"])
            a, b = project(p0), project(p0 + 0.08 * v)  # the displacement in 80 ms
            if a is not None and b is not None and frame.index == first_idx:
                cv2.arrowedLine(img, a, b, (255, 60, 60), 2, cv2.LINE_AA, tipLength=0.25)
            if plans:
                q = project(plans[-1]["p_target_world"])
                if q is not None:
                    cv2.drawMarker(img, q, (60, 255, 60), cv2.MARKER_CROSS, 16, 2)
        return img

    return overlay


def plot_blur_study(path: Path, rows) -> Path:
    """The blur estimator's speed error (%) on lab-rendered frames (rows of
    :func:`vismanip.bench.intercept_study.blur_study`), against the true speed and against the
    direction in the image."""
    sp = np.array([r.speed_mps for r in rows])
    di = np.array([r.direction_deg for r in rows])
    er = np.array([r.speed_error for r in rows]) * 100.0
    ok = np.isfinite(er)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    ax.scatter(sp[ok], er[ok], s=14, alpha=0.7)
    for s in np.unique(sp):
        m = ok & (sp == s)
        if m.any():
            ax.plot(s, np.median(er[m]), "k_", ms=18, mew=2)
    ax.axhspan(-5, 5, color="tab:green", alpha=0.1, label="+-5 %")
    ax.set_xlabel("true speed across the image (m/s)")
    ax.set_ylabel("speed error (%)")
    ax.set_title("blur speed error vs speed (bars: medians)")
    ax.legend()
    ax.grid(alpha=0.3)
    ax = axes[1]
    sc = ax.scatter(di[ok], er[ok], c=sp[ok], s=14, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="speed (m/s)")
    ax.axhspan(-5, 5, color="tab:green", alpha=0.1)
    ax.set_xlabel("direction in the image (deg, from u towards v)")
    ax.set_ylabel("speed error (%)")
    ax.set_title(f"vs direction ({int((~ok).sum())} of {len(rows)} frames not measured)")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_intercept_paths(path: Path, t_s, cup_m, tool_m, volume, title: str = "", contact_s=None, deadline_s=None) -> Path:
    """Cup and paddle paths from the launch (world frame, m): side (x-z) and top (x-y) views with
    the working volume (``lower`` / ``upper`` corners, m), and their distance over time, with
    the deadline and the contact time (s) where given."""
    cup, tool, t = np.asarray(cup_m), np.asarray(tool_m), np.asarray(t_s)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, (i, j, name) in zip(axes[:2], ((0, 2, "side view (x-z)"), (0, 1, "top view (x-y)"))):
        lo, hi = volume.lower, volume.upper
        ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], fill=False, ls="--", color="tab:green", label="working volume"))
        ax.plot(cup[:, i], cup[:, j], color="tab:orange", label="cup")
        ax.plot(tool[:, i], tool[:, j], color="tab:blue", label="paddle face")
        ax.plot(cup[0, i], cup[0, j], "o", color="tab:orange")
        ax.set_xlabel("xyz"[i] + " (m)")
        ax.set_ylabel("xyz"[j] + " (m)")
        ax.set_title(name)
        ax.axis("equal")
        ax.grid(alpha=0.3)
    axes[0].legend()
    ax = axes[2]
    ax.plot(t, np.linalg.norm(cup - tool, axis=1), color="k")
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("cup centre to paddle face (m)")
    if deadline_s is not None:
        ax.axvline(deadline_s, color="tab:gray", ls=":", label="deadline (first frame + t)")
    if contact_s is not None:
        ax.axvline(contact_s, color="tab:red", ls="--", label="contact")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    return save_figure(fig, path)
