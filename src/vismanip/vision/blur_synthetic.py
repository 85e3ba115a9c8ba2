"""Synthetic RGB-D frames of a moving object with exposure blur, for testing the blur analysis.

A flat object (a disc or a rectangle, facing the camera) of one colour in front of a uniform
background. The RGB image is the mean of ``K`` sub-frame renders at the times
``-T/2 + (j + 1/2) T / K`` (j = 0..K-1) around mid-exposure, the sub-frame accumulation of the
lab's simulated cameras (:mod:`vismanip.sim.camera`); each sub-frame is anti-aliased by
``supersample`` x ``supersample`` samples per pixel. The depth image is rendered once, without
blur, at the exposure fraction ``depth_fraction`` (0 start, 0.5 middle, 1 end), pixel centres
inside the object taking its depth, the rest the background depth; Kinect-like noise
``sigma = coeff z^2`` is optional.

The object's size in the image follows its depth at each instant (``f R / z``), and its centre
the pinhole projection of its 3D centre, so motion in depth is rendered as the camera sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..camera.pinhole import PinholeCamera

__all__ = [
    "SyntheticObject",
    "SyntheticBackground",
    "SyntheticSensor",
    "SyntheticBlurFrame",
    "render_blurred_object",
    "BlurStudyRow",
    "BlurSweep",
    "STUDY_OBJECT",
    "STUDY_SENSOR",
    "blur_error_study",
]


@dataclass(frozen=True)
class SyntheticBlurFrame:
    """A rendered frame and its ground truth.

    Attributes
    ----------
    rgb : (H, W, 3) uint8.
    depth_m : (H, W) float32 depth, m (NaN outside ``depth_range_m``).
    p_cam_mid : (3,) object centre at mid-exposure, optical camera frame, m.
    v_cam : (3,) object velocity, m/s.
    blur_px : (2,) image displacement of the centre over the exposure (end - start), px.
    p_cam_depth : (3,) object centre when the depth image was taken, m.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    p_cam_mid: np.ndarray
    v_cam: np.ndarray
    blur_px: np.ndarray
    p_cam_depth: np.ndarray


def _inside(shape: str, du: np.ndarray, dv: np.ndarray, half_u: float, half_v: float, angle: float) -> np.ndarray:
    if shape == "disc":
        return du * du + dv * dv <= half_u * half_u
    c, s = math.cos(angle), math.sin(angle)
    a = c * du + s * dv
    b = -s * du + c * dv
    return (np.abs(a) <= half_u) & (np.abs(b) <= half_v)


@dataclass(frozen=True)
class SyntheticObject:
    """The flat object of :func:`render_blurred_object`, facing the camera.

    Attributes
    ----------
    shape : "disc" (diameter ``size_m[0]``) or "box" (``size_m`` = width, height, m, rotated by
        ``box_angle_rad`` in the image).
    size_m : (2,) m, > 0.
    box_angle_rad : the box's rotation in the image, rad.
    rgb : its colour, grey levels.
    """

    shape: Literal["disc", "box"] = "disc"
    size_m: tuple[float, float] = (0.08, 0.08)
    box_angle_rad: float = 0.0
    rgb: tuple[float, float, float] = (230.0, 120.0, 40.0)

    def __post_init__(self) -> None:
        if self.shape not in ("disc", "box"):
            raise ValueError(f"SyntheticObject.shape must be 'disc' or 'box', got {self.shape!r}")
        if len(self.size_m) != 2 or not all(x > 0 for x in self.size_m):
            raise ValueError(f"SyntheticObject.size_m: expected two sizes > 0 m, got {self.size_m!r}")
        if len(self.rgb) != 3:
            raise ValueError(f"SyntheticObject.rgb: expected 3 grey levels, got {self.rgb!r}")


@dataclass(frozen=True)
class SyntheticBackground:
    """The uniform background behind the object: its colour ``rgb`` (grey levels) and depth
    ``depth_m`` (m, > 0)."""

    rgb: tuple[float, float, float] = (40.0, 50.0, 60.0)
    depth_m: float = 3.5

    def __post_init__(self) -> None:
        if len(self.rgb) != 3:
            raise ValueError(f"SyntheticBackground.rgb: expected 3 grey levels, got {self.rgb!r}")
        if not self.depth_m > 0:
            raise ValueError(f"SyntheticBackground.depth_m: expected a value > 0 m, got {self.depth_m!r}")


