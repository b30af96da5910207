"""Library figures of the paper comparison: Fig. 4 and the fairness sweep (matplotlib, Agg).

* :func:`fig4_figure`: L(t) and F(t) over the single support of steady walking, LIPM vs
  CIPM, three step lengths x two periods (the paper's Fig. 4), from the gait library's
  steady-step solution and its analysis functions (paper eq. 7, 10, 18, 19).
* :func:`sweep_figure`: the CIPM/LIPM ratio of a quantity versus LIPM's h and CIPM's r, for
  each walk: the single-support leg work W from the library (:func:`library_sweep`) and, when
  given, the simulated time integral of |torque| (a :class:`SizeSweep` the experiment command
  fills from simulated walks). The rule's (h, r) (:mod:`cipm_core.fairness`) is marked;
  the bottom row shows the ratio at the rule's r as h rises above the rule's value: the
  "straighter-knee LIPM" and how much of CIPM's advantage it recovers.

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state), saved as PNG.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cipm_core.errors import CipmError, ParameterError
from cipm_core.gait import (
    CipmParameters,
    GaitParameters,
    LipmParameters,
    ModelParameters,
    leg_force,
    leg_length,
    leg_length_rate,
    make_model,
    work_integral,
)
from cipm_core.types import FloatArray

#: Line colour of each model (the paper's Fig. 6: CIPM red, LIPM blue).
MODEL_COLORS: dict[str, str] = {"cipm": "tab:red", "lipm": "tab:blue", "ipm": "tab:green"}

#: The step lengths and periods of Fig. 4 (the paper plots three S for T = 0.6 s and 0.8 s).
FIG4_STEP_LENGTHS: tuple[float, ...] = (0.08, 0.10, 0.12)  # [m]
FIG4_STEP_PERIODS: tuple[float, ...] = (0.6, 0.8)  # [s]

_LINESTYLES = ("-", "--", ":", "-.")


@dataclass(frozen=True)
class SingleSupportCurves:
    """L(t), F(t) and W over the single support of steady walking, one model and walk.

    Attributes:
        model: ``lipm`` or ``cipm`` (or ``ipm``).
        size: h or r [m].
        step_length: S [m].
        step_period: T [s].
        time: Time from the start of the single support, shape (N,) [s].
        leg_length: L = |COM - pivot|, shape (N,) [m].
        leg_force: Force along the leg, shape (N,) [N].
        work: W = integral |F dL/dt| dt [J].
        mass: Point mass m [kg].
    """

    model: str
    size: float
    step_length: float
    step_period: float
    time: FloatArray
    leg_length: FloatArray
    leg_force: FloatArray
    work: float
    mass: float

    @property
    def length_variation(self) -> float:
        """Variation of L over the single support, max L - min L [m]."""
        return float(self.leg_length.max() - self.leg_length.min())

    @property
    def peak_force(self) -> float:
        """Largest leg force over the single support [N]."""
        return float(self.leg_force.max())


def single_support_curves(
    gait: GaitParameters, model: ModelParameters, samples: int = 201
) -> SingleSupportCurves:
    """Sample the steady single support of a walk and compute L(t), F(t), W.

    Args:
        gait: The walk (S, T, double-support share, foot separation, mass, g).
        model: The model and its size.
        samples: Samples over the single support.

    Returns:
        The curves (point mass ``gait.mass`` at the COM, pivot at the stance foot).

    Raises:
        InfeasibleStepError: The model cannot realise the steady step.
    """
    pendulum = make_model(model, gait.gravity)
    steady = pendulum.steady_step(
        gait.step_length,
        gait.foot_separation,
        gait.single_support_duration,
        gait.double_support_duration,
    )
    time = np.linspace(0.0, steady.arc.duration, samples)
    pos, vel, acc = steady.arc.sample(time)
    pivot = np.zeros(3)
    force = leg_force(pos, acc, pivot, gait.mass, gait.gravity)
    rate = leg_length_rate(pos, vel, pivot)
    return SingleSupportCurves(
        model=pendulum.name,
        size=float(pendulum.size),
        step_length=gait.step_length,
        step_period=gait.step_period,
        time=time,
        leg_length=leg_length(pos, pivot),
        leg_force=force,
        work=work_integral(time, force, rate),
        mass=gait.mass,
    )


HeightRule = Callable[[GaitParameters], tuple[float, float]]


def fig4_curves(
    heights: HeightRule,
    step_lengths: Sequence[float] = FIG4_STEP_LENGTHS,
    step_periods: Sequence[float] = FIG4_STEP_PERIODS,
    base: GaitParameters | None = None,
) -> list[tuple[SingleSupportCurves, SingleSupportCurves]]:
    """(LIPM, CIPM) curves for every step length x period of Fig. 4.

    Args:
        heights: (h, r) for a walk, e.g. ``lambda g: (fh := fair_heights(g)).lipm_height,
            fh.cipm_radius`` (the rule of :mod:`cipm_core.fairness`).
        step_lengths: S values [m].
        step_periods: T values [s].
        base: Other walk parameters; defaults if None.

    Returns:
        One (LIPM, CIPM) pair per case, periods outer, step lengths inner.
    """
    base = base or GaitParameters()
    out = []
    for period in step_periods:
        for length in step_lengths:
            gait = _with_step(base, length, period)
            h, r = heights(gait)
            out.append(
                (
                    single_support_curves(gait, LipmParameters(com_height=h)),
                    single_support_curves(gait, CipmParameters(radius=r)),
                )
            )
    return out


def _with_step(base: GaitParameters, length: float, period: float) -> GaitParameters:
    return replace(base, step_length=length, step_period=period)


def fig4_figure(cases: Sequence[tuple[SingleSupportCurves, SingleSupportCurves]]) -> Figure:
    """Fig. 4: L(t) (top) and F(t) (bottom), one column per period, LIPM blue vs CIPM red.

    Args:
        cases: (LIPM, CIPM) curves from :func:`fig4_curves`.

    Returns:
        The figure.
    """
    periods = sorted({c[0].step_period for c in cases})
    fig = Figure(figsize=(6.0 * len(periods), 7.5), layout="constrained")
    axes = fig.subplots(2, len(periods), squeeze=False, sharex="col")
    for col, period in enumerate(periods):
        column = [c for c in cases if c[0].step_period == period]
        for k, pair in enumerate(sorted(column, key=lambda c: c[0].step_length)):
            style = _LINESTYLES[k % len(_LINESTYLES)]
            for curves in pair:
                symbol = "h" if curves.model == "lipm" else "r"
                label = (
                    f"{curves.model.upper()} S = {curves.step_length:.2f} m "
                    f"({symbol} = {curves.size:.3f} m)"
                )
                color = MODEL_COLORS.get(curves.model, "k")
                axes[0, col].plot(curves.time, curves.leg_length, style, color=color, label=label)
                axes[1, col].plot(curves.time, curves.leg_force, style, color=color, label=label)
        letter = "ab"[col] if col < 2 else str(col)
        axes[0, col].set_title(f"({letter}) T = {period:.1f} s: leg length L(t)")
        axes[1, col].set_title(f"({letter}) T = {period:.1f} s: leg force F(t)")
        axes[0, col].set_ylabel("L = |COM - pivot| [m]")
        axes[1, col].set_ylabel("F along the leg [N]")
        axes[1, col].set_xlabel("time in single support [s]")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="best")
    fig.suptitle(
        "Fig. 4: L(t) and F(t) over the single support of steady walking, LIPM (blue) vs "
        "CIPM (red),\nthree step lengths per period; h and r by the fairness rule, point mass "
        f"m = {cases[0][0].mass if cases else math.nan:.2f} kg at the COM"
    )
    return fig


@dataclass(frozen=True)
class SizeSweep:
    """One quantity of LIPM walks over h and of CIPM walks over r, for one walk (S, T).

    Attributes:
        step_length: S [m].
        step_period: T [s].
        quantity: What was measured, with its unit (for the colour bar).
        source: ``"library"`` or ``"simulation"``.
        heights: LIPM heights h, increasing, shape (H,) [m].
        lipm: The quantity for each h, shape (H,) (NaN where infeasible).
        radii: CIPM radii r, increasing, shape (R,) [m].
        cipm: The quantity for each r, shape (R,) (NaN where infeasible).
        fair_height: h of the fairness rule [m] (one of ``heights``).
        fair_radius: r of the fairness rule [m] (one of ``radii``).
    """

    step_length: float
    step_period: float
    quantity: str
    source: str
    heights: FloatArray
    lipm: FloatArray
    radii: FloatArray
    cipm: FloatArray
    fair_height: float
    fair_radius: float

    def __post_init__(self) -> None:
        if self.heights.shape != self.lipm.shape or self.radii.shape != self.cipm.shape:
            raise ParameterError(
                f"sweep shapes heights {self.heights.shape} vs lipm {self.lipm.shape}, "
                f"radii {self.radii.shape} vs cipm {self.cipm.shape} must match"
            )
        for name, grid, value in (
            ("heights", self.heights, self.fair_height),
            ("radii", self.radii, self.fair_radius),
        ):
            if not np.any(np.isclose(grid, value, rtol=0.0, atol=1e-9)):
                raise ParameterError(f"the rule's value {value} m must be one of the {name}")

    def ratio(self) -> FloatArray:
        """CIPM(r) / LIPM(h), shape (H, R) [1]."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray(self.cipm[None, :] / self.lipm[:, None], dtype=float)

    def ratio_at(self, height: float, radius: float) -> float:
        """The ratio at grid values h and r [1] (NaN if either run is missing)."""
        i = int(np.argmin(np.abs(self.heights - height)))
        j = int(np.argmin(np.abs(self.radii - radius)))
        return float(self.cipm[j] / self.lipm[i])

    @property
    def fair_ratio(self) -> float:
        """The ratio at the rule's (h, r) [1]."""
        return self.ratio_at(self.fair_height, self.fair_radius)

    def ratio_vs_height(self) -> FloatArray:
        """CIPM at the rule's r over LIPM at each h, shape (H,) [1]."""
        j = int(np.argmin(np.abs(self.radii - self.fair_radius)))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray(self.cipm[j] / self.lipm, dtype=float)

    def straightest_lipm(self) -> tuple[float, float]:
        """(h, ratio) of the highest h with a result: the straightest-knee LIPM of the sweep."""
        ratios = self.ratio_vs_height()
        finite = np.flatnonzero(np.isfinite(ratios))
        if not finite.size:
            return math.nan, math.nan
        return float(self.heights[finite[-1]]), float(ratios[finite[-1]])

    def most_favourable_lipm(self) -> tuple[float, float]:
        """(h, ratio) of the LIPM height that leaves CIPM (at the rule's r) the least edge."""
        ratios = self.ratio_vs_height()
        if not np.any(np.isfinite(ratios)):
            return math.nan, math.nan
        i = int(np.nanargmax(ratios))
        return float(self.heights[i]), float(ratios[i])


