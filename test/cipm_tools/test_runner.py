"""The cipm_walk runner: process group, walk detection, clean stop, failure reporting."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from fake_sim import torques
from ros_harness import CONFIG_DIR, python_node

from cipm_core.energy import integrate_offline
from cipm_core.errors import ParameterError
from cipm_msgs_py import names
from cipm_tools.runner import (
    NodeSpec,
    find_executable,
    main,
    run_walk,
)

HERE = Path(__file__).resolve().parent
STEPS = 1500
DT = 0.002


def _monitor(summary: Path) -> NodeSpec:
    return NodeSpec(
        name=names.ENERGY_MONITOR_NODE,
        package="cipm_sim_bridge",
        executable="energy_monitor_node",
        params_files=(CONFIG_DIR / "robot.yaml", CONFIG_DIR / "energy_monitor.yaml"),
        parameters={"summary_path": str(summary)},
    )


def test_run_walk_stops_at_the_planned_end_and_loses_no_sample(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """Monitor + fake clock master: exit codes 0, every sample integrated, offline totals."""
    summary = tmp_path / "energy.json"
    specs = [_monitor(summary), python_node(
        "fake_sim", HERE / "fake_sim.py", f"--steps={STEPS}", "--wait-states", "--plan",
        "--clock-subscribers=2",  # the runner's clock follower and the monitor's time source
    )]
    result = run_walk(specs, ros_env, tmp_path / "logs", idle=30.0, timeout=120.0)
    assert result.ok, (result.reason, result.incomplete, result.exit_codes)
    assert "planned end" in result.reason  # not the (30 s) idle clock
    assert result.exit_codes == {"fake_sim": 0, names.ENERGY_MONITOR_NODE: 0}
    assert result.sim_time == pytest.approx(STEPS * DT)
    data = json.loads(summary.read_text())
    assert (data["samples"], data["gaps"], data["duplicates"]) == (STEPS + 1, 0, 0)
    k = list(range(STEPS + 1))
    velocity, effort = torques(k, DT)  # type: ignore[arg-type]
    offline = integrate_offline([i * DT for i in k], velocity, effort)
    assert data["total"]["abs_torque_integral"] == pytest.approx(
        offline.total("abs_torque_integral"), rel=1e-9
    )


def test_a_walk_that_stops_before_its_plan_is_incomplete(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """A clock that goes idle without a plan that ended at rest: not ok, and it says why."""
    specs = [python_node("fake_sim", HERE / "fake_sim.py", f"--steps={STEPS}")]
    result = run_walk(specs, ros_env, tmp_path / "logs", idle=1.0, timeout=120.0)
    assert result.finished and not result.ok
    assert result.incomplete.startswith("froze at sim time"), result.incomplete
    assert result.to_dict()["incomplete"] == result.incomplete


def test_run_walk_stops_at_duration(ros_env: dict[str, str], tmp_path: Path) -> None:
    """With a duration the run ends once sim time reaches it."""
    specs = [python_node("fake_sim", HERE / "fake_sim.py", "--steps=2000")]
    result = run_walk(specs, ros_env, tmp_path / "logs", duration=1.0, timeout=60.0)
    assert result.ok, result.reason
    assert result.sim_time >= 1.0


def test_run_walk_reports_a_node_that_dies(ros_env: dict[str, str], tmp_path: Path) -> None:
    """A node exiting on its own with code 3 makes the run fail and names it."""
    specs = [
        python_node("fake_sim", HERE / "fake_sim.py", "--steps=100000"),
        NodeSpec(name="crasher", command=(sys.executable, "-c", "import sys; sys.exit(3)")),
    ]
    result = run_walk(specs, ros_env, tmp_path / "logs", timeout=60.0)
    assert not result.ok
    assert result.early_exits == {"crasher": 3}
    assert result.exit_codes["fake_sim"] == 0


def test_run_walk_fails_without_clock(ros_env: dict[str, str], tmp_path: Path) -> None:
    """No /clock within start_timeout is a failure, and the nodes are still stopped with 0."""
    summary = tmp_path / "energy.json"
    result = run_walk([_monitor(summary)], ros_env, tmp_path / "logs", start_timeout=2.0)
    assert not result.ok and not result.finished
    assert "no /clock" in result.reason
    assert result.exit_codes == {names.ENERGY_MONITOR_NODE: 0}


def test_find_executable_uses_the_interpreter_bin_dir() -> None:
    """In the virtual environment the console scripts sit next to the interpreter."""
    path = find_executable("cipm_sim_bridge", "energy_monitor_node")
    assert path.parent == Path(sys.executable).parent


def test_cli_rejects_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown model is an argparse error (exit 2); a missing config dir returns 2."""
    with pytest.raises(SystemExit) as exit_info:
        main(["--model", "zmp"])
    assert exit_info.value.code == 2
    assert main(["--config-dir", str(tmp_path), "--output-dir", str(tmp_path / "out")]) == 2
    assert "missing" in capsys.readouterr().err


def test_cli_rejects_bad_extra_parameter(tmp_path: Path) -> None:
    """-p must be NODE:NAME:=VALUE with a known node."""
    from cipm_tools.runner import _parse_extra

    assert _parse_extra(["sim_bridge_node:real_time_factor:=1.0"]) == {
        "sim_bridge_node": {"real_time_factor": "1.0"}
    }
    with pytest.raises(ParameterError):
        _parse_extra(["nobody:x:=1"])


