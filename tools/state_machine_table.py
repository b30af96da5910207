"""Print (or check) the table of the online walk's states x commands in docs/state-machine.md.

The table is rendered from :data:`cipm_core.gait.walk_state.RULES`, so the docs and the code
cannot disagree: ``--check`` exits 1 when the table in the file is not the rendered one.

Run: .venv/bin/python tools/state_machine_table.py [--write | --check]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cipm_core.gait.walk_state import RULES, CommandKind, Effect, WalkState

DOC = Path(__file__).resolve().parent.parent / "docs" / "state-machine.md"
BEGIN = "<!-- table: rendered by tools/state_machine_table.py -->"
END = "<!-- end of table -->"


def render() -> str:
    """The markdown table: one row per state, one column per command."""
    kinds = list(CommandKind)
    lines = ["| state | " + " | ".join(k.value for k in kinds) + " |",
             "|---" * (len(kinds) + 1) + "|"]
    for state in WalkState:
        cells = []
        for kind in kinds:
            rule = RULES[(state, kind)]
            mark = "**refused**: " if rule.effect is Effect.REFUSED else ""
            cells.append(f"{mark}{rule.text}")
        lines.append(f"| {state.value} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table_in(text: str) -> str:
    """The table between the markers of ``text``."""
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip()


def main() -> int:
    """Print, write or check the table; the exit code (1: the doc differs)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help="rewrite the table in the doc")
    group.add_argument("--check", action="store_true", help="exit 1 if the doc differs")
    args = parser.parse_args()
    table = render()
    if args.write:
        text = DOC.read_text()
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1]
        DOC.write_text(f"{head}{BEGIN}\n{table}\n{END}{tail}")
        return 0
    if args.check:
        if table_in(DOC.read_text()) != table:
            print(f"{DOC} is not the table of RULES: run {sys.argv[0]} --write")
            return 1
        return 0
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
