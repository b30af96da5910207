"""The one start-up check that every node of a walk uses the same physics step.

Three nodes hold the step under their own parameter name: the simulator steps by it, the
planner samples its pattern on it, the energy monitor detects gaps with it. They must agree
(a planner sampling at 1 ms feeding a 2 ms simulator would make the bridge interpolate a
pattern it was not planned for). :func:`resolved_time_step` reads what a node will get from
its parameter files and overrides, exactly as ``--ros-args --params-file ... -p ...`` orders
them; :func:`check_time_steps` refuses a set of nodes that disagree. ``cipm_walk`` and the
launch file call both before any node starts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from cipm_core.constants import PHYSICS_DT
from cipm_core.errors import ParameterError
from cipm_msgs_py import names

#: The parameter that holds the physics step, per node.
TIME_STEP_PARAMETERS: Mapping[str, str] = {
    names.SIM_BRIDGE_NODE: "dt",
    names.PLANNER_NODE: "gait.dt",
    names.ENERGY_MONITOR_NODE: "expected_dt",
}

_AGREEMENT = 1e-12  # [s] steps closer than this are the same step


def resolved_time_step(
    node: str,
    params_files: Iterable[str | Path] = (),
    overrides: Mapping[str, Any] | None = None,
) -> float:
    """The physics step a node will run with.

    Args:
        node: Node name, a key of :data:`TIME_STEP_PARAMETERS`.
        params_files: Its ROS parameter YAML files, in command-line order (later files win;
            ``/**`` sections apply to every node).
        overrides: Its ``-p name:=value`` parameters (win over the files).

    Returns:
        The step [s]: the last value given, else the default ``PHYSICS_DT``.

    Raises:
        ParameterError: For a node without a step parameter, or a value that is not a
            finite positive number.
    """
    if node not in TIME_STEP_PARAMETERS:
        raise ParameterError(
            f"node {node!r} has no physics-step parameter; known: {sorted(TIME_STEP_PARAMETERS)}"
        )
    name = TIME_STEP_PARAMETERS[node]
    value: Any = PHYSICS_DT
    for path in params_files:
        found = _file_parameters(Path(path), node)
        if name in found:
            value = found[name]
    if overrides and name in overrides:
        value = overrides[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and value > 0.0
    ):
        raise ParameterError(f"{node} {name} = {value!r} must be a finite number of seconds > 0")
    return float(value)


def _file_parameters(path: Path, node: str) -> dict[str, Any]:
    """The flattened parameters a ROS parameter file gives ``node`` (``/**`` first)."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"cannot read the parameter file {path}: {error}") from error
    if not isinstance(data, dict):
        raise ParameterError(f"parameter file {path} is not a mapping of node names")
    flat: dict[str, Any] = {}
    for key in ("/**", node, f"/{node}"):
        section = data.get(key)
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            flat.update(flatten_parameter_tree(section["ros__parameters"]))
    return flat


def flatten_parameter_tree(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """The ``ros__parameters`` tree of a YAML section as ``{"gait.dt": value, ...}``."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            flat.update(flatten_parameter_tree(value, name))
        else:
            flat[name] = value
    return flat


def check_time_steps(time_steps: Mapping[str, float]) -> None:
    """Refuse nodes that would run with different physics steps.

    Args:
        time_steps: The resolved step of each node [s].

    Raises:
        ParameterError: Naming every node's parameter and value when they differ.
    """
    values = list(time_steps.values())
    if all(abs(v - values[0]) <= _AGREEMENT for v in values):
        return
    listing = ", ".join(
        f"{node} {TIME_STEP_PARAMETERS.get(node, 'dt')} = {step:g} s"
        for node, step in time_steps.items()
    )
    raise ParameterError(
        f"the physics step must be the same in every node; got {listing}"
        " (set them all to sim_bridge_node's dt)"
    )