@dataclass(frozen=True)
class SyntheticSensor:
    """How the RGB-D camera of :func:`render_blurred_object` renders (module doc).

    Attributes
    ----------
    subframes : K, renders averaged over the exposure (integer >= 1).
    supersample : samples per pixel side in each render (integer >= 1).
    depth_fraction : when in the exposure the depth image is taken, in [0, 1].
    depth_noise_coeff : sigma_z = coeff z^2 (1/m); 0 for exact depth.
    rgb_noise_sigma : Gaussian pixel noise, grey levels; 0 for none.
    depth_range_m : (near, far) m; depths outside are NaN.
    """

    subframes: int = 32
    supersample: int = 4
    depth_fraction: float = 0.5
    depth_noise_coeff: float = 0.0
    rgb_noise_sigma: float = 0.0
    depth_range_m: tuple[float, float] = (0.8, 4.0)

    def __post_init__(self) -> None:
        for name in ("subframes", "supersample"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"SyntheticSensor.{name} must be an integer >= 1, got {value!r}")
        if not 0.0 <= self.depth_fraction <= 1.0:
            raise ValueError(f"SyntheticSensor.depth_fraction must be in [0, 1], got {self.depth_fraction!r}")
        for name in ("depth_noise_coeff", "rgb_noise_sigma"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"SyntheticSensor.{name}: expected a value >= 0, got {getattr(self, name)!r}")
        if len(self.depth_range_m) != 2:
            raise ValueError(f"SyntheticSensor.depth_range_m: expected (near, far) m, got {self.depth_range_m!r}")


def render_blurred_object(
    camera: PinholeCamera,
    p_cam_mid: np.ndarray,
    v_cam: np.ndarray,
    exposure_s: float,
    obj: SyntheticObject = SyntheticObject(),
    background: SyntheticBackground = SyntheticBackground(),
    sensor: SyntheticSensor = SyntheticSensor(),
    rng: np.random.Generator | None = None,
) -> SyntheticBlurFrame:
    """Render one blurred RGB-D frame (module doc).

    Parameters
    ----------
    camera : intrinsics (no distortion is applied).
    p_cam_mid : (3,) object centre at mid-exposure in the optical frame, m.
    v_cam : (3,) velocity in the optical frame, m/s.
    exposure_s : exposure T, s.
    obj : the object's shape, size, (box) angle and colour.
    background : the background's colour and depth.
    sensor : sub-frames, supersampling, when the depth is taken, noise and depth range.
    rng : the noise's generator (default: seeded with 0).

    An 8 cm disc 2 m away moving at 3 m/s across a 100 px focal length for 20 ms: 3 px of blur.

    >>> cam = PinholeCamera(80, 60, 100.0, 100.0, 39.5, 29.5)
    >>> sensor = SyntheticSensor(subframes=4, supersample=2)
    >>> fr = render_blurred_object(cam, [0.0, 0.0, 2.0], [3.0, 0.0, 0.0], 0.02, sensor=sensor)
    >>> np.round(fr.blur_px, 3).tolist(), fr.rgb.shape, float(fr.depth_m[30, 40])
    ([3.0, 0.0], (60, 80, 3), 2.0)
    """
    shape, size_m, box_angle_rad, object_rgb = obj.shape, obj.size_m, obj.box_angle_rad, obj.rgb
    background_rgb, background_depth_m = background.rgb, background.depth_m
    subframes, supersample, depth_fraction = sensor.subframes, sensor.supersample, sensor.depth_fraction
    depth_noise_coeff, rgb_noise_sigma, depth_range_m = sensor.depth_noise_coeff, sensor.rgb_noise_sigma, sensor.depth_range_m
    rng = np.random.default_rng(0) if rng is None else rng
    p_mid = np.asarray(p_cam_mid, dtype=float)
    v = np.asarray(v_cam, dtype=float)
    T = float(exposure_s)
    times = [-T / 2 + (j + 0.5) * T / subframes for j in range(subframes)]
    states = [_image_state(camera, p_mid + v * t, shape, size_m) for t in times]
    cover = _coverage(camera, states, shape, box_angle_rad, supersample)
    obj = np.asarray(object_rgb, dtype=float)
    bg = np.asarray(background_rgb, dtype=float)
    img = bg[None, None, :] * (1.0 - cover[:, :, None]) + obj[None, None, :] * cover[:, :, None]
    if rgb_noise_sigma > 0:
        img = img + rng.normal(0.0, rgb_noise_sigma, img.shape)
    rgb = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    # the depth image, once, without blur, at the exposure fraction depth_fraction
    st_d = _image_state(camera, p_mid + v * ((depth_fraction - 0.5) * T), shape, size_m)
    depth = _render_depth(camera, st_d, shape, box_angle_rad, background_depth_m, depth_noise_coeff, depth_range_m, rng)
    # ``blur_px`` is the full exposure's (the K renders span (K - 1) / K of it)
    p_start, p_end = p_mid - v * T / 2, p_mid + v * T / 2
    blur = np.array(
        [
            camera.fx * (p_end[0] / p_end[2] - p_start[0] / p_start[2]),
            camera.fy * (p_end[1] / p_end[2] - p_start[1] / p_start[2]),
        ]
    )
    return SyntheticBlurFrame(rgb=rgb, depth_m=depth.astype(np.float32), p_cam_mid=p_mid, v_cam=v, blur_px=blur, p_cam_depth=st_d.p)


