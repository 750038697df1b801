"""Campaign results ready for analysis (#15): export to Parquet and netCDF, read back.

No cluster: the cells are computed here, one by one (:func:`segsets.campaign.run_cell`, as a
worker would), and written with the store's own writer, so the files exported are real stores.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq  # dev dependencies (the analysis extra): a missing one fails
import pytest
import xarray as xr

from segsets import campaign as cp
from segsets.campaign import CellKind, StoreError
from segsets.campaign.export import export_store, store_dataset, store_table
from segsets.campaign.store import _Writer
from segsets.cli import main

ROOT = Path(__file__).resolve().parents[1]
README_SPEC = ROOT / "campaigns" / "paper_leader_grid.toml"
FORMATION = ROOT / "scenarios" / "paper_simulation_positions.toml"


def _fast(ctx: cp.CellContext, p: dict) -> dict:
    """A cell whose fields are a known function of its parameters (every JSON type)."""
    x, y = p["e0"]
    v = x + 10 * y + 100 * p["lam"] + 1000 * p["q_scale"]
    return {"value": v, "flag": x > 0, "label": f"λ={p['lam']}", "nested": {"v": v}, "n": 3}


cp.register_cell_kind(
    CellKind("test_export_fast", _fast, axes=("e0", "lam", "q_scale"), needs_robot=False),
    replace=True,
)


def _store(spec: cp.CampaignSpec, store: Path, cells: list[int]) -> dict[int, dict]:
    """Compute ``cells`` serially and write them to ``spec``'s store file under ``store``."""
    recs = {c: cp.run_cell(spec, c) for c in cells}
    w = _Writer(cp.store_file(store, spec), spec)
    for c in cells:
        w.append(recs[c])
    w.close()
    return recs


def _nan_or(v: object) -> float:
    return math.nan if v is None else float(v)  # type: ignore[arg-type]


def test_export_of_the_readme_campaign(tmp_path):
    """The README's campaign (17 × 17 e0 grid at N = 10), 4 cells finished: the netCDF has one
    dimension per axis with the spec's values, each record at its e0, NaN / "" elsewhere; the
    Parquet table has one row per finished cell with the same values."""
    spec = cp.load_spec(README_SPEC)
    xs, ys = spec.e0_grid
    at = {c.index: c for c in spec.cells()}
    # (-8, -8) is outside Θ_10; (0, 0), (-5, 3), (2, -1) inside it
    picks = [
        next(i for i, c in at.items() if c.params["e0"] == e)
        for e in ([-8.0, -8.0], [0.0, 0.0], [-5.0, 3.0], [2.0, -1.0])
    ]
    recs = _store(spec, tmp_path / "store", picks)
    assert any(r["result"]["tau_certified"] is not None for r in recs.values())
    assert any(r["result"]["tau_certified"] is None for r in recs.values())

    nc, parquet = tmp_path / "grid.nc", tmp_path / "grid.parquet"
    for fmt, out in (("netcdf", nc), ("parquet", parquet)):
        rc = main(
            ["campaign", "export", str(tmp_path / "store"), "--format", fmt, "--out", str(out)]
        )
        assert rc == 0 and out.is_file()

    ds = xr.open_dataset(nc, engine="scipy")
    assert dict(ds.sizes) == {
        "rho": 1,
        "lam": 1,
        "horizon": 1,
        "q_scale": 1,
        "r_scale": 1,
        "e0_x": 17,
        "e0_y": 17,
    }
    assert ds["horizon"].values.tolist() == [10]
    assert np.array_equal(ds["e0_x"].values, xs) and np.array_equal(ds["e0_y"].values, ys)
    assert ds.attrs["spec_hash"] == spec.spec_hash and ds.attrs["n_finished"] == 4
    flat = ds.squeeze(["rho", "lam", "horizon", "q_scale", "r_scale"])
    for c, r in recs.items():
        x, y = r["params"]["e0"]
        here = flat.sel(e0_x=x, e0_y=y)
        assert int(here["cell"]) == c and str(here["status"].values) == "ok"
        for k in ("tau_certified", "tau_ladder", "tau_theorem1", "min_steps", "tau_observed"):
            np.testing.assert_equal(float(here[k]), _nan_or(r["result"][k]))
        assert float(here["in_feasible_set"]) == float(r["result"]["in_feasible_set"])
        assert json.loads(str(here["tau_bounds"].values)) == r["result"]["tau_bounds"]
    assert (flat["status"] != "").sum() == 4
    assert np.isnan(flat["tau_certified"].values).sum() >= 289 - 4
    assert flat["in_feasible_set"].attrs["segsets_dtype"] == "bool"

    t = pq.read_table(parquet)
    assert t.num_rows == 4
    assert json.loads(t.schema.metadata[b"segsets"])["spec_hash"] == spec.spec_hash
    rows = {row["cell"]: row for row in t.to_pylist()}
    assert sorted(rows) == sorted(recs)
    for c, r in recs.items():
        row = rows[c]
        assert [row["e0_x"], row["e0_y"]] == r["params"]["e0"] and row["horizon"] == 10
        for k in ("tau_certified", "in_feasible_set", "min_steps", "tau_observed"):
            assert row[k] == r["result"][k]
        assert json.loads(row["tau_bounds"]) == r["result"]["tau_bounds"]


