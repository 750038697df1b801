"""Who makes no progress under the safe scheme, and where: a breakdown of the stretches of
:func:`segsets.metrics.no_progress` on the development formations.

    python benchmarks/no_progress.py [--set large|small|all] [--layouts uniform,reflect]
                                     [--steps 150] [--jobs 2] [--roundabout crowded|auto|off]

Runs ``benchmarks/avoidance_sweep.py``'s formations under the safe scheme and prints, per
layout: the stretches and the steps in them, how many are followers', the median distance
to the robot's target where a stretch begins and how many begin within 1 m of it, and for
the followers' stretches how far the follower stands from its leader, whether it is on the
side of its slot (within 90° of the leader → slot direction) and whether its leader is
still outside its Ω_e. The README's session-10 breakdown comes from this script.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avoidance import ROUNDABOUT_MODES, random_formation, with_roundabout
from avoidance_sweep import LAYOUTS, SETS

from segsets.metrics import no_progress
from segsets.sim import simulate


def _stretches(job: tuple[int, int, str, int, str]) -> list[dict]:
    """Every stretch of one formation's safe run, with where it begins."""
    n, seed, layout, steps, roundabout = job
    fm, sets = random_formation(n, seed, layout)
    fm = with_roundabout(fm, roundabout)
    res = simulate(fm, sets=sets, avoidance="safe", max_steps=steps)
    pos = {int(r): i for i, r in enumerate(res.ids)}
    rows = []
    for s in no_progress(res):
        i, k = pos[s.robot], s.first
        p = res.positions[k, i]
        row = {
            "layout": layout,
            "n": n,
            "steps": s.steps,
            "follower": res.roles[i] == "follower",
            "to_target": float(np.linalg.norm(res.errors[k, i] - res.e_s[i])),
        }
        if row["follower"]:
            lead = pos[int(res.leaders[i])]
            q = p - res.positions[k, lead]  # the follower seen from its leader
            slot = -res.e_s[i]  # where its slot is, seen from the leader
            row["from_leader"] = float(np.linalg.norm(q))
            row["slot_side"] = bool(q @ slot > 0)
            row["leader_moving"] = not bool(res.in_omega(k)[lead])
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", choices=sorted(SETS), default="large")
    ap.add_argument("--layouts", default=",".join(LAYOUTS), help="comma-separated layouts")
    ap.add_argument("--steps", type=int, default=150, help="step cap per run")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--roundabout", choices=ROUNDABOUT_MODES, default="crowded")
    a = ap.parse_args(argv)
    layouts = [x.strip() for x in a.layouts.split(",") if x.strip()]
    if not layouts or any(x not in LAYOUTS for x in layouts):
        ap.error(f"--layouts: expected some of {', '.join(LAYOUTS)}, got {a.layouts!r}")
    if a.steps < 1 or a.jobs < 1:
        ap.error("--steps and --jobs: expected positive integers")
    jobs = [(n, s, lay, a.steps, a.roundabout) for lay in layouts for n, s in SETS[a.set]]
    with Pool(a.jobs) as pool:
        rows = [r for rs in pool.map(_stretches, jobs, chunksize=1) for r in rs]
    for lay in layouts:
        rs = [r for r in rows if r["layout"] == lay]
        print(f"{lay}: {len(rs)} stretches, {sum(r['steps'] for r in rs)} steps in them")
        if not rs:
            continue
        fol = [r for r in rs if r["follower"]]
        near = sum(r["to_target"] < 1.0 for r in rs)
        print(
            f"  followers' {len(fol)}, leaders' {len(rs) - len(fol)}; distance to target where "
            f"one begins: median {np.median([r['to_target'] for r in rs]):.2f} m, "
            f"{near} within 1 m"
        )
        if fol:
            d = Counter("0.4–1.2 m" if 0.4 <= r["from_leader"] <= 1.2 else "other" for r in fol)
            print(
                f"  followers: {d['0.4–1.2 m']} begin 0.4–1.2 m from the leader, "
                f"{sum(r['slot_side'] for r in fol)} on the side of their slot, "
                f"{sum(r['leader_moving'] for r in fol)} with the leader outside its Ω_e"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
