"""Cylindrical panorama stitched from pinhole views around a vertical axis (Dune et al., the SAM
robot, papers/001, Sec. II.A).

The paper's omnidirectional sensor is a catadioptric camera on the MANUS arm's first joint whose
image is unwrapped into a panoramic view (its Fig. 4). The lab has no mirror: it renders N
pinhole views that share one optical centre, yawed by ``2 pi / N`` about the vertical axis, with
the same intrinsics and overlapping fields of view, and stitches them into a cylindrical
panorama here. The skill then only sees the panorama, as the paper's user did.

Frames
------
``pano``: the rig frame at the common optical centre, ``z`` up (the vertical axis, the arm's
first-joint axis when the rig sits on it), ``x`` at azimuth 0. Azimuth ``phi`` is measured
counter-clockwise about ``z`` from ``x`` (right-handed), elevation ``el`` upward from the
horizontal plane, both rad. View ``i`` is a pinhole camera whose optical axis points
horizontally at azimuth ``yaw_i = yaw0 + i 2 pi / N``; its optical frame ``cam`` (x right,
y down, z forward) has ``R_pano_cam = [right | down | forward]`` with ``forward = (cos yaw,
sin yaw, 0)``, ``down = (0, 0, -1)`` and ``right = down x forward = (sin yaw, -cos yaw, 0)``
(:func:`view_rotation`). ``T_pano_cam`` has no translation: the views share the centre.

The panorama model (:class:`PanoramaModel`)
-------------------------------------------
The inside of a vertical cylinder of radius ``f_cyl`` (px) unrolled, seen from its axis:

- columns: ``phi(u) = phi0 - (2 pi / x_M) u`` -- column 0 (its centre) at azimuth ``phi0``;
  the azimuth *decreases* to the right, as a person turning right sees it (the image is not
  mirrored). ``x_M`` is the panorama width, px, so one column spans ``2 pi / x_M`` rad
  (the "direct mapping between an image x-coordinate and the first joint angle" of Sec. II.A).
- rows: ``v = v0 - f_cyl tan(el)`` (``v`` grows downward and ``el`` upward; with the
  elevation measured downward this is the usual ``v = f_cyl tan(el) + v0``). The cylinder
  keeps vertical lines vertical and the horizon straight.

The stitch (:class:`PanoramaStitcher`)
--------------------------------------
For each panorama pixel ``(u, v)``: its ray ``d_pano = (cos phi, sin phi, tan el)``; the view
whose optical axis is nearest in azimuth, ``i = round((phi - yaw0) / (2 pi / N)) mod N``; that
view's pixel ``K R_cam_pano d_pano`` (perspective division). The per-view lookup tables are
computed once (:meth:`PanoramaStitcher.remap_tables`, ``cv2.remap`` maps, -1 where a panorama
pixel does not take that view) and each stitch is N ``cv2.remap`` calls. With ``blend=True``
the pixels in the overlap of two views take both, weighted by a linear feather on the angular
distance to each view's edge, which hides the exposure and vignetting seams of real cameras
(the lab's cameras are identical, so the nearest view alone is seamless there too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..config import check_positive
from ..errors import ConfigError
from .pinhole import PinholeCamera

__all__ = ["PanoramaModel", "PanoramaStitcher", "view_rotation", "wrap_angle"]

TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi), rad.

    >>> round(float(wrap_angle(3.5 * np.pi)), 6)
    -1.570796
    """
    return (np.asarray(a, dtype=float) + math.pi) % TWO_PI - math.pi


def view_rotation(yaw: float) -> np.ndarray:
    """``R_pano_cam`` (3, 3) of a horizontal pinhole view looking at azimuth ``yaw`` (rad).

    Columns: the view's x (right), y (down) and z (forward) axes in ``pano`` (z up).

    >>> np.round(view_rotation(0.0), 3)
    array([[ 0.,  0.,  1.],
           [-1.,  0.,  0.],
           [ 0., -1.,  0.]])
    """
    c, s = math.cos(yaw), math.sin(yaw)
    forward = np.array([c, s, 0.0])
    down = np.array([0.0, 0.0, -1.0])
    right = np.cross(down, forward)  # (s, -c, 0): x right = y_down x z_forward
    return np.column_stack([right, down, forward])


