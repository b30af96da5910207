"""cipm_walk: run the four-node walk without ros2 launch (this machine, CI).

Starts the installed executables ``sim_bridge_node``, ``planner_node``, ``ik_node`` and
``energy_monitor_node`` as separate processes with the same YAML files walk.launch.py uses
(``--ros-args --params-file robot.yaml --params-file <node>.yaml -p use_sim_time:=true ...``;
the simulator, the clock master, takes use_sim_time from its file),
watches ``/clock`` until the walk is over, waits until the energy monitor has integrated the
last joint state, stops every node with SIGINT (the energy monitor last, so it drains and
writes its summary), and returns non-zero if any node failed (early exit or a non-zero exit
code) or the walk did not finish within the timeout.

With ``--tf`` it also starts ``state_publisher_node`` (/tf and /tf_static for RViz or Foxglove,
fixed frame ``odom``); it is off by default, so a walk costs the same CPU as without it.

The walk is over when sim time reaches ``--duration`` or, without it, when the simulation
reached the end of a plan that ends at rest (with ``--exit-after-walk``, the default, the
simulator then ends by itself, exit 0, and the runner stops the others; with
``--no-exit-after-walk`` the simulation goes on, the robot standing, until Ctrl-C). A walk that
makes no progress is frozen: for ``--idle`` wall seconds neither ``/clock`` advanced nor did
the simulator's inputs (in sim time the commands' end, the plan's end, the energy monitor's last
sample, and the count of chunks taken, as the bridge reports them on ``/diagnostics`` every
second while it waits), so a pipeline that is slow under load or flooded is not frozen, and a
simulator that stopped (or is stopped), or one whose chunks stopped coming, is. The rule
starts with the walk: until the simulator has its first input, or its clock moves on after the
start-up jump, the nodes are still starting (a planner checking its gait on the robot) and get
the start timeout (60 s) instead. A node that ends by itself is named with its exit code.

Executables are resolved from, in order: ``<prefix>/lib/<package>/<name>`` for every prefix in
``AMENT_PREFIX_PATH`` (a sourced colcon install), ``--install-base`` if given, the directory of
the running Python interpreter (a virtual environment's ``bin``), then ``PATH``.

The process helpers (:class:`NodeSpec`, :class:`NodeProcess`, :class:`ProcessGroup`) are also
what the ROS integration tests use to start and stop nodes.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from trajectory_msgs.msg import MultiDOFJointTrajectory

from cipm_core.errors import CipmError, ParameterError
from cipm_core.gait.registry import MODEL_NAMES, model_spec
from cipm_msgs_py import names
from cipm_msgs_py.fastcdr import reference_chunk_from_cdr
from cipm_msgs_py.qos import qos_for
from cipm_msgs_py.time_step import TIME_STEP_PARAMETERS, check_time_steps, resolved_time_step
from cipm_sim_bridge.backend import ENGINES
from cipm_tools.clock import ClockFollower
from cipm_tools.walk_check import fell, tilt_from_quaternion, walk_end_reason

PACKAGE_OF = {
    names.SIM_BRIDGE_NODE: "cipm_sim_bridge",
    names.PLANNER_NODE: "cipm_planner",
    names.IK_NODE: "cipm_planner",
    names.ENERGY_MONITOR_NODE: "cipm_sim_bridge",
    names.STATE_PUBLISHER_NODE: "cipm_sim_bridge",
}
# Start order; they are stopped in the reverse of it except the energy monitor, which is
# stopped last so it can integrate every sample the simulator sent.
WALK_NODES = (
    names.ENERGY_MONITOR_NODE,
    names.SIM_BRIDGE_NODE,
    names.IK_NODE,
    names.PLANNER_NODE,
)
# The opt-in node of --tf (walk_specs(tf=True)), started after WALK_NODES.
TF_NODE = names.STATE_PUBLISHER_NODE
MODEL_PARAMETER = "model"  # planner_node
STEPS_PARAMETER = "gait.num_steps"  # planner_node
GUI_PARAMETER = "gui"  # sim_bridge_node
ENGINE_PARAMETER = "engine"  # sim_bridge_node: pybullet | mujoco (SimulationConfig.engine)
EXIT_AFTER_WALK_PARAMETER = "exit_after_walk"  # sim_bridge_node
SUMMARY_PARAMETER = "summary_path"  # energy_monitor_node


class RunnerError(CipmError):
    """The runner could not find an executable or a config file, or a node failed."""


def describe_exit(code: int) -> str:
    """An exit code in words: ``exit code 3``, ``killed by SIGKILL (exit code -9)``."""
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"killed by {name} (exit code {code})"
    return f"exit code {code}"


def describe_exits(codes: Mapping[str, int]) -> str:
    """Nodes and their exit codes in words, e.g. ``ik_node ended by itself: exit code 1``."""
    return "; ".join(f"{name} ended by itself: {describe_exit(code)}"
                     for name, code in codes.items())


def find_executable(
    package: str, name: str, install_base: str | os.PathLike[str] | None = None
) -> Path:
    """Locate an installed node executable.

    Args:
        package: ROS package that installs it.
        name: Console-script name.
        install_base: A colcon install directory to look in (``<base>/<package>/lib/...``
            for an isolated install, ``<base>/lib/...`` for a merged one).

    Returns:
        Path of the executable.

    Raises:
        RunnerError: If it is not found anywhere (the message lists where it looked).
    """
    candidates: list[Path] = []
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidates.append(Path(prefix) / "lib" / package / name)
    if install_base is not None:
        base = Path(install_base)
        candidates += [base / package / "lib" / package / name, base / "lib" / package / name]
    candidates.append(Path(sys.executable).parent / name)
    for candidate in candidates:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which(name)
    if found:
        return Path(found)
    raise RunnerError(
        f"executable {name} of {package} not found; looked in {[str(c) for c in candidates]}"
        " and PATH (build with colcon and source install/setup.sh, or pip install -e)"
    )


def find_config_dir(install_base: str | os.PathLike[str] | None = None) -> Path:
    """Locate the directory of the walk's YAML files.

    Looks in ``share/cipm_bringup/config`` of every ``AMENT_PREFIX_PATH`` prefix and of
    ``install_base``, then in the source checkout's ``config/`` next to ``src/``.

    Args:
        install_base: A colcon install directory to look in.

    Returns:
        The directory.

    Raises:
        RunnerError: If no directory holds ``energy_monitor.yaml``.
    """
    candidates: list[Path] = []
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidates.append(Path(prefix) / "share" / "cipm_bringup" / "config")
    if install_base is not None:
        base = Path(install_base)
        candidates += [
            base / "cipm_bringup" / "share" / "cipm_bringup" / "config",
            base / "share" / "cipm_bringup" / "config",
        ]
    candidates.append(Path(__file__).resolve().parents[3] / "config")
    for candidate in candidates:
        if (candidate / "energy_monitor.yaml").is_file():
            return candidate
    raise RunnerError(f"no config directory found; looked in {[str(c) for c in candidates]}")


def ros_environment(
    domain_id: int | None = None, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """Environment for node processes: localhost discovery, Fast DDS, an optional domain.

    Args:
        domain_id: ROS_DOMAIN_ID (0..101 for the default port mapping), or ``None`` to keep
            the base environment's.
        base: Environment to start from (default ``os.environ``).

    Returns:
        The environment.

    Raises:
        ParameterError: If the domain id is outside 0..101.
    """
    env = dict(os.environ if base is None else base)
    if domain_id is not None:
        if not 0 <= domain_id <= 101:
            raise ParameterError(f"domain id {domain_id} outside 0..101")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy, conflicts with the range
    env["PYTHONUNBUFFERED"] = "1"
    return env


def claim_domain_id(first: int = 1, last: int = 101) -> tuple[int, IO[str]]:
    """A ROS_DOMAIN_ID no other cipm run on this machine holds, with its lock.

    The domain is held by an exclusive flock on ``/tmp/cipm_ros_domain_<id>.lock`` for as
    long as the returned file stays open, so concurrent test runs, benchmarks and demos never
    share a DDS domain. The search starts at a pid-derived domain.

    Args:
        first: Lowest domain id to use.
        last: Highest domain id to use.

    Returns:
        The domain id and the open lock file (close it to release the domain).

    Raises:
        ParameterError: If the range is empty or outside 0..232, or every domain in it is
            held.
    """
    if not 0 <= first <= last <= 232:
        raise ParameterError(f"domain range {first}..{last} must lie within 0..232")
    count = last - first + 1
    start = os.getpid() % count
    for offset in range(count):
        domain = first + (start + offset) % count
        handle = open(f"/tmp/cipm_ros_domain_{domain}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise ParameterError(f"every ROS domain in {first}..{last} is held by another cipm run")


def _parameter_text(value: Any) -> str:
    """Format a value for ``-p name:=value`` (YAML syntax, as ros2 run expects).

    Strings pass verbatim (so text from the command line keeps its YAML meaning).
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_parameter_text(v) for v in value) + "]"
    return repr(value)


