"""The cup in an RGB image: a detector gives its bounding box, the box size gives its depth.

Report 003, sec. II.2.1 and II.4.4 ("the detector path"): a YOLO network finds the cup's
bounding box; with the camera calibrated, the cup's known real size over its size in pixels,
times the focal length, gives its depth, and the normalised coordinates of the box centre
(eq. 11) scaled by that depth give its 3-D position in the camera frame (eq. 12).

- :class:`CupDetector` is the interface: ``detect(rgb) -> list[Detection]``.
- :class:`YoloCupDetector` runs a YOLO model file the user supplies (ultralytics, the optional
  extra ``pip install vismanip[yolo]``; nothing is downloaded here).
- :class:`ColorCupDetector` is the classical detector shipped for the lab: HSV thresholds for
  the cup's colour, morphological clean-up, external contours, one box per blob.
- :func:`depth_from_box` and :func:`cup_position_from_box` are eqs. 11-12.

Box convention: ``u_min, v_min, u_max, v_max`` are the box *edges* in continuous pixel
coordinates with integer values at pixel centres (the convention of
:class:`~vismanip.camera.pinhole.PinholeCamera`): a blob covering pixel columns ``i0..i1`` has
``u_min = i0 - 0.5``, ``u_max = i1 + 0.5`` and width ``i1 - i0 + 1`` px. (YOLO's ``xyxy`` counts
from the image's corner, so it is shifted by -0.5 px.)
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..errors import ConfigError
from ..types import as_vector

__all__ = [
    "BoundingBox",
    "Detection",
    "CupDetector",
    "ColorDetectorConfig",
    "ColorCupDetector",
    "YoloCupDetector",
    "depth_from_box",
    "CupBoxEstimate",
    "cup_position_from_box",
    "RimFit",
    "fit_rim_to_box",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoundingBox:
    """Axis-aligned image box; edges in px (see the module doc for the convention)."""

    u_min: float
    v_min: float
    u_max: float
    v_max: float

    def __post_init__(self) -> None:
        if not (self.u_max > self.u_min and self.v_max > self.v_min):
            raise ValueError(f"BoundingBox: expected u_max > u_min and v_max > v_min (px), got "
                             f"({self.u_min}, {self.v_min}, {self.u_max}, {self.v_max})")

    @property
    def width_px(self) -> float:
        return self.u_max - self.u_min

    @property
    def height_px(self) -> float:
        return self.v_max - self.v_min

    @property
    def center_px(self) -> np.ndarray:
        """(2,) box centre ``(u, v)``, px."""
        return np.array([(self.u_min + self.u_max) / 2.0, (self.v_min + self.v_max) / 2.0])


@dataclass(frozen=True)
class Detection:
    """One detected object: its box, a confidence in [0, 1] and a class label."""

    box: BoundingBox
    score: float
    label: str = "cup"


@runtime_checkable
class CupDetector(Protocol):
    """Anything that finds cups in an RGB image."""

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """Detections in a (H, W, 3) uint8 RGB image, best first."""
        ...


def _check_rgb(rgb: np.ndarray) -> np.ndarray:
    img = np.asarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"rgb: expected a (H, W, 3) uint8 image, got {img.dtype} {img.shape}")
    return img


# ---------------------------------------------------------------------------- classical detector
@dataclass(frozen=True)
class ColorDetectorConfig:
    """Colour segmentation of a cup.

    Attributes
    ----------
    hsv_ranges : one or more ``((h_lo, s_lo, v_lo), (h_hi, s_hi, v_hi))`` inclusive ranges in
        OpenCV's HSV units (H in [0, 179] = degrees / 2, S and V in [0, 255]); a pixel matching
        any range belongs to the cup. Red wraps around H = 0 and needs two ranges (the
        default: a saturated red cup).
    min_area_px : smallest blob kept, px (area of the filled contour).
    kernel_px : side of the square structuring element of the opening / closing that removes
        speckle and fills small holes (e.g. a marker or a highlight), px; 0 disables it.
    max_detections : at most this many boxes, largest first.
    label : label of the detections.
    """

    hsv_ranges: tuple[tuple[tuple[int, int, int], tuple[int, int, int]], ...] = (
        ((0, 120, 70), (10, 255, 255)),
        ((170, 120, 70), (179, 255, 255)),
    )
    min_area_px: float = 30.0
    kernel_px: int = 3
    max_detections: int = 5
    label: str = "cup"

    def __post_init__(self) -> None:
        if len(self.hsv_ranges) == 0:
            raise ConfigError("ColorDetectorConfig.hsv_ranges: expected at least one (lo, hi) range, got none")
        for k, rng in enumerate(self.hsv_ranges):
            try:
                lo, hi = (tuple(int(x) for x in t) for t in rng)
                ok = len(lo) == 3 and len(hi) == 3
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ConfigError(f"ColorDetectorConfig.hsv_ranges[{k}]: expected ((h, s, v), (h, s, v)), got {rng!r}")
            tops = (179, 255, 255)
            if any(not 0 <= a <= b <= t for a, b, t in zip(lo, hi, tops, strict=True)):
                raise ConfigError(f"ColorDetectorConfig.hsv_ranges[{k}]: expected 0 <= lo <= hi <= (179, 255, 255), "
                                  f"got {rng!r}")
        if not self.min_area_px >= 0:
            raise ConfigError(f"ColorDetectorConfig.min_area_px: expected a value >= 0 (px), got {self.min_area_px!r}")
        if not (isinstance(self.kernel_px, (int, np.integer)) and self.kernel_px >= 0):
            raise ConfigError(f"ColorDetectorConfig.kernel_px: expected an integer >= 0 (px), got {self.kernel_px!r}")
        if not (isinstance(self.max_detections, (int, np.integer)) and self.max_detections >= 1):
            raise ConfigError(f"ColorDetectorConfig.max_detections: expected an integer >= 1, got {self.max_detections!r}")


class ColorCupDetector:
    """Classical cup detector: HSV colour mask, morphology, external contours, boxes.

    The score of a blob is its solidity (contour area over convex-hull area), which is near 1
    for a cup's silhouette and lower for ragged clutter of the same colour.
    """

    def __init__(self, config: ColorDetectorConfig | None = None) -> None:
        self.config = config or ColorDetectorConfig()

    def mask(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W) uint8 mask (255 = cup colour) after the morphological clean-up."""
        hsv = cv2.cvtColor(_check_rgb(rgb), cv2.COLOR_RGB2HSV)
        m = np.zeros(hsv.shape[:2], np.uint8)
        for lo, hi in self.config.hsv_ranges:
            m |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
        k = int(self.config.kernel_px)
        if k > 0:
            kernel = np.ones((k, k), np.uint8)
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, kernel)
            m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, kernel)
        return m

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """Cup boxes in a (H, W, 3) uint8 RGB image, largest first."""
        m = self.mask(rgb)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        blobs = []
        for c in contours:
            area = cv2.contourArea(c)
            if area < self.config.min_area_px:
                continue
            hull = cv2.contourArea(cv2.convexHull(c))
            x, y, w, h = cv2.boundingRect(c)  # integer pixel columns x..x+w-1, rows y..y+h-1
            box = BoundingBox(x - 0.5, y - 0.5, x + w - 0.5, y + h - 0.5)
            blobs.append((area, Detection(box=box, score=float(area / hull) if hull > 0 else 0.0, label=self.config.label)))
        blobs.sort(key=lambda b: -b[0])
        return [d for _, d in blobs[: self.config.max_detections]]


