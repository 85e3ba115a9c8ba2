"""``vismanip scenarios``: every name whole at 80 columns, each scenario's task kind and
default skill, what ``vismanip catch`` runs, and the task kinds each skill runs on (issue 18,
rough edges 10-11)."""

from vismanip.bench.scenario import scenario_names
from vismanip.cli import main
from vismanip.skills import skill_names


def test_scenarios_lists_whole_names_and_what_each_command_runs(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert max(len(line) for line in out.splitlines()) <= 80  # not a tty: rich's 80 columns
    first_cells = {line.split("│")[1].strip() for line in out.splitlines() if line.startswith("│")}
    assert set(scenario_names()) <= first_cells and set(skill_names()) <= first_cells
    text = " ".join(out.split())
    assert "standard │ catch, oracle: Panda" in text
    assert "`vismanip catch` runs catch-mono on a catch scenario and the default skill on the others" in text
    assert "│ oracle │ catch, stereo-catch │" in text and "│ hold │ any task │" in text
