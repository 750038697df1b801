"""The root conftest imports every project module before the first test, and fails a test
that imports one more (hypothesis draws constants from them: see conftest._import_project)."""

from __future__ import annotations

import sys

import pytest

import conftest


def test_every_project_module_is_imported_before_the_tests():
    mods = conftest._project_modules()
    for must in (
        "segsets/sim.py",
        "segsets/irsim_plant.py",
        "paper_figures/table2.py",
        "paper_figures/__main__.py",
        "verification/_support.py",
        "benchmarks/avoidance.py",
    ):
        assert must in mods, must
    assert not any(m.startswith("tests/") or "/test_" in m for m in mods)


def test_a_module_imported_mid_run_fails_the_test(tmp_path, monkeypatch):
    pkg = tmp_path / "proj"
    (pkg / "tests").mkdir(parents=True)
    (pkg / "late_module_xyz.py").write_text("LATE = 17\n")
    (pkg / "tests" / "helper_xyz.py").write_text("H = 1\n")
    monkeypatch.syspath_prepend(str(pkg))
    monkeypatch.syspath_prepend(str(pkg / "tests"))
    monkeypatch.setattr(conftest, "ROOT", pkg)
    monkeypatch.setattr(conftest, "_IMPORTED", conftest._project_modules(pkg))
    conftest._check_new_project_modules()  # nothing new yet
    import helper_xyz  # noqa: F401  (under tests/: hypothesis skips it, so may be late)

    conftest._check_new_project_modules()
    import late_module_xyz  # noqa: F401

    try:
        with pytest.raises(pytest.fail.Exception, match=r"late_module_xyz\.py"):
            conftest._check_new_project_modules()
        conftest._check_new_project_modules()  # reported once
    finally:
        sys.modules.pop("late_module_xyz", None)
        sys.modules.pop("helper_xyz", None)
