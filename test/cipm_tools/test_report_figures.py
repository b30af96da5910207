"""Fig. 5 and Fig. 6 from bags: written, non-empty, labelled axes with units, legends."""

from __future__ import annotations

from pathlib import Path

import pytest
import report_synth as synth

from cipm_tools.report import (
    RunData,
    RunSummary,
    com_paths_figure,
    joint_torques_figure,
    load_run,
    run_report,
    summarize,
)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[RunSummary, RunData]]:
    root = tmp_path_factory.mktemp("figs")
    out = []
    for model, scale in (("cipm", 1.0), ("lipm", 2.0)):
        data = load_run(synth.write_run_bag(root / model, model=model, effort_scale=scale))
        out.append((summarize(data), data))
    return out


def test_report_writes_png_figures(runs: list[tuple[RunSummary, RunData]], tmp_path: Path) -> None:
    """run_report writes both PNGs, each a real image of some size."""
    result = run_report([r[1].path for r in runs], tmp_path)
    for key in ("fig5", "fig6"):
        path = result.files[key]
        assert path.suffix == ".png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > 20_000


def test_fig5_axes_have_units_and_legends(runs: list[tuple[RunSummary, RunData]]) -> None:
    """Every Fig. 5 axis has x/y labels with units, a legend and one line per model path."""
    fig = com_paths_figure(runs)
    axes = fig.get_axes()
    assert len(axes) == 2
    for ax in axes:
        assert "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()
        legend = ax.get_legend()
        assert legend is not None
        texts = [t.get_text() for t in legend.get_texts()]
        assert any(t.startswith("CIPM") for t in texts) and any(
            t.startswith("LIPM") for t in texts
        )
    assert "Fig. 5" in fig.get_suptitle()


def test_fig6_shows_three_joints_in_model_colours(runs: list[tuple[RunSummary, RunData]]) -> None:
    """Fig. 6 has hip roll, hip pitch and knee rows in N·m, CIPM red and LIPM blue lines."""
    fig = joint_torques_figure(runs)
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == [
        "hip roll torque [N·m]",
        "hip pitch torque [N·m]",
        "knee torque [N·m]",
    ]
    assert axes[-1].get_xlabel() == "simulation time [s]"
    colours = {line.get_label(): line.get_color() for line in axes[0].get_lines()}
    assert colours == {"CIPM": "tab:red", "LIPM": "tab:blue"}
    for ax in axes:
        assert all(len(line.get_xdata()) > 10 for line in ax.get_lines())


def test_fig5_has_one_column_per_speed(tmp_path: Path) -> None:
    """Runs at two (S, T) give Fig. 5 two columns: top and side view for each speed."""
    two_speeds = []
    for model, length, period in (("cipm", 0.10, 0.8), ("lipm", 0.12, 0.6)):
        bag = synth.write_run_bag(
            tmp_path / f"{model}_{period}", model=model, step_length=length, step_period=period
        )
        data = load_run(bag)
        two_speeds.append((summarize(data), data))
    axes = com_paths_figure(two_speeds).get_axes()
    assert len(axes) == 4
    titles = [ax.get_title() for ax in axes]
    assert any("S = 0.10 m" in t for t in titles) and any("S = 0.12 m" in t for t in titles)
    assert all(ax.get_legend() is not None for ax in axes)
