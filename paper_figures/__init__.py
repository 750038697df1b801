"""Scripts that regenerate the paper's tables and figures from the scenarios (compute → plot).

``python -m paper_figures [--fast] [--out DIR] [--only NAME ...]`` runs every script of
:data:`REGISTRY` in order. A script is a module with ``main(out: Path, *, fast: bool) ->
list[Path]`` (the files it wrote); add one with :func:`register` or by adding its entry to
:data:`REGISTRY` (the AMS tables and figures — table3, table4, fig3, fig4 — go here).

``--fast`` (or the environment variable ``SEGSETS_FAST=1``) shortens the runs for CI:
runs stop after :data:`FAST_MAX_STEPS` steps instead of
:data:`segsets.sim.DEFAULT_MAX_STEPS`. The closed-loop runs shared by several scripts are
computed once per process (:func:`paper_run`).

Progress: ``python -m paper_figures`` reports on stderr which script runs and, inside the
long ones, how many of their runs are done (:func:`reporter`, the project's convention of
:mod:`segsets._progress`: a bar on a terminal, plain lines in a log). Imported as a
library the scripts are quiet unless :func:`set_progress` is called.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path
from typing import Any

__all__ = [
    "FAST_MAX_STEPS",
    "REGISTRY",
    "ROOT",
    "fast_mode",
    "paper_run",
    "progress_enabled",
    "register",
    "reporter",
    "set_progress",
]

#: Repository root (scenarios live in ROOT / "scenarios").
ROOT = Path(__file__).resolve().parent.parent

#: name -> module implementing ``main(out, *, fast)``; run in this order.
REGISTRY: dict[str, str] = {
    "table2": "paper_figures.table2",
    "fig2_trajectories": "paper_figures.fig2_trajectories",
    "table3": "paper_figures.table3",
    "table4": "paper_figures.table4",
    "fig3_profiles": "paper_figures.fig3_profiles",
    "fig4_triggers": "paper_figures.fig4_triggers",
    "table_false_triggers": "paper_figures.table_false_triggers",
}

#: Step cap of every run in fast mode.
FAST_MAX_STEPS = 80

#: The scenario files of Sec. V-A: the starts as printed (errors) and read as positions.
SCENARIOS = {
    "errors": "paper_simulation.toml",
    "positions": "paper_simulation_positions.toml",
    "obstacles": "paper_simulation_obstacles.toml",
    "obstacles, safe": "paper_simulation_obstacles.toml",
}

#: The avoidance scheme of a reading (None: the file's, "paper" for the bundled scenarios).
AVOIDANCE = {"obstacles, safe": "safe"}

#: Table II's simulation rows: (collision avoidance, perturbations).
ROWS = {"nominal": (False, False), "scenario1": (True, True)}


_PROGRESS = {"on": False}


def set_progress(on: bool) -> None:
    """Report progress on stderr from now on (``python -m paper_figures`` does)."""
    _PROGRESS["on"] = bool(on)


def progress_enabled() -> bool:
    """Whether the scripts report progress (see :func:`set_progress`)."""
    return _PROGRESS["on"]


def reporter(*, total: int | None, desc: str, unit: str = "run") -> Any:
    """A :func:`segsets._progress.progress` reporter, on when :func:`progress_enabled`."""
    from segsets._progress import progress

    return progress(total=total, desc=desc, unit=unit, enabled=progress_enabled())


def register(name: str, module: str) -> None:
    """Add a script (``module`` with ``main(out, *, fast)``) under ``name``."""
    REGISTRY[name] = module


def fast_mode(flag: bool = False) -> bool:
    """``flag`` or the environment variable ``SEGSETS_FAST`` set to anything but 0/empty."""
    return bool(flag) or os.environ.get("SEGSETS_FAST", "") not in ("", "0")


@cache
def paper_run(reading: str, row: str, fast: bool):
    """The closed loop of one Table II row for one reading of the starts.

    Horizon: the smallest that makes every robot feasible (the file's N = 10 is not, see
    :func:`segsets.sim.auto_horizon`). Returns ``(formation, auto_horizon, sets, result)``.
    """
    from segsets.formation import load_formation
    from segsets.sim import (
        DEFAULT_MAX_STEPS,
        PAPER_PERTURBATION,
        auto_horizon,
        formation_sets,
        simulate,
    )

    fm = load_formation(ROOT / "scenarios" / SCENARIOS[reading])
    sets = formation_sets(fm)
    ah = auto_horizon(fm, sets=sets)
    collision, perturbed = ROWS[row]
    perts = PAPER_PERTURBATION.draw([rb.id for rb in fm.robots]) if perturbed else ()
    res = simulate(
        fm,
        collision=collision,
        perturbations=perts,
        horizon=ah.horizon,
        max_steps=FAST_MAX_STEPS if fast else DEFAULT_MAX_STEPS,
        sets=sets,
        avoidance=AVOIDANCE.get(reading),
    )
    return fm, ah, sets, res
