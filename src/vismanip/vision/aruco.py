"""ArUco markers: detection, pose, and the marker-to-marker geometry of the toss report.

Report 003 (sec. II.2.2, II.4) puts one ArUco marker on the robot base and one on the cup's
side, estimates each marker's pose from its four corners (OpenCV, eqs. 4-7), and from the two
poses the distance (eq. 8) and the angle (eq. 9) from the arm to the cup; the cup's centre
follows from its marker pose and its radius (eq. 10).

- Detection: OpenCV 5's class API, :class:`cv2.aruco.ArucoDetector` (the old free functions
  are gone). Corner refinement is configurable; ``"apriltag"`` is the default because it was the
  most accurate on rendered markers in the lab (measured when the toss system was built:
  ~0.5 mm at 0.5 m, 1.3 mm at 1 m for a 10 cm marker at 640x480; ``"subpix"`` was 3-4x worse
  on aliased renders).
- APRILTAG corners are shifted: OpenCV runs the AprilTag library's quad fit, which puts pixel
  centres at (0.5, 0.5) (github.com/AprilRobotics/apriltag, issue #121), so its corners come out about
  +0.5 px in u and v against OpenCV's own pixel-centre convention. Measured here on rendered
  markers: mean offset (+0.43, +0.43) px with 0.06 px scatter; on OpenCV's photo
  ``singlemarkersoriginal.jpg`` APRILTAG minus SUBPIX corners average (+0.46, +0.47) px. The
  detector subtracts 0.5 px from APRILTAG corners (``apriltag_half_pixel_fix=True``), which
  leaves a residual of about -0.07 px.
- Pose: :func:`cv2.solvePnPGeneric` with ``SOLVEPNP_IPPE_SQUARE`` (Collins & Bartoli's IPPE for
  a square), which returns both candidate poses of a planar square; the one with the smaller
  reprojection error is kept and the error ratio is reported as a measure of the planar
  ambiguity.

Marker frame (OpenCV's convention for IPPE_SQUARE): origin at the marker centre, x to the
marker's right, y to its top, z out of the printed face (toward a camera that sees it). The
corners come in OpenCV's order: top-left, top-right, bottom-right, bottom-left, i.e. at
``(-L/2, L/2, 0), (L/2, L/2, 0), (L/2, -L/2, 0), (-L/2, -L/2, 0)`` in the marker frame.
Poses are ``T_cam_marker`` (``p_cam = T_cam_marker @ p_marker``), metres; pixels use the
pixel-centre convention shared by OpenCV and :class:`~vismanip.camera.pinhole.PinholeCamera`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..spatial import inv_T, make_T, transform_points
from ..types import as_vector

__all__ = [
    "DICTIONARY_NAMES",
    "CORNER_REFINEMENTS",
    "get_dictionary",
    "marker_object_points",
    "MarkerDetection",
    "ArucoMarkerDetector",
    "estimate_marker_pose",
    "marker_pose_candidates",
    "marker_distance",
    "marker_angle",
    "marker_bearing",
    "cup_center_from_marker",
    "TargetFromArm",
    "target_from_arm",
    "marker_image",
    "marker_texture_side_m",
]

log = logging.getLogger(__name__)

DICTIONARY_NAMES: tuple[str, ...] = tuple(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")))
"""Names of OpenCV's predefined dictionaries (``"DICT_4X4_50"``, ``"DICT_6X6_250"``, ...)."""

CORNER_REFINEMENTS: dict[str, int] = {
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}
"""Corner refinement methods of :class:`cv2.aruco.DetectorParameters`, by name."""


