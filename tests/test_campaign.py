"""Campaigns on Dask: same answers as serial, nothing lost to dead workers or interrupts.

One local cluster (2 worker processes on 127.0.0.1) serves the whole module; the cell
functions of the test kinds below are module-level so that the workers import them by
reference.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import distributed
import numpy as np
import pytest

from segsets import campaign as cp
from segsets.campaign import CampaignError, CellKind, StoreError, certify_cell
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


cp.register_cell_kind(CellKind("test_die_once", _die_once,
                               options=(("observe", True), ("marker", "")),
                               heatmap_fields=("tau_certified",)), replace=True)
cp.register_cell_kind(CellKind("test_fail_left", _fail_left, axes=("e0",),
                               heatmap_fields=("value",)), replace=True)


# -------------------------------------------------------------------------- fixtures


def _write_spec(d: Path, name: str, body: str) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    p = d / f"{name}.toml"
    p.write_text(body, encoding="utf-8")
    return p


GRID = 'e0 = {grid = {x = [-6.0, 3.0, 3], y = [-6.0, 3.0, 3]}}'


def _certify_spec(d: Path, kind: str = "certify", options: str = "") -> Path:
    return _write_spec(d, kind, f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "{kind}"
robot = 1
[options]
{options}
[axes]
{GRID}
""")


@pytest.fixture(scope="module")
def client():
    """A local cluster of 2 worker processes (one thread each) on loopback."""
    import logging

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None,
                                       silence_logs=logging.ERROR)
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
    spec = cp.load_spec(_certify_spec(tmp_path / "spec", "test_die_once",
                                      f'marker = "{marker.as_posix()}"'))
    res = cp.run_campaign(spec, tmp_path / "store", client=client, progress=False)
    assert marker.exists(), "the first attempt did not kill its worker"
    assert res.complete and res.duplicates == 0
    assert all(r["status"] == "ok" for r in res.records)
    assert all(_same(r, serial[r["cell"]]) for r in res.records)
    client.wait_for_workers(2, timeout=60)


def test_interrupt_then_resume(client, certify_spec, serial, tmp_path):
    """Stop after 2 cells, interrupt after 2 more, tear the last line: resume finishes once."""
    first = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False,
                            max_cells=2, heatmap=False)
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
    done = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False,
                           heatmap=False)
    assert done.complete and done.skipped == 4 and done.new_records == 5
    cells = [r["cell"] for r in _lines(path)[1:]]
    assert sorted(cells) == list(range(9)), "every cell exactly once"
    assert all(_same(r, serial[r["cell"]]) for r in done.records)
    again = cp.run_campaign(certify_spec, tmp_path, client="tcp://127.0.0.1:1",
                            progress=False, heatmap=False)
    assert again.new_records == 0 and again.complete  # nothing to do: no scheduler contacted


def test_lost_cells_are_rerun_on_resume(client, certify_spec, serial, tmp_path):
    """A cell recorded as lost (its task could not finish) is run again; finished ones not."""
    path = cp.store_file(tmp_path, certify_spec)
    w = cp._Writer(path, certify_spec, cp._read_store(path, certify_spec))
    w.append(cp._lost_record(certify_spec.cells()[0], RuntimeError("KilledWorker")))
    for i in range(1, 9):
        w.append(serial[i])
    w.close()
    assert cp.load_results(tmp_path, certify_spec).summary.n_lost == 1
    res = cp.run_campaign(certify_spec, tmp_path, client=client, progress=False,
                          heatmap=False)
    assert res.new_records == 1 and res.complete and res.summary.n_lost == 0
    assert all(_same(r, serial[r["cell"]]) for r in res.records)


