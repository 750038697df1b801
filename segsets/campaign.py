r"""Campaigns: certify and simulate one robot over a grid of parameters, on Dask.

A *campaign* sweeps one robot of a formation over the Cartesian product of its *axes*
(initial error, Q and R scalings, horizon, ρ, λ). Each product element is a *cell*, and
each cell is one pure task — a :func:`segsets.bound.certify` (``kind = "certify"``) or a
nominal closed loop :func:`segsets.bound.nominal_run` (``kind = "nominal"``) — run on a
``dask.distributed`` cluster: a local one by default, or any scheduler by address.
Results stream to an append-only store as tasks finish; re-running resumes.

Spec (TOML; every key is checked, unknown keys are refused)::

    [campaign]
    name = "paper_leader_grid"   # optional (default: the file's stem)
    formation = "../scenarios/paper_simulation_positions.toml"   # relative to this file
    kind = "certify"             # a registered cell kind: "certify", "nominal", ...
    robot = 1                    # robot id in the formation
    seed = 0                     # optional: seeds e0 = {sample = ...}
    heatmap = "tau_certified"    # optional: the result field drawn over an e0 grid

    [options]                    # optional, per kind: certify {observe = true}
    observe = true               #   nominal {max_steps = 400, extra = 2}

    [axes]                       # every axis is optional (default: the formation's value)
    e0 = {grid = {x = [-10.0, 10.0, 21], y = [-10.0, 10.0, 21]}}   # [lo, hi, n] per axis
    # e0 = {sample = {x = [lo, hi], y = [lo, hi], n = 100}}   uniform in a box, seeded
    # e0 = {points = [[1.0, 2.0], [3.0, -1.0]]}  or  e0 = [1.0, 2.0]
    q_scale = [1.0, 10.0]        # Q = q_scale · Q_robot     (a number, a list,
    r_scale = 1.0                # R = r_scale · R_robot      {linspace = [lo, hi, n]} or
    rho = 0.1                    #                            {geomspace = [lo, hi, n]})
    lam = {linspace = [0.5, 0.9, 5]}
    horizon = {range = [8, 12]}  # integers: a list, or {range = [lo, hi(, step)]} inclusive

``e0`` is the robot's error e[0] itself (for a follower it is not relative to its slot
e_s). Cells are ordered with ``e0`` innermost, so each slice of the other axes is a
contiguous block. A spec is refused before any task starts (:class:`CampaignError`, one
line; the CLI exits with status 2) for: malformed TOML, an unknown table, key, axis or
kind, an axis a kind does not take, an empty or reversed range, a duplicate value (or
grid points that coincide in floating point), a value outside its domain (q_scale,
r_scale, ρ > 0; λ ∈ (0, 1]; horizon >= 1), an unknown robot id, a cell whose e0 lies
outside E, and more cells than the cell limit.

Limits
------
Cells are never listed: cell ``i`` is made from its index on demand (a mixed-radix
number over the axes, e0 the lowest digit; :meth:`CampaignSpec.cell`), so a spec costs
the memory of its axes' values (``nx + ny`` floats for a grid), not of its cells, and
the store's header describes e0 instead of listing it. Every axis's count is known
from its form before any value is made, so a spec of more than ``cell_limit`` cells
(default :data:`MAX_CELLS` = 100 000; ``--cell-limit N`` on the CLI, ``cell_limit=`` in
Python, ``None`` for none) is refused from the counts alone, with the count, in
milliseconds and without allocating — an axis of 10¹⁸ points included.

The default is set by what a campaign costs on the reference machine (2 cores, 24 GiB,
shared): a certify cell of the paper's leader takes 10–80 ms (0.04 s mean over
``campaigns/paper_leader_grid.toml``, more at larger N or for ``nominal``), its record
0.5 KB on disk and ~3.6 KB once loaded. 10⁵ cells are about half an hour to an hour of
both cores, a 50 MB store and ~0.4 GB of results in the client; 10⁶ would be most of a
day, 0.5 GB on disk and ~4 GB in memory, which should be asked for explicitly. What
still grows with the campaign is what it produces: the store, the results loaded from
it, and the spec hash (streamed, ~2.5 µs per e0 point).

Store: JSON lines, one file per spec hash
-----------------------------------------
``STORE/campaign-<hash16>.jsonl``; the first line is a header (format, full spec hash,
the normalised spec, the formation's hash and source, segsets version), then one record
per finished cell. The header's ``spec.e0`` describes the points (mode, count, the grid
or sample parameters, the SHA-256 of the point list); stores written before it listed
every point there — the hash, the file name and the records are the same, so such
stores are read and resumed as they are. Then the records::

    {"type": "cell", "cell": 17, "status": "ok" | "error" | "lost",
     "params": {"robot": 1, "e0": [..], "q_scale": .., ...}, "result": {..} | null,
     "error": null | {"type": "InfeasibleError", "message": "..."},
     "duration": 0.21, "worker": "tcp://127.0.0.1:40211", "host": "..", "pid": ..,
     "finished": 1767225600.0}

``duration`` is the cell's own time, measured inside the task. Each record is written
with one ``write``, then ``flush`` and ``fsync``, by the client only (one writer, held by
an exclusive ``flock``), so a crash can tear at most the last line; on resume a torn last
line (no newline, or not JSON) is cut off and its cell recomputed. A line torn anywhere
else, a header for another spec, or a record whose parameters differ from the cell of
that index are refused (:class:`StoreError`) — never silently merged.

Why JSON lines and not Parquet: the store's job is to be *appended to one record at a
time, durably*, while tasks finish. A JSON-lines append is one ``write`` + ``fsync`` and a
crash damages at most the last line, which is detected by reading; Parquet is columnar
with a footer written on close, so durable per-record appends would mean one file (or
row group, rewritten footer) per record and a crash mid-write corrupts the file. The
records are small and ragged (optional fields, a list of reasons, nested parameters),
which JSON holds as is; campaigns are 10²–10⁵ cells, which JSON lines loads in well
under a second; and it needs nothing beyond the standard library and can be read with
``jq`` or ``pandas.read_json(lines=True)``. :meth:`CampaignResult.rows` gives flat rows
for a columnar export if one is wanted.

Failure semantics
-----------------
* A cell that raises (an :class:`~segsets.errors.InfeasibleError`, a solver failure,
  anything) is recorded with ``status = "error"`` and its error, and counts as finished:
  cells are pure, so re-running it would fail again (``retry_errors=True`` re-runs them).
* A worker that dies mid-task: the scheduler re-runs the task elsewhere (up to
  ``distributed.scheduler.allowed-failures`` times; ``retries=2`` covers a task that
  raised past the wrapper, e.g. a ``SystemExit``). A task that still cannot finish is
  recorded as ``"lost"`` and re-run on the next resume.
* An interrupt (Ctrl-C, or an exception from ``on_record``) cancels the tasks in flight;
  every record already written stays; re-running resumes.
* The cluster lost mid-run (the stream to the scheduler closes, or the client's futures
  are cancelled under it): :class:`~segsets.errors.RunFailedError` (CLI exit status 1,
  with the command that resumes); no cell is recorded as lost for it, and every record
  already written stays.
* Nothing is written for bad input: the store directory is checked first (without
  writing), and the directory and file are created only once the cluster is connected;
  a run that appended no record removes the file and the directories it created.
  Directories, stores and heat maps get their modes from the umask.

Cell kinds are a registry (:func:`register_cell_kind`): a kind is a pure top-level
function ``run(ctx, params) -> dict`` plus the axes and options it takes.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import json
import math
import os
import socket
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from segsets._validate import as_choice, as_int, check_keys
from segsets.errors import InfeasibleError, SegsetsError

__all__ = [
    "CONNECT_TIMEOUT",
    "MAX_CELLS",
    "MAX_HEATMAPS",
    "STORE_FORMAT",
    "Axis",
    "CampaignError",
    "CampaignResult",
    "CampaignSpec",
    "CampaignSummary",
    "Cell",
    "CellContext",
    "CellKind",
    "ClusterError",
    "StoreError",
    "axis_values",
    "cell_kinds",
    "certify_cell",
    "check_store_dir",
    "heatmap_figure",
    "load_results",
    "load_spec",
    "nominal_cell",
    "parse_spec",
    "register_axis",
    "register_cell_kind",
    "run_campaign",
    "run_cell",
    "store_file",
]

STORE_FORMAT = "segsets-campaign/1"

#: The most cells a spec may have unless the caller raises it (``cell_limit``, ``--cell-limit``).
MAX_CELLS = 100_000

#: Seconds to wait for a scheduler given by address before giving up.
CONNECT_TIMEOUT = 10.0

#: Heat maps written per campaign (one per slice of the non-e0 axes, the first ones).
MAX_HEATMAPS = 64


class CampaignError(SegsetsError, ValueError):
    """A campaign spec is malformed or asks for an impossible cell; or the cluster is unusable."""


class StoreError(SegsetsError, RuntimeError):
    """A campaign store is corrupt, belongs to another spec, or is being written by another run."""


# ------------------------------------------------------------------------------- axes


def _num(where: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise CampaignError(f"{where}: expected a finite number, got {x!r}")
    return float(x)


def _span(where: str, raw: Any, *, count: bool) -> tuple[float, float, int]:
    """``[lo, hi, n]`` (``count``) or ``[lo, hi]``, refusing empty and reversed ranges."""
    want = 3 if count else 2
    if not isinstance(raw, list) or len(raw) != want:
        form = "[lo, hi, n]" if count else "[lo, hi]"
        raise CampaignError(f"{where}: expected {form}, got {raw!r}")
    lo, hi = _num(where, raw[0]), _num(where, raw[1])
    n = as_int(where, raw[2], error=CampaignError) if count else 2
    if n < 1:
        raise CampaignError(f"{where}: empty range: n = {n} points")
    if lo > hi:
        raise CampaignError(f"{where}: empty range: lo = {lo:g} > hi = {hi:g}")
    if count and n == 1 and lo != hi:
        raise CampaignError(f"{where}: n = 1 needs lo == hi, got [{lo:g}, {hi:g}]")
    if count and n > 1 and lo == hi:
        raise CampaignError(f"{where}: {n} points in the empty range [{lo:g}, {hi:g}]")
    return lo, hi, n


def _float_form(where: str, raw: Any) -> tuple[int, Callable[[], tuple[float, ...]]]:
    """Check the form of a float axis; return its number of values and how to make them.

    The count is known before a single value exists, so an axis of 10¹⁸ points is refused
    (by the cell limit) without allocating it.
    """
    if isinstance(raw, dict):
        if len(raw) != 1 or next(iter(raw)) not in ("linspace", "geomspace"):
            raise CampaignError(
                f"{where}: expected a number, a list, {{linspace = [lo, hi, n]}} "
                f"or {{geomspace = [lo, hi, n]}}, got {raw!r}"
            )
        how, spec = next(iter(raw.items()))
        lo, hi, n = _span(f"{where}.{how}", spec, count=True)
        if how == "geomspace":
            if lo <= 0:
                raise CampaignError(f"{where}.geomspace: expected lo > 0, got {lo:g}")
            return n, lambda: tuple(float(v) for v in np.geomspace(lo, hi, n))
        return n, lambda: tuple(float(v) for v in np.linspace(lo, hi, n))
    vals = raw if isinstance(raw, list) else [raw]
    if not vals:
        raise CampaignError(f"{where}: empty list of values")
    return len(vals), lambda: tuple(_num(f"{where}[{i}]", v) for i, v in enumerate(vals))


def _float_axis(where: str, raw: Any) -> tuple[float, ...]:
    return _float_form(where, raw)[1]()


def _int_form(where: str, raw: Any) -> tuple[int, Callable[[], tuple[int, ...]]]:
    """Check the form of an integer axis; return its number of values and how to make them."""
    if isinstance(raw, dict):
        if (
            set(raw) != {"range"}
            or not isinstance(raw["range"], list)
            or len(raw["range"]) not in (2, 3)
        ):
            raise CampaignError(
                f"{where}: expected an integer, a list, or "
                f"{{range = [lo, hi]}} / {{range = [lo, hi, step]}}, got {raw!r}"
            )
        r = [as_int(f"{where}.range", v, error=CampaignError) for v in raw["range"]]
        step = r[2] if len(r) == 3 else 1
        if step < 1:
            raise CampaignError(f"{where}.range: expected a positive step, got {step}")
        if r[0] > r[1]:
            raise CampaignError(f"{where}.range: empty range: lo = {r[0]} > hi = {r[1]}")
        return (r[1] - r[0]) // step + 1, lambda: tuple(range(r[0], r[1] + 1, step))
    vals = raw if isinstance(raw, list) else [raw]
    if not vals:
        raise CampaignError(f"{where}: empty list of values")
    return len(vals), lambda: tuple(
        as_int(f"{where}[{i}]", v, error=CampaignError) for i, v in enumerate(vals)
    )


def _int_axis(where: str, raw: Any) -> tuple[int, ...]:
    return _int_form(where, raw)[1]()


def _float_count(where: str, raw: Any) -> int:
    return _float_form(where, raw)[0]


def _int_count(where: str, raw: Any) -> int:
    return _int_form(where, raw)[0]


def _positive(where: str, v: float) -> None:
    if v <= 0:
        raise CampaignError(f"{where}: expected a positive value, got {v:g}")


def _lam(where: str, v: float) -> None:
    if not 0 < v <= 1:
        raise CampaignError(f"{where}: expected λ in (0, 1], got {v:g}")


def _horizon(where: str, v: int) -> None:
    if v < 1:
        raise CampaignError(f"{where}: expected a horizon >= 1, got {v}")


@dataclass(frozen=True)
class Axis:
    """A scalar sweep axis: how to read it from TOML, check a value, and its default.

    ``parse(where, raw) -> tuple`` reads the TOML value; ``check(where, value)`` raises
    :class:`CampaignError` for a value outside the domain; ``default(formation, robot)``
    is the value when the spec does not sweep the axis. ``count(where, raw) -> int``, if
    given, checks the form and returns the number of values *without making them*, so
    that a spec over the cell limit is refused before any allocation (without it, the
    axis is parsed first and then counted).
    """

    name: str
    parse: Callable[[str, Any], tuple]
    check: Callable[[str, Any], None]
    default: Callable[[Any, Any], Any]
    description: str = ""
    count: Callable[[str, Any], int] | None = None


_AXES: dict[str, Axis] = {}


def register_axis(axis: Axis, *, replace: bool = False) -> Axis:
    """Make a scalar axis available to cell kinds (``e0`` is built in and special)."""
    if axis.name == "e0" or (axis.name in _AXES and not replace):
        raise CampaignError(f"axis: {axis.name!r} is already registered")
    _AXES[axis.name] = axis
    return axis


for _ax in (
    Axis("rho", _float_axis, _positive, lambda fm, rb: fm.rho, "half-width ρ of Ω̃_e", _float_count),
    Axis("lam", _float_axis, _lam, lambda fm, rb: fm.lam, "λ of the λ-CIS", _float_count),
    Axis("horizon", _int_axis, _horizon, lambda fm, rb: fm.horizon, "horizon N", _int_count),
    Axis(
        "q_scale", _float_axis, _positive, lambda fm, rb: 1.0, "Q = q_scale · Q_robot", _float_count
    ),
    Axis(
        "r_scale", _float_axis, _positive, lambda fm, rb: 1.0, "R = r_scale · R_robot", _float_count
    ),
):
    register_axis(_ax)
del _ax


def axis_values(name: str, raw: Any) -> tuple:
    """The values of the registered scalar axis ``name`` given by the TOML value ``raw``.

    Examples
    --------
    >>> axis_values("q_scale", {"geomspace": [1.0, 100.0, 3]})
    (1.0, 10.0, 100.0)
    >>> axis_values("horizon", {"range": [8, 12, 2]})
    (8, 10, 12)
    >>> axis_values("lam", [0.5, 1.5])
    Traceback (most recent call last):
    ...
    segsets.campaign.CampaignError: axes.lam[1]: expected λ in (0, 1], got 1.5
    """
    if name not in _AXES:
        raise CampaignError(f"axes: unknown axis {name!r}; known: {sorted(['e0', *_AXES])}")
    ax = _AXES[name]
    where = f"axes.{name}"
    vals = ax.parse(where, raw)
    for i, v in enumerate(vals):
        ax.check(f"{where}[{i}]" if len(vals) > 1 or isinstance(raw, list) else where, v)
    if len(set(vals)) != len(vals):
        dup = next(v for v in vals if vals.count(v) > 1)
        raise CampaignError(f"{where}: duplicate value {dup!r} (each cell once)")
    return vals


# ------------------------------------------------------------------------- cell kinds


@dataclass(frozen=True)
class CellContext:
    """What every cell of a campaign shares: the formation (as text), the robot, the options.

    Small and picklable: it travels with each task, and workers cache what they derive
    from it (the parsed formation, the desired sets).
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

    The fields of ``segsets certify`` for that robot (``tau_certified`` the smaller certified
    bound, ``tau_bounds`` per method), with ``tau_observed`` from a nominal closed loop when
    ``observe`` (and the start is in Θ_N). ``tau_theorem1`` and ``tau_ladder`` repeat the two
    bounds as flat fields, so a heat map can show either (``heatmap_figure(field=...)``).
    """
    from segsets.bound import LADDER, THEOREM1, certificate_record, certify, observed_tau

    fm, rb, ds = _robot_setup(ctx, p)
    Q, R, N = float(p["q_scale"]) * rb.Q, float(p["r_scale"]) * rb.R, int(p["horizon"])
    e0 = np.asarray(p["e0"], dtype=float)
    cert = certify(fm.system, ds, Q, R, N, e0, cost=fm.cost)
    tau_obs = None
    if ctx.option("observe") and cert.in_feasible_set:
        tau_obs = observed_tau(fm.system, ds, Q, R, N, e0, cost=fm.cost, min_steps=cert.min_steps)
    rec = certificate_record(cert, tau_obs)
    for name, key in ((THEOREM1, "tau_theorem1"), (LADDER, "tau_ladder")):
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
        steps: int | None = min_steps(fm.system, ds.Omega, e0, 400).steps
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


# ------------------------------------------------------------------------------ spec


@dataclass(frozen=True, eq=False)
class Cell:
    """One cell: its index in the campaign, its parameters, and where it sits.

    ``slice_index`` numbers the combinations of the non-e0 axes; ``grid_index`` is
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


