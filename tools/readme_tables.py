"""Every generated results table of the README, from its committed results files, in one command.

Usage::

    python tools/readme_tables.py            # check: exit 1 naming each table that differs from its files
    python tools/readme_tables.py --write    # regenerate every table in README.md from docs/results/

Each table is printed by its generator (``python tools/X.py --table``: the generator reads the
committed results files under docs/results/, each of which records its command, seed and commit)
and sits in the README between the markers::

    <!-- generated: python tools/X.py --table -->
    ...
    <!-- end generated -->

``tests/test_readme_tables.py`` runs the check, so a table that disagrees with its files fails CI.
"""

from __future__ import annotations

import argparse
import importlib.util
import io
import pathlib
import re
import sys
from contextlib import redirect_stdout

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GENERATORS = ["tools/issue19_table.py", "tools/calibration_table.py", "tools/drop_campaign.py", "tools/deformable_compare.py",
              "tools/deformable_speed.py", "tools/executor_overhead.py", "tools/aerial_campaigns.py"]
END = "<!-- end generated -->"


def start_marker(tool: str) -> str:
    return f"<!-- generated: python {tool} --table -->"


def generated_table(tool: str) -> str:
    """What ``python TOOL --table`` prints (its ``table()``, else its ``main()``), stripped."""
    spec = importlib.util.spec_from_file_location(pathlib.Path(tool).stem, ROOT / tool)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    buf = io.StringIO()
    with redirect_stdout(buf):
        (getattr(mod, "table", None) or mod.main)()
    return buf.getvalue().strip()


def _block(tool: str) -> re.Pattern:
    return re.compile(re.escape(start_marker(tool)) + r"\n(.*?)\n" + re.escape(END), re.S)


def readme_block(text: str, tool: str) -> str | None:
    """The README's table of ``tool`` (between its markers), or None when it has no markers."""
    m = _block(tool).search(text)
    return None if m is None else m.group(1).strip()


def write(text: str) -> str:
    """``text`` with every generator's block replaced by its table; a table found verbatim
    without markers gets them."""
    for tool in GENERATORS:
        table = generated_table(tool)
        wrapped = f"{start_marker(tool)}\n{table}\n{END}"
        if _block(tool).search(text):
            text = _block(tool).sub(lambda _m, w=wrapped: w, text)
        elif table in text:
            text = text.replace(table, wrapped, 1)
        else:
            raise SystemExit(f"README.md has no block for {tool}: add the markers {start_marker(tool)!r} ... {END!r} "
                             "where the table goes")
    return text


def check(text: str) -> list[str]:
    """The generators whose README block is missing or differs from what they print now."""
    return [tool for tool in GENERATORS if readme_block(text, tool) != generated_table(tool)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="regenerate the tables in README.md (default: only check)")
    args = ap.parse_args()
    text = README.read_text()
    if args.write:
        new = write(text)
        README.write_text(new)
        print(f"README.md: {len(GENERATORS)} generated tables written" + ("" if new != text else " (no change)"))
        return 0
    bad = check(text)
    for tool in bad:
        print(f"README.md's table differs from `python {tool} --table` (regenerate: python tools/readme_tables.py --write)")
    if not bad:
        print(f"README.md: all {len(GENERATORS)} generated tables agree with their results files")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
