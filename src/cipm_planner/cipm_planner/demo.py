"""Entry point of ``make demo`` (placeholder until the gait library lands)."""

from __future__ import annotations


def main() -> int:
    """Run the demo."""
    print("cipm demo: nothing to run yet")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