def test_one_dimension_per_axis_over_points(tmp_path):
    """Two swept scalar axes and e0 points: dims (lam, q_scale, e0) in campaign order, each
    value where its parameters say, cells not run empty."""
    path = tmp_path / "s.toml"
    path.write_text(
        f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "test_export_fast"
[axes]
e0 = {{points = [[1.0, 2.0], [-3.0, -1.0]]}}
lam = [0.5, 0.9]
q_scale = {{geomspace = [1.0, 100.0, 3]}}
""",
        encoding="utf-8",
    )
    spec = cp.load_spec(path)
    done = [0, 3, 4, 7, 11]
    recs = _store(spec, tmp_path / "st", done)
    ds = store_dataset(tmp_path / "st")
    assert ds["value"].dims == ("lam", "q_scale", "e0") and dict(ds.sizes) == {
        "lam": 2,
        "q_scale": 3,
        "e0": 2,
    }
    assert ds["q_scale"].values.tolist() == [1.0, 10.0, 100.0]
    assert ds["e0_x"].values.tolist() == [
        1.0,
        -3.0,
    ]  # from the records: points are not in the header
    for c in range(spec.n_cells):
        p = spec.cell(c).params
        here = ds.sel(lam=p["lam"], q_scale=p["q_scale"]).isel(e0=c % 2)
        assert int(here["cell"]) == c
        if c in recs:
            assert float(here["value"]) == _fast(spec.context, dict(p))["value"]
            assert float(here["flag"]) == float(p["e0"][0] > 0)
            assert str(here["label"].values) == f"λ={p['lam']}"
        else:
            assert np.isnan(float(here["value"])) and str(here["status"].values) == ""
    out = export_store(tmp_path / "st", format="netcdf", out=tmp_path / "o.nc")
    back = xr.open_dataset(out, engine="scipy")
    assert back["label"].values.tolist() == ds["label"].values.tolist()  # unicode survives
    np.testing.assert_array_equal(back["value"].values, ds["value"].values)
    t = store_table(tmp_path / "st")
    assert t.column("lam").to_pylist() == [recs[c]["params"]["lam"] for c in done]
    assert t.column("flag").to_pylist() == [recs[c]["result"]["flag"] for c in done]


def test_export_refuses_a_record_at_the_wrong_place(tmp_path):
    """A record whose parameters are not those of its index is refused, not misplaced."""
    spec = cp.load_spec(README_SPEC)
    rec = dict(cp.run_cell(spec, 0))
    rec["cell"] = 1  # cell 0's parameters under index 1
    path = cp.store_file(tmp_path, spec)
    w = _Writer(path, spec)
    w._write(rec)
    w.close()
    with pytest.raises(StoreError, match=r"cell 1 has e0 = \[-8.0, -8.0\]; its index gives"):
        store_dataset(path)


@pytest.mark.parametrize("fmt,module", [("parquet", "pyarrow"), ("netcdf", "xarray")])
def test_missing_library_names_the_extra(fmt, module, tmp_path, monkeypatch, capsys):
    """pyarrow / xarray missing: one line naming segsets[analysis], exit 2, nothing written."""
    spec = cp.load_spec(README_SPEC)
    _store(spec, tmp_path / "store", [0])
    monkeypatch.setitem(sys.modules, module, None)  # import fails
    monkeypatch.setitem(sys.modules, f"{module}.parquet", None)
    out = tmp_path / "x.out"
    rc = main(["campaign", "export", str(tmp_path / "store"), "--format", fmt, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "segsets[analysis]" in err and module in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["export", "S", "--out", "o"], "--format: expected parquet or netcdf"),
        (["export", "--format", "netcdf", "--out", "o"], "export: expected STORE"),
        (["export", "S", "--format", "netcdf", "--out", "o", "--workers", "2"], "--workers"),
        (["export", "S", "--format", "netcdf", "--out", "o", "--cell-limit", "5"], "--cell-limit"),
        (["spec.toml", "S", "--out", "o"], "unexpected argument 'S'"),
        (["spec.toml", "--out", "o", "--format", "netcdf"], "--format: only with"),
    ],
)
def test_export_arguments(argv, msg, capsys):
    rc = main(["campaign", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and msg in err, err


def test_export_reports_a_torn_last_line(tmp_path, capsys):
    """A store whose last line is torn (written by hand): exported without it, and said so
    in the text output and in --json; the store file is not changed (export only reads)."""
    spec = cp.load_spec(README_SPEC)
    _store(spec, tmp_path / "store", [0, 1])
    path = cp.store_file(tmp_path / "store", spec)
    with open(path, "ab") as fh:
        fh.write(b'{"type":"cell","cell":2,"sta')
    before = path.read_bytes()
    argv = ["campaign", "export", str(path), "--format", "parquet", "--out"]
    assert main([*argv, str(tmp_path / "a.parquet")]) == 0
    assert "a torn last line (a crash mid-write) was skipped" in capsys.readouterr().out
    assert main([*argv, str(tmp_path / "b.parquet"), "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert facts["torn_last_line"] is True and facts["finished"] == 2
    assert pq.read_table(tmp_path / "b.parquet").column("cell").to_pylist() == [0, 1]
    assert path.read_bytes() == before