# ---------------------------------------------------------------------------- YOLO detector
class YoloCupDetector:
    """A YOLO model (ultralytics) the user supplies as a file, e.g. ``yolov8n.pt``.

    The report used YOLOv3 / YOLOv3-spp trained on COCO, whose class 41 is "cup". Nothing is
    downloaded: pass the path of a model file you have.

    Parameters
    ----------
    model_path : path of the weights file (``.pt``, ``.onnx``, ... anything ``ultralytics.YOLO``
        loads).
    class_names : keep detections whose class name is in this set (COCO: ``"cup"``); None
        keeps all.
    conf_threshold : minimum confidence, in [0, 1].
    device : ultralytics device string ("cpu", "cuda:0"); None lets ultralytics choose.

    Raises
    ------
    ImportError : ultralytics is not installed (``pip install vismanip[yolo]``).
    FileNotFoundError : ``model_path`` does not exist.
    """

    def __init__(
        self,
        model_path: str | Path,
        class_names: Sequence[str] | None = ("cup",),
        conf_threshold: float = 0.25,
        device: str | None = None,
    ) -> None:
        if not 0.0 <= conf_threshold <= 1.0:
            raise ValueError(f"conf_threshold: expected a value in [0, 1], got {conf_threshold!r}")
        path = Path(model_path)
        if not path.is_file():
            raise FileNotFoundError(f"model_path: expected an existing YOLO model file, got {str(path)!r}")
        try:
            from ultralytics import YOLO  # lazy: an optional extra
        except ImportError as exc:
            raise ImportError(
                "YoloCupDetector needs the optional package 'ultralytics': pip install vismanip[yolo]"
            ) from exc
        self.model_path = path
        self.class_names = None if class_names is None else frozenset(class_names)
        self.conf_threshold = float(conf_threshold)
        self.device = device
        self._model = YOLO(str(path))

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """Detections of the wanted classes in a (H, W, 3) uint8 RGB image, best first."""
        img = _check_rgb(rgb)
        bgr = np.ascontiguousarray(img[:, :, ::-1])  # ultralytics treats numpy arrays as BGR (OpenCV's order)
        kwargs = {"conf": self.conf_threshold, "verbose": False}
        if self.device is not None:
            kwargs["device"] = self.device
        out: list[Detection] = []
        for result in self._model.predict(bgr, **kwargs):
            names = result.names
            boxes = result.boxes
            xyxy = np.asarray(boxes.xyxy.cpu().numpy() if hasattr(boxes.xyxy, "cpu") else boxes.xyxy, float)
            conf = np.ravel(boxes.conf.cpu().numpy() if hasattr(boxes.conf, "cpu") else boxes.conf)
            cls = np.ravel(boxes.cls.cpu().numpy() if hasattr(boxes.cls, "cpu") else boxes.cls).astype(int)
            for (x0, y0, x1, y1), s, c in zip(xyxy, conf, cls, strict=True):
                label = str(names[int(c)]) if names is not None else str(int(c))
                if self.class_names is not None and label not in self.class_names:
                    continue
                if x1 <= x0 or y1 <= y0:
                    continue
                # xyxy counts from the image corner; shift to pixel-centre coordinates
                out.append(Detection(box=BoundingBox(x0 - 0.5, y0 - 0.5, x1 - 0.5, y1 - 0.5), score=float(s), label=label))
        out.sort(key=lambda d: -d.score)
        return out


