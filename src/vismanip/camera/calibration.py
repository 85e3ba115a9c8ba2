"""Intrinsic camera calibration from chessboard views (OpenCV).

The toss report (003, sec. II.1 "Camera calibration") calibrates its webcam the standard way:
several views of a chessboard of known square size, the inner corners found in each view, then
the intrinsic matrix ``K`` (report eq. 1), the distortion and one pose per view estimated by
OpenCV. This module does exactly that with OpenCV's own functions:

1. corners: :func:`cv2.findChessboardCorners` then :func:`cv2.cornerSubPix` (the classic
   detector, ``method="classic"``, what OpenCV's calibration sample does) or
   :func:`cv2.findChessboardCornersSB` (``method="sb"``, sector-based, already sub-pixel);
2. the board model: the inner corners on the plane ``Z = 0`` of the board frame, row by row
   (x along the ``cols`` direction), spaced ``square_m``;
3. :func:`cv2.calibrateCameraExtended` (Zhang's method + Levenberg-Marquardt), which also gives
   the per-view RMS reprojection errors.

Pixel convention: OpenCV puts integer pixel coordinates at pixel *centres*, exactly as
:class:`~vismanip.camera.pinhole.PinholeCamera` does (see its module doc), so the ``cx, cy``
OpenCV returns go into the camera unchanged, with no half-pixel shift.

Expected failures (too few views with a detected board) come back as a
:class:`CalibrationResult` with ``success=False`` and a ``reason``; bad arguments raise.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..spatial import make_T
from .pinhole import PinholeCamera

__all__ = [
    "CalibrationFlags",
    "CalibrationResult",
    "CornerOptions",
    "board_object_points",
    "calibrate_chessboard",
    "calibrate_from_points",
    "chessboard_image",
    "find_chessboard_corners",
    "parse_board",
    "read_opencv_storage",
]

log = logging.getLogger(__name__)

_METHODS = ("classic", "sb")


@dataclass(frozen=True)
class CornerOptions:
    """How :func:`calibrate_chessboard` finds the corners (see :func:`find_chessboard_corners`).

    Attributes
    ----------
    method : ``"classic"`` (findChessboardCorners + cornerSubPix) or ``"sb"`` (sector-based).
    subpix_half_window_px : cornerSubPix half window (``winSize``), px; classic method only.
    """

    method: str = "classic"
    subpix_half_window_px: int = 11


@dataclass(frozen=True)
class CalibrationFlags:
    """The OpenCV calibration flags of the same names (``cv2.CALIB_*``): what the calibration
    keeps fixed.

    Attributes
    ----------
    fix_aspect_ratio : keep fx / fy = 1 (``CALIB_FIX_ASPECT_RATIO``; the flag OpenCV used for
        its ``left_intrinsics.yml``).
    zero_tangent_dist : p1 = p2 = 0 (``CALIB_ZERO_TANGENT_DIST``).
    fix_k3 : k3 = 0 (``CALIB_FIX_K3``).
    fix_principal_point : principal point at the image centre (``CALIB_FIX_PRINCIPAL_POINT``).

    Examples
    --------
    >>> CalibrationFlags(zero_tangent_dist=True, fix_k3=True).cv_flags() == cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    True
    """

    fix_aspect_ratio: bool = False
    zero_tangent_dist: bool = False
    fix_k3: bool = False
    fix_principal_point: bool = False

    def cv_flags(self) -> int:
        """The flags as the bit mask ``cv2.calibrateCamera`` takes."""
        flags = 0
        if self.fix_aspect_ratio:
            flags |= cv2.CALIB_FIX_ASPECT_RATIO
        if self.zero_tangent_dist:
            flags |= cv2.CALIB_ZERO_TANGENT_DIST
        if self.fix_k3:
            flags |= cv2.CALIB_FIX_K3
        if self.fix_principal_point:
            flags |= cv2.CALIB_FIX_PRINCIPAL_POINT
        return flags


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of a chessboard calibration.

    Attributes
    ----------
    success : True when a calibration was computed.
    reason : why it failed ("" on success).
    camera : calibrated intrinsics (fx, fy, cx, cy in px, pixel-centre convention; dist as
        (k1, k2, p1, p2, k3)); None on failure.
    rms_px : RMS reprojection error over all corners of all used views, px (what
        ``cv2.calibrateCamera`` returns; OpenCV's samples call it ``avg_reprojection_error``).
    per_view_errors_px : (n_views_used,) RMS reprojection error of each used view, px.
    image_size : (width, height), px.
    n_views_used : number of views whose board was found and used.
    used : indices (into the input sequence) of the used views, in order.
    rejected : indices of the views where the board was not found.
    T_cam_board : (n_views_used, 4, 4) pose of the board frame in each used view's camera
        frame (``p_cam = T_cam_board @ p_board``), m.
    image_points : per used view, the (N, 2) detected corners, px.
    """

    success: bool
    reason: str = ""
    camera: PinholeCamera | None = None
    rms_px: float = float("nan")
    per_view_errors_px: np.ndarray = field(default_factory=lambda: np.zeros(0))
    image_size: tuple[int, int] = (0, 0)
    n_views_used: int = 0
    used: tuple[int, ...] = ()
    rejected: tuple[int, ...] = ()
    T_cam_board: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    image_points: tuple[np.ndarray, ...] = ()

    def to_dict(self) -> dict:
        """JSON-serialisable summary (intrinsics, distortion, errors, views)."""
        cam = self.camera
        return {
            "success": self.success,
            "reason": self.reason,
            "image_width": self.image_size[0],
            "image_height": self.image_size[1],
            "fx": None if cam is None else cam.fx,
            "fy": None if cam is None else cam.fy,
            "cx": None if cam is None else cam.cx,
            "cy": None if cam is None else cam.cy,
            "dist_k1_k2_p1_p2_k3": None if cam is None else list(cam.dist),
            "rms_px": self.rms_px,
            "per_view_errors_px": [float(e) for e in self.per_view_errors_px],
            "n_views_used": self.n_views_used,
            "used": list(self.used),
            "rejected": list(self.rejected),
        }


