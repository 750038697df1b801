"""What a campaign's store holds, read back: records, a summary, heat maps.

:func:`load_results` reads a store without a cluster; :class:`CampaignResult` carries the
final record of each finished cell and its :class:`CampaignSummary`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from segsets._io import atomic_write
from segsets.campaign.axes import CampaignError
from segsets.campaign.spec import MAX_CELLS, CampaignSpec, load_spec, parse_spec
from segsets.campaign.store import StoreError, _read_store, _StoreContents, store_file

__all__ = [
    "MAX_HEATMAPS",
    "CampaignResult",
    "CampaignSummary",
    "heatmap_figure",
    "load_results",
    "summarize",
    "write_heatmaps",
]

#: Heat maps written per campaign (one per slice of the non-e0 axes, the first ones).
MAX_HEATMAPS = 64


@dataclass(frozen=True)
class CampaignSummary:
    """What a campaign found, over the cells finished so far.

    Attributes
    ----------
    n_cells : int
        Cells of the campaign.
    n_ok, n_error, n_lost, n_left : int
        Cells finished with a result, failed for their own reasons, lost with their
        worker, and not finished (lost ones included).
    n_in_feasible_set : int
        Cells with a result whose e0 lies in Θ_N.
    share_in_feasible_set : float or None
        ``n_in_feasible_set / n_ok`` (None without results).
    n_certified : int
        Cells with a certified τ.
    worst_tau_certified, worst_cell : int or None
        The largest certified τ, and its cell.
    max_ratio, max_ratio_cell : float, int or None
        The largest τ_observed / τ_certified over cells with both, and its cell.
    n_bound_violations : int
        Cells with τ_observed > τ_certified (any would refute the corrected bound).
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
    spec : CampaignSpec
        The campaign.
    store_path : Path
        Its store file.
    records : tuple of dict
        The record that counts for each cell with one, by cell index.
    summary : CampaignSummary
        What the campaign found over the cells finished so far (cell counts, the share in
        Θ_N, the worst certified τ and the largest τ_observed / τ_certified).
    complete : bool
        Every cell has an ``ok`` or ``error`` record.
    new_records, skipped : int
        Records written by this run; cells already finished when it started.
    duplicates : int
        Cells finished more than once in the file (0 unless two runs raced).
    torn_dropped : bool
        A torn last line was found (and cut off, when writing).
    torn_repaired : int
        Bytes of a torn last line this run cut off before appending (0: none). Its cell
        had no record and is run again.
    version_changes : tuple of str
        How the versions of this run differ from those that started the store (a resume
        under other library versions needs ``force``; see :func:`run_campaign`).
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
    torn_repaired: int = 0
    version_changes: tuple[str, ...] = ()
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
        torn_dropped=contents.torn or bool(kw.get("torn_repaired")),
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

    Parameters
    ----------
    store : path
        The store directory.
    spec : CampaignSpec, path or dict
        The campaign (a path is read with :func:`load_spec`).
    cell_limit : int or None, keyword-only
        Applies to a spec given as a path or dict (see :func:`load_spec`).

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


# --------------------------------------------------------------------------- heat map


def heatmap_figure(
    result: CampaignResult, *, slice_index: int = 0, field: str | None = None
) -> Any:
    """A heat map of ``field`` over the e0 grid of one slice (a :class:`matplotlib.figure.Figure`).

    Drawn by :func:`segsets.plot.campaign_heatmap` (the module that imports matplotlib).

    Parameters
    ----------
    result : CampaignResult
        A campaign over an e0 grid (:func:`run_campaign`, :func:`load_results`).
    slice_index : int, keyword-only
        Which combination of the non-e0 axes (:meth:`CampaignSpec.slice_params`); default 0,
        the first (the only one when the campaign sweeps e0 alone).
    field : str, keyword-only
        The result field drawn (default: the spec's ``heatmap``).

    Raises
    ------
    CampaignError
        The campaign does not sweep e0 on a grid.
    """
    if result.spec.e0_grid is None:
        raise CampaignError("heatmap: the campaign does not sweep e0 on a grid")
    from segsets.plot import campaign_heatmap

    return campaign_heatmap(result, slice_index=slice_index, field=field)


def _save_png(fig: Any, fh: IO[bytes]) -> None:
    fig.savefig(fh, format="png", dpi=120)


def write_heatmaps(result: CampaignResult) -> tuple[Path, ...]:
    """Write one heat-map PNG per slice next to the store file; return their paths.

    At most :data:`MAX_HEATMAPS` (the first slices); :func:`heatmap_figure` draws any
    other. Each PNG is written by :func:`segsets._io.atomic_write` (a unique temporary
    file, fsync'd, renamed; its mode follows the umask).
    """
    spec = result.spec
    base = result.store_path.with_suffix("")
    out = []
    for s in range(min(spec.n_slices, MAX_HEATMAPS)):
        p = Path(f"{base}.heatmap.png" if spec.n_slices == 1 else f"{base}.heatmap-{s}.png")
        atomic_write(p, functools.partial(_save_png, heatmap_figure(result, slice_index=s)))
        out.append(p)
    return tuple(out)
