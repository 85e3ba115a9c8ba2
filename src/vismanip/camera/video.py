"""Real camera devices and recorded videos behind the runtime's :class:`~vismanip.runtime.Frame`.

A :class:`VideoCameraSource` reads an OpenCV ``cv2.VideoCapture`` -- a video file, or a USB
camera by its integer device index -- and yields the same ``Frame`` objects the lab's
simulated cameras give, so that the ball detector and the throw estimator run unchanged on a
recording or a live device (issue 19).

The intrinsics come from the JSON that ``vismanip calibrate --json`` writes
(:meth:`vismanip.camera.calibration.CalibrationResult.to_dict`): keys ``fx``, ``fy``, ``cx``,
``cy`` (px, pixel-centre convention), ``dist_k1_k2_p1_p2_k3`` (optional, zeros when absent) and
``image_width``, ``image_height`` (px; optional, then the video's size is used). A fixed,
extrinsically calibrated camera adds one key by hand:

``"T_world_cam"``
    the 4x4 pose of the camera's *optical* frame (x right, y down, z forward) in the world
    frame, m, as a list of 4 rows (``p_world = T_world_cam @ p_cam``). Without it, frames carry
    ``T_world_cam = None`` (the camera's pose is unknown: rays, and so a throw, cannot be put
    in the world).

Timestamps (``Frame.t_capture_s``, s):

- a file: ``t0_s + index / rate``, with ``rate`` the container's frame rate
  (``CAP_PROP_FPS``) or ``rate_hz`` when given (a container's rate is sometimes wrong: a phone's
  slow-motion clip is stored at 30 fps);
- a live device: the wall clock ``time.monotonic()`` when ``grab()`` returns, less
  ``latency_s`` (the device's delay from exposure to delivery, when known; 0 by default).

``Frame.t_arrival_s`` is ``t_capture_s + latency_s`` in both cases. ``Frame.index`` counts the
stream's frames from 0; a live frame that fails to grab or decode is counted in
:attr:`VideoCameraSource.frames_dropped` and leaves a gap in the indices (as a dropped lab
frame does), it does not end the stream; a file ends at its last frame.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import cv2
import numpy as np

from ..runtime import Frame
from .pinhole import PinholeCamera

__all__ = ["T_WORLD_CAM_KEY", "CalibratedCamera", "VideoCameraSource", "camera_json_dict", "load_camera_json"]

log = logging.getLogger(__name__)

T_WORLD_CAM_KEY = "T_world_cam"
_DIST_KEY = "dist_k1_k2_p1_p2_k3"


@dataclass(frozen=True)
class CalibratedCamera:
    """A camera as its calibration file describes it.

    Attributes
    ----------
    camera : intrinsics and distortion (image size in px).
    T_world_cam : (4, 4) pose of the optical frame in the world (m), or None when unknown.
    source : where it was read from ("" when built in memory).
    """

    camera: PinholeCamera
    T_world_cam: np.ndarray | None = None
    source: str = ""


def _number(data: dict, key: str, where: str, positive: bool = False) -> float:
    if key not in data or data[key] is None:
        raise ValueError(f"{where}: missing key {key!r} (expected a number, as `vismanip calibrate --json` writes)")
    v = data[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        want = "a finite number > 0" if positive else "a finite number"
        raise ValueError(f"{where}: key {key!r}: expected {want}, got {v!r}")
    return float(v)


def _image_size(data: dict, where: str, image_size: tuple[int, int] | None) -> tuple[int, int]:
    w, h = data.get("image_width"), data.get("image_height")
    if w in (None, 0) and h in (None, 0):
        if image_size is None:
            raise ValueError(f"{where}: missing keys 'image_width', 'image_height' (px) and no image size given")
        return int(image_size[0]), int(image_size[1])
    for key, v in (("image_width", w), ("image_height", h)):
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise ValueError(f"{where}: key {key!r}: expected a positive integer (px), got {v!r}")
    if image_size is not None and (w, h) != tuple(int(s) for s in image_size):
        raise ValueError(
            f"{where}: the calibration is for {w}x{h} px images, the video's are {image_size[0]}x{image_size[1]} px"
        )
    return w, h


def _pose(value: Any, where: str) -> np.ndarray:
    key = f"key {T_WORLD_CAM_KEY!r}"
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {key}: expected a 4x4 matrix of numbers (list of 4 rows), got {value!r}") from None
    if T.shape != (4, 4):
        raise ValueError(f"{where}: {key}: expected a 4x4 matrix (list of 4 rows), got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{where}: {key}: expected finite numbers, got {T.tolist()}")
    if np.abs(T[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9:
        raise ValueError(f"{where}: {key}: expected the last row [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > 1e-6 or np.linalg.det(R) <= 0:
        raise ValueError(f"{where}: {key}: expected a rotation in the upper-left 3x3 (R^T R = I, det 1), got R^T R - I up to {err:.2e}")
    return T


def load_camera_json(path: str | Path, image_size: tuple[int, int] | None = None) -> CalibratedCamera:
    """Read a camera from the JSON of ``vismanip calibrate --json`` (module doc for the keys).

    Parameters
    ----------
    path : the JSON file.
    image_size : (width, height) of the images it will see, px; checked against the file's
        ``image_width`` / ``image_height``, and used when the file has none.

    Raises
    ------
    ValueError
        naming the file and the missing or bad key (or both image sizes when they differ).

    >>> import tempfile, os
    >>> d = {"image_width": 640, "image_height": 480, "fx": 500.0, "fy": 500.0, "cx": 319.5, "cy": 239.5}
    >>> p = os.path.join(tempfile.mkdtemp(), "cam.json")
    >>> _ = open(p, "w").write(json.dumps(d))
    >>> cal = load_camera_json(p)
    >>> cal.camera.width, cal.camera.fx, cal.T_world_cam is None
    (640, 500.0, True)
    >>> load_camera_json(p, image_size=(320, 240))
    Traceback (most recent call last):
    ...
    ValueError: ...cam.json: the calibration is for 640x480 px images, the video's are 320x240 px
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise ValueError(f"{where}: no such camera file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{where}: not a JSON file ({exc})") from None
    if not isinstance(data, dict):
        data = {"": data}  # no object: every key below is missing
    if data.get("success") is False:
        raise ValueError(f"{where}: key 'success' is false: the calibration failed ({data.get('reason', '')})")
    fx, fy = _number(data, "fx", where, positive=True), _number(data, "fy", where, positive=True)
    cx, cy = _number(data, "cx", where), _number(data, "cy", where)
    dist = data.get(_DIST_KEY)
    if dist is None:
        dist = [0.0] * 5
    if not isinstance(dist, list) or len(dist) != 5 or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in dist
    ):
        raise ValueError(f"{where}: key {_DIST_KEY!r}: expected 5 finite numbers (k1, k2, p1, p2, k3), got {dist!r}")
    w, h = _image_size(data, where, image_size)
    cam = PinholeCamera(w, h, fx, fy, cx, cy, tuple(float(v) for v in dist))
    T = data.get(T_WORLD_CAM_KEY)
    return CalibratedCamera(cam, None if T is None else _pose(T, where), where)