def parse_board(text: str) -> tuple[int, int]:
    """Parse a board size ``"COLSxROWS"`` (inner corners, e.g. ``"9x6"``) into ``(cols, rows)``.

    Raises
    ------
    ValueError : when the text is not two integers >= 2 separated by ``x``.

    Examples
    --------
    >>> parse_board("9x6")
    (9, 6)
    >>> parse_board("9 by 6")
    Traceback (most recent call last):
        ...
    ValueError: board: expected COLSxROWS inner corners such as '9x6', got '9 by 6'
    """
    parts = str(text).lower().replace("×", "x").split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        cols, rows = int(parts[0]), int(parts[1])
    except ValueError:
        raise ValueError(
            f"board: expected COLSxROWS inner corners such as '9x6', got {text!r}"
        ) from None
    _check_board((cols, rows))
    return cols, rows


def _check_board(board: Sequence[int]) -> tuple[int, int]:
    try:
        cols, rows = (int(b) for b in board)
    except (TypeError, ValueError):
        raise ValueError(f"board: expected (cols, rows) inner corners, got {board!r}") from None
    if cols < 2 or rows < 2:
        raise ValueError(f"board: expected at least 2x2 inner corners, got {cols}x{rows}")
    return cols, rows


def board_object_points(board: tuple[int, int], square_m: float) -> np.ndarray:
    """Inner-corner positions of a chessboard in its own frame.

    Parameters
    ----------
    board : (cols, rows) inner corners.
    square_m : side of one square, m.

    Returns
    -------
    (cols * rows, 3) points in the board frame, m: ``(i * square_m, j * square_m, 0)`` for row
    ``j``, column ``i``, in OpenCV's corner order (row by row).

    Examples
    --------
    >>> board_object_points((3, 2), 0.025)
    array([[0.   , 0.   , 0.   ],
           [0.025, 0.   , 0.   ],
           [0.05 , 0.   , 0.   ],
           [0.   , 0.025, 0.   ],
           [0.025, 0.025, 0.   ],
           [0.05 , 0.025, 0.   ]])
    """
    cols, rows = _check_board(board)
    if not square_m > 0:
        raise ValueError(f"square_m: expected a square size > 0 (m), got {square_m!r}")
    jj, ii = np.mgrid[0:rows, 0:cols]
    return np.column_stack([ii.ravel(), jj.ravel(), np.zeros(cols * rows)]) * float(square_m)


