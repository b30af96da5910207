#!/usr/bin/env python3
"""Count the test suite's tests and how many of them assert something.

Usage: .venv/bin/python tools/count_tests.py [--list-silent] [pytest args...]

* tests: the items ``pytest --collect-only -q`` collects (each parametrisation counts), with
  the repository's addopts switched off (``-o addopts=``) so that the count does not depend on
  the parallel runner.
* asserting tests: the collected items whose test function asserts: its body (nested
  functions and lambdas included) has an ``assert`` statement, a ``pytest.raises``,
  ``pytest.warns``, ``pytest.fail`` or ``pytest.approx`` call, a call of a function whose name
  starts with ``assert`` (``numpy.testing.assert_allclose`` and the like), or calls a helper
  that asserts.
  A helper is any function or method defined in a Python file under test/ (test modules,
  conftest.py, helper modules); it asserts when its body does, by the same rule, transitively.
  Calls are matched by name (``f(...)`` and ``x.f(...)`` both match a helper ``f``), so a call
  to an unrelated method that shares a helper's name counts too; the rule is reproducible,
  not a proof.
* The same two numbers for test function definitions (a parametrised function counts once).

``--list-silent`` also prints the collected items that do not assert by this rule.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEST_ROOT = REPO / "test"
ASSERTING_PYTEST_CALLS = {"raises", "warns", "fail", "approx", "deprecated_call"}


def call_name(node: ast.Call) -> str | None:
    """The called name: ``f`` for ``f(...)`` and ``x.y.f(...)``."""
    if isinstance(node.func, ast.Name):
        return node.func.id
    if isinstance(node.func, ast.Attribute):
        return node.func.attr
    return None


def is_pytest_assertion(node: ast.Call) -> bool:
    """``pytest.raises(...)``, ``pytest.warns(...)``, ``pytest.fail(...)`` and the like."""
    func = node.func
    return (
        isinstance(func, ast.Attribute)
        and isinstance(func.value, ast.Name)
        and func.value.id == "pytest"
        and func.attr in ASSERTING_PYTEST_CALLS
    )


class Body:
    """What one function's body does: asserts directly, and which names it calls."""

    def __init__(self, function: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
        self.asserts = False
        self.calls: set[str] = set()
        for node in ast.walk(function):
            if node is function:
                continue
            if isinstance(node, ast.Assert):
                self.asserts = True
            elif isinstance(node, ast.Call):
                name = call_name(node)
                if is_pytest_assertion(node) or (name or "").startswith("assert"):
                    self.asserts = True
                if name is not None:
                    self.calls.add(name)


def functions(tree: ast.Module) -> list[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """(qualified name, node) of the module's functions and class methods, nested ones too."""
    found: list[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                found.append((prefix + child.name, child))
                visit(child, prefix + child.name + ".")
            elif isinstance(child, ast.ClassDef):
                visit(child, prefix + child.name + "::")

    visit(tree, "")
    return found


def analyse(files: list[Path]) -> dict[tuple[str, str], bool]:
    """(file relative to the repo, qualified test name) -> whether the test asserts."""
    bodies: dict[tuple[str, str], Body] = {}
    by_name: dict[str, list[Body]] = defaultdict(list)
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        rel = path.relative_to(REPO).as_posix()
        for qualname, node in functions(tree):
            body = Body(node)
            bodies[(rel, qualname)] = body
            by_name[node.name].append(body)
    # Fixed point: a function asserts when it asserts itself or calls an asserting helper.
    asserting = {id(b) for b in bodies.values() if b.asserts}
    changed = True
    while changed:
        changed = False
        for body in bodies.values():
            if id(body) in asserting:
                continue
            if any(id(h) in asserting for name in body.calls for h in by_name.get(name, [])):
                asserting.add(id(body))
                changed = True
    return {key: id(body) in asserting for key, body in bodies.items()}


def collect(args: list[str]) -> list[str]:
    """Node ids of the collected tests."""
    command = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-o", "addopts=",
               "-p", "no:cacheprovider", *args]
    out = subprocess.run(command, cwd=REPO, capture_output=True, text=True, check=False)
    ids = [line for line in out.stdout.splitlines() if "::" in line and not line.startswith(" ")]
    if out.returncode != 0 or not ids:
        sys.stderr.write(out.stdout[-4000:] + out.stderr[-4000:])
        raise SystemExit(f"collection failed (pytest exit {out.returncode})")
    return ids


def main(argv: list[str]) -> int:
    """Print the counts (and with --list-silent the tests that do not assert)."""
    list_silent = "--list-silent" in argv
    args = [a for a in argv if a != "--list-silent"]
    ids = collect(args)
    verdicts = analyse(sorted(TEST_ROOT.rglob("*.py")))
    silent: list[str] = []
    definitions: dict[tuple[str, str], bool] = {}
    for node_id in ids:
        path, _, rest = node_id.partition("::")
        qualname = re.sub(r"\[.*\]$", "", rest)
        key = (path, qualname)
        if key not in verdicts:
            raise SystemExit(f"no source found for {node_id}")
        definitions[key] = verdicts[key]
        if not verdicts[key]:
            silent.append(node_id)
    print(f"tests collected:            {len(ids)}")
    print(f"asserting tests:            {len(ids) - len(silent)}")
    print(f"test functions:             {len(definitions)}")
    print(f"asserting test functions:   {sum(definitions.values())}")
    if list_silent:
        print("not asserting by this rule:")
        for node_id in silent:
            print(f"  {node_id}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