# ---------------------------------------------------------------------------- eqs. 11-12
_USES = ("width", "height", "mean")


def depth_from_box(
    box: BoundingBox,
    camera: PinholeCamera,
    width_m: float | None = None,
    height_m: float | None = None,
    use: str = "width",
) -> float:
    """Depth of an object of known size from its box size (report sec. II.4.4), m.

    The report multiplies the real-to-pixel size ratio by the focal length along x ("assuming a
    planar scene"): ``Z = f_x W / w_px``. The same along y with the height, ``Z = f_y H / h_px``.

    Parameters
    ----------
    box : the object's box, px.
    camera : intrinsics (fx, fy in px).
    width_m : the object's real width across the image rows, m; for an upright cup, its widest
        diameter (the rim), which is what the box's width spans.
    height_m : its real extent along the image columns, m (an upright cup seen level: its
        height; seen from above the box also holds the rim's ellipse, so ``"width"`` is the
        robust choice).
    use : ``"width"``, ``"height"`` or ``"mean"`` (average of both depths).

    Returns
    -------
    Z along the optical axis, m.

    A 9 cm wide cup 60 px wide through a 600 px focal length is 0.9 m away:

    >>> cam = PinholeCamera(640, 480, 600.0, 600.0, 319.5, 239.5)
    >>> round(depth_from_box(BoundingBox(290.0, 200.0, 350.0, 280.0), cam, width_m=0.09), 6)
    0.9
    """
    if use not in _USES:
        raise ValueError(f"use: expected one of {list(_USES)}, got {use!r}")
    zs = []
    if use in ("width", "mean"):
        if width_m is None or not width_m > 0:
            raise ValueError(f"width_m: expected the object's real width > 0 (m) for use={use!r}, got {width_m!r}")
        zs.append(camera.fx * float(width_m) / box.width_px)
    if use in ("height", "mean"):
        if height_m is None or not height_m > 0:
            raise ValueError(f"height_m: expected the object's real height > 0 (m) for use={use!r}, got {height_m!r}")
        zs.append(camera.fy * float(height_m) / box.height_px)
    return float(np.mean(zs))


@dataclass(frozen=True)
class CupBoxEstimate:
    """The cup located from its box (report eqs. 11-12).

    Attributes
    ----------
    p_cam : (3,) cup centre in ``cam`` (the box centre's ray at the estimated depth), m.
    depth_m : Z of that point, m.
    xy : (2,) normalised coordinates of the box centre (eq. 11, undistorted).
    box : the box used.
    """

    p_cam: np.ndarray
    depth_m: float
    xy: np.ndarray = field(repr=False)
    box: BoundingBox = field(repr=False)


def cup_position_from_box(
    box: BoundingBox,
    camera: PinholeCamera,
    width_m: float | None = None,
    height_m: float | None = None,
    use: str = "width",
) -> CupBoxEstimate:
    """3-D cup position in the camera frame from its box, report eqs. 11-12.

    eq. 11: normalised coordinates of the box centre, ``x = (u - c_x) / f_x`` and
    ``y = (v - c_y) / f_y`` (the report divides both by ``f_x``; with ``f_y`` the formula also
    holds for non-square pixels; the camera's distortion is removed as well).
    eq. 12: ``(X, Y, Z) = (x Z, y Z, Z)`` with ``Z`` from :func:`depth_from_box`. The report
    prints ``x / depth``; since ``x = X / Z`` by definition, the product is what is meant.

    The box centre is the image of the cup's centre only approximately (perspective makes the
    near side look larger); at 0.5-1.5 m with a 9 cm cup the effect is below a few mm.

    Parameters as :func:`depth_from_box`.
    """
    Z = depth_from_box(box, camera, width_m, height_m, use)
    xy = camera.uv_to_xy(box.center_px)  # eq. 11
    p = np.array([xy[0] * Z, xy[1] * Z, Z])  # eq. 12
    return CupBoxEstimate(p_cam=p, depth_m=Z, xy=xy, box=box)


