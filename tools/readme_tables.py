"""Every generated results table of the README, from its committed results files, in one command.

Usage::

    python tools/readme_tables.py            # check: exit 1 naming each table that differs from its files
    python tools/readme_tables.py --write    # regenerate every table in README.md from docs/results/

Each table is printed by its generator (``python tools/X.py --table`` or another of its
printing options: the generator reads the committed results files under docs/results/, each of
which records its command, seed and commit) and sits in the README between the markers::

    <!-- generated: python tools/X.py --table -->
    ...
    <!-- end generated -->

``tests/test_readme_tables.py`` runs the check, so a table that disagrees with its files fails CI.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
# each generator as run: a tool and its arguments (the README's marker names this command)
GENERATORS = ["tools/issue19_table.py --table", "tools/calibration_table.py --table", "tools/drop_campaign.py --table",
              "tools/deformable_compare.py --table", "tools/deformable_speed.py --table", "tools/executor_overhead.py --table",
              "tools/aerial_campaigns.py --table", "tools/deformable_campaigns.py", "tools/deformable_compare.py --occlusion-table",
              "tools/deformable_compare.py --occlusion-sweep-table", "tools/deformable_compare.py --mesh-table",
              "tools/deformable_force.py --table", "tools/speed_before_after.py --table",
              "tools/issue18_remeasure_table.py", "tools/safety_table.py"]
END = "<!-- end generated -->"


def start_marker(tool: str) -> str:
    return f"<!-- generated: python {tool} -->"


def generated_table(tool: str) -> str:
    """What ``python TOOL ARGS`` prints (run from the repository root), stripped."""
    import subprocess

    out = subprocess.run([sys.executable, *tool.split()], cwd=ROOT, capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        raise RuntimeError(f"python {tool} failed: {out.stderr.strip()[-500:]}")
    return out.stdout.strip()


def _block(tool: str) -> re.Pattern:
    # the block's lines, never reaching into the next block (an empty block is "START\nEND")
    return re.compile(re.escape(start_marker(tool)) + r"\n((?:(?!<!-- generated:).)*?)\n?" + re.escape(END), re.S)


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
        print(f"README.md's table differs from `python {tool}` (regenerate: python tools/readme_tables.py --write)")
    if not bad:
        print(f"README.md: all {len(GENERATORS)} generated tables agree with their results files")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
