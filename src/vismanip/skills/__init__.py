"""Skills: compose the algorithm layers; talk to the world only through the runtime interfaces.

:data:`SKILLS` maps a skill name to ``module:Class``; :func:`make_skill` builds one. A skill
class says which task kinds it runs on in ``task_kinds`` (a tuple of kind names; None or no
such attribute: any kind); :func:`check_skill_fits` refuses a skill on a scenario of another
kind and names those that fit.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["SKILLS", "make_skill", "skill_names", "best_catching_skill", "skill_task_kinds", "skills_for_task",
           "check_skill_fits", "skill_class"]

SKILLS: dict[str, tuple[str, str, str]] = {
    # name: (module, class, one-line description)
    "oracle": ("oracle", "OracleCatcher", "ORACLE (reads the true ball state): upper bound for catching"),
    "hold": ("hold", "HoldSkill", "holds the start posture, receives every frame (for lab benchmarks)"),
    "catch-mono": ("catch_mono", "MonocularCatcher", "one camera in the hand: ball detection, ballistic estimation with drag, partitioned servo"),
    "catch-stereo": ("catch_stereo", "StereoCatcher", "two uncalibrated fixed cameras, image-plane trajectories, online Jacobian (RLS)"),
    "catch-stereo-true-jacobian": ("catch_stereo", "StereoCatcherTrueJacobian", "as catch-stereo with the true arm-to-image Jacobian (paper's Case 1)"),
    "intercept-blur": ("intercept", "BlurInterceptor", "CRS arm, one RGB-D frame: velocity from motion blur, moves after the first frame"),
    "intercept-two-frame": ("intercept", "TwoFrameInterceptor", "CRS arm, velocity from two depth frames (the thesis' baseline)"),
    "toss": ("toss", "TossSkill", "OpenManipulator-X tosses a ping-pong ball into a cup found by vision (the scenario's perception path)"),
    "toss-markers": ("toss", "TossMarkers", "toss: cup from ArUco tags on the base and the cup (report sec. II.4)"),
    "toss-detector": ("toss", "TossDetector", "toss: cup from its box in the RGB image and its size (report eqs. 11-12)"),
    "toss-pointcloud": ("toss", "TossPointCloud", "toss: cup pose from the RGB-D point cloud, FPFH + RANSAC + ICP (report sec. II.5)"),
    "toss-dragfree": ("toss", "TossDragFree", "toss: markers and the drag-free release of report III.6.1"),
    "grasp-oracle": ("grasp", "GraspOracle", "ORACLE (reads the true mesh and pose): upper bound for tabletop grasping"),
    "grasp-first-stage": ("grasp.first_stage_skill", "FirstStageSkill", "the first stage alone (papers/001 Sec. II: --set first_stage=panoramic|epipolar|none), then holds"),
    "grasp-stereo": ("grasp.stereo", "GraspStereo", "papers/001 III-A: a box, sparse stereo model, stereo-VVS translational approach, barrier, force grasp"),
    "aerial-moments": ("aerial.moments", "AerialMoments", "multirotor + arm: image-moment task hierarchy on the onboard camera (papers/000, ARCAS)"),
    "aerial-pbvs": ("aerial.pbvs", "AerialPBVS", "multirotor + arm: the bar-grasp experiment's position-based task hierarchy (papers/000, ARCAS)"),
    "grasp-quadric": ("grasp.quadric", "GraspQuadric", "quadric of the object by active vision (conics, robust LM, next best view), grasp on its minor axis (papers/001 III-B)"),
}


# catching skills, best first; ``vismanip catch`` takes the first one that is registered
CATCHING_PREFERENCE = ("catch-mono", "catch-stereo", "oracle")


def best_catching_skill() -> tuple[str, str | None]:
    """The best available catching skill and, if it is the oracle, a note saying so."""
    for name in CATCHING_PREFERENCE:
        if name in skill_names():
            note = None
            if name == "oracle":
                note = "no vision catcher is available yet: running the ORACLE, which reads the true ball state"
            return name, note
    raise RuntimeError("no catching skill is registered")


def _available(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(f"{__name__}.{module}") is not None


def skill_names() -> list[str]:
    """Names of the registered skills whose modules are installed."""
    return sorted(n for n, (module, _, _) in SKILLS.items() if _available(module))


def make_skill(name: str, **kwargs: Any):
    """A new instance of the skill called ``name``."""
    return skill_class(name)(**kwargs)


def skill_class(name: str) -> type:
    """The class of the skill called ``name`` (its ``uses_truth``, ``uses_cameras``,
    ``task_kinds``), without making one."""
    if name not in SKILLS or not _available(SKILLS[name][0]):
        raise ValueError(f"unknown skill {name!r}; available: {', '.join(skill_names())}")
    module, cls, _ = SKILLS[name]
    return getattr(importlib.import_module(f"{__name__}.{module}"), cls)


def skill_task_kinds(name: str) -> tuple[str, ...] | None:
    """The task kinds the skill ``name`` runs on (its class's ``task_kinds``); None: any kind."""
    kinds = getattr(skill_class(name), "task_kinds", None)
    return None if kinds is None else tuple(kinds)


def skills_for_task(task: str) -> list[str]:
    """The registered skills that run on scenarios of task kind ``task``, sorted.

    >>> skills_for_task("toss")[:2]
    ['hold', 'toss']
    """
    return [n for n in skill_names() if (kinds := skill_task_kinds(n)) is None or task in kinds]


def check_skill_fits(name: str, task: str) -> None:
    """A ValueError when the skill ``name`` does not run on a scenario of task kind ``task``,
    naming the kinds it runs on and the skills that fit. A task kind that no skill declares (a
    user's kind registered at run time) is not checked.

    >>> check_skill_fits("toss", "catch")
    Traceback (most recent call last):
    ...
    ValueError: skill 'toss' runs on toss scenarios, not on a catch scenario; skills for catch scenarios: catch-mono, hold, oracle
    """
    kinds = skill_task_kinds(name)
    if kinds is None or task in kinds:
        return
    declared = {k for n in skill_names() for k in (skill_task_kinds(n) or ())}
    if task not in declared:  # a kind no skill knows of (a user's, registered at run time): no claim either way
        return
    raise ValueError(f"skill {name!r} runs on {' or '.join(kinds)} scenarios, not on a {task} scenario; "
                     f"skills for {task} scenarios: {', '.join(skills_for_task(task)) or '(none)'}")
