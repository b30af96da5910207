"""run_node: a stop signal after the node has finished cannot kill the exiting process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros


def test_a_sigint_after_the_node_finished_leaves_exit_code_0() -> None:
    """A node that ends by itself, then its runner's SIGINT: the process still exits 0.

    The simulator ends by itself after the walk (exit_after_walk) while the runner stops the
    nodes; a SIGINT landing after the node's shutdown used to end the process by the signal
    (exit code -2) under the default handler.
    """
    script = textwrap.dedent(
        """
        import os, signal, sys
        from rclpy.node import Node
        from cipm_msgs_py.node_main import run_node

        class Quick(Node):
            def __init__(self):
                super().__init__("quick_node")

        code = run_node(Quick, [], spin=lambda node, executor, stop: None)
        os.kill(os.getpid(), signal.SIGINT)  # the runner's stop, too late
        sys.exit(code)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], env=dict(os.environ),
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
