"""Run independent walks in parallel: serially in-process, on a local Dask cluster, or remotely.

A sweep or a grid of walks is a list of independent tasks: one top-level function applied to
each of a list of items. :class:`WalkExecutor` maps it over the items and returns the results
in the order of the items, whichever way it runs them:

* ``workers=0``: serially in this process, without Dask (the reference run);
* ``workers=N`` (N >= 1): on a :class:`dask.distributed.LocalCluster` of N worker processes
  with one thread each, started on the loopback interface without a dashboard when the first
  map needs it and closed with the executor (about 1 s to start). PyBullet is not
  thread-safe, so each walk gets a process of its own;
* ``scheduler_address="tcp://host:8786"``: on an existing Dask cluster (``dask scheduler``
  plus ``dask worker tcp://host:8786 --nthreads 1`` on each machine). Its workers must import
  the project's packages (the same venv or a sourced colcon install on each machine).

Deterministic: every task runs in a fresh PyBullet world
(:func:`cipm_tools.offline_walk.run_planned_walk` opens its own), the simulation steps in
lockstep with no wall-clock input, and the results are put back in input order, so a map
gives the same values with 0, 1 or N workers (the tests check this bit for bit). The worker
processes start with one BLAS/OpenMP thread (Dask's default), which does not change the
results of the project's numerics.

Failures: an exception raised by a task stops the map with :class:`WalkTaskError`, which names
the item's index and value and chains the original exception (with its remote traceback).
If several tasks fail, the one with the lowest index is reported, as in a serial run, and the
tasks not yet run are cancelled. A task whose failure is an expected result (a walk that the
model cannot plan, say) should catch it and return it as a value instead.

Tasks and items are pickled (cloudpickle) to the workers: use a function defined at the top
level of an importable module and items of plain data (numbers, strings, frozen dataclasses
of numbers). A function of the ``__main__`` script is sent by value, which works as long as
the globals it uses are modules or importable names (a module run with ``python -m`` should
call its importable twin's ``main``, as :mod:`cipm_tools.experiment` does).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

from cipm_core.errors import CipmError, ParameterError

T = TypeVar("T")
R = TypeVar("R")

#: Cap of :func:`default_workers` (one walk uses one core and ~0.3 GB of memory).
MAX_DEFAULT_WORKERS = 8
#: Packages that worker processes must import; their directories go on the workers' path.
PROJECT_PACKAGES = ("cipm_core", "cipm_msgs_py", "cipm_planner", "cipm_sim_bridge", "cipm_tools")
_CONNECT_TIMEOUT = 30.0  # [s] wall: starting a local cluster or reaching a scheduler
_ITEM_REPR_CHARS = 300  # an item's repr in a WalkTaskError message, at most


class WalkTaskError(CipmError):
    """A task of :meth:`WalkExecutor.map` raised an exception.

    Attributes:
        index: Position of the failed item in the mapped list.
        item: The item.
        error: The exception the task raised (also ``__cause__``).
    """

    def __init__(self, index: int, item: object, error: BaseException) -> None:
        self.index = index
        self.item = item
        self.error = error
        text = repr(item)
        if len(text) > _ITEM_REPR_CHARS:
            text = text[: _ITEM_REPR_CHARS - 3] + "..."
        super().__init__(f"task {index} ({text}) failed: {type(error).__name__}: {error}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.index, self.item, self.error))


class ClusterError(CipmError):
    """A local Dask cluster could not be started, or a scheduler could not be reached."""


def default_workers() -> int:
    """Workers of a local cluster when none are given: one per core, capped.

    Returns:
        ``min(os.cpu_count(), MAX_DEFAULT_WORKERS)``, or 0 (serial) on a one-core machine,
        where a cluster only adds its start-up.
    """
    cores = os.cpu_count() or 1
    return 0 if cores < 2 else min(cores, MAX_DEFAULT_WORKERS)


def _worker_pythonpath() -> str:
    """PYTHONPATH for local workers: the project's package roots first, then the inherited one.

    The workers are spawned processes: they inherit the environment, not this process's
    ``sys.path``, so a project imported through a path added at run time is added here.
    """
    roots: list[str] = []
    for package in PROJECT_PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            continue
        root = str(Path(next(iter(spec.submodule_search_locations))).resolve().parent)
        if root not in roots:
            roots.append(root)
    inherited = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return os.pathsep.join(roots + [p for p in inherited if p not in roots])


@contextlib.contextmanager
def _quiet_dask_logs() -> Iterator[None]:
    """Dask's console log handlers at CRITICAL for the block.

    A LocalCluster silences them while it runs and restores them when it closes, so the
    shut-down of a second cluster (or of a client) would log at INFO.
    """
    logger = logging.getLogger("distributed")
    handlers = [h for h in logger.handlers if isinstance(h, logging.StreamHandler)]
    levels = [h.level for h in handlers]
    for handler in handlers:
        handler.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for handler, level in zip(handlers, levels, strict=True):
            handler.setLevel(level)


class WalkExecutor:
    """Maps a function over independent items: serially, on a local cluster, or remotely.

    A context manager; the cluster (or the connection) is opened by the first :meth:`map`
    that needs it and closed by :meth:`close` / on exit, so an executor that maps nothing
    costs nothing. One executor serves any number of maps.

    Args:
        workers: Worker processes of the local cluster; 0 runs serially in this process,
            None takes :func:`default_workers`. Must be None with ``scheduler_address``.
        scheduler_address: Address of a running Dask scheduler (``tcp://host:8786``); None
            for a local cluster (or serial).
        timeout: Wall-clock limit for starting the cluster or reaching the scheduler [s].

    Raises:
        ParameterError: ``workers`` not an integer >= 0, both ``workers`` and
            ``scheduler_address`` given, an empty or blank address, or a timeout <= 0.
    """

    def __init__(
        self,
        workers: int | None = None,
        scheduler_address: str | None = None,
        *,
        timeout: float = _CONNECT_TIMEOUT,
    ) -> None:
        if workers is not None and (
            isinstance(workers, bool) or not isinstance(workers, int) or workers < 0
        ):
            raise ParameterError(f"workers {workers!r} must be an integer >= 0 (0: serial)")
        if scheduler_address is not None:
            if not isinstance(scheduler_address, str) or not scheduler_address.strip() or any(
                c.isspace() for c in scheduler_address
            ):
                raise ParameterError(
                    f"scheduler address {scheduler_address!r} must be a non-empty address such"
                    " as tcp://host:8786"
                )
            if workers is not None:
                raise ParameterError(
                    f"workers {workers} and scheduler address {scheduler_address!r} both given;"
                    " a scheduler's workers are started with it (dask worker), give one"
                )
        if not (isinstance(timeout, (int, float)) and 0.0 < timeout < float("inf")):
            raise ParameterError(f"timeout {timeout!r} s must be finite and > 0")
        self.scheduler_address = scheduler_address
        self.workers = (
            0 if scheduler_address is not None else
            default_workers() if workers is None else workers
        )
        self.timeout = float(timeout)
        self._cluster: Any = None
        self._client: Any = None

    @property
    def mode(self) -> str:
        """``serial``, ``local`` (a LocalCluster) or ``remote`` (a scheduler address)."""
        if self.scheduler_address is not None:
            return "remote"
        return "local" if self.workers > 0 else "serial"

    def describe(self) -> str:
        """One line for a log: how the walks run."""
        if self.mode == "serial":
            return "serial (in this process)"
        if self.mode == "local":
            plural = "es" if self.workers != 1 else ""
            return f"local Dask cluster of {self.workers} worker process{plural}, 1 thread each"
        return f"Dask scheduler {self.scheduler_address}"

    def __enter__(self) -> WalkExecutor:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and the local cluster, if started (idempotent)."""
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        with _quiet_dask_logs():
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()

    def _connect(self) -> Any:
        """The Dask client, started on first use."""
        if self._client is not None:
            return self._client
        from dask.distributed import Client, LocalCluster

        try:
            if self.scheduler_address is not None:
                self._client = Client(self.scheduler_address, timeout=self.timeout)
            else:
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    worker_dashboard_address=None,
                    # no dashboard; the scheduler's HTTP routes on a free loopback port, not
                    # on 8787 (the default of a real scheduler's dashboard)
                    scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                    silence_logs=logging.CRITICAL,  # a task's error is raised here
                    env={"PYTHONPATH": _worker_pythonpath()},
                )
                self._client = Client(self._cluster, timeout=self.timeout)
        except (OSError, TimeoutError) as err:  # connection refused, timed out
            self.close()
            where = self.scheduler_address or f"a local cluster of {self.workers} workers"
            raise ClusterError(f"cannot start or reach {where}: {err}") from err
        return self._client

    def map(
        self,
        fn: Callable[[T], R],
        items: Iterable[T],
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        """``[fn(item) for item in items]``, the calls run by this executor.

        Args:
            fn: A top-level (picklable) function of one item.
            items: The items (picklable), each given to one call.
            on_result: Called in this process with (index, result) as each task finishes,
                in completion order (input order when serial), e.g. for progress lines.

        Returns:
            The results, in the order of ``items``.

        Raises:
            WalkTaskError: A task raised; the lowest index of the failed tasks.
            ClusterError: The cluster could not be started or reached.
        """
        work = list(items)
        if self.mode == "serial" or not work:
            results: list[R] = []
            for index, item in enumerate(work):
                try:
                    result = fn(item)
                except Exception as err:
                    raise WalkTaskError(index, item, err) from err
                results.append(result)
                if on_result is not None:
                    on_result(index, result)
            return results
        return self._map_dask(fn, work, on_result)

    def _map_dask(
        self, fn: Callable[[T], R], work: list[T], on_result: Callable[[int, R], None] | None
    ) -> list[R]:
        from dask.distributed import as_completed

        client = self._connect()
        futures = client.map(fn, work, pure=False)
        index_of = {future.key: index for index, future in enumerate(futures)}
        done: set[int] = set()
        results: dict[int, R] = {}
        failed: int | None = None
        error: BaseException | None = None
        try:
            for future in as_completed(futures):
                index = index_of[future.key]
                done.add(index)
                if future.status == "error":
                    if failed is None or index < failed:
                        failed = index
                        error = future.exception()
                        trace = future.traceback()
                        if error is not None and trace is not None:
                            error = error.with_traceback(trace)
                else:
                    results[index] = future.result()
                    if on_result is not None:
                        on_result(index, results[index])
                if failed is not None and done.issuperset(range(failed)):
                    break  # no lower index can fail any more
        finally:
            client.cancel([f for i, f in enumerate(futures) if i not in done])
            del futures
        if failed is not None:
            cause = error if error is not None else RuntimeError("task failed")
            raise WalkTaskError(failed, work[failed], cause) from cause
        return [results[index] for index in range(len(work))]
