"""Offscreen rendering of the lab's cameras (one OpenGL context per world).

One ``mjr_render`` + ``mjr_readPixels`` pass gives RGB and depth together. Fast settings (no
shadows, reflections or anti-aliasing) are the default. Headless: ``MUJOCO_GL=egl``
is set before MuJoCo is imported (``vismanip.sim.__init__``) unless the user set it.
"""

from __future__ import annotations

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
        if width > self.width or height > self.height:
            raise ValueError(f"Renderer: {width}x{height} exceeds the offscreen buffer {self.width}x{self.height}")
        self._gl.make_current()
        # after mj_step the body poses (xpos, cam_xpos) are still those of the step's start:
        # bring them to the current qpos so the image shows the state at data.time
        mujoco.mj_kinematics(self.model, data)
        self._cam.fixedcamid = self._camera_id(camera)
        mujoco.mjv_updateScene(
            self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene
        )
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
