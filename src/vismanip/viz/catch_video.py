"""What the catching video draws on the hand camera's frames: the detector's dynamic window, the
ball the skill detected and the catch point it predicted (from the skill's report:
``search_windows``, ``ReportKey.DETECTED``, ``ReportKey.PREDICTIONS``)."""

from __future__ import annotations

import bisect
from typing import Any, Callable

import cv2
import numpy as np

from ..runtime import ReportKey

__all__ = ["catch_overlay"]

DETECTION_RGB = (60, 255, 60)
CATCH_POINT_RGB = (255, 60, 255)
WINDOW_RGB = (255, 200, 0)


def catch_overlay(report: dict[str, Any], camera, path_t: np.ndarray, path_T: np.ndarray) -> Callable:
    """``overlay(frame, rgb)`` for :func:`vismanip.viz.video.side_by_side_video`.

    Parameters
    ----------
    report : the catching skill's report: ``detected`` rows ``(t_capture_s, u, v, radius_px)``,
        ``predictions`` dicts with ``t_last_frame_s`` (the newest frame the estimate used) and,
        when a plan came of it, ``p_catch_world`` (the predicted catch point, world, m).
    camera : the hand camera's intrinsics (``project(p_cam) -> uv``).
    path_t, path_T : the camera's capture times (N,) and poses ``T_world_cam`` (N, 4, 4), to draw
        the predicted point where it lies in each frame.

    A frame shows the window the detector searched (a box; the whole image when it searched it
    all), its detection (a ring of the detected radius), and the catch point predicted from the
    frames up to it (a cross) with the time the skill predicted for the catch.
    """
    windows = {round(float(w[0]), 6): tuple(int(x) for x in w[1:5]) for w in report.get("search_windows") or []}
    detected = {round(float(d[0]), 6): (float(d[1]), float(d[2]), float(d[3])) for d in report.get(ReportKey.DETECTED) or []}
    preds = sorted((p for p in report.get(ReportKey.PREDICTIONS) or [] if p.get("p_catch_world") is not None
                    and p.get("t_last_frame_s") is not None), key=lambda p: p["t_last_frame_s"])
    pred_t = [p["t_last_frame_s"] for p in preds]
    path_t = np.asarray(path_t, float)

    def overlay(frame, rgb: np.ndarray) -> np.ndarray:
        img = np.ascontiguousarray(rgb.copy())
        win = windows.get(round(float(frame.t_capture_s), 6))
        if win is not None and (win[2] - win[0], win[3] - win[1]) != (img.shape[1], img.shape[0]):
            cv2.rectangle(img, (win[0], win[1]), (win[2] - 1, win[3] - 1), WINDOW_RGB, 1)
            cv2.putText(img, "window", (win[0] + 2, max(12, win[1] - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WINDOW_RGB, 1, cv2.LINE_AA)
        d = detected.get(round(float(frame.t_capture_s), 6))
        if d is not None:
            u, v, r = d
            cv2.circle(img, (int(round(u)), int(round(v))), max(2, int(round(r))), DETECTION_RGB, 2, cv2.LINE_AA)
            cv2.putText(img, "detected", (int(u) + int(r) + 4, int(v)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, DETECTION_RGB, 1, cv2.LINE_AA)
        k = bisect.bisect_right(pred_t, float(frame.t_capture_s) + 1e-9) - 1
        if k >= 0 and len(path_t):
            i = int(np.clip(np.searchsorted(path_t, frame.t_capture_s), 0, len(path_t) - 1))
            T = np.asarray(path_T[i], float)
            p_cam = T[:3, :3].T @ (np.asarray(preds[k]["p_catch_world"], float) - T[:3, 3])
            if p_cam[2] > 0.05:
                u, v = camera.project(p_cam[None])[0]
                if abs(u) < 1e4 and abs(v) < 1e4:
                    c = (int(round(u)), int(round(v)))
                    cv2.drawMarker(img, c, CATCH_POINT_RGB, cv2.MARKER_CROSS, 18, 2)
                    cv2.putText(img, f"catch point (t = {preds[k]['t_catch_s']:.2f} s)", (c[0] + 10, c[1] - 8),
                                cv2.FONT_HERSHEY_SIMPLEX, 0.45, CATCH_POINT_RGB, 1, cv2.LINE_AA)
        return img

    return overlay
