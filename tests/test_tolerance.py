"""Tolerances live in one place (segsets/tolerance.py): no other module of the package holds one.

A tolerance is any float literal of magnitude below 1e-3 in code, or a threshold of 1e8 and
up (a condition number cutoff); docstrings and comments are text, not code. Each one found
in the modules below must be a named constant of
:mod:`segsets.tolerance` instead.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from segsets import tolerance

ROOT = Path(__file__).resolve().parents[1] / "segsets"
#: Every module of the package but the two that define numbers on purpose: the tolerances
#: themselves and the size limits of segsets.limits (limits, not tolerances).
MODULES = sorted(
    p
    for p in ROOT.rglob("*.py")
    if p.relative_to(ROOT).as_posix() not in ("tolerance.py", "limits.py")
)


def small_literals(path: Path) -> list[tuple[int, float]]:
    """(line, value) of every float literal with 0 < |value| < 1e-3 or |value| >= 1e8."""
    tree = ast.parse(path.read_text("utf-8"))
    return [
        (node.lineno, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, float)
        and (0.0 < abs(node.value) < 1e-3 or abs(node.value) >= 1e8)
    ]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_bare_tolerance_literals(path):
    assert small_literals(path) == []


def test_the_check_finds_a_literal(tmp_path):
    """The scan is not vacuous: a bare 1e-9 in code is found, one in a docstring is not."""
    f = tmp_path / "m.py"
    f.write_text('"""Uses 1e-9."""\nx = 1e-9\ny = 2.5\nz = cond < 1e10\n')
    assert small_literals(f) == [(2, 1e-9), (4, 1e10)]


def test_tolerances_are_documented_floats():
    """Every public name of segsets.tolerance is a positive float (or tuple of them) with a
    ``#:`` comment above it."""
    text = (ROOT / "tolerance.py").read_text("utf-8").splitlines()
    names = [n for n in vars(tolerance) if n.isupper()]
    assert "MEMBER_TOL" in names and "GEOM_TOL" in names
    for name in names:
        value = getattr(tolerance, name)
        values = value if isinstance(value, tuple) else (value,)
        assert all(isinstance(v, float) and v > 0 for v in values), name
        line = next(i for i, t in enumerate(text) if t.startswith(f"{name}:"))
        assert text[line - 1].startswith("#:"), name
