"""Cells: the cell kinds (a registry of pure functions), one cell, and running it.

A cell kind is a pure top-level function ``run(ctx, params) -> dict`` plus the axes and
options it takes (:class:`CellKind`, :func:`register_cell_kind`); ``certify`` and ``nominal``
are built in. A :class:`Cell` is made from its campaign index on demand (a mixed-radix
number over the axes, e0 the lowest digit), and :func:`_execute` is the task a worker runs:
it returns the cell's record and never raises for the cell's own failure.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import socket
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from segsets.campaign.axes import _AXES, CampaignError
from segsets.errors import InfeasibleError, SegsetsError

if TYPE_CHECKING:
    from segsets.campaign.spec import CampaignSpec


__all__ = [
    "Cell",
    "CellContext",
    "CellKind",
    "cell_kinds",
    "certify_cell",
    "nominal_cell",
    "register_cell_kind",
    "run_cell",
]


@dataclass(frozen=True)
class CellContext:
    """What every cell of a campaign shares: the formation (as text), the robot, the options.

    Small and picklable: it travels with each task, and workers cache what they derive
    from it (the parsed formation, the desired sets).

    Attributes
    ----------
    formation_text : str
        The formation TOML, as text (parsed once per worker).
    formation_source : str
        Its path, for messages.
    robot : int or None
        The robot id of ``campaign.robot``.
    options : tuple of (name, value)
        The kind's ``[options]`` with defaults filled in; :meth:`option` reads one.
    """

    formation_text: str
    formation_source: str
    robot: int | None
    options: tuple[tuple[str, Any], ...] = ()

    def option(self, name: str) -> Any:
        return dict(self.options)[name]


@dataclass(frozen=True)
class CellKind:
    """A kind of cell: a pure top-level function and what it accepts.

    Attributes
    ----------
    name : str
        The spec's ``campaign.kind``.
    run : callable
        ``run(ctx: CellContext, params: dict) -> dict`` of JSON-able result fields. Must be a
        module-level function (it is pickled by reference to the workers) and pure.
    axes : tuple of str
        The axes it takes (``"e0"`` and registered :class:`Axis` names).
    options : tuple of (name, default)
        Its ``[options]`` with defaults; a given option must have the default's type.
    heatmap_fields : tuple of str
        Result fields that can be drawn over an e0 grid; the first is the default.
    needs_robot : bool
        Whether ``campaign.robot`` is required.
    description : str
        One line for listings.
    """

    name: str
    run: Callable[[CellContext, Mapping[str, Any]], dict[str, Any]]
    axes: tuple[str, ...] = ("e0", "rho", "lam", "horizon", "q_scale", "r_scale")
    options: tuple[tuple[str, Any], ...] = ()
    heatmap_fields: tuple[str, ...] = ()
    needs_robot: bool = True
    description: str = ""


_KINDS: dict[str, CellKind] = {}


def register_cell_kind(kind: CellKind, *, replace: bool = False) -> CellKind:
    """Add a cell kind to the registry (``replace=True`` to redefine one).

    Examples
    --------
    >>> "certify" in cell_kinds() and "nominal" in cell_kinds()
    True
    """
    if kind.name in _KINDS and not replace:
        raise CampaignError(f"kind: {kind.name!r} is already registered")
    unknown = [a for a in kind.axes if a != "e0" and a not in _AXES]
    if unknown:
        raise CampaignError(f"kind {kind.name!r}: unknown axes {unknown}; register them first")
    _KINDS[kind.name] = kind
    return kind


def cell_kinds() -> dict[str, CellKind]:
    """The registered cell kinds by name (a copy)."""
    return dict(_KINDS)


@functools.lru_cache(maxsize=8)
def _formation(text: str, source: str) -> Any:
    from segsets.formation import parse_formation

    return parse_formation(tomllib.loads(text), source=source)


@functools.lru_cache(maxsize=64)
def _desired(text: str, source: str, e_s: tuple[float, ...], rho: float, lam: float) -> Any:
    from segsets.sets import desired_sets

    return desired_sets(_formation(text, source).system, np.array(e_s), rho, lam)


def _robot_setup(ctx: CellContext, p: Mapping[str, Any]) -> tuple[Any, Any, Any]:
    fm = _formation(ctx.formation_text, ctx.formation_source)
    rb = fm.robot(ctx.robot)
    ds = _desired(
        ctx.formation_text,
        ctx.formation_source,
        tuple(float(v) for v in rb.e_s),
        float(p["rho"]),
        float(p["lam"]),
    )
    return fm, rb, ds


def certify_cell(ctx: CellContext, p: Mapping[str, Any]) -> dict[str, Any]:
    """``kind = "certify"``: both certified bounds for one robot at one cell.

    The fields of ``segsets certify`` for that robot (``tau_certified`` the smallest certified
    bound, ``tau_bounds`` per method), with ``tau_observed`` from a nominal closed loop when
    ``observe`` (and the start is in Θ_N). ``tau_theorem1``, ``tau_ladder`` and
    ``tau_multistep`` repeat those bounds as flat fields, so a heat map can show any of them
    (``heatmap_figure(field=...)``).
    """
    from segsets.bound import LADDER, MULTISTEP, THEOREM1, certificate_record, certify, observed_tau

    fm, rb, ds = _robot_setup(ctx, p)
    Q, R, N = float(p["q_scale"]) * rb.Q, float(p["r_scale"]) * rb.R, int(p["horizon"])
    e0 = np.asarray(p["e0"], dtype=float)
    cert = certify(fm.system, ds, Q, R, N, e0, cost=fm.cost)
    tau_obs = None
    if ctx.option("observe") and cert.in_feasible_set:
        tau_obs = observed_tau(fm.system, ds, Q, R, N, e0, cost=fm.cost, min_steps=cert.min_steps)
    rec = certificate_record(cert, tau_obs)
    for name, key in (
        (THEOREM1, "tau_theorem1"),
        (LADDER, "tau_ladder"),
        (MULTISTEP, "tau_multistep"),
    ):
        b = cert.tau_bounds.get(name, {})
        rec[key] = b.get("tau") if b.get("certified") else None
    return rec


def nominal_cell(ctx: CellContext, p: Mapping[str, Any]) -> dict[str, Any]:
    """``kind = "nominal"``: the nominal closed loop of one robot at one cell (τ observed)."""
    from segsets.bound import nominal_run
    from segsets.mpc import FiniteTimeMPC
    from segsets.sets import min_steps

    fm, rb, ds = _robot_setup(ctx, p)
    Q, R, N = float(p["q_scale"]) * rb.Q, float(p["r_scale"]) * rb.R, int(p["horizon"])
    e0 = np.asarray(p["e0"], dtype=float)
    try:
        steps: int | None = min_steps(fm.system, ds.Omega, e0, K=400).steps
    except InfeasibleError:
        steps = None
    out: dict[str, Any] = {
        "in_feasible_set": steps is not None and steps <= N,
        "min_steps": steps,
        "tau_observed": None,
        "t_theta1": None,
        "V0": None,
        "steps_run": 0,
        "final_status": None,
        "e_final": None,
    }
    if not out["in_feasible_set"]:
        return out
    mpc = FiniteTimeMPC(fm.system, ds.Omega, ds.phi, Q, R, N, cost=fm.cost)
    run = nominal_run(
        mpc,
        e0,
        omega=ds.Omega,
        theta1=ds.theta1,
        max_steps=max(int(ctx.option("max_steps")), 4 * (steps or 0)),
        extra=int(ctx.option("extra")),
    )
    out.update(
        tau_observed=run.tau,
        t_theta1=run.t_theta1,
        V0=float(run.values[0]) if len(run.values) else None,
        steps_run=len(run.errors) - 1,
        final_status=run.statuses[-1] if run.statuses else None,
        e_final=run.errors[-1].tolist(),
    )
    return out


register_cell_kind(
    CellKind(
        "certify",
        certify_cell,
        options=(("observe", True),),
        heatmap_fields=(
            "tau_certified",
            "tau_ladder",
            "tau_multistep",
            "tau_theorem1",
            "min_steps",
            "tau_observed",
            "tau_paper",
            "V0",
        ),
        description="segsets.bound.certify of one robot (+ the observed τ of its nominal loop)",
    )
)
register_cell_kind(
    CellKind(
        "nominal",
        nominal_cell,
        options=(("max_steps", 400), ("extra", 2)),
        heatmap_fields=("tau_observed", "min_steps", "t_theta1", "V0"),
        description="segsets.bound.nominal_run of one robot: τ observed",
    )
)


@dataclass(frozen=True, eq=False)
class Cell:
    """One cell: its index in the campaign, its parameters, and where it sits.

    Attributes
    ----------
    index : int
        Its campaign index (the store's ``cell``).
    params : mapping
        ``robot`` (when the kind takes one), ``e0`` as ``[x, y]``, and one value per
        scalar axis; read-only.
    slice_index : int
        Numbers the combinations of the non-e0 axes.
    grid_index : (int, int) or None
        ``(ix, iy)`` for an e0 grid, else ``None``.
    """

    index: int
    params: Mapping[str, Any]
    slice_index: int
    grid_index: tuple[int, int] | None


class _GridPoints(Sequence):
    """The points of an e0 grid, ``ix``-major, made on demand: memory ``O(nx + ny)``."""

    __slots__ = ("xs", "ys")

    def __init__(self, xs: tuple[float, ...], ys: tuple[float, ...]) -> None:
        self.xs, self.ys = xs, ys

    def __len__(self) -> int:
        return len(self.xs) * len(self.ys)

    def __getitem__(self, j: Any) -> Any:
        if isinstance(j, slice):
            return [self[k] for k in range(*j.indices(len(self)))]
        j = _index(j, len(self), "e0 point")
        ix, iy = divmod(j, len(self.ys))
        return (self.xs[ix], self.ys[iy])

    def __iter__(self) -> Iterator[tuple[float, float]]:
        return ((x, y) for x in self.xs for y in self.ys)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, _GridPoints):
            return (self.xs, self.ys) == (other.xs, other.ys)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"<{len(self.xs)} × {len(self.ys)} grid of e0 points>"


def _index(i: Any, n: int, what: str) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
        raise TypeError(f"{what} index: expected an integer, got {i!r}")
    i = int(i)
    if i < 0:
        i += n
    if not 0 <= i < n:
        raise IndexError(f"{what} index {i} out of range for {n}")
    return i


class _Cells(Sequence):
    """Every cell of a spec, in campaign order, each made from its index on demand.

    A cell index is a mixed-radix number: the scalar axes (outermost first) are its high
    digits and the e0 point its lowest, so nothing is materialised and memory does not
    grow with the grid.
    """

    __slots__ = ("_spec",)

    def __init__(self, spec: CampaignSpec) -> None:
        self._spec = spec

    def __len__(self) -> int:
        return self._spec.n_cells

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self._spec.cell(k) for k in range(*i.indices(len(self)))]
        return self._spec.cell(i)

    def __iter__(self) -> Iterator[Cell]:
        sp = self._spec  # the same cells as cell(k) for k in order, made without the radix
        names = [n for n, _ in sp.axes]
        ny = len(sp.e0_grid[1]) if sp.e0_grid is not None else 0
        head = {} if sp.robot is None else {"robot": sp.robot}
        i = 0
        for s, combo in enumerate(itertools.product(*(v for _, v in sp.axes))):
            base = dict(zip(names, combo, strict=True))
            for j, e0 in enumerate(sp.e0_points):
                gi = divmod(j, ny) if ny else None
                yield Cell(i, MappingProxyType({**head, "e0": list(e0), **base}), s, gi)
                i += 1


def _jsonable(x: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays, Fractions, tuples; non-finite → None."""
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating, Fraction)):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def _worker_name() -> str:
    if "distributed" in sys.modules:
        try:
            from distributed import get_worker

            return str(get_worker().address)
        except ValueError:
            pass
    return "local"