def sweep_grid(fair: float, low: float, high: float, count: int) -> FloatArray:
    """``count`` values from ``low`` to ``high`` with ``fair`` among them, increasing [m]."""
    if not (low <= fair <= high):
        raise ParameterError(f"rule value {fair} m must lie in [{low}, {high}] m")
    return np.union1d(np.linspace(low, high, count), [fair])


def library_sweep(
    gait: GaitParameters,
    heights: FloatArray,
    radii: FloatArray,
    fair_height: float,
    fair_radius: float,
) -> SizeSweep:
    """Single-support leg work W of LIPM over h and CIPM over r (steady step, library).

    Args:
        gait: The walk.
        heights: LIPM heights [m], containing ``fair_height``.
        radii: CIPM radii [m], containing ``fair_radius``.
        fair_height: The rule's h [m].
        fair_radius: The rule's r [m].

    Returns:
        The sweep; NaN where the model cannot realise the steady step.
    """

    def work(params: ModelParameters) -> float:
        try:
            return single_support_curves(gait, params).work
        except CipmError:
            return math.nan

    return SizeSweep(
        step_length=gait.step_length,
        step_period=gait.step_period,
        quantity="single-support leg work W [J]",
        source="library",
        heights=np.asarray(heights, dtype=float),
        lipm=np.array([work(LipmParameters(com_height=h)) for h in heights]),
        radii=np.asarray(radii, dtype=float),
        cipm=np.array([work(CipmParameters(radius=r)) for r in radii]),
        fair_height=fair_height,
        fair_radius=fair_radius,
    )


