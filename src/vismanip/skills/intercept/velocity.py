"""The thrown object's velocity as the interception skills estimate it (the thesis, papers/004):
from two depth positions, and the working-volume prior for what the first frame's blur cannot
measure (the sign of the motion, the depth velocity).

*Sign of the blur.* A box-blurred streak is symmetric; the thesis reads the direction from
where the unblurred object sits in it, which needs the depth frame at the start of the
exposure. The lab's depth frame is taken at mid-exposure (the sub-frame nearest to it), so the
first frame gives the motion's axis but not its sign. The sign is then the one whose
prediction lies nearer the working volume (the operator throws the cup *into* the volume;
``sign_prior``, :meth:`VolumePrior.sign`), and it is checked against the displacement when the
second frame comes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...planning.interception import predict_position
from ...robot.models.crs_catalyst5 import WorkingVolume
from .perception import Detection

__all__ = ["VolumePrior", "two_frame_velocity", "estimate_record"]


def two_frame_velocity(d1: Detection, d2: Detection, gravity: np.ndarray) -> np.ndarray:
    """The velocity (3,) at the second frame from two world positions, m/s: ``(p_2 - p_1) / T``
    is the mean velocity over the interval, the velocity at its middle; under ``gravity`` (3,)
    the velocity at ``t_2`` is that plus ``g T / 2`` (exact without drag; the thesis' two-frame
    method stops at the mean, a 0.16 m/s bias in v_z at 30 fps; the cup's drag, which neither
    term models, leaves a few cm/s).

    >>> from types import SimpleNamespace as At
    >>> v = two_frame_velocity(At(t_s=0.0, p_world=np.zeros(3)), At(t_s=0.1, p_world=np.array([0.3, 0.0, 0.0])),
    ...                        np.array([0.0, 0.0, -9.81]))
    >>> np.round(v, 4).tolist()
    [3.0, 0.0, -0.4905]
    """
    dt = d2.t_s - d1.t_s
    return (d2.p_world - d1.p_world) / dt + 0.5 * gravity * dt


@dataclass(frozen=True)
class VolumePrior:
    """The operator throws the object *into* the working volume: of the motions that one frame
    cannot tell apart, the one whose prediction (eqs. 24-26) at the deadline lies nearest it.

    volume : the working volume (world); gravity : (3,) m/s^2; t_deadline : the instant the
    predictions are compared at, s.
    """

    volume: WorkingVolume
    gravity: np.ndarray
    t_deadline: float

    def sign(self, p_w: np.ndarray, v_w: np.ndarray, t_from: float) -> tuple[np.ndarray, bool]:
        """Of +-``v_w`` (3,, world, m/s, of the object at ``p_w`` at ``t_from``), the one whose
        prediction at the deadline is nearer the working volume, and whether it is ``-v_w``."""
        best, best_key = v_w, None
        for s in (1.0, -1.0):
            p = predict_position(p_w, s * v_w, self.t_deadline - t_from, self.gravity)  # eqs. 24-26
            outside = np.maximum(0.0, np.abs(p - self.volume.center) - self.volume.half_extents)
            key = (float(np.linalg.norm(outside)), float(np.linalg.norm(p - self.volume.center)))
            if best_key is None or key < best_key:
                best, best_key = s * v_w, key
        return best, bool(np.dot(best, v_w) < 0)

    def vz(
        self, p_cam: np.ndarray, v_img: np.ndarray, t_from: float, free_sign: bool, T_world_cam: np.ndarray, vz_max_mps: float,
    ) -> tuple[np.ndarray, bool]:
        """``first_vz = "volume"``: the depth velocity the first frame cannot measure (within
        +-``vz_max_mps``, in steps of 0.05 m/s), chosen so that the prediction at the deadline
        lies nearest the working volume. The blur measures the image motion,
        ``z u_dot / f = X_dot - (X / Z) Z_dot``, so each candidate ``Z_dot`` also changes the
        in-plane velocity (the perspective term that
        :func:`~vismanip.vision.motion_blur.refine_with_second_depth` removes once the second
        frame gives ``Z_dot``). ``free_sign``: the blur's sign is unknown, try both.

        Returns the camera-frame velocity (3,) m/s and whether the blur's sign was flipped."""
        R = T_world_cam[:3, :3]
        p_w = R @ p_cam + T_world_cam[:3, 3]
        vz = np.arange(-vz_max_mps, vz_max_mps + 1e-9, 0.05)
        best, best_key, flip = None, None, False
        for sgn in ((1.0, -1.0) if free_sign else (1.0,)):
            V = np.zeros((vz.size, 3))
            V[:, 0] = sgn * v_img[0] + p_cam[0] / p_cam[2] * vz
            V[:, 1] = sgn * v_img[1] + p_cam[1] / p_cam[2] * vz
            V[:, 2] = vz
            P = p_w[None, :] + (V @ R.T) * (self.t_deadline - t_from) + 0.5 * self.gravity[None, :] * (self.t_deadline - t_from) ** 2
            outside = np.linalg.norm(np.maximum(0.0, np.abs(P - self.volume.center) - self.volume.half_extents), axis=1)
            central = np.linalg.norm(P - self.volume.center, axis=1)
            # nearest the volume; among the candidates inside it, the smallest |v_z| (the thesis' 0)
            key = outside * 1e3 + np.where(outside > 0, central, np.abs(vz) * 1e-3)
            i = int(np.argmin(key))
            if best_key is None or key[i] < best_key:
                best, best_key, flip = V[i], float(key[i]), sgn < 0
        return best, flip


def estimate_record(t_v: float, p_t: float, p_w: np.ndarray, v_w: np.ndarray, known: np.ndarray, how: str) -> dict[str, Any]:
    """A velocity estimate as the skills report it: the velocity's time ``t_v`` and the
    position's ``p_t`` (s), ``p_w`` and ``v_w`` (3,) world, which world axes it measured
    (``known`` (3,) bool) and the method."""
    return {
        "t_s": float(t_v),
        "p_t_s": float(p_t),
        "p_world": np.asarray(p_w).tolist(),
        "v_world": np.asarray(v_w).tolist(),
        "axes_known": [bool(k) for k in known],
        "method": how,
    }
