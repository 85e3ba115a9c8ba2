"""Visual-only marker geoms for scene hooks: coloured spheres fixed to a body.

A marker has no contact (contype = conaffinity = 0) and no mass (the lab's bodies carry
explicit inertials), so it changes only what the cameras see. Used by the stereo catching
scenario for the arm's head and wrist markers, whose image coordinates the skill reads out by
colour (the just-in-time visual servoing paper, papers/002, section II.A: "read out image
coordinates of the ball, and head and wrist of the robot arm").
"""

from __future__ import annotations

from typing import Callable, Sequence

import mujoco
import numpy as np

from ..config import check_positive, check_vector

__all__ = ["marker_sphere_hook"]


def marker_sphere_hook(
    body: str,
    position_m: Sequence[float],
    radius_m: float,
    rgba: Sequence[float],
    name: str,
) -> Callable[[mujoco.MjSpec], None]:
    """A scene hook that adds a visual-only sphere to ``body``.

    Parameters
    ----------
    body : name of the body the marker is fixed to (e.g. "link7").
    position_m : (3,) sphere centre in the body's frame, m.
    radius_m : sphere radius, m.
    rgba : (4,) colour, each in [0, 1].
    name : geom name (must be unique in the model).

    Returns
    -------
    hook : callable(spec) adding the geom before the model is compiled.
    """
    check_vector("marker.position_m", position_m, 3)
    check_positive("marker.radius_m", radius_m)
    check_vector("marker.rgba", rgba, 4)
    if not all(0.0 <= float(c) <= 1.0 for c in rgba):
        raise ValueError(f"marker.rgba: expected 4 values in [0, 1], got {tuple(rgba)!r}")
    pos = np.asarray(position_m, dtype=float).copy()
    colour = [float(c) for c in rgba]

    def hook(spec: mujoco.MjSpec) -> None:
        b = spec.body(body)
        if b is None:
            raise ValueError(f"marker {name!r}: no body named {body!r} in the scene")
        g = b.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [float(radius_m), 0.0, 0.0]
        g.pos = pos
        g.rgba = colour
        g.contype = 0
        g.conaffinity = 0
        g.mass = 0.0

    return hook
