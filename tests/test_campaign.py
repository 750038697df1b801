"""Campaigns on Dask: same answers as serial, nothing lost to dead workers or interrupts.

One local cluster (2 worker processes on 127.0.0.1) serves the whole module; the cell
functions of the test kinds below are module-level so that the workers import them by
reference.
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager as contextlib_contextmanager
from pathlib import Path

import distributed
import numpy as np
import pytest

from segsets import campaign as cp
from segsets.campaign import CampaignError, CellKind, StoreError, certify_cell, runner, store
from segsets.campaign import spec as cspec
from segsets.cli import main
from segsets.errors import InfeasibleError

ROOT = Path(__file__).resolve().parents[1]
FORMATION = ROOT / "scenarios" / "paper_simulation_positions.toml"


# ------------------------------------------------------------------ test cell kinds


def _die_once(ctx: cp.CellContext, p: dict) -> dict:
    """certify, but the worker running the first cell dies the first time (marker file)."""
    marker = Path(ctx.option("marker"))
    if p["e0"] == [-6.0, -6.0] and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(1)
    return certify_cell(ctx, p)


def _fail_left(ctx: cp.CellContext, p: dict) -> dict:
    """A fast cell that fails for its own reasons on the left half of the grid."""
    x, y = p["e0"]
    if x < 0:
        raise InfeasibleError(f"e0: no start at x = {x}")
    return {"in_feasible_set": True, "value": x + 10 * y}


cp.register_cell_kind(
    CellKind(
        "test_die_once",
        _die_once,
        options=(("observe", True), ("marker", "")),
        heatmap_fields=("tau_certified",),
    ),
    replace=True,
)
cp.register_cell_kind(
    CellKind("test_fail_left", _fail_left, axes=("e0",), heatmap_fields=("value",)), replace=True
)


# -------------------------------------------------------------------------- fixtures


def _write_spec(d: Path, name: str, body: str) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    p = d / f"{name}.toml"
    p.write_text(body, encoding="utf-8")
    return p


GRID = "e0 = {grid = {x = [-6.0, 3.0, 3], y = [-6.0, 3.0, 3]}}"


def _certify_spec(d: Path, kind: str = "certify", options: str = "") -> Path:
    return _write_spec(
        d,
        kind,
        f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "{kind}"
robot = 1
[options]
{options}
[axes]
{GRID}
""",
    )


@pytest.fixture(scope="module")
def client():
    """A local cluster of 2 worker processes (one thread each) on loopback."""
    import logging

    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    cl = distributed.Client(cluster)
    yield cl
    cl.close()
    cluster.close()


@pytest.fixture(scope="module")
def certify_spec(tmp_path_factory):
    return cp.load_spec(_certify_spec(tmp_path_factory.mktemp("spec")))


@pytest.fixture(scope="module")
def serial(certify_spec):
    """The 3×3 certify cells computed one by one in this process."""
    return {c.index: cp.run_cell(certify_spec, c) for c in certify_spec.cells()}


def _same(rec: dict, ref: dict) -> bool:
    keys = ("cell", "status", "params", "result", "error")
    return all(json.loads(json.dumps(rec[k])) == json.loads(json.dumps(ref[k])) for k in keys)


def _lines(path: Path) -> list[dict]:
    return [json.loads(s) for s in path.read_text(encoding="utf-8").splitlines()]


# ----------------------------------------------------------------------------- tests


def test_cluster_matches_serial(client, certify_spec, serial, tmp_path):
    """A 3×3 certify campaign on 2 worker processes gives exactly the serial records."""
    res = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False)
    assert res.complete and res.new_records == 9 and res.duplicates == 0
    assert [r["cell"] for r in res.records] == list(range(9))
    assert all(_same(r, serial[r["cell"]]) for r in res.records)
    assert {r["worker"] for r in res.records} <= set(client.scheduler_info()["workers"])
    inside = [r for r in res.records if r["result"]["in_feasible_set"]]
    assert len(inside) == 4 and all(r["result"]["certified"] for r in inside)
    assert res.summary.n_bound_violations == 0 and res.summary.max_ratio <= 1
    assert res.heatmaps and res.heatmaps[0].stat().st_size > 0


def test_worker_death_loses_nothing(client, serial, tmp_path):
    """A worker killed mid-task: the task is re-run elsewhere and the store ends complete."""
    marker = tmp_path / "died"
    spec = cp.load_spec(
        _certify_spec(tmp_path / "spec", "test_die_once", f'marker = "{marker.as_posix()}"')
    )
    res = cp.run_campaign(spec, tmp_path / "store", client=client, progress=False)
    assert marker.exists(), "the first attempt did not kill its worker"
    assert res.complete and res.duplicates == 0
    assert all(r["status"] == "ok" for r in res.records)
    assert all(_same(r, serial[r["cell"]]) for r in res.records)
    client.wait_for_workers(2, timeout=60)