# ---------------------------------------------------------------------------- rim fit (addition)
@dataclass(frozen=True)
class RimFit:
    """The rim circle fitted to a box (:func:`fit_rim_to_box`).

    success, reason : outcome. center_ref : (3,) the rim circle's centre in ``ref``, m.
    residual_px : (3,) left, right and top edge residuals at the solution, px.
    """

    success: bool
    reason: str
    center_ref: np.ndarray
    residual_px: np.ndarray


def fit_rim_to_box(
    box: BoundingBox,
    camera: PinholeCamera,
    T_ref_cam: np.ndarray,
    rim_radius_m: float,
    center_guess_ref: np.ndarray,
    up_ref: np.ndarray = (0.0, 0.0, 1.0),
    n_samples: int = 180,
    base_radius_m: float | None = None,
    height_m: float | None = None,
) -> RimFit:
    """Centre of a cup's rim whose projected outline spans the detected box.

    Not in the report. Eq. 12's depth ``f W / w`` holds for a circle centred on the optical
    axis; off the axis its image is wider (about 5 % at 20 degrees), the cup's body can stick
    out beyond the rim's image (perspective), and the box centre is the image of the cup's
    middle rather than of the rim centre. Here the cup is projected with the calibrated camera
    and its rim centre moved (``scipy.optimize.least_squares``) until the outline's box matches
    the detected one: the rim circle of radius ``rim_radius_m`` about ``up_ref`` alone against
    the box's left, right and top edges, or, with ``base_radius_m`` and ``height_m``, the
    whole frustum (rim and base circles; its box is theirs) against all four edges.

    Parameters
    ----------
    box : the cup's box, px (edge convention of :class:`BoundingBox`).
    camera : intrinsics.
    T_ref_cam : (4, 4) camera pose in the reference frame ``ref`` (e.g. the world), m.
    rim_radius_m : the rim's outer radius, m.
    center_guess_ref : (3,) starting point (e.g. eq. 12's estimate), m.
    up_ref : (3,) the cup's axis in ``ref`` (upright cup: the vertical).
    n_samples : points on each circle.
    base_radius_m, height_m : the base's outer radius and the cup's height, m (both or neither).
    """
    import scipy.optimize

    T = np.asarray(T_ref_cam, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_ref_cam: expected a (4, 4) transform, got shape {T.shape}")
    c0 = as_vector("center_guess_ref", center_guess_ref, 3, finite=False)
    if not rim_radius_m > 0:
        raise ValueError(f"rim_radius_m: expected a radius > 0 (m), got {rim_radius_m!r}")
    if (base_radius_m is None) != (height_m is None):
        raise ValueError("fit_rim_to_box: give both base_radius_m and height_m, or neither")
    up = np.asarray(up_ref, dtype=float)
    up = up / np.linalg.norm(up)
    a = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(up, a)
    th = np.linspace(0.0, 2.0 * np.pi, int(n_samples), endpoint=False)
    circle = np.cos(th)[:, None] * a + np.sin(th)[:, None] * b
    outline = rim_radius_m * circle
    if base_radius_m is not None:
        outline = np.vstack([outline, base_radius_m * circle - float(height_m) * up])
    R_cam_ref, t_cam_ref = T[:3, :3].T, -T[:3, :3].T @ T[:3, 3]
    full = base_radius_m is not None
    target = np.array([box.u_min, box.u_max, box.v_min] + ([box.v_max] if full else []))

    def edges(c: np.ndarray) -> np.ndarray:
        pc = (outline + c) @ R_cam_ref.T + t_cam_ref
        if np.any(pc[:, 2] <= 1e-3):
            return np.full(len(target), 1e6)
        uv = camera.project(pc)
        e = [uv[:, 0].min(), uv[:, 0].max(), uv[:, 1].min()]
        return np.array(e + ([uv[:, 1].max()] if full else []))

    res = scipy.optimize.least_squares(lambda c: edges(c) - target, c0, x_scale=0.05, method="trf")
    r = edges(res.x) - target
    ok = bool(res.success and np.all(np.abs(r) < 3.0))
    reason = "" if ok else f"cup outline fit did not converge: residuals {np.round(r, 2).tolist()} px ({res.message})"
    return RimFit(success=ok, reason=reason, center_ref=res.x, residual_px=r)
