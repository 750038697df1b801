"""Figures of runs (segsets.plot), checked structurally: legends, units, styles, label placement.

No pixel comparison: the tests read the artists of the figure (legend texts, axis labels,
line styles) and the rendered extents of text (after drawing on the Agg canvas).
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

from segsets.formation import load_formation
from segsets.plot import (
    DISTINCT_STYLES,
    LENGTH_UNIT,
    label_offsets,
    robot_style,
    trajectory_figure,
)
from segsets.sim import PAPER_PERTURBATION, auto_horizon, formation_sets, simulate

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def paper_run():
    """The paper's scenario as printed (robots 2 and 4 start on one point), relocated."""
    fm = load_formation(ROOT / "scenarios" / "paper_simulation.toml")
    sets = formation_sets(fm)
    N = auto_horizon(fm, sets=sets).horizon
    perts = PAPER_PERTURBATION.draw([rb.id for rb in fm.robots])
    return simulate(fm, horizon=N, sets=sets, perturbations=perts, steps=30)


@pytest.fixture(scope="module")
def fig(paper_run):
    f = trajectory_figure(paper_run)
    f.canvas.draw()
    return f


def _main_axis(fig):
    return max(fig.axes, key=lambda a: a.get_position().width * a.get_position().height)


def test_robot_styles_are_distinct_for_many_robots():
    styles = [tuple(sorted(robot_style(i).items())) for i in range(DISTINCT_STYLES)]
    assert len(set(styles)) == DISTINCT_STYLES >= 100
    with pytest.raises(ValueError, match="index"):
        robot_style(-1)


def test_every_robot_has_its_own_style_and_a_spelled_out_role(fig, paper_run):
    ax = _main_axis(fig)
    robot_lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("robot ")]
    assert len(robot_lines) == paper_run.n_robots
    styles = {(ln.get_color(), ln.get_linestyle(), ln.get_marker()) for ln in robot_lines}
    assert len(styles) == paper_run.n_robots  # robots 4 and 5 no longer share one
    for ln in robot_lines:
        assert re.fullmatch(
            r"robot \d+: (leader, group \d+|follower of robot \d+)", ln.get_label()
        ), ln.get_label()


def test_legend_explains_markers_and_relocations(fig, paper_run):
    texts = [t.get_text() for t in _main_axis(fig).get_legend().get_texts()]
    assert sum(t.startswith("robot ") for t in texts) == paper_run.n_robots
    assert any(t.startswith("start") for t in texts) and "end" in texts
    assert any("Ω_e" in t for t in texts)
    assert any(t.startswith("relocation: radius ‖p‖") for t in texts)
    steps = sorted({p.step for p in paper_run.perturbations})
    assert steps == [8, 10, 12]
    for k in steps:
        assert f"landed after relocation at k = {k}" in texts
    assert not any(re.search(r"\b[LF]\)", t) for t in texts)  # no unexplained L/F


def test_relocation_steps_have_distinct_markers_and_no_text_labels(fig):
    ax = _main_axis(fig)
    leg = ax.get_legend()
    marks = {
        t.get_text(): h.get_marker()
        for t, h in zip(leg.get_texts(), leg.legend_handles)
        if t.get_text().startswith("landed")
    }
    assert len(set(marks.values())) == len(marks) == 3
    assert not any(t.get_text().startswith("k=") for t in ax.texts)


def test_every_axis_has_labels_with_a_unit(fig, ams_fig):
    for f in (fig, ams_fig):
        for ax in f.axes:
            if ax.get_ylabel() == "robot id":  # the AMS raster: steps of h s
                assert re.fullmatch(r"step k \(h = [\d.]+ s\)", ax.get_xlabel())
                continue
            for lab in (ax.get_xlabel(), ax.get_ylabel()):
                assert lab.endswith(f"[{LENGTH_UNIT}]"), (ax.get_title(), lab)


class _EveryOtherStep:
    """A stand-in AMS trigger (injected, not a statistic): feeds every robot on even k."""

    def __init__(self) -> None:
        self.k = 0

    def update(self, deviations):
        self.k += 1
        return np.full(len(deviations), self.k % 2 == 0)


