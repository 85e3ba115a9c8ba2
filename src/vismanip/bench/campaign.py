"""Campaigns: many episodes of a scenario with one skill, in parallel processes.

Trial ``i`` of a campaign with seed ``s`` draws everything random (the throw, camera noise and
drops, the skill's own randomness) from ``np.random.SeedSequence([s, i])``, so the same seed
gives the same numbers whatever the number of workers. Each worker process builds the lab
once and reuses it for its trials (``World.reset`` restores the full simulation state).
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import multiprocessing as mp
import os
import pickle
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..config import cache_dir
from ..robot.models import get_robot
from ..sim.calibration import (
    CALIBRATION_VERSION,
    LabCalibration,
    calibrate_world,
    calibration_board_hook,
)
from ..sim.runner import EpisodeResult, EpisodeTask, run_episode
from ..sim.scene import SceneParts
from ..sim.world import World
from ..skills import check_skill_fits, make_skill
from ..tasks import get_task_kind, register_task_kind, registered_task_kinds
from .metrics import median_or_none, wilson_interval
from .scenario import Scenario, load_scenario, task_kind

__all__ = [
    "TrialResult", "CampaignResult", "build_world", "run_trial", "run_recorded_trial", "run_campaign", "trial_rng",
]

log = logging.getLogger(__name__)


def trial_rng(seed: int, index: int) -> np.random.Generator:
    """The random generator of trial ``index`` of a campaign seeded with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def _calibration_cache(scenario: Scenario, seed: int) -> Path:
    key = hashlib.sha1(repr((dataclasses.replace(scenario, name="", description=""), int(seed), CALIBRATION_VERSION)).encode())
    return cache_dir("calibration") / f"{key.hexdigest()[:20]}.pkl"


def lab_calibration(scenario: Scenario, seed: int) -> LabCalibration | None:
    """The calibration procedure's results for ``scenario`` and campaign ``seed``
    (:mod:`vismanip.sim.calibration`), cached under ``VISMANIP_CACHE``; None when the scenario
    says ``calibration = "exact"``."""
    if scenario.calibration != "procedure":
        return None
    path = _calibration_cache(scenario, seed)
    if path.is_file():
        with path.open("rb") as f:
            return pickle.load(f)
    world = _new_world(scenario)
    try:
        q0 = None if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start, dtype=float)
        cal = calibrate_world(world, seed, q0)
    finally:
        world.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    with tmp.open("wb") as f:
        pickle.dump(cal, f)
    tmp.replace(path)
    return cal


def build_world(scenario: Scenario, seed: int = 0, calibration: LabCalibration | None = None) -> World:
    """The lab world of a scenario; with ``calibration = "procedure"``, skills are told what the
    calibration procedure of campaign ``seed`` measured (``calibration``: already computed)."""
    world = _new_world(scenario)
    if scenario.calibration == "procedure":
        world.apply_calibration(calibration or lab_calibration(scenario, seed))
    return world


def _new_world(scenario: Scenario) -> World:
    robot = get_robot(scenario.robot.name)
    parts = SceneParts(
        robot=robot,
        robot_config=scenario.robot,
        physics=scenario.physics,
        ball=scenario.ball if scenario.ball.present else None,
        cup=scenario.cup,
        cameras=scenario.cameras,
        render=scenario.render,
        observer_eye_m=scenario.render.observer_eye_m,
        observer_target_m=scenario.render.observer_target_m,
        hooks=task_kind(scenario).scene_hooks(scenario)
        + ([calibration_board_hook()] if scenario.calibration == "procedure" else []),
    )
    return World(parts, drive=scenario.drive)


@dataclass
class TrialResult:
    """One trial of a campaign (the JSON ``per_trial`` entry).

    ``outcome`` is the task's outcome kind, ``reason`` its text; ``error_m`` the task kind's
    headline distance (:attr:`~vismanip.tasks.TaskKind.error_metric` of ``metrics``: the catch
    error, the interception's miss distance, the toss's landing error).
    """

    index: int
    seed: int
    success: bool
    reason: str
    outcome: str
    error_m: float | None
    clipped_commands: int
    wall_s: float
    sim_s: float
    timing_s: dict[str, float]
    skill_report: dict[str, Any]
    task: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)
    link: dict[str, Any] | None = None  # a trial across the link: its counters (bench/link_trial.py)

    @property
    def throw(self) -> dict[str, Any]:
        return self.task

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _trial_task(scenario: Scenario, index: int, seed: int) -> tuple[EpisodeTask, np.random.Generator]:
    """Trial ``index``'s episode task and the generator the rest of the trial draws from."""
    rng = trial_rng(seed, index)
    return task_kind(scenario).sample(scenario, rng), rng