def get_dictionary(dictionary: str | cv2.aruco.Dictionary) -> cv2.aruco.Dictionary:
    """An ArUco dictionary from its name (``"DICT_4X4_50"``) or as given."""
    if isinstance(dictionary, cv2.aruco.Dictionary):
        return dictionary
    if not isinstance(dictionary, str) or dictionary.upper() not in DICTIONARY_NAMES:
        raise ValueError(f"dictionary: expected one of {list(DICTIONARY_NAMES)} or a cv2.aruco.Dictionary, "
                         f"got {dictionary!r}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary.upper()))


def marker_object_points(marker_length_m: float) -> np.ndarray:
    """The four corners (4, 3) of a marker of side ``marker_length_m`` (m) in its own frame.

    OpenCV's order (top-left, top-right, bottom-right, bottom-left), on ``z = 0`` as
    ``SOLVEPNP_IPPE_SQUARE`` requires.
    """
    if not marker_length_m > 0:
        raise ValueError(f"marker_length_m: expected a side length > 0 (m), got {marker_length_m!r}")
    h = marker_length_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True)
class MarkerDetection:
    """One detected marker.

    Attributes
    ----------
    id : marker id in the dictionary.
    corners_px : (4, 2) corner pixels, OpenCV's order (top-left, top-right, bottom-right,
        bottom-left of the printed marker).
    T_cam_marker : (4, 4) marker pose in ``cam`` (m), or None when no pose was asked for.
    reprojection_error_px : RMS distance between ``corners_px`` and the corners reprojected
        with ``T_cam_marker`` (px); NaN without a pose.
    ambiguity_ratio : reprojection error of IPPE's second solution over the chosen one's
        (>= 1). Near 1 the pose is ambiguous (small or far marker seen almost face-on: the
        marker's tilt can flip); NaN without a pose.
    marker_length_m : side of the black square used for the pose, m (NaN without a pose).
    """

    id: int
    corners_px: np.ndarray
    T_cam_marker: np.ndarray | None = None
    reprojection_error_px: float = float("nan")
    ambiguity_ratio: float = float("nan")
    marker_length_m: float = float("nan")

    @property
    def center_px(self) -> np.ndarray:
        """(2,) centre of the marker in the image: intersection of its diagonals, px."""
        p0, p1, p2, p3 = self.corners_px
        # p0 + s (p2 - p0) = p1 + u (p3 - p1)
        A = np.column_stack([p2 - p0, p1 - p3])
        s = np.linalg.solve(A, p1 - p0)[0]
        return p0 + s * (p2 - p0)


def estimate_marker_pose(
    corners_px: np.ndarray, camera: PinholeCamera, marker_length_m: float
) -> tuple[np.ndarray, float, float]:
    """Pose of one square marker from its four corners (report eqs. 4-7; OpenCV IPPE_SQUARE).

    Parameters
    ----------
    corners_px : (4, 2) corner pixels in OpenCV's order (raw image pixels: the camera's
        distortion is accounted for).
    camera : intrinsics with distortion.
    marker_length_m : side of the marker's black square, m.

    Returns
    -------
    T_cam_marker : (4, 4) pose, m (eq. 7: ``[R | t]`` from OpenCV's ``rvec`` via Rodrigues and
        ``tvec``).
    reprojection_error_px : RMS over the 4 corners, px.
    ambiguity_ratio : second solution's error over the chosen one's (inf if only one came).
    """
    c = np.asarray(corners_px, dtype=float)
    if c.shape != (4, 2):
        raise ValueError(f"corners_px: expected shape (4, 2), got {c.shape}")
    obj = marker_object_points(marker_length_m)
    K, dist = camera.K, np.asarray(camera.dist, dtype=float)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj.astype(np.float64), c.reshape(4, 1, 2), K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    errs = np.ravel(errs) if errs is not None else np.zeros(0)
    if n < 1:
        raise RuntimeError("solvePnPGeneric(IPPE_SQUARE) returned no solution")  # not expected for 4 corners
    # recompute the errors ourselves (RMS over the corners) so the number is well defined
    rms = []
    for r, t in zip(rvecs, tvecs, strict=True):
        uv, _ = cv2.projectPoints(obj, r, t, K, dist)
        rms.append(float(np.sqrt(np.mean(np.sum((uv.reshape(4, 2) - c) ** 2, axis=1)))))
    order = np.argsort(rms)
    best = int(order[0])
    ratio = rms[int(order[1])] / max(rms[best], 1e-12) if n > 1 else float("inf")
    R, _ = cv2.Rodrigues(rvecs[best])
    return make_T(R, np.ravel(tvecs[best])), rms[best], float(ratio)


