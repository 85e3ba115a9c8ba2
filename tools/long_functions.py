"""List the functions longer than N lines (the def's whole extent, docstring included).

    python tools/long_functions.py src/vismanip 80
"""

import ast
import pathlib
import sys


def main() -> int:
    root, limit = pathlib.Path(sys.argv[1]), int(sys.argv[2])
    rows = []
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    rows.append((n, str(path), node.name))
    for row in sorted(rows, reverse=True):
        print(*row)
    print(len(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