@dataclass(frozen=True, eq=False)
class CampaignSpec:
    """A validated campaign spec (see the module docstring for the TOML schema).

    Attributes
    ----------
    axes : tuple of (name, values)
        The scalar axes in sweep order (outermost first); e0 is innermost.
    e0_points : sequence of (x, y)
        The initial errors, in order (grid: ``ix``-major). For a grid this is a lazy
        sequence (each point made when indexed), so its memory is that of the two axes.
    e0_grid : tuple of (xs, ys) or None
        The grid coordinates for a grid sweep.
    spec_hash : str
        SHA-256 of everything that determines the results: kind, robot, options, the
        formation's parsed content, the axes' values and the e0 points (the canonical JSON
        of :attr:`normalised` with ``e0`` as the list of every point, hashed as a stream).
    normalised : mapping
        The spec as written to the store's header: ``e0`` is described (mode, count, the
        grid or sample parameters, the SHA-256 of the point list), never listed.
    """

    name: str
    source: str
    formation_path: Path
    formation_text: str
    formation: Any
    kind: str
    robot: int | None
    seed: int
    options: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, tuple], ...]
    e0_mode: str
    e0_points: Sequence[tuple[float, float]]
    e0_grid: tuple[tuple[float, ...], tuple[float, ...]] | None
    heatmap: str | None
    spec_hash: str
    normalised: Mapping[str, Any] = field(repr=False)

    @property
    def n_cells(self) -> int:
        return self.n_slices * len(self.e0_points)

    @property
    def n_slices(self) -> int:
        return math.prod(len(v) for _, v in self.axes)

    @property
    def context(self) -> CellContext:
        return CellContext(self.formation_text, str(self.formation_path), self.robot, self.options)

    @functools.cached_property
    def _cells(self) -> _Cells:
        return _Cells(self)

    def cells(self) -> Sequence[Cell]:
        """Every cell in campaign order (other axes outer, e0 inner), as a lazy sequence.

        ``len``, indexing and iteration make each :class:`Cell` from its index on demand
        (:meth:`cell`); nothing is stored.
        """
        return self._cells

    def cell(self, index: int) -> Cell:
        """The cell of campaign index ``index`` (negative counts from the end)."""
        n_e0 = len(self.e0_points)
        i = _index(index, self.n_cells, "cell")
        s, j = divmod(i, n_e0)
        params: dict[str, Any] = {}
        if self.robot is not None:
            params["robot"] = self.robot
        params["e0"] = list(self.e0_points[j])
        params.update(self.slice_params(s))
        gi = divmod(j, len(self.e0_grid[1])) if self.e0_grid is not None else None
        return Cell(i, MappingProxyType(params), s, gi)

    def slice_params(self, s: int) -> dict[str, Any]:
        """The non-e0 axis values of slice ``s`` (mixed radix, the last axis fastest)."""
        s = _index(s, self.n_slices, "slice")
        digits = []
        for name, vals in reversed(self.axes):
            s, k = divmod(s, len(vals))
            digits.append((name, vals[k]))
        return dict(reversed(digits))


