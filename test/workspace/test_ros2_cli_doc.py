"""docs/ros2-cli.md is what tools/ros2_cli_session.py prints with the real ros2 CLI.

Skipped where no ROS 2 ``ros2`` command with this workspace's cipm_bringup is installed (the
project never needs one; see the tool's docstring).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TOOL = REPO / "tools" / "ros2_cli_session.py"
DOC = REPO / "docs" / "ros2-cli.md"

pytestmark = pytest.mark.slow


def _cli_with_workspace() -> bool:
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    return shutil.which("ros2") is not None and any(
        (Path(p) / "share" / "cipm_bringup").is_dir() for p in prefixes if p
    )


def test_the_document_exists_and_names_its_script() -> None:
    text = DOC.read_text()
    assert "tools/ros2_cli_session.py" in text and "$ ros2 launch" in text


@pytest.mark.skipif(not _cli_with_workspace(), reason="no ros2 CLI with a sourced cipm build")
def test_the_document_matches_the_session(ros_env: dict[str, str]) -> None:
    done = subprocess.run(
        [sys.executable, str(TOOL)], capture_output=True, text=True, timeout=900,
        env={**os.environ, **ros_env},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout == DOC.read_text()
