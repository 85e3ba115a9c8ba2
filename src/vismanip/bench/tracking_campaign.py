"""Campaigns of the deformable-object trackers on the lab's soft-body sequences (issue 14).

``vismanip bench dough-lift --skill track-fem --trials 3 --seed 2 --json lift.json`` runs the
FEM tracker (``track-fem``; the baselines ``track-cpd`` and ``track-rigid``) on trials of one
sequence of :mod:`vismanip.sim.deformable_scene`. The trackers do not command the arm (the
fingers are scripted), so a trial is not an episode of the runner but a recorded sequence
tracked frame by frame (:func:`vismanip.bench.deformable_tracking.track_sequence`, the scoring of
``vismanip track-deformable``).

Trial ``i`` of a campaign with seed ``s`` records the sequence with the seed drawn from
``np.random.SeedSequence([s, i])`` (:func:`sequence_seed`, as every campaign's trial draws from
:func:`vismanip.bench.campaign.trial_rng`'s sequence): the placement, direction and depth of the
fingers' motion and the sensor noise. Trials run one after another in this process (a recording
renders on the GPU or EGL, the trackers use one core each), each kept in the campaign's trials
file as it finishes (:class:`vismanip.bench.journal.TrialJournal`: a stopped campaign resumes).

The campaign's fields (:meth:`TrackingCampaignResult.as_dict`): ``median_visible_error_m`` and
``median_occluded_error_m`` (per frame the median over the true surface nodes the camera sees, or
does not, of their distance to the tracked surface; then the median over the frames of all
trials), ``tracker_ms_per_frame`` (the median over the frames of all trials, the first frame of
each trial left out: it compiles and warms caches; CPU time of the thread), the same for the
nodes in a large deformation (``median_large_visible_error_m``, ``median_large_occluded_error_m``:
more than 10 mm from the rest shape's best rigid fit), the medians over frames of each frame's
95th percentile and largest node error (``median_p95_error_m``, ``median_max_error_m``: where the
deformation is large, the median hides it), and ``per_trial`` with each trial's summary and
per-frame errors.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .journal import FORMAT_VERSION, TrialJournal, plain

__all__ = ["PER_FRAME_KEYS", "TRACK_SKILLS", "TrackingCampaignResult", "run_tracking_campaign", "sequence_seed"]

log = logging.getLogger(__name__)

#: the campaign skills and the tracker each runs (``vismanip track-deformable --tracker``)
TRACK_SKILLS = {"track-fem": "fem", "track-cpd": "cpd", "track-rigid": "rigid"}
#: what a trial keeps of each frame
PER_FRAME_KEYS = ("success", "visible_error_m", "occluded_error_m", "large_visible_error_m", "large_occluded_error_m",
                  "deformed_visible_error_m", "deformed_occluded_error_m", "occluded_fraction", "robot_occluded_fraction",
                  "max_nonrigid_displacement_m", "p95_error_m", "max_error_m", "tracker_cpu_ms")
_SUMMARY_KEYS = ("frames", "all_tracked", "n_tets", "n_nodes", "median_visible_error_m", "median_occluded_error_m",
                 "median_large_visible_error_m", "median_large_occluded_error_m", "median_deformed_visible_error_m",
                 "median_deformed_occluded_error_m", "tracker_ms_per_frame", "max_true_displacement_m",
                 "max_nonrigid_displacement_m", "frames_with_large_deformation")


def sequence_seed(seed: int, index: int) -> int:
    """The recording seed of trial ``index`` of a campaign seeded with ``seed`` (from
    ``SeedSequence([seed, index])``, the campaigns' trial seeding)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


def _median(values: list) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


@dataclass(frozen=True)
class TrackingCampaignResult:
    """A tracking campaign: its identity and its trials (:meth:`TrackingCampaignResult.as_dict`)."""

    sequence: str
    skill: str
    trials: int
    seed: int
    mesh: str
    per_trial: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0

    def _frames(self, key: str, skip_first: bool = False) -> list:
        return [f[key] for t in self.per_trial for f in (t["per_frame"][1:] if skip_first else t["per_frame"])]

    def as_dict(self) -> dict[str, Any]:
        """The campaign's JSON (module doc)."""
        trials_ok = [t for t in self.per_trial if t["all_tracked"]]
        return {
            "scenario": self.sequence, "sequence": self.sequence, "skill": self.skill, "tracker": TRACK_SKILLS[self.skill],
            "task": "track-deformable", "trials": self.trials, "seed": self.seed, "mesh": self.mesh,
            "successes": len(trials_ok), "success_rate": len(trials_ok) / self.trials if self.trials else 0.0,
            "median_visible_error_m": _median(self._frames("visible_error_m")),
            "median_occluded_error_m": _median(self._frames("occluded_error_m")),
            "tracker_ms_per_frame": _median(self._frames("tracker_cpu_ms", skip_first=True)),
            "median_large_visible_error_m": _median(self._frames("large_visible_error_m")),
            "median_large_occluded_error_m": _median(self._frames("large_occluded_error_m")),
            "median_deformed_visible_error_m": _median(self._frames("deformed_visible_error_m")),
            "median_deformed_occluded_error_m": _median(self._frames("deformed_occluded_error_m")),
            "median_p95_error_m": _median(self._frames("p95_error_m")),
            "median_max_error_m": _median(self._frames("max_error_m")),
            "max_nonrigid_displacement_m": max((t["max_nonrigid_displacement_m"] for t in self.per_trial), default=None),
            "frames": sum(t["frames"] for t in self.per_trial),
            "wall_s": self.wall_s,
            "per_trial": self.per_trial,
        }


def _header(sequence: str, skill: str, trials: int, seed: int, mesh: str, cfg) -> dict[str, Any]:
    return {"vismanip_trials": FORMAT_VERSION, "scenario": sequence,
            "scenario_sha1": hashlib.sha1(repr((sequence, cfg)).encode()).hexdigest(), "task": "track-deformable",
            "skill": skill, "seed": int(seed), "trials": int(trials), "skill_options": {"mesh": mesh},
            "calibration": "exact", "link": None, "executor": {"kind": "local", "workers": 1}}


def run_tracking_campaign(sequence: str, skill: str, trials: int, seed: int, *, mesh: str = "m", cfg=None,
                          duration_s: float | None = None, trials_file: str | Path | None = None, resume: bool = False,
                          on_trial: Callable[[dict[str, Any]], None] | None = None) -> TrackingCampaignResult:
    """Run ``trials`` trials of ``skill`` (a :data:`TRACK_SKILLS` name) on ``sequence`` (module doc).

    Parameters
    ----------
    sequence : a :data:`vismanip.sim.deformable_scene.SEQUENCES` name.
    skill : ``track-fem``, ``track-cpd`` or ``track-rigid``.
    trials : how many (>= 1); seed : the campaign's seed (>= 0).
    mesh : the tracker's mesh size (``vismanip track-deformable --mesh``).
    cfg : the lab (:class:`vismanip.sim.deformable_scene.DoughSceneConfig`; default: the lab's).
    duration_s : record only this long (tests); default the script's whole motion.
    trials_file, resume : keep each finished trial there (and continue the campaign in it).
    on_trial : called with each finished trial's dict (progress).
    """
    from ..sim.deformable_scene import SEQUENCES, DoughSceneConfig, record_sequence
    from .deformable_tracking import MESH_SIZES, track_sequence

    if sequence not in SEQUENCES:
        raise ValueError(f"sequence: expected one of {list(SEQUENCES)}, got {sequence!r}")
    if skill not in TRACK_SKILLS:
        raise ValueError(f"skill: expected one of {list(TRACK_SKILLS)} on a deformable sequence, got {skill!r}")
    if mesh not in MESH_SIZES:
        raise ValueError(f"mesh: expected one of {list(MESH_SIZES)}, got {mesh!r}")
    if int(trials) != trials or trials < 1:
        raise ValueError(f"trials: expected an integer >= 1, got {trials!r}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    cfg = DoughSceneConfig() if cfg is None else cfg
    journal = None if trials_file is None else TrialJournal(trials_file, _header(sequence, skill, trials, seed, mesh, cfg),
                                                            resume=resume)
    done: dict[int, dict[str, Any]] = dict(journal.finished) if journal is not None else {}
    t0 = time.perf_counter()
    try:
        for i in range(trials):
            if i in done:
                continue
            s = sequence_seed(seed, i)
            w0 = time.perf_counter()
            seq = record_sequence(sequence, s, cfg, duration_s=duration_s)
            out = track_sequence(seq, TRACK_SKILLS[skill], mesh)
            trial = {"index": i, "seed": int(seed), "sequence_seed": s, "success": bool(out["all_tracked"]),
                     "reason": "tracked every frame" if out["all_tracked"] else "lost in some frame",
                     **{k: out[k] for k in _SUMMARY_KEYS}, "motion": seq.script["motion"],
                     "wall_s": time.perf_counter() - w0,
                     "per_frame": [{k: r[k] for k in PER_FRAME_KEYS} for r in out["per_frame"]]}
            trial = journal.append(trial) if journal is not None else plain(trial)
            done[i] = trial
            log.info("%s %s trial %d (sequence seed %d): visible %.2f mm", sequence, skill, i, s,
                     (trial["median_visible_error_m"] or float("nan")) * 1e3)
            if on_trial is not None:
                on_trial(trial)
    finally:
        if journal is not None:
            journal.close()
    return TrackingCampaignResult(sequence=sequence, skill=skill, trials=int(trials), seed=int(seed), mesh=mesh,
                                  per_trial=[done[i] for i in range(trials)], wall_s=time.perf_counter() - t0)