@dataclass(frozen=True)
class _ImageState:
    """The object at one instant: its centre ``p`` (3,) m and its image (centre, half sizes) px."""

    p: np.ndarray
    u: float
    v: float
    half_u: float
    half_v: float


def _image_state(camera: PinholeCamera, p: np.ndarray, shape: str, size_m: tuple[float, float]) -> _ImageState:
    """The pinhole image of the object centred at ``p`` (m): its size follows its depth, ``f R / z``."""
    u = camera.fx * p[0] / p[2] + camera.cx
    w = camera.fy * p[1] / p[2] + camera.cy
    half_u = camera.fx * 0.5 * size_m[0] / p[2]
    half_v = camera.fy * 0.5 * (size_m[0] if shape == "disc" else size_m[1]) / p[2]
    return _ImageState(p=p, u=u, v=w, half_u=half_u, half_v=half_v)


def _render_depth(
    camera: PinholeCamera, st: _ImageState, shape: str, box_angle_rad: float, background_depth_m: float,
    depth_noise_coeff: float, depth_range_m: tuple[float, float], rng: np.random.Generator,
) -> np.ndarray:
    """(H, W) depth, m: pixel centres inside the object take its depth, the rest the
    background's; Kinect-like noise ``sigma = coeff z^2``; NaN outside ``depth_range_m``."""
    H, W = camera.height, camera.width
    vv, uu = np.mgrid[0:H, 0:W]
    ins = _inside(shape, uu - st.u, vv - st.v, st.half_u, st.half_v, box_angle_rad)
    depth = np.full((H, W), float(background_depth_m))
    depth[ins] = st.p[2]
    if depth_noise_coeff > 0:
        depth = depth + rng.normal(0.0, 1.0, depth.shape) * depth_noise_coeff * depth**2
    lo, hi = depth_range_m
    depth[(depth < lo) | (depth > hi)] = np.nan
    return depth


def _coverage(camera: PinholeCamera, states: list[_ImageState], shape: str, box_angle_rad: float, supersample: int) -> np.ndarray:
    """(H, W) fraction of the exposure each pixel was covered: the mean over the sub-frames of
    the supersampled inside test, in the box around the streak (0 elsewhere)."""
    H, W = camera.height, camera.width
    reach = max(max(s.half_u, s.half_v) for s in states) * 1.5 + 3
    us = [s.u for s in states]
    vs = [s.v for s in states]
    u0, u1 = int(max(0, math.floor(min(us) - reach))), int(min(W, math.ceil(max(us) + reach) + 1))
    v0, v1 = int(max(0, math.floor(min(vs) - reach))), int(min(H, math.ceil(max(vs) + reach) + 1))
    cover = np.zeros((H, W))
    if u1 > u0 and v1 > v0:
        offs = (np.arange(supersample) + 0.5) / supersample - 0.5
        gu = (np.arange(u0, u1)[None, :, None, None] + offs[None, None, None, :]).astype(float)
        gv = (np.arange(v0, v1)[:, None, None, None] + offs[None, None, :, None]).astype(float)
        acc = np.zeros((v1 - v0, u1 - u0))
        for s in states:
            ins = _inside(shape, gu - s.u, gv - s.v, s.half_u, s.half_v, box_angle_rad)
            acc += ins.mean(axis=(2, 3))
        cover[v0:v1, u0:u1] = acc / len(states)
    return cover


@dataclass(frozen=True)
class BlurStudyRow:
    """One rendered frame of :func:`blur_error_study`: the truth and what was estimated.

    speed_mps, direction_deg, z_m : the truth (direction in the image, from u towards v).
    speed_error : estimated in-plane speed / true speed - 1 (NaN when the estimate failed).
    direction_error_deg : angle between the estimated and the true motion axis, deg.
    sign : +1 / -1 when the sign was decided (right / wrong), 0 when undetermined.
    regime : the estimator's regime ("core", "no-core") or its failure reason.
    """

    speed_mps: float
    direction_deg: float
    z_m: float
    speed_error: float
    direction_error_deg: float
    sign: int
    regime: str


def _failed_row(speed: float, direction_deg: float, z: float, reason: str) -> BlurStudyRow:
    return BlurStudyRow(speed_mps=speed, direction_deg=direction_deg, z_m=z, speed_error=float("nan"),
                        direction_error_deg=float("nan"), sign=0, regime=reason)


