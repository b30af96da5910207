"""Library figures: Fig. 4 curves obey the models, the sweep ratio is what it says."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import CipmParameters, GaitParameters, LipmParameters
from cipm_tools.figures import (
    SizeSweep,
    fig4_curves,
    fig4_figure,
    library_sweep,
    save_figure,
    single_support_curves,
    sweep_figure,
    sweep_grid,
)

SLOW = GaitParameters(step_length=0.10, step_period=0.8)


def _fixed(gait: GaitParameters) -> tuple[float, float]:
    return 0.205, 0.207


def test_cipm_leg_varies_less_than_lipm() -> None:
    """CIPM's L(t) varies less than LIPM's (sagittal L is r), at the paper's slow walk."""
    lipm = single_support_curves(SLOW, LipmParameters(0.205))
    cipm = single_support_curves(SLOW, CipmParameters(0.207))
    assert cipm.length_variation < lipm.length_variation
    assert cipm.work < lipm.work


def test_lipm_leg_force_balances_gravity_on_average() -> None:
    """F along the leg is of the order of m g (a plausibility bound: within 10 %)."""
    lipm = single_support_curves(SLOW, LipmParameters(0.205))
    weight = SLOW.mass * SLOW.gravity
    assert np.all(np.abs(lipm.leg_force - weight) < 0.1 * weight)


def test_fig4_has_six_cases_with_axes_and_legends(tmp_path: Path) -> None:
    """Three step lengths x two periods; every axis labelled with units and a legend."""
    cases = fig4_curves(_fixed)
    assert len(cases) == 6
    fig = fig4_figure(cases)
    for ax in fig.get_axes():
        assert "[" in ax.get_ylabel()
        assert ax.get_legend() is not None
        assert len(ax.get_lines()) == 6
    assert "[s]" in fig.get_axes()[-1].get_xlabel()
    path = save_figure(fig, tmp_path / "fig4.png")
    assert path.stat().st_size > 20_000


def test_sweep_ratio_is_cipm_over_lipm() -> None:
    """ratio()[i, j] = cipm[j] / lipm[i]; the fair ratio is read at the rule's values."""
    hs = sweep_grid(0.205, 0.20, 0.21, 3)
    rs = sweep_grid(0.207, 0.20, 0.21, 3)
    sweep = library_sweep(SLOW, hs, rs, 0.205, 0.207)
    ratio = sweep.ratio()
    assert ratio.shape == (hs.size, rs.size)
    assert ratio[1, 2] == pytest.approx(sweep.cipm[2] / sweep.lipm[1])
    i, j = list(hs).index(0.205), list(rs).index(0.207)
    assert sweep.fair_ratio == pytest.approx(sweep.cipm[j] / sweep.lipm[i])


def test_sweep_rejects_rule_value_off_grid() -> None:
    """The rule's value must be a grid point, so the printed ratio is a computed one."""
    with pytest.raises(ParameterError, match="must be one of"):
        SizeSweep(
            0.1,
            0.8,
            "W [J]",
            "library",
            np.array([0.2, 0.21]),
            np.ones(2),
            np.array([0.2, 0.21]),
            np.ones(2),
            0.205,
            0.2,
        )


def test_sweep_figure_written(tmp_path: Path) -> None:
    """The sweep figure has a heat map per source plus the ratio-vs-h row, labelled."""
    hs = sweep_grid(0.205, 0.20, 0.21, 3)
    rs = sweep_grid(0.207, 0.20, 0.21, 3)
    lib = library_sweep(SLOW, hs, rs, 0.205, 0.207)
    sim = SizeSweep(
        0.1,
        0.8,
        "time integral of |torque| [N·m·s]",
        "simulation",
        hs,
        np.linspace(10, 12, hs.size),
        rs,
        np.linspace(9, 8, rs.size),
        0.205,
        0.207,
    )
    fig = sweep_figure([lib, sim], 15.0)
    labelled = [ax for ax in fig.get_axes() if ax.get_xlabel()]
    assert len(labelled) == 3
    assert all("[m]" in ax.get_xlabel() for ax in labelled)
    assert len(labelled[-1].get_lines()) >= 2
    assert save_figure(fig, tmp_path / "sweep.png").stat().st_size > 20_000