def marker_pose_candidates(
    corners_px: np.ndarray, camera: PinholeCamera, marker_length_m: float
) -> list[tuple[np.ndarray, float]]:
    """Both IPPE poses of a square marker with their RMS reprojection errors, best first.

    A small or distant marker seen nearly face-on has two poses that reproject almost equally
    well (its tilt can flip; see :class:`MarkerDetection`'s ``ambiguity_ratio``). This returns
    both so that a caller with prior knowledge (e.g. "the cup stands upright") can choose.

    Parameters
    ----------
    corners_px : (4, 2) corner pixels in OpenCV's order.
    camera : intrinsics with distortion.
    marker_length_m : side of the black square, m.

    Returns
    -------
    [(T_cam_marker (4, 4), reprojection_error_px), ...], one or two entries, lowest error first.
    """
    c = np.asarray(corners_px, dtype=float)
    if c.shape != (4, 2):
        raise ValueError(f"corners_px: expected shape (4, 2), got {c.shape}")
    obj = marker_object_points(marker_length_m)
    K, dist = camera.K, np.asarray(camera.dist, dtype=float)
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
        obj.astype(np.float64), c.reshape(4, 1, 2), K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    out = []
    for r, t in zip(rvecs[:n], tvecs[:n], strict=True):
        uv, _ = cv2.projectPoints(obj, r, t, K, dist)
        err = float(np.sqrt(np.mean(np.sum((uv.reshape(4, 2) - c) ** 2, axis=1))))
        out.append((make_T(cv2.Rodrigues(r)[0], np.ravel(t)), err))
    out.sort(key=lambda x: x[1])
    return out


class ArucoMarkerDetector:
    """ArUco detection (OpenCV :class:`cv2.aruco.ArucoDetector`) and marker poses.

    Parameters
    ----------
    dictionary : predefined dictionary name (see :data:`DICTIONARY_NAMES`) or a
        :class:`cv2.aruco.Dictionary`.
    corner_refinement : one of :data:`CORNER_REFINEMENTS` (``"apriltag"`` by default, see the
        module doc).
    parameters : extra :class:`cv2.aruco.DetectorParameters` fields by name (e.g.
        ``{"adaptiveThreshWinSizeMax": 23}``); unknown names raise.
    apriltag_half_pixel_fix : with ``"apriltag"`` refinement, shift the corners by -0.5 px to
        OpenCV's pixel-centre convention (see the module doc).
    """

    def __init__(
        self,
        dictionary: str | cv2.aruco.Dictionary = "DICT_4X4_50",
        corner_refinement: str = "apriltag",
        parameters: Mapping[str, float | int | bool] | None = None,
        apriltag_half_pixel_fix: bool = True,
    ) -> None:
        if corner_refinement not in CORNER_REFINEMENTS:
            raise ValueError(f"corner_refinement: expected one of {list(CORNER_REFINEMENTS)}, got {corner_refinement!r}")
        self.dictionary = get_dictionary(dictionary)
        self.corner_refinement = corner_refinement
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = CORNER_REFINEMENTS[corner_refinement]
        for name, value in (parameters or {}).items():
            if name.startswith("_") or not hasattr(params, name) or callable(getattr(params, name)):
                raise ValueError(f"parameters: {name!r} is not a cv2.aruco.DetectorParameters field")
            setattr(params, name, value)
        self.parameters = params
        self._corner_offset_px = -0.5 if (corner_refinement == "apriltag" and apriltag_half_pixel_fix) else 0.0
        self._detector = cv2.aruco.ArucoDetector(self.dictionary, params)

    def detect(
        self,
        image: np.ndarray,
        camera: PinholeCamera | None = None,
        marker_length_m: float | Mapping[int, float] | None = None,
        ids: Sequence[int] | None = None,
    ) -> list[MarkerDetection]:
        """Detect markers, and their poses when a camera and marker size are given.

        Parameters
        ----------
        image : (H, W) grey or (H, W, 3) RGB uint8 image.
        camera : intrinsics (with distortion) for the poses; None for corners only.
        marker_length_m : side of the black square, m: one value for all markers, or a mapping
            id -> side (markers whose id is missing get no pose).
        ids : keep only these ids (None: all).

        Returns
        -------
        Detections sorted by id (then left to right).
        """
        img = np.asarray(image)
        if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
            raise ValueError(f"image: expected a (H, W) or (H, W, 3) uint8 image, got {img.dtype} {img.shape}")
        gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        if camera is not None and (gray.shape[1], gray.shape[0]) != (camera.width, camera.height):
            raise ValueError(f"image: expected the camera's size {camera.width}x{camera.height} px, "
                             f"got {gray.shape[1]}x{gray.shape[0]}")
        if (camera is None) != (marker_length_m is None):
            raise ValueError("detect: give both camera and marker_length_m for poses, or neither")
        corners, found_ids, _ = self._detector.detectMarkers(gray)
        out: list[MarkerDetection] = []
        if found_ids is None:
            return out
        keep = None if ids is None else {int(i) for i in ids}
        for c, i in zip(corners, np.ravel(found_ids), strict=True):
            mid = int(i)
            if keep is not None and mid not in keep:
                continue
            cpx = np.asarray(c, dtype=float).reshape(4, 2) + self._corner_offset_px
            length = marker_length_m.get(mid) if isinstance(marker_length_m, Mapping) else marker_length_m
            if camera is None or length is None:
                out.append(MarkerDetection(id=mid, corners_px=cpx))
                continue
            T, err, ratio = estimate_marker_pose(cpx, camera, float(length))
            out.append(MarkerDetection(id=mid, corners_px=cpx, T_cam_marker=T, reprojection_error_px=err, ambiguity_ratio=ratio,
                                       marker_length_m=float(length)))
        out.sort(key=lambda d: (d.id, float(d.corners_px[:, 0].mean())))
        log.debug("detected ArUco ids %s", [d.id for d in out])
        return out