@dataclass(frozen=True)
class BlurSweep:
    """The frames of :func:`blur_error_study`: one per (speed, direction) pair, each at a depth
    drawn uniformly from ``depth_range_m``.

    Attributes
    ----------
    speeds_mps : object speeds, m/s (>= 0; a speed of 0 gives a NaN speed error).
    directions_deg : directions of the motion in the image, from u towards v, deg.
    depth_range_m : (near, far) range of the drawn depths, m, 0 < near <= far.
    """

    speeds_mps: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    directions_deg: tuple[float, ...] = tuple(range(0, 360, 30))
    depth_range_m: tuple[float, float] = (1.5, 2.5)

    def __post_init__(self) -> None:
        if not all(v >= 0 for v in self.speeds_mps):
            raise ValueError(f"BlurSweep.speeds_mps: expected speeds >= 0 m/s, got {self.speeds_mps!r}")
        if len(self.depth_range_m) != 2 or not 0 < self.depth_range_m[0] <= self.depth_range_m[1]:
            raise ValueError(f"BlurSweep.depth_range_m: expected (near, far) with 0 < near <= far, m, got {self.depth_range_m!r}")


STUDY_OBJECT = SyntheticObject(size_m=(0.08, 0.06))
"""The default object of :func:`blur_error_study`: an 8 cm disc (a box 8 x 6 cm)."""
STUDY_SENSOR = SyntheticSensor(subframes=8, rgb_noise_sigma=1.5, depth_noise_coeff=1.6e-3)
"""The default sensor of :func:`blur_error_study`: 8 sub-frames, Kinect-like noise."""


def blur_error_study(
    camera: PinholeCamera,
    exposure_s: float,
    sweep: BlurSweep = BlurSweep(),
    obj: SyntheticObject = STUDY_OBJECT,
    sensor: SyntheticSensor = STUDY_SENSOR,
    seed: int = 0,
) -> list[BlurStudyRow]:
    """Render one frame per (speed, direction) with motion parallel to the image plane at a
    random depth, position and (box) orientation, run the depth-blob detector and the blur
    velocity estimator on it, and return the errors. Depth is taken at the sub-frame after
    mid-exposure (fraction 1/2 + 1/(2K)), as the lab's cameras do, and the estimator is told so.

    Parameters
    ----------
    camera : intrinsics.
    exposure_s : exposure T, s.
    sweep : the speeds, directions and depth range of the frames.
    obj : the object's shape, size and colour (its box angle is drawn per frame instead).
    sensor : sub-frames, supersampling, noise and depth range (the depth fraction is set as
        above instead).
    seed : seed of the draws and the noise.
    """
    from .depth_blobs import detect_depth_blob  # local: keep this module light to import
    from .motion_blur import BlurConfig, blur_velocity

    rng = np.random.default_rng(seed)
    subframes = sensor.subframes
    frac = 0.5 + 0.5 / subframes if subframes > 1 else 0.5
    sensor = replace(sensor, depth_fraction=frac)
    cfg = BlurConfig(depth_exposure_fraction=frac)
    rows: list[BlurStudyRow] = []
    background = SyntheticBackground(depth_m=3.5)
    bg_depth = background.depth_m
    for speed in sweep.speeds_mps:
        for d in sweep.directions_deg:
            z = rng.uniform(*sweep.depth_range_m)
            psi = math.radians(d)
            u = rng.uniform(0.3 * camera.width, 0.7 * camera.width)
            v = rng.uniform(0.3 * camera.height, 0.7 * camera.height)
            p = np.array([(u - camera.cx) * z / camera.fx, (v - camera.cy) * z / camera.fy, z])
            vel = speed * np.array([math.cos(psi), math.sin(psi), 0.0])
            fr = render_blurred_object(
                camera, p, vel, exposure_s, replace(obj, box_angle_rad=rng.uniform(0.0, math.pi)), background, sensor, rng=rng,
            )
            det = detect_depth_blob(fr.depth_m, camera, background_m=bg_depth, margin_m=0.3)
            if not det.success:
                rows.append(_failed_row(speed, d, z, det.reason))
                continue
            bv = blur_velocity(fr.rgb, fr.depth_m, det.blob, camera, exposure_s, cfg, rng=rng)
            if not bv.success:
                rows.append(_failed_row(speed, d, z, bv.reason))
                continue
            e = bv.estimate.direction_uv
            c = float(e @ [math.cos(psi), math.sin(psi)])
            sign = (1 if c > 0 else -1) if bv.estimate.sign_known else 0
            err = float(np.linalg.norm(bv.v_cam[:2]) / speed - 1.0) if speed > 0 else float("nan")
            rows.append(BlurStudyRow(speed_mps=speed, direction_deg=d, z_m=z, speed_error=err,
                                     direction_error_deg=math.degrees(math.acos(min(1.0, abs(c)))), sign=sign,
                                     regime=bv.estimate.regime))
    return rows
