"""The leaderboard: every installed skill on every shipped scenario it applies to (``vismanip bench --all``).

Every skill of a scenario runs the same trials: trial ``i`` of a campaign with seed ``s`` is drawn
from ``SeedSequence([s, i])`` whatever the skill (:func:`vismanip.bench.campaign.trial_rng`).
Oracles (skills that read the ground truth: ``uses_truth``) are included and labelled: they
bound what the lab allows, not what vision achieves.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..runtime import ReportKey
from ..skills import check_skill_fits, skill_class, skill_names
from .campaign import CampaignResult
from .journal import plain
from .metrics import median_or_none
from .scenario import load_scenario, scenario_names

__all__ = ["Entry", "leaderboard_entries", "leaderboard_row"]


@dataclass(frozen=True)
class Entry:
    """One line of the leaderboard: ``skill`` on ``scenario``; ``oracle``: it reads the truth."""

    scenario: str
    skill: str
    oracle: bool

    @property
    def name(self) -> str:
        return f"{self.scenario}/{self.skill}"


def leaderboard_entries(only: list[str] | None = None) -> list[Entry]:
    """Every (shipped scenario, installed skill that fits its task kind), in scenario then skill order.

    Parameters
    ----------
    only : keep the entries whose ``SCENARIO/SKILL`` matches one of these shell patterns
        (``standard/*``, ``*/oracle``, ``toss/toss``); a pattern that matches nothing is refused.
    """
    out = []
    for name in scenario_names():
        task = load_scenario(name).task
        for skill in skill_names():
            try:
                check_skill_fits(skill, task)
            except ValueError:
                continue
            out.append(Entry(name, skill, bool(getattr(skill_class(skill), "uses_truth", False))))
    if only:
        for pattern in only:
            if not any(fnmatch.fnmatchcase(e.name, pattern) for e in out):
                raise ValueError(f"only: {pattern!r} matches no SCENARIO/SKILL of the leaderboard; entries: "
                                 + ", ".join(e.name for e in out))
        out = [e for e in out if any(fnmatch.fnmatchcase(e.name, p) for p in only)]
    return out


def leaderboard_row(entry: Entry, result: CampaignResult) -> dict[str, Any]:
    """The leaderboard's numbers of one campaign: success with its Wilson interval, the task's
    headline distance (median over the trials that have one), the skill's compute per frame
    (median of the trials' medians, ms), the wall time per episode (median, s) and
    ``trials_sha1``, a fingerprint of the trials drawn (each trial's task: the throw, the cup's
    place, the objects), equal for every skill of a scenario."""
    d = result.as_dict()
    cpf = [t["skill_report"].get(ReportKey.COMPUTE_PER_FRAME_MS_MEDIAN) for t in d["per_trial"] if t.get("skill_report")]
    cpf = [float(c) for c in cpf if c is not None and np.isfinite(c)]
    return {
        "scenario": entry.scenario,
        "skill": entry.skill,
        "oracle": entry.oracle,
        "task": d["task"],
        "trials": d["trials"],
        "successes": d["successes"],
        "success_rate": d["success_rate"],
        "ci95": d["ci95"],
        "error_metric": d["error_metric"],
        "error_label": d["error_label"],
        "error_m_median": d["error_m_median"],
        "compute_per_frame_ms_median": median_or_none(cpf),
        "wall_s_per_episode_median": d["timing_medians"]["wall_s"],
        "sim_s_per_episode_median": d["timing_medians"]["sim_s"],
        "reasons": d["reasons"],
        # the trials drawn (throws, cup places, objects on the table): the same for every skill of a scenario
        "trials_sha1": hashlib.sha1(json.dumps([plain(t["task"]) for t in d["per_trial"]], sort_keys=True).encode()).hexdigest(),
    }