def chessboard_image(board: tuple[int, int], square_px: int, margin_squares: float = 1.0) -> np.ndarray:
    """A printable chessboard with ``board = (cols, rows)`` inner corners (a texture).

    Parameters
    ----------
    board : (cols, rows) inner corners; the board has (cols + 1) x (rows + 1) squares, the
        top-left one black.
    square_px : side of a square, px.
    margin_squares : white margin around the squares, in squares (OpenCV's detector needs a
        white border).

    Returns
    -------
    (H, W) uint8 image, black 0 / white 255. The first inner corner (OpenCV's corner 0) is
    at pixel ``(m + square_px - 0.5, m + square_px - 0.5)`` with ``m = round(margin_squares *
    square_px)`` (pixel-centre convention), the others every ``square_px`` along +u (cols)
    and +v (rows).
    """
    cols, rows = _check_board(board)
    s = int(square_px)
    if s < 2:
        raise ValueError(f"square_px: expected an integer >= 2, got {square_px!r}")
    m = int(round(margin_squares * s))
    jj, ii = np.mgrid[0 : rows + 1, 0 : cols + 1]
    cells = np.where((ii + jj) % 2 == 0, 0, 255).astype(np.uint8)
    img = np.kron(cells, np.ones((s, s), np.uint8))
    return np.pad(img, m, constant_values=255)


def read_opencv_storage(path: str | Path, keys: Sequence[str]) -> dict[str, np.ndarray | float]:
    """The named entries of an OpenCV FileStorage file (the YAML or XML that OpenCV's calibration
    samples write): a matrix entry as an array, a number as a float.

    Raises
    ------
    ValueError
        When ``path`` is not a file OpenCV can read, or an entry of ``keys`` is missing (named).
    """
    p = Path(path)
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ) if p.is_file() else None
    except (cv2.error, SystemError):  # OpenCV raises on a file that is not FileStorage YAML/XML/JSON
        fs = None
    if fs is None or not fs.isOpened():
        raise ValueError(f"{p}: not a readable OpenCV FileStorage file")
    try:
        out: dict[str, np.ndarray | float] = {}
        for key in keys:
            node = fs.getNode(key)
            if node.empty():
                raise ValueError(f"{p}: has no entry {key!r}")
            out[key] = float(node.real()) if node.isReal() or node.isInt() else np.asarray(node.mat(), float)
        return out
    finally:
        fs.release()


def _to_gray(image: np.ndarray, index: int) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise TypeError(f"images[{index}]: expected a uint8 image, got dtype {img.dtype}")
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 3:
        # vismanip images are RGB (runtime.Frame.rgb); for a chessboard the channel order
        # hardly matters, but use the right one.
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    raise ValueError(f"images[{index}]: expected shape (H, W) or (H, W, 3), got {img.shape}")


