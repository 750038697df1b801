"""Figures of runs and campaigns. The only module of segsets that imports matplotlib.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas
(no pyplot, no global backend switch, no display needed) and written atomically.

Drawn for a :class:`~segsets.sim.SimResult` (:func:`trajectory_figure`):

* each robot's trajectory in its own style (:func:`robot_style`: colour, line style and,
  past 20 robots, a marker — distinct for :data:`DISTINCT_STYLES` robots); leaders with
  thicker lines; the legend says "leader of group g" / "follower of robot j";
* its start (circle) and end (square), both in the legend; the robot's id beside its
  start, spread apart where several robots start on one point (the paper's scenario as
  printed puts robots 2 and 4 on (−5, −5));
* Ω_e in positions: ``x_s − Ω_e`` around a leader's goal, and ``x_L[T] − Ω_e`` around
  the leader's *final* position for a follower (the set a follower's position must
  reach, since ``x = x_d − e``), shown in one zoom panel per group;
* relocations: a dashed circle of radius ‖p‖ around the position before the jump and a
  marker where the robot landed, one marker shape per relocation step, each step in the
  legend ("landed after relocation at k = 8") — no text labels that could pile up on
  each other;
* for an AMS run (some robot not fed its measurement at some step), a raster of the
  steps at which each robot was triggered, with its relocations (:func:`trigger_raster`).

Drawn for a :class:`~segsets.campaign.CampaignResult` of an e0 grid sweep
(:func:`campaign_heatmap`): one result field over the grid of one slice of the other axes.

Lengths are in :data:`LENGTH_UNIT` (metres): the scenario files carry no unit key; the
letter gives the sampling time in seconds (h = 0.2 s) and its experiment in metres (a
3 m × 3 m arena, r = 0.3 m, ‖u‖∞ <= 0.22 m/s); its simulation (Sec. V-A) states no length
unit, and metres are the reading consistent with both.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from matplotlib.patheffects import withStroke

from segsets.tolerance import GEOM_TOL

__all__ = [
    "DISTINCT_STYLES",
    "LENGTH_UNIT",
    "axis_labels",
    "backend_kept",
    "campaign_heatmap",
    "draw_run",
    "label_offsets",
    "legend_extras",
    "robot_style",
    "save_figure",
    "trajectory_figure",
    "trigger_raster",
]

#: Unit of every position axis (see the module docstring).
LENGTH_UNIT = "m"


@contextlib.contextmanager
def backend_kept() -> Iterator[None]:
    """Run the body, then switch matplotlib back to the backend it had before.

    For imports that switch the global backend (``irsim`` does, see
    :func:`segsets.irsim_plant.require_irsim`). The backend is restored however the body
    ends, an exception included; a failure to restore it is ignored (the body's outcome,
    or its exception, is what the caller sees).

    Examples
    --------
    >>> before = matplotlib.get_backend()
    >>> with backend_kept():
    ...     matplotlib.use("svg")
    >>> matplotlib.get_backend() == before
    True
    """
    before = matplotlib.get_backend()
    try:
        yield
    finally:
        with contextlib.suppress(Exception):
            matplotlib.use(before)


_COLOURS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)
_LINESTYLES = ("-", "--", "-.", ":")
_MARKERS = ("", "o", "^", "v", "D", "P", "X", "*")
_CYCLE = 20  # lcm(len(_COLOURS), len(_LINESTYLES))

#: Robots with pairwise distinct (colour, line style, marker): 20 × len(markers).
DISTINCT_STYLES = _CYCLE * len(_MARKERS)

#: Marker of the landing point of a relocation, by the rank of its step among the run's
#: relocation steps (cycled).
_RELOCATION_MARKERS = ("x", "+", "1", "*", "4", "|", "3", "_")


def robot_style(index: int) -> dict[str, Any]:
    """The line style of the robot at position ``index`` (0-based) of a run.

    Colour and line style cycle together (10 colours × 4 line styles: 20 distinct pairs),
    and every 20 robots the marker on the line changes, so that the first
    :data:`DISTINCT_STYLES` robots are pairwise distinct.
    """
    i = int(index)
    if i < 0:
        raise ValueError(f"index: expected >= 0, got {index}")
    return {
        "color": _COLOURS[i % len(_COLOURS)],
        "linestyle": _LINESTYLES[i % len(_LINESTYLES)],
        "marker": _MARKERS[(i // _CYCLE) % len(_MARKERS)],
    }


def label_offsets(
    points: np.ndarray,
    *,
    near: float,
    headings: np.ndarray | None = None,
    gap: float = 7.0,
    step: float = 9.0,
) -> list[tuple[float, float]]:
    """Text offsets (points) for labels at ``points``, apart where points coincide.

    A label sits ``gap`` points from its point, opposite its ``heading`` (the direction in
    which the robot leaves its start, so that the label is not drawn over its own line;
    up-right when no heading is given or it is zero). Points closer than ``near`` (data
    units) to an earlier point get their label moved ``step`` points further, across the
    heading, once per earlier point of the cluster: robots starting on one point get
    labels side by side instead of on top of each other.

    Parameters
    ----------
    points : ndarray (n, 2)
        Where the labels belong (data units).
    near : float
        Points closer than this (data units) form a cluster.
    headings : ndarray (n, 2), optional
        Each point's direction of travel; the label goes the other way.
    gap : float
        Distance of a label from its point, in typographic points.
    step : float
        Extra offset per earlier point of a cluster, in typographic points.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 2)
    H = np.zeros_like(P) if headings is None else np.asarray(headings, dtype=float).reshape(-1, 2)
    out = []
    rank = [0] * len(P)
    for i in range(len(P)):
        for j in range(i):
            if np.linalg.norm(P[i] - P[j]) < near:
                rank[i] = max(rank[i], rank[j] + 1)
        nrm = float(np.linalg.norm(H[i]))
        d = -H[i] / nrm if nrm > 0 else np.array([np.sqrt(0.5), np.sqrt(0.5)])
        perp = np.array([d[1], -d[0]])
        o = gap * d + step * rank[i] * perp
        out.append((float(o[0]), float(o[1])))
    return out


