"""Shared pytest configuration: hypothesis profiles chosen by SEGSETS_HYPOTHESIS_PROFILE.

``dev`` (default) and ``ci`` are both derandomised so that every run draws the same
examples; ``ci`` draws fewer so the whole suite stays within a few minutes on two cores.
Counterexamples found while developing are kept as explicit ``@example`` decorators.

The suite runs on every core (pytest-xdist, ``-n auto`` in ``pyproject.toml``; ``-n 0``
runs it in one process). So that a test draws the same derandomised examples alone, in the
whole suite and on either worker, every project module is imported here, before the first
test (:func:`_import_project`), and a test that imports one more fails
(:func:`_no_project_module_imported_mid_run`).

``stress`` is for hunting, never for CI: 400 examples, random unless a seed is given, e.g.
``SEGSETS_HYPOTHESIS_PROFILE=stress python -m pytest tests/test_polytope.py
--hypothesis-seed=21`` (about 1.5 min for the polytope, sets and exact tests). Runs like
that found every @example marked "found with 400 examples".
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "dev",
    max_examples=60,
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci",
    max_examples=30,
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "stress",
    max_examples=400,
    derandomize=False,
    deadline=None,
    print_blob=True,
    suppress_health_check=list(HealthCheck),
)
settings.load_profile(os.environ.get("SEGSETS_HYPOTHESIS_PROFILE", "dev"))


ROOT = Path(__file__).resolve().parent

#: The benchmark scripts that tests import (with ``benchmarks/`` on ``sys.path``, as
#: the scripts themselves do).
BENCHMARK_MODULES = ("avoidance", "avoidance_sweep", "avoidance_paired", "no_progress")


def _project_modules(root: Path | None = None) -> set[str]:
    """Files of the imported modules that hypothesis reads constants from: ours (under
    ``root``, default the repository), not tests."""
    root = ROOT if root is None else root
    out = set()
    for m in list(sys.modules.values()):
        f = getattr(m, "__file__", None)
        if not f:
            continue
        p = Path(f).resolve()
        if root not in p.parents or "site-packages" in p.parts:
            continue
        rel = p.relative_to(root)
        if {"test", "tests"} & set(rel.parts) or p.stem.startswith("test_"):
            continue
        out.add(str(rel))
    return out


def _import_project() -> None:
    """Import every module of ``segsets`` and ``paper_figures``, the helpers of
    ``verification`` and the benchmark scripts.

    Why: hypothesis (>= 6.131) draws some examples from the constants of every local module
    in ``sys.modules``, read again whenever a module is imported. A module first imported
    inside a test (``paper_figures.table2``, ``benchmarks/avoidance.py``) changed the
    derandomised examples of every test after it. So which tests had run before decided a
    test's examples, and with them the premise shares (``verification/_support.covered``)
    and the run time (one certify property took 210 s instead of about 10 s on an xdist
    worker).
    """
    import paper_figures
    import segsets
    import verification

    for pkg in (segsets, paper_figures, verification):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if not info.name.rpartition(".")[2].startswith("test_"):  # pytest imports those
                importlib.import_module(info.name)
    bench = str(ROOT / "benchmarks")
    if bench not in sys.path:
        sys.path.insert(0, bench)
    for name in BENCHMARK_MODULES:
        importlib.import_module(name)


_import_project()
_IMPORTED = _project_modules()
_SEEN = [len(sys.modules)]


def _check_new_project_modules() -> None:
    """Fail (once per module) if a project module was imported since the last check."""
    if len(sys.modules) == _SEEN[0]:
        return
    _SEEN[0] = len(sys.modules)
    new = _project_modules() - _IMPORTED
    if new:
        _IMPORTED.update(new)
        pytest.fail(
            f"imported {sorted(new)} during the test: import it in conftest.py "
            "(_import_project), or the examples of later tests depend on this one",
            pytrace=False,
        )


@pytest.fixture(autouse=True)
def _no_project_module_imported_mid_run():
    """Fail a test that imported a project module not imported above (see _import_project)."""
    yield
    _check_new_project_modules()
