"""How the paper's ratios move with the contact solver's iterations, on each engine.

Runs the paper's experiment (three models, both speeds, both gaits, 20 steps, the fairness
rule's sizes) through the offline pipeline once per engine and solver iteration count:
``python -m cipm_tools.experiment --pipeline offline --no-sweep --no-fig4 --engine E
--solver-iterations N``, two at a time. The offline pipeline does not start its walks in the
state the four nodes do (make demo's ROS table is not its table: CIPM slow flat 61.59
against 60.81 N·m·s at 50 iterations), so this measures the solver's effect on the offline
table; a ROS run per setting (``--pipeline ros``) would measure make demo's. From each
run's report (``report/summary.json``) it takes the
CIPM/LIPM and IPM/LIPM ratios of the whole-walk time integral of |torque|, of the knees' in
single support, and of the electrical energy.

Convergence rule: a setting N is converged when doubling it (N -> 2N) moves no ratio of the
table by more than ``--band`` (0.005 by default, the +-0.5 % band the verdict uses). The
converged setting of an engine is the smallest such N, and the script reports how far every
ratio moves from the default (50) to it.

Usage::

    .venv/bin/python bench/solver_convergence.py [--engines pybullet mujoco]
        [--iterations 50 100 200 400] [--band 0.005] [--jobs 2] [--json-out FILE]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

# The report's quantities compared: whole-walk int|tau|, knee int|tau| in SSP, electrical energy.
RATIOS = ("tau_int_total_all_Nms", "tau_int_knee_ssp_Nms", "electrical_energy_J")


def run_setting(engine: str, iterations: int, out: Path) -> dict[str, Any]:
    """One offline experiment; its exit code, wall time and ratio table."""
    command = [
        sys.executable, "-m", "cipm_tools.experiment", "--pipeline", "offline",
        "--no-sweep", "--no-fig4", "--workers", "0", "--engine", engine,
        "--solver-iterations", str(iterations), "--out", str(out),
    ]
    started = time.monotonic()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    wall = time.monotonic() - started
    record: dict[str, Any] = {
        "engine": engine, "solver_iterations": iterations, "exit_code": done.returncode,
        "wall_s": wall, "cells": {},
    }
    summary = out / "report" / "summary.json"
    if not summary.is_file():
        record["error"] = done.stderr[-2000:]
        return record
    data = json.loads(summary.read_text())
    for comparison in data["comparisons"]:
        speed = comparison["step_length_m"] / comparison["step_period_s"]
        for key in RATIOS:
            cell = f"{comparison['label']} {comparison['feet']} {speed:.3f} m/s {key}"
            record["cells"][cell] = comparison["ratios"].get(key)
    record["runs_complete"] = [bool(run["metrics"]["complete"]) for run in data["runs"]]
    return record


def largest_move(a: dict[str, float | None], b: dict[str, float | None]) -> tuple[float, str]:
    """The largest |b - a| over the cells both have, and that cell."""
    moves = [
        (abs(b[cell] - value), cell)  # type: ignore[operator]
        for cell, value in a.items()
        if value is not None and b.get(cell) is not None
    ]
    return max(moves) if moves else (float("nan"), "")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engines", nargs="+", default=["pybullet", "mujoco"])
    parser.add_argument("--iterations", nargs="+", type=int, default=[50, 100, 200, 400])
    parser.add_argument("--band", type=float, default=0.005)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args(argv)
    iterations = sorted(args.iterations)
    with tempfile.TemporaryDirectory(prefix="solver_convergence_") as tmp:
        settings = [(e, n) for e in args.engines for n in iterations]
        with ThreadPoolExecutor(args.jobs) as pool:
            records = list(pool.map(
                lambda s: run_setting(s[0], s[1], Path(tmp) / f"{s[0]}_{s[1]}"), settings
            ))
    by_setting = {(r["engine"], r["solver_iterations"]): r for r in records}
    verdicts: dict[str, Any] = {}
    for engine in args.engines:
        print(f"\n{engine}")
        steps = []
        for low, high in zip(iterations, iterations[1:], strict=False):
            a, b = by_setting[(engine, low)], by_setting[(engine, high)]
            move, cell = largest_move(a["cells"], b["cells"])
            steps.append({"from": low, "to": high, "largest_move": move, "cell": cell})
            print(f"  {low:4d} -> {high:4d} iterations: largest ratio move {move:.4f} ({cell})")
        converged = next(
            (s["from"] for s in steps
             if s["to"] == 2 * s["from"] and s["largest_move"] <= args.band),
            None,
        )
        default = iterations[0]
        moved = (
            largest_move(by_setting[(engine, default)]["cells"],
                         by_setting[(engine, converged)]["cells"])
            if converged is not None else (float("nan"), "")
        )
        verdicts[engine] = {
            "doublings": steps, "converged_iterations": converged,
            "move_from_default_to_converged": moved[0], "cell": moved[1],
        }
        print(f"  converged (doubling moves no ratio by more than {args.band}): "
              f"{converged if converged is not None else 'not within the settings run'}")
        if converged is not None:
            print(f"  {default} -> {converged}: largest move {moved[0]:.4f} ({moved[1]})")
        for n in iterations:
            r = by_setting[(engine, n)]
            print(f"  {n:4d} iterations: exit {r['exit_code']}, {r['wall_s']:.0f} s wall")
    if args.json_out:
        args.json_out.write_text(json.dumps(
            {"band": args.band, "settings": records, "verdicts": verdicts}, indent=2) + "\n")
    return 0 if all(r["exit_code"] == 0 for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
