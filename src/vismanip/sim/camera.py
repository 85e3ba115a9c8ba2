"""Simulated cameras: frame schedule, exposure blur, pixel noise, depth noise, drops, latency.

Capture ``k`` of a camera is centred at ``t_k = start_s + exposure_s / 2 + k / rate_hz``
(mid-exposure), rounded to the physics steps that are rendered: the frame's ``t_capture_s`` is
the mean time of the rendered states, exact to the simulation. With
``exposure_subframes = K > 1`` the RGB image is the mean of K renders at
``t_k - e/2 + (j + 1/2) e / K`` (sub-frame accumulation, the way exposure integrates light);
the depth image is rendered once, without blur, at the sub-frame nearest ``t_k``. Render times
are rounded to the physics step. The frame arrives at ``t_k + latency_s``; with probability
``drop_probability`` it never arrives (and is not rendered).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..runtime import CameraInfo, Frame
from ..spatial import T_MJCAM_CAM
from .config import CameraConfig
from .pixel_noise import noisy_image, round_mean

__all__ = ["SimCamera", "intrinsics_of", "capture_schedule", "optical_pose"]


def optical_pose(data, camera_id: int) -> np.ndarray:
    """T_world_cam (4, 4) of MuJoCo camera ``camera_id`` now: its optical frame (x right, y down,
    z forward), from the camera's MuJoCo frame (looking along -z)."""
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3)
    T[:3, 3] = data.cam_xpos[camera_id]
    return T @ T_MJCAM_CAM


def intrinsics_of(cfg: CameraConfig) -> PinholeCamera:
    """The true intrinsics of a configured camera (what the renderer produces).

    >>> cam = intrinsics_of(CameraConfig(width=640, height=480, fovy_deg=60.0))
    >>> round(cam.fx, 3), cam.cx, cam.cy
    (415.692, 319.5, 239.5)
    """
    if cfg.fx > 0:
        fy = cfg.fy if cfg.fy > 0 else cfg.fx
        cx = cfg.cx if cfg.cx > 0 else (cfg.width - 1) / 2.0
        cy = cfg.cy if cfg.cy > 0 else (cfg.height - 1) / 2.0
        return PinholeCamera(width=cfg.width, height=cfg.height, fx=cfg.fx, fy=fy, cx=cx, cy=cy)
    return PinholeCamera.from_fovy(cfg.width, cfg.height, cfg.fovy_deg)


def capture_schedule(cfg: CameraConfig, dt: float, k: int) -> tuple[float, list[int], int]:
    """Capture ``k`` of a camera (module doc): its frame time (the mean rendered time, s), the
    physics steps rendered for the RGB image and the step rendered for the depth image.

    >>> cfg = CameraConfig(rate_hz=30.0, exposure_s=0.01, exposure_subframes=4)
    >>> t, steps, depth_step = capture_schedule(cfg, 0.001, 1)  # 1 ms physics steps
    >>> round(t, 4), steps, depth_step
    (0.0385, [35, 37, 40, 42], 37)
    """
    t_c = cfg.start_s + cfg.exposure_s / 2.0 + k / cfg.rate_hz
    K = cfg.exposure_subframes if cfg.exposure_s > 0 else 1
    if K == 1:
        times = [t_c]
    else:
        times = [t_c - cfg.exposure_s / 2.0 + (j + 0.5) * cfg.exposure_s / K for j in range(K)]
    steps = [int(round(t / dt)) for t in times]
    depth_step = steps[int(np.argmin([abs(t - t_c) for t in times]))]
    # the frame's time is that of the states actually rendered (physics steps), so that a
    # skill's timestamp is exact: the mean render time for a blurred exposure
    return float(np.mean(steps)) * dt, steps, depth_step


@dataclass
class _Pending:
    index: int
    t_capture: float
    render_steps: list[int]
    depth_step: int
    acc: np.ndarray | None = None  # integer sum of the n renders so far
    n: int = 0
    depth: np.ndarray | None = None
    T_world_cam: np.ndarray | None = None


