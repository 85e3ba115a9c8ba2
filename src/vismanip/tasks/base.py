"""What every task kind provides, and the outcome it scores an episode with.

A *task kind* (``catch``, ``stereo-catch``, ``intercept``, ``toss``, ...) is one class in one
module of :mod:`vismanip.tasks`, modelled on dm_control's ``Task``. It holds everything a
scenario of that kind needs, in the order a campaign uses it:

1. :meth:`TaskKind.options` - the scenario's ``[task_options]`` table, validated;
2. :meth:`TaskKind.scene_hooks` - what the kind adds to the MuJoCo scene (objects, markers),
   or :meth:`TaskKind.make_world` - a lab of the kind's own (the aerial lab);
3. :meth:`TaskKind.sample` - one trial, drawn from the trial's random generator: an
   *episode task* (the throw, the cup's place, ...) that the task-agnostic runner
   (:func:`vismanip.sim.runner.run_episode`) drives through ``reset``, ``after_step`` and
   ``outcome`` (the :class:`~vismanip.sim.runner.EpisodeTask` protocol);
4. :meth:`TaskKind.skill_extras` - what skills are told beyond the runtime interfaces
   (``SkillContext.extras``);
5. :meth:`TaskKind.trial_metrics` and :meth:`TaskKind.summary` - the kind's own analysis of a
   finished trial and of a whole campaign (e.g. catching's prediction error against its bound).

The physical outcome of an episode is a :class:`TaskOutcome`: a member of the kind's
:class:`OutcomeKind` enum (what happened, e.g. ``CatchOutcome.HIT_RIM``) with its detail text,
and the kind's metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..config import from_dict
from ..errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from ..bench.scenario import Scenario
    from ..sim.runner import EpisodeResult, EpisodeTask

__all__ = ["OutcomeKind", "TaskOutcome", "TaskKind"]


class OutcomeKind(StrEnum):
    """Base of each task kind's outcome enum.

    A member's value is its reason text. A kind may have a member named ``SKILL_GAVE_UP``: a
    physical miss whose reason is the skill's own (``report["failure_reason"]``, the detail),
    and members whose text holds ``{detail}`` (e.g. "touched the {detail} first").

    >>> class Demo(OutcomeKind):
    ...     DONE = "done"
    ...     TOUCHED = "touched the {detail} first"
    ...     SKILL_GAVE_UP = "the skill gave up"
    >>> Demo.TOUCHED.describe("floor"), Demo.SKILL_GAVE_UP.describe("lost"), Demo.DONE.describe()
    ('touched the floor first', 'lost', 'done')
    """

    def describe(self, detail: str = "") -> str:
        """The reason text of this outcome with ``detail``."""
        if self.name == "SKILL_GAVE_UP":
            return detail
        return self.value.format(detail=detail) if "{detail}" in self.value else self.value


@dataclass(frozen=True)
class TaskOutcome:
    """The physical outcome of one episode.

    success : whether the task was done (scored from the physical state, never by the skill).
    kind : what happened, a member of the task kind's :class:`OutcomeKind` enum.
    detail : the text the kind's reason needs (the skill's own reason when
        ``kind.name == "SKILL_GAVE_UP"``), else "".
    metrics : the kind's metrics (JSON-friendly; the headline distance under
        :attr:`TaskKind.error_metric`).
    """

    success: bool
    kind: OutcomeKind
    detail: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def reason(self) -> str:
        """The outcome as one short text ("caught", "hit rim", "lost", ...)."""
        return self.kind.describe(self.detail)


class TaskKind:
    """One kind of task (see module doc). Subclasses set :attr:`name`, :attr:`options_type`
    and implement :meth:`sample`; the other steps have neutral defaults."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    #: the dataclass of the scenario's ``[task_options]`` table (None: the kind takes none)
    options_type: ClassVar[type | None] = None
    #: key of the headline distance in ``TaskOutcome.metrics`` (campaign tables show its median)
    error_metric: ClassVar[str] = "catch_error_m"
    #: how the campaign table names that distance
    error_label: ClassVar[str] = "catch error"

    def options(self, scenario: Scenario) -> Any:
        """The validated ``[task_options]`` of ``scenario`` (an :attr:`options_type`)."""
        if self.options_type is None:
            if scenario.task_options:
                raise ConfigError(
                    f"task_options: task kind {self.name!r} takes no options, got {sorted(scenario.task_options)}"
                )
            return None
        return from_dict(self.options_type, dict(scenario.task_options), "task_options")

    def make_world(self, scenario: Scenario) -> Any:
        """A lab of the kind's own (e.g. the aerial lab, :class:`vismanip.sim.aerial.AerialWorld`),
        or None (the default): the fixed-base lab of the scenario's arm, cameras and scene hooks
        (:class:`vismanip.sim.world.World`). A world of its own provides what the runner drives
        (:class:`vismanip.sim.runner.EpisodeTask` and ``run_episode``'s use of the world)."""
        return None

    def scene_hooks(self, scenario: Scenario) -> list:
        """MjSpec additions of this kind (callables ``hook(spec)``); none by default."""
        return []

    def sample(self, scenario: Scenario, rng: np.random.Generator) -> EpisodeTask:
        """One trial of ``scenario``, drawn with ``rng``: the episode task the runner drives."""
        raise NotImplementedError(f"task kind {self.name!r} does not implement sample()")

    def skill_extras(self, scenario: Scenario, task: EpisodeTask) -> dict[str, Any]:
        """``SkillContext.extras`` of an episode; nothing by default."""
        return {}

    def trial_metrics(self, scenario: Scenario, episode: EpisodeResult) -> dict[str, Any]:
        """Extra metrics of a finished trial (added to its ``metrics``); none by default."""
        return {}

    def summary(self, per_trial_metrics: list[dict[str, Any]]) -> dict[str, Any] | None:
        """The kind's campaign-level summary of its trials' metrics; None by default."""
        return None