def _omega_polygon(centre: np.ndarray, omega: Any) -> np.ndarray:
    """Vertices of ``centre − Ω`` (positions whose error lies in Ω)."""
    V = np.asarray(omega.vertices, dtype=float)
    return centre[None, :] - V


def _robot_label(result: Any, i: int) -> str:
    rid = int(result.ids[i])
    if str(result.roles[i]) == "leader":
        return f"robot {rid}: leader, group {int(result.groups[i]) + 1}"
    return f"robot {rid}: follower of robot {int(result.leaders[i])}"


def _set_centre(result: Any, i: int, P: np.ndarray, by_id: dict[int, int]) -> np.ndarray:
    if str(result.roles[i]) == "leader":
        return np.asarray(result.goals[i], dtype=float)
    return P[-1, by_id[int(result.leaders[i])]]


def draw_run(
    ax: Any,
    result: Any,
    *,
    label: str | None = None,
    linestyle: str | None = None,
    colour: str | None = None,
    sets: bool = True,
    perturbations: bool = True,
    markers: bool = True,
    linewidth: float = 1.2,
    ids: bool = True,
    only: Sequence[int] | None = None,
) -> None:
    """Draw one run on ``ax`` (see the module docstring for what is drawn).

    ``linestyle``/``colour`` override the per-robot style (used to overlay several runs
    in one style each, as in the paper's Fig. 2); ``label`` is then the run's single
    legend entry (``""``: none). ``ids`` writes each robot's id beside its start;
    ``only`` restricts the drawing to these robot positions (0-based).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimResult
        The run (:func:`segsets.sim.simulate`, or a loaded log with the same fields).
    label : str, optional
        The run's one legend entry when ``linestyle``/``colour`` override the style.
    linestyle, colour : str, optional
        One style for every robot instead of the per-robot cycle.
    sets : bool
        Draw each robot's Ω_e at its final desired position.
    perturbations : bool
        Mark relocations (circle and landing marker).
    markers : bool
        Mark starts and ends.
    linewidth : float
        Trajectory line width.
    ids : bool
        Write each robot's id beside its start.
    only : sequence of int, optional
        Draw only these robot positions (0-based).
    """
    P = np.asarray(result.positions)
    n = P.shape[1]
    by_id = {int(i): k for k, i in enumerate(result.ids)}
    span = float(np.ptp(P.reshape(-1, 2), axis=0).max()) if P.size else 1.0
    lead_in = P[min(P.shape[0] - 1, 5)] - P[0] if P.shape[0] > 1 else np.zeros_like(P[0])
    offsets = label_offsets(P[0], near=0.03 * max(span, GEOM_TOL), headings=lead_in)
    which = range(n) if only is None else [int(i) for i in only]
    first = True
    for i in which:
        lead = str(result.roles[i]) == "leader"
        st = robot_style(i)
        c = colour or st["color"]
        ls = linestyle or st["linestyle"]
        mk = "" if (colour or linestyle) else st["marker"]
        lab = None
        if label is not None:
            if first and label:
                lab = label
            first = False
        else:
            lab = _robot_label(result, i)
        lw = linewidth * (1.5 if lead and label is None else 1.0)
        ax.plot(
            P[:, i, 0],
            P[:, i, 1],
            linestyle=ls,
            color=c,
            lw=lw,
            label=lab,
            marker=mk or None,
            markevery=max(1, P.shape[0] // 8),
            ms=3.5,
        )
        if markers:
            ax.plot(P[0, i, 0], P[0, i, 1], "o", color=c, ms=4.5, mec="black", mew=0.5, zorder=3)
            ax.plot(P[-1, i, 0], P[-1, i, 1], "s", color=c, ms=4.5, mec="black", mew=0.5, zorder=3)
            if ids:
                ax.annotate(
                    str(int(result.ids[i])),
                    P[0, i],
                    textcoords="offset points",
                    xytext=offsets[i],
                    fontsize=7.5,
                    color=c,
                    fontweight="bold",
                    ha="center",
                    va="center",
                    zorder=5,
                    path_effects=[withStroke(linewidth=2.0, foreground="white")],
                    gid=f"robot-id-{int(result.ids[i])}",
                )
        if sets:
            poly = _omega_polygon(_set_centre(result, i, P, by_id), result.omegas[i])
            ax.add_patch(Polygon(poly, closed=True, fill=False, ec=c, lw=0.8, alpha=0.9))
    draw_obstacles(ax, result)
    if perturbations:
        steps = sorted({p.step for p in result.perturbations})
        for p in result.perturbations:
            i = by_id[p.robot]
            if only is not None and i not in which:
                continue
            after = P[p.step, i]
            d = np.asarray(p.displacement, dtype=float)
            before = after - d
            ax.add_patch(
                Circle(before, float(np.linalg.norm(d)), fill=False, ls="--", ec="black", lw=0.7)
            )
            ax.plot(
                after[0],
                after[1],
                linestyle="none",
                color="black",
                ms=5,
                mew=1.0,
                marker=_RELOCATION_MARKERS[steps.index(p.step) % len(_RELOCATION_MARKERS)],
                zorder=4,
            )


def draw_obstacles(ax: Any, result: Any, *, step: int | None = None) -> None:
    """Obstacles: filled grey with their clearance dashed; a moving one at its first and
    last step of the run with its path dotted (or, with ``step``, where it is then)."""
    T = int(result.steps)
    for ob in getattr(result, "obstacles", ()):
        ks = [step] if step is not None else ([0, T] if ob.moving else [0])
        for j, k in enumerate(ks):
            pts = ob.outline(float(k))
            alpha = 0.55 if (step is not None or j == len(ks) - 1) else 0.25
            ax.add_patch(
                Polygon(
                    pts,
                    closed=True,
                    fc="0.55",
                    ec="0.2",
                    lw=0.8,
                    alpha=alpha,
                    zorder=1,
                    gid=f"obstacle-{ob.name}",
                )
            )
            ring = _clearance_ring(ob, float(k))
            ax.plot(ring[:, 0], ring[:, 1], ls=":", color="0.3", lw=0.7, zorder=1)
        if ob.moving and step is None:
            path = ob.reference(np.linspace(0, T, 50))
            ax.plot(path[:, 0], path[:, 1], ls="-.", color="0.4", lw=0.8, zorder=1)


def _clearance_ring(ob: Any, t: float) -> np.ndarray:
    """The boundary of the obstacle grown by its clearance (for figures)."""
    if ob.kind == "disc":
        c = ob.reference(t)
        a = np.linspace(0, 2 * np.pi, 64)
        return c + (ob.radius + ob.clearance) * np.column_stack([np.cos(a), np.sin(a)])
    from shapely.geometry import Polygon as SPolygon

    ring = SPolygon(ob.outline(t)[:-1]).buffer(ob.clearance, quad_segs=8)
    return np.asarray(ring.exterior.coords)


def legend_extras(result: Any, *, sets: bool, perturbations: bool) -> list[Any]:
    """Proxy legend entries for what :func:`draw_run` draws besides the trajectories.

    Start and end markers, with ``sets`` the Ω_e outlines, with ``perturbations`` (and a
    run that has relocations) the circle and one marker per relocation step.

    Parameters
    ----------
    result : SimResult
        The run drawn.
    sets : bool
        Include the Ω_e outline entry.
    perturbations : bool
        Include the relocation entries (when the run has relocations).
    """
    out: list[Any] = [
        Line2D(
            [],
            [],
            linestyle="none",
            marker="o",
            color="0.75",
            mec="black",
            mew=0.5,
            ms=4.5,
            label="start (robot id beside it)",
        ),
        Line2D(
            [],
            [],
            linestyle="none",
            marker="s",
            color="0.75",
            mec="black",
            mew=0.5,
            ms=4.5,
            label="end",
        ),
    ]
    if sets:
        out.append(
            Patch(
                fill=False,
                ec="0.3",
                lw=0.8,
                label="Ω_e in positions: x_s − Ω_e (leader), x_L[T] − Ω_e (follower)",
            )
        )
    if getattr(result, "obstacles", ()):
        out.append(Patch(fc="0.55", ec="0.2", alpha=0.55, label="obstacle (dotted: its clearance)"))
        if any(ob.moving for ob in result.obstacles):
            out.append(
                Line2D(
                    [],
                    [],
                    ls="-.",
                    color="0.4",
                    lw=0.8,
                    label="moving obstacle: path (faint: where it started)",
                )
            )
    if perturbations and result.perturbations:
        steps = sorted({p.step for p in result.perturbations})
        out.append(
            Line2D(
                [],
                [],
                linestyle="none",
                marker="o",
                mfc="none",
                mec="black",
                ms=8,
                mew=0.7,
                label="relocation: radius ‖p‖ around the position before",
            )
        )
        for j, k in enumerate(steps):
            out.append(
                Line2D(
                    [],
                    [],
                    linestyle="none",
                    color="black",
                    ms=5,
                    mew=1.0,
                    marker=_RELOCATION_MARKERS[j % len(_RELOCATION_MARKERS)],
                    label=f"landed after relocation at k = {k}",
                )
            )
    return out


def axis_labels(ax: Any, *, unit: str = LENGTH_UNIT, fontsize: float | None = None) -> None:
    """Label the axes of a position plot ``x [unit]``, ``y [unit]``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to label.
    unit : str
        Length unit shown in brackets.
    fontsize : float, optional
        Label font size (matplotlib's default when None).
    """
    kw = {} if fontsize is None else {"fontsize": fontsize}
    ax.set_xlabel(f"x [{unit}]", **kw)
    ax.set_ylabel(f"y [{unit}]", **kw)


def trajectory_figure(
    result: Any,
    *,
    title: str | None = None,
    size: tuple[float, float] | None = None,
    inset: bool = True,
    unit: str = LENGTH_UNIT,
) -> Figure:
    """A figure of one run; with ``inset`` one zoom panel per group (where Ω_e is visible).

    Zoom panels are drawn for at most 4 groups and 50 robots, the AMS raster
    (:func:`trigger_raster`) for an AMS run of at most 50 robots. The legend below the
    arena names the robots (up to 12) and explains start, end, Ω_e and relocation steps.

    Parameters
    ----------
    result : SimResult
        The run.
    title : str, optional
        Figure title (default: the formation's name, steps, h, N, the avoidance scheme and
        the number of relocations).
    size : (width, height), optional
        Figure size in inches (default: from the number of panels).
    inset : bool
        Draw the per-group zoom panels.
    unit : str
        Length unit of the axis labels.
    """
    groups = sorted({int(g) for g in result.groups})
    zoom = inset and len(groups) <= 4 and result.n_robots <= 50
    raster = _has_trigger(result) and result.n_robots <= 50
    side = (len(groups) if zoom else 0) + (1 if raster else 0)
    if size is None:
        size = (10.0, 7.0 if side <= 2 else 8.5) if side else (6.5, 7.0)
    fig = Figure(figsize=size, dpi=120)
    FigureCanvasAgg(fig)
    if side:
        rows = max(2, side)
        gs = fig.add_gridspec(rows, 2, width_ratios=[2.3, 1], hspace=0.55, wspace=0.25)
        ax = fig.add_subplot(gs[:, 0])
    else:
        ax = fig.add_subplot(1, 1, 1)
    draw_run(ax, result)
    ax.margins(0.08)  # ids beside starts on the edge stay off the tick labels
    ax.set_aspect("equal", adjustable="datalim")
    axis_labels(ax, unit=unit)
    ax.grid(True, lw=0.3)
    h = f", h = {result.h:g} s" if getattr(result, "h", None) else ""
    scheme = getattr(result, "avoidance", "paper") if result.collision else "off"
    ax.set_title(
        title
        or f"{result.name}: {result.steps} steps{h}, N = {result.horizon}, "
        f"avoidance '{scheme}', "
        f"{len(result.perturbations)} relocation(s)",
        fontsize=9,
    )
    # robots by name up to 12; beyond, the markers are still explained
    handles = ax.get_legend_handles_labels()[0] if result.n_robots <= 12 else []
    handles += legend_extras(result, sets=zoom, perturbations=True)
    ax.legend(
        handles=handles,
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.09),
        ncol=2,
        frameon=False,
    )
    if zoom:
        for r, g in enumerate(groups):
            sub = fig.add_subplot(gs[r, 1])
            _group_zoom(sub, result, g, unit)
    if raster:
        trigger_raster(fig.add_subplot(gs[side - 1, 1]), result)
    return fig