# ---------------------------------------------------------------------------- report eqs. 8-10
def _check_T(name: str, T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name}: expected a (4, 4) transform, got shape {T.shape}")
    return T


def marker_distance(T_cam_arm: np.ndarray, T_cam_cup: np.ndarray) -> float:
    """Distance between two markers, report eq. 8: ``d = |t_arm - t_cup|`` (m).

    Parameters
    ----------
    T_cam_arm, T_cam_cup : (4, 4) poses of the two markers in ``cam`` (their ``tvec``\\ s are
        the translations), m.

    >>> T_arm, T_cup = make_T(np.eye(3), [0.0, 0.1, 1.0]), make_T(np.eye(3), [0.3, 0.1, 1.4])
    >>> round(marker_distance(T_arm, T_cup), 6)
    0.5
    """
    t_arm = _check_T("T_cam_arm", T_cam_arm)[:3, 3]
    t_cup = _check_T("T_cam_cup", T_cam_cup)[:3, 3]
    return float(np.linalg.norm(t_arm - t_cup))  # eq. 8


def _in_arm_frame(T_cam_arm: np.ndarray, p_cam_target: np.ndarray) -> np.ndarray:
    # eq. 7 inverted: the target seen from the arm's marker, p_arm = T_arm_cam p_cam
    return transform_points(inv_T(_check_T("T_cam_arm", T_cam_arm)), as_vector("p_cam_target", p_cam_target, 3, finite=False))


