"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def python_blocks() -> list[str]:
    """Every fenced ```python block of the README."""
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_readme_has_a_library_example() -> None:
    """The README documents the library with at least one Python example."""
    assert python_blocks()


def test_readme_python_examples_run(capsys) -> None:  # type: ignore[no-untyped-def]
    """Each Python block executes without error and prints its result."""
    for block in python_blocks():
        exec(compile(block, str(README), "exec"), {})  # noqa: S102
    assert "mean steady-step W" in capsys.readouterr().out
