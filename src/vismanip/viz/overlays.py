"""Drawing what a skill saw on its camera frames (the ``ReportKey.OVERLAYS`` of its report).

Each overlay is a dict ``{"camera": name, "t_capture_s": t, "kind": kind, "data": ...}``:

- ``"click"``: data (u, v), a clicked pixel (drawn as a cross);
- ``"box"``: data [[u0, v0], [u1, v1]], opposite corners;
- ``"points"``: data [[u, v], ...], tracked or detected points;
- ``"targets"``: data [[u, v], ...], where the skill wants those points (drawn as rings);
- ``"line"``: data (a, b, c), the image line a u + b v + c = 0 (an epipolar line);
- ``"conic"``: data, a 3 x 3 conic matrix in pixels (a projected quadric) drawn as its ellipse.

:func:`overlay_drawer` returns the ``overlay(frame, rgb)`` function :func:`vismanip.viz.video.panel_video`
takes for one camera: it draws the overlays of the frame with that capture time (within half a
frame period) and the clicks of any earlier time (a person's click stays on screen).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

__all__ = ["draw_overlay", "overlay_drawer", "episode_video"]

_COLOURS = {"click": (255, 40, 40), "box": (255, 200, 0), "points": (0, 255, 120), "targets": (255, 0, 255),
            "line": (0, 200, 255), "conic": (255, 0, 255)}


def draw_overlay(rgb: np.ndarray, kind: str, data: Any) -> np.ndarray:
    """Draw one overlay on ``rgb`` in place (and return it)."""
    c = _COLOURS.get(kind, (255, 255, 255))
    h, w = rgb.shape[:2]
    if kind == "click":
        u, v = (int(round(x)) for x in np.asarray(data, float).ravel()[:2])
        cv2.drawMarker(rgb, (u, v), c, cv2.MARKER_CROSS, 22, 2)
    elif kind == "box":
        (u0, v0), (u1, v1) = np.asarray(data, float).reshape(2, 2)
        cv2.rectangle(rgb, (int(u0), int(v0)), (int(u1), int(v1)), c, 2)
    elif kind == "points":
        for u, v in np.asarray(data, float).reshape(-1, 2):
            cv2.circle(rgb, (int(round(u)), int(round(v))), 2, c, -1)
    elif kind == "targets":
        for u, v in np.asarray(data, float).reshape(-1, 2):
            if abs(u) < 1e4 and abs(v) < 1e4:
                cv2.circle(rgb, (int(round(u)), int(round(v))), 7, c, 2)
    elif kind == "line":
        a, b, cc = np.asarray(data, float).ravel()[:3]
        pts = []
        if abs(b) > 1e-9:
            pts = [(0, -cc / b), (w - 1, -(cc + a * (w - 1)) / b)]
        elif abs(a) > 1e-9:
            pts = [(-cc / a, 0), (-cc / a, h - 1)]
        if pts:
            p0, p1 = ((int(np.clip(x, -1e4, 1e4)), int(np.clip(y, -1e4, 1e4))) for x, y in pts)
            cv2.line(rgb, p0, p1, c, 2)
    elif kind == "conic":
        C = np.asarray(data, float).reshape(3, 3)
        try:
            from ..estimation.conic_fit import conic_to_ellipse

            (cu, cv_), (a_, b_), ang = conic_to_ellipse(C)
            cv2.ellipse(rgb, (int(cu), int(cv_)), (int(a_), int(b_)), float(np.degrees(ang)), 0, 360, c, 2)
        except Exception:  # noqa: BLE001 - a degenerate conic is simply not drawn
            pass
    return rgb


def overlay_drawer(overlays: Sequence[dict], camera: str, period_s: float):
    """The ``overlay(frame, rgb)`` of ``camera`` for :func:`~vismanip.viz.video.panel_video`."""
    mine = [o for o in overlays or [] if o.get("camera") == camera]
    clicks = [o for o in mine if o.get("kind") in ("click", "box")]

    def draw(frame, rgb):
        out = np.ascontiguousarray(rgb.copy())
        t = frame.t_capture_s
        for o in mine:
            ot = float(o.get("t_capture_s", -1.0))
            if o in clicks and ot <= t + 1e-9 or abs(ot - t) <= period_s / 2:
                draw_overlay(out, o["kind"], o["data"])
        return out

    return draw


def episode_video(path, recording, overlays: Sequence[dict[str, Any]], cameras: Sequence[tuple[str, float]]):
    """The MP4 of a recorded episode: the outside view beside each of ``cameras`` ((name, rate_hz)
    pairs, in order; those without recorded frames are left out) with the skill's ``overlays``
    drawn (:func:`vismanip.viz.video.panel_video`); None when nothing was recorded."""
    from .video import panel_video

    if recording is None or not recording.observer:
        return None
    streams = []
    for name, rate_hz in cameras:
        frames = recording.camera_frames.get(name, [])
        if frames:
            streams.append((f"{name} camera", frames, overlay_drawer(overlays, name, 1.0 / rate_hz)))
    return panel_video(path, recording.observer, streams)