def test_own_errors_are_recorded(client, tmp_path):
    """A cell that raises is recorded with its error; the other cells still finish."""
    spec = cp.load_spec(_write_spec(tmp_path, "fail", f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "test_fail_left"
robot = 1
[axes]
{GRID}
"""))
    res = cp.run_campaign(spec, tmp_path / "store", client=client, progress=False)
    assert res.complete and res.summary.n_error == 6 and res.summary.n_ok == 3
    bad = [r for r in res.records if r["status"] == "error"]
    assert {r["params"]["e0"][0] for r in bad} == {-6.0, -1.5}
    assert all(r["error"]["type"] == "InfeasibleError" for r in bad)
    again = cp.run_campaign(spec, tmp_path / "store", client=client, progress=False)
    assert again.new_records == 0, "errors of pure cells are final"


def test_cli_on_existing_scheduler(client, tmp_path, capsys):
    """``segsets campaign --scheduler ADDRESS`` submits there and prints the summary."""
    spec = _write_spec(tmp_path, "fast", f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "test_fail_left"
robot = 1
[axes]
e0 = {{grid = {{x = [0.0, 2.0, 3], y = [0.0, 2.0, 3]}}}}
""")
    addr = client.scheduler.address
    assert addr.startswith("tcp://127.0.0.1:")
    rc = main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--scheduler", addr,
               "--no-progress"])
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
    spec = _write_spec(tmp_path, "bad", f"""
[campaign]
formation = "{FORMATION.as_posix()}"
kind = "{kind}"
robot = 1
[axes]
{axes}
""")
    _assert_refused(spec, tmp_path, monkeypatch, capsys)


@pytest.mark.parametrize("text", [
    f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "certify"\nrobot = 9\n',
    '[campaign\nformation = "x"',
    f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "certify"\nrobot = 1\nseeds = 1\n',
    '[campaign]\nformation = "missing.toml"\nkind = "certify"\nrobot = 1\n',
], ids=["unknown robot", "malformed TOML", "unknown key", "missing formation"])
def test_bad_campaign_table_fails_before_anything_starts(text, tmp_path, monkeypatch, capsys):
    """Unknown robot id, malformed TOML, a typo, a missing formation: exit 2, nothing run."""
    _assert_refused(_write_spec(tmp_path, "bad", text), tmp_path, monkeypatch, capsys)


def _assert_refused(spec: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    def no_cluster(*a, **k):
        raise AssertionError("a cluster was started for a bad spec")

    monkeypatch.setattr(cp, "_local_cluster", no_cluster)
    out = tmp_path / "store"
    rc = main(["campaign", str(spec), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("segsets: error: ") and err.count("\n") == 1, err
    assert not out.exists()


def test_spec_hash_follows_the_cells_only(tmp_path):
    """Name and heat-map field do not change the hash (same store); a grid change does."""
    base = f'[campaign]\nformation = "{FORMATION.as_posix()}"\nkind = "certify"\nrobot = 1\n'
    a = cp.load_spec(_write_spec(tmp_path, "a", base + f"[axes]\n{GRID}\n"))
    b = cp.load_spec(_write_spec(tmp_path, "b", base.replace("robot = 1", 'robot = 1\nname = "x"'
                                                             '\nheatmap = "min_steps"')
                                 + f"[axes]\n{GRID}\nq_scale = 1.0\n"))
    c = cp.load_spec(_write_spec(tmp_path, "c", base + "[axes]\n" + GRID.replace("3]", "4]")))
    assert a.spec_hash == b.spec_hash != c.spec_hash


def test_corrupt_or_foreign_store_is_refused(certify_spec, serial, tmp_path):
    """A corrupt interior line or another spec's header is an error, never merged."""
    path = cp.store_file(tmp_path, certify_spec)
    w = cp._Writer(path, certify_spec, cp._read_store(path, certify_spec))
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
    g = cp.load_spec(_write_spec(tmp_path, "g", base + "[axes]\nhorizon = [8, 10]\n"
                                 "e0 = {grid = {x = [0.0, 1.0, 2], y = [0.0, 2.0, 3]}}\n"))
    cells = g.cells()
    assert len(cells) == 12 and cells[3].params["e0"] == [1.0, 0.0]
    assert cells[3].grid_index == (1, 0) and cells[6].params["horizon"] == 10
    samp = base + 'seed = 3\n[axes]\ne0 = {sample = {x = [-1.0, 1.0], y = [0.0, 2.0], n = 5}}\n'
    s1 = cp.load_spec(_write_spec(tmp_path, "s1", samp))
    s2 = cp.load_spec(_write_spec(tmp_path, "s2", samp))
    pts = np.array(s1.e0_points)
    assert s1.e0_points == s2.e0_points and pts.shape == (5, 2)
    assert np.all((pts[:, 0] >= -1) & (pts[:, 0] <= 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= 2))
    with pytest.raises(CampaignError, match="workers"):
        cp.run_campaign(s1, tmp_path / "st", client="tcp://127.0.0.1:1", workers=2)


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
        assert r["tau_certified"] == min(r["tau_theorem1"], r["tau_ladder"])
        assert r["tau_observed"] <= r["tau_ladder"] <= r["tau_theorem1"]
    assert seen >= 2