_SPEC_TOP = {"campaign", "axes", "options"}
_CAMPAIGN_KEYS = {"name", "formation", "kind", "robot", "seed", "heatmap"}


def _check_cell_limit(cell_limit: Any) -> int | None:
    if cell_limit is None:
        return None
    return as_int("cell_limit", cell_limit, low=1, error=CampaignError)


def load_spec(path: str | Path, *, cell_limit: int | None = MAX_CELLS) -> CampaignSpec:
    """Read and validate a campaign spec TOML file (the formation path is relative to it).

    ``cell_limit`` (default :data:`MAX_CELLS`; ``None`` for none) refuses a spec of more
    cells, before any of them is made (see "Limits" in the module docstring).

    Raises
    ------
    CampaignError
        One line naming the file and the key that is wrong.
    """
    from segsets.formation import read_toml

    limit = _check_cell_limit(cell_limit)
    p = Path(path)
    return parse_spec(
        read_toml(p, CampaignError, "campaign spec"),
        base_dir=p.parent,
        source=str(p),
        cell_limit=limit,
    )


def parse_spec(
    data: Mapping[str, Any],
    *,
    base_dir: str | Path = ".",
    source: str = "<spec>",
    cell_limit: int | None = MAX_CELLS,
) -> CampaignSpec:
    """Validate a parsed campaign spec (a dict as from :mod:`tomllib`; see the module docstring).

    ``campaign.formation`` is resolved relative to ``base_dir``. A spec of more than
    ``cell_limit`` cells (``None``: no limit) is refused from the axes' counts alone,
    before any value or cell is made.
    """
    cell_limit = _check_cell_limit(cell_limit)
    from segsets.formation import FormationError, load_formation

    src = source
    if not isinstance(data, Mapping):
        raise CampaignError(f"{src}: expected a TOML document")
    check_keys(src, data, _SPEC_TOP, what="table", error=CampaignError)
    camp = data.get("campaign")
    if not isinstance(camp, Mapping):
        raise CampaignError(f"{src}: missing table [campaign]")
    check_keys(
        f"{src}: [campaign]", camp, _CAMPAIGN_KEYS, ("formation", "kind"), error=CampaignError
    )
    kind_name = as_choice(
        f"{src}: campaign.kind", camp["kind"], sorted(_KINDS), error=CampaignError
    )
    kind = _KINDS[kind_name]
    if not isinstance(camp["formation"], str):
        raise CampaignError(
            f"{src}: campaign.formation: expected a path, got {camp['formation']!r}"
        )
    fpath = Path(base_dir) / camp["formation"]
    try:
        fm = load_formation(fpath)
        ftext = fpath.read_text(encoding="utf-8")
    except FormationError as exc:
        raise CampaignError(f"{src}: campaign.formation: {exc}") from exc
    name = camp.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise CampaignError(f"{src}: campaign.name: expected a non-empty string, got {name!r}")
    seed = as_int(f"{src}: campaign.seed", camp.get("seed", 0), error=CampaignError)

    robot: int | None = None
    rb = None
    if kind.needs_robot or "robot" in camp:
        if "robot" not in camp:
            raise CampaignError(f"{src}: [campaign]: missing key 'robot' (kind {kind_name!r})")
        robot = as_int(f"{src}: campaign.robot", camp["robot"], error=CampaignError)
        ids = [r.id for r in fm.robots]
        if robot not in ids:
            raise CampaignError(
                f"{src}: campaign.robot: unknown robot id {robot}; the formation {fpath} has {ids}"
            )
        rb = fm.robot(robot)

    # options
    opts_raw = data.get("options", {})
    defaults = dict(kind.options)
    check_keys(
        f"{src}: [options]",
        opts_raw,
        defaults,
        note=f" for kind {kind_name!r}",
        error=CampaignError,
    )
    opts = dict(defaults)
    for k, v in opts_raw.items():
        if type(v) is not type(defaults[k]):
            raise CampaignError(
                f"{src}: options.{k}: expected a {type(defaults[k]).__name__}, got {v!r}"
            )
        opts[k] = v
    options = tuple(sorted(opts.items()))

    # axes: first every form and count (nothing made), then the cell limit, then the values
    axes_raw = data.get("axes", {})
    if not isinstance(axes_raw, Mapping):
        raise CampaignError(f"{src}: [axes] must be a table")
    for a in axes_raw:
        if a != "e0" and a not in _AXES:
            raise CampaignError(f"{src}: axes: unknown axis {a!r}; known: {sorted(['e0', *_AXES])}")
        if a not in kind.axes:
            raise CampaignError(
                f"{src}: axes.{a}: kind {kind_name!r} takes no axis {a!r}; it "
                f"takes {list(kind.axes)}"
            )
    made: dict[str, tuple] = {}
    counts: list[tuple[str, int]] = []
    for a in (n for n in _AXES if n in kind.axes):
        try:
            if a not in axes_raw:
                made[a] = (_AXES[a].default(fm, rb),)
            elif _AXES[a].count is None:
                made[a] = axis_values(a, axes_raw[a])
            else:
                counts.append((a, _AXES[a].count(f"axes.{a}", axes_raw[a])))
                continue
        except CampaignError as exc:
            raise CampaignError(f"{src}: {exc}") from None
        if len(made[a]) > 1:
            counts.append((a, len(made[a])))

    e0: _E0Form | None = None
    if "e0" in kind.axes:
        if "e0" in axes_raw:
            e0 = _e0_form(f"{src}: axes.e0", axes_raw["e0"], seed)
        elif rb is not None:
            pt = tuple(float(v) for v in rb.e0)
            e0 = _E0Form("default", 1, lambda: ((pt,), None), {"points": 1})
        else:
            raise CampaignError(f"{src}: axes.e0 is required for kind {kind_name!r}")
        counts.append(("e0", e0.count))
    total = math.prod(n for _, n in counts)
    if cell_limit is not None and total > cell_limit:
        parts = " × ".join(
            f"{e0.describe['x'][2]} × {e0.describe['y'][2]} e0 grid"
            if name == "e0" and e0 is not None and e0.mode == "grid"
            else f"{n} {name}"
            for name, n in counts
            if n > 1
        )
        raise CampaignError(
            f"{src}: {total:,} cells ({parts}) exceed the cell limit of "
            f"{cell_limit:,}; refused before making any (raise the limit with "
            f"--cell-limit, or cell_limit= in Python)"
        )

    axes: list[tuple[str, tuple]] = []
    for a in (n for n in _AXES if n in kind.axes):
        if a not in made:
            try:
                made[a] = axis_values(a, axes_raw[a])
            except CampaignError as exc:
                raise CampaignError(f"{src}: {exc}") from None
        axes.append((a, made[a]))

    mode, points, grid = "default", (), None
    e0_desc: dict[str, Any] = {"mode": "none", "n": 0}
    if e0 is not None:
        E = fm.system.E
        mode = e0.mode
        points, grid = e0.make()
        e0_desc = {"mode": mode, "n": e0.count, **e0.describe}
        if grid is not None:
            # E is convex and the grid's corners are grid points: the corners decide
            xs, ys = grid
            probe = [(x, y) for x in (xs[0], xs[-1]) for y in (ys[0], ys[-1])]
            for w, v in (("x", xs), ("y", ys)):
                if any(a >= b for a, b in itertools.pairwise(v)):
                    raise CampaignError(
                        f"{src}: axes.e0.grid.{w}: {len(v)} points in "
                        f"[{v[0]!r}, {v[-1]!r}] are not distinct in floating "
                        f"point (each cell once)"
                    )
        else:
            probe = list(points)
            if len(set(points)) != len(points):
                raise CampaignError(f"{src}: axes.e0: duplicate initial errors (each cell once)")
        inside = E.contains(np.array(probe))
        if not np.all(inside):
            j = int(np.argmin(inside))
            raise CampaignError(
                f"{src}: axes.e0: cell e0 = {list(probe[j])} lies outside the "
                f"error set E (half-widths {fm.e_max.tolist()})"
            )

    hm = camp.get("heatmap")
    if hm is not None:
        as_choice(f"{src}: campaign.heatmap", hm, kind.heatmap_fields, error=CampaignError)
    if hm is None and kind.heatmap_fields:
        hm = kind.heatmap_fields[0]

    normalised = {
        "format": STORE_FORMAT,
        "kind": kind_name,
        "robot": robot,
        "options": dict(options),
        "formation_sha256": _sha256(_canonical(tomllib.loads(ftext))),
        "axes": {a: list(v) for a, v in axes},
    }
    spec_hash, e0_sha = _spec_hash(normalised, points)
    normalised["e0"] = {**e0_desc, "sha256": e0_sha}
    return CampaignSpec(
        name,
        src,
        fpath,
        ftext,
        fm,
        kind_name,
        robot,
        seed,
        options,
        tuple(axes),
        mode,
        points,
        grid,
        hm,
        spec_hash,
        normalised,
    )