def _has_trigger(result: Any) -> bool:
    """An AMS run: some robot was *not* fed its measurement at some step."""
    trig = np.asarray(getattr(result, "trigger", np.ones((0, 0), dtype=bool)), dtype=bool)
    return trig.size > 0 and not bool(trig.all())


def trigger_raster(ax: Any, result: Any) -> None:
    """When each robot was fed its measurement (AMS trigger), and when it was relocated.

    One row per robot (its id), a bar ``|`` in the robot's colour at every step k >= 1 at
    which it was triggered (k = 0 is always measured), and the run's relocations of that
    robot with the marker shapes of the arena (one per relocation step).
    """
    trig = np.asarray(result.trigger, dtype=bool)
    ids = [int(i) for i in result.ids]
    steps = sorted({p.step for p in result.perturbations})
    for i, rid in enumerate(ids):
        k = np.flatnonzero(trig[1:, i]) + 1
        ax.plot(
            k,
            np.full(k.size, rid),
            linestyle="none",
            marker="|",
            ms=6,
            mew=1.2,
            color=robot_style(i)["color"],
            label="fed the measurement (AMS trigger)" if i == 0 else None,
        )
    for p in result.perturbations:  # a third of a row above the robot's triggers
        ax.plot(
            p.step,
            p.robot - 0.38,
            linestyle="none",
            color="black",
            ms=4.5,
            mew=0.9,
            zorder=4,
            marker=_RELOCATION_MARKERS[steps.index(p.step) % len(_RELOCATION_MARKERS)],
        )
    ax.set_yticks(ids)
    ax.set_ylim(min(ids) - 0.8, max(ids) + 0.5)
    ax.set_xlim(-0.5, trig.shape[0] - 0.5)
    ax.invert_yaxis()
    h = f" (h = {result.h:g} s)" if getattr(result, "h", None) else ""
    ax.set_xlabel(f"step k{h}", fontsize=7)
    ax.set_ylabel("robot id", fontsize=7)
    ax.tick_params(labelsize=6.5)
    ax.grid(True, axis="x", lw=0.3)
    n = int(trig[1:].sum())
    ax.set_title(f"AMS triggers ({result.trigger_name}): {n} at k ≥ 1", fontsize=7.5)
    handles, _ = ax.get_legend_handles_labels()
    if steps:
        handles.append(
            Line2D(
                [],
                [],
                linestyle="none",
                color="black",
                marker="x",
                ms=4.5,
                label="relocation (above the row; shapes as on the arena)",
            )
        )
    ax.legend(
        handles=handles, fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.3), frameon=False
    )


