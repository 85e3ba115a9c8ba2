"""``vismanip scenarios``: list the shipped scenarios (task kind, default skill) and the
registered skills (the task kinds each runs on)."""

from __future__ import annotations

import argparse

from rich.table import Table

from ..bench.scenario import load_scenario, scenario_names
from ..skills import SKILLS, best_catching_skill, skill_names, skill_task_kinds
from ._common import console
from ._text import finish_help

NAME = "scenarios"
HELP = "list the shipped scenarios and the available skills"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--show", metavar="SCENARIO", default=None, help="print one scenario's full configuration")
    finish_help(parser, __doc__)


def run(args: argparse.Namespace) -> int:
    if args.show:
        console.print(load_scenario(args.show))
        return 0
    names = scenario_names()
    # names never wrap or get cut at 80 columns (people type them); the descriptions wrap
    t = Table(title="scenarios", show_lines=True, caption="default skill: what `vismanip bench SCENARIO` runs; "
              f"`vismanip catch` runs {best_catching_skill()[0]} on a catch scenario and the default skill on the others")
    t.add_column("name", no_wrap=True, min_width=max(map(len, names)))
    t.add_column("task, default skill: description")
    for n in names:
        s = load_scenario(n)
        t.add_row(n, f"[bold]{s.task}[/], [bold]{s.default_skill}[/]: {s.description}")
    console.print(t)
    skills = skill_names()
    k = Table(title="skills")
    k.add_column("name", no_wrap=True, min_width=max(map(len, skills)))
    k.add_column("runs on", no_wrap=True)
    k.add_column("description")
    for n in skills:
        kinds = skill_task_kinds(n)
        k.add_row(n, "any task" if kinds is None else ", ".join(kinds), SKILLS[n][2])
    console.print(k)
    return 0
