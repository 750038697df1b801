"""Fallbacks at 200 robots: the paper scheme against the safe one (issue #13). A script.

    python benchmarks/avoidance_fallbacks.py [--robots 200] [--steps 30] [--seed 0]

The formation is ``benchmarks/scaling.py``'s (groups of a leader and two followers,
starts within 3.5 of their targets, r = r_min = 0.4, N = 10), the one on which the issue
counted 362 fallback events in 30 steps with the paper's scheme. Each scheme runs the same
steps on it; printed: fallback events ((step, robot) pairs without a plan of that step:
shifted tail, hold, or committed trajectory), their ratio, pair violations by the exact
certificate, and the wall time per step. Ratios are against the paper scheme run in the
same process.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from scaling import random_formation  # noqa: E402

from segsets.avoidance import certify_safety  # noqa: E402
from segsets.sim import formation_sets, simulate  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=200)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    fm = random_formation(a.robots, np.random.default_rng(a.seed))
    sets = formation_sets(fm)
    rows = {}
    for scheme, planning in (("paper", None), ("safe", "sequential"), ("safe", "simultaneous")):
        f = dataclasses.replace(fm, avoidance=scheme)
        if planning is not None:
            f = dataclasses.replace(f, avoidance_planning=planning)
        t0 = time.perf_counter()
        res = simulate(f, sets=sets, steps=a.steps)
        wall = time.perf_counter() - t0
        cert = certify_safety(res.positions, res.ids, f.r_min, ())
        name = scheme if planning is None else f"{scheme} ({planning})"
        rows[name] = (res.n_fallbacks, cert.pair_violations, cert.min_pair_distance, wall)
        print(
            f"{name}: {res.n_fallbacks} fallbacks, {cert.pair_violations} pair violations "
            f"[{wall:.0f} s]",
            file=sys.stderr,
            flush=True,
        )
    base = rows["paper"][0]
    print(
        f"\n{a.robots} robots, {a.steps} steps (seed {a.seed}), benchmarks/scaling.py's formation\n"
    )
    print("| scheme | fallbacks | paper / this | pair violations | min distance | s / step |")
    print("|---|---|---|---|---|---|")
    for name, (fb, viol, md, wall) in rows.items():
        ratio = "1×" if name == "paper" else (f"{base / fb:.1f}×" if fb else "no fallback")
        per = wall / a.steps
        print(f"| {name} | {fb} | {ratio} | {viol} | {md:.3f} | {per:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