def _edges(values: FloatArray) -> FloatArray:
    mids = 0.5 * (values[1:] + values[:-1])
    first = values[0] - (mids[0] - values[0]) if values.size > 1 else values[0] - 0.001
    last = values[-1] + (values[-1] - mids[-1]) if values.size > 1 else values[-1] + 0.001
    return np.concatenate([[first], mids, [last]])


def sweep_figure(sweeps: Sequence[SizeSweep], knee_margin_deg: float | None = None) -> Figure:
    """The fairness sweep: CIPM/LIPM ratio versus h and r, one column per walk.

    One heat-map row per source (library W, simulated integral of |torque|) and a bottom row
    with the ratio at the rule's r as a function of h (every source): to the right of the
    rule's h the LIPM stands straighter than the rule allows.

    Args:
        sweeps: Sweeps of every walk and source.
        knee_margin_deg: The rule's knee margin, for the caption [deg].

    Returns:
        The figure.
    """
    walks = sorted({(s.step_length, s.step_period) for s in sweeps}, key=lambda k: k[0] / k[1])
    sources = [src for src in ("library", "simulation") if any(s.source == src for s in sweeps)]
    rows = len(sources) + 1
    fig = Figure(figsize=(6.0 * len(walks), 4.2 * rows), layout="constrained")
    axes = fig.subplots(rows, len(walks), squeeze=False)
    for col, (length, period) in enumerate(walks):
        title = f"v = {length / period:.3f} m/s (S = {length:.2f} m, T = {period:.2f} s)"
        line_ax = axes[-1, col]
        for row, source in enumerate(sources):
            sweep = next(
                (
                    s
                    for s in sweeps
                    if s.source == source and (s.step_length, s.step_period) == (length, period)
                ),
                None,
            )
            ax = axes[row, col]
            if sweep is None:
                ax.set_axis_off()
                continue
            ratio = sweep.ratio()
            finite = ratio[np.isfinite(ratio)]
            low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            mesh = ax.pcolormesh(
                _edges(sweep.heights),
                _edges(sweep.radii),
                ratio.T,
                cmap="viridis",
                vmin=low,
                vmax=max(high, low + 1e-6),
                shading="flat",
            )
            label = f"CIPM/LIPM ratio of {sweep.quantity.split(' [')[0]}"
            fig.colorbar(mesh, ax=ax, label=label)
            if finite.size >= 4 and ratio.shape[0] > 1 and ratio.shape[1] > 1:
                levels = np.unique(np.round(np.linspace(low, high, 6), 3))
                if low < 1.0 < high:
                    levels = np.union1d(levels, [1.0])
                lines = ax.contour(
                    sweep.heights, sweep.radii, ratio.T, levels=levels, colors="w", linewidths=0.8
                )
                ax.clabel(lines, fontsize=7, fmt="%.3g")
            ax.plot(
                [sweep.fair_height],
                [sweep.fair_radius],
                "k*",
                ms=12,
                label=f"rule: h = {sweep.fair_height:.4f} m, r = {sweep.fair_radius:.4f} m, "
                f"ratio {sweep.fair_ratio:.3f}",
            )
            ax.set_xlabel("LIPM height h [m]")
            ax.set_ylabel("CIPM radius r [m]")
            ax.set_title(f"{sweep.source}: {sweep.quantity}\n{title}", fontsize=9)
            ax.legend(fontsize=7, loc="lower right")
            at_r = sweep.ratio_vs_height()
            style = "o-" if source == "library" else "s--"
            line_ax.plot(
                sweep.heights,
                at_r,
                style,
                ms=4,
                label=f"{source}: {sweep.quantity.split(' [')[0]}",
            )
            line_ax.axvline(sweep.fair_height, color="0.5", lw=0.8)
        line_ax.axhline(1.0, color="k", lw=0.8)
        line_ax.set_xlabel(
            "LIPM height h [m] (grey line: the rule's h; right of it the LIPM "
            "knee is straighter than the rule allows)",
            fontsize=8,
        )
        line_ax.set_ylabel("CIPM/LIPM ratio at the rule's r [1]")
        line_ax.set_title(f"straighter-knee LIPM: ratio vs h, {title}", fontsize=9)
        line_ax.grid(True, alpha=0.3)
        line_ax.legend(fontsize=7, loc="best")
    margin = f" (every knee bent >= {knee_margin_deg:.0f} deg)" if knee_margin_deg else ""
    fig.suptitle(
        "Fairness sweep: CIPM/LIPM ratio versus LIPM height h and CIPM radius r "
        f"(star: the rule's values{margin});\ncontours labelled with the ratio; below 1 CIPM "
        "needs less"
    )
    return fig


