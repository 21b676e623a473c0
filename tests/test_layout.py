"""The package's shape: wings depend downward only, no flag outside cli/, the packed layout in one
module, and a light start for commands that need no kernel."""

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "flexarm"

# each wing may import only wings of a lower rank (docs/architecture.md)
RANKS = {"errors": 0, "choices": 0, "jit": 0, "files": 0, "native": 0, "native_build": 0,
         "arm": 1, "link": 2, "engine": 3, "codegen": 4, "sim": 5, "linear": 6, "control": 7,
         "studies": 8, "cli": 9}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts == ("__init__",):
            continue   # the package namespace re-exports the entry points lazily
        yield path, parts


def _wing(parts) -> str:
    return parts[0]


def _imported_wings(path: Path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            if node.module == "flexarm":
                names = [f"flexarm.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "flexarm" and len(parts) > 1:
                yield node.lineno, parts[1]


def test_every_module_is_in_a_wing():
    unknown = {_wing(parts) for _, parts in _modules()} - set(RANKS)
    assert not unknown, f"modules outside the wings of the dependency rule: {unknown}"


def test_no_import_points_up_a_wing():
    violations = []
    for path, parts in _modules():
        here = _wing(parts)
        for line, there in _imported_wings(path):
            if there == "__version__":
                continue
            if RANKS.get(there, 99) > RANKS[here]:
                violations.append(f"{path.relative_to(PACKAGE)}:{line} ({here}) imports {there}")
    assert not violations, "\n".join(violations)


def test_the_rule_test_catches_an_upward_import(tmp_path, monkeypatch):
    # the parser above must see a deferred import inside a function as well
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from flexarm.cli.text import out\n")
    assert list(_imported_wings(probe)) == [(2, "cli")]


def test_no_command_line_flag_outside_cli():
    flag = re.compile(r"""["'`]--[a-z][a-z-]+""")
    hits = [f"{path.relative_to(PACKAGE)}:{k + 1}: {line.strip()}"
            for path, parts in _modules() if _wing(parts) != "cli"
            for k, line in enumerate(path.read_text().splitlines()) if flag.search(line)]
    assert not hits, "\n".join(hits)


def test_only_the_layout_module_indexes_packed_columns_by_number():
    bare = re.compile(r"\b(ilink|flink|glob)\[[^\]]*\b\d+\]")
    hits = [f"{path.relative_to(PACKAGE)}:{k + 1}: {line.strip()}"
            for path, parts in _modules() if parts != ("engine", "layout")
            for k, line in enumerate(path.read_text().splitlines()) if bare.search(line)]
    assert not hits, "\n".join(hits)


def test_the_lagrangian_reference_is_not_installed():
    assert not (PACKAGE / "lagrange.py").exists()
    assert (Path(__file__).parent / "reference" / "lagrange.py").exists()


@pytest.mark.parametrize("command", [["check", "damaren1998"], ["examples"], ["--help"]])
def test_light_commands_load_neither_numba_nor_scipy(command):
    code = ("import sys; from flexarm.cli import main; main(%r); "
            "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'h5py') if m in sys.modules))"
            % (command,))
    env = dict(os.environ, PYTHONPATH=str(PACKAGE.parent))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120).stdout
    assert out.strip().splitlines()[-1] == "[]"
