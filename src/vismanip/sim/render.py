"""Offscreen rendering of the lab's cameras (one OpenGL context per world).

One ``mjr_render`` + ``mjr_readPixels`` pass gives RGB and depth together. Fast settings (no
shadows, reflections or anti-aliasing) are the default. Headless: ``MUJOCO_GL=egl``
is set before MuJoCo is imported (``vismanip.sim.__init__``) unless the user set it.

With the fast settings, geoms and sites whose bounding sphere lies wholly outside the camera's
view frustum are left out of the scene (frustum culling, which MuJoCo does not do): with no
shadows or reflections such a geom cannot colour a pixel, so the image is the same bit for bit
(tests/sim/test_render_speed.py), and a software rasteriser (Mesa's llvmpipe) no longer
transforms the triangles of an arm behind the camera (64 x 32 slices per capsule here).
"""

from __future__ import annotations

import math

import os

import mujoco
import numpy as np

__all__ = ["Renderer"]


def _gl_context(width: int, height: int):
    """An offscreen OpenGL context. MuJoCo picks its backend when it is imported; if that was
    before ``MUJOCO_GL`` was set (a script that imports mujoco first) and there is no display,
    it picked GLFW, which cannot work headless: fall back to EGL then."""
    if os.environ.get("MUJOCO_GL") is None or (mujoco.GLContext.__module__.startswith("mujoco.glfw") and not os.environ.get("DISPLAY")):
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        from mujoco.egl import GLContext

        return GLContext(width, height)
    return mujoco.GLContext(width, height)