def _execute(
    run: Callable[[CellContext, Mapping[str, Any]], dict[str, Any]],
    ctx: CellContext,
    index: int,
    params: Mapping[str, Any],
) -> dict[str, Any]:
    """The task: run one cell and return its record. Never raises for the cell's own errors."""
    t0 = time.perf_counter()
    result: Any = None
    error: dict[str, Any] | None = None
    try:
        result = _jsonable(run(ctx, dict(params)))
        status = "ok"
    except Exception as exc:  # the cell's own failure: recorded, not fatal
        status = "error"
        msg = str(exc).splitlines()[0] if str(exc) else ""
        error = {"type": type(exc).__name__, "message": msg}
        if not isinstance(exc, SegsetsError):
            error["traceback"] = traceback.format_exc(limit=-4).splitlines()[-6:]
    duration = time.perf_counter() - t0
    return {
        "type": "cell",
        "cell": int(index),
        "status": status,
        "params": _jsonable(params),
        "result": result,
        "error": error,
        "duration": duration,
        "worker": _worker_name(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "finished": time.time(),
    }


def run_cell(spec: CampaignSpec, cell: Cell | int) -> dict[str, Any]:
    """Run one cell in this process (serially) and return its record, as a worker would."""
    c = spec.cells()[cell] if isinstance(cell, int) else cell
    return _execute(_KINDS[spec.kind].run, spec.context, c.index, c.params)
