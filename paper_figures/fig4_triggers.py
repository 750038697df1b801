r"""Fig. 4: the statistic χ against its bound α over time, relocation instants and triggers.

(a) Centralised trigger (one χ over the stacked 5 × w window against α) and
(b)(i)–(v) decentralised triggers (χ_i against α_i, robots 1–5), w = 3, in Scenario 2
(:mod:`paper_figures._ams`: N = 41, the closest faithful variant of the printed N = 10;
σ = 0.05; every robot relocated at k = 8, 10, 12).
(c) Robot 5 with w = 3, 5, 10 under one relocation of robot 5 only, ‖p‖ = 0.55 at k = 8
(the paper's Fig. 4(c); direction (1, 1)/√2, not printed): decentralised χ_5 against α_5
(row c1) and centralised χ against α (row c2, in panels of their own, not insets); each
bound calibrated on the same nominal data set with its own w.

Green: χ < α (no trigger); red: χ ≥ α (trigger); black dots on the axis: relocation
instants of the robot (or of any robot, for the centralised panel); red crosses:
triggers — all in the figure's legend. χ is NaN (not drawn) until the window is full.
Each panel title gives the number of triggers N_T (steps k ≥ 1); every panel has its own
axis labels (χ in m²: deviations are distances and M = I). Output: ``fig4_triggers.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from paper_figures import ROOT, fast_mode
from paper_figures._ams import GAMMA, bounds, scenario2, setting
from segsets.plot import save_figure
from segsets.sim import Perturbation

WINDOWS_C = (3, 5, 10)
ROBOT_C = 5
P_NORM = 0.55
P_STEP = 8


def single_relocation() -> tuple[Perturbation, ...]:
    """Robot 5 jumps by ‖p‖ = 0.55 along (1, 1)/√2 at k = 8 (Fig. 4(c))."""
    d = P_NORM / math.sqrt(2.0)
    return (Perturbation(P_STEP, ROBOT_C, (d, d)),)


#: Unit of χ: deviations δ are distances (m) and M = I, so χ = Σ (δ − μ̂)² is in m².
CHI_UNIT = "m²"


def _panel(
    ax: Any,
    chi: np.ndarray,
    alpha: float,
    fired: np.ndarray,
    events: list[int],
    title: str,
    ylabel: str = "χ(δ̄)",
    h: float | None = None,
) -> None:
    k = np.arange(chi.size)
    ok = np.isfinite(chi)
    top = max(float(np.nanmax(chi)) if ok.any() else alpha, alpha) * 3.0
    bottom = max(min(float(np.nanmin(chi[ok])) if ok.any() else alpha, alpha) / 3.0, 1e-6)
    ax.axhspan(bottom, alpha, color="tab:green", alpha=0.12, lw=0)
    ax.axhspan(alpha, top, color="tab:red", alpha=0.10, lw=0)
    ax.axhline(alpha, color="k", lw=0.8, ls="--")
    ax.plot(k[ok], chi[ok], "-", color="0.2", lw=1.0, marker=".", ms=3)
    trig = np.flatnonzero(fired)
    trig = trig[trig >= 1]
    ax.plot(
        trig,
        np.clip(chi[trig], bottom, top) if trig.size else trig,
        "x",
        color="tab:red",
        ms=5,
        mew=1.2,
    )
    ax.plot(events, np.full(len(events), bottom * 1.15), "o", color="k", ms=3.5, clip_on=False)
    ax.set_yscale("log")
    ax.set_ylim(bottom, top)
    ax.set_xlim(-0.5, chi.size - 0.5)
    ax.set_title(f"{title}: N_T = {trig.size}", fontsize=7.5)
    ax.set_xlabel("step k" + (f" (h = {h:g} s)" if h else ""), fontsize=7)
    ax.set_ylabel(f"{ylabel} [{CHI_UNIT}]", fontsize=7)
    ax.tick_params(labelsize=6.5)
    ax.grid(True, lw=0.3)


def legend_handles() -> list[Any]:
    """What every panel draws, for the figure's legend."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Line2D(
            [], [], color="0.2", lw=1.0, marker=".", ms=3, label="χ (NaN until the window is full)"
        ),
        Line2D([], [], color="k", lw=0.8, ls="--", label="bound α"),
        Patch(color="tab:green", alpha=0.25, label="χ < α: no trigger"),
        Patch(color="tab:red", alpha=0.2, label="χ ≥ α: trigger"),
        Line2D(
            [],
            [],
            color="tab:red",
            ls="none",
            marker="x",
            ms=5,
            mew=1.2,
            label="trigger (fed the measurement), k ≥ 1",
        ),
        Line2D(
            [],
            [],
            color="k",
            ls="none",
            marker="o",
            ms=3.5,
            label="relocation instant (of the robot or its leader;\n"
            "of any robot in the centralised panels)",
        ),
    ]