def _episode(
    scenario: Scenario, skill_name: str, task: EpisodeTask, rng: np.random.Generator, world: World,
    record: bool, skill_options: dict[str, Any] | None, observer_rate_hz: float = 30.0, skill=None,
) -> EpisodeResult:
    kind = task_kind(scenario)
    if skill is None:
        skill = make_skill(skill_name, **(skill_options or {}))
    q0 = None if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start, dtype=float)
    return run_episode(
        world, skill, task, rng=rng, q0=q0, record=record, observer_rate_hz=observer_rate_hz,
        extras=kind.skill_extras(scenario, task),
    )


def run_trial(
    scenario: Scenario,
    skill_name: str,
    index: int,
    seed: int,
    world: World | None = None,
    record: bool = False,
    skill_options: dict[str, Any] | None = None,
    observer_rate_hz: float = 30.0,
    skill=None,
) -> tuple[TrialResult, EpisodeResult]:
    """Run trial ``index`` of the campaign (see module doc); ``skill_options`` are passed to the
    skill's constructor (e.g. ``use_radius=False`` for an ablation); a recorded trial keeps the
    outside view at ``observer_rate_hz``. ``skill``: a ready skill object to run instead of a
    new ``skill_name`` (the arm server's stand-in for a skill in another process)."""
    kind = task_kind(scenario)
    task, rng = _trial_task(scenario, index, seed)
    world = world or build_world(scenario, seed)
    ep = _episode(scenario, skill_name, task, rng, world, record, skill_options, observer_rate_hz, skill)
    metrics = {k: v for k, v in ep.metrics.items() if k != "truth"}
    metrics.update(kind.trial_metrics(scenario, ep))
    tr = TrialResult(
        index=index,
        seed=seed,
        success=ep.success,
        reason=ep.reason,
        outcome=ep.outcome,
        error_m=metrics.get(kind.error_metric),
        clipped_commands=ep.clipped_commands,
        wall_s=ep.wall_s,
        sim_s=ep.sim_s,
        timing_s=ep.timing_s,
        skill_report=ep.skill_report,
        task=ep.task or {},
        metrics=metrics,
    )
    return tr, ep


def run_recorded_trial(
    scenario: Scenario,
    skill_name: str,
    index: int = 0,
    seed: int = 0,
    world: World | None = None,
    skill_options: dict[str, Any] | None = None,
) -> tuple[EpisodeResult, EpisodeTask]:
    """Trial ``index`` of a campaign with ``seed`` (the same trial as ``vismanip bench``),
    recorded, with its episode task (the throw, the cup's place) for plots."""
    task, rng = _trial_task(scenario, index, seed)
    own = world is None
    world = world or build_world(scenario, seed)
    try:
        ep = _episode(scenario, skill_name, task, rng, world, True, skill_options)
    finally:
        if own:
            world.close()
    return ep, task


# one world per worker process, keyed by scenario
_WORKER_WORLDS: dict[str, World] = {}


def _register_kinds(kinds: dict) -> None:
    for name, kind in kinds.items():
        register_task_kind(name, kind)


def _worker(scenario: Scenario, skill_name: str, indices: list[int], seed: int, skill_options=None,
            calibration: LabCalibration | None = None) -> list[TrialResult]:
    key = repr((scenario, seed if calibration is not None else None))
    if key not in _WORKER_WORLDS:
        _WORKER_WORLDS.clear()
        _WORKER_WORLDS[key] = build_world(scenario, seed, calibration)
    world = _WORKER_WORLDS[key]
    return [run_trial(scenario, skill_name, i, seed, world, skill_options=skill_options)[0] for i in indices]