@dataclass(frozen=True)
class _E0Form:
    """A checked e0 axis before its points exist: the mode, the count, how to make them."""

    mode: str
    count: int
    make: Callable[[], tuple[Sequence[tuple[float, float]], Any]]
    describe: Mapping[str, Any]


def _e0_form(where: str, raw: Any, seed: int) -> _E0Form:
    def point(w: str, v: Any) -> tuple[float, float]:
        if not isinstance(v, list) or len(v) != 2:
            raise CampaignError(f"{w}: expected a point [x, y], got {v!r}")
        return (_num(w, v[0]), _num(w, v[1]))

    if isinstance(raw, list):
        pts = (point(where, raw),)
        return _E0Form("points", 1, lambda: (pts, None), {})
    forms = ("grid", "sample", "points")
    if not isinstance(raw, Mapping) or len(raw) != 1 or next(iter(raw)) not in forms:
        raise CampaignError(
            f"{where}: expected [x, y], {{grid = {{x = [lo, hi, n], y = [lo, hi, "
            f"n]}}}}, {{sample = {{x = [lo, hi], y = [lo, hi], n = ..}}}} or "
            f"{{points = [[x, y], ..]}}, got {raw!r}"
        )
    how, body = next(iter(raw.items()))
    w = f"{where}.{how}"
    if how == "points":
        if not isinstance(body, list) or not body:
            raise CampaignError(f"{w}: expected a non-empty list of points [x, y]")
        pts = tuple(point(f"{w}[{i}]", v) for i, v in enumerate(body))
        return _E0Form("points", len(pts), lambda: (pts, None), {})
    if not isinstance(body, Mapping):
        raise CampaignError(f"{w}: expected a table, got {body!r}")
    keys = {"x", "y"} if how == "grid" else {"x", "y", "n"}
    if set(body) != keys:
        raise CampaignError(f"{w}: expected exactly the keys {sorted(keys)}, got {sorted(body)}")
    if how == "grid":
        xl, xh, nx = _span(f"{w}.x", body["x"], count=True)
        yl, yh, ny = _span(f"{w}.y", body["y"], count=True)

        def grid() -> tuple[Sequence[tuple[float, float]], Any]:
            xs = tuple(float(v) for v in np.linspace(xl, xh, nx))
            ys = tuple(float(v) for v in np.linspace(yl, yh, ny))
            return _GridPoints(xs, ys), (xs, ys)

        return _E0Form("grid", nx * ny, grid, {"x": [xl, xh, nx], "y": [yl, yh, ny]})
    xl, xh, _ = _span(f"{w}.x", body["x"], count=False)
    yl, yh, _ = _span(f"{w}.y", body["y"], count=False)
    n = as_int(f"{w}.n", body["n"], error=CampaignError)
    if n < 1:
        raise CampaignError(f"{w}.n: empty sample: n = {n}")

    def sample() -> tuple[Sequence[tuple[float, float]], Any]:
        pts = np.random.default_rng(seed).uniform([xl, yl], [xh, yh], size=(n, 2))
        return tuple((float(a), float(b)) for a, b in pts), None

    return _E0Form("sample", n, sample, {"x": [xl, xh], "y": [yl, yh], "seed": seed})