def test_interrupt_then_resume(client, certify_spec, serial, tmp_path):
    """Stop after 2 cells, interrupt after 2 more, tear the last line: resume finishes once."""
    first = cp.run_campaign(
        certify_spec, tmp_path, client=client, progress=False, max_cells=2, heatmap=False
    )
    assert first.new_records == 2 and not first.complete

    seen: list[dict] = []

    def stop(rec: dict) -> None:
        seen.append(rec)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cp.run_campaign(certify_spec, tmp_path, client=client, progress=False, on_record=stop)
    mid = cp.load_results(tmp_path, certify_spec)
    assert len(mid.records) == 4 and not mid.complete
    path = cp.store_file(tmp_path, certify_spec)
    with open(path, "ab") as fh:  # a crash in the middle of a write
        fh.write(b'{"type":"cell","cell":8,"status":"ok","par')
    assert cp.load_results(tmp_path, certify_spec).torn_dropped
    done = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False, heatmap=False)
    assert done.complete and done.skipped == 4 and done.new_records == 5
    cells = [r["cell"] for r in _lines(path)[1:]]
    assert sorted(cells) == list(range(9)), "every cell exactly once"
    assert all(_same(r, serial[r["cell"]]) for r in done.records)
    again = cp.run_campaign(
        certify_spec, tmp_path, client="tcp://127.0.0.1:1", progress=False, heatmap=False
    )
    assert again.new_records == 0 and again.complete  # nothing to do: no scheduler contacted


def test_lost_cells_are_rerun_on_resume(client, certify_spec, serial, tmp_path):
    """A cell recorded as lost (its task could not finish) is run again; finished ones not."""
    path = cp.store_file(tmp_path, certify_spec)
    w = store._Writer(path, certify_spec)
    w.append(runner._lost_record(certify_spec.cells()[0], RuntimeError("KilledWorker")))
    for i in range(1, 9):
        w.append(serial[i])
    w.close()
    assert cp.load_results(tmp_path, certify_spec).summary.n_lost == 1
    res = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False, heatmap=False)
    assert res.new_records == 1 and res.complete and res.summary.n_lost == 0
    assert all(_same(r, serial[r["cell"]]) for r in res.records)


