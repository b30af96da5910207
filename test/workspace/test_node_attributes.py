"""Node classes never overwrite rclpy.Node's own attributes (an executor reads them)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest
import rclpy.node

SRC = Path(__file__).resolve().parents[2] / "src"
NODE_MODULES = sorted(SRC.glob("*/*/*_node.py"))
_ASSIGNED = re.compile(r"self\.(_?[A-Za-z]\w*)\s*(?::[^=]+)?=(?!=)")


def _rclpy_node_attributes() -> set[str]:
    source = inspect.getsource(rclpy.node.Node)
    return set(_ASSIGNED.findall(source)) | {n for n in dir(rclpy.node.Node) if n.startswith("_")}


@pytest.mark.parametrize("module", NODE_MODULES, ids=lambda p: p.stem)
def test_node_attributes_do_not_shadow_rclpy(module: Path) -> None:
    """E.g. ``self._subscriptions = ...`` hid the time source from the executor's wait set."""
    ours = set(_ASSIGNED.findall(module.read_text(encoding="utf-8")))
    clashes = sorted(ours & _rclpy_node_attributes() - {"__init__"})
    assert not clashes, f"{module.name} assigns rclpy.Node attributes {clashes}"


def test_the_check_sees_a_clash() -> None:
    """The pattern finds the assignment that once slipped through."""
    assert "_subscriptions" in set(_ASSIGNED.findall("self._subscriptions = subscribe(x)"))
    assert "_subscriptions" in _rclpy_node_attributes()
