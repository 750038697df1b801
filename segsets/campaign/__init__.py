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
the normalised spec, the formation's hash and source, segsets version, the versions of
numpy, scipy, cvxpy, clarabel and dask, and the git commit segsets runs from or null),
then one record per finished cell. The header's ``spec.e0`` describes the points (mode,
count, the grid or sample parameters, the SHA-256 of the point list); stores written
before it listed every point there — the hash, the file name and the records are the
same, so such stores are read and resumed as they are. Then the records::

    {"type": "cell", "cell": 17, "status": "ok" | "error" | "lost",
     "params": {"robot": 1, "e0": [..], "q_scale": .., ...}, "result": {..} | null,
     "error": null | {"type": "InfeasibleError", "message": "..."},
     "duration": 0.21, "worker": "tcp://127.0.0.1:40211", "host": "..", "pid": ..,
     "finished": 1767225600.0}

``duration`` is the cell's own time, measured inside the task. Each record is written
with one ``write``, then ``flush`` and ``fsync``, by the client only (one writer, held by
an exclusive ``flock``), so a crash can tear at most the last line; on resume a torn last
line (no newline, or not JSON) is cut off and its cell recomputed, and the run says so
(``CampaignResult.torn_repaired``; a ``repaired:`` line at the CLI, ``torn_repaired_bytes``
in ``--json``). Which cells a run computes is decided from the store as read *under* the
lock, so cells another run finished meanwhile are not run twice. A line torn anywhere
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
``jq`` or ``pandas.read_json(lines=True)``. For analysis, ``segsets campaign export``
(:mod:`segsets.campaign.export`) writes a store as a tidy Parquet table or as an xarray
Dataset (netCDF) with one dimension per axis.

Versions: a resume under other versions of numpy, scipy, cvxpy, clarabel or dask than the
header's is refused (:class:`StoreError`, exit status 2) unless ``force=True``
(``--force``): a solver's version can change a cell's answer, and a store that mixed them
would hold results no single run gives. Forced, and for another segsets version or git
commit (which change with every commit during development), it warns
(:class:`StoreVersionWarning`; one line at the CLI) and the result lists the changes.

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
* A scheduler given by address (or a client given as is) with no worker: the run waits
  (``wait_for_workers``) up to ``worker_timeout`` seconds (``--worker-timeout``, default
  :data:`WORKER_TIMEOUT`), saying so, then fails as a :class:`ClusterError` (exit status 2,
  nothing written). The submission window (4 tasks per thread) follows the cluster's
  thread count, re-read every few seconds, as workers come and go.
* Ctrl-C: the local cluster's workers ignore SIGINT, so only the client sees it; it
  cancels the tasks in flight, silences distributed's teardown logs, and the CLI prints
  one line (exit status 130).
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

Modules
-------
The package re-exports every public name; the parts are, bottom up:
:mod:`~segsets.campaign.axes` (the scalar axes of the spec language),
:mod:`~segsets.campaign.cells` (cell kinds, cells, running one),
:mod:`~segsets.campaign.spec` (the TOML spec and its validation),
:mod:`~segsets.campaign.store` (the JSON-lines store),
:mod:`~segsets.campaign.results` (reading a store back: summary, heat maps),
:mod:`~segsets.campaign.runner` (Dask) and :mod:`~segsets.campaign.export` (Parquet and
netCDF for analysis; imported on demand, not re-exported). The heat map is drawn by
:func:`segsets.plot.campaign_heatmap`.
"""

from __future__ import annotations

from segsets.campaign.axes import Axis, CampaignError, axis_values, register_axis
from segsets.campaign.cells import (
    Cell,
    CellContext,
    CellKind,
    cell_kinds,
    certify_cell,
    nominal_cell,
    register_cell_kind,
    run_cell,
)
from segsets.campaign.results import (
    MAX_HEATMAPS,
    CampaignResult,
    CampaignSummary,
    heatmap_figure,
    load_results,
    summarize,
    write_heatmaps,
)
from segsets.campaign.runner import (
    CONNECT_TIMEOUT,
    WORKER_TIMEOUT,
    ClusterError,
    StoreVersionWarning,
    run_campaign,
)
from segsets.campaign.spec import MAX_CELLS, STORE_FORMAT, CampaignSpec, load_spec, parse_spec
from segsets.campaign.store import StoreError, check_store_dir, store_file

__all__ = [
    "CONNECT_TIMEOUT",
    "MAX_CELLS",
    "MAX_HEATMAPS",
    "STORE_FORMAT",
    "WORKER_TIMEOUT",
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
    "StoreVersionWarning",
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
    "summarize",
    "write_heatmaps",
]