@dataclass(frozen=True)
class NodeSpec:
    """How to start one node process.

    Attributes:
        name: Node name (also the log file name).
        package: ROS package of the executable.
        executable: Console-script name.
        params_files: YAML files passed with ``--params-file``, in order.
        parameters: Single parameters passed with ``-p name:=value`` (after the files).
        command: Explicit command that replaces the executable lookup (tests, fakes); the
            ROS arguments are appended to it.
    """

    name: str
    package: str = ""
    executable: str = ""
    params_files: tuple[Path, ...] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)
    command: tuple[str, ...] = ()

    def argv(self, install_base: str | os.PathLike[str] | None = None) -> list[str]:
        """Full command line.

        Raises:
            RunnerError: If the executable cannot be found.
        """
        head = (
            list(self.command)
            if self.command
            else [str(find_executable(self.package, self.executable or self.name, install_base))]
        )
        ros_args: list[str] = []
        for path in self.params_files:
            ros_args += ["--params-file", str(path)]
        for key, value in self.parameters.items():
            ros_args += ["-p", f"{key}:={_parameter_text(value)}"]
        return head + (["--ros-args", *ros_args] if ros_args else [])


class NodeProcess:
    """One running node process with its output in a log file.

    Args:
        spec: What to start.
        env: Environment.
        log_dir: Directory of ``<name>.log`` (stdout and stderr); None to inherit the
            terminal.
        install_base: A colcon install directory to resolve the executable in.
    """

    def __init__(
        self,
        spec: NodeSpec,
        env: Mapping[str, str],
        log_dir: Path | None = None,
        install_base: str | os.PathLike[str] | None = None,
    ) -> None:
        self.spec = spec
        self.argv = spec.argv(install_base)
        self.log_path: Path | None = None
        self._log: IO[bytes] | None = None
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
            self.log_path = log_dir / f"{spec.name}.log"
            self._log = self.log_path.open("wb")
        self.popen = subprocess.Popen(
            self.argv,
            env=dict(env),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT if self._log is not None else None,
        )
        self.returncode: int | None = None

    @property
    def pid(self) -> int:
        """Process id."""
        return self.popen.pid

    def poll(self) -> int | None:
        """Exit code if the process has ended, else None."""
        code = self.popen.poll()
        if code is not None:
            self._finish(code)
        return code

    def interrupt(self) -> None:
        """Send SIGINT (a no-op if the process has ended)."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)

    def wait(self, timeout: float) -> int | None:
        """Wait for the exit; None on timeout."""
        try:
            code = self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        self._finish(code)
        return code

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, wait up to ``timeout`` s, then SIGKILL; returns the exit code.

        A process that had to be killed reports its (negative) kill code, so it counts as
        failed.
        """
        self.interrupt()
        code = self.wait(timeout)
        if code is None:
            self.popen.kill()
            code = self.popen.wait()
            self._finish(code)
        return code

    def log_text(self) -> str:
        """The process output so far (empty if it went to the terminal)."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        return self.log_path.read_text(errors="replace")

    def _finish(self, code: int) -> None:
        self.returncode = code
        if self._log is not None and not self._log.closed:
            self._log.close()


class ProcessGroup:
    """Node processes started together and stopped together (a context manager).

    Args:
        env: Environment of every process.
        log_dir: Directory of the per-node log files; None to inherit the terminal.
        install_base: A colcon install directory to resolve executables in.
    """

    def __init__(
        self,
        env: Mapping[str, str],
        log_dir: Path | None = None,
        install_base: str | os.PathLike[str] | None = None,
    ) -> None:
        self.env = dict(env)
        self.log_dir = log_dir
        self.install_base = install_base
        self.processes: dict[str, NodeProcess] = {}

    def start(self, spec: NodeSpec) -> NodeProcess:
        """Start one node.

        Raises:
            RunnerError: If a node of that name runs already or its executable is missing.
        """
        if spec.name in self.processes:
            raise RunnerError(f"node {spec.name} started twice")
        process = NodeProcess(spec, self.env, self.log_dir, self.install_base)
        self.processes[spec.name] = process
        return process

    def exited(self) -> dict[str, int]:
        """Processes that have ended, with their exit codes."""
        result = {}
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None:
                result[name] = code
        return result

    def stop(self, order: Iterable[str] | None = None, timeout: float = 10.0) -> dict[str, int]:
        """SIGINT the nodes one after another (each waited for) and collect exit codes.

        Args:
            order: Node names in stopping order; the default is the reverse start order.
                Nodes not named are stopped afterwards.
            timeout: Per-node wait before SIGKILL [s].

        Returns:
            Exit code per node.
        """
        names_in_order = list(order) if order is not None else list(reversed(self.processes))
        names_in_order += [n for n in reversed(self.processes) if n not in names_in_order]
        return {
            name: self.processes[name].stop(timeout)
            for name in names_in_order
            if name in self.processes
        }

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def walk_specs(
    model: str,
    speed: str,
    config_dir: Path,
    steps: int | None = None,
    gui: bool = False,
    summary_path: Path | None = None,
    extra_parameters: Mapping[str, Mapping[str, Any]] | None = None,
    tf: bool = False,
    feet: str = "flat",
    walk_mode: str = "steps",
    exit_after_walk: bool = True,
    engine: str | None = None,
) -> list[NodeSpec]:
    """The four walk nodes with the launch file's configuration (and /tf's, on request).

    Args:
        model: ``lipm``, ``cipm`` or ``ipm``.
        speed: Gait preset, ``slow`` or ``fast``.
        config_dir: Directory of the YAML files.
        steps: Number of steps for the planner; None keeps the preset's.
        gui: Open the PyBullet window.
        summary_path: Energy summary JSON file; None for none.
        extra_parameters: More ``-p`` parameters per node name.
        tf: Also start ``state_publisher_node`` (:data:`TF_NODE`: /tf and /tf_static), last.
        feet: ``flat`` (the paper's) or ``heeltoe``: the planner also reads
            ``planner_heeltoe.yaml`` (heel-strike and toe-off), after its speed preset, and
            the simulator ``sim_bridge_heeltoe.yaml`` (the feet's contact for that gait).
        walk_mode: ``steps`` (the fixed walk) or ``velocity``: the planner also reads
            ``planner_velocity.yaml`` (stand until /cmd_vel, one step ahead).
        exit_after_walk: The simulator's ``exit_after_walk``: it ends (exit 0) at the walk's
            end; False: the simulation goes on, the robot standing.
        engine: The simulator's physics engine (its ``engine`` parameter, one of
            :data:`cipm_sim_bridge.backend.ENGINES`); None leaves it to the YAML files
            (PyBullet).

    Returns:
        The specs in start order (``WALK_NODES``, then ``TF_NODE`` if ``tf``).

    Raises:
        ParameterError: On an unknown model or speed, steps < 2, or nodes whose files and
            overrides give them different physics steps (:mod:`cipm_msgs_py.time_step`).
        RunnerError: If a config file is missing.
    """
    model_spec(model)  # ParameterError for a model not in the registry
    if speed not in names.SPEEDS:
        raise ParameterError(f"speed preset {speed!r} unknown; allowed: {names.SPEEDS}")
    if steps is not None and steps < 2:
        raise ParameterError(f"steps {steps} is not allowed; a walk needs >= 2 steps")
    if feet not in names.FEET:
        raise ParameterError(f"feet {feet!r} unknown; allowed: {names.FEET}")
    if walk_mode not in names.WALK_MODES:
        raise ParameterError(f"walk_mode {walk_mode!r} unknown; allowed: {names.WALK_MODES}")
    if engine is not None and engine not in ENGINES:
        raise ParameterError(f"engine {engine!r} unknown; allowed: {', '.join(ENGINES)}")
    if engine is not None and engine != "pybullet" and gui:
        raise ParameterError(f"--gui needs engine 'pybullet'; the {engine} backend is headless")
    specs = []
    for node in (*WALK_NODES, *((TF_NODE,) if tf else ())):
        files = []
        for name in names.config_files(node, speed, feet, walk_mode):
            path = config_dir / name
            if not path.is_file():
                raise RunnerError(f"config file {path} for {node} is missing")
            files.append(path)
        # The clock master's own use_sim_time is left to its YAML file.
        parameters: dict[str, Any] = {}
        if node != names.SIM_BRIDGE_NODE:
            parameters["use_sim_time"] = True
        if node == names.PLANNER_NODE:
            parameters[MODEL_PARAMETER] = model
            if steps is not None:
                parameters[STEPS_PARAMETER] = steps
        if node == names.SIM_BRIDGE_NODE and gui:
            parameters[GUI_PARAMETER] = True
        if node == names.SIM_BRIDGE_NODE and engine is not None:
            parameters[ENGINE_PARAMETER] = engine
        if node == names.SIM_BRIDGE_NODE:
            parameters[EXIT_AFTER_WALK_PARAMETER] = exit_after_walk
        if node == names.ENERGY_MONITOR_NODE and summary_path is not None:
            parameters[SUMMARY_PARAMETER] = str(summary_path)
        parameters.update((extra_parameters or {}).get(node, {}))
        specs.append(
            NodeSpec(
                name=node,
                package=PACKAGE_OF[node],
                executable=node,
                params_files=tuple(files),
                parameters=parameters,
            )
        )
    check_time_steps(
        {
            spec.name: resolved_time_step(spec.name, spec.params_files, spec.parameters)
            for spec in specs
            if spec.name in TIME_STEP_PARAMETERS
        }
    )
    return specs


class EnergyTotalsWatch:
    """Follows /energy/totals on a node: the monitor's latest integrated time and samples.

    Args:
        node: The rclpy node to subscribe on (the runner's clock follower's).

    Attributes:
        last_time: ``last_time`` of the latest /energy/totals [s] (NaN before one).
        samples: ``samples`` of the latest /energy/totals.
    """

    def __init__(self, node: Any) -> None:
        self.last_time = math.nan
        self.samples = 0
        self.gaps = 0
        self.after_walk_samples = 0
        node.create_subscription(
            DiagnosticArray, names.ENERGY_TOTALS_TOPIC, self._on_totals,
            qos_for(names.ENERGY_TOTALS_TOPIC),
        )

    def _on_totals(self, msg: Any) -> None:
        for status in msg.status:
            if status.name != "energy/total":
                continue
            values = {kv.key: kv.value for kv in status.values}
            self.samples = int(values.get("samples", "0"))
            self.gaps = int(values.get("gaps", "0"))
            self.after_walk_samples = int(values.get("after_walk_samples", "0"))
            self.last_time = float(values.get("last_time [s]", "nan"))


class WalkWatch:
    """Follows the plan (/gait/reference) and the pelvis (/odom) on a node, for the end rule.

    Args:
        node: The rclpy node to subscribe on (the runner's clock follower's).

    Attributes:
        plan_end: Time of the latest reference sample [s] (NaN before a chunk).
        plan_at_rest: Whether that sample is the planned walk's standing end.
        fall_time: Sim time of the first /odom sample the fall rule holds for [s], or NaN.
    """

    def __init__(self, node: Any) -> None:
        self.plan_end = math.nan
        self.plan_at_rest = False
        self.fall_time = math.nan
        self._initial_height = math.nan
        node.create_subscription(
            MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, self._on_reference,
            qos_for(names.GAIT_REFERENCE_TOPIC), raw=True,
        )
        node.create_subscription(
            Odometry, names.ODOM_TOPIC, self._on_odom, qos_for(names.ODOM_TOPIC)
        )

    def _on_reference(self, data: bytes) -> None:
        try:
            chunk = reference_chunk_from_cdr(data)
        except CipmError:
            return  # the nodes reject and report bad chunks; the end rule ignores them
        # The latest chunk wins: it replaces the plan from its start on (a replanned step).
        self.plan_end = chunk.end_time
        self.plan_at_rest = chunk.ends_at_rest

    def _on_odom(self, msg: Any) -> None:
        pose = msg.pose.pose
        if math.isnan(self._initial_height):
            self._initial_height = pose.position.z
        q = pose.orientation
        tilt = tilt_from_quaternion(q.x, q.y)
        if math.isnan(self.fall_time) and bool(fell(self._initial_height, pose.position.z, tilt)):
            stamp = msg.header.stamp
            self.fall_time = stamp.sec + 1e-9 * stamp.nanosec

    def reached_end(self, sim_time: float) -> bool:
        """Whether the simulation reached the end of a plan that ends at rest."""
        return self.plan_at_rest and not walk_end_reason(self.plan_end, True, sim_time)


class ProgressWatch:
    """Whether the walk makes progress in sim time: /clock, or the bridge's inputs.

    The bridge's walk status on /diagnostics (every second while it waits for something)
    carries its sim time and, in sim time, how far its inputs reach: the commands' end, the
    plan's end, the energy monitor's last sample; and how many of the walk's chunks (commands
    and references, good or bad) it has taken. Any of them moving forward is progress, even
    while the clock stands (a lockstep simulator waiting for a slow IK node under load, or
    working through a flood of bad chunks queued before the good one it waits for).

    Args:
        node: The rclpy node to subscribe on (the runner's clock follower's).
        clock: The clock follower (its advances are progress too).
    """

    KEYS = ("sim_time [s]", "commands_end [s]", "plan_end [s]", "monitor [s]", "chunks_taken")

    def __init__(self, node: Any, clock: ClockFollower) -> None:
        self._clock = clock
        self._reach: dict[str, float] = {}
        self.last_progress_wall = time.monotonic()
        self.bridge_reports = 0
        node.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, self._on_diagnostics,
            qos_for(names.DIAGNOSTICS_TOPIC),
        )

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name != f"{names.SIM_BRIDGE_NODE}: walk":
                continue
            self.bridge_reports += 1
            for kv in status.values:
                if kv.key not in self.KEYS:
                    continue
                try:
                    value = float(kv.value)
                except ValueError:
                    continue
                if math.isfinite(value) and value > self._reach.get(kv.key, -math.inf) + 1e-9:
                    self._reach[kv.key] = value
                    self.last_progress_wall = time.monotonic()

    @property
    def inputs_seen(self) -> bool:
        """The bridge has reported a command, a plan or a chunk taken: the walk has begun.

        Before that the nodes are still starting (a planner checking its gait on the robot
        can take seconds under load), which is not a frozen walk.
        """
        return any(self._reach.get(key, 0.0) > 0.0 for key in (
            "commands_end [s]", "plan_end [s]", "chunks_taken"))

    def idle_seconds(self) -> float:
        """Wall seconds since the last progress of the clock or of the bridge's inputs."""
        last = self.last_progress_wall
        if not math.isnan(self._clock.last_advance_wall):
            last = max(last, self._clock.last_advance_wall)
        return time.monotonic() - last