def find_chessboard_corners(
    image: np.ndarray,
    board: tuple[int, int],
    method: str = "classic",
    subpix_half_window_px: int = 11,
) -> np.ndarray | None:
    """Find the inner corners of a chessboard in one image.

    Parameters
    ----------
    image : (H, W) grey or (H, W, 3) RGB uint8 image.
    board : (cols, rows) inner corners.
    method : ``"classic"`` (findChessboardCorners with ADAPTIVE_THRESH | NORMALIZE_IMAGE, then
        cornerSubPix with criteria (EPS+MAX_ITER, 30, 0.1), as OpenCV's calibration sample) or
        ``"sb"`` (findChessboardCornersSB with CALIB_CB_ACCURACY; sub-pixel by itself).
    subpix_half_window_px : cornerSubPix ``winSize``, i.e. the *half* side of the search
        window, px: 11 (a 23 x 23 window) is what OpenCV's sample passes as ``(11, 11)`` and
        what reproduces its ``left_intrinsics.yml``. Keep it below about half a square's
        side in the image (small rendered boards need less).

    Returns
    -------
    (cols * rows, 2) corner pixels (row by row, OpenCV's order), or None when the board is not
    found.

    Examples
    --------
    On a drawn board with 20 px squares and a one-square margin, the first inner corner is at
    (20 + 20 - 0.5) px in u and v (see :func:`chessboard_image`):

    >>> corners = find_chessboard_corners(chessboard_image((4, 3), 20), (4, 3))
    >>> corners.shape
    (12, 2)
    >>> np.round(corners[:2], 1)
    array([[39.5, 39.5],
           [59.5, 39.5]])
    >>> find_chessboard_corners(np.full((100, 100), 255, np.uint8), (4, 3)) is None
    True
    """
    cols, rows = _check_board(board)
    if method not in _METHODS:
        raise ValueError(f"method: expected one of {list(_METHODS)}, got {method!r}")
    gray = _to_gray(image, 0)
    if method == "sb":
        found, corners = cv2.findChessboardCornersSB(gray, (cols, rows), flags=cv2.CALIB_CB_ACCURACY)
        if not found:
            return None
        return corners.reshape(-1, 2).astype(float)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, (cols, rows), flags=flags)
    if not found:
        return None
    half = int(subpix_half_window_px)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1)
    corners = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
    return corners.reshape(-1, 2).astype(float)


def calibrate_from_points(
    object_points: Sequence[np.ndarray],
    image_points: Sequence[np.ndarray],
    image_size: tuple[int, int],
    *,
    flags: CalibrationFlags = CalibrationFlags(),
) -> CalibrationResult:
    """Calibrate from known 3-D/2-D correspondences (``cv2.calibrateCameraExtended``).

    Parameters
    ----------
    object_points : per view, (N, 3) points in the target frame, m (planar: Z = 0).
    image_points : per view, (N, 2) their pixels.
    image_size : (width, height), px.
    flags : what the calibration keeps fixed (OpenCV's flags; none by default).

    Returns
    -------
    CalibrationResult (``used``/``rejected`` index the given views; all are used).

    Examples
    --------
    Four exact views of a 6x4 board recover the camera that took them:

    >>> from vismanip.spatial import make_T, rotx, roty, transform_points
    >>> cam = PinholeCamera(640, 480, 500.0, 500.0, 320.0, 240.0)
    >>> board = board_object_points((6, 4), 0.03)
    >>> poses = [make_T(rotx(a) @ roty(b), [-0.08, -0.05, 0.5])
    ...          for a, b in [(0.3, 0.0), (-0.3, 0.2), (0.1, -0.4), (0.0, 0.3)]]
    >>> res = calibrate_from_points([board] * 4, [cam.project(transform_points(T, board)) for T in poses],
    ...                             (640, 480), flags=CalibrationFlags(zero_tangent_dist=True, fix_k3=True))
    >>> res.success, [round(float(x), 1) for x in (res.camera.fx, res.camera.fy, res.camera.cx, res.camera.cy)]
    (True, [500.0, 500.0, 320.0, 240.0])
    >>> calibrate_from_points([board] * 2, [cam.project(transform_points(T, board)) for T in poses[:2]], (640, 480)).reason
    'need at least 3 views with a detected board, got 2'
    """
    if len(object_points) != len(image_points):
        raise ValueError(
            f"object_points / image_points: expected the same number of views, got "
            f"{len(object_points)} and {len(image_points)}"
        )
    width, height = (int(s) for s in image_size)
    if width <= 0 or height <= 0:
        raise ValueError(f"image_size: expected (width, height) > 0 px, got {image_size!r}")
    n = len(object_points)
    if n < 3:
        return CalibrationResult(
            success=False,
            reason=f"need at least 3 views with a detected board, got {n}",
            image_size=(width, height),
            n_views_used=n,
        )
    obj = [np.asarray(o, dtype=np.float32).reshape(-1, 1, 3) for o in object_points]
    img = [np.asarray(p, dtype=np.float32).reshape(-1, 1, 2) for p in image_points]
    # The initial guess only matters with FIX_ASPECT_RATIO (fx/fy is taken from it): 1.
    K0 = np.eye(3)
    d0 = np.zeros(5)
    rms, K, dist, rvecs, tvecs, _, _, per_view = cv2.calibrateCameraExtended(
        obj, img, (width, height), K0, d0, flags=flags.cv_flags()
    )
    # Pixel-centre convention is shared with PinholeCamera: cx, cy are used as they are.
    camera = PinholeCamera.from_K(K, width, height, np.ravel(dist)[:5])
    T = np.stack([make_T(cv2.Rodrigues(r)[0], np.ravel(t)) for r, t in zip(rvecs, tvecs, strict=True)])
    log.info("calibrated %d views: fx=%.3f fy=%.3f cx=%.3f cy=%.3f rms=%.4f px",
             n, camera.fx, camera.fy, camera.cx, camera.cy, rms)
    return CalibrationResult(
        success=True,
        camera=camera,
        rms_px=float(rms),
        per_view_errors_px=np.ravel(per_view).astype(float),
        image_size=(width, height),
        n_views_used=n,
        used=tuple(range(n)),
        T_cam_board=T,
        image_points=tuple(np.asarray(p, dtype=float).reshape(-1, 2) for p in image_points),
    )