def test_walk_specs_pass_the_launch_files_and_arguments(tmp_path: Path) -> None:
    """Each node gets robot.yaml then its own file, use_sim_time, and its argument."""
    from cipm_tools.runner import WALK_NODES, walk_specs

    specs = walk_specs("lipm", "fast", CONFIG_DIR, steps=6, summary_path=tmp_path / "e.json")
    assert [s.name for s in specs] == list(WALK_NODES)
    by_name = {s.name: s for s in specs}
    planner = by_name[names.PLANNER_NODE]
    assert [p.name for p in planner.params_files] == ["robot.yaml", "planner_fast.yaml"]
    argv = planner.argv()
    assert argv[0].endswith("planner_node")
    assert argv[1:].count("--params-file") == 2
    assert "model:=lipm" in argv and "gait.num_steps:=6" in argv and "use_sim_time:=true" in argv
    monitor = by_name[names.ENERGY_MONITOR_NODE].argv()
    assert f"summary_path:={tmp_path / 'e.json'}" in monitor
    with pytest.raises(ParameterError):
        walk_specs("zmp", "slow", CONFIG_DIR)
    with pytest.raises(ParameterError):
        walk_specs("cipm", "slow", CONFIG_DIR, steps=1)


def test_walk_specs_pass_the_engine_to_the_simulator_only_when_chosen() -> None:
    """engine="mujoco" becomes the bridge's -p engine:=mujoco; None leaves the YAML's.

    ``cipm_walk --engine`` takes only the engines of SimulationConfig, default none given.
    """
    from cipm_tools.runner import build_parser, walk_specs

    def bridge_argv(**kwargs: object) -> list[str]:
        specs = walk_specs("cipm", "slow", CONFIG_DIR, **kwargs)  # type: ignore[arg-type]
        return next(s for s in specs if s.name == names.SIM_BRIDGE_NODE).argv()

    assert "engine:=mujoco" in bridge_argv(engine="mujoco")
    assert not any(a.startswith("engine:=") for a in bridge_argv())
    with pytest.raises(ParameterError, match="pybullet, mujoco"):
        walk_specs("cipm", "slow", CONFIG_DIR, engine="ode")
    with pytest.raises(ParameterError, match="gui"):
        walk_specs("cipm", "slow", CONFIG_DIR, gui=True, engine="mujoco")
    assert build_parser().parse_args(["--engine", "mujoco"]).engine == "mujoco"
    assert build_parser().parse_args([]).engine is None
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--engine", "ode"])


def test_walk_specs_velocity_mode_adds_the_velocity_file(tmp_path: Path) -> None:
    """walk_mode velocity: the planner also reads planner_velocity.yaml.

    ``cipm_walk --velocity`` needs ``--duration`` (such a walk never ends by itself).
    """
    from cipm_tools.runner import walk_specs

    planner = next(s for s in walk_specs("cipm", "fast", CONFIG_DIR, walk_mode="velocity")
                   if s.name == names.PLANNER_NODE)
    assert [p.name for p in planner.params_files] == [
        "robot.yaml", "planner_fast.yaml", "planner_velocity.yaml"]
    with pytest.raises(ParameterError, match="walk_mode"):
        walk_specs("cipm", "fast", CONFIG_DIR, walk_mode="teleport")
    assert main(["--velocity", "--config-dir", str(CONFIG_DIR),
                 "--output-dir", str(tmp_path / "out")]) == 2


def test_walk_specs_add_the_state_publisher_only_with_tf() -> None:
    """--tf (tf=True) adds state_publisher_node last with its files; off by default."""
    from cipm_tools.runner import WALK_NODES, build_parser, walk_specs

    assert [s.name for s in walk_specs("cipm", "slow", CONFIG_DIR)] == list(WALK_NODES)
    specs = walk_specs("cipm", "slow", CONFIG_DIR, tf=True)
    assert [s.name for s in specs] == [*WALK_NODES, names.STATE_PUBLISHER_NODE]
    tf = specs[-1]
    assert (tf.package, tf.executable) == ("cipm_sim_bridge", "state_publisher_node")
    assert [p.name for p in tf.params_files] == ["robot.yaml", "state_publisher.yaml"]
    assert tf.parameters == {"use_sim_time": True}
    assert build_parser().parse_args(["--tf"]).tf
    assert not build_parser().parse_args([]).tf


def test_walk_specs_refuse_nodes_with_different_physics_steps() -> None:
    """A -p override that gives the planner another step than the simulator is refused."""
    from cipm_tools.runner import walk_specs

    with pytest.raises(ParameterError, match=r"planner_node gait\.dt = 0\.001 s"):
        walk_specs(
            "cipm", "slow", CONFIG_DIR, extra_parameters={names.PLANNER_NODE: {"gait.dt": 0.001}}
        )


def test_the_walk_begins_with_its_first_input_to_the_simulator() -> None:
    """ProgressWatch: no input until the bridge reports a chunk, a command or a plan end."""
    from types import SimpleNamespace

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from cipm_tools.runner import ProgressWatch

    def report(**values: str) -> DiagnosticArray:
        status = DiagnosticStatus(name=f"{names.SIM_BRIDGE_NODE}: walk")
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        return DiagnosticArray(status=[status])

    node = SimpleNamespace(create_subscription=lambda *args: None)
    watch = ProgressWatch(node, SimpleNamespace(last_advance_wall=float("nan")))  # type: ignore[arg-type]
    assert not watch.inputs_seen
    watch._on_diagnostics(report(**{
        "sim_time [s]": "0.100000", "commands_end [s]": "nan", "plan_end [s]": "nan",
        "chunks_taken": "0",
    }))
    assert not watch.inputs_seen and watch.bridge_reports == 1
    watch._on_diagnostics(report(**{"chunks_taken": "1"}))
    assert watch.inputs_seen