@dataclass
class RunResult:
    """Outcome of :func:`run_walk`.

    Attributes:
        exit_codes: Exit code per node.
        finished: The walk ended (duration reached or clock idle) before the timeout.
        reason: Why the run stopped.
        sim_time: Last sim time seen [s].
        wall_time: Wall time from start to stop [s].
        energy_samples: Samples the energy monitor reported integrating.
        early_exits: Nodes that ended before they were asked to.
        incomplete: Why the walk is not complete (froze, fell, lost samples:
            :mod:`cipm_tools.walk_check`), empty when it is or when a ``duration`` was given.
        after_walk_samples: Samples the energy monitor counted after the walk's end, the
            robot standing (not in its totals).
    """

    exit_codes: dict[str, int]
    finished: bool
    reason: str
    sim_time: float
    wall_time: float
    energy_samples: int
    early_exits: dict[str, int]
    incomplete: str = ""
    after_walk_samples: int = 0

    @property
    def ok(self) -> bool:
        """Every node exited 0 when asked, none ended early, the walk finished and is complete."""
        return (
            self.finished
            and not self.incomplete
            and not self.early_exits
            and all(code == 0 for code in self.exit_codes.values())
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible form."""
        return {
            "ok": self.ok,
            "finished": self.finished,
            "reason": self.reason,
            "exit_codes": self.exit_codes,
            "early_exits": self.early_exits,
            "sim_time_s": None if math.isnan(self.sim_time) else self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": (
                None
                if math.isnan(self.sim_time) or self.wall_time <= 0
                else self.sim_time / self.wall_time
            ),
            "energy_samples": self.energy_samples,
            "after_walk_samples": self.after_walk_samples,
            "incomplete": self.incomplete,
        }

    def failure(self) -> str:
        """Why the run failed, the node that ended by itself first (empty when ok)."""
        if self.ok:
            return ""
        parts = []
        if self.early_exits:
            parts.append(describe_exits(self.early_exits))
        elif not self.finished:
            parts.append(self.reason)
        if self.incomplete:
            parts.append(f"walk incomplete: {self.incomplete}")
        failed = {n: c for n, c in self.exit_codes.items()
                  if c != 0 and n not in self.early_exits}
        if failed:
            parts.append("asked to stop, " + "; ".join(
                f"{n} ended with {describe_exit(c)}" for n, c in failed.items()))
        return "; ".join(parts) or self.reason


def run_walk(
    specs: Sequence[NodeSpec],
    env: Mapping[str, str],
    log_dir: Path | None = None,
    duration: float | None = None,
    idle: float = 3.0,
    timeout: float = 600.0,
    start_timeout: float = 60.0,
    install_base: str | os.PathLike[str] | None = None,
    stop_last: str = names.ENERGY_MONITOR_NODE,
    energy_settle: float = 10.0,
    exit_after_walk: bool = True,
) -> RunResult:
    """Start the nodes, wait for the walk to end, stop them, collect exit codes.

    Args:
        specs: Nodes in start order.
        env: Environment of the processes (see :func:`ros_environment`).
        log_dir: Per-node log files; None to inherit the terminal.
        duration: Stop when sim time reaches this [s]; None to stop when the simulation
            reaches the end of a plan that ends at rest (lockstep or real time), or, failing
            that, when the walk makes no progress (then the walk is incomplete: it froze).
        idle: Wall seconds without progress in sim time (:class:`ProgressWatch`: the clock or
            the simulator's inputs) that make the walk frozen [s].
        timeout: Wall seconds after which the run is abandoned (failure) [s].
        start_timeout: Wall seconds to wait for the first /clock message, and then for the
            walk's first input to reach the simulator (the freeze rule, ``idle``, applies
            from there) [s].
        install_base: A colcon install directory to resolve executables in.
        stop_last: Node stopped after all others (the energy monitor drains).
        energy_settle: Wall seconds to wait for the energy totals to reach the walk's end
            before stopping [s].
        exit_after_walk: Stop the nodes once the walk is over (the simulator, started with
            ``exit_after_walk``, may end by itself then: exit 0 is no failure); False: let the
            simulation go on after the walk, the robot standing, until Ctrl-C (SIGINT), a node
            ending or the timeout.

    Returns:
        The result; ``result.ok`` says whether the run succeeded.
    """
    start_wall = time.monotonic()
    # Best effort, depth 1: the runner only needs the latest time, and must not slow the
    # clock master down with acknowledgements.
    clock = ClockFollower(env, "cipm_walk_runner")
    energy = EnergyTotalsWatch(clock.node)
    walk = WalkWatch(clock.node)
    progress = ProgressWatch(clock.node, clock)
    group = ProcessGroup(env, log_dir, install_base)
    finished = False
    reason = ""
    early: dict[str, int] = {}
    codes: dict[str, int] = {}
    end_time = math.nan
    frozen = False

    def walk_end_reached() -> bool:
        # The simulator ends itself at the walk's end: its last /clock may not be the end's,
        # but the energy monitor's last sample is.
        reached = max(clock.latest_time, energy.last_time if energy.samples else -math.inf)
        return duration is None and walk.reached_end(reached)

    try:
        for spec in specs:
            group.start(spec)
        while True:
            clock.spin(0.1)
            now = time.monotonic()
            exited = group.exited()
            bridge_done = (
                exit_after_walk and exited.get(names.SIM_BRIDGE_NODE) == 0
            )
            if bridge_done and not walk_end_reached():
                clock.spin(1.0)  # its last messages may still be on the way
            if bridge_done and walk_end_reached():
                exited.pop(names.SIM_BRIDGE_NODE)
            if exited:
                early = exited
                reason = describe_exits(early)
                break
            if now - start_wall > timeout:
                reason = f"timeout after {timeout} s at sim time {clock.latest_time}"
                break
            if clock.messages == 0:
                if now - start_wall > start_timeout:
                    reason = f"no /clock within {start_timeout} s"
                    break
                continue
            if duration is not None and clock.latest_time >= duration:
                finished = True
                end_time = clock.latest_time
                reason = f"sim time {clock.latest_time:.3f} s reached {duration} s"
                break
            if walk_end_reached():
                finished = True
                end_time = walk.plan_end
                reason = f"the simulation reached the walk's planned end, {walk.plan_end:.3f} s"
                if bridge_done:
                    reason += f" ({names.SIM_BRIDGE_NODE} ended there by itself, exit code 0)"
                break
            # Until the walk's first input (or a clock that moves on after its start-up jump:
            # 0, startup_time, then the steps) the nodes may still be starting: start_timeout.
            begun = progress.inputs_seen or clock.advance_count >= 3
            limit = idle if begun else max(idle, start_timeout)
            if duration is None and clock.has_moved and progress.idle_seconds() > limit:
                finished = frozen = True
                end_time = clock.latest_time
                reason = (
                    f"no progress for {limit} s of wall time at sim time"
                    f" {clock.latest_time:.3f} s: neither /clock nor the simulator's inputs"
                    " advanced" + ("" if begun else
                                   " (no command, plan or chunk reached the simulator)")
                )
                break
        if finished and stop_last in group.processes:
            # Let the energy monitor catch up with the last joint state of the walk (its idle
            # publication reports the final totals within idle_publish_period).
            settle_deadline = time.monotonic() + energy_settle
            while time.monotonic() < settle_deadline:
                clock.spin(0.1)
                last = energy.last_time
                if not math.isnan(last) and last >= end_time - 1e-6:
                    break
        if finished and not exit_after_walk and not early:
            print(
                f"cipm_walk: {reason}; the simulation goes on, the robot standing"
                " (Ctrl-C ends the run)", file=sys.stderr, flush=True,
            )
            try:
                while not group.exited() and time.monotonic() - start_wall <= timeout:
                    clock.spin(0.1)
            except KeyboardInterrupt:
                pass
            # Ctrl-C reaches the nodes too (one process group): an exit 0 then is no failure.
            early = {n: c for n, c in group.exited().items() if c != 0}
        # A SIGINT that arrives while a node is still importing kills it with a traceback;
        # wait until every node still running has joined the graph before stopping any.
        running = [name for name, p in group.processes.items() if p.poll() is None]
        clock.wait_for_nodes(running, start_timeout)
        order = [n for n in reversed(list(group.processes)) if n != stop_last] + [stop_last]
        codes = group.stop(order)
        for name, code in early.items():
            codes[name] = code
    finally:
        group.stop()
        clock.close()
    problems = []
    if duration is None:
        reached = max(clock.latest_time, energy.last_time if energy.samples else -math.inf)
        end = walk_end_reason(walk.plan_end, walk.plan_at_rest, reached)
        if end and early:  # the cause is known: say it instead of guessing
            end = (
                f"the walk stopped at sim time {reached:.3f} s"
                + (f" (the reference reaches {walk.plan_end:.3f} s)"
                   if not math.isnan(walk.plan_end) else "")
                + f" after {describe_exits(early)}"
            )
        if end and frozen:  # the cause is known: no progress, not a plan that stopped
            end = f"froze at sim time {clock.latest_time:.3f} s: {reason}"
        problems += [end] if end else []
    if not math.isnan(walk.fall_time):
        problems.append(f"fell at {walk.fall_time:.3f} s")
    if energy.gaps:
        problems.append(f"the energy monitor counted {energy.gaps} gaps in /joint_states")
    return RunResult(
        exit_codes=codes,
        finished=finished,
        reason=reason,
        sim_time=clock.latest_time,
        wall_time=time.monotonic() - start_wall,
        energy_samples=energy.samples,
        early_exits=early,
        incomplete="; ".join(problems),
        after_walk_samples=energy.after_walk_samples,
    )


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface of ``cipm_walk``."""
    parser = argparse.ArgumentParser(
        prog="cipm_walk",
        description="Run the cipm walk (planner, IK, simulator bridge, energy monitor) as"
        " separate processes, without ros2 launch.",
    )
    parser.add_argument("--model", choices=MODEL_NAMES, default="cipm", help="pendulum model")
    parser.add_argument("--speed", choices=names.SPEEDS, default="slow", help="gait preset")
    parser.add_argument("--steps", type=int, default=None, help="steps (default: preset's)")
    parser.add_argument(
        "--feet", choices=names.FEET, default="flat",
        help="flat feet (the paper's) or heel-strike and toe-off (config/planner_heeltoe.yaml)",
    )
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (0..101)")
    parser.add_argument(
        "--output-dir", type=Path, default=Path("results/walk"),
        help="energy_summary.json, run.json and logs/ go here",
    )
    parser.add_argument("--duration", type=float, default=None, help="stop at this sim time")
    parser.add_argument(
        "--idle", type=float, default=3.0,
        help="wall seconds without progress in sim time (the clock or the simulator's inputs)"
        " after which the walk is frozen",
    )
    parser.add_argument(
        "--exit-after-walk", action=argparse.BooleanOptionalAction, default=True,
        help="end the run when the walk is over (default: a measurement ends with its walk);"
        " --no-exit-after-walk lets the simulation go on, the robot standing, until Ctrl-C",
    )
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit [s]")
    parser.add_argument("--gui", action="store_true", help="open the PyBullet window")
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default=None,
        help="the simulator's physics engine (default: the bridge's, pybullet)",
    )
    parser.add_argument(
        "--tf", action="store_true",
        help="also start state_publisher_node: /tf and /tf_static (RViz / Foxglove, fixed"
        " frame odom)",
    )
    parser.add_argument("--install-base", type=Path, default=None, help="colcon install dir")
    parser.add_argument("--config-dir", type=Path, default=None, help="YAML directory")
    parser.add_argument(
        "--feedback", action="store_true",
        help="closed loop: the planner replans from the estimated state (feedback.enabled)",
    )
    parser.add_argument(
        "--velocity", action="store_true",
        help="velocity mode (config/planner_velocity.yaml): the robot stands until /cmd_vel"
        " asks it to walk; give --duration (the walk never ends by itself)",
    )
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
        help="extra parameter, e.g. sim_bridge_node:real_time_factor:=1.0",
    )
    return parser


