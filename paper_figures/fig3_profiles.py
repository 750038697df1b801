"""Fig. 3 (simulation part): velocity and acceleration profiles of robots 1 and 2 under AMS.

Robots 1 (leader) and 2 (its follower) in Scenario 2 (:mod:`paper_figures._ams`: N = 41,
the closest faithful variant of the printed N = 10; σ = 0.05; the paper's relocations at
k = 8, 10, 12), for no AMS (always measured, red solid), the centralised Chernoff trigger
(green dashed) and the decentralised one (blue dotted), on the same relocations and the
same noise draw — the paper's Fig. 3(a).

Rows: ``‖u[k]‖`` (applied velocity, k = 0..T−1) and ``‖(u[k+1] − u[k])/h‖`` (acceleration,
k = 0..T−2), in m/s and m/s² (positions in metres, h in seconds; see
:data:`segsets.plot.LENGTH_UNIT`); relocation instants as grey vertical lines (in the
legend); each legend gives the run's v_rms / a_rms (:func:`segsets.metrics.rms_profile`).
Output: ``fig3_profiles.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from paper_figures import ROOT, fast_mode, reporter
from paper_figures._ams import paper_relocations, profiles, scenario2, setting
from segsets.metrics import rms_profile
from segsets.plot import save_figure

STYLES = {
    "off": ("tab:red", "-", "no AMS"),
    "centralised": ("tab:green", "--", "centralised Chernoff"),
    "decentralised": ("tab:blue", ":", "decentralised Chernoff"),
}
ROBOTS = (1, 2)


def figure(fast: bool) -> Figure:
    runs = {}
    with reporter(total=len(STYLES), desc="fig3", unit="run") as bar:
        for m in STYLES:
            runs[m] = scenario2(m, fast)
            bar.update(1)
    steps = sorted({p.step for p in paper_relocations()})
    fig = Figure(figsize=(10.0, 5.6), dpi=130)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(ROBOTS), sharex=True)
    for c, rid in enumerate(ROBOTS):
        for m, (col, ls, lab) in STYLES.items():
            res = runs[m]
            i = res.index(rid)
            v, a = profiles(res, i)
            vr, ar = rms_profile(res.u[:, i], res.h)
            axes[0, c].plot(
                np.arange(v.size), v, ls, color=col, lw=1.2, label=f"{lab}: v_rms {vr:.3f} m/s"
            )
            axes[1, c].plot(
                np.arange(a.size) + 0.5,
                a,
                ls,
                color=col,
                lw=1.2,
                label=f"{lab}: a_rms {ar:.3f} m/s²",
            )
        role = str(runs["off"].roles[runs["off"].index(rid)])
        h = runs["off"].h
        for r, (name, unit) in enumerate(
            (("velocity ‖u[k]‖", "m/s"), ("acceleration ‖Δu/h‖", "m/s²"))
        ):
            ax = axes[r, c]
            for j, k in enumerate(steps):
                ax.axvline(
                    k,
                    color="0.6",
                    lw=0.7,
                    zorder=0,
                    label=(f"relocations, k = {', '.join(map(str, steps))}" if j == 0 else None),
                )
            ax.grid(True, lw=0.3)
            lo, hi = ax.get_ylim()
            ax.set_ylim(lo, hi + 0.75 * (hi - lo))  # head room: the legend covers no data
            ax.legend(fontsize=6.5, loc="upper right")
            ax.set_ylabel(f"{name} [{unit}]", fontsize=8)
            ax.tick_params(labelsize=7, labelbottom=True)
            ax.set_xlabel(f"step k (h = {h:g} s)", fontsize=8)
            ax.set_title(f"({('i', 'ii')[r]}) robot {rid} ({role}): {name}", fontsize=8)
    s = setting()
    fig.suptitle(
        f"Fig. 3(a) reproduced: N = {s.horizon} (printed N = {s.formation.horizon} "
        f"infeasible; closest faithful variant), σ = {s.noise:g}, relocations at "
        f"k = {', '.join(map(str, steps))} (grey)" + (", fast mode" if fast else ""),
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def main(out: Path, *, fast: bool = False) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [save_figure(figure(fast), out / "fig3_profiles.png")]


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Fig. 3: velocity and acceleration profiles")
    ap.add_argument("--out", type=Path, default=ROOT / "paper_figures" / "out")
    ap.add_argument("--fast", action="store_true")
    a = ap.parse_args()
    for f in main(a.out, fast=fast_mode(a.fast)):
        print(f)