def _canonical(obj: Any) -> str:
    return json.dumps(
        obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False, default=str
    )


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _spec_hash(
    normalised: Mapping[str, Any], points: Sequence[tuple[float, float]], *, chunk: int = 4096
) -> tuple[str, str]:
    """The spec hash, and the hash of the e0 list, streamed over the points.

    The spec hash is ``_sha256(_canonical({**normalised, "e0": [list(p) for p in points]}))``,
    exactly as stores of format 1 were named, so existing stores stay valid; but it is fed
    to SHA-256 a chunk of points at a time, so the point list never exists as one string.
    """
    whole, e0 = hashlib.sha256(), hashlib.sha256()
    body = {**normalised, "e0": None}
    whole.update(b"{")
    for i, k in enumerate(sorted(body)):
        whole.update((b"," if i else b"") + json.dumps(k).encode("ascii") + b":")
        if k != "e0":
            whole.update(_canonical(body[k]).encode("utf-8"))
            continue
        for h in (whole, e0):
            h.update(b"[")
        it, sep = iter(points), b""
        while part := [list(p) for p in itertools.islice(it, chunk)]:
            piece = sep + _canonical(part)[1:-1].encode("ascii")
            sep = b","
            for h in (whole, e0):
                h.update(piece)
        for h in (whole, e0):
            h.update(b"]")
    whole.update(b"}")
    return whole.hexdigest(), e0.hexdigest()


# ------------------------------------------------------------------------- one cell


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


# ---------------------------------------------------------------------------- store


def store_file(store: str | Path, spec: CampaignSpec) -> Path:
    """The JSON-lines file of ``spec`` inside the store directory ``store``."""
    return Path(store) / f"campaign-{spec.spec_hash[:16]}.jsonl"


_STATUSES = ("ok", "error", "lost")


@dataclass(frozen=True, eq=False)
class _StoreContents:
    header: dict[str, Any] | None
    final: dict[int, dict[str, Any]]  # the record that counts, per cell
    n_records: int
    duplicates: int
    good_bytes: int  # file length up to the end of the last good line
    torn: bool


def _read_store(path: Path, spec: CampaignSpec) -> _StoreContents:
    if not path.exists():
        return _StoreContents(None, {}, 0, 0, 0, False)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the store ({exc.strerror or exc})") from None
    lines = data.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    header = None
    final: dict[int, dict[str, Any]] = {}
    cells = spec.cells()
    n = dups = 0
    pos = 0
    torn = bool(tail)
    for i, raw in enumerate(lines):
        try:
            rec = json.loads(raw.decode("utf-8"))
            if not isinstance(rec, dict):
                raise ValueError("not an object")
        except (ValueError, UnicodeDecodeError):
            if i == len(lines) - 1 and not tail:
                torn = True  # a last line cut short by a crash (its newline written)
                break
            raise StoreError(
                f"{path}: line {i + 1} is corrupt (not a JSON object); only a "
                f"torn last line can be recovered"
            ) from None
        pos += len(raw) + 1
        if i == 0:
            if rec.get("type") != "header" or rec.get("spec_hash") != spec.spec_hash:
                raise StoreError(
                    f"{path}: not the store of this spec (header spec_hash "
                    f"{str(rec.get('spec_hash'))[:16]}, spec {spec.spec_hash[:16]})"
                )
            header = rec
            continue
        c = rec.get("cell")
        if (
            rec.get("type") != "cell"
            or not isinstance(c, int)
            or not 0 <= c < len(cells)
            or rec.get("status") not in _STATUSES
        ):
            raise StoreError(f"{path}: line {i + 1} is not a cell record of this campaign")
        if rec.get("params") != _jsonable(cells[c].params):
            raise StoreError(
                f"{path}: line {i + 1}: cell {c} has parameters "
                f"{rec.get('params')}, the spec gives {_jsonable(cells[c].params)}"
            )
        n += 1
        old = final.get(c)
        if old is not None and old["status"] == "ok":
            dups += 1  # an ok cell is never re-run: two runs raced
        if old is None or rec["status"] != "lost" or old["status"] == "lost":
            final[c] = rec  # a later record wins, except a lost one over a finished one
    return _StoreContents(header, final, n, dups, pos, torn)


