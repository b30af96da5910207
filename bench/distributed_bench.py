"""Independent offline walks through WalkExecutor: serial, 1 worker, 2 workers.

Runs ``--walks`` short offline walks (``--steps`` steps, CIPM and LIPM alternating, sizes a
little apart so no two walks are the same) serially in this process (0 workers) and on local
Dask clusters of 1 and 2 worker processes, ``--repeats`` times, the modes interleaved in each
repeat so a change of the machine's speed hits them alike. Checks that every mode gives the
same results bit for bit (each walk's summary and a hash of its torque samples), then prints
walks per hour per worker and the speed-up from 1 to 2 workers (min / median / max over the
repeats), ending with one JSON line.

Each cluster is started once and warmed up (one short walk per worker, so each worker has
imported numpy, PyBullet and the project) before the timed maps; its start-up is printed
apart.

    .venv/bin/python bench/distributed_bench.py [--walks 8] [--steps 10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import time
from typing import Any

from cipm_core.gait import GaitParameters, model_parameters
from cipm_tools.distributed import WalkExecutor
from cipm_tools.offline_walk import run_walk

SIZES = {"cipm": 0.2075, "lipm": 0.205}  # [m] the fairness rule's r and h of the slow walk


def bench_walk(item: tuple[str, float, int]) -> tuple[Any, str]:
    """One offline walk: its summary and a SHA-256 of every joint torque sample."""
    model, size, steps = item
    result = run_walk(model_parameters(model, size), GaitParameters(num_steps=steps))
    return result.summary, hashlib.sha256(result.joint_torques.tobytes()).hexdigest()


def items(walks: int, steps: int) -> list[tuple[str, float, int]]:
    """``walks`` walks, CIPM and LIPM alternating, each pair 1 mm lower than the one before."""
    models = ("cipm", "lipm")
    return [
        (models[k % 2], SIZES[models[k % 2]] - 0.001 * (k // 2), steps) for k in range(walks)
    ]


def spread(values: list[float]) -> dict[str, float]:
    return {
        "min": min(values), "median": statistics.median(values), "max": max(values),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=8)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    work = items(args.walks, args.steps)
    modes = (0, 1, 2)
    executors: dict[int, WalkExecutor] = {}
    startup: dict[int, float] = {}
    for workers in modes:
        executors[workers] = WalkExecutor(workers)
        started = time.perf_counter()
        executors[workers].map(bench_walk, items(max(workers, 1), 2))  # start and warm up
        startup[workers] = time.perf_counter() - started
    walls: dict[int, list[float]] = {w: [] for w in modes}
    reference: list[tuple[Any, str]] | None = None
    identical = True
    try:
        for repeat in range(args.repeats):
            for workers in modes:
                started = time.perf_counter()
                results = executors[workers].map(bench_walk, work)
                wall = time.perf_counter() - started
                walls[workers].append(wall)
                if reference is None:
                    reference = results
                identical = identical and results == reference
                print(
                    f"repeat {repeat + 1}/{args.repeats}, {executors[workers].describe()}: "
                    f"{len(work)} walks in {wall:.2f} s, identical: {results == reference}",
                    flush=True,
                )
    finally:
        for executor in executors.values():
            executor.close()
    assert reference is not None
    fell = sum(bool(summary.fell) for summary, _ in reference)
    per_worker = {
        w: [len(work) * 3600.0 / wall / max(w, 1) for wall in walls[w]] for w in modes
    }
    speedup = [one / two for one, two in zip(walls[1], walls[2], strict=True)]
    overhead = [one / serial for one, serial in zip(walls[1], walls[0], strict=True)]
    print(
        f"\n{len(work)} walks x {args.steps} steps (CIPM/LIPM alternating, {fell} fell), "
        f"{args.repeats} repeats, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.2f}; results identical in every mode: {identical}"
    )
    for w in modes:
        s = spread(per_worker[w])
        label = "serial (0 workers)" if w == 0 else f"{w} worker{'s' if w > 1 else ''}"
        print(
            f"  {label:18s} walks/hour/worker {s['min']:.0f} / {s['median']:.0f} / "
            f"{s['max']:.0f} (min / median / max); cluster start + warm-up {startup[w]:.2f} s"
        )
    sp = spread(speedup)
    ov = spread(overhead)
    print(
        f"  speed-up 1 -> 2 workers {sp['min']:.2f} / {sp['median']:.2f} / {sp['max']:.2f}; "
        f"1 worker / serial wall time {ov['median']:.3f} (median)"
    )
    record = {
        "bench": "distributed_bench",
        "walks": len(work),
        "steps": args.steps,
        "repeats": args.repeats,
        "cores": os.cpu_count(),
        "identical": identical,
        "fell": fell,
        "wall_s": {str(w): walls[w] for w in modes},
        "walks_per_hour_per_worker": {str(w): spread(per_worker[w]) for w in modes},
        "speedup_1_to_2": spread(speedup),
        "one_worker_over_serial": spread(overhead),
        "startup_s": {str(w): startup[w] for w in modes},
    }
    print(json.dumps(record))
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