@dataclass(frozen=True)
class PanoramaModel:
    """A cylindrical panorama (Sec. II.A's panoramic view).

    Parameters
    ----------
    width : x_M, the panorama width, px (one full turn).
    height : px.
    f_cyl : the cylinder's radius, px (rows: ``v = v0 - f_cyl tan(el)``). ``width / (2 pi)``
        gives square pixels at the horizon.
    v0 : the horizon's row, px.
    phi0 : azimuth of column 0 in ``pano``, rad.
    """

    width: int
    height: int
    f_cyl: float
    v0: float
    phi0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v <= 0:
                raise ConfigError(f"PanoramaModel.{name}: expected a positive integer (px), got {v!r}")
        check_positive("PanoramaModel.f_cyl", self.f_cyl)
        if not math.isfinite(self.v0) or not math.isfinite(self.phi0):
            raise ConfigError(f"PanoramaModel.v0, phi0: expected finite values, got {self.v0!r}, {self.phi0!r}")

    @classmethod
    def from_vfov(cls, width: int, height: int, vfov_deg: float, phi0: float = 0.0) -> PanoramaModel:
        """A panorama whose rows span ``vfov_deg`` symmetrically about the horizon.

        >>> m = PanoramaModel.from_vfov(1024, 256, 60.0)
        >>> round(m.f_cyl, 2), m.v0, round(float(np.degrees(m.row_to_elevation(-0.5))), 3)
        (221.7, 127.5, 30.0)
        """
        if not 0.0 < vfov_deg < 180.0:
            raise ConfigError(f"vfov_deg: expected a value in (0, 180) degrees, got {vfov_deg!r}")
        f = (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
        return cls(int(width), int(height), f, (height - 1) / 2.0, phi0)

    @classmethod
    def for_views(cls, camera: PinholeCamera, n_views: int, yaw0: float = 0.0, width: int | None = None) -> PanoramaModel:
        """The largest panorama that N views of ``camera`` cover without holes.

        Width: ``round(2 pi fx)`` (the views' horizontal resolution at their centre) unless
        given; ``f_cyl = width / (2 pi)``. Height: the elevation the views still reach at a
        sector's edge (azimuth offset ``pi / N``, where ``tan(el) = cos(pi / N) (y / z)``).
        Column 0 is at ``yaw0``.
        """
        n = _check_n_views(n_views)
        w = round(TWO_PI * camera.fx) if width is None else int(width)
        f = w / TWO_PI
        # rows the views reach: y/z in [(-0.5 - cy)/fy, (H - 0.5 - cy)/fy]; keep the smaller half
        half = min(camera.cy + 0.5, camera.height - 0.5 - camera.cy) / camera.fy
        tan_el = math.cos(math.pi / n) * half
        h = 2 * math.floor(f * tan_el)
        return cls(w, max(h, 1), f, (h - 1) / 2.0, float(yaw0))

    # ------------------------------------------------------------------ mappings
    @property
    def rad_per_px(self) -> float:
        """d(azimuth)/d(column), rad/px: ``-2 pi / x_M`` (the azimuth decreases to the right)."""
        return -TWO_PI / self.width

    def column_to_azimuth(self, u):
        """Azimuth (rad, wrapped to [-pi, pi)) of column(s) ``u`` (px): ``phi0 - 2 pi u / x_M``."""
        return wrap_angle(self.phi0 + self.rad_per_px * np.asarray(u, dtype=float))

    def azimuth_to_column(self, phi):
        """Column(s) in [0, x_M) (px) of azimuth(s) ``phi`` (rad).

        >>> m = PanoramaModel(360, 100, 50.0, 49.5)
        >>> float(m.azimuth_to_column(np.radians(-90.0))), float(m.column_to_azimuth(90.0))
        (90.0, -1.5707963267948966)
        """
        c = ((np.asarray(phi, dtype=float) - self.phi0) / self.rad_per_px) % self.width
        return np.where(c >= self.width, c - self.width, c)  # -1e-17 % W rounds to W

    def row_to_elevation(self, v):
        """Elevation(s) (rad, up positive) of row(s) ``v`` (px): ``arctan((v0 - v) / f_cyl)``."""
        return np.arctan((self.v0 - np.asarray(v, dtype=float)) / self.f_cyl)

    def elevation_to_row(self, el):
        """Row(s) (px) of elevation(s) ``el`` (rad): ``v0 - f_cyl tan(el)``."""
        return self.v0 - self.f_cyl * np.tan(np.asarray(el, dtype=float))

    def pixel_to_ray(self, uv: np.ndarray) -> np.ndarray:
        """Unit ray directions (N, 3) in ``pano`` of panorama pixels ``uv`` (N, 2) or (2,)."""
        uv = np.asarray(uv, dtype=float)
        single = uv.ndim == 1
        uv = np.atleast_2d(uv)
        if uv.shape[1] != 2:
            raise ValueError(f"uv: expected panorama pixels of shape (N, 2), got {uv.shape}")
        phi = self.column_to_azimuth(uv[:, 0])
        d = np.column_stack([np.cos(phi), np.sin(phi), (self.v0 - uv[:, 1]) / self.f_cyl])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d[0] if single else d

    def project(self, p_pano: np.ndarray) -> np.ndarray:
        """Panorama pixels (N, 2) of points (N, 3) in ``pano`` (m); NaN on the vertical axis.

        >>> m = PanoramaModel(360, 100, 50.0, 49.5)
        >>> np.round(m.project([0.0, -2.0, 1.0]), 3)
        array([90. , 24.5])
        """
        p = np.asarray(p_pano, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[1] != 3:
            raise ValueError(f"p_pano: expected points of shape (N, 3), got {p.shape}")
        r = np.hypot(p[:, 0], p[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            v = self.v0 - self.f_cyl * p[:, 2] / r
        u = self.azimuth_to_column(np.arctan2(p[:, 1], p[:, 0]))
        uv = np.column_stack([u, v])
        uv[r <= 1e-12] = np.nan
        return uv[0] if single else uv


class PanoramaStitcher:
    """Lookup tables that stitch N pinhole views into a :class:`PanoramaModel` (module doc).

    Parameters
    ----------
    model : the panorama.
    camera : the intrinsics shared by the views (distortion allowed: the tables go through
        :meth:`PinholeCamera.xy_to_uv`).
    n_views : N >= 2; view ``i`` looks at azimuth ``yaw0 + i 2 pi / N`` (:meth:`T_pano_view`).
    yaw0 : azimuth of view 0 in ``pano``, rad.
    blend : feather the overlaps (both views, linear weights on the angular distance to each
        view's edge) instead of taking the nearest view only.

    Raises ValueError when the views do not overlap (horizontal half field of view <= pi / N).

    Examples
    --------
    >>> cam = PinholeCamera.from_fovy(160, 120, 60.0)
    >>> st = PanoramaStitcher(PanoramaModel.for_views(cam, 6), cam, 6)
    >>> st.model.width, st.model.height, round(float(st.valid.mean()), 3)
    (653, 102, 1.0)
    >>> views = [np.full((120, 160), 40 * i, np.uint8) for i in range(6)]
    >>> pano = st.stitch(views)
    >>> int(pano[51, 0]), int(pano[51, int(st.model.azimuth_to_column(np.pi / 3))])
    (0, 40)
    """

    def __init__(self, model: PanoramaModel, camera: PinholeCamera, n_views: int, yaw0: float = 0.0,
                 blend: bool = False) -> None:
        self.model, self.camera, self.n_views = model, camera, _check_n_views(n_views)
        self.yaw0, self.blend = float(yaw0), bool(blend)
        half_hfov = math.atan(min(camera.cx + 0.5, camera.width - 0.5 - camera.cx) / camera.fx)
        if half_hfov <= math.pi / self.n_views:
            raise ValueError(
                f"n_views: {self.n_views} views of half field of view {math.degrees(half_hfov):.1f} deg do not "
                f"overlap (expected > 180 / N = {180.0 / self.n_views:.1f} deg); use more views or a wider lens")
        self.half_hfov = half_hfov
        self._build()

    @property
    def view_yaws(self) -> np.ndarray:
        """(N,) azimuth of each view's optical axis in ``pano``, rad."""
        return self.yaw0 + TWO_PI * np.arange(self.n_views) / self.n_views

    def T_pano_view(self, i: int) -> np.ndarray:
        """``T_pano_cam`` (4, 4) of view ``i`` (no translation: one optical centre)."""
        T = np.eye(4)
        T[:3, :3] = view_rotation(float(self.view_yaws[int(i)]))
        return T

    def _build(self) -> None:
        m, cam = self.model, self.camera
        uu, vv = np.meshgrid(np.arange(m.width, dtype=float), np.arange(m.height, dtype=float))
        phi = m.column_to_azimuth(uu)
        d = np.stack([np.cos(phi), np.sin(phi), (m.v0 - vv) / m.f_cyl], axis=-1).reshape(-1, 3)
        step = TWO_PI / self.n_views
        nearest = np.rint(wrap_angle(phi - self.yaw0) / step).astype(int) % self.n_views
        maps, weights = [], []
        for i, yaw in enumerate(self.view_yaws):
            p = d @ view_rotation(float(yaw))  # rows: R_cam_pano d = (R_pano_cam^T d)
            with np.errstate(divide="ignore", invalid="ignore"):
                xy = p[:, :2] / p[:, 2:3]
            uv = cam.xy_to_uv(np.where(p[:, 2:3] > 1e-9, xy, 0.0))
            inside = (p[:, 2] > 1e-9) & (uv[:, 0] >= 0) & (uv[:, 0] <= cam.width - 1) \
                & (uv[:, 1] >= 0) & (uv[:, 1] <= cam.height - 1)
            inside = inside.reshape(m.height, m.width)
            if self.blend:
                w = np.clip(self.half_hfov - np.abs(wrap_angle(phi - yaw)), 0.0, None) * inside
            else:
                w = ((nearest == i) & inside).astype(float)
            mx = np.where(w > 0, uv[:, 0].reshape(m.height, m.width), -1.0).astype(np.float32)
            my = np.where(w > 0, uv[:, 1].reshape(m.height, m.width), -1.0).astype(np.float32)
            maps.append((mx, my))
            weights.append(w)
        total = np.sum(weights, axis=0)
        self.valid = total > 0
        self._maps = maps
        self._weights = [np.where(self.valid, w / np.where(self.valid, total, 1.0), 0.0).astype(np.float32)
                         for w in weights]
        # each view fills a band of columns only: remap those (a view's band may wrap past column 0)
        self._bands = []
        for (mx, my), w in zip(maps, self._weights):
            cols = np.flatnonzero(w.any(axis=0))
            self._bands.append((cols, np.ascontiguousarray(mx[:, cols]), np.ascontiguousarray(my[:, cols]),
                                np.ascontiguousarray(w[:, cols])))

    def remap_tables(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per view ``(map_x, map_y, weight)``, each (H, W) float32 over the panorama: the view's
        pixel for each panorama pixel (``cv2.remap``'s maps; -1 where the view is not used) and
        its blend weight (0 or 1 without blending; the weights of a pixel sum to 1)."""
        return [(mx, my, w) for (mx, my), w in zip(self._maps, self._weights)]

    def stitch(self, images) -> np.ndarray:
        """The panorama (H, W) or (H, W, C) of N views (each the camera's size, uint8 or float),
        in view order; 0 where no view sees (``valid`` is False)."""
        if len(images) != self.n_views:
            raise ValueError(f"images: expected {self.n_views} views, got {len(images)}")
        first = np.asarray(images[0])
        out = np.zeros((self.model.height, self.model.width) + first.shape[2:], np.float32)
        for k, (img, (cols, mx, my, w)) in enumerate(zip(images, self._bands)):
            img = np.asarray(img)
            if img.shape[:2] != (self.camera.height, self.camera.width) or img.shape[2:] != first.shape[2:]:
                raise ValueError(f"images[{k}]: expected shape ({self.camera.height}, {self.camera.width}"
                                 f"{''.join(', ' + str(c) for c in first.shape[2:])}), got {img.shape}")
            if len(cols) == 0:
                continue
            warped = cv2.remap(img, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            ww = w if warped.ndim == 2 else w[:, :, None]
            out[:, cols] += warped.astype(np.float32) * ww
        if first.dtype == np.uint8:
            return np.clip(np.rint(out), 0, 255).astype(np.uint8)
        return out


def _check_n_views(n_views) -> int:
    if not isinstance(n_views, (int, np.integer)) or n_views < 2:
        raise ValueError(f"n_views: expected an integer >= 2, got {n_views!r}")
    return int(n_views)