def marker_angle(T_cam_arm: np.ndarray, p_cam_target: np.ndarray, e_arm: np.ndarray = (1.0, 0.0, 0.0)) -> float:
    """Angle from the arm's main direction to a target, report eq. 9 (rad, in [0, pi]).

    ``alpha = arccos(e_arm . arm_t_cup / |arm_t_cup|)`` with ``arm_t_cup`` the target expressed
    in the arm marker's frame (eq. 7 inverted).

    Parameters
    ----------
    T_cam_arm : (4, 4) pose of the arm's marker in ``cam``, m.
    p_cam_target : (3,) target in ``cam`` (the cup marker's ``tvec``, or the cup centre of
        :func:`cup_center_from_marker`), m.
    e_arm : (3,) the arm's main direction in the arm marker's frame (the report aligns it with
        one of the marker's axes; default its x axis).

    >>> T_arm = make_T(np.eye(3), [0.0, 0.0, 1.0])
    >>> round(float(np.degrees(marker_angle(T_arm, [0.5, 0.5, 1.0]))), 6)
    45.0
    """
    e = as_vector("e_arm", e_arm, 3, finite=False)
    ne = np.linalg.norm(e)
    if ne == 0.0:
        raise ValueError("e_arm: expected a non-zero direction, got the zero vector")
    p = _in_arm_frame(T_cam_arm, p_cam_target)
    n = np.linalg.norm(p)
    if n == 0.0:
        raise ValueError("p_cam_target: the target coincides with the arm marker's origin; the angle is undefined")
    return float(np.arccos(np.clip(np.dot(e / ne, p / n), -1.0, 1.0)))  # eq. 9


def marker_bearing(
    T_cam_arm: np.ndarray,
    p_cam_target: np.ndarray,
    e_arm: np.ndarray = (1.0, 0.0, 0.0),
    n_arm: np.ndarray = (0.0, 0.0, 1.0),
) -> float:
    """Signed angle (rad, in (-pi, pi]) from ``e_arm`` to the target about the axis ``n_arm``.

    Not in the report: eq. 9's arccos loses the side the cup is on. For a base marker lying
    flat (z up, x along the arm's zero-yaw direction) this is the base yaw that points the arm
    at the target: the target is projected on the plane normal to ``n_arm`` and measured with
    atan2 from ``e_arm``.

    Parameters
    ----------
    T_cam_arm : (4, 4) pose of the arm's marker in ``cam``, m.
    p_cam_target : (3,) target in ``cam``, m.
    e_arm, n_arm : (3,) the arm's main direction and the rotation axis, in the arm marker's
        frame (``e_arm`` is made orthogonal to ``n_arm``).
    """
    n = as_vector("n_arm", n_arm, 3, finite=False)
    n = n / np.linalg.norm(n)
    e = as_vector("e_arm", e_arm, 3, finite=False)
    e = e - np.dot(e, n) * n
    if np.linalg.norm(e) < 1e-12:
        raise ValueError("e_arm: expected a direction not parallel to n_arm")
    e = e / np.linalg.norm(e)
    p = _in_arm_frame(T_cam_arm, p_cam_target)
    return float(np.arctan2(np.dot(np.cross(e, p), n), np.dot(e, p)))


def cup_center_from_marker(T_cam_cup_marker: np.ndarray, radius_m: float) -> np.ndarray:
    """Centre of the cup (on its axis, at the marker's height) from the cup marker, report eq. 10.

    The report writes ``cup_t_center = (0, 0, r)`` with Z "normal to the cup's side surface",
    pointing into the cup. OpenCV's marker z axis points *out* of the printed face, away from
    the cup, so in the detected marker's frame the centre is at ``(0, 0, -r)``.

    Parameters
    ----------
    T_cam_cup_marker : (4, 4) pose of the marker on the cup's side, in ``cam``, m.
    radius_m : cup radius at the height of the marker's centre, m (for a marker printed on a
        curved wall use the wall's radius there; for a flat tag standing off the wall add its
        offset).

    Returns
    -------
    (3,) cup centre in ``cam``, m.

    A marker facing the camera 1 m away on a cup of 4 cm radius: the centre is 4 cm behind it.

    >>> T_marker = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.0])
    >>> cup_center_from_marker(T_marker, 0.04).round(6).tolist()
    [0.0, 0.0, 1.04]
    """
    T = _check_T("T_cam_cup_marker", T_cam_cup_marker)
    if not radius_m > 0:
        raise ValueError(f"radius_m: expected a cup radius > 0 (m), got {radius_m!r}")
    cup_t_center = np.array([0.0, 0.0, -float(radius_m)])  # eq. 10, z flipped to OpenCV's marker frame
    return transform_points(T, cup_t_center)