def test_own_errors_are_recorded(client, tmp_path):
    """A cell that raises is recorded with its error; the other cells still finish."""
    spec = cp.load_spec(
        _write_spec(
            tmp_path,
            "fail",
            f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "test_fail_left"
robot = 1
[axes]
{GRID}
""",
        )
    )
    res = cp.run_campaign(spec, tmp_path / "store", client=client, progress=False)
    assert res.complete and res.summary.n_error == 6 and res.summary.n_ok == 3
    bad = [r for r in res.records if r["status"] == "error"]
    assert {r["params"]["e0"][0] for r in bad} == {-6.0, -1.5}
    assert all(r["error"]["type"] == "InfeasibleError" for r in bad)
    again = cp.run_campaign(spec, tmp_path / "store", client=client, progress=False)
    assert again.new_records == 0, "errors of pure cells are final"


def test_cli_on_existing_scheduler(client, tmp_path, capsys):
    """``segsets campaign --scheduler ADDRESS`` submits there and prints the summary."""
    spec = _write_spec(
        tmp_path,
        "fast",
        f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "test_fail_left"
robot = 1
[axes]
e0 = {{grid = {{x = [0.0, 2.0, 3], y = [0.0, 2.0, 3]}}}}
""",
    )
    addr = client.scheduler.address
    assert addr.startswith("tcp://127.0.0.1:")
    rc = main(
        [
            "campaign",
            str(spec),
            "--out",
            str(tmp_path / "out"),
            "--scheduler",
            addr,
            "--no-progress",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "9 run now" in out and "9 done, 0 failed, 0 left" in out
    assert list((tmp_path / "out").glob("*.heatmap.png"))


BAD = {
    "unknown axis": ("certify", "rhoo = [0.1]"),
    "empty range": ("certify", "e0 = {grid = {x = [1.0, -1.0, 3], y = [0.0, 1.0, 2]}}"),
    "zero points": ("certify", "e0 = {grid = {x = [0.0, 1.0, 0], y = [0.0, 1.0, 2]}}"),
    "empty list": ("certify", "q_scale = []"),
    "outside E": ("certify", "e0 = {points = [[0.0, 0.0], [61.0, 0.0]]}"),
    "bad lambda": ("certify", "lam = [0.5, 1.2]"),
    "duplicate": ("certify", "horizon = [10, 10]"),
    "unknown kind": ("ams", "horizon = 10"),
    "wrong axis for kind": ("test_fail_left", "horizon = 10"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_fails_before_anything_starts(case, tmp_path, monkeypatch, capsys):
    """A bad spec: one line on stderr, exit status 2, no cluster, no store."""
    kind, axes = BAD[case]
    spec = _write_spec(
        tmp_path,
        "bad",
        f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "{kind}"
robot = 1
[axes]
{axes}
""",
    )
    _assert_refused(spec, tmp_path, monkeypatch, capsys)


@pytest.mark.parametrize(
    "text",
    [
        f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "certify"\nrobot = 9\n',
        '[campaign\nformation = "x"',
        f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "certify"\n'
        "robot = 1\nseeds = 1\n",
        '[campaign]\nformation = "missing.toml"\nkind = "certify"\nrobot = 1\n',
    ],
    ids=["unknown robot", "malformed TOML", "unknown key", "missing formation"],
)
def test_bad_campaign_table_fails_before_anything_starts(text, tmp_path, monkeypatch, capsys):
    """Unknown robot id, malformed TOML, a typo, a missing formation: exit 2, nothing run."""
    _assert_refused(_write_spec(tmp_path, "bad", text), tmp_path, monkeypatch, capsys)


def _assert_refused(spec: Path, tmp_path: Path, monkeypatch, capsys, *extra: str) -> None:
    def no_cluster(*a, **k):
        raise AssertionError("a cluster was started for a bad spec")

    monkeypatch.setattr(runner, "_local_cluster", no_cluster)
    out = tmp_path / "store"
    rc = main(["campaign", str(spec), "--out", str(out), "--no-progress", *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("segsets: error: ") and err.count("\n") == 1, err
    assert not out.exists()


def test_spec_hash_follows_the_cells_only(tmp_path):
    """Name and heat-map field do not change the hash (same store); a grid change does."""
    base = f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "certify"\nrobot = 1\n'
    a = cp.load_spec(_write_spec(tmp_path, "a", base + f"[axes]\n{GRID}\n"))
    b = cp.load_spec(
        _write_spec(
            tmp_path,
            "b",
            base.replace("robot = 1", 'robot = 1\nname = "x"\nheatmap = "min_steps"')
            + f"[axes]\n{GRID}\nq_scale = 1.0\n",
        )
    )
    c = cp.load_spec(_write_spec(tmp_path, "c", base + "[axes]\n" + GRID.replace("3]", "4]")))
    assert a.spec_hash == b.spec_hash != c.spec_hash


def test_corrupt_or_foreign_store_is_refused(certify_spec, serial, tmp_path):
    """A corrupt interior line or another spec's header is an error, never merged."""
    path = cp.store_file(tmp_path, certify_spec)
    w = store._Writer(path, certify_spec)
    w.append(serial[0])
    w.close()
    good = path.read_bytes()
    path.write_bytes(good + b"garbage\n" + json.dumps(serial[1]).encode() + b"\n")
    with pytest.raises(StoreError, match="line 3 is corrupt"):
        cp.load_results(tmp_path, certify_spec)
    path.write_bytes(good.replace(certify_spec.spec_hash.encode(), b"0" * 64))
    with pytest.raises(StoreError, match="not the store of this spec"):
        cp.run_campaign(certify_spec, tmp_path, progress=False)


def test_grid_order_and_sampling_are_reproducible(tmp_path):
    """Cells put e0 innermost (grid ix-major); a sampled e0 depends only on the seed."""
    base = f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "nominal"\nrobot = 1\n'
    g = cp.load_spec(
        _write_spec(
            tmp_path,
            "g",
            base + "[axes]\nhorizon = [8, 10]\n"
            "e0 = {grid = {x = [0.0, 1.0, 2], y = [0.0, 2.0, 3]}}\n",
        )
    )
    cells = g.cells()
    assert len(cells) == 12 and cells[3].params["e0"] == [1.0, 0.0]
    assert cells[3].grid_index == (1, 0) and cells[6].params["horizon"] == 10
    samp = base + "seed = 3\n[axes]\ne0 = {sample = {x = [-1.0, 1.0], y = [0.0, 2.0], n = 5}}\n"
    s1 = cp.load_spec(_write_spec(tmp_path, "s1", samp))
    s2 = cp.load_spec(_write_spec(tmp_path, "s2", samp))
    pts = np.array(s1.e0_points)
    assert s1.e0_points == s2.e0_points and pts.shape == (5, 2)
    assert np.all((pts[:, 0] >= -1) & (pts[:, 0] <= 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= 2))
    with pytest.raises(CampaignError, match="workers"):
        cp.run_campaign(s1, tmp_path / "st", client="tcp://127.0.0.1:1", workers=2)


# ------------------------------------------------- lazy cells and the cell limit (#11)


def _grid_spec(d: Path, name: str, axes: str, kind: str = "certify") -> Path:
    return _write_spec(
        d,
        name,
        f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "{kind}"
robot = 1
[axes]
{axes}
""",
    )


def test_lazy_cells_match_the_cartesian_product(tmp_path):
    """Cell i from its index (mixed radix) is the i-th element of the eager product."""
    import itertools

    spec = cp.load_spec(
        _grid_spec(
            tmp_path,
            "mix",
            "horizon = [8, 10]\nq_scale = [1.0, 2.0, "
            "4.0]\ne0 = {grid = {x = [0.0, 1.0, 2], y = [0.0, 2.0, 3]}}",
        )
    )
    xs, ys = spec.e0_grid
    eager = [
        (h, q, (x, y))
        for h, q, (x, y) in itertools.product((8, 10), (1.0, 2.0, 4.0), itertools.product(xs, ys))
    ]
    cells = spec.cells()
    assert len(cells) == spec.n_cells == len(eager) == 36
    for i, (h, q, e0) in enumerate(eager):
        c = cells[i]
        assert c.index == i and c.params["horizon"] == h and c.params["q_scale"] == q
        assert tuple(c.params["e0"]) == e0
        assert c.grid_index == (xs.index(e0[0]), ys.index(e0[1]))
        assert c.slice_index == i // 6
    assert [(c.index, dict(c.params), c.slice_index, c.grid_index) for c in cells] == [
        (c.index, dict(c.params), c.slice_index, c.grid_index)
        for c in (spec.cell(i) for i in range(36))
    ]
    assert cells[-1].index == 35 and [c.index for c in cells[3:6]] == [3, 4, 5]
    assert spec.slice_params(5) == {**spec.slice_params(5), "horizon": 10, "q_scale": 4.0}
    with pytest.raises(IndexError):
        spec.cell(36)


def test_spec_hash_is_the_format_1_hash(tmp_path):
    """The streamed hash equals the hash of the fully listed spec, so old stores stay valid."""
    spec = cp.load_spec(_grid_spec(tmp_path, "h", "horizon = [8, 10]\n" + GRID))
    legacy = {
        **{k: v for k, v in spec.normalised.items() if k != "e0"},
        "e0": [list(p) for p in spec.e0_points],
    }
    assert spec.spec_hash == cspec._sha256(cspec._canonical(legacy))
    for chunk in (1, 2, 4, 100):
        assert (
            cspec._spec_hash(
                {k: v for k, v in legacy.items() if k != "e0"}, spec.e0_points, chunk=chunk
            )[0]
            == spec.spec_hash
        )
    e0 = spec.normalised["e0"]
    assert e0["mode"] == "grid" and e0["n"] == 9 and e0["x"] == [-6.0, 3.0, 3]
    assert e0["sha256"] == cspec._sha256(cspec._canonical(legacy["e0"]))


def test_memory_does_not_grow_with_the_grid(tmp_path):
    """A 300 × 300 grid (90 000 cells) is described, not listed: small peak, short header."""
    import tracemalloc

    path = _grid_spec(tmp_path, "big", "e0 = {grid = {x = [-5.0, 5.0, 300], y = [-5.0, 5.0, 300]}}")
    cp.load_spec(path)  # imports and caches out of the measurement
    tracemalloc.start()
    try:
        spec = cp.load_spec(path)
        cells = spec.cells()
        mid = cells[45_150]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert spec.n_cells == 90_000 and mid.params["e0"] == [
        float(spec.e0_grid[0][150]),
        float(spec.e0_grid[1][150]),
    ]
    # listing the cells took ~1 KB each (90 MB here); two axes of 300 floats take ~20 KB
    assert peak < 5_000_000, f"peak {peak} bytes"
    header = json.dumps(spec.normalised)
    assert len(header) < 1000 and "[-5.0, 5.0, 300]" in header


HUGE = {
    "10^10 grid": "e0 = {grid = {x = [-5, 5, 100000], y = [-5, 5, 100000]}}",
    "10^18 linspace": "q_scale = {linspace = [1.0, 2.0, 1000000000000000000]}",
    "10^18 range": "horizon = {range = [1, 1000000000000000000]}",
    "10^18 sample": "e0 = {sample = {x = [-1.0, 1.0], y = [0.0, 2.0], n = 1000000000000000000}}",
    "10^36 grid": "e0 = {grid = {x = [-5, 5, 1000000000000000000], "
    "y = [-5, 5, 1000000000000000000]}}",
}


@pytest.mark.parametrize("case", sorted(HUGE))
def test_huge_specs_are_refused_from_their_counts(case, tmp_path, monkeypatch, capsys):
    """Counts over the limit: one line with the count and the limit, exit 2, no allocation."""
    import tracemalloc

    spec = _grid_spec(tmp_path, "huge", HUGE[case])
    with pytest.raises(CampaignError):  # warm the imports
        cp.load_spec(spec)
    tracemalloc.start()
    try:
        with pytest.raises(CampaignError, match=r"exceed the cell limit of 100,000") as ei:
            cp.load_spec(spec)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000, f"peak {peak} bytes"
    n = int(str(ei.value).split(": ")[1].split(" cells")[0].replace(",", ""))
    assert n > cp.MAX_CELLS and n in (10**10, 10**18, 10**36)
    _assert_refused(spec, tmp_path, monkeypatch, capsys)


def test_cell_limit_flag_moves_the_limit(tmp_path, monkeypatch, capsys):
    """--cell-limit 8 refuses a 9-cell spec (naming both numbers); the API takes cell_limit."""
    spec = _certify_spec(tmp_path)
    _assert_refused(spec, tmp_path, monkeypatch, capsys, "--cell-limit", "8")
    assert cp.load_spec(spec, cell_limit=9).n_cells == 9
    with pytest.raises(CampaignError, match=r"9 cells .* the cell limit of 8"):
        cp.load_spec(spec, cell_limit=8)
    with pytest.raises(CampaignError, match="cell_limit"):
        cp.load_spec(spec, cell_limit=0)
    big = _grid_spec(tmp_path, "big", "e0 = {grid = {x = [-5, 5, 400], y = [-5, 5, 400]}}")
    assert cp.load_spec(big, cell_limit=None).n_cells == 160_000
    # argparse: one line, status 2 (main returns it)
    assert main(["campaign", str(spec), "--out", str(tmp_path / "o"), "--cell-limit", "0"]) == 2
    assert "--cell-limit" in capsys.readouterr().err


def test_grid_points_not_distinct_in_floating_point(tmp_path):
    """A grid finer than the floats between lo and hi is refused (each cell once)."""
    spec = _grid_spec(
        tmp_path, "fine", "e0 = {grid = {x = [1.0, 1.0000000000000004, 5], y = [0.0, 1.0, 2]}}"
    )
    with pytest.raises(CampaignError, match=r"grid.x: 5 points .* not distinct"):
        cp.load_spec(spec)


# ------------------------------------------------------- output paths, scheduler (#11)


def _bad_outs(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "afile").write_text("x")
    outs = {
        "under a file": str(tmp_path / "afile" / "sub"),
        "empty": "",
        "existing file": str(tmp_path / "afile"),
    }
    if Path("/proc/self").is_dir():
        outs["/proc"] = "/proc/x"
    return outs


@pytest.mark.parametrize("case", ["under a file", "empty", "existing file", "/proc"])
def test_bad_out_is_refused_before_any_work(case, tmp_path, monkeypatch, capsys):
    """--out under a file, '', /proc/x, an existing file: one line naming --out, exit 2."""
    outs = _bad_outs(tmp_path)
    if case not in outs:
        pytest.skip("no /proc here")

    def no_spec(*a, **k):
        raise AssertionError("the spec was read before --out was checked")

    spec = _certify_spec(tmp_path / "spec")
    monkeypatch.setattr(cp, "load_spec", no_spec)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    rc = main(["campaign", str(spec), "--out", outs[case], "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("segsets: error: --out: ") and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before, "something was written"
    monkeypatch.undo()
    with pytest.raises(CampaignError, match=r"^store: "):
        cp.run_campaign(cp.load_spec(spec), outs[case], client="tcp://127.0.0.1:1", progress=False)


@pytest.mark.parametrize("address", ["not-a-url", "tcp://127.0.0.1:9"])
def test_unusable_scheduler_leaves_nothing(address, tmp_path, monkeypatch, capsys):
    """A bad or closed scheduler address: exit 2 naming --scheduler, no store file or folder."""
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 0.5)
    spec = _certify_spec(tmp_path / "spec")
    for out in (tmp_path / "new" / "store", tmp_path / "existing"):
        (tmp_path / "existing").mkdir(exist_ok=True)
        rc = main(["campaign", str(spec), "--out", str(out), "--scheduler", address])
        err = capsys.readouterr().err
        assert (
            rc == 2 and err.startswith("segsets: error: --scheduler: ") and err.count("\n") == 1
        ), err
        assert address in err
    assert not (tmp_path / "new").exists()
    assert list((tmp_path / "existing").iterdir()) == []


# ---------------------------------------------------------- a run that fails (#11)


class _DroppingClient:
    """The test cluster's client, but its stream to the scheduler closes after k submits."""

    def __init__(self, real: distributed.Client, after: int, how: str) -> None:
        self.real, self.after, self.how, self.n = real, after, how, 0

    def nthreads(self) -> dict:
        return {"tcp://one": 1}  # a window of 4 tasks, so that the stream can close mid-run

    def submit(self, *a, **k):
        from tornado.iostream import StreamClosedError

        self.n += 1
        if self.n <= self.after:
            return self.real.submit(*a, **k)
        if self.how == "stream":
            raise StreamClosedError()  # what a lost scheduler raised: "Stream is closed"
        fut = self.real.submit(*a, **k)
        self.real.cancel([fut])  # what a lost connection does to every future in flight
        return fut

    def cancel(self, futures) -> None:
        self.real.cancel(futures)


def test_lost_scheduler_is_a_failed_run_that_resumes(
    client, certify_spec, serial, tmp_path, monkeypatch, capsys
):
    """The stream closes after 6 submits: exit 1, records kept, the same command resumes."""
    from segsets.errors import RunFailedError

    dropping = _DroppingClient(client, 6, "stream")

    @contextlib_contextmanager
    def connect(cl, workers, timeout):
        yield dropping

    monkeypatch.setattr(runner, "_connect", connect)
    spec_path = _certify_spec(tmp_path / "spec")
    out = tmp_path / "store"
    argv = ["campaign", str(spec_path), "--out", str(out), "--no-heatmap"]
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1, err
    assert "Stream is closed" in err[-1] and "lost the cluster" in err[-1]
    assert err[-1].endswith(
        f"run the same command: segsets campaign {spec_path} --out {out} --no-heatmap"
    )
    kept = cp.load_results(out, certify_spec)
    assert 0 < len(kept.records) < 9 and not kept.complete
    assert all(_same(r, serial[r["cell"]]) for r in kept.records)
    with pytest.raises(RunFailedError, match="run it again to resume"):
        cp.run_campaign(
            certify_spec, out, client=_DroppingClient(client, 0, "stream"), progress=False
        )
    monkeypatch.undo()
    done = cp.run_campaign(certify_spec, out, client=client, progress=False, heatmap=False)
    assert done.complete and done.skipped == len(kept.records)
    assert sorted(r["cell"] for r in _lines(cp.store_file(out, certify_spec))[1:]) == list(range(9))


def test_cancelled_tasks_are_not_lost_cells(client, certify_spec, tmp_path):
    """Futures cancelled under the run (a lost connection): RunFailedError, no 'lost' record;
    a new store with no record is removed again, with the folders this run made."""
    from segsets.errors import RunFailedError

    out = tmp_path / "a" / "b"
    with pytest.raises(RunFailedError, match=r"lost the cluster .*no cell finished"):
        cp.run_campaign(
            certify_spec, out, client=_DroppingClient(client, 0, "cancel"), progress=False
        )
    assert not (tmp_path / "a").exists()
    with pytest.raises(RunFailedError, match=r"cell\(s\) finished by this run are kept"):
        cp.run_campaign(
            certify_spec,
            out,
            client=_DroppingClient(client, 6, "cancel"),
            progress=False,
            max_cells=10**6,
        )
    recs = _lines(cp.store_file(out, certify_spec))[1:]
    assert recs and all(r["status"] == "ok" for r in recs)


# --------------------------------------------------------- progress and modes (#11)


def test_progress_is_plain_lines_off_a_terminal(client, tmp_path, capsys):
    """stderr is not a terminal: plain lines, no carriage return, the final count last."""
    spec = cp.load_spec(_grid_spec(tmp_path, "p", GRID, kind="test_fail_left"))
    cp.run_campaign(spec, tmp_path / "store", client=client, progress=True, heatmap=False)
    err = capsys.readouterr().err
    assert "\r" not in err and "\x1b" not in err
    lines = [s for s in err.splitlines() if s.startswith(f"{spec.name}: ")]
    assert lines and lines[-1].startswith(f"{spec.name}: 9/9 cells, failed 6, left 0")


def test_outputs_follow_the_umask(client, tmp_path):
    """Store folder, store file and heat map take their modes from the umask (here 027)."""
    spec = cp.load_spec(_grid_spec(tmp_path, "m", GRID, kind="test_fail_left"))
    old = os.umask(0o027)
    try:
        res = cp.run_campaign(spec, tmp_path / "new" / "store", client=client, progress=False)
    finally:
        os.umask(old)
    assert res.heatmaps
    modes = {
        p: p.stat().st_mode & 0o777
        for p in (tmp_path / "new", tmp_path / "new" / "store", res.store_path, *res.heatmaps)
    }
    assert modes == {
        **{p: 0o750 for p in modes if p.is_dir()},
        **{p: 0o640 for p in modes if p.is_file()},
    }, modes


def test_a_store_of_the_old_format_resumes(client, certify_spec, serial, tmp_path):
    """A store whose header lists every e0 point (as written before #11) is read and resumed."""
    path = cp.store_file(tmp_path, certify_spec)
    old_spec = {
        **{k: v for k, v in certify_spec.normalised.items() if k != "e0"},
        "e0": [list(p) for p in certify_spec.e0_points],
    }
    header = {
        "type": "header",
        "format": cp.STORE_FORMAT,
        "spec_hash": certify_spec.spec_hash,
        "name": "x",
        "spec": old_spec,
        "source": "x",
        "formation_source": "x",
        "segsets_version": "0",
        "n_cells": 9,
        "created": 0.0,
    }
    path.write_text("".join(json.dumps(r) + "\n" for r in (header, serial[0], serial[4])))
    with pytest.warns(cp.StoreVersionWarning, match="segsets 0 -> "):  # no library versions
        res = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False, heatmap=False)
    assert res.skipped == 2 and res.new_records == 7 and res.complete
    assert _lines(path)[0] == header


def test_a_store_that_cannot_be_written_is_a_failed_run(
    client, certify_spec, tmp_path, monkeypatch
):
    """The disk fills up mid-run (injected): RunFailedError naming the store, not exit 2."""
    from segsets.errors import RunFailedError

    real = store._Writer.append

    def append(self, rec):
        if self.appended == 2:
            raise OSError(28, "No space left on device")
        real(self, rec)

    monkeypatch.setattr(store._Writer, "append", append)
    with pytest.raises(RunFailedError, match=r"cannot write the store .*No space left"):
        cp.run_campaign(certify_spec, tmp_path, client=client, progress=False)
    assert len(cp.load_results(tmp_path, certify_spec).records) == 2
    monkeypatch.undo()
    cp.store_file(tmp_path / "x", certify_spec).mkdir(parents=True)  # a folder in its place
    with pytest.raises(StoreError, match="cannot read the store"):
        cp.load_results(tmp_path / "x", certify_spec)


def test_doctests():
    """The examples in the module's docstrings run."""
    import doctest
    import importlib
    import pkgutil

    mods = [cp] + [
        importlib.import_module(f"{cp.__name__}.{m.name}")
        for m in pkgutil.iter_modules(cp.__path__)
    ]
    tried = 0
    for mod in mods:
        res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        assert res.failed == 0, mod.__name__
        tried += res.attempted
    assert tried >= 4  # axis_values, register_cell_kind, check_store_dir, ...


def test_certify_cells_carry_both_bounds(serial):
    """Issue #12: every certified cell has both bounds, tau_certified is the smaller, the
    observed τ is within it, and the flat fields name each bound for the heat map."""
    seen = 0
    for rec in serial.values():
        r = rec["result"]
        if not r.get("certified"):
            continue
        seen += 1
        b = r["tau_bounds"]
        assert r["tau_theorem1"] == b["theorem1_corrected"]["tau"]
        assert r["tau_ladder"] == b["ladder"]["tau"]
        assert r["tau_certified"] == min(v["tau"] for v in b.values() if v["certified"])
        assert r["tau_certified"] <= min(r["tau_theorem1"], r["tau_ladder"])
        assert r["tau_observed"] <= r["tau_ladder"] <= r["tau_theorem1"]
    assert seen >= 2


# ------------------------------------------- versions, repairs, clusters, Ctrl-C (#15)


def _fast_spec(tmp_path: Path, name: str = "fast") -> cp.CampaignSpec:
    return cp.load_spec(_grid_spec(tmp_path, name, GRID, kind="test_fail_left"))


def _seed_store(spec: cp.CampaignSpec, where: Path, cells: list[int], **header) -> Path:
    """A store file of ``spec`` holding the serial records of ``cells`` (header overridden)."""
    path = cp.store_file(where, spec)
    w = store._Writer(path, spec)
    for c in cells:
        w.append(cp.run_cell(spec, c))
    w.close()
    if header:
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
        lines[0] = json.dumps({**json.loads(lines[0]), **header}) + "\n"
        path.write_text("".join(lines), encoding="utf-8")
    return path


class _NoCluster:
    """A client that must not be used."""

    def __getattr__(self, name):
        raise AssertionError(f"the cluster was used ({name})")


def test_header_records_versions_and_commit(tmp_path, monkeypatch):
    """The header has numpy, scipy, cvxpy, clarabel, dask versions and the git commit (or
    None, without an error, outside a git checkout or without git)."""
    import subprocess
    from importlib import metadata

    spec = _fast_spec(tmp_path)
    head = _lines(_seed_store(spec, tmp_path / "s", []))[0]
    assert set(head["versions"]) == {"numpy", "scipy", "cvxpy", "clarabel", "dask"}
    assert all(v == metadata.version(k) for k, v in head["versions"].items())
    gc = head["git_commit"]
    assert gc is None or (len(gc.removesuffix("+dirty")) == 40 and int(gc[:40], 16) >= 0)
    raw = store.git_commit.__wrapped__  # uncached

    def no_git(*a, **k):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    assert raw() is None

    def elsewhere(args, **k):  # segsets imported from inside another repository
        return subprocess.CompletedProcess(args, 0, stdout="/somewhere/else\n", stderr="")

    monkeypatch.setattr(subprocess, "run", elsewhere)
    assert raw() is None


def test_resume_under_other_versions_is_refused_without_force(client, tmp_path, capsys):
    """A store started under numpy 0.0.1 (injected): refused before any cluster, exit 2
    naming --force; with --force it resumes, warning in one line, and says so."""
    spec = _fast_spec(tmp_path)
    now = store.environment_versions()
    path = _seed_store(spec, tmp_path / "s", [0, 1], versions={**now, "numpy": "0.0.1"})
    before = path.read_bytes()
    with pytest.raises(StoreError, match=r"other library versions \(numpy 0\.0\.1 -> "):
        cp.run_campaign(spec, tmp_path / "s", client=_NoCluster(), progress=False)
    argv = ["campaign", str(spec.source), "--out", str(tmp_path / "s"), "--no-progress"]
    rc = main([*argv, "--scheduler", client.scheduler.address, "--no-heatmap"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--force" in err and "numpy 0.0.1" in err, err
    assert path.read_bytes() == before

    with pytest.warns(cp.StoreVersionWarning, match="numpy 0.0.1 -> "):
        res = cp.run_campaign(
            spec, tmp_path / "s", client=client, progress=False, force=True, max_cells=2
        )
    assert res.new_records == 2 and any("numpy 0.0.1" in c for c in res.version_changes)
    rc = main([*argv, "--scheduler", client.scheduler.address, "--no-heatmap", "--force"])
    out, err = capsys.readouterr()
    assert rc == 0 and "resumed under other versions: numpy 0.0.1 -> " in out, out
    assert err.splitlines() == [err.splitlines()[0]] and err.startswith("segsets: warning: ")
    assert _lines(path)[0]["versions"]["numpy"] == "0.0.1"  # the header says what started it


def test_a_torn_last_line_repaired_is_reported(client, tmp_path, capsys):
    """A crash mid-write (a torn line written by hand): the resume cuts it off and says so,
    in the text output and in --json, with the bytes cut."""
    spec = _fast_spec(tmp_path)
    torn = b'{"type":"cell","cell":2,"status":"ok","par'
    for mode in ("text", "json"):
        path = _seed_store(spec, tmp_path / mode, [0, 1])
        with open(path, "ab") as fh:
            fh.write(torn)
        argv = ["campaign", str(spec.source), "--out", str(tmp_path / mode), "--no-progress"]
        argv += ["--scheduler", client.scheduler.address, "--no-heatmap"]
        rc = main([*argv, "--json"] if mode == "json" else argv)
        out = capsys.readouterr().out
        assert rc == 0
        if mode == "json":
            assert json.loads(out)["torn_repaired_bytes"] == len(torn)
        else:
            assert f"repaired: a torn last line ({len(torn)} bytes" in out, out
        assert sorted(r["cell"] for r in _lines(path)[1:]) == list(range(9))
    rc = main([*argv, "--json"])  # nothing torn now: nothing reported
    assert rc == 0 and json.loads(capsys.readouterr().out)["torn_repaired_bytes"] == 0


def test_the_store_is_read_after_the_lock(client, tmp_path, monkeypatch):
    """Another run finishes cell 0 between the first look and the lock (injected in the
    connection): this run takes that record into account and does not run cell 0 again."""
    spec = _fast_spec(tmp_path)
    path = _seed_store(spec, tmp_path / "s", [1])
    late = cp.run_cell(spec, 0)
    real = runner._connect

    @contextlib_contextmanager
    def connect(cl, workers, timeout):
        with open(path, "ab") as fh:  # the other run's append, before our lock
            fh.write((json.dumps(late) + "\n").encode())
        with real(cl, workers, timeout) as c:
            yield c

    monkeypatch.setattr(runner, "_connect", connect)
    res = cp.run_campaign(spec, tmp_path / "s", client=client, progress=False, heatmap=False)
    assert res.complete and res.duplicates == 0 and res.new_records == 7
    assert sorted(r["cell"] for r in _lines(path)[1:]) == list(range(9))


class _Workerless:
    """A client of a scheduler with no worker; ``wait_for_workers`` times out (injected)."""

    def __init__(self, joins: bool = False) -> None:
        self.waited: list[tuple[int, float]] = []
        self.joins = joins

    def nthreads(self) -> dict:
        return {"tcp://w:1": 1} if self.joins and self.waited else {}

    def wait_for_workers(self, n: int, timeout: float) -> None:
        self.waited.append((n, timeout))
        if not self.joins:
            raise TimeoutError(f"only 0/{n} workers arrived after {timeout}")


def test_wait_for_workers_on_an_external_cluster(tmp_path, monkeypatch, capsys):
    """A scheduler without workers: wait_for_workers(1, timeout), then one line naming
    --scheduler and how to start a worker; nothing written. A worker that joins in time
    lets the run go on."""
    spec = _fast_spec(tmp_path)
    fake = _Workerless()
    with pytest.raises(cp.ClusterError, match=r"no worker joined the scheduler at the given"):
        cp.run_campaign(spec, tmp_path / "s", client=fake, progress=False, worker_timeout=0.25)
    assert fake.waited == [(1, 0.25)] and not (tmp_path / "s").exists()

    @contextlib_contextmanager
    def connect(cl, workers, timeout):
        yield fake

    monkeypatch.setattr(runner, "_connect", connect)
    addr = "tcp://127.0.0.1:8786"
    rc = main(["campaign", str(spec.source), "--out", str(tmp_path / "s"), "--scheduler", addr])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2 and len(err) == 2, err  # the waiting message (progress on), the error
    assert err[0].startswith(f"segsets: no worker on the cluster at {addr} yet; waiting up to 60")
    assert err[1].startswith(
        f"segsets: error: --scheduler: no worker joined the scheduler at {addr}"
    )
    assert err[1].endswith(f"start one with: dask worker {addr}")
    assert not (tmp_path / "s").exists()
    joins = _Workerless(joins=True)
    runner._ensure_workers(joins, timeout=5.0, where=addr, progress=False)
    assert joins.waited == [(1, 5.0)]


class _FakeFuture:
    def __init__(self, owner, rec):
        self.owner, self.rec, self.status = owner, rec, "finished"

    def result(self):
        return self.rec

    def release(self):
        self.owner.in_flight -= 1


class _FakeAsCompleted:
    def __init__(self, futs):
        from collections import deque

        self.queue = deque(futs)

    def __iter__(self):
        while self.queue:
            yield self.queue.popleft()

    def add(self, f):
        self.queue.append(f)


class _Threads:
    """A client whose cluster's thread count the test sets; it counts tasks in flight."""

    def __init__(self):
        self.threads, self.in_flight, self.peaks = 1, 0, []

    def nthreads(self):
        return {f"tcp://w:{i}": 1 for i in range(self.threads)}

    def submit(self, fn, run, ctx, index, params, **kw):
        self.in_flight += 1
        self.peaks.append(self.in_flight)
        return _FakeFuture(self, {"cell": index})

    def cancel(self, futs):
        pass


def test_the_window_follows_the_cluster_thread_count(tmp_path):
    """1 thread: 4 tasks in flight; 5 threads join: up to 20; they leave: back to 4. The
    thread count is re-read on the window's clock, not per task (injected clock)."""
    spec = cp.load_spec(
        _grid_spec(
            tmp_path,
            "w",
            "e0 = {grid = {x = [-6.0, 3.0, 10], y = [-6.0, 3.0, 10]}}",
            kind="test_fail_left",
        )
    )
    fake, now = _Threads(), [0.0]
    win = runner._Window(fake, every=1.0, clock=lambda: now[0])
    gen = runner._stream(fake, spec, iter(spec.cells()), window=win, as_completed=_FakeAsCompleted)
    phases: dict[str, list[int]] = {"one": [], "five": [], "gone": []}
    phase = "one"
    for i, _rec in enumerate(gen):
        if i == 10:
            fake.threads, phase = 5, "five"
            now[0] += 0.5  # not yet re-read
        if i == 12:
            now[0] += 1.0
        if i == 50:
            fake.threads, phase = 0, "gone"
            now[0] += 1.0
        phases[phase].append(fake.in_flight)
    assert len(fake.peaks) == 100  # every cell submitted once
    assert max(phases["one"]) <= 4 and max(fake.peaks[:10]) == 4
    assert max(phases["five"][:2]) <= 4  # the clock had not moved enough
    assert max(phases["five"]) == 20 and max(fake.peaks) == 20
    assert phases["gone"][-1] <= 4 and phases["gone"] == sorted(phases["gone"], reverse=True)


def test_ctrl_c_prints_one_line(client, tmp_path, monkeypatch, capfd):
    """KeyboardInterrupt (injected after 2 records): exit 130, one line on stderr, no
    traceback; the 2 records are kept."""
    spec = _fast_spec(tmp_path)
    real = store._Writer.append

    def append(self, rec):
        real(self, rec)
        if self.appended == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(store._Writer, "append", append)
    argv = ["campaign", str(spec.source), "--out", str(tmp_path / "s"), "--no-progress"]
    rc = main([*argv, "--scheduler", client.scheduler.address])
    err = capfd.readouterr().err
    assert rc == 130 and "Traceback" not in err
    assert err.splitlines() == [
        f"segsets: interrupted; finished cells are kept in {cp.store_file(tmp_path / 's', spec)}; "
        "run the same command to resume"
    ], err
    assert len(_lines(cp.store_file(tmp_path / "s", spec))) == 3
    import logging

    assert logging.getLogger("distributed").level < logging.CRITICAL  # restored


def test_local_workers_ignore_sigint(monkeypatch):
    """The local cluster's workers start with SIGINT ignored (a Ctrl-C reaches the client
    only), which a child process keeps; the client's handler is restored."""
    import signal
    import subprocess
    import sys

    seen = []

    class FakeCluster:
        def __init__(self, **kw):
            seen.append(signal.getsignal(signal.SIGINT))

    monkeypatch.setattr(distributed, "LocalCluster", FakeCluster)
    before = signal.getsignal(signal.SIGINT)
    runner._local_cluster(1)
    assert seen == [signal.SIG_IGN] and signal.getsignal(signal.SIGINT) is before
    with runner._sigint_ignored():
        child = subprocess.run(
            [
                sys.executable,
                "-c",
                "import signal; print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)",
            ],
            capture_output=True,
            text=True,
            check=True,
        )
    assert child.stdout.strip() == "True"
