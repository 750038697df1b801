"""Campaign results for analysis: a tidy Parquet table, or an xarray Dataset in netCDF.

``segsets campaign export STORE --format parquet|netcdf --out FILE`` (and
:func:`export_store`) read a store *file* on its own — its header describes every axis
(the scalar axes' values, and the e0 grid, sample or point count), so neither the spec nor
the formation is needed — and write:

* **parquet** (pyarrow): one row per finished cell, with the columns ``cell``, ``status``,
  one column per scalar axis, ``e0_x``, ``e0_y``, one column per result field, ``error``,
  ``worker``, ``duration``. Numbers, booleans and strings keep their types (``None`` is
  null); a nested field (a dict such as ``tau_bounds``, a list such as ``e_final``) is its
  JSON text. The store's header is the schema metadata ``segsets`` (JSON).
* **netcdf** (xarray): a Dataset with one dimension per campaign axis, in the campaign's
  order (outermost first) — the scalar axes with their values as coordinates, then
  ``e0_x`` and ``e0_y`` for an e0 grid, or one dimension ``e0`` (the point's index, with
  ``e0_x``/``e0_y`` as coordinates along it) for points or a sample. Every cell has its
  place, run or not: ``status`` is ``""`` for a cell not yet run, and a missing number is
  NaN. Numeric and boolean result fields are float64 variables (booleans 1.0/0.0, marked
  ``segsets_dtype = "bool"``); strings and nested fields (as JSON) are string variables.
  ``cell`` holds each position's campaign index. The header is in the attributes.

The netCDF engine is scipy's netCDF-3 writer (``engine="scipy"``, 64-bit offset format):
scipy is already a dependency of segsets, whereas the netCDF-4 engines need the netCDF4
or h5netcdf packages (and HDF5). netCDF-3 has no 64-bit integers and no native strings;
xarray writes integer coordinates as int32 (the campaign's integers are horizons) and
strings as UTF-8 character arrays, and reads both back as they were.

Every axis value of every record is checked against the place its cell index gives it
(:class:`~segsets.campaign.StoreError` otherwise), so the Dataset cannot put a result at
the wrong coordinates. pyarrow and xarray are imported only here, only when asked for;
missing, they give one line naming the extra ``segsets[analysis]``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from segsets._io import atomic_write, check_output_file
from segsets._validate import as_choice
from segsets.campaign.axes import CampaignError
from segsets.campaign.store import StoreError, _StoreContents, read_store_file

__all__ = ["EXPORT_FORMATS", "export_store", "find_store_file", "store_dataset", "store_table"]

#: The formats of :func:`export_store`.
EXPORT_FORMATS = ("parquet", "netcdf")


def _need(module: str, what: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise CampaignError(
            f"{what} needs {module.split('.')[0]}: pip install 'segsets[analysis]'"
        ) from None


def find_store_file(store: str | Path) -> Path:
    """The store file named by ``store``: the file itself, or the one campaign in a folder.

    Raises
    ------
    StoreError
        Nothing there, no ``campaign-*.jsonl`` in the folder, or several (name one).
    """
    p = Path(store)
    if p.is_file():
        return p
    if not p.is_dir():
        raise StoreError(f"{p}: no store file or folder there")
    found = sorted(p.glob("campaign-*.jsonl"))
    if not found:
        raise StoreError(f"{p}: no campaign store file (campaign-*.jsonl) in this folder")
    if len(found) > 1:
        names = ", ".join(f.name for f in found)
        raise StoreError(f"{p}: {len(found)} campaigns here ({names}); name the file")
    return found[0]


@dataclass(frozen=True)
class _Layout:
    """Where each cell index sits: the scalar axes and the e0 axis, from the header."""

    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    e0_mode: str
    n_e0: int
    grid: tuple[tuple[float, ...], tuple[float, ...]] | None
    sample: tuple[tuple[float, float], ...] | None

    @property
    def n_cells(self) -> int:
        return math.prod(len(v) for _, v in self.axes) * self.n_e0

    def place(self, cell: int) -> tuple[tuple[int, ...], int]:
        """(the index along each scalar axis, the e0 point's index) of a cell."""
        s, j = divmod(cell, self.n_e0)
        digits = []
        for _, vals in reversed(self.axes):
            s, k = divmod(s, len(vals))
            digits.append(k)
        return tuple(reversed(digits)), j

    def point(self, j: int) -> tuple[float, float] | None:
        if self.grid is not None:
            ix, iy = divmod(j, len(self.grid[1]))
            return (self.grid[0][ix], self.grid[1][iy])
        if self.sample is not None:
            return self.sample[j]
        return None


def _layout(path: Path, header: Mapping[str, Any]) -> _Layout:
    spec = header.get("spec")
    if not isinstance(spec, Mapping) or not isinstance(spec.get("axes"), Mapping):
        raise StoreError(f"{path}: the header describes no axes")
    axes = tuple((str(k), tuple(v)) for k, v in spec["axes"].items())
    e0 = spec.get("e0")
    grid = sample = None
    if isinstance(e0, list):  # stores written before the header described e0: every point
        mode, n_e0 = "points", len(e0)
        sample = tuple((float(a), float(b)) for a, b in e0)
    elif isinstance(e0, Mapping):
        mode, n_e0 = str(e0.get("mode")), int(e0.get("n", 0))
        if mode == "grid":
            (xl, xh, nx), (yl, yh, ny) = e0["x"], e0["y"]
            grid = (
                tuple(float(v) for v in np.linspace(xl, xh, nx)),
                tuple(float(v) for v in np.linspace(yl, yh, ny)),
            )
        elif mode == "sample":
            (xl, xh), (yl, yh) = e0["x"], e0["y"]
            pts = np.random.default_rng(e0["seed"]).uniform([xl, yl], [xh, yh], size=(n_e0, 2))
            sample = tuple((float(a), float(b)) for a, b in pts)  # as the spec makes them
        elif mode == "none":
            n_e0 = 1
    else:
        raise StoreError(f"{path}: the header does not describe e0")
    lay = _Layout(axes, mode, n_e0, grid, sample)
    if lay.n_cells != header.get("n_cells"):
        raise StoreError(
            f"{path}: the header's axes make {lay.n_cells} cells, its n_cells is "
            f"{header.get('n_cells')}"
        )
    return lay


def _checked(path: Path, lay: _Layout, rec: Mapping[str, Any]) -> tuple[tuple[int, ...], int]:
    """The place of a record's cell, after checking its parameters are that place's."""
    c = rec["cell"]
    ks, j = lay.place(c)
    p = rec.get("params") or {}
    for (name, vals), k in zip(lay.axes, ks, strict=True):
        if p.get(name) != vals[k]:
            raise StoreError(
                f"{path}: cell {c} has {name} = {p.get(name)!r}; its index gives {vals[k]!r}"
            )
    want = lay.point(j)
    if want is not None and p.get("e0") is not None and tuple(p["e0"]) != want:
        raise StoreError(f"{path}: cell {c} has e0 = {p['e0']}; its index gives {list(want)}")
    return ks, j


def _flat(v: Any) -> Any:
    """A table value: a scalar as is, a nested value as its JSON text."""
    if isinstance(v, (dict, list)):
        return json.dumps(v, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return v


def _text(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v, ensure_ascii=False)


def _open(store: str | Path) -> tuple[Path, _StoreContents, _Layout]:
    """The store file, what it holds, and where each cell sits."""
    path = find_store_file(store)
    contents = read_store_file(path)
    assert contents.header is not None  # read_store_file refuses a file without one
    return path, contents, _layout(path, contents.header)


def _record_columns(r: Mapping[str, Any]) -> dict[str, Any]:
    """A record's result fields (nested ones as JSON) and its status, error, worker, time."""
    err = r.get("error")
    return {
        **{k: _flat(v) for k, v in (r.get("result") or {}).items()},
        "status": r["status"],
        "error": None if err is None else f"{err['type']}: {err['message']}",
        "worker": r.get("worker"),
        "duration": r.get("duration"),
    }


def _rows(path: Path, lay: _Layout, records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for r in records:
        _checked(path, lay, r)
        e0 = r["params"].get("e0") or [None, None]
        row: dict[str, Any] = {"cell": r["cell"], "status": r["status"]}
        row.update({name: r["params"].get(name) for name, _ in lay.axes})
        row["e0_x"], row["e0_y"] = e0
        row.update(_record_columns(r))
        rows.append(row)
    return rows


def store_table(store: str | Path) -> Any:
    """The store's finished cells as a tidy :class:`pyarrow.Table` (see the module docstring)."""
    pa = _need("pyarrow", "--format parquet")
    path, contents, lay = _open(store)
    rows = _rows(path, lay, [contents.final[c] for c in sorted(contents.final)])
    names: dict[str, None] = {}
    for row in rows:
        names.update(dict.fromkeys(row))
    cols = {}
    for n in names:
        vals = [row.get(n) for row in rows]
        if all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals if v is not None
        ):
            if any(isinstance(v, float) for v in vals):  # one numeric type per column
                vals = [None if v is None else float(v) for v in vals]
        try:
            cols[n] = pa.array(vals, pa.string() if n in _TEXT else None)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):  # mixed types: as text
            cols[n] = pa.array([None if v is None else _text(v) for v in vals], pa.string())
    meta = {"segsets": json.dumps(contents.header, ensure_ascii=False)}
    return pa.table(cols, metadata=meta) if cols else pa.table({"cell": pa.array([], pa.int64())})


#: Record fields that are text even when every value is null.
_TEXT = ("status", "error", "worker")


def _kind(name: str, vals: Sequence[Any]) -> str:
    present = [v for v in vals if v is not None]
    if name in _TEXT:
        return "string"
    if present and all(isinstance(v, bool) for v in present):
        return "bool"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "number"
    return "string"


def store_dataset(store: str | Path) -> Any:
    """The store as an :class:`xarray.Dataset`, one dimension per axis (module docstring)."""
    xr = _need("xarray", "--format netcdf")
    path, contents, lay = _open(store)
    e0_dims: tuple[str, ...] = ("e0_x", "e0_y") if lay.grid is not None else ("e0",)
    dims = tuple(n for n, _ in lay.axes) + e0_dims
    shape = tuple(len(v) for _, v in lay.axes) + (
        (len(lay.grid[0]), len(lay.grid[1])) if lay.grid is not None else (lay.n_e0,)
    )

    def where(cell: int) -> tuple[int, ...]:
        ks, j = lay.place(cell)
        return ks + (divmod(j, len(lay.grid[1])) if lay.grid is not None else (j,))

    records = [contents.final[c] for c in sorted(contents.final)]
    fields: dict[str, list[tuple[tuple[int, ...], Any]]] = {}
    e0_seen: dict[int, tuple[float, float]] = {}
    for r in records:
        _checked(path, lay, r)
        at = where(r["cell"])
        if r["params"].get("e0") is not None:
            e0_seen[lay.place(r["cell"])[1]] = tuple(r["params"]["e0"])
        for k, v in _record_columns(r).items():
            fields.setdefault(k, []).append((at, v))
    fields.setdefault("status", [])

    data_vars: dict[str, Any] = {}
    cell = np.arange(lay.n_cells, dtype=np.int64).reshape(shape)
    data_vars["cell"] = (dims, cell.astype(np.int32) if lay.n_cells < 2**31 else cell)
    for k, entries in fields.items():
        kind = _kind(k, [v for _, v in entries])
        if kind == "string":
            arr = np.full(shape, "", dtype=object)
            for at, v in entries:
                arr[at] = "" if v is None else str(v)
            data_vars[k] = (dims, arr)
        else:
            num = np.full(shape, np.nan)
            for at, v in entries:
                if v is not None:
                    num[at] = float(v)
            marks = {"segsets_dtype": "bool"} if kind == "bool" else {}
            data_vars[k] = (dims, num, marks)
    coords: dict[str, Any] = {n: (n, np.asarray(v)) for n, v in lay.axes}
    if lay.grid is not None:
        coords["e0_x"] = ("e0_x", np.asarray(lay.grid[0]))
        coords["e0_y"] = ("e0_y", np.asarray(lay.grid[1]))
    else:
        pts = np.full((lay.n_e0, 2), np.nan)
        for j in range(lay.n_e0):
            pt = lay.point(j) or e0_seen.get(j)
            if pt is not None:
                pts[j] = pt
        coords["e0"] = ("e0", np.arange(lay.n_e0, dtype=np.int32))
        coords["e0_x"] = ("e0", pts[:, 0])
        coords["e0_y"] = ("e0", pts[:, 1])
    h = contents.header or {}
    attrs: dict[str, str | int] = {
        "segsets_store_format": str(h.get("format")),
        "spec_hash": str(h.get("spec_hash")),
        "name": str(h.get("name")),
        "e0_mode": lay.e0_mode,
        "n_cells": lay.n_cells,
        "n_finished": len(records),
        "header": json.dumps(h, ensure_ascii=False),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def export_store(store: str | Path, *, format: str, out: str | Path, force: bool = False) -> Path:
    """Write a store's results for analysis: a Parquet table or a netCDF Dataset.

    Parameters
    ----------
    store : path
        A store file, or a store folder holding exactly one campaign.
    format : {"parquet", "netcdf"}, keyword-only
        Parquet: :func:`store_table` (pyarrow). netCDF: :func:`store_dataset` (xarray,
        written with scipy's netCDF-3 engine).
    out : path, keyword-only
        The file to write (checked before the store is read; written atomically).
    force : bool, keyword-only
        Replace an existing ``out``.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    CampaignError
        A bad format, or the library it needs is missing (naming ``segsets[analysis]``).
    segsets.errors.ParameterError
        ``out`` cannot be written (one line naming ``--out``).
    StoreError
        No store there, or it is corrupt.
    """
    as_choice("--format", format, EXPORT_FORMATS, error=CampaignError)
    target = check_output_file(out, force=force, option="--out")
    if format == "parquet":
        pq = _need("pyarrow.parquet", "--format parquet")
        table = store_table(store)

        def write(fh: IO[bytes]) -> None:
            pq.write_table(table, fh)

    else:
        ds = store_dataset(store)
        data = ds.to_netcdf(engine="scipy")  # bytes: netCDF-3 64-bit offset

        def write(fh: IO[bytes]) -> None:
            fh.write(bytes(data))

    return atomic_write(target, write)