def figure(fast: bool) -> Figure:
    from paper_figures import reporter

    s = setting()
    fig = Figure(figsize=(12.0, 12.5), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(5, 6)
    pert = single_relocation()
    with reporter(total=2 + 2 * len(WINDOWS_C), desc="fig4", unit="run") as bar:
        cen = scenario2("centralised", fast)
        bar.update(1)
        dec = scenario2("decentralised", fast)
        bar.update(1)
        runs_c = {}
        for w in WINDOWS_C:
            runs_c[w] = (
                scenario2("decentralised", fast, 0, w, pert),
                scenario2("centralised", fast, 0, w, pert),
            )
            bar.update(2)
    b = bounds(fast)
    h = cen.h
    all_steps = sorted({p.step for p in cen.perturbations})
    ax = fig.add_subplot(gs[0, :3])
    _panel(
        ax,
        np.asarray(cen.trigger_statistic[:, 0]),
        b.alpha_central,
        cen.trigger[:, 0],
        all_steps,
        f"(a) centralised, w = {b.w}, α = {b.alpha_central:.4f}",
        h=h,
    )
    for j, rb in enumerate(s.formation.robots):
        i = dec.index(rb.id)
        ev = sorted({p.step for p in dec.perturbations if p.robot in (rb.id, rb.leader)})
        ax = fig.add_subplot(gs[1 + j // 3, (j % 3) * 2 : (j % 3) * 2 + 2])
        _panel(
            ax,
            np.asarray(dec.trigger_statistic[:, i]),
            float(b.alpha[i]),
            dec.trigger[:, i],
            ev,
            f"(b)({'i ii iii iv v'.split()[j]}) robot {rb.id}, α_{rb.id} = {b.alpha[i]:.4f}",
            ylabel=f"χ_{rb.id}(δ̄_{rb.id})",
            h=h,
        )
    ax = fig.add_subplot(gs[0, 3:])
    ax.axis("off")
    ax.text(
        0,
        0.95,
        f"N = {s.horizon} (printed N = {s.formation.horizon} infeasible; "
        f"closest faithful variant)\nσ = {s.noise:g}, γ = {GAMMA:g}; "
        f"(a), (b): every robot relocated at k = "
        f"{', '.join(map(str, all_steps))}\n(c): robot {ROBOT_C} only, "
        f"‖p‖ = {P_NORM} at k = {P_STEP}; decentralised χ_{ROBOT_C} (c1) and "
        f"centralised χ (c2),\neach bound calibrated with its own w"
        + ("\nfast mode" if fast else ""),
        fontsize=8,
        va="top",
        transform=ax.transAxes,
    )
    n_b = len(s.formation.robots)
    if n_b % 3:
        leg_ax = fig.add_subplot(gs[1 + n_b // 3, (n_b % 3) * 2 :])
        leg_ax.axis("off")
        leg_ax.legend(handles=legend_handles(), loc="center", fontsize=7.5, frameon=False)
    else:  # no free slot: the legend goes under the text
        ax.legend(handles=legend_handles(), loc="lower left", fontsize=7, frameon=False)
    for c, w in enumerate(WINDOWS_C):
        bw = bounds(fast, GAMMA, w)
        rd, rc = runs_c[w]
        i = rd.index(ROBOT_C)
        ax = fig.add_subplot(gs[3, 2 * c : 2 * c + 2])
        _panel(
            ax,
            np.asarray(rd.trigger_statistic[:, i]),
            float(bw.alpha[i]),
            rd.trigger[:, i],
            [P_STEP],
            f"(c1) robot {ROBOT_C}, decentralised, w = {w}, α_{ROBOT_C} = {bw.alpha[i]:.4f}",
            ylabel=f"χ_{ROBOT_C}(δ̄_{ROBOT_C})",
            h=h,
        )
        ax = fig.add_subplot(gs[4, 2 * c : 2 * c + 2])
        _panel(
            ax,
            np.asarray(rc.trigger_statistic[:, 0]),
            bw.alpha_central,
            rc.trigger[:, 0],
            [P_STEP],
            f"(c2) centralised, w = {w}, α = {bw.alpha_central:.4f}",
            h=h,
        )
    fig.suptitle("Fig. 4 reproduced: χ(δ̄) against α, relocations and triggers", fontsize=10)
    return fig


def main(out: Path, *, fast: bool = False) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [save_figure(figure(fast), out / "fig4_triggers.png")]


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Fig. 4: χ against α, relocations, triggers")
    ap.add_argument("--out", type=Path, default=ROOT / "paper_figures" / "out")
    ap.add_argument("--fast", action="store_true")
    a = ap.parse_args()
    for f in main(a.out, fast=fast_mode(a.fast)):
        print(f)