@dataclass(frozen=True)
class RotationSweep:
    """The fairness rule and simulated torques over the foot-rotation angles, one walk (S, T).

    Each point scales the heel-toe preset's angles (0 = flat feet, 1 = the preset; windows
    kept); LIPM and CIPM stand at the rule's height for that rotation.

    Attributes:
        step_length: S [m].
        step_period: T [s].
        toe_off_deg: Toe-off angle of each point, shape (P,) [deg].
        heel_strike_deg: Heel-strike angle of each point, shape (P,) [deg].
        lipm_height: The rule's h, shape (P,) [m] (NaN where no height keeps the rule).
        cipm_radius: The rule's r, shape (P,) [m].
        lipm_stance_knee: LIPM's smallest stance-knee bend in single support, (P,) [deg].
        cipm_stance_knee: CIPM's, (P,) [deg].
        knee_ssp_ratio: CIPM/LIPM of the knees' time integral of |torque| in single support,
            simulated, shape (P,) [1] (NaN where a walk fell or could not be run).
        total_ratio: CIPM/LIPM of the whole-walk integral of |torque| over every joint, (P,).
    """

    step_length: float
    step_period: float
    toe_off_deg: FloatArray
    heel_strike_deg: FloatArray
    lipm_height: FloatArray
    cipm_radius: FloatArray
    lipm_stance_knee: FloatArray
    cipm_stance_knee: FloatArray
    knee_ssp_ratio: FloatArray
    total_ratio: FloatArray