class _Writer:
    """The one writer of a store file: exclusive lock, header, durable appends.

    Opened only once the cluster is connected, so a run that cannot start leaves nothing.
    It creates the directory and the file if missing (modes from the umask), takes an
    exclusive ``flock``, re-reads the file under the lock (a torn last line is cut off, a
    foreign file refused) and writes the header of a new file. :meth:`discard` removes
    what this writer created if no cell record was appended.
    """

    def __init__(self, path: Path, spec: CampaignSpec) -> None:
        import fcntl

        self.path = path
        self.appended = 0
        self.created_dirs = _make_dirs(path.parent, "store")
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
            self.created = True
        except FileExistsError:
            fd = os.open(path, os.O_RDWR)
            self.created = False
        self._fh = os.fdopen(fd, "rb+")  # closed by close()
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            raise StoreError(f"{path}: another campaign run is writing this store") from None
        try:
            contents = _read_store(path, spec)
        except BaseException:
            self.close()
            raise
        if contents.header is None:
            self._fh.truncate(0)
        elif contents.torn:
            self._fh.truncate(contents.good_bytes)
        self._fh.seek(0, os.SEEK_END)
        if contents.header is None:
            import segsets

            self._write(
                {
                    "type": "header",
                    "format": STORE_FORMAT,
                    "spec_hash": spec.spec_hash,
                    "name": spec.name,
                    "spec": spec.normalised,
                    "source": spec.source,
                    "formation_source": str(spec.formation_path),
                    "segsets_version": segsets.__version__,
                    "n_cells": spec.n_cells,
                    "created": time.time(),
                }
            )
        if self.created:
            _fsync_dir(path.parent)

    def append(self, rec: Mapping[str, Any]) -> None:
        self._write(rec)
        self.appended += 1

    def _write(self, rec: Mapping[str, Any]) -> None:
        line = json.dumps(rec, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
        self._fh.write((line + "\n").encode("utf-8"))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def discard(self) -> bool:
        """Remove the file and directories this writer created, if it appended no record."""
        if self.appended or not self.created or self._fh.closed:
            return False
        with contextlib.suppress(OSError):
            os.unlink(self.path)  # still under the lock: no other run can have used it
        self.close()
        for d in reversed(self.created_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()
        return True

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _make_dirs(d: Path, name: str) -> list[Path]:
    """``mkdir -p d`` (modes from the umask); return the directories it created, outermost first."""
    missing = []
    p = d
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    made = []
    for m in reversed(missing):
        try:
            m.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            for x in reversed(made):
                with contextlib.suppress(OSError):
                    x.rmdir()
            raise CampaignError(
                f"{name}: cannot create directory {str(m)!r} ({exc.strerror or exc})"
            ) from None
        made.append(m)
    return made


def check_store_dir(store: str | Path, *, name: str = "store") -> Path:
    """Check that ``store`` can be a store directory, writing nothing; return it as a Path.

    Refused (:class:`CampaignError` naming ``name``): an empty path; a path that exists and
    is not a directory; a path under a regular file; a directory that cannot be created or
    written (probed by creating and removing a temporary entry in it or its nearest
    existing ancestor, which catches ``/proc``, read-only file systems and missing
    permissions alike, even for root). The check is :func:`segsets._io.check_output_folder`,
    the one every output folder of segsets goes through.

    Examples
    --------
    >>> check_store_dir("")
    Traceback (most recent call last):
    ...
    segsets.campaign.CampaignError: store: expected a path, got an empty string
    """
    from segsets._io import check_output_folder

    return check_output_folder(store, option=name, error=CampaignError)


# -------------------------------------------------------------------------- results


@dataclass(frozen=True)
class CampaignSummary:
    """What a campaign found, over the cells finished so far.

    ``share_in_feasible_set`` is over the cells with a result; ``worst_tau_certified`` the
    largest certified τ (and its cell); ``max_ratio`` the largest τ_observed / τ_certified
    over cells with both (> 1 would refute the corrected bound: ``n_bound_violations``).
    """

    n_cells: int
    n_ok: int
    n_error: int
    n_lost: int
    n_left: int
    n_in_feasible_set: int
    share_in_feasible_set: float | None
    n_certified: int
    worst_tau_certified: int | None
    worst_cell: int | None
    max_ratio: float | None
    max_ratio_cell: int | None
    n_bound_violations: int

    def lines(self) -> list[str]:
        """A human summary, one fact per line."""
        share = self.share_in_feasible_set
        pct = "-" if share is None else f"{100 * share:.1f}%"
        lost = f" (of which {self.n_lost} lost)" if self.n_lost else ""
        out = [
            f"cells: {self.n_cells} — {self.n_ok} done, {self.n_error} failed, "
            f"{self.n_left} left{lost}",
            f"in Θ_N: {self.n_in_feasible_set} of {self.n_ok} ({pct}); certified: "
            f"{self.n_certified}",
        ]
        if self.worst_tau_certified is not None:
            out.append(f"worst certified τ: {self.worst_tau_certified} (cell {self.worst_cell})")
        if self.max_ratio is not None:
            out.append(
                f"largest τ_observed / τ_certified: {self.max_ratio:.4g} (cell "
                f"{self.max_ratio_cell}); bound violations: {self.n_bound_violations}"
            )
        return out


def summarize(records: Sequence[Mapping[str, Any]], n_cells: int) -> CampaignSummary:
    """The :class:`CampaignSummary` of the final records of a campaign."""
    ok = [r for r in records if r["status"] == "ok"]
    err = sum(r["status"] == "error" for r in records)
    lost = sum(r["status"] == "lost" for r in records)
    inside = [r for r in ok if r["result"].get("in_feasible_set")]
    cert = [r for r in ok if r["result"].get("tau_certified") is not None]
    worst = max(cert, key=lambda r: r["result"]["tau_certified"], default=None)
    ratios = [
        (r["result"]["tau_observed"] / r["result"]["tau_certified"], r["cell"])
        for r in cert
        if r["result"].get("tau_observed") is not None
    ]
    best = max(ratios, default=None)
    return CampaignSummary(
        n_cells,
        len(ok),
        err,
        lost,
        n_cells - len(ok) - err,
        len(inside),
        len(inside) / len(ok) if ok else None,
        len(cert),
        worst["result"]["tau_certified"] if worst else None,
        worst["cell"] if worst else None,
        best[0] if best else None,
        best[1] if best else None,
        sum(q > 1 for q, _ in ratios),
    )


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """The state of a campaign's store: one final record per finished cell, and a summary.

    Attributes
    ----------
    records : tuple of dict
        The record that counts for each cell with one, by cell index.
    complete : bool
        Every cell has an ``ok`` or ``error`` record.
    new_records, skipped : int
        Records written by this run; cells already finished when it started.
    duplicates : int
        Cells finished more than once in the file (0 unless two runs raced).
    torn_dropped : bool
        A torn last line was found (and cut off, when writing).
    heatmaps : tuple of Path
        The heat-map PNGs written (e0 grid sweeps).
    elapsed : float or None
        Wall time of this run (None for :func:`load_results`).
    """

    spec: CampaignSpec
    store_path: Path
    records: tuple[dict[str, Any], ...]
    summary: CampaignSummary
    complete: bool
    new_records: int = 0
    skipped: int = 0
    duplicates: int = 0
    torn_dropped: bool = False
    heatmaps: tuple[Path, ...] = ()
    elapsed: float | None = None

    def rows(self) -> list[dict[str, Any]]:
        """Flat rows (params, result fields, status, error, worker, duration) for a table.

        ``pandas.DataFrame(result.rows())`` gives one row per finished cell; e0 is split
        into ``e0_x`` and ``e0_y``.
        """
        out = []
        for r in self.records:
            row: dict[str, Any] = {"cell": r["cell"], "status": r["status"]}
            for k, v in r["params"].items():
                if k == "e0":
                    row["e0_x"], row["e0_y"] = v
                else:
                    row[k] = v
            row.update(r["result"] or {})
            row["error"] = (
                None if r["error"] is None else f"{r['error']['type']}: {r['error']['message']}"
            )
            row.update(worker=r["worker"], duration=r["duration"])
            out.append(row)
        return out


def _result(spec: CampaignSpec, path: Path, contents: _StoreContents, **kw: Any) -> CampaignResult:
    recs = tuple(contents.final[c] for c in sorted(contents.final))
    summ = summarize(recs, spec.n_cells)
    complete = summ.n_ok + summ.n_error == spec.n_cells
    return CampaignResult(
        spec,
        path,
        recs,
        summ,
        complete,
        duplicates=contents.duplicates,
        torn_dropped=contents.torn,
        **kw,
    )


def _as_spec(
    spec_or_path: CampaignSpec | str | Path | Mapping[str, Any],
    *,
    cell_limit: int | None = MAX_CELLS,
) -> CampaignSpec:
    if isinstance(spec_or_path, CampaignSpec):
        return spec_or_path
    if isinstance(spec_or_path, Mapping):
        return parse_spec(spec_or_path, cell_limit=cell_limit)
    return load_spec(spec_or_path, cell_limit=cell_limit)


def load_results(
    store: str | Path,
    spec: CampaignSpec | str | Path | Mapping[str, Any],
    *,
    cell_limit: int | None = MAX_CELLS,
) -> CampaignResult:
    """The results of ``spec`` in the store directory ``store`` (read-only; no cluster).

    ``cell_limit`` applies to a spec given as a path or dict (see :func:`load_spec`).

    Raises
    ------
    StoreError
        The store has no file for this spec, or the file is corrupt.
    """
    sp = _as_spec(spec, cell_limit=cell_limit)
    path = store_file(store, sp)
    if not path.exists():
        have = (
            sorted(p.name for p in Path(store).glob("campaign-*.jsonl"))
            if Path(store).is_dir()
            else []
        )
        raise StoreError(
            f"{store}: no results for this spec (expected {path.name}; the store "
            f"has {have or 'none'})"
        )
    return _result(sp, path, _read_store(path, sp))


# --------------------------------------------------------------------------- running


class ClusterError(CampaignError):
    """The cluster cannot be used: a malformed scheduler address, or none reachable there.

    Bad input (exit status 2): nothing has run and nothing is written. ``detail`` is the
    message without the argument's name, for the CLI to name its own option.
    """

    def __init__(self, detail: str, *, name: str = "client") -> None:
        super().__init__(f"{name}: {detail}")
        self.detail = detail


class _ClusterLostError(Exception):
    """Raised inside :func:`_stream` when the cluster went away mid-run."""


@contextlib.contextmanager
def _connect(client: Any, workers: int | None, timeout: float) -> Iterator[Any]:
    """A ``distributed.Client``: the caller's, one to an address, or a new local cluster."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a dependency
        raise CampaignError(
            "campaigns need dask.distributed: pip install 'dask[distributed]'"
        ) from exc
    if client is not None and not isinstance(client, str):
        yield client
        return
    if isinstance(client, str):
        _check_address(client)
        try:
            cl = Client(client, timeout=f"{timeout}s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"cannot connect to the scheduler {client!r} ({exc})") from None
        except (ValueError, TypeError) as exc:
            raise ClusterError(
                f"not a scheduler address: {client!r} ({exc}); expected tcp://HOST:PORT"
            ) from None
        try:
            yield cl
        finally:
            with contextlib.suppress(Exception):
                cl.close()
        return
    try:
        cluster = _local_cluster(workers)
    except (OSError, TimeoutError, RuntimeError) as exc:
        raise ClusterError(f"cannot start a local cluster ({type(exc).__name__}: {exc})") from None
    try:
        cl = Client(cluster)
        try:
            yield cl
        finally:
            with contextlib.suppress(Exception):
                cl.close()
    finally:
        with contextlib.suppress(Exception):
            cluster.close()


def _check_address(address: str) -> None:
    """Refuse a malformed scheduler address without making a ``Client``.

    (A ``Client`` that fails in its constructor can leave distributed's shared event loop
    unusable for the next one in the same process, so a typo is caught here.)
    """
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, loc = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise ClusterError(
            f"not a scheduler address: {address!r} ({exc}); expected tcp://HOST:PORT"
        ) from None


def _local_cluster(workers: int | None) -> Any:
    """``LocalCluster(n_workers=cores, threads_per_worker=1, processes=True)`` on loopback."""
    import logging

    from distributed import LocalCluster

    n = workers if workers is not None else (os.cpu_count() or 1)
    return LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )


def _lost_record(cell: Cell, exc: BaseException) -> dict[str, Any]:
    return {
        "type": "cell",
        "cell": cell.index,
        "status": "lost",
        "params": _jsonable(cell.params),
        "result": None,
        "error": {
            "type": type(exc).__name__,
            "message": str(exc).splitlines()[0] if str(exc) else "",
        },
        "duration": None,
        "worker": None,
        "host": None,
        "pid": None,
        "finished": time.time(),
    }


def _check_not_locked(path: Path) -> None:
    """Refuse early, before any cluster, when another run holds the store's lock."""
    import fcntl

    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        return
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the store ({exc.strerror or exc})") from None
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise StoreError(f"{path}: another campaign run is writing this store") from None
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def run_campaign(
    spec_or_path: CampaignSpec | str | Path | Mapping[str, Any],
    store: str | Path,
    *,
    client: Any = None,
    workers: int | None = None,
    progress: bool = True,
    max_cells: int | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    retry_errors: bool = False,
    heatmap: bool = True,
    cell_limit: int | None = MAX_CELLS,
    connect_timeout: float | None = None,
) -> CampaignResult:
    """Run (or resume) a campaign on Dask, streaming each finished cell to ``store``.

    Parameters
    ----------
    spec_or_path : CampaignSpec, path or dict
        The spec; a path is read with :func:`load_spec` (the spec is fully validated before
        anything starts).
    store : path
        The store directory (checked first, created when the cluster is up); the spec's
        file is :func:`store_file`.
    client : distributed.Client, str or None, keyword-only
        A client to use as is, a scheduler address (``"tcp://host:8786"``), or None for a
        new local cluster (``workers`` processes, one thread each, on 127.0.0.1), closed at
        the end.
    workers : int, keyword-only
        Workers of the local cluster (default: the number of cores); only with
        ``client=None``.
    progress : bool, keyword-only
        Report progress on stderr (:func:`segsets._progress.progress`: a bar on a terminal,
        plain periodic lines otherwise): cells done, failed, left.
    max_cells : int, keyword-only
        Run at most this many of the remaining cells, then return (``complete=False``).
    on_record : callable, keyword-only
        Called with each record after it is durably written; an exception from it (e.g.
        KeyboardInterrupt) stops the campaign, cancelling the tasks in flight.
    retry_errors : bool, keyword-only
        Re-run cells recorded as ``error`` (by default they count as finished).
    heatmap : bool, keyword-only
        Write heat maps for an e0 grid (:func:`write_heatmaps`) next to the store file.
    cell_limit : int or None, keyword-only
        For a spec given as a path or dict: refuse more cells than this (default
        :data:`MAX_CELLS`; ``None``: no limit). A :class:`CampaignSpec` was checked when made.
    connect_timeout : float, keyword-only
        Seconds to wait for a scheduler given by address (default :data:`CONNECT_TIMEOUT`).

    Returns
    -------
    CampaignResult
        Everything in the store for this spec after the run.

    Raises
    ------
    CampaignError
        A bad spec or argument, an unusable store directory (before any task starts), or
        an unreachable scheduler (:class:`ClusterError`). Nothing is written.
    StoreError
        The store is corrupt, or another run is writing it.
    segsets.errors.RunFailedError
        The run started and then failed (the scheduler was lost, the store could not be
        written). Every record written so far is kept; running again resumes.

    Notes
    -----
    The local cluster starts worker *processes* (spawned), so a script that calls this at
    import time needs the usual ``if __name__ == "__main__":`` guard. Workers of a cluster
    given by address must have the same segsets installed. Cells run in a worker-local
    cache of formations and desired sets, keyed on their inputs (a cache never changes an
    answer). A cell kind defined in a notebook is shipped to the workers by value.

    The store directory and file are created only once the cluster is connected; a run
    that appends no record (it could not connect, it was interrupted at once) removes the
    file and the directories it created.
    """
    from segsets._progress import progress as _progress

    t0 = time.perf_counter()
    spec = _as_spec(spec_or_path, cell_limit=cell_limit)
    if workers is not None:
        as_int("workers", workers, low=1, error=CampaignError)
        if client is not None:
            raise CampaignError(
                "workers: only for the local cluster; the given client or "
                "scheduler has its own workers"
            )
    if max_cells is not None:
        as_int("max_cells", max_cells, low=0, error=CampaignError)
    timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, (int, float))
        or not math.isfinite(timeout)
        or timeout <= 0
    ):
        raise CampaignError(f"connect_timeout: expected seconds > 0, got {connect_timeout!r}")
    check_store_dir(store)
    path = store_file(store, spec)
    contents = _read_store(path, spec)
    _check_not_locked(path)
    finished = {
        c
        for c, r in contents.final.items()
        if r["status"] == "ok" or (r["status"] == "error" and not retry_errors)
    }
    n_left = spec.n_cells - len(finished)
    n_todo = n_left if max_cells is None else min(n_left, max_cells)
    todo = itertools.islice((c for c in spec.cells() if c.index not in finished), n_todo)
    counts = {
        "ok": sum(r["status"] == "ok" for r in contents.final.values()),
        "error": sum(r["status"] == "error" and c in finished for c, r in contents.final.items()),
    }
    writer: _Writer | None = None
    rep = None
    failed = True
    try:
        if n_todo:
            with _connect(client, workers, float(timeout)) as cl:
                writer = _Writer(path, spec)
                rep = _progress(total=spec.n_cells, desc=spec.name, unit="cell", enabled=progress)
                rep.set(len(finished), failed=counts["error"], left=n_left)
                with contextlib.closing(_stream(cl, spec, todo)) as records:
                    while True:
                        try:
                            rec = next(records)
                        except StopIteration:
                            break
                        except SegsetsError:
                            raise
                        except Exception as exc:  # the cluster broke: the input was fine
                            raise _run_failed(
                                spec, path, writer.appended, exc, "lost the cluster"
                            ) from exc
                        try:
                            writer.append(rec)
                        except OSError as exc:
                            raise _run_failed(
                                spec, path, writer.appended, exc, "cannot write the store"
                            ) from exc
                        if rec["status"] in counts:
                            counts[rec["status"]] += 1
                        rep.set(
                            counts["ok"] + counts["error"],
                            failed=counts["error"],
                            left=spec.n_cells - counts["ok"] - counts["error"],
                        )
                        if on_record is not None:
                            on_record(rec)
        failed = False
    finally:
        if rep is not None:
            rep.close()
        if writer is not None:
            if failed:
                writer.discard()
            writer.close()
    res = _result(
        spec,
        path,
        _read_store(path, spec),
        new_records=writer.appended if writer else 0,
        skipped=len(finished),
        elapsed=time.perf_counter() - t0,
    )
    if heatmap and spec.e0_grid is not None and spec.heatmap is not None and res.records:
        from dataclasses import replace

        res = replace(res, heatmaps=write_heatmaps(res))
    return res


