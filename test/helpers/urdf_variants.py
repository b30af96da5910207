"""Modified copies of the project's URDF for tests that check values come from the URDF."""

from __future__ import annotations

from pathlib import Path

from cipm_core.robot.description import default_urdf_path

HEAVIER_BIPED = (
    ('<mass value="0.85"/>', '<mass value="1.85"/>'),  # torso +1 kg
    ('xyz="0 0.03 0"', 'xyz="0 0.04 0"'),  # left hip: hip width 0.08 m
    ('xyz="0 -0.03 0"', 'xyz="0 -0.04 0"'),  # right hip
    ('size="0.09 0.05 0.01"', 'size="0.1 0.06 0.01"'),  # both soles 0.10 x 0.06 m
)


def modified_urdf(directory: Path, edits: tuple[tuple[str, str], ...] = HEAVIER_BIPED) -> Path:
    """Write the project's URDF with text edits applied (each must match) and return its path.

    Args:
        directory: Where to write ``modified_biped.urdf``.
        edits: ``(old, new)`` replacements; default: a torso 1 kg heavier, hips 0.08 m apart
            and soles of 0.10 x 0.06 m.

    Returns:
        The file's path.
    """
    text = default_urdf_path().read_text(encoding="utf-8")
    for old, new in edits:
        assert old in text, f"{old!r} is not in the URDF"
        text = text.replace(old, new)
    path = directory / "modified_biped.urdf"
    path.write_text(text, encoding="utf-8")
    return path