def calibrate_chessboard(
    images: Sequence[np.ndarray],
    board: tuple[int, int],
    square_m: float,
    *,
    corners: CornerOptions = CornerOptions(),
    flags: CalibrationFlags = CalibrationFlags(),
    min_views: int = 3,
) -> CalibrationResult:
    """Calibrate a camera from chessboard views (report 003, sec. II.1).

    Parameters
    ----------
    images : sequence of (H, W) grey or (H, W, 3) RGB uint8 images, all the same size.
    board : (cols, rows) inner corners (e.g. (9, 6) for a 10 x 7-square board).
    square_m : side of one square, m (sets the scale of the extrinsics only).
    corners : the corner detector's options (:class:`CornerOptions`).
    flags : what the calibration keeps fixed (:class:`CalibrationFlags`).
    min_views : fewest views with a detected board for a calibration (>= 3).

    Returns
    -------
    CalibrationResult. ``used`` and ``rejected`` index ``images``. ``success`` is False (with a
    reason) when fewer than ``min_views`` boards are found.
    """
    cols, rows = _check_board(board)
    if not square_m > 0:
        raise ValueError(f"square_m: expected a square size > 0 (m), got {square_m!r}")
    if min_views < 3:
        raise ValueError(f"min_views: expected >= 3, got {min_views!r}")
    images = list(images)
    if not images:
        raise ValueError("images: expected at least one image, got none")
    grays = [_to_gray(im, i) for i, im in enumerate(images)]
    h, w = grays[0].shape
    for i, g in enumerate(grays):
        if g.shape != (h, w):
            raise ValueError(f"images[{i}]: expected size {w}x{h} px like images[0], got {g.shape[1]}x{g.shape[0]}")
    model = board_object_points((cols, rows), square_m)
    used, rejected, pts = [], [], []
    for i, g in enumerate(grays):
        c = find_chessboard_corners(g, (cols, rows), method=corners.method, subpix_half_window_px=corners.subpix_half_window_px)
        if c is None:
            log.info("view %d: no %dx%d chessboard found", i, cols, rows)
            rejected.append(i)
        else:
            used.append(i)
            pts.append(c)
    if len(used) < min_views:
        return CalibrationResult(
            success=False,
            reason=f"board {cols}x{rows} found in {len(used)} of {len(images)} views, need at least {min_views}",
            image_size=(w, h),
            n_views_used=len(used),
            used=tuple(used),
            rejected=tuple(rejected),
        )
    res = calibrate_from_points([model] * len(pts), pts, (w, h), flags=flags)
    return CalibrationResult(
        success=res.success,
        reason=res.reason,
        camera=res.camera,
        rms_px=res.rms_px,
        per_view_errors_px=res.per_view_errors_px,
        image_size=res.image_size,
        n_views_used=len(used),
        used=tuple(used),
        rejected=tuple(rejected),
        T_cam_board=res.T_cam_board,
        image_points=res.image_points,
    )