class Renderer:
    """Renders any camera of a model into numpy arrays.

    Parameters
    ----------
    model : the compiled model (its ``vis.global_.offwidth/offheight`` bound the image size).
    fast : turn off shadows, reflections and haze (anti-aliasing is off in the model: offsamples 0).
    """

    def __init__(self, model: mujoco.MjModel, fast: bool = True) -> None:
        self.model = model
        self.width = int(model.vis.global_.offwidth)
        self.height = int(model.vis.global_.offheight)
        self._gl = _gl_context(self.width, self.height)
        self._gl.make_current()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZERONEAR
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.fast = fast
        extent = float(model.stat.extent)
        self._near = float(model.vis.map.znear) * extent
        self._far = float(model.vis.map.zfar) * extent
        self._buffers: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.cull = fast  # frustum culling (module doc); only without shadows and reflections
        # a group the renderer's options hide (MuJoCo shows groups 0-2 by default): culled
        # geoms and sites are moved there for the scene update, then moved back
        self._hidden_group = int(np.flatnonzero(np.asarray(self._opt.geomgroup) == 0)[0])
        self._hidden_site_group = int(np.flatnonzero(np.asarray(self._opt.sitegroup) == 0)[0])
        self._geom_cullable = np.flatnonzero(
            (model.geom_rbound > 0)
            & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
            & (model.geom_type != mujoco.mjtGeom.mjGEOM_HFIELD)
        )
        # a site's bounding radius: the sum of its sizes bounds every site shape's
        self._site_radius = np.sum(np.abs(model.site_size), axis=1) if model.nsite else np.zeros(0)

    def _camera_id(self, camera: str | int) -> int:
        if isinstance(camera, str):
            cid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cid < 0:
                raise ValueError(f"Renderer: no camera named {camera!r} in the model")
            return cid
        return int(camera)

    def render(
        self, data: mujoco.MjData, camera: str | int, width: int, height: int, depth: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Render ``camera`` at the state in ``data``.

        Returns
        -------
        rgb : (height, width, 3) uint8, top row first.
        depth : (height, width) float32 distance along the optical axis, m (or None).
        """
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self._camera_id(camera)
        return self._render_current_camera(data, width, height, depth)

    def render_look_at(self, data: mujoco.MjData, eye_m: np.ndarray, target_m: np.ndarray, width: int, height: int) -> np.ndarray:
        """RGB (height, width, 3) of a free camera at ``eye_m`` looking at ``target_m`` (world, m),
        with the model's vertical field of view: a view placed after the fact (a video's close-up
        of where the episode ended)."""
        eye, target = np.asarray(eye_m, float), np.asarray(target_m, float)
        f = target - eye
        dist = float(np.linalg.norm(f))
        if not dist > 0:
            raise ValueError(f"Renderer.render_look_at: eye {eye.tolist()} and target {target.tolist()} coincide")
        # MuJoCo's free camera sits at lookat - distance * (cos el cos az, cos el sin az, sin el)
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._cam.lookat[:] = target
        self._cam.distance = dist
        self._cam.azimuth = math.degrees(math.atan2(f[1], f[0]))
        self._cam.elevation = math.degrees(math.asin(f[2] / dist))
        try:
            return self._render_current_camera(data, width, height, False)[0]
        finally:
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED

    def _render_current_camera(self, data: mujoco.MjData, width: int, height: int, depth: bool):
        if width > self.width or height > self.height:
            raise ValueError(f"Renderer: {width}x{height} exceeds the offscreen buffer {self.width}x{self.height}")
        self._gl.make_current()
        # after mj_step the body poses (xpos, cam_xpos) are still those of the step's start:
        # bring them to the current qpos so the image shows the state at data.time
        mujoco.mj_kinematics(self.model, data)
        mujoco.mjv_updateScene(
            self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene
        )
        if self.cull and self.fast:
            self._update_culled(data, width / height)
        if self.fast:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scene, self._con)
        key = (width, height)
        if key not in self._buffers:
            self._buffers[key] = (np.empty((height, width, 3), np.uint8), np.empty((height, width), np.float32))
        rgb_buf, depth_buf = self._buffers[key]
        mujoco.mjr_readPixels(rgb_buf, depth_buf if depth else None, rect, self._con)
        rgb = np.flipud(rgb_buf).copy()
        if not depth:
            return rgb, None
        # mjDEPTH_ZERONEAR: d = 1 - n (f - z) / (z (f - n))  =>  z = n f / ((1 - d)(f - n) + n)
        d = np.flipud(depth_buf).astype(np.float64)
        n, f = self._near, self._far
        z = n * f / ((1.0 - d) * (f - n) + n)
        return rgb, z.astype(np.float32)

    def _outside(self, centres: np.ndarray, radii: np.ndarray, aspect: float) -> np.ndarray:
        """Which bounding spheres (centres (N, 3) world, m; radii (N,) m) lie wholly outside the
        view frustum of the scene's camera (just updated), with a 10 % margin on its angles."""
        cam = self._scene.camera[0]
        pos, fwd, up = np.asarray(cam.pos, float), np.asarray(cam.forward, float), np.asarray(cam.up, float)
        right = np.cross(fwd, up)
        n = float(cam.frustum_near)
        half_w = float(cam.frustum_width) or 0.5 * aspect * (float(cam.frustum_top) - float(cam.frustum_bottom))
        # the side planes through the eye, as tangents of their angles at the near plane
        lo_x, hi_x = (float(cam.frustum_center) - half_w) / n, (float(cam.frustum_center) + half_w) / n
        lo_y, hi_y = float(cam.frustum_bottom) / n, float(cam.frustum_top) / n
        mx, my = 0.1 * (hi_x - lo_x), 0.1 * (hi_y - lo_y)
        lo_x, hi_x, lo_y, hi_y = lo_x - mx, hi_x + mx, lo_y - my, hi_y + my
        d = centres - pos
        x, y, z = d @ right, d @ up, d @ fwd
        out = z < n - radii
        out |= z > float(cam.frustum_far) + radii
        # signed distance to each plane: (x - t z) / sqrt(1 + t^2), inward positive
        out |= (x - lo_x * z) / np.sqrt(1.0 + lo_x * lo_x) < -radii
        out |= (hi_x * z - x) / np.sqrt(1.0 + hi_x * hi_x) < -radii
        out |= (y - lo_y * z) / np.sqrt(1.0 + lo_y * lo_y) < -radii
        out |= (hi_y * z - y) / np.sqrt(1.0 + hi_y * hi_y) < -radii
        return out

    def _update_culled(self, data: mujoco.MjData, aspect: float) -> None:
        """Update the scene again without the geoms and sites outside the view (module doc)."""
        cam = self._scene.camera[0]
        if cam.orthographic or np.any(np.asarray(cam.distortion) != 0):
            return
        m = self.model
        gi = self._geom_cullable
        g_out = gi[self._outside(data.geom_xpos[gi], m.geom_rbound[gi], aspect)]
        s_out = np.flatnonzero(self._outside(data.site_xpos, self._site_radius, aspect)) if m.nsite else g_out[:0]
        if len(g_out) == 0 and len(s_out) == 0:
            return
        g_keep, s_keep = m.geom_group[g_out].copy(), m.site_group[s_out].copy()
        m.geom_group[g_out] = self._hidden_group
        m.site_group[s_out] = self._hidden_site_group
        try:
            mujoco.mjv_updateScene(m, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        finally:
            m.geom_group[g_out] = g_keep
            m.site_group[s_out] = s_keep

    def render_segmentation(self, data: mujoco.MjData, camera: str | int, width: int, height: int) -> np.ndarray:
        """The body seen at each pixel of ``camera``: (height, width) int32 body ids, -1 where
        no geom is seen. (The simulated user's click uses it; skills never see it.)"""
        self._gl.make_current()
        mujoco.mj_kinematics(self.model, data)
        self._cam.fixedcamid = self._camera_id(camera)
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        rect = mujoco.MjrRect(0, 0, width, height)
        try:
            mujoco.mjr_render(rect, self._scene, self._con)
            buf = np.empty((height, width, 3), np.uint8)
            mujoco.mjr_readPixels(buf, None, rect, self._con)
        finally:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        seg = np.flipud(buf).astype(np.int32)
        idx = seg[:, :, 0] + seg[:, :, 1] * 256 + seg[:, :, 2] * 65536 - 1  # scene geom index + 1 in the colour
        lut = np.full(self._scene.ngeom + 1, -1, np.int32)
        for i in range(self._scene.ngeom):
            g = self._scene.geoms[i]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[i] = self.model.geom_bodyid[g.objid]
        idx[(idx < 0) | (idx >= self._scene.ngeom)] = self._scene.ngeom
        return lut[idx]

    def close(self) -> None:
        if self._con is not None:
            self._con.free()
            self._con = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:  # noqa: BLE001 - GL teardown during interpreter shutdown
            pass