def _group_zoom(sub: Any, result: Any, group: int, unit: str) -> None:
    """A panel zoomed on one group's final positions and Ω_e sets."""
    P = np.asarray(result.positions)
    by_id = {int(i): k for k, i in enumerate(result.ids)}
    members = [i for i in range(result.n_robots) if int(result.groups[i]) == group]
    pts = [P[-1, members]]
    for i in members:
        pts.append(_omega_polygon(_set_centre(result, i, P, by_id), result.omegas[i]))
    Q = np.concatenate(pts)
    c = (Q.min(axis=0) + Q.max(axis=0)) / 2
    half = max(0.5, float(np.ptp(Q, axis=0).max()) / 2 * 1.25)
    draw_run(sub, result, markers=True, ids=False, perturbations=False, only=members)
    sub.set_xlim(c[0] - half, c[0] + half)
    sub.set_ylim(c[1] - half, c[1] + half)
    sub.set_aspect("equal", adjustable="box")
    sub.tick_params(labelsize=6.5)
    sub.grid(True, lw=0.3)
    axis_labels(sub, unit=unit, fontsize=7)
    ids = ", ".join(str(int(result.ids[i])) for i in members)
    sub.set_title(f"group {group + 1} (robots {ids}) at the end, with Ω_e", fontsize=7.5)


