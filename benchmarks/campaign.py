"""Benchmark: one 2-D certify sweep serially and on a local Dask cluster.

Prints cells/s for both, the speed-up, and the engine's per-cell overhead: the wall time
the cluster spends per cell beyond the cell's own time (measured inside the task),
``(workers · wall − Σ own) / cells``, as a share of the mean own time. Goals: speed-up
>= 1.7× with 2 workers, overhead < 10 %.

Both runs are warm: the serial process and every worker first run one cell, so imports
(cvxpy) and the desired-set cache are paid before the clock starts; the cold costs
(cluster start, first cell) are printed separately. Serial and cluster runs alternate and
the best of ``--repeats`` is kept for each, so a busy host (other jobs on the 2 cores)
spoils fewer of the numbers; the speed-up the host allows at all is calibrated with pure
CPU work on the same workers, before and after, and printed beside it.

    python benchmarks/campaign.py [--n 7] [--workers 2] [--repeats 3]

``--spec-only N`` measures instead what a spec of an N × N e0 grid costs before any
cell runs (cells are made from their index, so this is the two axes and the streamed
spec hash): the time and the peak traced memory of ``load_spec`` with the cell limit
lifted, and the time to make the last cell and to iterate the first 10⁵.

    python benchmarks/campaign.py --spec-only 1000
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import math
import statistics
import tempfile
import time
from pathlib import Path

from segsets import campaign as cp
from segsets.campaign.cells import _execute

ROOT = Path(__file__).resolve().parents[1]


def _spec(n: int, d: Path) -> cp.CampaignSpec:
    return cp.load_spec(_spec_path(n, d))


def _spec_path(n: int, d: Path) -> Path:
    p = d / "bench.toml"
    p.write_text(
        f"""
[campaign]
name = "bench_grid"
formation = "{(ROOT / "scenarios" / "paper_simulation_positions.toml").as_posix()}"
kind = "certify"
robot = 1
[axes]
e0 = {{grid = {{x = [-5.0, 5.0, {n}], y = [-5.0, 5.0, {n}]}}}}
""",
        encoding="utf-8",
    )
    return p


def _warm(ctx: cp.CellContext, params: dict) -> float:
    t0 = time.perf_counter()
    _execute(cp.certify_cell, ctx, -1, params)
    return time.perf_counter() - t0


def _burn(n: int = 3_000_000) -> float:
    """Pure-Python CPU work: calibrates how much parallelism the host gives right now."""
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t0


def _headroom(client, workers: int) -> float:
    """Speed-up of ``workers`` copies of :func:`_burn` on the workers over one after another."""
    t0 = time.perf_counter()
    for _ in range(workers):
        _burn()
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    client.run(_burn)
    return t_one / (time.perf_counter() - t0)


def _spec_only(n: int) -> None:
    import tracemalloc

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        _spec(2, d)  # imports and the formation out of the measurement
        p = _spec_path(n, d)
        t0 = time.perf_counter()
        cp.load_spec(p, cell_limit=None)
        t_load = time.perf_counter() - t0
        tracemalloc.start()  # slows Python down: timed apart
        spec = cp.load_spec(p, cell_limit=None)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        t0 = time.perf_counter()
        last = spec.cells()[-1]
        t_last = time.perf_counter() - t0
        k = min(spec.n_cells, 100_000)
        t0 = time.perf_counter()
        for _ in itertools.islice(spec.cells(), k):
            pass
        t_iter = time.perf_counter() - t0
        header = len(json.dumps(spec.normalised))
        try:
            cp.load_spec(p)
            refused = "accepted"
        except cp.CampaignError as exc:
            refused = f"refused at the default limit: {exc}".replace(str(p), "bench.toml")
    print(
        f"{n} × {n} = {spec.n_cells:,} cells: load_spec {t_load:.2f} s, peak traced memory "
        f"{peak / 1e6:.1f} MB, header spec {header} bytes; last cell (index {last.index}) "
        f"{t_last * 1e6:.0f} µs; {k:,} cells iterated in {t_iter:.2f} s "
        f"({t_iter / k * 1e6:.1f} µs/cell)"
    )
    print(refused)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=7, help="grid points per axis (default 7)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="best of this many (default 3)")
    ap.add_argument(
        "--spec-only",
        type=int,
        default=None,
        metavar="N",
        help="only measure loading an N × N grid spec (no cluster)",
    )
    args = ap.parse_args()
    if args.spec_only is not None:
        _spec_only(args.spec_only)
        return
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        spec = _spec(args.n, d)
        cells = spec.cells()
        n = len(cells)
        print(
            f"{n} certify cells ({args.n}×{args.n} grid of e0, robot 1 of "
            f"paper_simulation_positions, N = {spec.formation.horizon}), "
            f"{args.workers} workers"
        )

        cold = _warm(spec.context, dict(cells[0].params))
        t0 = time.perf_counter()
        cluster = LocalCluster(
            n_workers=args.workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        t_start = time.perf_counter() - t0
        t_serial = t_par = math.inf
        try:
            t0 = time.perf_counter()
            warm = client.run(_warm, spec.context, dict(cells[0].params))
            t_warm = time.perf_counter() - t0
            head = [_headroom(client, args.workers)]
            for k in range(args.repeats):  # alternate, keep the best of each (a busy host)
                t0 = time.perf_counter()
                ser = [cp.run_cell(spec, c) for c in cells]
                if (t := time.perf_counter() - t0) < t_serial:
                    t_serial, serial = t, ser
                t0 = time.perf_counter()
                r = cp.run_campaign(
                    spec, d / f"store{k}", client=client, progress=False, heatmap=False
                )
                if (t := time.perf_counter() - t0) < t_par:
                    t_par, res = t, r
            head.append(_headroom(client, args.workers))
        finally:
            client.close()
            cluster.close()
        assert res.complete
        own_serial = sum(r["duration"] for r in serial)
        same = all(r["result"] == s["result"] for r, s in zip(res.records, serial))
        own_par = sum(r["duration"] for r in res.records)
        over = (args.workers * t_par - own_par) / n
        mean_own = own_par / n
        print(
            f"cold: serial first cell {cold:.2f} s; cluster start {t_start:.2f} s; worker "
            f"first cell {statistics.mean(warm.values()):.2f} s (all workers: {t_warm:.2f} s)"
        )
        print(
            f"serial : {t_serial:7.2f} s  {n / t_serial:6.2f} cells/s  (own time "
            f"{own_serial / n * 1e3:.0f} ms/cell)"
        )
        print(
            f"dask   : {t_par:7.2f} s  {n / t_par:6.2f} cells/s  (own time "
            f"{mean_own * 1e3:.0f} ms/cell in the workers)"
        )
        print(
            f"speed-up {t_serial / t_par:.2f}× with {args.workers} workers (goal >= 1.7×); the "
            f"host's own ceiling (pure CPU work, before/after): "
            f"{head[0]:.2f}× / {head[1]:.2f}×"
        )
        print(
            f"engine overhead {over * 1e3:.1f} ms/cell = {100 * over / mean_own:.1f} % of the "
            f"cell's own time (goal < 10 %)"
        )
        print(f"results identical to serial: {same}")


if __name__ == "__main__":
    main()