def _run_failed(
    spec: CampaignSpec, path: Path, appended: int, exc: BaseException, what: str
) -> Exception:
    """The :class:`~segsets.errors.RunFailedError` of a run that broke after it started."""
    from segsets.errors import RunFailedError

    cause = exc.__cause__ if isinstance(exc, _ClusterLostError) and exc.__cause__ else exc
    msg = str(cause).splitlines()[0] if str(cause) else ""
    kept = (
        f"the {appended} cell(s) finished by this run are kept in {path}"
        if appended
        else f"no cell finished in this run; the store {path} is as it was"
    )
    return RunFailedError(
        f"campaign {spec.name!r} failed after it started: {what} "
        f"({type(cause).__name__}: {msg}); {kept}; run it again to resume"
    )


def _stream(client: Any, spec: CampaignSpec, todo: Iterator[Cell]) -> Iterator[dict[str, Any]]:
    """Submit ``todo`` with a bounded window and yield each record as its task finishes.

    A task that ends in error (its worker died beyond ``allowed-failures``) gives a
    ``lost`` record; a task *cancelled* (the client lost its scheduler) stops the stream
    with :class:`_ClusterLostError`: its cell is not lost, the cluster is.
    """
    from distributed import as_completed

    run, ctx = _KINDS[spec.kind].run, spec.context
    threads = sum(client.nthreads().values()) or 2
    window = max(4, 4 * threads)
    pending = iter(todo)
    cell_of: dict[Any, Cell] = {}
    # keys unique to this run: a key cancelled by an interrupted run may still be known to
    # the scheduler, and a resubmitted future with that key would inherit the cancellation
    run_id = os.urandom(4).hex()

    def submit() -> Any:
        c = next(pending, None)
        if c is None:
            return None
        f = client.submit(
            _execute,
            run,
            ctx,
            c.index,
            dict(c.params),
            retries=2,
            pure=True,
            key=f"segsets-cell-{spec.spec_hash[:12]}-{c.index}-{run_id}",
        )
        cell_of[f] = c
        return f

    first = [f for f in (submit() for _ in range(window)) if f is not None]
    ac = as_completed(first)
    try:
        for fut in ac:
            c = cell_of.pop(fut)
            if fut.status == "finished":
                rec = fut.result()
            elif fut.status == "cancelled":
                try:
                    fut.result()
                    raise _ClusterLostError(f"the task of cell {c.index} was cancelled")
                except _ClusterLostError:
                    raise
                except BaseException as exc:
                    raise _ClusterLostError(str(exc)) from exc
            else:  # the task could not finish (worker deaths beyond allowed-failures, ...)
                try:
                    exc: BaseException = fut.exception()
                except BaseException as e:
                    exc = e
                rec = _lost_record(c, exc)
            fut.release()
            nxt = submit()
            if nxt is not None:
                ac.add(nxt)
            yield rec
    finally:
        if cell_of:
            with contextlib.suppress(Exception):
                client.cancel(list(cell_of))


