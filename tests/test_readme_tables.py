"""The README's generated results tables agree with their committed results files (issue 18:
a table that disagrees with its file fails here). Each generator prints its table from
docs/results/; the README must contain it verbatim."""

import importlib.util
import io
import pathlib
from contextlib import redirect_stdout

import pytest

ROOT = pathlib.Path(__file__).parents[1]
GENERATORS = ["tools/issue19_table.py", "tools/calibration_table.py", "tools/drop_campaign.py", "tools/deformable_compare.py",
              "tools/deformable_speed.py", "tools/executor_overhead.py", "tools/aerial_campaigns.py"]


def _table(tool: str) -> str:
    spec = importlib.util.spec_from_file_location(pathlib.Path(tool).stem, ROOT / tool)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    buf = io.StringIO()
    with redirect_stdout(buf):
        (getattr(mod, "table", None) or mod.main)()  # a tool that also runs campaigns has table()
    return buf.getvalue().strip()


@pytest.mark.parametrize("tool", GENERATORS)
def test_the_readme_holds_the_table_its_results_files_give(tool):
    table = _table(tool)
    assert table.count("\n") >= 3, f"{tool} printed no rows: are its results files missing?"
    readme = (ROOT / "README.md").read_text()
    assert table in readme, f"README.md's table differs from `python {tool}`: regenerate it from docs/results/"
