"""Robot facts from the URDF only: RobotDimensions, GaitParameters and EnergyConfig defaults."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from urdf_variants import modified_urdf

from cipm_core.energy import EnergyConfig
from cipm_core.errors import ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    plan_walk,
)
from cipm_core.gait.parameters import ROBOT_FACT_FIELDS, robot_facts
from cipm_core.robot.description import (
    RobotDimensions,
    default_robot_dimensions,
    default_urdf_path,
    load_robot_description,
    load_robot_dimensions,
)


def test_dimensions_are_read_from_the_urdf_structure() -> None:
    """Mass = sum of the link masses, leg = thigh + shank joint offsets, hips, sole box."""
    description = load_robot_description()
    dims = default_robot_dimensions()
    assert dims.mass == math.fsum(link.mass for link in description.links.values())
    assert dims.mass == pytest.approx(description.total_mass, rel=1e-15)
    thigh = np.linalg.norm(description.joint("l_knee").origin_xyz)
    shank = np.linalg.norm(description.joint("l_ankle_pitch").origin_xyz)
    assert dims.leg_length == thigh + shank
    left, right = (description.joint(f"{s}_hip_roll").origin_xyz for s in "lr")
    assert dims.hip_width == float(np.linalg.norm(left - right))
    box = description.link("l_foot").box_size
    assert box is not None
    assert (dims.foot_length, dims.foot_width) == (box[0], box[1])
    assert load_robot_dimensions() == load_robot_dimensions("") == dims


def test_the_papers_robot_numbers() -> None:
    """Table I: 3.4 kg, thigh + shank 0.24 m, hip width 0.06 m; the sole 0.09 x 0.05 m."""
    dims = default_robot_dimensions()
    assert (dims.mass, dims.leg_length, dims.hip_width) == (3.4, 0.24, 0.06)
    assert (dims.foot_length, dims.foot_width) == (0.09, 0.05)


def test_library_defaults_are_the_urdfs() -> None:
    """GaitParameters() and EnergyConfig() take their robot facts from the default URDF."""
    gait = GaitParameters()
    dims = default_robot_dimensions()
    assert {name: getattr(gait, name) for name in ROBOT_FACT_FIELDS} == robot_facts(dims)
    assert EnergyConfig().robot_mass == dims.mass
    assert GaitParameters.for_robot(dims) == gait


def test_another_urdf_gives_other_facts(tmp_path: Path) -> None:
    """A modified URDF changes the mass, hip width and sole size the library uses."""
    dims = load_robot_dimensions(modified_urdf(tmp_path))
    base = default_robot_dimensions()
    assert dims.mass == pytest.approx(base.mass + 1.0, abs=1e-12)
    assert dims.hip_width == pytest.approx(0.08, abs=1e-15)
    assert (dims.foot_length, dims.foot_width) == (0.1, 0.06)
    assert dims.leg_length == base.leg_length
    gait = GaitParameters.for_robot(dims, step_length=0.08)
    assert (gait.mass, gait.foot_separation, gait.step_length) == (
        dims.mass, dims.hip_width, 0.08
    )
    assert GaitParameters().mass == base.mass  # the default is not changed by it


def test_for_robot_refuses_a_second_source(tmp_path: Path) -> None:
    """A robot fact given next to the robot is refused, naming it."""
    with pytest.raises(ParameterError, match="mass come from the robot description"):
        GaitParameters.for_robot(default_robot_dimensions(), mass=3.0)


def test_a_foot_without_a_box_is_refused(tmp_path: Path) -> None:
    """The sole size needs the foot link's collision box."""
    text = default_urdf_path().read_text(encoding="utf-8")
    start = text.index('<link name="l_foot">')
    collision = text.index("<collision>", start)
    end = text.index("</collision>", collision) + len("</collision>")
    path = tmp_path / "no_sole.urdf"
    path.write_text(text[:collision] + text[end:], encoding="utf-8")
    with pytest.raises(ParameterError, match="l_foot has no collision box"):
        RobotDimensions.from_description(load_robot_description(path))


@pytest.mark.parametrize("model", [LipmParameters(), CipmParameters(), IpmParameters()])
def test_walk_is_bitwise_the_walk_of_the_former_literal_defaults(model: object) -> None:
    """plan_walk with the URDF's defaults = plan_walk with the numbers formerly hard-coded."""
    literal = GaitParameters(
        mass=3.4, max_leg_length=0.24, foot_separation=0.06, foot_length=0.09, foot_width=0.05,
        num_steps=4,
    )
    from_urdf = GaitParameters(num_steps=4)
    assert from_urdf == literal
    a = plan_walk(from_urdf, model, feasibility=POINT_MASS_ONLY)  # type: ignore[arg-type]
    b = plan_walk(literal, model, feasibility=POINT_MASS_ONLY)  # type: ignore[arg-type]
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray):
            assert x.tobytes() == y.tobytes(), field.name
