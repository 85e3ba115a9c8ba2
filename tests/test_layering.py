"""The house rules of DESIGN.md: only sim/ and tasks/ import MuJoCo; dependencies point down."""

import subprocess
import sys

ALGORITHMS = ["camera", "vision", "features", "servo", "estimation", "robot", "planning", "runtime", "spatial", "config", "link"]


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_algorithm_layers_import_without_mujoco():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'mujoco' or name.startswith('mujoco.'):\n"
        "            raise ImportError('mujoco is blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import importlib, pkgutil\n"
        "import vismanip\n"
        f"for pkg in {ALGORITHMS!r}:\n"
        "    m = importlib.import_module('vismanip.' + pkg)\n"
        "    if hasattr(m, '__path__'):\n"
        "        for info in pkgutil.walk_packages(m.__path__, m.__name__ + '.'):\n"
        "            importlib.import_module(info.name)\n"
        "import vismanip.skills.oracle, vismanip.skills.catch_motion\n"
        "print('ok')\n"
    )
    r = _run(code)
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr


def test_only_sim_imports_mujoco():
    import pathlib

    import vismanip

    root = pathlib.Path(vismanip.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        rel = path.relative_to(root)
        if rel.parts[0] in ("sim", "tasks"):
            continue
        text = path.read_text()
        if "import mujoco" in text or "from mujoco" in text:
            offenders.append(str(rel))
    assert not offenders, offenders


# what each layer may import of the package's other layers (DESIGN.md, "The layers")
ALGORITHM_LAYERS = set(ALGORITHMS) - {"runtime", "spatial", "config", "link"}
CORE = {"spatial", "types", "errors", "config", "runtime"}
MAY_IMPORT = {
    "sim": CORE | ALGORITHM_LAYERS | {"sim"},
    "skills": CORE | ALGORITHM_LAYERS | {"skills"},
    "tasks": CORE | ALGORITHM_LAYERS | {"sim", "tasks"},
    "bench": CORE | ALGORITHM_LAYERS | {"sim", "skills", "tasks", "bench", "link"},
    "link": CORE | {"link"},  # the vision-to-control link: the runtime's messages on a wire, nothing else
}


def _imported_layers(path, root) -> set[str]:
    import ast

    rel = path.relative_to(root)
    package = ["vismanip", *rel.parts[:-1]]
    tree = ast.parse(path.read_text())
    typing_only = set()  # imports under `if TYPE_CHECKING:` are annotations, not dependencies
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only.update(id(n) for b in node.body for n in ast.walk(b))
    out = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            names = [name] + ([f"{name}.{a.name}" for a in node.names] if node.level and not node.module else [])
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for n in names:
            parts = n.split(".")
            if parts[0] == "vismanip" and len(parts) > 1:
                out.add(parts[1])
    return out


def test_dependencies_point_down():
    """sim and skills are siblings (neither imports the other); tasks sit on sim; bench on both."""
    import pathlib

    import vismanip

    root = pathlib.Path(vismanip.__file__).parent
    offenders = []
    for layer, allowed in MAY_IMPORT.items():
        for path in (root / layer).rglob("*.py"):
            bad = _imported_layers(path, root) - allowed
            if bad:
                offenders.append(f"{path.relative_to(root)} imports {sorted(bad)}")
    assert not offenders, offenders


def test_the_layer_check_sees_an_upward_import(tmp_path):
    """The checker itself: a skill importing the tasks layer is found."""
    pkg = tmp_path / "skills"
    pkg.mkdir()
    f = pkg / "bad.py"
    f.write_text(
        "from typing import TYPE_CHECKING\n"
        "from ..tasks.catch import CatchTask\n"
        "from .. import bench\n"
        "if TYPE_CHECKING:\n"
        "    from ..commands import catch\n"
    )
    assert _imported_layers(f, tmp_path) == {"tasks", "bench"}