def rotation_sweep_figure(sweeps: Sequence[RotationSweep]) -> Figure:
    """Heights (top) and CIPM/LIPM torque ratios (bottom) over the toe-off angle, per walk.

    Args:
        sweeps: One per walk.

    Returns:
        The figure (matplotlib, no pyplot state).
    """
    fig = Figure(figsize=(5.5 * len(sweeps), 7.0), layout="constrained")
    axes = fig.subplots(2, len(sweeps), squeeze=False)
    for col, sweep in enumerate(sweeps):
        top, bottom = axes[0, col], axes[1, col]
        x = sweep.toe_off_deg
        top.plot(x, 1e3 * sweep.lipm_height, "o-", color="tab:blue", label="LIPM h")
        top.plot(x, 1e3 * sweep.cipm_radius, "s-", color="tab:red", label="CIPM r")
        top.set_ylabel("fairness-rule height [mm]")
        twin = top.twinx()
        twin.plot(x, sweep.lipm_stance_knee, "o:", color="tab:blue", alpha=0.6)
        twin.plot(x, sweep.cipm_stance_knee, "s:", color="tab:red", alpha=0.6)
        twin.set_ylabel("smallest stance-knee bend in SSP [deg] (dotted)")
        top.set_title(
            f"v = {sweep.step_length / sweep.step_period:.3f} m/s (S = {sweep.step_length:.2f}"
            f" m, T = {sweep.step_period:.2f} s)"
        )
        top.legend(fontsize=8, loc="upper left")
        top.grid(True, alpha=0.3)
        bottom.axhline(1.0, color="0.5", lw=0.8)
        bottom.plot(x, sweep.knee_ssp_ratio, "o-", color="tab:purple",
                    label="knees, single support")
        bottom.plot(x, sweep.total_ratio, "s-", color="tab:green", label="all joints, whole walk")
        bottom.set_ylabel("CIPM / LIPM, time integral of |torque|")
        labels = [f"{t:.0f}/{h:.0f}" for t, h in zip(sweep.toe_off_deg, sweep.heel_strike_deg,
                                                       strict=True)]
        bottom.set_xticks(x, labels)
        bottom.set_xlabel("toe-off / heel-strike angle [deg] (0/0 = flat feet)")
        bottom.legend(fontsize=8)
        bottom.grid(True, alpha=0.3)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Write a figure as PNG (parent directories created) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