@pytest.fixture(scope="module")
def ams_run():
    fm = load_formation(ROOT / "scenarios" / "paper_simulation.toml")
    sets = formation_sets(fm)
    N = auto_horizon(fm, sets=sets).horizon
    perts = PAPER_PERTURBATION.draw([rb.id for rb in fm.robots])
    return simulate(
        fm, horizon=N, sets=sets, perturbations=perts, steps=16, trigger=_EveryOtherStep()
    )


@pytest.fixture(scope="module")
def ams_fig(ams_run):
    f = trajectory_figure(ams_run)
    f.canvas.draw()
    return f


def test_ams_run_shows_its_triggers_apart_from_its_relocations(ams_fig, ams_run, fig):
    raster = [ax for ax in ams_fig.axes if ax.get_ylabel() == "robot id"]
    assert len(raster) == 1 and not [ax for ax in fig.axes if ax.get_ylabel() == "robot id"]
    ax = raster[0]
    assert [int(t) for t in ax.get_yticks()] == [int(i) for i in ams_run.ids]
    trig = [ln for ln in ax.get_lines() if ln.get_marker() == "|"]
    n_marks = sum(len(ln.get_xdata()) for ln in trig)
    assert n_marks == int(np.asarray(ams_run.trigger)[1:].sum()) > 0
    trig_xy = {(float(x), float(y)) for ln in trig for x, y in ln.get_xydata()}
    reloc = [ln for ln in ax.get_lines() if ln.get_marker() != "|"]
    assert len(reloc) == len(ams_run.perturbations)
    for ln in reloc:
        x, y = ln.get_xydata()[0]
        assert all(abs(y - ty) > 0.2 for tx, ty in trig_xy if tx == x)  # not on a trigger
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("AMS trigger" in t for t in texts) and any("relocation" in t for t in texts)


def test_robot_id_labels_do_not_overlap(fig, paper_run):
    """Robots 2 and 4 start on (−5, −5): their labels must be side by side, not stacked."""
    P0 = np.asarray(paper_run.positions)[0]
    assert np.allclose(P0[paper_run.index(2)], P0[paper_run.index(4)])  # the premise
    ax = _main_axis(fig)
    r = fig.canvas.get_renderer()
    boxes = {
        t.get_gid(): t.get_window_extent(r)
        for t in ax.texts
        if (t.get_gid() or "").startswith("robot-id-")
    }
    assert len(boxes) == paper_run.n_robots
    for (a, ba), (b, bb) in itertools.combinations(boxes.items(), 2):
        assert not ba.overlaps(bb), (a, b)


def test_legend_and_side_panels_do_not_cover_the_arena(fig, ams_fig):
    for f in (fig, ams_fig):
        ax = _main_axis(f)
        r = f.canvas.get_renderer()
        box = ax.get_window_extent(r)
        assert not ax.get_legend().get_window_extent(r).overlaps(box)
        others = [o for o in f.axes if o is not ax]
        assert len(others) == (2 if f is fig else 3)
        for o in others:
            assert not o.get_window_extent(r).overlaps(box)
            assert not o.get_legend() or not o.get_legend().get_window_extent(r).overlaps(box)
            assert "Ω_e" in o.get_title() or o.get_ylabel() == "robot id"
        for a, b in itertools.combinations(others, 2):
            assert not a.get_window_extent(r).overlaps(b.get_window_extent(r))
            assert not a.title.get_window_extent(r).overlaps(b.get_window_extent(r))


def test_label_offsets_spread_coincident_points():
    pts = np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 5.0], [0.0, 0.0]])
    offs = label_offsets(pts, near=0.1, headings=np.array([[1.0, 1.0]] * 4))
    assert len({offs[0], offs[1], offs[3]}) == 3
    # opposite the heading: down-left of the point
    assert offs[0][0] < 0 and offs[0][1] < 0


def test_backend_kept_restores_the_backend_even_when_the_body_raises():
    # what require_irsim relies on: importing irsim switches the global backend
    import matplotlib

    from segsets.plot import backend_kept

    before = matplotlib.get_backend()
    other = "svg" if before.lower() != "svg" else "pdf"
    with pytest.raises(ImportError), backend_kept():
        matplotlib.use(other)
        assert matplotlib.get_backend().lower() == other
        raise ImportError("no irsim")
    assert matplotlib.get_backend() == before