@dataclass(frozen=True)
class TargetFromArm:
    """A target seen from the arm's marker (report sec. II.4.3).

    Attributes
    ----------
    distance_m : eq. 8, |p_arm|, m.
    angle_rad : eq. 9, unsigned angle from ``e_arm``, rad.
    bearing_rad : signed angle about ``n_arm`` (see :func:`marker_bearing`), rad.
    p_arm : (3,) the target in the arm marker's frame, m.
    """

    distance_m: float
    angle_rad: float
    bearing_rad: float
    p_arm: np.ndarray


def target_from_arm(
    T_cam_arm: np.ndarray,
    p_cam_target: np.ndarray,
    e_arm: np.ndarray = (1.0, 0.0, 0.0),
    n_arm: np.ndarray = (0.0, 0.0, 1.0),
) -> TargetFromArm:
    """Distance (eq. 8), angle (eq. 9) and signed bearing of a target from the arm's marker.

    Parameters as :func:`marker_angle` / :func:`marker_bearing`; ``p_cam_target`` (3,) in
    ``cam``, m: the cup marker's translation (eq. 8 as written) or the cup centre (eq. 10).
    """
    p_arm = _in_arm_frame(T_cam_arm, p_cam_target)
    return TargetFromArm(
        distance_m=float(np.linalg.norm(p_arm)),  # eq. 8 with t_cup -> the target point
        angle_rad=marker_angle(T_cam_arm, p_cam_target, e_arm),
        bearing_rad=marker_bearing(T_cam_arm, p_cam_target, e_arm, n_arm),
        p_arm=p_arm,
    )


# ---------------------------------------------------------------------------- marker images
def _cells(dictionary: cv2.aruco.Dictionary, border_cells: int) -> int:
    return int(dictionary.markerSize) + 2 + 2 * int(border_cells)


def marker_image(
    dictionary: str | cv2.aruco.Dictionary, marker_id: int, pixels: int, border_cells: int = 1
) -> np.ndarray:
    """An ArUco marker as a texture: black square with its code, inside a white border.

    Parameters
    ----------
    dictionary : name or dictionary.
    marker_id : id in the dictionary.
    pixels : side of the whole image (code + one black cell each side + white border), px. It
        must be a multiple of the number of cells across, ``markerSize + 2 + 2 *
        border_cells``, so every cell is a whole number of pixels (crisp edges).
    border_cells : white margin, in cells (the detector needs a light quiet zone around the
        black border; one cell is enough).

    Returns
    -------
    (pixels, pixels) uint8, 0 = black, 255 = white. The marker's black square spans
    ``(markerSize + 2) / (markerSize + 2 + 2 * border_cells)`` of the side, centred; see
    :func:`marker_texture_side_m`.
    """
    d = get_dictionary(dictionary)
    n_ids = int(d.bytesList.shape[0])
    if not 0 <= int(marker_id) < n_ids:
        raise ValueError(f"marker_id: expected an id in [0, {n_ids - 1}] for this dictionary, got {marker_id!r}")
    if int(border_cells) < 0:
        raise ValueError(f"border_cells: expected >= 0, got {border_cells!r}")
    cells = _cells(d, border_cells)
    if int(pixels) <= 0 or int(pixels) % cells:
        lo = max(cells, (int(pixels) // cells) * cells)
        raise ValueError(f"pixels: expected a positive multiple of {cells} (cells across), got {pixels!r}; "
                         f"e.g. {lo} or {lo + cells}")
    code = cv2.aruco.generateImageMarker(d, int(marker_id), int(d.markerSize) + 2, borderBits=1)
    code = np.pad(code, int(border_cells), constant_values=255)
    ppc = int(pixels) // cells
    return np.kron(code, np.ones((ppc, ppc), np.uint8))


def marker_texture_side_m(
    dictionary: str | cv2.aruco.Dictionary, marker_length_m: float, border_cells: int = 1
) -> float:
    """Physical side (m) of the whole :func:`marker_image` for a black square of ``marker_length_m``."""
    d = get_dictionary(dictionary)
    if not marker_length_m > 0:
        raise ValueError(f"marker_length_m: expected a side length > 0 (m), got {marker_length_m!r}")
    return float(marker_length_m) * _cells(d, border_cells) / (int(d.markerSize) + 2)
