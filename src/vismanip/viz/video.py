"""MP4 videos of recorded episodes: the outside view beside a robot camera's view."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import imageio.v2 as imageio
import numpy as np

from ..runtime import Frame

__all__ = ["side_by_side_video", "label"]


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
) -> Path:
    """Write an MP4: each observer image (t, rgb) beside the latest camera frame *delivered*
    by then (what the skill had seen), both labelled with the time.

    ``overlay(frame, rgb) -> rgb`` may draw detections on the camera image.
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
    finally:
        writer.close()
    return path
