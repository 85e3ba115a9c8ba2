"""The simulated person who points at the object to grasp (the SAM system's user, papers/001).

The person sees the frame the skill shows (the wide eye-to-hand view or the panorama) and
clicks on the target: once on the object (Sec. II), or twice for a box around it (Sec. III-A.1).
Where the target is in that view comes from the renderer's segmentation of the same camera at
the scene's current state: this simulates the person's eyes, not the skill's vision, and the
skill only ever receives the clicked pixels.

Click model: a person aims at the middle of what they see of the object. The click is the
visible pixel nearest to the visible region's centroid, moved by Gaussian noise of
``sigma_px`` and snapped back into the region (a person does not click beside the object); a
box is the region's bounding box, each corner moved by the same noise outward-biased by
``box_margin_px``.
"""

from __future__ import annotations

import numpy as np

from ..runtime import Frame

__all__ = ["SimulatedUser"]


class SimulatedUser:
    """Clicks on the target body in any camera of the world (module doc).

    Parameters
    ----------
    world : the lab world (renders the segmentation).
    target_body : MuJoCo body id of the target.
    rng : the person's randomness.
    sigma_px : click noise, px.
    box_margin_px : how far outside the object a box corner lands on average, px.
    min_pixels : fewer visible pixels than this and the person sees nothing to click.
    views : optional camera name -> function(world) giving (H, W) body ids for composite views,
        used instead of the renderer for those names. A world camera with a ``segmentation(world)``
        method (:class:`vismanip.sim.panorama_camera.PanoramaCamera`) is used without one.
    """

    def __init__(self, world, target_body: int, rng: np.random.Generator, sigma_px: float = 2.0,
                 box_margin_px: float = 6.0, min_pixels: int = 30, views: dict | None = None) -> None:
        self.world = world
        self.target_body = int(target_body)
        self.rng = rng
        self.sigma_px = float(sigma_px)
        self.box_margin_px = float(box_margin_px)
        self.min_pixels = int(min_pixels)
        self.views = dict(views or {})
        self.clicks = 0

    def visible_mask(self, camera_name: str, width: int, height: int) -> np.ndarray:
        """(H, W) bool: where the target is seen in ``camera_name`` now."""
        cam = getattr(self.world, "cameras", {}).get(camera_name)
        if camera_name in self.views:
            seg = self.views[camera_name](self.world)
        elif hasattr(cam, "segmentation"):  # a composite camera (the panorama) stitches its own
            seg = cam.segmentation(self.world)
        else:
            seg = self.world.renderer.render_segmentation(self.world.data, camera_name, width, height)
        return seg == self.target_body

    def click(self, frame: Frame, n: int = 1) -> np.ndarray | None:
        """``n`` (1 or 2) clicked pixels (n, 2) on ``frame``, or None if the target is not seen."""
        if n not in (1, 2):
            raise ValueError(f"SimulatedUser.click: n must be 1 (a point) or 2 (a box), got {n!r}")
        h, w = frame.rgb.shape[:2]
        mask = self.visible_mask(frame.camera_name, w, h)
        vv, uu = np.nonzero(mask)
        if len(uu) < self.min_pixels:
            return None
        self.clicks += n
        if n == 1:
            c = np.array([uu.mean(), vv.mean()])
            aim = c + self.rng.normal(0.0, self.sigma_px, 2)
            k = int(np.argmin((uu - aim[0]) ** 2 + (vv - aim[1]) ** 2))  # snapped into the region
            return np.array([[float(uu[k]), float(vv[k])]])
        lo = np.array([uu.min(), vv.min()], float) - self.box_margin_px + self.rng.normal(0.0, self.sigma_px, 2)
        hi = np.array([uu.max(), vv.max()], float) + self.box_margin_px + self.rng.normal(0.0, self.sigma_px, 2)
        lo = np.clip(lo, 0, [w - 1, h - 1])
        hi = np.clip(hi, 0, [w - 1, h - 1])
        return np.array([lo, hi])
