"""Figures of closed-loop runs. The only module of segsets that imports matplotlib.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas
(no pyplot, no global backend switch, no display needed) and written atomically.

Drawn for a :class:`~segsets.sim.SimResult`:

* each robot's trajectory (leaders solid, followers dashed, one colour per group), start
  (circle) and end (square);
* Ω_e in positions: ``x_s − Ω_e`` around a leader's goal, and ``x_L[T] − Ω_e`` around
  the leader's *final* position for a follower (the set a follower's position must
  reach, since ``x = x_d − e``);
* relocations: a dashed circle of radius ‖p‖ around the position before the jump and a
  cross at the position after it, labelled with the step.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

__all__ = ["draw_run", "save_figure", "trajectory_figure"]

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def _omega_polygon(centre: np.ndarray, omega: Any) -> np.ndarray:
    """Vertices of ``centre − Ω`` (positions whose error lies in Ω)."""
    V = np.asarray(omega.vertices, dtype=float)
    return centre[None, :] - V


def draw_run(ax: Any, result: Any, *, label: str | None = None, linestyle: str | None = None,
             colour: str | None = None, sets: bool = True, perturbations: bool = True,
             markers: bool = True, linewidth: float = 1.2) -> None:
    """Draw one run on ``ax`` (see the module docstring for what is drawn).

    ``linestyle``/``colour`` override the per-role style and the per-group colours (used to
    overlay several runs as in the paper's Fig. 2).
    """
    P = np.asarray(result.positions)
    n = P.shape[1]
    by_id = {int(i): k for k, i in enumerate(result.ids)}
    first = True
    for i in range(n):
        lead = str(result.roles[i]) == "leader"
        c = colour or _COLOURS[int(result.groups[i]) % len(_COLOURS)]
        ls = linestyle or ("-" if lead else "--")
        lab = None
        if label is not None and first:
            lab, first = label, False
        elif label is None:
            lab = f"robot {int(result.ids[i])} ({'L' if lead else 'F'})"
        ax.plot(P[:, i, 0], P[:, i, 1], ls, color=c, lw=linewidth, label=lab)
        if markers:
            ax.plot(P[0, i, 0], P[0, i, 1], "o", color=c, ms=4)
            ax.plot(P[-1, i, 0], P[-1, i, 1], "s", color=c, ms=4)
            ax.annotate(str(int(result.ids[i])), P[0, i], textcoords="offset points",
                        xytext=(3, 3), fontsize=7, color=c)
        if sets:
            centre = (np.asarray(result.goals[i], dtype=float) if lead
                      else P[-1, by_id[int(result.leaders[i])]])
            poly = _omega_polygon(centre, result.omegas[i])
            ax.add_patch(Polygon(poly, closed=True, fill=False, ec=c, lw=0.8, alpha=0.9))
    if perturbations:
        for p in result.perturbations:
            i = by_id[p.robot]
            after = P[p.step, i]
            d = np.asarray(p.displacement, dtype=float)
            before = after - d
            ax.add_patch(Circle(before, float(np.linalg.norm(d)), fill=False, ls="--",
                                ec="black", lw=0.7))
            ax.plot(after[0], after[1], "x", color="black", ms=4)
            ax.annotate(f"k={p.step}", after, textcoords="offset points", xytext=(3, -8),
                        fontsize=6)


def trajectory_figure(result: Any, *, title: str | None = None,
                      size: tuple[float, float] = (6.0, 6.0), inset: bool = True) -> Figure:
    """A figure of one run; with ``inset`` a zoom on the goals (where Ω_e is visible)."""
    fig = Figure(figsize=size, dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_run(ax, result)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.grid(True, lw=0.3)
    ax.set_title(title or f"{result.name}: N = {result.horizon}, "
                 f"collision avoidance {'on' if result.collision else 'off'}", fontsize=9)
    if result.n_robots <= 12:
        ax.legend(fontsize=7, loc="best")
    if inset and result.n_robots <= 50:
        _goal_inset(fig, ax, [result])
    return fig


def _goal_inset(fig: Figure, ax: Any, results: Sequence[Any], **kw: Any) -> None:
    """A small axis zoomed on every group's final position."""
    P = np.concatenate([np.asarray(r.positions)[-1] for r in results])
    lo, hi = P.min(axis=0) - 0.8, P.max(axis=0) + 0.8
    span = hi - lo
    if np.any(span > 0.35 * (np.ptp(np.concatenate([np.asarray(r.positions).reshape(-1, 2)
                                                    for r in results]), axis=0) + 1e-9)):
        return  # goals are spread over the arena: an inset would not zoom
    sub = ax.inset_axes([0.58, 0.04, 0.4, 0.4])
    for r in results:
        draw_run(sub, r, label="", markers=False, perturbations=False, **kw)
    sub.set_xlim(lo[0], hi[0])
    sub.set_ylim(lo[1], hi[1])
    sub.set_aspect("equal", adjustable="datalim")
    sub.tick_params(labelsize=6)
    sub.set_title("goals, Ω_e", fontsize=7)


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as PNG atomically (temporary file, then :func:`os.replace`)."""
    from segsets.sim import atomic_write

    return atomic_write(Path(path), lambda fh: fig.savefig(fh, format="png",
                                                           bbox_inches="tight"))
