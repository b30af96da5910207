"""Push-recovery benchmark: the largest survived 0.1 s trunk push per direction and phase.

For each model (LIPM, CIPM, IPM at the fairness rule's heights for the slow walk) and mode
(``fixed``: the footsteps as planned; ``adjusted``: step adjustment from the estimated
state; ``fixed+hip`` and ``adjusted+hip``: each with the stabiliser's swing-leg
counterweight, a lateral hip strategy), a grid of 8 directions (every 45 deg, 0 forward, 90
left = towards the stance foot) x 4 phases (double support, early / mid / late single
support) is searched by bisection up to 40 N (:mod:`cipm_tools.push_recovery`), through the
closed-loop offline pipeline (the same library calls as the nodes). The cells run on
:class:`cipm_tools.distributed.WalkExecutor` (a local Dask cluster by default). Ends with
one JSON line; ``--figure`` writes the polar plots.

Usage::

    .venv/bin/python bench/push_bench.py [--workers N | --scheduler ADDRESS]
        [--models lipm,cipm,ipm] [--modes fixed,adjusted,fixed+hip,adjusted+hip] [--quick]
        [--json-out FILE] [--figure FILE]

Each mode other than ``fixed`` is compared with ``fixed`` in the summary: the ratio of the
worst cases (``worst_vs_fixed``) and the cells it survives more / less of.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from cipm_core.fairness import fair_heights
from cipm_core.gait.parameters import GaitParameters
from cipm_tools.distributed import WalkExecutor
from cipm_tools.push_recovery import (
    DIRECTIONS_DEG,
    MODES,
    PHASES,
    CellResult,
    cell_record,
    grid,
    run_cell,
    summarize,
)


def figure(summary: dict, path: Path) -> None:
    """Polar plots: per model, the largest survived impulse per direction, per phase."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(summary)
    modes = [m for m in MODES if any(m in entry for entry in summary.values())]
    fig, axes = plt.subplots(
        len(modes), len(models), subplot_kw={"projection": "polar"},
        figsize=(4.0 * len(models), 3.75 * len(modes)), squeeze=False,
    )
    angles = np.radians(list(DIRECTIONS_DEG) + [DIRECTIONS_DEG[0]])
    top = max(
        (v for m in summary.values() for e in m.values() for d in e["impulse_ns"].values()
         for v in d.values()), default=1.0,
    )
    for col, model in enumerate(models):
        for row, mode in enumerate(modes):
            ax = axes[row][col]
            entry = summary[model].get(mode)
            if entry is None:
                ax.set_visible(False)
                continue
            for phase in PHASES:
                values = [entry["impulse_ns"].get(f"{d:g}", {}).get(phase, math.nan)
                          for d in DIRECTIONS_DEG]
                ax.plot(angles, values + values[:1], marker="o", label=phase)
            ax.set_ylim(0.0, top * 1.05)
            ax.set_rlabel_position(112.5)
            ax.set_yticks(np.arange(0.5, top + 0.01, 0.5))
            ax.tick_params(axis="y", labelsize=7)
            ax.set_title(f"{model.upper()} {mode}: worst {entry['worst_ns']:.2f} N·s", fontsize=9)
            ax.set_xticks(np.radians(DIRECTIONS_DEG))
            ax.set_xticklabels(["fwd", "", "left", "", "back", "", "right", ""])
    axes[0][0].legend(loc="lower left", bbox_to_anchor=(-0.35, -0.25), fontsize=8)
    fig.suptitle("Largest survived 0.1 s trunk push [N·s], slow walk, left stance", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    """Run the grid and print the summary (one JSON line last)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=None,
                        help="local Dask workers (0: serial; default: one per core)")
    parser.add_argument("--scheduler", default=None, help="a Dask scheduler address")
    parser.add_argument("--models", default="lipm,cipm,ipm")
    parser.add_argument("--modes", default=",".join(MODES))
    parser.add_argument("--quick", action="store_true",
                        help="4 directions x 2 phases, 10 N resolution (a smoke run)")
    parser.add_argument("--json-out", type=Path, default=None)
    parser.add_argument("--figure", type=Path, default=None)
    parser.add_argument("--figure-from", type=Path, default=None,
                        help="only draw the figure from a --json-out file of an earlier run")
    args = parser.parse_args(argv)
    if args.figure_from is not None:
        figure(json.loads(args.figure_from.read_text())["summary"],
               args.figure or Path("push_grid.png"))
        return 0
    models = tuple(m.strip() for m in args.models.split(",") if m.strip())
    modes = tuple(m.strip() for m in args.modes.split(",") if m.strip())
    gait = GaitParameters(step_length=0.10, step_period=0.8)
    heights = fair_heights(gait, models=models)
    parameters = [heights.parameters(m) for m in models]
    print(heights.describe(), flush=True)
    directions = DIRECTIONS_DEG[::2] if args.quick else DIRECTIONS_DEG
    phases = ("early", "dsp") if args.quick else PHASES
    cells = grid(parameters, modes, directions, phases,
                 resolution=10.0 if args.quick else 2.5)
    workers = None if args.scheduler else args.workers
    started = time.perf_counter()
    done = [0]

    def progress(index: int, result: CellResult) -> None:
        done[0] += 1
        c = result.cell
        print(f"  [{done[0]}/{len(cells)}] {type(c.model).__name__} {c.mode} "
              f"{c.direction_deg:g} deg {c.phase}: {result.max_survived_force:g} N "
              f"({len(result.tried)} walks)", flush=True)

    with WalkExecutor(workers, args.scheduler) as executor:
        print(f"{len(cells)} cells on {executor.describe()}", flush=True)
        results = executor.map(run_cell, cells, progress)
    wall = time.perf_counter() - started
    walks = sum(len(r.tried) for r in results)
    summary = summarize(results)
    for model, entry in summary.items():
        for mode, values in entry.items():
            compared = (
                f" ({values['worst_vs_fixed']:.2f}x fixed; cells better / worse than fixed"
                f" {values['cells_better']} / {values['cells_worse']})"
                if "worst_vs_fixed" in values else ""
            )
            print(f"{model} {mode}: worst {values['worst_ns']:.2f} N·s{compared}, share"
                  f" survived {values['share_survived']:.3f}")
    if args.json_out is not None:
        args.json_out.write_text(json.dumps(
            {"summary": summary, "cells": [cell_record(r) for r in results]}, indent=1))
    if args.figure is not None:
        figure(summary, args.figure)
    print(json.dumps({"push_bench": summary, "walks": walks, "wall_s": round(wall, 1),
                      "executor": executor.describe()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
