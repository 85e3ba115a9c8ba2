"""Campaigns: many episodes of a scenario with one skill, in parallel processes.

Trial ``i`` of a campaign with seed ``s`` draws everything random (the throw, camera noise and
drops, the skill's own randomness) from ``np.random.SeedSequence([s, i])``, so the same seed
gives the same numbers whatever the number of workers or the executor (this process, local
processes, a Dask cluster: :mod:`vismanip.bench.executors`). Each worker builds the lab once and
reuses it for its trials (``World.reset`` restores the full simulation state). A campaign may
keep every finished trial in a trials file as it finishes and be resumed from it
(:mod:`vismanip.bench.journal`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import math
import os
import pickle
import threading
import time
from collections.abc import Iterator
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
from ..skills import check_skill_fits, make_skill, skill_class
from ..tasks import get_task_kind, register_task_kind, registered_task_kinds
from .executors import Executor, LocalExecutor, make_executor
from .journal import TrialJournal, campaign_header
from .metrics import median_or_none, wilson_interval
from .scenario import Scenario, load_scenario, task_kind

__all__ = [
    "TrialResult", "CampaignResult", "CampaignInterrupted", "TrialJob", "build_world", "run_trial", "run_recorded_trial",
    "run_campaign", "trial_rng",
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
    own = task_kind(scenario).make_world(scenario)  # a kind with a lab of its own (the aerial lab)
    if own is not None:
        if scenario.calibration != "exact":
            raise ValueError(f"calibration: the {scenario.task} lab has no calibration procedure yet; "
                             f"use calibration = 'exact', got {scenario.calibration!r}")
        return own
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
    # "truth" and "series" (time series for one episode's plots) stay out of campaign files
    metrics = {k: v for k, v in ep.metrics.items() if k not in ("truth", "series")}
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


# one world per worker thread (a lab's renderer belongs to the thread that made it), keyed by
# scenario: a worker process keeps its lab from one batch of trials to the next
_WORKER_WORLDS = threading.local()


def _register_kinds(kinds: dict) -> None:
    for name, kind in kinds.items():
        register_task_kind(name, kind)


def _worker(scenario: Scenario, skill_name: str, indices: list[int], seed: int, skill_options=None,
            calibration: LabCalibration | None = None) -> list[TrialResult]:
    key = repr((scenario, seed if calibration is not None else None))
    cached = getattr(_WORKER_WORLDS, "world", None)
    if cached is None or cached[0] != key:
        if cached is not None:
            cached[1].close()
        _WORKER_WORLDS.world = None
        _WORKER_WORLDS.world = (key, build_world(scenario, seed, calibration))
    world = _WORKER_WORLDS.world[1]
    return [run_trial(scenario, skill_name, i, seed, world, skill_options=skill_options)[0] for i in indices]


@dataclass(frozen=True)
class TrialJob:
    """A campaign's trials as an executor runs them (:class:`vismanip.bench.executors.TrialJob`):
    ``job(indices)`` in a worker (its cached lab), ``job.run_here(indices)`` in this process.
    ``kinds``: the task kinds registered here, registered again in the worker (a fresh process
    knows only the shipped ones)."""

    scenario: Scenario
    skill_name: str
    seed: int
    skill_options: dict[str, Any] | None = None
    calibration: LabCalibration | None = None
    kinds: dict[str, Any] = field(default_factory=dict)

    def __call__(self, indices: list[int]) -> list[TrialResult]:
        _register_kinds(self.kinds)
        return _worker(self.scenario, self.skill_name, list(indices), self.seed, self.skill_options, self.calibration)

    def run_here(self, indices) -> Iterator[TrialResult]:
        world = build_world(self.scenario, self.seed, self.calibration)
        try:
            for i in indices:
                yield run_trial(self.scenario, self.skill_name, i, self.seed, world, skill_options=self.skill_options)[0]
        finally:
            world.close()


@dataclass(frozen=True)
class _LinkJob:
    """Trials with the skill here and the arm in a spawned ``vismanip arm-server`` (in this
    process only: :class:`~vismanip.bench.executors.LocalExecutor` with one worker)."""

    link: Any  # LinkOptions
    skill_name: str
    seed: int
    skill_options: dict[str, Any] | None = None

    def __call__(self, indices: list[int]) -> list[TrialResult]:
        raise RuntimeError("a campaign across the link runs its trials in this process (one worker)")

    def run_here(self, indices) -> Iterator[TrialResult]:
        from .link_trial import ArmServerProcess, run_linked_trial

        with ArmServerProcess(self.link) as server:
            for i in indices:
                yield run_linked_trial(server, self.skill_name, i, self.seed, self.skill_options)


class CampaignInterrupted(KeyboardInterrupt):
    """A campaign stopped by Ctrl-C (a KeyboardInterrupt): ``done`` of ``total`` trials had
    finished, kept in ``trials_file`` (None: not kept)."""

    def __init__(self, done: int, total: int, trials_file: Path | None) -> None:
        super().__init__(f"campaign interrupted after {done} of {total} trials")
        self.done, self.total, self.trials_file = done, total, trials_file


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
    executor: dict[str, Any] = field(default_factory=lambda: {"name": "local"})  # where the trials ran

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

    def safety_summary(self) -> dict[str, Any]:
        """The safety monitor over the campaign (:mod:`vismanip.sim.safety`): the trials it stopped,
        the checks that found a violation (summed over trials) and how many trials it watched."""
        counts: dict[str, int] = {}
        watched = 0
        for t in self.per_trial:
            s = (t.metrics or {}).get("safety")
            if not s:
                continue
            watched += 1
            for k, v in s["counts"].items():
                counts[k] = counts.get(k, 0) + int(v)
        return {"safety_stops": sum(t.outcome == "SAFETY_STOP" for t in self.per_trial),
                "safety_violations": {k: v for k, v in counts.items() if v}, "safety_watched_trials": watched}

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
            "executor": self.executor,
            "task": self.task,
            "reasons": self.reasons(),
            "error_metric": kind.error_metric,
            "error_label": kind.error_label,
            "error_m_median": median_or_none(errors),
            "clipped_commands_total": int(sum(t.clipped_commands for t in self.per_trial)),
            **self.safety_summary(),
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


def _check_campaign_arguments(scenario: Scenario, skill_name: str, trials: int, workers: int, skill_options: dict | None,
                              trials_file, resume: bool, batch_size: int | None) -> None:
    """:func:`run_campaign`'s argument checks, each error naming its argument."""
    make_skill(skill_name, **(skill_options or {}))  # fail early on an unknown name or option
    check_skill_fits(skill_name, scenario.task)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials: expected an integer >= 1, got {trials!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
    if resume and trials_file is None:
        raise ValueError("resume: expected a trials_file to continue, got None")
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1):
        raise ValueError(f"batch_size: expected an integer >= 1 or None, got {batch_size!r}")


