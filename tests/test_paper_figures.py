"""``python -m paper_figures --fast --out DIR`` regenerates every registered table and figure."""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Run in-process (shares the compiled controllers with the rest of the suite).

    Returns the output folder and what was written on stderr (not a terminal here).
    """
    from paper_figures.__main__ import main

    d = tmp_path_factory.mktemp("paper_figures")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["--fast", "--out", str(d)]) == 0
    return d, err.getvalue()


@pytest.fixture(scope="module")
def out(run):
    return run[0]


def test_progress_is_reported_per_script_and_inside_the_long_ones(run):
    """Off a terminal: plain lines, one when each script starts, run counts inside."""
    err = run[1]
    assert "\r" not in err
    lines = err.splitlines()
    from paper_figures import REGISTRY, progress_enabled

    for name in REGISTRY:
        assert f"paper_figures: {name} ..." in lines
    for desc in ("table2", "table4", "fig3", "fig4", "calibrate paper_simulation"):
        assert any(re.match(rf"{desc}: \d+/\d+ runs", ln) for ln in lines), desc
    assert not progress_enabled()  # main() restores the library default (quiet)


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.axison and ax.get_lines()]


def _legend_covers_no_data(fig, ax):
    """No plotted vertex of ``ax`` (in data coordinates) lies under its legend."""
    leg = ax.get_legend()
    if leg is None:
        return
    r = fig.canvas.get_renderer()
    box = leg.get_window_extent(r)
    for ln in ax.get_lines():
        if ln.get_transform() is not ax.transData or not ln.get_label():
            continue
        xy = np.asarray(ln.get_xydata(), dtype=float)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if xy.size:
            pts = ax.transData.transform(xy)
            inside = (
                (pts[:, 0] > box.x0)
                & (pts[:, 0] < box.x1)
                & (pts[:, 1] > box.y0)
                & (pts[:, 1] < box.y1)
            )
            assert not inside.any(), (ax.get_title(), ln.get_label())


def _panels_apart(fig):
    """No two panels overlap, and no title runs into another panel (no insets)."""
    r = fig.canvas.get_renderer()
    axes = [ax for ax in fig.axes if ax.axison]
    for ax in axes:
        assert ax.get_subplotspec() is not None, f"inset {ax.get_title()!r}"
    for a, b in itertools.combinations(axes, 2):
        assert not a.get_window_extent(r).overlaps(b.get_window_extent(r)), (
            a.get_title(),
            b.get_title(),
        )
        assert not a.title.get_window_extent(r).overlaps(b.get_window_extent(r)), (
            a.get_title(),
            b.get_title(),
        )


def test_fig4_every_panel_labelled_no_insets_legend(out):
    from paper_figures import fig4_triggers

    fig = fig4_triggers.figure(True)
    fig.canvas.draw()
    axes = _data_axes(fig)
    assert len(axes) == 1 + 5 + 2 * len(fig4_triggers.WINDOWS_C)
    for ax in axes:
        assert ax.get_xlabel().startswith("step k"), ax.get_title()
        assert ax.get_ylabel().endswith(f"[{fig4_triggers.CHI_UNIT}]"), ax.get_title()
    _panels_apart(fig)
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    texts = [t.get_text() for leg in legends for t in leg.get_texts()]
    assert any(t.startswith("trigger") for t in texts)
    assert any(t.startswith("relocation instant") for t in texts)
    assert any(t.startswith("bound α") for t in texts)


def test_fig3_units_and_legend_off_the_curves(out):
    from paper_figures import fig3_profiles

    fig = fig3_profiles.figure(True)
    fig.canvas.draw()
    axes = _data_axes(fig)
    assert len(axes) == 4
    for ax in axes:
        assert ax.get_xlabel().startswith("step k")
        assert ax.get_ylabel().endswith(("[m/s]", "[m/s²]")), ax.get_ylabel()
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any(t.startswith("relocations, k = ") for t in texts)
        _legend_covers_no_data(fig, ax)
    _panels_apart(fig)


def test_fig2_units_and_markers_in_the_legend(out):
    from paper_figures import fig2_trajectories
    from segsets.plot import LENGTH_UNIT

    fig = fig2_trajectories.figure("errors", True)
    fig.canvas.draw()
    for ax in _data_axes(fig):
        assert ax.get_xlabel() == f"x [{LENGTH_UNIT}]" and ax.get_ylabel() == f"y [{LENGTH_UNIT}]"
    main_ax = max(fig.axes, key=lambda a: a.get_position().width)
    texts = [t.get_text() for t in main_ax.get_legend().get_texts()]
    assert any(t.startswith("start") for t in texts) and "end" in texts
    assert sum(t.startswith("landed after relocation at k = ") for t in texts) == 3
    ids = [t for t in main_ax.texts if (t.get_gid() or "").startswith("robot-id-")]
    assert len(ids) == 5  # once, not once per overlaid run
    _panels_apart(fig)


def test_every_output_exists(out):
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "fig2_trajectories_errors.png",
        "fig2_trajectories_positions.png",
        "fig3_profiles.png",
        "fig4_triggers.png",
        "table2.csv",
        "table2.md",
        "table3.csv",
        "table3.md",
        "table4.csv",
        "table4.md",
        "table4_seeds.csv",
        "table_false_triggers.csv",
        "table_false_triggers.md",
    ]
    for p in out.glob("*.png"):
        assert p.read_bytes()[:4] == b"\x89PNG"


def test_table2_has_the_paper_ours_and_min_steps(out):
    md = (out / "table2.md").read_text()
    assert "| paper | ours | min_steps | why |" in md
    assert "missing from the extract" in md
    rows = list(csv.DictReader((out / "table2.csv").open()))
    assert {"paper", "ours", "min_steps", "why"} <= set(rows[0])
    lead = [r for r in rows if r["reading"] == "errors" and r["column"] == "Leaders Ω_e"]
    assert [r["paper"] for r in lead] == ["28", "31"]
    assert all(int(r["min_steps"]) == 40 for r in lead)
    assert all("min_steps = 40 > " in r["why"] and "unreachable" in r["why"] for r in lead)
    assert {r["extracted_text"] for r in rows} == {"27 28 29", "30 31 33"}


def test_module_entry_point_help():
    """``python -m paper_figures`` is runnable as a module (registry listed in --only)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run(
        [sys.executable, "-m", "paper_figures", "--help"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0 and "table2" in p.stdout and "fig2_trajectories" in p.stdout
