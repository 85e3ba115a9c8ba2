"""What the aerial skills see of the bar: its four coloured markers in the onboard camera.

Each marker is the largest blob of its colour (:func:`vismanip.vision.color_markers.detect_color_blobs`,
HSV thresholds), searched in a window around where it was in the last frame (the whole image
at the start and after a loss). The four centroids give the image points ``s_o`` of the
lecture's servo (normalised coordinates, through the camera's told intrinsics) and, with the
markers' layout on the bar (the target's model, ``SkillContext.extras["bar"]``), the bar's pose
in the camera by IPPE (:func:`vismanip.vision.point_pose.coplanar_points_pose`, its two
solutions told apart by gravity: the bar lies level): the depths
``Z`` of the points for their interaction matrices, and the whole pose for the position-based
skill.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...camera.pinhole import PinholeCamera
from ...runtime import Frame
from ...vision.color_markers import BlobConfig, HSVRange, detect_color_blobs
from ...vision.point_pose import coplanar_points_pose

__all__ = ["MARKER_HSV", "BarObservation", "BarMarkerTracker"]

#: HSV boxes of the bar's marker colours (OpenCV units: H in [0, 180))
MARKER_HSV = {
    "red": HSVRange(170, 8, s_min=120, v_min=60),
    "green": HSVRange(45, 80, s_min=120, v_min=50),
    "blue": HSVRange(100, 130, s_min=120, v_min=50),
    "yellow": HSVRange(18, 38, s_min=120, v_min=80),
}


@dataclass(frozen=True)
class BarObservation:
    """The bar in one onboard frame.

    t_capture_s : the frame's capture time, s.
    uv : (4, 2) marker centroids, px, in the model's marker order.
    xy : (4, 2) the same in normalised image coordinates (undistorted).
    T_cam_bar : (4, 4) the bar's pose in the optical frame, m.
    Z : (4,) the markers' depths along the optical axis, m.
    reprojection_error_px : IPPE's RMS residual, px.
    """

    t_capture_s: float
    uv: np.ndarray
    xy: np.ndarray
    T_cam_bar: np.ndarray
    Z: np.ndarray
    reprojection_error_px: float


class BarMarkerTracker:
    """Finds the bar's markers frame after frame (module doc).

    Parameters
    ----------
    marker_names : the markers' colours in model order (keys of ``MARKER_HSV``).
    marker_points_bar : (4, 3) their centres in the bar frame, m.
    camera : the onboard camera's (told) intrinsics.
    window_px : half size of the search window around the last position, px.
    min_area_px : smallest accepted blob, px^2.
    max_reprojection_px : largest RMS residual of the pose before the frame is refused, px (a
        half-hidden marker's centroid moves by a few pixels; a wrong blob by many).
    """

    def __init__(self, marker_names, marker_points_bar, camera: PinholeCamera, window_px: int = 60,
                 min_area_px: float = 3.0, max_reprojection_px: float = 4.0) -> None:
        unknown = [n for n in marker_names if n not in MARKER_HSV]
        if unknown:
            raise ValueError(f"marker_names: no colour range for {unknown}; known: {sorted(MARKER_HSV)}")
        self.names = list(marker_names)
        self.points = np.asarray(marker_points_bar, dtype=float)
        if self.points.shape != (len(self.names), 3):
            raise ValueError(f"marker_points_bar: expected ({len(self.names)}, 3), got {self.points.shape}")
        self.camera = camera
        self.window_px = int(window_px)
        self.blob = BlobConfig(min_area_px=min_area_px)
        self.last_uv: np.ndarray | None = None
        self.max_reprojection_px = float(max_reprojection_px)
        self.rejected = 0  # frames whose four blobs did not fit the layout
        self.failure = ""

    def observe(self, frame: Frame, up_cam: np.ndarray | None = None) -> BarObservation | None:
        """The bar in ``frame``, or None (``failure`` says why: a marker not found).

        ``up_cam`` (3,): the world's up in the camera frame at the capture (from the IMU): the
        bar lies level in its cradles, so its markers' normal points up, and of IPPE's two
        poses the one that says so is kept (at a metre the two explain the pixels alike)."""
        rois = None
        if self.last_uv is not None:
            w, h, r = self.camera.width, self.camera.height, self.window_px
            rois = {n: (max(0, int(u) - r), max(0, int(v) - r), min(w, int(u) + r + 1), min(h, int(v) + r + 1))
                    for n, (u, v) in zip(self.names, self.last_uv, strict=True)}
        found = detect_color_blobs(frame.rgb, {n: MARKER_HSV[n] for n in self.names}, self.blob, rois)
        missing = [n for n in self.names if not found[n].found]
        if missing:
            self.failure = f"marker(s) {', '.join(missing)} not found"
            self.last_uv = None  # search the whole image next time
            return None
        uv = np.array([found[n].uv for n in self.names])
        self.last_uv = uv
        try:
            pose = coplanar_points_pose(uv, self.points, self.camera, normal_hint=up_cam)
        except ValueError as e:  # degenerate blobs (e.g. two markers merged into one place)
            self.failure = str(e)
            return None
        p_cam = self.points @ pose.T_cam_obj[:3, :3].T + pose.T_cam_obj[:3, 3]
        if np.any(p_cam[:, 2] <= 0.0):
            self.failure = "the markers' pose puts them behind the camera"
            return None
        if pose.reprojection_error_px > self.max_reprojection_px:  # a blob that is not the marker
            self.failure = f"the markers do not fit the bar's layout ({pose.reprojection_error_px:.1f} px)"
            self.rejected += 1
            return None
        self.failure = ""
        return BarObservation(t_capture_s=frame.t_capture_s, uv=uv, xy=self.camera.uv_to_xy(uv), T_cam_bar=pose.T_cam_obj,
                              Z=p_cam[:, 2], reprojection_error_px=pose.reprojection_error_px)
