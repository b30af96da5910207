"""The report's table, ratios, JSON/CSV summary and CLI on synthetic bags."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import report_synth as synth

from cipm_tools.report import load_run, main, run_report, summarize


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A CIPM run and a LIPM run of the same step, the LIPM torques twice the CIPM ones."""
    root = tmp_path_factory.mktemp("pair")
    cipm = synth.write_run_bag(root / "cipm_slow", model="cipm")
    lipm = synth.write_run_bag(root / "lipm_slow", model="lipm", effort_scale=2.0)
    return cipm, lipm


def test_ratio_of_each_torque_integral(pair: tuple[Path, Path], tmp_path: Path) -> None:
    """CIPM/LIPM is 0.5 for every torque integral when LIPM's torques are doubled."""
    result = run_report(pair, tmp_path, figures=False)
    (comparison,) = result.comparisons
    assert comparison.label == "cipm/lipm"
    torque_keys = [k for k in comparison.ratios if k.startswith("tau_int_")]
    assert len(torque_keys) == 18
    for key in torque_keys:
        assert comparison.ratios[key] == pytest.approx(0.5, rel=1e-12), key


def test_table_lists_runs_ratio_and_fall(pair: tuple[Path, Path], tmp_path: Path) -> None:
    """The table has a block for the step with both models, the ratio column and 'fell'."""
    table = run_report(pair, tmp_path, figures=False).table
    assert "S = 0.100 m, T = 0.80 s" in table
    header = next(line for line in table.splitlines() if line.startswith("quantity"))
    assert header.split()[1:] == ["cipm", "lipm", "cipm/lipm"]
    knee = next(line for line in table.splitlines() if "knee, SSP" in line)
    assert knee.split()[-1] == "0.5"
    fell = next(line for line in table.splitlines() if line.startswith("fell"))
    assert fell.split()[1:] == ["no", "no"]


def test_json_summary_matches_summaries(pair: tuple[Path, Path], tmp_path: Path) -> None:
    """summary.json holds every run's metrics as computed, and the ratios."""
    result = run_report(pair, tmp_path, figures=False)
    data = json.loads(result.files["json"].read_text())
    assert [r["model"] for r in data["runs"]] == ["cipm", "lipm"]
    direct = summarize(load_run(pair[0])).metrics()
    for key, value in direct.items():
        if value is None:
            assert data["runs"][0]["metrics"][key] is None, key
        else:
            assert data["runs"][0]["metrics"][key] == pytest.approx(value, rel=1e-12), key
    assert data["comparisons"][0]["ratios"]["tau_int_total_all_Nms"] == pytest.approx(0.5)


def test_csv_summary_rows(pair: tuple[Path, Path], tmp_path: Path) -> None:
    """summary.csv has one row per run plus one per ratio, with the same numbers."""
    result = run_report(pair, tmp_path, figures=False)
    with result.files["csv"].open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["model"] for r in rows] == ["cipm", "lipm", "cipm/lipm"]
    total = result.summaries[0].torque_integral[("total", "all")]
    assert float(rows[0]["tau_int_total_all_Nms"]) == pytest.approx(total, rel=1e-12)
    assert float(rows[2]["tau_int_knee_ssp_Nms"]) == pytest.approx(0.5, rel=1e-12)


def test_cli_reproduces_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI prints the same table that the library computes and exits 0 on complete walks."""
    bags = [
        synth.write_run_bag(tmp_path / f"{model}_slow", model=model, drop_sample=False)
        for model in ("cipm", "lipm")
    ]
    code = main([*map(str, bags), "--out", str(tmp_path / "out"), "--no-figures"])
    printed = capsys.readouterr().out
    assert code == 0
    assert run_report(bags, tmp_path / "again", figures=False).table in printed
    assert "walk incomplete" not in printed


@pytest.mark.parametrize(
    ("broken", "reason"),
    [
        ({"stop": 450}, "the simulation stopped at 0.898 s of the planned 1.198 s"),
        ({"stop": 200, "reference_stop": 201}, "the reference stops at 0.400 s in mid-walk"),
        ({}, "lost /joint_states samples (1 gaps)"),
    ],
)
def test_cli_fails_on_an_incomplete_walk(
    broken: dict[str, int], reason: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A walk that froze, whose plan was cut off, or that lost samples: exit 3 and why."""
    drop = not broken
    bag = synth.write_run_bag(tmp_path / "broken", drop_sample=drop, **broken)
    code = main([str(bag), "--out", str(tmp_path / "out"), "--no-figures"])
    out, err = capsys.readouterr()
    assert code == 3
    assert f"walk incomplete: broken: {reason}" in err
    assert reason in out  # the table says it too
    assert summarize(load_run(bag)).incomplete.startswith(reason)


def test_cli_missing_bag_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A bag path that does not exist gives exit code 2 and a message, no traceback."""
    code = main([str(tmp_path / "nope"), "--out", str(tmp_path / "out")])
    assert code == 2
    assert "nope" in capsys.readouterr().err


def test_model_inferred_without_metadata(tmp_path: Path) -> None:
    """Without custom_data, the constant reference COM height makes the run a LIPM run."""
    bag = synth.write_run_bag(tmp_path / "plain", with_meta=False)
    assert summarize(load_run(bag)).model == "lipm"


def test_each_gait_gets_its_own_block_and_ratio(tmp_path: Path) -> None:
    """Heel-toe runs of the same step form their own labelled block with their own ratio."""
    flat = [synth.write_run_bag(tmp_path / f"{m}_slow", model=m) for m in ("cipm", "lipm")]
    heel = [
        synth.write_run_bag(tmp_path / f"{m}_slow_heeltoe", model=m, feet="heeltoe",
                            effort_scale=2.0 if m == "lipm" else 1.0)
        for m in ("cipm", "lipm")
    ]
    result = run_report([*flat, *heel], tmp_path / "report", figures=False)
    assert [(c.feet, c.numerator) for c in result.comparisons] == [
        ("flat", "cipm_slow"), ("heeltoe", "cipm_slow_heeltoe")
    ]
    assert result.comparisons[1].ratios["tau_int_total_all_Nms"] == pytest.approx(0.5)
    assert result.comparisons[0].ratios["tau_int_total_all_Nms"] == pytest.approx(1.0)
    heads = [line for line in result.table.splitlines() if line.startswith("v = ")]
    assert heads == [
        "v = 0.125 m/s  (S = 0.100 m, T = 0.80 s)",
        "v = 0.125 m/s  (S = 0.100 m, T = 0.80 s, heel-strike and toe-off)",
    ]
    data = json.loads(result.files["json"].read_text())
    assert [r["feet"] for r in data["runs"]] == ["flat", "flat", "heeltoe", "heeltoe"]


def test_stance_knee_bend_is_measured_per_single_support(pair: tuple[Path, Path]) -> None:
    """Mid-stance and SSP-end knee bends come from the joint states of the stance leg."""
    from cipm_tools.report import phase_at, stance_knee_bend

    run = load_run(pair[0])
    bend = stance_knee_bend(run)
    phase = phase_at(run, run.joint_time)
    single = phase != 0
    assert single.any() and set(bend) == {"mid", "ends"}
    knee = {1: run.joint_names.index("l_knee"), 2: run.joint_names.index("r_knee")}
    values = [run.joint_position[k, knee[int(phase[k])]] for k in range(phase.size) if single[k]]
    assert min(values) - 1e-12 <= bend["mid"] <= max(values) + 1e-12
    metrics = summarize(run).metrics()
    assert metrics["stance_knee_mid_deg"] == pytest.approx(np.degrees(bend["mid"]))
