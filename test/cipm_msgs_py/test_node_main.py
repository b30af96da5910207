"""run_node: a stop signal after the node has finished cannot kill the exiting process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros


def test_a_sigint_after_the_node_finished_leaves_exit_code_0() -> None:
    """A node that ends by itself, then its runner's SIGINTs: the process still exits 0.

    The simulator ends by itself after the walk (exit_after_walk) while the runner stops the
    nodes; a SIGINT landing after the node's shutdown, also one during the interpreter's
    finalization (which puts the default handlers back), must not end the process by the
    signal (exit code -2). The SIGINTs come every 0.5 ms until the process is gone.
    """
    script = textwrap.dedent(
        """
        import sys
        from rclpy.node import Node
        from cipm_msgs_py.node_main import run_node

        class Quick(Node):
            def __init__(self):
                super().__init__("quick_node")

        code = run_node(Quick, [], spin=lambda node, executor, stop: None)
        print("finished", flush=True)
        sys.exit(code)
        """
    )
    codes = []
    for _ in range(5):
        process = subprocess.Popen([sys.executable, "-c", script], env=dict(os.environ),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert process.stdout is not None
        assert process.stdout.readline().strip() == "finished"
        while process.poll() is None:
            try:
                os.kill(process.pid, signal.SIGINT)  # the runner's stop, too late
            except ProcessLookupError:
                break
            time.sleep(0.0005)
        _, err = process.communicate(timeout=60)
        codes.append((process.returncode, err[-500:]))
    assert [code for code, _ in codes] == [0] * 5, codes