@dataclass
class CampaignResult:
    """Summary of a campaign (JSON through :meth:`as_dict`)."""

    scenario: str
    skill: str
    task: str
    trials: int
    seed: int
    workers: int
    successes: int
    wall_s: float
    per_trial: list[TrialResult] = field(default_factory=list)
    skill_options: dict[str, Any] = field(default_factory=dict)
    link: dict[str, Any] | None = None  # how the skill and the arm were joined (None: one process)
    calibration: dict[str, Any] = field(default_factory=lambda: {"mode": "exact"})  # what skills were told

    @property
    def success_rate(self) -> float:
        return self.successes / self.trials if self.trials else float("nan")

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.trials)

    def reasons(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for t in self.per_trial:
            out[t.reason] = out.get(t.reason, 0) + 1
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))

    def timing_medians(self) -> dict[str, float | None]:
        keys = sorted({k for t in self.per_trial for k in t.timing_s})
        out = {"wall_s": median_or_none([t.wall_s for t in self.per_trial]), "sim_s": median_or_none([t.sim_s for t in self.per_trial])}
        for k in keys:
            out[f"{k}_s"] = median_or_none([t.timing_s.get(k) for t in self.per_trial])
        return out

    def link_summary(self) -> dict[str, Any]:
        """The link's options and its counters summed over the trials."""
        stats = [t.link for t in self.per_trial if t.link]
        total = {k: int(sum(s[k] for s in stats)) for k in ("cycles", "stale_commands", "missed_periods", "overruns")}
        dropped: dict[str, int] = {}
        for s in stats:
            for end in ("arm_endpoint", "skill_endpoint"):
                for reason, n in s[end]["dropped"].items():
                    dropped[reason] = dropped.get(reason, 0) + n
        return {**self.link, **total, "links_lost": sum(bool(s["link_lost"]) for s in stats),
                "dropped": dict(sorted(dropped.items())),
                "round_trip_ms_median": median_or_none([s["round_trip_ms_median"] for s in stats])}

    def as_dict(self) -> dict[str, Any]:
        kind = get_task_kind(self.task)
        errors = [t.error_m for t in self.per_trial if t.error_m is not None]
        return {
            "scenario": self.scenario,
            "skill": self.skill,
            "skill_options": self.skill_options,
            "trials": self.trials,
            "seed": self.seed,
            "workers": self.workers,
            "successes": self.successes,
            "success_rate": self.success_rate,
            "ci95": list(self.ci95),
            "wall_s": self.wall_s,
            "task": self.task,
            "reasons": self.reasons(),
            "error_metric": kind.error_metric,
            "error_label": kind.error_label,
            "error_m_median": median_or_none(errors),
            "clipped_commands_total": int(sum(t.clipped_commands for t in self.per_trial)),
            "calibration": self.calibration,
            "timing_medians": self.timing_medians(),
            "per_trial": [
                {
                    "index": t.index,
                    "seed": t.seed,
                    "success": t.success,
                    "reason": t.reason,
                    "outcome": t.outcome,
                    "error_m": t.error_m,
                    "clipped_commands": t.clipped_commands,
                    "wall_s": t.wall_s,
                    "skill_report": t.skill_report,
                    "task": t.task,
                    "metrics": t.metrics,
                    **({"link": t.link} if t.link is not None else {}),
                }
                for t in self.per_trial
            ],
            **({"link": self.link_summary()} if self.link else {}),
            **(kind.summary([t.metrics for t in self.per_trial]) or {}),
        }


def run_campaign(
    scenario: Scenario | str,
    skill_name: str | None = None,
    trials: int = 100,
    seed: int = 0,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    skill_options: dict[str, Any] | None = None,
    link=None,
) -> CampaignResult:
    """Run ``trials`` episodes of ``scenario`` with ``skill_name`` (default: the scenario's).

    Parameters
    ----------
    workers : number of processes (1 runs in this process).
    progress : called with (done, total) after each trial.
    skill_options : keyword arguments of the skill's constructor (ablations).
    link : a :class:`vismanip.bench.link_trial.LinkOptions`: run the skill here and the arm in a
        ``vismanip arm-server`` process, joined by the UDP link (trials one after another;
        ``workers`` is then ignored). None: skill and arm in one process.
    """
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    skill_name = skill_name or scenario.default_skill
    make_skill(skill_name, **(skill_options or {}))  # fail early on an unknown name or option
    check_skill_fits(skill_name, scenario.task)
    if trials < 1:
        raise ValueError(f"trials: expected an integer >= 1, got {trials!r}")
    if workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
    t0 = time.perf_counter()
    calibration = lab_calibration(scenario, seed)  # once per campaign seed (cached), before the workers start
    results: list[TrialResult] = []
    if link is not None:
        from .link_trial import run_linked_campaign_trials

        workers = 1
        results = run_linked_campaign_trials(link, skill_name, trials, seed, skill_options, progress)
    elif workers == 1:
        world = build_world(scenario, seed, calibration)
        for i in range(trials):
            results.append(run_trial(scenario, skill_name, i, seed, world, skill_options=skill_options)[0])
            if progress:
                progress(len(results), trials)
        world.close()
    else:
        # small chunks keep the load balanced; results are sorted by index afterwards
        chunk = max(1, min(5, math.ceil(trials / (4 * workers))))
        batches = [list(range(i, min(i + chunk, trials))) for i in range(0, trials, chunk)]
        ctx = mp.get_context("spawn")
        # worker processes start afresh: task kinds registered in this process go with them
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_register_kinds, initargs=(registered_task_kinds(),)
        ) as pool:
            futures = [pool.submit(_worker, scenario, skill_name, b, seed, skill_options, calibration) for b in batches]
            for fut in as_completed(futures):
                results.extend(fut.result())
                if progress:
                    progress(len(results), trials)
    results.sort(key=lambda r: r.index)
    return CampaignResult(
        scenario=scenario.name,
        skill=skill_name,
        task=scenario.task,
        trials=trials,
        seed=seed,
        workers=workers,
        successes=sum(r.success for r in results),
        wall_s=time.perf_counter() - t0,
        per_trial=results,
        skill_options=dict(skill_options or {}),
        link=None if link is None else link.as_dict(),
        calibration=calibration.as_dict() if calibration is not None else {"mode": "exact"},
    )
