"""``python -m paper_figures --fast --out DIR`` regenerates every registered table and figure."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """Run in-process (shares the compiled controllers with the rest of the suite)."""
    from paper_figures.__main__ import main

    d = tmp_path_factory.mktemp("paper_figures")
    assert main(["--fast", "--out", str(d)]) == 0
    return d


def test_every_output_exists(out):
    names = sorted(p.name for p in out.iterdir())
    assert names == ["fig2_trajectories_errors.png", "fig2_trajectories_positions.png",
                     "fig3_profiles.png", "fig4_triggers.png", "table2.csv", "table2.md",
                     "table3.csv", "table3.md", "table4.csv", "table4.md", "table4_seeds.csv"]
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
    p = subprocess.run([sys.executable, "-m", "paper_figures", "--help"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "table2" in p.stdout and "fig2_trajectories" in p.stdout
