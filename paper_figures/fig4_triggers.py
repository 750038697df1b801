r"""Fig. 4: the statistic χ against its bound α over time, relocation instants and triggers.

(a) Centralised trigger (one χ over the stacked 5 × w window against α) and
(b)(i)–(v) decentralised triggers (χ_i against α_i, robots 1–5), w = 3, in Scenario 2
(:mod:`paper_figures._ams`: N = 41, the closest faithful variant of the printed N = 10;
σ = 0.05; every robot relocated at k = 8, 10, 12).
(c) Robot 5 with w = 3, 5, 10 under one relocation of robot 5 only, ‖p‖ = 0.55 at k = 8
(the paper's Fig. 4(c); direction (1, 1)/√2, not printed), decentralised χ_5 against α_5
(top) and centralised χ against α (bottom); each bound calibrated on the same nominal data
set with its own w.

Green: χ < α (no trigger); red: χ ≥ α (trigger); black dots on the axis: relocation
instants of the robot (or of any robot, for the centralised panel); red crosses:
triggers. χ is NaN (not drawn) until the window is full. Each panel title gives the
number of triggers N_T (steps k ≥ 1). Output: ``fig4_triggers.png``.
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


def _panel(ax: Any, chi: np.ndarray, alpha: float, fired: np.ndarray, events: list[int],
           title: str) -> None:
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
    ax.plot(trig, np.clip(chi[trig], bottom, top) if trig.size else trig, "x", color="tab:red",
            ms=5, mew=1.2)
    ax.plot(events, np.full(len(events), bottom * 1.15), "o", color="k", ms=3.5)
    ax.set_yscale("log")
    ax.set_ylim(bottom, top)
    ax.set_title(f"{title}: N_T = {trig.size}", fontsize=7.5)
    ax.tick_params(labelsize=6.5)
    ax.grid(True, lw=0.3)


def figure(fast: bool) -> Figure:
    s = setting()
    fig = Figure(figsize=(12.0, 9.0), dpi=120)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(4, 6)
    cen = scenario2("centralised", fast)
    dec = scenario2("decentralised", fast)
    b = bounds(fast)
    all_steps = sorted({p.step for p in cen.perturbations})
    ax = fig.add_subplot(gs[0, :3])
    _panel(ax, np.asarray(cen.trigger_statistic[:, 0]), b.alpha_central, cen.trigger[:, 0],
           all_steps, f"(a) centralised, w = {b.w}, α = {b.alpha_central:.4f}")
    ax.set_ylabel("χ(δ̄)", fontsize=8)
    for j, rb in enumerate(s.formation.robots):
        i = dec.index(rb.id)
        ev = sorted({p.step for p in dec.perturbations if p.robot in (rb.id, rb.leader)})
        ax = fig.add_subplot(gs[1 + j // 3, (j % 3) * 2:(j % 3) * 2 + 2])
        _panel(ax, np.asarray(dec.trigger_statistic[:, i]), float(b.alpha[i]),
               dec.trigger[:, i], ev,
               f"(b)({'i ii iii iv v'.split()[j]}) robot {rb.id}, α_{rb.id} = "
               f"{b.alpha[i]:.4f}")
    ax = fig.add_subplot(gs[0, 3:])
    ax.axis("off")
    ax.text(0, 0.95, f"N = {s.horizon} (printed N = {s.formation.horizon} infeasible; "
                     f"closest faithful variant)\nσ = {s.noise:g}, γ = {GAMMA:g}; "
                     f"(a), (b): every robot relocated at k = "
                     f"{', '.join(map(str, all_steps))}\n(c): robot {ROBOT_C} only, "
                     f"‖p‖ = {P_NORM} at k = {P_STEP}\ngreen χ < α, red χ ≥ α, "
                     f"× trigger, • relocation" + ("\nfast mode" if fast else ""),
            fontsize=8, va="top", transform=ax.transAxes)
    pert = single_relocation()
    for c, w in enumerate(WINDOWS_C):
        bw = bounds(fast, GAMMA, w)
        rd = scenario2("decentralised", fast, 0, w, pert)
        rc = scenario2("centralised", fast, 0, w, pert)
        i = rd.index(ROBOT_C)
        ax = fig.add_subplot(gs[3, 2 * c:2 * c + 2])
        _panel(ax, np.asarray(rd.trigger_statistic[:, i]), float(bw.alpha[i]),
               rd.trigger[:, i], [P_STEP],
               f"(c) robot {ROBOT_C}, dec., w = {w}, α_5 = {bw.alpha[i]:.4f}")
        inset = ax.inset_axes([0.55, 0.55, 0.43, 0.4])
        _panel(inset, np.asarray(rc.trigger_statistic[:, 0]), bw.alpha_central,
               rc.trigger[:, 0], [P_STEP], f"cen., α = {bw.alpha_central:.3f}")
        inset.title.set_fontsize(6)
        inset.tick_params(labelsize=5)
        ax.set_xlabel("step k", fontsize=8)
    fig.suptitle("Fig. 4 reproduced: χ(δ̄) against α, relocations and triggers", fontsize=10)
    fig.tight_layout()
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