def _write_gif(
    fig: Figure, draw: Any, frames: Any, path: str | os.PathLike[str], *, fps: int
) -> Path:
    """Render ``draw(k)`` for each of ``frames`` into a GIF at ``path``, written atomically.

    Pillow needs a file name, so the frames go to a private temporary file first (removed
    whatever happens); its bytes then go through :func:`segsets._io.atomic_write`.
    """
    from matplotlib.animation import PillowWriter

    from segsets._io import atomic_write

    out = Path(path)
    tmp = out.with_name(f".{out.stem}.frames-{os.getpid()}.gif")
    try:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi=80):
            for k in frames:
                draw(int(k))
                writer.grab_frame()
        data = tmp.read_bytes()
    finally:
        if tmp.exists():
            tmp.unlink()
    return atomic_write(out, lambda fh: fh.write(data))


def write_animation(
    result: Any, path: str | os.PathLike[str], *, fps: int = 10, max_frames: int = 150
) -> Path:
    """An animated GIF of a run (``segsets simulate --animate``), written atomically.

    Each frame shows every robot (its path so far, its position, its Ω_e target outline
    when it is a leader), the half-spaces a robot was given at that step (its paper-scheme
    collision records, as short segments), obstacles where they are at that step, and a
    marker on a robot in the frame it is relocated. At most ``max_frames`` frames (steps
    are skipped evenly beyond that), drawn with the Pillow writer of matplotlib.
    """

    P = np.asarray(result.positions)
    T = P.shape[0]
    frames = np.unique(np.linspace(0, T - 1, min(T, max_frames)).round().astype(int))
    fig = Figure(figsize=(6.0, 6.0), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    lo = P.reshape(-1, 2).min(axis=0)
    hi = P.reshape(-1, 2).max(axis=0)
    for ob in getattr(result, "obstacles", ()):
        for k in (0, T - 1):
            pts = ob.outline(float(k))
            lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    pad = 0.08 * float(max(hi - lo)) + 0.5
    by_step: dict[int, list[Any]] = {}
    for c in getattr(result, "collisions", ()):
        by_step.setdefault(int(c.step), []).append(c)
    relocated = {(int(p.step), int(p.robot)) for p in result.perturbations}
    by_id = {int(i): k for k, i in enumerate(result.ids)}

    def draw(k: int) -> None:
        ax.clear()
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        axis_labels(ax)
        ax.grid(True, lw=0.3)
        draw_obstacles(ax, result, step=k)
        for i in range(P.shape[1]):
            st = robot_style(i)
            ax.plot(
                P[: k + 1, i, 0], P[: k + 1, i, 1], color=st["color"], ls=st["linestyle"], lw=0.9
            )
            ax.add_patch(
                Circle(
                    P[k, i],
                    0.5 * float(result.r_min),
                    fc=st["color"],
                    ec="black",
                    lw=0.5,
                    alpha=0.8,
                )
            )
            if str(result.roles[i]) == "leader" and k == T - 1:
                poly = _omega_polygon(_set_centre(result, i, P, by_id), result.omegas[i])
                ax.add_patch(Polygon(poly, closed=True, fill=False, ec=st["color"], lw=0.8))
            if (k, int(result.ids[i])) in relocated:
                ax.plot(*P[k, i], marker="*", color="black", ms=12)
        for c in by_step.get(k, ()):
            i = by_id[int(c.robot)]
            g = np.asarray(c.g, dtype=float)
            t = np.array([-g[1], g[0]]) * float(result.r_min)
            q = np.asarray(c.neighbour_position, dtype=float)
            ax.plot([q[0] - t[0], q[0] + t[0]], [q[1] - t[1], q[1] + t[1]], color="red", lw=0.8)
        ax.set_title(
            f"{result.name}: step {k} of {T - 1} (discs: r_min/2 around each "
            f"robot; red: half-spaces given)",
            fontsize=8,
        )

    return _write_gif(fig, draw, frames, path, fps=fps)


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as PNG atomically (temporary file, then :func:`os.replace`)."""
    from segsets.sim import atomic_write

    return atomic_write(Path(path), lambda fh: fig.savefig(fh, format="png", bbox_inches="tight"))


# ------------------------------------------------------------------ campaign heat map


#: Colour-bar labels of the heat map's fields (with units).
_HEATMAP_LABELS = {
    "tau_certified": "τ certified [steps] (the smaller certified bound)",
    "tau_ladder": "τ, ladder bound [steps]",
    "tau_multistep": "τ, multi-step start block [steps]",
    "tau_theorem1": "τ, corrected Theorem 1 [steps]",
    "tau_observed": "τ observed [steps]",
}

_AXIS_SHORT = {"rho": "ρ", "lam": "λ", "horizon": "N", "q_scale": "Q×", "r_scale": "R×"}


def campaign_heatmap(result: Any, *, slice_index: int = 0, field: str | None = None) -> Figure:
    """A heat map of ``field`` over the e0 grid of one slice of a campaign.

    :func:`segsets.campaign.heatmap_figure` calls this.

    Parameters
    ----------
    result : segsets.campaign.CampaignResult
        A campaign over an e0 grid.
    slice_index : int, keyword-only
        Which combination of the non-e0 axes (``CampaignSpec.slice_params``); default 0, the
        first.
    field : str, keyword-only
        The result field drawn (default: the spec's ``heatmap``).

    Cells outside Θ_N are grey; cells in Θ_N without a value (not certified) are hatched
    dark grey; failed or lost cells red; cells not yet run white. A logarithmic colour
    scale is used when the values span more than a factor of 20.
    """
    from matplotlib.colors import ListedColormap, LogNorm, Normalize

    from segsets.errors import ParameterError

    spec = result.spec
    if spec.e0_grid is None:
        raise ParameterError("heatmap: the campaign does not sweep e0 on a grid")
    fld = field or spec.heatmap
    if fld is None:
        raise ParameterError("field: the campaign's kind has no heat-map field; name one")
    xs, ys = (np.asarray(v) for v in spec.e0_grid)
    Z = np.full((len(ys), len(xs)), np.nan)
    cat = np.zeros((len(ys), len(xs)))  # 0 not run, 1 value, 2 outside, 3 no value, 4 failed
    by_cell = {r["cell"]: r for r in result.records}
    for c in spec.cells():
        if c.slice_index != slice_index:
            continue
        ix, iy = c.grid_index
        r = by_cell.get(c.index)
        if r is None:
            continue
        if r["status"] != "ok":
            cat[iy, ix] = 4
        elif not r["result"].get("in_feasible_set", True):
            cat[iy, ix] = 2
        elif r["result"].get(fld) is None:
            cat[iy, ix] = 3
        else:
            Z[iy, ix] = float(r["result"][fld])
            cat[iy, ix] = 1

    def edges(v: np.ndarray) -> np.ndarray:
        if len(v) == 1:
            return np.array([v[0] - 0.5, v[0] + 0.5])
        mid = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])

    xe, ye = edges(xs), edges(ys)
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    ax = fig.add_subplot()
    colours = ["white", "white", "0.75", "0.35", "tab:red"]
    ax.pcolormesh(xe, ye, cat, cmap=ListedColormap(colours), vmin=-0.5, vmax=4.5)
    vals = Z[np.isfinite(Z)]
    if vals.size:
        lo, hi = float(vals.min()), float(vals.max())
        if lo > 0 and hi / lo > 20:
            norm: Normalize = LogNorm(lo, hi)
        else:
            norm = Normalize(lo - 0.5, hi + 0.5) if hi == lo else Normalize(lo, hi)
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(Z), cmap="viridis", norm=norm)
        fig.colorbar(mesh, ax=ax, label=_HEATMAP_LABELS.get(fld, fld))
    ax.set_xlabel("initial error e_x[0] [m]")
    ax.set_ylabel("initial error e_y[0] [m]")
    ax.set_aspect("equal" if 0.2 < np.ptp(ye) / np.ptp(xe) < 5 else "auto")
    other = ", ".join(
        f"{_AXIS_SHORT.get(k, k)} = {v:g}" for k, v in spec.slice_params(slice_index).items()
    )
    ax.set_title(
        f"{spec.name}: {fld}, robot {spec.robot}\n{other} (Q×, R×: scalings of the file's Q and R)",
        fontsize=8,
    )
    legend = [
        Patch(color=colours[k], label=lab)
        for k, lab in ((2, "outside Θ_N"), (3, "no value"), (4, "failed"))
        if np.any(cat == k)
    ]
    if legend:
        ax.legend(handles=legend, loc="upper right", fontsize=7, framealpha=0.8)
    return fig


# ----------------------------------------------------------------------- robots


def _draw_bodies(ax: Any, poses: np.ndarray, radius: float, *, alpha: float = 0.85) -> None:
    """Robot bodies (discs of ``radius`` around the axle centres) with heading arrows."""
    for i, (x, y, th) in enumerate(np.asarray(poses, dtype=float)):
        st = robot_style(i)
        ax.add_patch(Circle((x, y), radius, fc=st["color"], ec="black", lw=0.6, alpha=alpha))
        L = max(radius, 0.05) * 1.3
        ax.annotate(
            "",
            xy=(x + L * np.cos(th), y + L * np.sin(th)),
            xytext=(x, y),
            arrowprops={"arrowstyle": "->", "lw": 1.0, "color": "black"},
        )


def _final_groups(ax: Any, result: Any, poses: np.ndarray, radius: float) -> None:
    """Solid circles around each final group (Fig. 6 of the letter)."""
    for g in sorted({int(v) for v in result.groups}):
        idx = [i for i in range(result.n_robots) if int(result.groups[i]) == g]
        C = np.asarray(poses)[idx, :2]
        c = C.mean(axis=0)
        rad = float(np.linalg.norm(C - c, axis=1).max()) + 1.6 * radius
        ax.add_patch(Circle((float(c[0]), float(c[1])), rad, fill=False, ec="black", lw=1.2))


def robot_trajectory_figure(
    result: Any, poses: Any, radius: float, *, title: str | None = None
) -> Figure:
    """Fig. 6 of the letter for a robot run: axle-centre paths, the perturbations (dashed
    circles where a robot was displaced, an arrow for the jump), final bodies with headings
    and solid circles around the final groups.

    Parameters
    ----------
    result : segsets.sim.SimResult
    poses : array (T + 1, n, 3)
        The plant's poses (:meth:`segsets.robots.KinematicPlant.pose_log`).
    radius : float
        Footprint radius of the bodies.
    title : str, optional
    """
    P = np.asarray(poses, dtype=float)
    fig = Figure(figsize=(6.5, 6.5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    by_id = {int(i): k for k, i in enumerate(result.ids)}
    for i in range(P.shape[1]):
        st = robot_style(i)
        ax.plot(P[:, i, 0], P[:, i, 1], color=st["color"], ls=st["linestyle"], lw=1.2,
                label=_robot_label(result, i))  # fmt: skip
        ax.plot(*P[0, i, :2], marker="o", color=st["color"], ms=5)
    for p in result.perturbations:
        i, k = by_id[int(p.robot)], int(p.step)
        # where the jump started: the point moved by p (the axle too, up to the turn)
        b = (float(P[k, i, 0]), float(P[k, i, 1]))
        a = (b[0] - float(p.displacement[0]), b[1] - float(p.displacement[1]))
        ax.add_patch(Circle(a, 1.6 * radius, fill=False, ec="black", ls="--", lw=1.0))
        ax.annotate("", xy=b, xytext=a, arrowprops={"arrowstyle": "->", "color": "red", "lw": 1.2})
    _draw_bodies(ax, P[-1], radius)
    _final_groups(ax, result, P[-1], radius)
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.1)
    axis_labels(ax)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, frameon=False)
    ax.set_title(
        title
        or f"{result.name}: robot paths (axle centres), {result.steps} steps; dashed: "
        f"perturbations, solid: final groups",
        fontsize=8,
    )
    return fig


def robot_snapshots_figure(result: Any, poses: Any, radius: float, *, steps: Any = None) -> Figure:
    """Fig. 5 of the letter for a robot run: bodies with headings at a few steps (default:
    the start, each perturbation, halfway, the end), with the paths so far.

    Parameters
    ----------
    result : segsets.sim.SimResult
    poses : array (T + 1, n, 3)
    radius : float
    steps : sequence of int, optional
    """
    P = np.asarray(poses, dtype=float)
    T = P.shape[0] - 1
    if steps is None:
        ks = {0, T // 2, T} | {int(p.step) for p in result.perturbations}
        steps = sorted(k for k in ks if 0 <= k <= T)[:6]
    steps = [int(k) for k in steps]
    cols = min(3, len(steps))
    rows = -(-len(steps) // cols)
    fig = Figure(figsize=(3.3 * cols, 3.3 * rows), dpi=110)
    FigureCanvasAgg(fig)
    lo, hi = P[:, :, :2].reshape(-1, 2).min(axis=0), P[:, :, :2].reshape(-1, 2).max(axis=0)
    pad = 2 * radius + 0.1
    relocated = {int(p.step): int(p.robot) for p in result.perturbations}
    for n, k in enumerate(steps):
        ax = fig.add_subplot(rows, cols, n + 1)
        for i in range(P.shape[1]):
            st = robot_style(i)
            ax.plot(P[: k + 1, i, 0], P[: k + 1, i, 1], color=st["color"], lw=0.8)
        _draw_bodies(ax, P[k], radius)
        if k in relocated:
            ax.set_title(f"step {k}: robot {relocated[k]} perturbed", fontsize=8, color="red")
        else:
            ax.set_title(f"step {k}", fontsize=8)
        if k == T:
            _final_groups(ax, result, P[k], radius)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.grid(True, lw=0.3)
    return fig


def write_robot_animation(
    result: Any,
    poses: Any,
    radius: float,
    path: str | os.PathLike[str],
    *,
    fps: int = 10,
    max_frames: int = 150,
) -> Path:
    """An animated GIF of a robot run: bodies with headings, paths, perturbation marks.

    Parameters
    ----------
    result : segsets.sim.SimResult
    poses : array (T + 1, n, 3)
    radius : float
    path : path-like
    fps, max_frames : int
    """

    P = np.asarray(poses, dtype=float)
    T = P.shape[0]
    frames = np.unique(np.linspace(0, T - 1, min(T, max_frames)).round().astype(int))
    fig = Figure(figsize=(6.0, 6.0), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    lo, hi = P[:, :, :2].reshape(-1, 2).min(axis=0), P[:, :, :2].reshape(-1, 2).max(axis=0)
    pad = 2 * radius + 0.2
    relocated = {(int(p.step), int(p.robot)) for p in result.perturbations}

    def draw(k: int) -> None:
        ax.clear()
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        axis_labels(ax)
        ax.grid(True, lw=0.3)
        for i in range(P.shape[1]):
            st = robot_style(i)
            ax.plot(P[: k + 1, i, 0], P[: k + 1, i, 1], color=st["color"], lw=0.9)
            if (k, int(result.ids[i])) in relocated:
                ax.plot(*P[k, i, :2], marker="*", color="red", ms=14)
        _draw_bodies(ax, P[k], radius)
        if k == T - 1:
            _final_groups(ax, result, P[k], radius)
        ax.set_title(f"{result.name}: step {k} of {T - 1} (bodies and headings)", fontsize=8)

    return _write_gif(fig, draw, frames, path, fps=fps)