def _campaign_runner(skill_name: str, workers: int, link, executor: str | Executor, scheduler: str | None) -> Executor:
    """The executor a campaign's trials run on: one local process across a link (the trials go one
    after another against one arm server), the given executor object, or a new one by name."""
    if link is not None:
        if getattr(skill_class(skill_name), "uses_truth", False):
            raise ValueError(f"skill {skill_name!r} reads the ground truth (an oracle): it cannot run across the link")
        return LocalExecutor(1)
    if isinstance(executor, Executor):
        if scheduler is not None:
            raise ValueError(f"scheduler: give it to the executor object, got {scheduler!r} beside one")
        return executor
    return make_executor(executor, workers, scheduler)


def _read_back(journal: TrialJournal | None, trials: int) -> list[TrialResult]:
    """The trials a resumed campaign's journal already holds (none without a journal)."""
    if journal is None:
        return []
    results = [TrialResult(**d) for d in journal.finished.values()]
    if results:
        log.info("%s: %d of %d trials read back", journal.path, len(results), trials)
    return results


def _collect_trials(runner: Executor, job: Any, todo: list[int], batch_size: int, journal: TrialJournal | None,
                    results: list[TrialResult], trials: int, progress: Callable[[int, int], None] | None) -> None:
    """Run the trials ``todo`` on ``runner`` and append them to ``results`` (and to the journal, as
    each finishes), then sort ``results`` by trial index; the journal is closed in any case.

    Raises CampaignInterrupted on Ctrl-C, with the count of the finished trials.
    """
    if progress and results:
        progress(len(results), trials)
    try:
        with contextlib.closing(runner.run(job, todo, batch_size)) as finished:
            for tr in finished:
                if journal is not None:
                    tr = TrialResult(**journal.append(tr.as_dict()))
                results.append(tr)
                if progress:
                    progress(len(results), trials)
    except KeyboardInterrupt:
        raise CampaignInterrupted(len(results), trials, None if journal is None else journal.path) from None
    finally:
        if journal is not None:
            journal.close()
    results.sort(key=lambda r: r.index)


