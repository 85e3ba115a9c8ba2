"""The omnidirectional camera on the arm's first joint (Dune et al., papers/001, Sec. II.A).

The paper's SAM robot carries a catadioptric camera on the MANUS arm's shoulder and unwraps its
image into a panoramic view (its Fig. 4); the person clicks in that panorama and the first
joint turns toward the clicked column (eqs. 1-2). The lab has no mirror. How the panorama is
made here:

1. The rig. A camera configured with ``kind = "panorama"`` and ``mount = "link1"``
   (:class:`~vismanip.sim.config.CameraConfig`) is a rig frame ``pano`` on the first link body
   (it turns with joint 1), placed by ``position_m`` / ``rpy_deg`` in the link1 frame, z up (the
   default rig puts its z along the joint-1 axis). On it, :func:`add_rig_views` adds N MuJoCo
   cameras ``<name>_view<i>`` that share the rig's optical centre, each a pinhole view of
   ``width`` x ``height`` px and ``fovy_deg``, looking horizontally at azimuth
   ``i 2 pi / N`` (:meth:`vismanip.camera.panorama.PanoramaStitcher.T_pano_view`). Neighbouring
   views overlap (the stitcher checks it).
2. The stitch. At each capture the N views are rendered at the same physics step and stitched
   into the cylindrical panorama :meth:`PanoramaModel.for_views` (the largest panorama the views
   cover without holes: width ``round(2 pi fx)``, the cylinder radius ``width / 2 pi``) by
   :class:`vismanip.camera.panorama.PanoramaStitcher`: per panorama pixel, the view nearest in
   azimuth, bilinear lookup through precomputed ``cv2.remap`` tables.
3. Delivery. The panorama is one :class:`~vismanip.runtime.Frame` (``camera_name`` = the
   configured name) with the lab's pixel noise (added to the stitched image, as a real camera's
   sensor noise would be after unwrapping), drops and latency, at ``rate_hz`` (1-2 Hz is enough
   for a click). ``Frame.camera`` carries the panorama's size only (fx = fy = the cylinder
   radius, cy = the horizon row); the mapping is ``CameraInfo.panorama`` (the
   :class:`~vismanip.camera.panorama.PanoramaModel`) and the rig's pose in the link1 frame is
   ``CameraInfo.T_link1_cam``, as a calibration would give them. ``Frame.T_world_cam`` is None
   (the rig moves with joint 1; the skill uses forward kinematics of link 1).
4. The person. :meth:`PanoramaCamera.segmentation` stitches the N views' segmentation renders
   with the same tables, nearest neighbour, so the simulated user
   (:class:`vismanip.sim.user.SimulatedUser`) clicks on what the panorama shows.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ..camera.panorama import PanoramaModel, PanoramaStitcher
from ..camera.pinhole import PinholeCamera
from ..runtime import CameraInfo
from .camera import SimCamera, intrinsics_of
from .config import CameraConfig

__all__ = ["PanoramaCamera", "add_rig_views", "rig_stitcher", "view_config", "view_name"]


def view_name(name: str, i: int) -> str:
    """MuJoCo name of view ``i`` of the rig ``name``.

    >>> view_name("panorama", 2)
    'panorama_view2'
    """
    return f"{name}_view{int(i)}"


def view_config(cfg: CameraConfig, i: int) -> CameraConfig:
    """The pinhole configuration of view ``i`` of a panorama rig (its size and intrinsics)."""
    return dataclasses.replace(cfg, name=view_name(cfg.name, i), kind="pinhole", mount="hand")


def rig_stitcher(cfg: CameraConfig) -> PanoramaStitcher:
    """The stitcher of a panorama rig: N views of the configured intrinsics, view 0 at azimuth 0
    (along the rig frame's x), the largest hole-free cylindrical panorama.

    >>> st = rig_stitcher(CameraConfig(name="p", kind="panorama", mount="link1", width=160, height=120,
    ...                                fovy_deg=90.0, n_views=6))
    >>> st.model.width, st.model.height, bool(st.valid.all())
    (377, 102, True)
    """
    view = intrinsics_of(view_config(cfg, 0))
    return PanoramaStitcher(PanoramaModel.for_views(view, cfg.n_views), view, cfg.n_views)


def add_rig_views(link1, cfg: CameraConfig, T_link1_pano: np.ndarray, add_camera) -> None:
    """Add the rig's N MuJoCo cameras to the link1 body (``add_camera(body, cfg, T_body_cam)``
    is the scene's pinhole-camera builder; ``T_link1_pano`` (4, 4) places the rig)."""
    if link1 is None:
        raise ValueError(f"cameras[{cfg.name}]: mount = 'link1' needs an arm with a first link")
    st = rig_stitcher(cfg)
    for i in range(cfg.n_views):
        add_camera(link1, view_config(cfg, i), T_link1_pano @ st.T_pano_view(i))


class PanoramaCamera(SimCamera):
    """The panoramic camera on link 1 (module doc): a :class:`SimCamera` whose image is the
    stitch of its rig's N views.

    Parameters
    ----------
    cfg : the rig's configuration (``kind = "panorama"``).
    dt : physics step, s.
    T_link1_pano : (4, 4) the rig frame in the link1 frame.
    link1_body : name of the first link's MuJoCo body.
    """

    def __init__(self, cfg: CameraConfig, dt: float, T_link1_pano: np.ndarray, link1_body: str) -> None:
        super().__init__(cfg, dt)
        self.stitcher = rig_stitcher(cfg)
        self.model = self.stitcher.model
        self.T_link1_pano = np.asarray(T_link1_pano, dtype=float)
        self.link1_body = link1_body
        self.view_names = [view_name(cfg.name, i) for i in range(cfg.n_views)]
        m = self.model
        # what Frame.camera carries: the panorama's size (the mapping is CameraInfo.panorama)
        self.intrinsics = PinholeCamera(width=m.width, height=m.height, fx=m.f_cyl, fy=m.f_cyl,
                                        cx=(m.width - 1) / 2.0, cy=m.v0)
        self._seg_index: list[tuple[np.ndarray, np.ndarray]] | None = None

    def info(self) -> CameraInfo:
        return CameraInfo(name=self.cfg.name, mount="link1", camera=self.intrinsics, rate_hz=self.cfg.rate_hz,
                          panorama=self.model, T_link1_cam=self.T_link1_pano.copy())

    def _render(self, data, renderer, depth: bool) -> tuple[np.ndarray, None]:
        c = self.cfg
        views = [renderer.render(data, n, c.width, c.height)[0] for n in self.view_names]
        return self.stitcher.stitch(views), None

    def _pose_now(self, data) -> np.ndarray:
        """``T_world_pano`` now (the rig frame, z up)."""
        bid = mujoco.mj_name2id(data.model, mujoco.mjtObj.mjOBJ_BODY, self.link1_body)
        T = np.eye(4)
        T[:3, :3] = data.xmat[bid].reshape(3, 3)
        T[:3, 3] = data.xpos[bid]
        return T @ self.T_link1_pano

    def _nearest_tables(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per view: the flat panorama indices it fills and the flat view pixels they take
        (nearest neighbour of the stitch's tables)."""
        if self._seg_index is None:
            W = self.cfg.width
            out = []
            for mx, my, w in self.stitcher.remap_tables():
                sel = np.flatnonzero(w.ravel() > 0.5)
                src = np.rint(my.ravel()[sel]).astype(np.int64) * W + np.rint(mx.ravel()[sel]).astype(np.int64)
                out.append((sel, src))
            self._seg_index = out
        return self._seg_index

    def segmentation(self, world) -> np.ndarray:
        """(H, W) body ids seen at each panorama pixel now (-1: nothing), for the simulated
        user; the views' segmentation renders stitched nearest-neighbour (module doc, 4)."""
        m, c = self.model, self.cfg
        out = np.full(m.width * m.height, -1, np.int32)
        for name, (sel, src) in zip(self.view_names, self._nearest_tables()):
            seg = world.renderer.render_segmentation(world.data, name, c.width, c.height)
            out[sel] = seg.ravel()[src]
        return out.reshape(m.height, m.width)
