"""The rigid stage of the deformable-object tracker (issue 14): ICP between the mesh's visible
surface and the segmented cloud, by Open3D (lecture 000, slide 40/54: "Iterative Closest Point
algorithm, between mesh (rigid) and segmented point cloud, to track fast rigid motions").

:func:`icp_rigid_stage` returns the callable that :class:`vismanip.estimation.deformable_tracker.FemTracker`
takes as ``rigid_stage``: ``(source (V, 3), target (P, 3)) -> T_target_source (4, 4)``, the
identity when ICP does not meet its acceptance thresholds (the non-rigid stage then does the
work alone).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...config import check_positive
from .registration import IcpSettings, RegistrationResult, refine_icp

__all__ = ["icp_rigid_stage"]


def icp_rigid_stage(max_correspondence_m: float = 0.03, settings: IcpSettings = IcpSettings(max_iterations=10, min_fitness=0.3),
                    log: list[RegistrationResult] | None = None) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A rigid stage for the tracker: point-to-point ICP (:func:`.registration.refine_icp`, Besl &
    McKay 1992) of the visible nodes (source) onto the cloud (target), from the identity (the mesh
    is where the last frame left it).

    Parameters
    ----------
    max_correspondence_m : ICP's correspondence distance, m (> 0).
    settings : ICP's iterations and acceptance (a result that fails them gives the identity).
    log : if given, each call's :class:`RegistrationResult` is appended to it.
    """
    check_positive("max_correspondence_m", max_correspondence_m)

    def stage(source: np.ndarray, target: np.ndarray) -> np.ndarray:
        res = refine_icp(source, target, np.eye(4), max_correspondence_m, settings)
        if log is not None:
            log.append(res)
        return res.T_target_source if res.success else np.eye(4)

    return stage
