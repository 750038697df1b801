"""Would cddlib as segsets' vertex engine close the gap to pytope? An experiment, not a test.

segsets enumerates the vertices of ``{x : A x <= b}`` with qhull on the dual points (GEOS in
2-D), which needs an interior point; pytope calls cddlib (double description, floating
point), which does not. This script swaps segsets' engine for cddlib on sets of at most
``--max-rows`` rows — keeping segsets' checks: near-duplicate merging, every vertex feasible
and on n rows, a clear interior point (the vertices' centroid) — and times chosen rows of
``sets.py`` both ways against pytope, libraries taking turns run by run.

The swap is a monkeypatch of the private ``segsets.polytope._value._compute_vertices`` inside this
process only; segsets itself is unchanged. Needs pytope and pycddlib 2 (the ``bench`` extra).

Run from the repository root::

    python benchmarks/cdd_engine.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sets as bench

from segsets import Polytope
from segsets.polytope import _value, _vertices
from segsets.tolerance import CHEAP_INTERIOR_RATIO, FLAT_TOL

ROWS = (
    "Minkowski sum 2-D",
    "subset test 2-D",
    "Minkowski sum 3-D",
    "subset test 3-D",
    "Minkowski sum 3-D thin box",
    "Minkowski sum 3-D flat hull",
    "projection 3-D → 2-D",
)


def cdd_engine(max_rows: int) -> Any:
    """``_compute_vertices`` with cddlib first for sets of at most ``max_rows`` rows."""
    qhull_engine = _value._compute_vertices

    def compute(P: Polytope) -> np.ndarray:
        A, b = P.A, P.b
        n = P.dim
        if n >= 2 and len(A) <= max_rows:
            G = bench.cdd_generators(A, b)
            if len(G) and (G[:, 0] == 1).all():  # vertices only, no rays
                V = _vertices._checked_vertices(_vertices._drop_near_duplicates(G[:, 1:]), A, b)
                if V is not None:
                    c = V.mean(axis=0)
                    s = b - A @ c
                    if s.min() > FLAT_TOL and s.min() >= CHEAP_INTERIOR_RATIO * s.max():
                        P._cache.setdefault("cheap", (c, s))
                        if n == 2:  # segsets keeps 2-D vertices counter-clockwise
                            V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
                        return V
        return qhull_engine(P)  # anything cddlib's answer fails: segsets' own engine

    return qhull_engine, compute


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=401, help="interleaved runs per row")
    ap.add_argument("--max-rows", type=int, default=30, help="cddlib for sets up to this")
    args = ap.parse_args(argv)
    pytope_lib = bench.quiet(bench.pytope_library)
    if pytope_lib.error:
        print(f"pytope: SKIPPED — {pytope_lib.error}")
        return 0
    ours = bench.segsets_library()
    qhull_engine, cdd_compute = cdd_engine(args.max_rows)
    engines = {"qhull": qhull_engine, "cddlib": cdd_compute}
    print(f"median of {args.runs} interleaved runs, ms; cddlib for sets of ≤ {args.max_rows} rows")
    head = (
        f"{'operation':<30} {'segsets/qhull':>13} {'segsets/cddlib':>14} {'pytope':>8} "
        f"{'ratio qhull':>11} {'ratio cddlib':>12}"
    )
    print(head)
    print("-" * len(head))
    for name in ROWS:
        op, peer = ours.ops[name], pytope_lib.ops[name]
        samples: dict[str, list[float]] = {"qhull": [], "cddlib": [], "pytope": []}
        answers: dict[str, Any] = {}
        for _ in range(args.runs):
            for key in samples:
                _value._compute_vertices = engines.get(key, qhull_engine)
                run = peer if key == "pytope" else op
                t0 = time.perf_counter()
                answers[key] = bench.quiet(lambda run=run: run.run(*run.setup()))
                samples[key].append(time.perf_counter() - t0)
        _value._compute_vertices = qhull_engine
        m = {k: 1e3 * statistics.median(v) for k, v in samples.items()}
        same = bench.same_answer(op.answer(answers["qhull"]), op.answer(answers["cddlib"]))
        print(
            f"{name:<30} {m['qhull']:>13.3f} {m['cddlib']:>14.3f} {m['pytope']:>8.3f} "
            f"{m['qhull'] / m['pytope']:>11.2f} {m['cddlib'] / m['pytope']:>12.2f}"
            f"{'' if same else '  (answers differ!)'}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
