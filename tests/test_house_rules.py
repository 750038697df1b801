"""The style guide's promises, checked (issue #15).

- the geometry and set modules import no cvxpy, matplotlib or dask (they are exact, solver-light
  building blocks; a researcher can use them without the control stack);
- only the plotting module imports matplotlib;
- every public callable with three or more parameters documents each of them (numpydoc
  ``Parameters``, or ``Attributes`` for a dataclass), as python-control's docstring test does;
- public functions take their options keyword-only: no public function has a positional
  parameter with a default.

The walk covers every public module of the package (names without a leading underscore) and the
public names each defines itself (``__all__`` when it has one).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

import segsets

PACKAGE = Path(segsets.__file__).parent

#: Modules that must stay free of the control and plotting stacks.
GEOMETRY = ("segsets.polytope", "segsets.sets", "segsets.exact", "segsets.collision")
HEAVY = ("cvxpy", "matplotlib", "dask", "distributed")

#: The one module that may import matplotlib.
PLOTTING = "segsets/plot.py"


def _modules() -> list[ModuleType]:
    out = [segsets]
    for info in pkgutil.walk_packages(segsets.__path__, "segsets."):
        if any(part.startswith("_") for part in info.name.split(".")[1:]):
            continue
        out.append(importlib.import_module(info.name))
    return out


def _public(mod: ModuleType) -> list[tuple[str, Any]]:
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n in vars(mod) if not n.startswith("_")]
    out: list[tuple[str, Any]] = []
    for n in names:
        obj = getattr(mod, n, None)
        if getattr(obj, "__module__", None) != mod.__name__:
            continue  # re-exported: checked where it is defined
        if inspect.isfunction(obj):
            out.append((f"{mod.__name__}.{n}", obj))
        elif inspect.isclass(obj):
            out.append((f"{mod.__name__}.{n}", obj))
            for mn, mo in vars(obj).items():
                if mn.startswith("_"):
                    continue
                f = mo.__func__ if isinstance(mo, (staticmethod, classmethod)) else mo
                if isinstance(mo, property):
                    continue
                if inspect.isfunction(f):
                    out.append((f"{mod.__name__}.{n}.{mn}", f))
    return out


CALLABLES = sorted({name: obj for m in _modules() for name, obj in _public(m)}.items())


def _params(obj: Any) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return []
    return [
        p.name
        for p in sig.parameters.values()
        if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


#: A Parameters/Attributes section: its body runs to the next underlined heading.
_SECTION = re.compile(
    r"^(Parameters|Attributes)\n-{3,}\n(.*?)(?=^\S[^\n]*\n-{3,}\n|\Z)", re.M | re.S
)


def _documented(doc: str) -> set[str]:
    """Names given an entry in the docstring's Parameters/Attributes sections."""
    names: set[str] = set()
    for m in _SECTION.finditer(doc):
        for line in m.group(2).splitlines():
            if not line or line[0].isspace():
                continue
            head = line.split(" : ")[0] if " : " in line else line
            for part in head.split(","):
                names.add(part.strip().lstrip("*"))
    return names


def test_walk_reaches_the_package() -> None:
    # the checks below are vacuous if the walk finds nothing
    assert len(CALLABLES) > 100
    assert len([n for n, o in CALLABLES if len(_params(o)) >= 3]) > 50


# ids are the qualified names alone: an object's repr holds its address, which differs between
# processes (pytest-xdist's workers must collect the same ids)
@pytest.mark.parametrize(
    "name,obj", [pytest.param(n, o, id=n) for n, o in CALLABLES if len(_params(o)) >= 3]
)
def test_parameters_are_documented(name: str, obj: Any) -> None:
    doc = inspect.getdoc(obj) or ""
    missing = [p for p in _params(obj) if p not in _documented(doc)]
    assert not missing, f"{name}: parameters without a numpydoc entry: {missing}"


#: The one exemption, by convention: a console script's entry point is ``main(argv=None)``.
POSITIONAL_OK = {"segsets.cli.main"}


@pytest.mark.parametrize(
    "name,obj",
    [
        pytest.param(n, o, id=n)
        for n, o in CALLABLES
        if inspect.isfunction(o) and n not in POSITIONAL_OK
    ],
)
def test_options_are_keyword_only(name: str, obj: Any) -> None:
    sig = inspect.signature(obj)
    positional_defaults = [
        p.name
        for p in sig.parameters.values()
        if p.kind is p.POSITIONAL_OR_KEYWORD and p.default is not p.empty
    ]
    assert not positional_defaults, (
        f"{name}: options {positional_defaults} can be passed by position; make them "
        "keyword-only (put them after *)"
    )


def test_documented_parses_numpydoc() -> None:
    # the parser behind the docstring check finds names, and only in the right sections
    doc = (
        "Summary.\n\nParameters\n----------\na, b : int\n    Two.\nc : str\n\n"
        "Returns\n-------\nd : int\n"
    )
    assert _documented(doc) == {"a", "b", "c"}
    assert _documented("Summary only.") == set()
    assert _documented("Returns\n-------\nx : int\n") == set()


def test_the_keyword_only_check_can_fail() -> None:
    def f(a: int, b: int = 1) -> int:  # b is an option passed by position
        return a + b

    sig = inspect.signature(f)
    assert [p.name for p in sig.parameters.values() if p.default is not p.empty] == ["b"]
    with pytest.raises(AssertionError, match="keyword-only"):
        test_options_are_keyword_only("f", f)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def test_only_the_plotting_module_imports_matplotlib() -> None:
    files = sorted(PACKAGE.rglob("*.py"))
    assert any(f.relative_to(PACKAGE.parent).as_posix() == PLOTTING for f in files)
    offenders = [
        f.relative_to(PACKAGE.parent).as_posix()
        for f in files
        if "matplotlib" in _imports(f) and f.relative_to(PACKAGE.parent).as_posix() != PLOTTING
    ]
    assert not offenders, f"matplotlib imported outside {PLOTTING}: {offenders}"


def test_geometry_imports_no_control_or_plotting_stack() -> None:
    # a fresh interpreter: what importing the geometry modules pulls in, transitively
    code = (
        "import sys\n"
        f"import {', '.join(GEOMETRY)}\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "", f"importing {GEOMETRY} loads {out}"


def test_import_check_sees_a_heavy_import() -> None:
    # the subprocess check can fail: importing the plotting module does load matplotlib
    code = "import sys, segsets.plot\nprint('matplotlib' in sys.modules)\n"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "True"