class SimCamera:
    """One simulated camera, driven by the world's physics steps.

    Parameters
    ----------
    cfg : the camera's configuration.
    dt : physics step, s.
    T_world_cam_fixed : (4, 4) pose of a world camera (None for hand cameras).
    T_ee_cam : (4, 4) pose of a hand camera in the ee frame (None for world cameras).
    T_body_cam : (4, 4) pose of a vehicle camera in the vehicle's body frame (mount "vehicle").
    """

    def __init__(self, cfg: CameraConfig, dt: float, T_world_cam_fixed=None, T_ee_cam=None, T_body_cam=None) -> None:
        self.cfg = cfg
        self.dt = dt
        self.intrinsics = intrinsics_of(cfg)
        self.T_world_cam_fixed = T_world_cam_fixed
        self.T_ee_cam = T_ee_cam
        self.T_body_cam = T_body_cam  # a camera on a floating base's body (the aerial lab)
        # what the skill is told (the truth, unless a calibration procedure measured it:
        # sim/calibration.py); the attributes above stay the truth the renderer and the bench use
        self.told_intrinsics = self.intrinsics
        self.told_T_ee_cam = T_ee_cam
        self.told_T_world_cam = T_world_cam_fixed
        self.reset(np.random.default_rng(0))

    def tell(self, intrinsics: PinholeCamera, T_ee_cam: np.ndarray | None = None,
             T_world_cam: np.ndarray | None = None) -> None:
        """Tell skills these (calibrated) values instead of the truth; None keeps a pose as is."""
        self.told_intrinsics = intrinsics
        if T_ee_cam is not None:
            self.told_T_ee_cam = np.asarray(T_ee_cam, dtype=float)
        if T_world_cam is not None:
            self.told_T_world_cam = np.asarray(T_world_cam, dtype=float)

    def _told_T_world_cam(self) -> np.ndarray | None:
        return self.told_T_world_cam if (self.cfg.mount == "world" and self.cfg.calibrated) else None

    def info(self) -> CameraInfo:
        """What the skill is told about this camera."""
        return CameraInfo(
            name=self.cfg.name,
            mount=self.cfg.mount,
            camera=self.told_intrinsics,
            rate_hz=self.cfg.rate_hz,
            T_ee_cam=self.told_T_ee_cam,
            T_world_cam=self._told_T_world_cam(),
            T_body_cam=self.T_body_cam,
        )

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        # the pixel noise has its own stream, from a child of the generator's seed (it does not
        # draw from ``rng``): SFC64, NumPy's fastest bit generator, since a 640x480 frame
        # takes 230,400 64-bit draws (sim/pixel_noise.py)
        seq = getattr(rng.bit_generator, "seed_seq", None)
        seed = seq.spawn(1)[0] if isinstance(seq, np.random.SeedSequence) else np.random.SeedSequence(int(rng.integers(2**63)))
        self.noise_rng = np.random.Generator(np.random.SFC64(seed))
        self.burst_left = 0  # frames still to lose in the current burst (fault knob)
        self._occluders: list[tuple[float, float, int]] = []  # (start time, height in [0, 1], direction)
        self._next_occluder_s = self._draw_occluder_gap() if self.cfg.occluder_rate_hz > 0 else np.inf
        self.k = 0
        self.pending: list[_Pending] = []
        self.frames_rendered = 0
        self.frames_dropped = 0
        # CPU time (s) of this thread in the episode's renders and in the noise and the rest of
        # the frames' finishing (depth conversion included): the stages of `vismanip speed`.
        # thread_time, not process_time: reading the process clock while llvmpipe's
        # rasteriser threads run took up to ~1 ms here (it collects every thread's time); with
        # LP_NUM_THREADS=0 (sim/__init__) the rasterising is this thread's own work
        self.stage_s = {"render": 0.0, "noise": 0.0}
        # true optical-frame pose at each rendered frame's central sub-frame (for the bench:
        # bounds and errors need the actual camera path; skills never see it)
        self.path_t: list[float] = []
        self.path_T: list[np.ndarray] = []
        self._schedule_next()

    def _schedule_next(self) -> None:
        c = self.cfg
        while True:
            index = self.k
            self.k += 1
            if self.burst_left > 0:
                self.burst_left -= 1
                self.frames_dropped += 1
                continue
            if c.drop_probability > 0 and self.rng.random() < c.drop_probability:
                self.frames_dropped += 1
                if c.drop_burst_frames > 1.0:  # a burst of geometric length with this mean
                    self.burst_left = int(self.rng.geometric(1.0 / c.drop_burst_frames)) - 1
                continue
            break
        t_frame, steps, depth_step = capture_schedule(c, self.dt, index)
        self.pending.append(_Pending(index=index, t_capture=t_frame, render_steps=steps, depth_step=depth_step))

    def on_step(self, step: int, data, renderer) -> list[Frame]:
        """Called after physics step ``step`` (time ``step * dt``); returns completed frames
        (with the fault knobs: late, repeated, or none once the camera has stopped)."""
        out: list[Frame] = []
        c = self.cfg
        if c.stop_after_s is not None and step * self.dt > c.stop_after_s:
            return out  # the camera has died: nothing more is rendered or delivered
        for p in list(self.pending):
            hits = [s for s in p.render_steps if s == step]
            if not hits:
                continue
            need_depth = self.cfg.depth and step == p.depth_step and p.depth is None
            t0 = time.thread_time()
            rgb, depth = self._render(data, renderer, need_depth)
            for _ in hits:
                # the integer sum of the renders (exact: uint16 holds the 64 sub-frames allowed),
                # for the noise drawn in the integer domain (sim/pixel_noise.py)
                if p.acc is None:
                    p.acc = rgb if len(p.render_steps) == 1 else rgb.astype(np.uint16)
                else:
                    p.acc += rgb
                p.n += 1
            self.stage_s["render"] += time.thread_time() - t0
            if need_depth:
                p.depth = depth
            if step == p.depth_step and p.T_world_cam is None:
                p.T_world_cam = self._pose_now(data)
            if p.n >= len(p.render_steps):
                self.pending.remove(p)
                out.extend(self._faults(self._finish(p, data)))
                self._schedule_next()
        return out

    def _faults(self, frame: Frame) -> list[Frame]:
        """The delivery faults of the camera's configuration applied to one finished frame."""
        c = self.cfg
        if c.latency_jitter_s > 0:
            frame = dataclasses.replace(frame, t_arrival_s=frame.t_arrival_s + self.rng.uniform(0.0, c.latency_jitter_s))
        out = [frame]
        if c.duplicate_probability > 0 and self.rng.random() < c.duplicate_probability:
            out.append(dataclasses.replace(frame, t_arrival_s=frame.t_arrival_s + 1.0 / c.rate_hz))
        return out

    def _draw_occluder_gap(self) -> float:
        return float(self.rng.exponential(1.0 / self.cfg.occluder_rate_hz))

    def _image_faults(self, t: float, rgb: np.ndarray, depth: np.ndarray | None) -> None:
        """The image fault knobs, in place: occluders passing and spurious blobs (config doc)."""
        c = self.cfg
        h, w = rgb.shape[:2]
        if c.occluder_rate_hz > 0:
            while self._next_occluder_s <= t:  # the occluders that have started by now
                self._occluders.append((self._next_occluder_s, float(self.rng.uniform(0.15, 0.85)),
                                        int(self.rng.choice((-1, 1)))))
                self._next_occluder_s += self._draw_occluder_gap()
            self._occluders = [o for o in self._occluders if t < o[0] + c.occluder_duration_s]
            r = 0.25 * h
            for t0, y_frac, direction in self._occluders:
                s = (t - t0) / c.occluder_duration_s  # 0 -> 1 across the image, entering and leaving
                x = -r + s * (w + 2 * r)
                x = x if direction > 0 else w - x
                self._disc(rgb, depth, x, y_frac * h, r, (38, 34, 30), 0.3)
        if c.spurious_probability > 0 and self.rng.random() < c.spurious_probability:
            self._disc(rgb, depth, self.rng.uniform(0, w), self.rng.uniform(0, h), self.rng.uniform(5, 25), c.spurious_rgb,
                       float(self.rng.uniform(0.5, 3.0)))

    @staticmethod
    def _disc(rgb: np.ndarray, depth: np.ndarray | None, x: float, y: float, r: float, colour, z: float) -> None:
        h, w = rgb.shape[:2]
        y0, y1, x0, x1 = max(0, int(y - r)), min(h, int(y + r) + 1), max(0, int(x - r)), min(w, int(x + r) + 1)
        if y0 >= y1 or x0 >= x1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1]
        inside = (xx - x) ** 2 + (yy - y) ** 2 <= r * r
        rgb[y0:y1, x0:x1][inside] = colour
        if depth is not None:
            depth[y0:y1, x0:x1][inside] = z

    def _render(self, data, renderer, depth: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """The image (and depth) of this camera at the state in ``data`` (a panorama overrides it)."""
        return renderer.render(data, self.cfg.name, self.cfg.width, self.cfg.height, depth=depth)

    def _pose_now(self, data) -> np.ndarray:
        """True pose (4, 4) of the optical frame in the world now (for the bench's camera path)."""
        return optical_pose(data, mujoco.mj_name2id(data.model, mujoco.mjtObj.mjOBJ_CAMERA, self.cfg.name))

    def _finish(self, p: _Pending, data) -> Frame:
        c = self.cfg
        t0 = time.thread_time()
        # clip(floor(mean + sigma z + 1/2), 0, 255), z iid standard normal per pixel, channel
        # and frame, drawn exactly in the integer domain (sim/pixel_noise.py)
        if c.noise_sigma > 0:
            rgb = noisy_image(p.acc, p.n, c.noise_sigma, self.noise_rng)
        else:
            rgb = round_mean(p.acc, p.n)
        depth = None
        if c.depth and p.depth is not None:
            z = p.depth.astype(np.float64)
            if c.depth_noise_coeff > 0:
                z = z + self.rng.normal(0.0, 1.0, z.shape) * c.depth_noise_coeff * z**2
            lo, hi = c.depth_range_m
            z[(z < lo) | (z > hi)] = np.nan
            depth = z.astype(np.float32)
        if c.occluder_rate_hz > 0 or c.spurious_probability > 0:
            self._image_faults(p.t_capture, rgb, depth)
        self.frames_rendered += 1
        self.stage_s["noise"] += time.thread_time() - t0
        if p.T_world_cam is not None:
            self.path_t.append(p.t_capture)
            self.path_T.append(p.T_world_cam)
        return Frame(
            camera_name=c.name,
            index=p.index,
            t_capture_s=p.t_capture,
            t_arrival_s=p.t_capture + c.latency_s,
            rgb=rgb,
            depth_m=depth,
            camera=self.told_intrinsics,
            T_world_cam=self._told_T_world_cam(),
        )
