"""The README's generated results tables agree with their committed results files (issue 18:
a table that disagrees with its file fails here). Each generator prints its table from
docs/results/; ``python tools/readme_tables.py --write`` puts it between its markers in the README."""

import importlib.util
import pathlib

import pytest

ROOT = pathlib.Path(__file__).parents[1]
_spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "tools" / "readme_tables.py")
readme_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readme_tables)


@pytest.mark.parametrize("tool", readme_tables.GENERATORS)
def test_the_readme_holds_the_table_its_results_files_give(tool):
    table = readme_tables.generated_table(tool)
    assert table.count("\n") >= 3, f"{tool} printed no rows: are its results files missing?"
    block = readme_tables.readme_block((ROOT / "README.md").read_text(), tool)
    assert block is not None, f"README.md lacks the markers of {tool}'s table"
    assert block == table, f"README.md's table differs from `python {tool}`: run python tools/readme_tables.py --write"


def test_the_check_sees_a_changed_number(tmp_path):
    text = (ROOT / "README.md").read_text()
    tool = readme_tables.GENERATORS[0]
    block = readme_tables.readme_block(text, tool)
    changed = text.replace(block, block.replace("|", "| 9", 1), 1)
    assert tool in readme_tables.check(changed) and tool not in readme_tables.check(text)