def _parse_extra(items: Sequence[str]) -> dict[str, dict[str, str]]:
    extra: dict[str, dict[str, str]] = {}
    for item in items:
        node, sep, rest = item.partition(":")
        key, sep2, value = rest.partition(":=")
        if not (sep and sep2 and node in PACKAGE_OF and key):
            raise ParameterError(
                f"parameter {item!r} must be NODE:NAME:=VALUE with NODE in {sorted(PACKAGE_OF)}"
            )
        extra.setdefault(node, {})[key] = value
    return extra


def main(argv: Sequence[str] | None = None) -> int:
    """Run one walk; exit 0 only if every node exited 0 and the walk finished.

    Args:
        argv: Command-line arguments (default ``sys.argv[1:]``).

    Returns:
        The exit code.
    """
    args = build_parser().parse_args(argv)
    if argv is None:  # the command line (not a test calling main)
        # Ctrl-C and SIGTERM end the run the same way (KeyboardInterrupt), also when a script
        # started this process in the background with SIGINT ignored.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        config_dir = args.config_dir or find_config_dir(args.install_base)
        out = args.output_dir
        out.mkdir(parents=True, exist_ok=True)
        summary = (out / "energy_summary.json").resolve()
        if summary.exists():
            summary.unlink()
        extra = _parse_extra(args.param)
        if args.feedback:
            extra.setdefault(names.PLANNER_NODE, {}).setdefault("feedback.enabled", "true")
        if args.velocity and args.duration is None:
            raise ParameterError("--velocity needs --duration: a velocity-mode walk stands "
                                 "until told otherwise and never ends by itself")
        specs = walk_specs(
            args.model, args.speed, config_dir, args.steps, args.gui, summary,
            extra, tf=args.tf, feet=args.feet,
            walk_mode="velocity" if args.velocity else "steps",
            exit_after_walk=args.exit_after_walk,
            engine=args.engine,
        )
        env = ros_environment(args.domain_id)
        result = run_walk(
            specs, env, out / "logs", args.duration, args.idle, args.timeout,
            install_base=args.install_base, exit_after_walk=args.exit_after_walk,
        )
    except CipmError as error:
        print(f"cipm_walk: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # the nodes were stopped on the way out of run_walk
        print("cipm_walk: interrupted", file=sys.stderr)
        return 130
    record = result.to_dict()
    record.update(model=args.model, speed=args.speed, steps=args.steps)
    record["energy_summary"] = str(summary) if summary.exists() else None
    if summary.exists():
        # The monitor's final word (written at its shutdown), so that run.json and the summary
        # never disagree; the live /energy/totals the runner saw may be older.
        final = json.loads(summary.read_text())
        record["energy_samples"] = final.get("samples", record["energy_samples"])
        record["after_walk_samples"] = final.get("after_walk_samples", 0)
    (out / "run.json").write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record))
    if not result.ok:
        print(f"cipm_walk: failed: {result.failure()}; logs in {out / 'logs'}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
