"""Where the cup is, from camera frames only (report papers/003, sec. II; intrinsics from
``CameraInfo``, i.e. a calibrated camera): the tossing skills' three perception paths.

- ``"markers"`` (sec. II.4, the report's main 2-D path, :func:`cup_from_markers`): ArUco tags on
  the robot's base and on the cup's side in the fixed webcam's image; each tag's pose by IPPE
  (eqs. 4-7), the cup's centre from its tag and radius (eq. 10), its distance and angle from the
  arm's tag (eqs. 8-9), and the centre in the arm's base frame through the base tag's known
  place on the base. No camera extrinsics are needed: the two tags are seen in the same image.
  IPPE's two candidate poses of the small cup tag are disambiguated with the prior that the
  cup stands upright (its tag's y axis along the base tag's normal).
- ``"detector"`` (sec. II.4.4, :func:`cup_from_detector`): the cup's box in the webcam's RGB
  image (:class:`~vismanip.vision.cup_detector.ColorCupDetector`; a YOLO model file can replace
  it), its depth from the box width and the rim's known diameter (eqs. 11-12), into the world
  with the calibrated camera pose (``CameraInfo.T_world_cam``). Eq. 12's point is then refined
  by fitting the rim circle's image to the box's left, right and top edges
  (:func:`~vismanip.vision.cup_detector.fit_rim_to_box`, an addition: eq. 12 is exact only on
  the optical axis, and the box centre images the cup's middle, not the rim).
- ``"pointcloud"`` (sec. II.5, :func:`cup_from_pointcloud`): the RGB-D camera's depth image ->
  points (eqs. 13-14) -> workspace crop -> RANSAC table plane removal -> radius outlier filter
  -> FPFH + RANSAC -> ICP against the cup model
  (:func:`~vismanip.vision.pointcloud.locate_cup_rgbd`), in the world with the calibrated
  camera pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ...runtime import CameraInfo, Frame
from ...spatial import transform_points

__all__ = ["CupEstimate", "cup_from_markers", "cup_from_detector", "cup_from_pointcloud"]


@dataclass(frozen=True)
class CupEstimate:
    """A perceived cup.

    success, reason : outcome.
    rim_world : (3,) the vision's own estimate of the opening's centre, world, m.
    T_world_cup : (4, 4) cup frame (base centre, z up the axis) when the path gives a pose.
    details : path-specific numbers (JSON-friendly).
    """

    success: bool
    reason: str
    rim_world: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    T_world_cup: np.ndarray | None = None
    details: dict[str, Any] = field(default_factory=dict)


def _rgb_frames(frames: Sequence[Frame]) -> list[Frame]:
    return [f for f in frames if f.rgb is not None]


def cup_from_markers(
    frames: Sequence[Frame],
    camera: CameraInfo,
    cup: dict[str, Any],
    base_marker: dict[str, Any],
    T_world_base: np.ndarray,
) -> CupEstimate:
    """The cup's opening from the two ArUco tags in the webcam's frames (report sec. II.4).

    Parameters
    ----------
    frames : webcam frames (RGB).
    camera : the webcam (intrinsics; its pose is not needed).
    cup : the cup model: ``height_m``, ``marker`` {dictionary, id, length_m} and
        ``T_cup_marker`` (4, 4) the tag's frame in the cup frame (base centre, z up).
    base_marker : {dictionary, id, length_m, T_base_marker (4, 4)}.
    T_world_base : (4, 4) the arm's base in the world.

    Returns
    -------
    CupEstimate with ``rim_world`` the median over the frames in which both tags were found,
    and the report's eq. 8-9 numbers in ``details``.
    """
    from ...vision.aruco import ArucoMarkerDetector, cup_center_from_marker, marker_pose_candidates, target_from_arm

    cm, bm = cup["marker"], base_marker
    T_cup_marker = np.asarray(cup["T_cup_marker"], dtype=float)
    T_base_bm = np.asarray(bm["T_base_marker"], dtype=float)
    r_axis = float(T_cup_marker[0, 3])  # eq. 10's r: the tag's face to the cup axis
    h_marker = float(T_cup_marker[2, 3])
    H = float(cup["height_m"])
    cam = camera.camera
    if bm["dictionary"] != cm["dictionary"]:
        raise ValueError("cup_from_markers: the base and cup tags must come from the same dictionary")
    # AprilTag corner refinement is the most accurate (vision.aruco), but its quad detection
    # misses some small, distant tags that OpenCV's contour stage finds: those are taken from
    # a second pass with sub-pixel refinement
    detectors = [ArucoMarkerDetector(cm["dictionary"], "apriltag"), ArucoMarkerDetector(cm["dictionary"], "subpix")]
    rims, dists, angles, ratios = [], [], [], []
    seen = {"base": 0, "cup": 0}
    for f in _rgb_frames(frames):
        b, c = _find_tags(detectors, f.rgb, int(bm["id"]), int(cm["id"]))
        seen["base"] += b is not None
        seen["cup"] += c is not None
        if b is None or c is None:
            continue
        T_cam_bm = marker_pose_candidates(b.corners_px, cam, float(bm["length_m"]))[0][0]
        up_cam = T_cam_bm[:3, 2]  # the base tag lies flat: its normal is the table's up
        T_cam_cm, ratio = _upright_cup_pose(marker_pose_candidates(c.corners_px, cam, float(cm["length_m"])), up_cam)
        if ratio is not None:
            ratios.append(ratio)
        p_cam_center = cup_center_from_marker(T_cam_cm, r_axis)  # eq. 10 (axis point at the tag's height)
        tgt = target_from_arm(T_cam_bm, p_cam_center)  # eqs. 8-9 (and the signed bearing)
        dists.append(tgt.distance_m)
        angles.append(tgt.angle_rad)
        p_base = transform_points(T_base_bm, tgt.p_arm)  # the base tag's known place on the base
        rim_base = p_base + np.array([0.0, 0.0, H - h_marker])  # up the (vertical) axis to the rim
        rims.append(transform_points(T_world_base, rim_base))
    if not rims:
        return CupEstimate(success=False, details=dict(seen),
                           reason=f"tags not found (base tag in {seen['base']}, cup tag in {seen['cup']} of {len(frames)} frames)")
    rim = np.median(np.array(rims), axis=0)
    details = {
        "frames_used": len(rims),
        "eq8_distance_m": float(np.median(dists)),
        "eq9_angle_rad": float(np.median(angles)),
        "ippe_ambiguity_ratio": float(np.median(ratios)) if ratios else None,
        "spread_mm": float(np.max(np.linalg.norm(np.array(rims) - rim, axis=1)) * 1000.0),
    }
    return CupEstimate(success=True, reason="", rim_world=rim, T_world_cup=None, details=details)


def _find_tags(detectors: list, rgb: np.ndarray, base_id: int, cup_id: int) -> tuple[Any, Any]:
    """The base and cup tags' detections in one image (None where not found): the first
    detector's, then the next detector's for what is still missing."""
    found: dict[int, Any] = {}
    for det in detectors:
        if base_id in found and cup_id in found:
            break
        for d in det.detect(rgb):
            found.setdefault(d.id, d)
    return found.get(base_id), found.get(cup_id)


def _upright_cup_pose(cands: list, up_cam: np.ndarray) -> tuple[np.ndarray, float | None]:
    """The cup tag's pose (4, 4) in the camera among IPPE's candidates ``[(T, err), ...]`` (best
    first), and the second's error over the first's (None with one candidate).

    The cup stands upright: its tag's y axis is along the table normal ``up_cam`` (3,) (IPPE's
    flip tilts it); among candidates with a small reprojection error take the most upright."""
    best_err = cands[0][1]
    ok = [(T, e) for T, e in cands if e <= max(2.0 * best_err, best_err + 0.3)]
    T_cam_cm, _ = max(ok, key=lambda te: float(te[0][:3, 1] @ up_cam))
    ratio = cands[1][1] / max(cands[0][1], 1e-9) if len(cands) > 1 else None
    return T_cam_cm, ratio


def cup_from_detector(frames: Sequence[Frame], camera: CameraInfo, cup: dict[str, Any], detector=None) -> CupEstimate:
    """The cup's opening from its box in the webcam's frames (report sec. II.4.4, eqs. 11-12).

    The report's estimate (the box centre's ray at the depth ``f W / w`` of eq. 12, ``W`` the
    rim's outer diameter) is reported as ``eq12_world`` and starts
    :func:`~vismanip.vision.cup_detector.fit_rim_to_box`, which moves the rim circle until its
    image spans the box's left, right and top edges (an addition: see its doc).

    Parameters
    ----------
    frames : webcam frames (RGB).
    camera : the webcam; its pose ``T_world_cam`` must be known (calibrated fixed camera).
    cup : the cup model: ``outer_rim_radius_m``.
    detector : a :class:`~vision.cup_detector.CupDetector` (default: the red colour detector).
    """
    from ...vision.cup_detector import BoundingBox, ColorCupDetector, cup_position_from_box, fit_rim_to_box

    if camera.T_world_cam is None:
        return CupEstimate(success=False, reason=f"camera {camera.name!r} is not calibrated (no T_world_cam)")
    T = np.asarray(camera.T_world_cam, dtype=float)
    det = detector or ColorCupDetector()
    cam = camera.camera
    R_rim = float(cup["outer_rim_radius_m"])
    rims, eq12, why = [], [], "no cup detected"
    for f in _rgb_frames(frames):
        boxes = det.detect(f.rgb)
        if not boxes:
            continue
        # the tag on the cup's side can split its silhouette in two boxes: the cup is the
        # union of the largest box and those stacked with it (overlapping columns)
        top = boxes[0].box
        parts = [d.box for d in boxes if min(d.box.u_max, top.u_max) - max(d.box.u_min, top.u_min) > 0.3 * top.width_px]
        box = BoundingBox(min(p.u_min for p in parts), min(p.v_min for p in parts), max(p.u_max for p in parts),
                          max(p.v_max for p in parts))
        est = cup_position_from_box(box, cam, width_m=2.0 * R_rim, use="width")  # eqs. 11-12
        p12 = transform_points(T, est.p_cam)
        eq12.append(p12)
        fit = fit_rim_to_box(box, cam, T, R_rim, p12, base_radius_m=float(cup["outer_bottom_radius_m"]),
                             height_m=float(cup["height_m"]))
        if fit.success:
            rims.append(fit.center_ref)
        else:
            why = fit.reason
    if not rims:
        return CupEstimate(success=False, reason=f"{why} in {len(frames)} frames")
    rim = np.median(np.array(rims), axis=0)
    details = {"frames_used": len(rims), "eq12_world": np.median(np.array(eq12), axis=0).tolist()}
    return CupEstimate(success=True, reason="", rim_world=rim, T_world_cup=None, details=details)


def cup_from_pointcloud(
    frames: Sequence[Frame],
    camera: CameraInfo,
    cup: dict[str, Any],
    workspace_lo: np.ndarray,
    workspace_hi: np.ndarray,
    config=None,
) -> CupEstimate:
    """The cup's pose from the RGB-D camera's depth image (report sec. II.5).

    Parameters
    ----------
    frames : RGB-D frames (the first with a depth image is used).
    camera : the RGB-D camera; its pose ``T_world_cam`` must be known.
    cup : the cup model: ``outer_rim_radius_m``, ``outer_bottom_radius_m``, ``height_m``.
    workspace_lo, workspace_hi : (3,) world box to crop to, m.
    config : :class:`~vision.pointcloud.CupPoseConfig`.
    """
    from ...vision.pointcloud import cup_model_points, locate_cup_rgbd

    if camera.T_world_cam is None:
        return CupEstimate(success=False, reason=f"camera {camera.name!r} is not calibrated (no T_world_cam)")
    depth = [f for f in frames if f.depth_m is not None]
    if not depth:
        return CupEstimate(success=False, reason="no depth frame")
    H = float(cup["height_m"])
    # a thin-walled cup: the camera sees its outside and, through the opening, the far side of
    # its inside, 3 mm further in; the model has both surfaces (the bottom lies in the table's
    # plane margin and is removed with the table)
    outer = cup_model_points(float(cup["outer_rim_radius_m"]), H, bottom_radius_m=float(cup["outer_bottom_radius_m"]),
                             n_points=3000, with_bottom=False, seed=0)
    inner = cup_model_points(float(cup["rim_radius_m"]), H, bottom_radius_m=float(cup["bottom_radius_m"]),
                             n_points=2500, with_bottom=False, seed=1)
    pts, nrm = np.vstack([outer[0], inner[0]]), np.vstack([outer[1], -inner[1]])
    res = locate_cup_rgbd(depth[0].depth_m, camera.camera, pts, nrm, workspace_lo=np.asarray(workspace_lo, float),
                          workspace_hi=np.asarray(workspace_hi, float), T_ref_cam=np.asarray(camera.T_world_cam, float),
                          config=config)
    details = {"fitness": res.fitness, "inlier_rmse_m": res.inlier_rmse_m, "cup_points": int(len(res.cup_points))}
    if not res.success:
        return CupEstimate(success=False, reason=f"point cloud: {res.reason}", details=details)
    return CupEstimate(success=True, reason="", rim_world=res.rim_center(H), T_world_cup=res.T_ref_cup, details=details)
