"""The README's table of issue 14's tracking campaigns (``vismanip bench SEQUENCE --skill
track-fem|track-cpd|track-rigid``), from docs/results/issue14_bench_*.json: one row per
campaign file. The same as ``python tools/deformable_compare.py --campaign-table`` (which also
prints the error against occlusion and mesh size); this file exists so that the README test
(tests/test_readme_tables.py) can check the table by its ``table()``."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def table() -> None:
    """Print the campaigns' table."""
    spec = importlib.util.spec_from_file_location("deformable_compare", Path(__file__).with_name("deformable_compare.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.campaign_table()


if __name__ == "__main__":
    table()