def camera_json_dict(camera: PinholeCamera, T_world_cam: np.ndarray | None = None) -> dict:
    """The JSON object :func:`load_camera_json` reads (the keys of ``vismanip calibrate --json``,
    plus ``T_world_cam`` when given): for a camera whose intrinsics are known otherwise."""
    d: dict[str, Any] = {
        "success": True,
        "image_width": int(camera.width),
        "image_height": int(camera.height),
        "fx": float(camera.fx),
        "fy": float(camera.fy),
        "cx": float(camera.cx),
        "cy": float(camera.cy),
        _DIST_KEY: [float(v) for v in camera.dist],
    }
    if T_world_cam is not None:
        d[T_WORLD_CAM_KEY] = _pose(T_world_cam, "T_world_cam").tolist()
    return d


class VideoCameraSource:
    """Frames from a video file or a live device (``cv2.VideoCapture``); see the module doc.

    Parameters
    ----------
    source : a video file path, or an integer device index (a USB camera: 0, 1, ...).
    camera : the calibration (a :class:`CalibratedCamera`, or the path of its JSON file).
    name : ``Frame.camera_name``.
    rate_hz : (files) frame rate, Hz, overriding the container's ``CAP_PROP_FPS``.
    t0_s : (files) time of frame 0, s.
    latency_s : delay from mid-exposure to delivery, s (module doc).
    max_failures : (live) consecutive failed grabs after which the device counts as gone and
        iteration stops.
    capture : an opened capture object to read instead of opening ``source`` (a custom backend,
        or a test double with ``isOpened``, ``grab``, ``retrieve``, ``get``, ``release``).
    clock : (live) the wall clock, s (default ``time.monotonic``).

    Use as an iterator of frames, closed by :meth:`close` or a ``with`` block.
    """

    def __init__(
        self,
        source: str | Path | int,
        camera: CalibratedCamera | str | Path,
        *,
        name: str = "video",
        rate_hz: float | None = None,
        t0_s: float = 0.0,
        latency_s: float = 0.0,
        max_failures: int = 30,
        capture: Any = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.live = isinstance(source, (int, np.integer)) and not isinstance(source, bool)
        self.source = int(source) if self.live else str(source)
        for label, v in (("t0_s", t0_s), ("latency_s", latency_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v)) or (label == "latency_s" and v < 0):
                raise ValueError(f"{label}: expected a finite time in s{' >= 0' if label == 'latency_s' else ''}, got {v!r}")
        if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: expected a frame rate > 0 (Hz), got {rate_hz!r}")
        if not self.live and capture is None and not Path(self.source).is_file():
            raise ValueError(f"video {self.source!r}: no such file")
        self._cap = capture if capture is not None else cv2.VideoCapture(self.source)
        if not self._cap.isOpened():
            self._cap.release()
            what = f"camera device {self.source}" if self.live else f"video {self.source!r}"
            raise ValueError(f"{what}: OpenCV cannot open it (not a video it can decode, or no such device)")
        self.name, self.t0_s, self.latency_s = name, float(t0_s), float(latency_s)
        self.max_failures, self.clock = int(max_failures), clock
        self.index = 0
        self.frames_read = 0
        self.frames_dropped = 0
        try:
            self._setup(camera, rate_hz)
        except ValueError:
            self.close()
            raise

    def _setup(self, camera: CalibratedCamera | str | Path, rate_hz: float | None) -> None:
        w = round(float(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0))
        h = round(float(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0))
        size = (w, h) if w > 0 and h > 0 else None
        cal = camera if isinstance(camera, CalibratedCamera) else load_camera_json(camera, size)
        cam = cal.camera
        if size is not None and size != (cam.width, cam.height):
            raise ValueError(
                f"{cal.source or 'camera'}: the calibration is for {cam.width}x{cam.height} px images, "
                f"the video's are {w}x{h} px"
            )
        self.calibration = cal
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.container_fps = fps if math.isfinite(fps) and fps > 0 else None
        self.rate_hz = rate_hz if rate_hz is not None else self.container_fps
        if self.rate_hz is None and not self.live:
            raise ValueError(f"video {self.source!r}: the container gives no frame rate; pass rate_hz (Hz)")

    @property
    def camera(self) -> PinholeCamera:
        """The calibrated intrinsics (``Frame.camera``)."""
        return self.calibration.camera

    @property
    def T_world_cam(self) -> np.ndarray | None:
        """The fixed camera's pose from the calibration file, or None."""
        return self.calibration.T_world_cam

    @property
    def frame_count(self) -> int | None:
        """Number of frames the container announces (files only; an estimate for some formats)."""
        if self.live:
            return None
        n = self._cap.get(cv2.CAP_PROP_FRAME_COUNT)
        return int(n) if n and math.isfinite(n) and n > 0 else None

    def read(self) -> Frame | None:
        """The next frame, or None at the end of the stream (or when the device is gone)."""
        failures = 0
        while self._cap is not None:
            index = self.index
            grabbed = self._cap.grab()
            t_grab = self.clock() if self.live else 0.0
            ok, bgr = self._cap.retrieve() if grabbed else (False, None)
            if ok and bgr is not None:
                self.index += 1
                self.frames_read += 1
                return self._frame(index, t_grab, bgr)
            if not self.live:
                if grabbed:  # a frame that does not decode inside a file
                    self.index += 1
                    self.frames_dropped += 1
                    continue
                return None
            self.index += 1
            self.frames_dropped += 1
            failures += 1
            if failures >= self.max_failures:
                log.warning("camera device %s: %d failed grabs in a row; stopping", self.source, failures)
                return None
        return None

    def _frame(self, index: int, t_grab: float, bgr: np.ndarray) -> Frame:
        img = np.asarray(bgr)
        if img.ndim == 2:
            rgb = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
        elif img.shape[2] == 4:
            rgb = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
        else:
            rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        cam = self.camera
        if rgb.shape[:2] != (cam.height, cam.width):
            raise ValueError(
                f"{self.calibration.source or 'camera'}: the calibration is for {cam.width}x{cam.height} px images, "
                f"frame {index} is {rgb.shape[1]}x{rgb.shape[0]} px"
            )
        if self.live:
            t_cap = t_grab - self.latency_s
        else:
            t_cap = self.t0_s + index / self.rate_hz
        return Frame(
            camera_name=self.name, index=index, t_capture_s=t_cap, t_arrival_s=t_cap + self.latency_s,
            rgb=rgb, depth_m=None, camera=cam, T_world_cam=self.T_world_cam,
        )

    def __iter__(self) -> Iterator[Frame]:
        while True:
            f = self.read()
            if f is None:
                return
            yield f

    def close(self) -> None:
        """Release the capture (idempotent)."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
