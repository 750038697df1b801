"""Fig. 2 (trajectories): both simulation scenarios of Sec. V-A, for both readings of the starts.

Per reading (``fig2_trajectories_errors.png``: the starts as printed, initial errors;
``fig2_trajectories_positions.png``: read as positions) one figure with

(a) the arena: "No Obst., No Prtb." (collision avoidance off, no relocations) in black
    solid lines and Scenario 1 ("Obst., Prtb., No AMS": avoidance on, relocations
    ‖p‖∞ <= 0.6 at k = 8, 10, 12) in red dash-dotted lines, as in the paper's Fig. 2;
    relocations as dashed circles (radius ‖p‖ around the position before the jump) with
    a cross where the robot landed;
(b), (c) a zoom on each group's goal with Ω_e drawn in positions: ``x_s − Ω_e`` around
    the leader's goal and ``x_L[T] − Ω_e`` around the leader's final position for each
    follower.

Horizon: the smallest feasible one (:func:`segsets.sim.auto_horizon`; the printed
N = 10 is infeasible). The runs are shared with :mod:`paper_figures.table2`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from paper_figures import ROOT, fast_mode, paper_run, reporter
from segsets.plot import axis_labels, draw_run, legend_extras, save_figure

STYLES = {
    "nominal": ("black", "-", "no obst., no prtb."),
    "scenario1": ("tab:red", "-.", "obst., prtb., no AMS"),
}


def figure(reading: str, fast: bool) -> Figure:
    runs = {}
    with reporter(total=len(STYLES), desc=f"fig2 ({reading})", unit="run") as bar:
        for row in STYLES:
            runs[row] = paper_run(reading, row, fast)
            bar.update(1)
    fm = runs["nominal"][0]
    fig = Figure(figsize=(11.0, 6.4), dpi=130, layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 3, width_ratios=[2.2, 1, 1])
    ax = fig.add_subplot(gs[:, 0])
    zooms = [fig.add_subplot(gs[0, 1 + g]) for g in range(min(2, len(fm.groups)))]
    zooms += [fig.add_subplot(gs[1, 1 + g]) for g in range(min(2, len(fm.groups)))]
    for j, (row, (col, ls, label)) in enumerate(STYLES.items()):
        res = runs[row][3]
        draw_run(
            ax,
            res,
            label=f"{label} (N = {res.horizon})",
            colour=col,
            linestyle=ls,
            sets=False,
            perturbations=(row == "scenario1"),
            ids=(j == 0),
        )
    ax.margins(0.08)  # ids beside starts on the edge stay off the tick labels
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    axis_labels(ax)
    handles, _ = ax.get_legend_handles_labels()
    handles += legend_extras(runs["scenario1"][3], sets=True, perturbations=True)
    ax.legend(
        handles=handles,
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
        ncol=2,
        frameon=False,
    )
    ax.set_title(f"(a) {fm.name}: starts read as {reading}", fontsize=9)
    # zooms: top row nominal, bottom row scenario 1, one column per group (first two)
    for r_i, row in enumerate(STYLES):
        col, ls, label = STYLES[row]
        res = runs[row][3]
        for g in range(min(2, len(fm.groups))):
            sub = zooms[r_i * min(2, len(fm.groups)) + g]
            draw_run(
                sub,
                res,
                label="",
                colour=col,
                linestyle=ls,
                sets=True,
                perturbations=False,
                markers=False,
            )
            members = np.flatnonzero(np.asarray(res.groups) == g)
            P = np.asarray(res.positions)[-1, members]
            c = P.mean(axis=0)
            half = max(0.9, float(np.abs(P - c).max()) + 0.3)
            sub.set_xlim(c[0] - half, c[0] + half)
            sub.set_ylim(c[1] - half, c[1] + half)
            sub.set_aspect("equal")
            sub.tick_params(labelsize=6)
            sub.grid(True, lw=0.3)
            axis_labels(sub, fontsize=6.5)
            sub.set_title(f"({'bc'[g]}{r_i + 1}) group {g + 1}, {label}: Ω_e", fontsize=7)
    return fig


def main(out: Path, *, fast: bool = False) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [
        save_figure(figure(reading, fast), out / f"fig2_trajectories_{reading}.png")
        for reading in ("errors", "positions")
    ]


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Fig. 2: trajectories of both scenarios")
    ap.add_argument("--out", type=Path, default=ROOT / "paper_figures" / "out")
    ap.add_argument("--fast", action="store_true")
    a = ap.parse_args()
    for f in main(a.out, fast=fast_mode(a.fast)):
        print(f)