# --------------------------------------------------------------------------- heat map


#: Colour-bar labels of the heat map's fields (with units).
_FIELD_LABELS = {
    "tau_certified": "τ certified [steps] (the smaller certified bound)",
    "tau_ladder": "τ, ladder bound [steps]",
    "tau_theorem1": "τ, corrected Theorem 1 [steps]",
    "tau_observed": "τ observed [steps]",
}

_SHORT = {"rho": "ρ", "lam": "λ", "horizon": "N", "q_scale": "Q×", "r_scale": "R×"}


def heatmap_figure(
    result: CampaignResult, slice_index: int = 0, *, field: str | None = None
) -> Any:
    """A heat map of ``field`` over the e0 grid of one slice (a :class:`matplotlib.figure.Figure`).

    Cells outside Θ_N are grey; cells in Θ_N without a value (not certified) are hatched
    dark grey; failed or lost cells red; cells not yet run white. A logarithmic colour
    scale is used when the values span more than a factor of 20.
    """
    from matplotlib.colors import ListedColormap, LogNorm, Normalize
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    spec = result.spec
    if spec.e0_grid is None:
        raise CampaignError("heatmap: the campaign does not sweep e0 on a grid")
    fld = field or spec.heatmap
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
        fig.colorbar(mesh, ax=ax, label=_FIELD_LABELS.get(fld, fld))
    ax.set_xlabel("initial error e_x[0] [m]")
    ax.set_ylabel("initial error e_y[0] [m]")
    ax.set_aspect("equal" if 0.2 < np.ptp(ye) / np.ptp(xe) < 5 else "auto")
    other = ", ".join(
        f"{_SHORT.get(k, k)} = {v:g}" for k, v in spec.slice_params(slice_index).items()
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


def write_heatmaps(result: CampaignResult) -> tuple[Path, ...]:
    """Write one heat-map PNG per slice next to the store file; return their paths.

    At most :data:`MAX_HEATMAPS` (the first slices); :func:`heatmap_figure` draws any
    other. Each PNG is written to a temporary name and renamed; its mode follows the umask.
    """
    spec = result.spec
    base = result.store_path.with_suffix("")
    out = []
    for s in range(min(spec.n_slices, MAX_HEATMAPS)):
        p = Path(f"{base}.heatmap.png" if spec.n_slices == 1 else f"{base}.heatmap-{s}.png")
        fig = heatmap_figure(result, s)
        tmp = p.with_suffix(".tmp.png")
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, p)
        out.append(p)
    return tuple(out)