def run_campaign(
    scenario: Scenario | str,
    skill_name: str | None = None,
    trials: int = 100,
    seed: int = 0,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    skill_options: dict[str, Any] | None = None,
    link=None,
    executor: str | Executor = "local",
    scheduler: str | None = None,
    trials_file: str | Path | None = None,
    resume: bool = False,
    batch_size: int | None = None,
) -> CampaignResult:
    """Run ``trials`` episodes of ``scenario`` with ``skill_name`` (default: the scenario's).

    Parameters
    ----------
    workers : how many trials run at once (``local``: 1 runs in this process, more in spawned
        processes; ``dask``: the local cluster's workers).
    progress : called with (done, total) after each trial (done counts the trials read back
        from ``trials_file`` too).
    skill_options : keyword arguments of the skill's constructor (ablations).
    link : a :class:`vismanip.bench.link_trial.LinkOptions`: run the skill here and the arm in a
        ``vismanip arm-server`` process, joined by the UDP link (trials one after another;
        ``workers`` and ``executor`` are then ignored). None: skill and arm in one process.
    executor : ``"local"``, ``"dask"`` (:mod:`vismanip.bench.executors`) or an
        :class:`~vismanip.bench.executors.Executor`; the trials are the same on every executor.
    scheduler : with ``executor="dask"``, a running scheduler's address (``tcp://HOST:PORT``);
        None: a local cluster on 127.0.0.1.
    trials_file : keep every finished trial in this JSON-lines file as it finishes
        (:mod:`vismanip.bench.journal`); None: keep none. A new campaign refuses an existing file.
    resume : continue the campaign in ``trials_file``: the trials there are read back, not run
        again (refused when the file belongs to another campaign).
    batch_size : trials per task of a worker; default 1 with a ``trials_file`` (each trial
        reaches the file as it finishes), else up to 5 (fewer tasks to send).

    Raises
    ------
    CampaignInterrupted
        on Ctrl-C (a KeyboardInterrupt) while trials run: the workers are stopped, the trials in
        progress abandoned, the finished ones are in ``trials_file``.

    Notes
    -----
    With a ``trials_file``, every trial goes through the file's JSON round trip (arrays become
    lists: :func:`vismanip.bench.journal.plain`), so a resumed campaign equals an uninterrupted one.
    """
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    skill_name = skill_name or scenario.default_skill
    _check_campaign_arguments(scenario, skill_name, trials, workers, skill_options, trials_file, resume, batch_size)
    runner = _campaign_runner(skill_name, workers, link, executor, scheduler)
    header = campaign_header(scenario, skill_name, trials, seed, skill_options,
                             None if link is None else link.as_dict(), runner.as_dict())
    t0 = time.perf_counter()
    journal = None if trials_file is None else TrialJournal(trials_file, header, resume=resume)
    try:
        calibration = lab_calibration(scenario, seed)  # once per campaign seed (cached), before the workers start
    except BaseException:
        if journal is not None:
            journal.close()
        raise
    results = _read_back(journal, trials)
    todo = [i for i in range(trials) if journal is None or i not in journal.finished]
    if link is not None:
        job: Any = _LinkJob(link, skill_name, seed, skill_options)
    else:
        job = TrialJob(scenario, skill_name, seed, skill_options, calibration, dict(registered_task_kinds()))
    if batch_size is None:
        # small batches keep the load balanced; results are sorted by index afterwards
        batch_size = 1 if journal is not None else max(1, min(5, math.ceil(len(todo) / (4 * runner.workers))))
    _collect_trials(runner, job, todo, batch_size, journal, results, trials, progress)
    return CampaignResult(
        scenario=scenario.name, skill=skill_name, task=scenario.task, trials=trials, seed=seed, workers=runner.workers,
        successes=sum(r.success for r in results), wall_s=time.perf_counter() - t0, per_trial=results,
        skill_options=dict(skill_options or {}), link=None if link is None else link.as_dict(),
        calibration=calibration.as_dict() if calibration is not None else {"mode": "exact"}, executor=runner.as_dict(),
    )
