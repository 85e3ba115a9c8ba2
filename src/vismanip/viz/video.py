"""MP4 videos of recorded episodes: the outside view beside a robot camera's view."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import imageio.v2 as imageio
import numpy as np

from ..runtime import Frame

__all__ = ["side_by_side_video", "panel_video", "label"]


def label(img: np.ndarray, text: str, org=(8, 22), scale: float = 0.55) -> np.ndarray:
    """Draw ``text`` on a copy of ``img`` (RGB uint8) with a dark outline for legibility."""
    out = np.ascontiguousarray(img.copy())
    x, y = org
    # the outline is the same text shifted by one pixel each way: a thicker stroke would not do,
    # since OpenCV 5 draws thicker text with wider glyphs, and the two layers would drift apart
    for dx, dy in ((-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)):
        cv2.putText(out, text, (x + dx, y + dy), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def side_by_side_video(
    path: str | Path,
    observer: Sequence[tuple[float, np.ndarray]],
    camera_frames: Sequence[Frame] = (),
    fps: float = 30.0,
    camera_title: str = "robot camera",
    overlay=None,
    ending: tuple[np.ndarray, str] | None = None,
    ending_s: float = 1.5,
) -> Path:
    """Write an MP4: each observer image (t, rgb) beside the latest camera frame *delivered*
    by then (what the skill had seen), both labelled with the time.

    ``overlay(frame, rgb) -> rgb`` may draw detections on the camera image. ``ending`` (an RGB
    image and its label) is shown for ``ending_s`` at the end, scaled into the video's frame: a
    close-up of how the episode ended.
    """
    path = Path(path)
    if not observer:
        raise ValueError("side_by_side_video: no observer images were recorded")
    h, w = observer[0][1].shape[:2]
    frames = sorted(camera_frames, key=lambda f: f.t_arrival_s)
    writer = imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=8)
    j = -1
    try:
        for t, img in observer:
            left = label(img, f"outside view  t = {t:5.3f} s")
            while j + 1 < len(frames) and frames[j + 1].t_arrival_s <= t + 1e-9:
                j += 1
            if frames:
                if j >= 0 and frames[j].rgb is not None:
                    cam = frames[j].rgb
                    if overlay is not None:
                        cam = overlay(frames[j], cam)
                    cam = cv2.resize(cam, (int(round(cam.shape[1] * h / cam.shape[0])), h))
                    right = label(cam, f"{camera_title}  captured {frames[j].t_capture_s:5.3f} s")
                else:
                    ref = next((f.rgb for f in frames if f.rgb is not None), None)
                    wr = w if ref is None else int(round(ref.shape[1] * h / ref.shape[0]))
                    right = label(np.zeros((h, wr, 3), np.uint8), f"{camera_title}: no frame yet")
                img_out = np.concatenate([left, right], axis=1)
            else:
                img_out = left
            # libx264 wants even sizes
            H, W = img_out.shape[:2]
            img_out = img_out[: H - H % 2, : W - W % 2]
            writer.append_data(img_out)
        if ending is not None:
            last = _fit(label(ending[0], ending[1]), img_out.shape[:2])
            for _ in range(max(1, int(round(ending_s * fps)))):
                writer.append_data(last)
    finally:
        writer.close()
    return path


def _fit(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``img`` scaled to fit (H, W) ``shape`` and centred on black (its aspect kept)."""
    H, W = shape
    h, w = img.shape[:2]
    k = min(H / h, W / w)
    small = cv2.resize(img, (max(1, int(w * k)), max(1, int(h * k))))
    out = np.zeros((H, W, 3), np.uint8)
    y0, x0 = (H - small.shape[0]) // 2, (W - small.shape[1]) // 2
    out[y0:y0 + small.shape[0], x0:x0 + small.shape[1]] = small
    return out


def _latest(frames: Sequence[Frame], t: float, j: int) -> int:
    while j + 1 < len(frames) and frames[j + 1].t_arrival_s <= t + 1e-9:
        j += 1
    return j


def panel_video(
    path: str | Path,
    observer: Sequence[tuple[float, np.ndarray]],
    streams: Sequence[tuple[str, Sequence[Frame], object]],
    fps: float = 30.0,
    height: int = 360,
) -> Path:
    """Write an MP4: the outside view beside several robot cameras, each showing the latest frame
    *delivered* by then, all ``height`` px tall and labelled with the time.

    ``streams`` holds (title, frames, overlay) triples; ``overlay(frame, rgb) -> rgb`` (or None)
    draws what the skill saw on that frame (a click, an epipolar line, tracked points, a conic).
    """
    path = Path(path)
    if not observer:
        raise ValueError("panel_video: no observer images were recorded")
    ordered = [(title, sorted(frames, key=lambda f: f.t_arrival_s), ov) for title, frames, ov in streams]
    idx = [-1] * len(ordered)

    def fit(img: np.ndarray) -> np.ndarray:
        return cv2.resize(img, (int(round(img.shape[1] * height / img.shape[0])), height))

    writer = imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=8)
    try:
        for t, img in observer:
            panels = [label(fit(img), f"outside view  t = {t:5.2f} s")]
            for k, (title, frames, ov) in enumerate(ordered):
                idx[k] = _latest(frames, t, idx[k])
                f = frames[idx[k]] if idx[k] >= 0 else None
                if f is not None and f.rgb is not None:
                    cam = ov(f, f.rgb) if ov is not None else f.rgb
                    panels.append(label(fit(cam), f"{title}  {f.t_capture_s:5.2f} s"))
                else:
                    ref = next((g.rgb for g in frames if g.rgb is not None), None)
                    w = height * 4 // 3 if ref is None else int(round(ref.shape[1] * height / ref.shape[0]))
                    panels.append(label(np.zeros((height, w, 3), np.uint8), f"{title}: no frame yet"))
            out = np.concatenate(panels, axis=1)
            H, W = out.shape[:2]
            writer.append_data(out[: H - H % 2, : W - W % 2])
    finally:
        writer.close()
    return path
