"""Scaling of the closed loop (segsets.sim) with the number of robots. A script, not a test.

Random formations of 5, 20, 50, 100, 200 robots: groups of one leader and two followers
(the last group smaller when needed), goals on a grid 3 apart, every start within 3.5
(∞-norm) of its target and at least 0.6 from every other start, so each start is in
Θ_N for N = 10 (the paper's h = 0.2, ‖u_e‖∞ <= 2.5, ρ = 0.1, λ = 0.65, r = r_min = 0.4,
Q = 15 I leaders / 25 I followers, R = 10 I). Each formation runs a fixed number of steps
with collision avoidance on (S = 4 slots). Printed per size: mean and median wall time per
step (everything: detection, slot filling, solves, bookkeeping; the MPC builds before the
first step are excluded and shown separately), the share spent inside the MPC calls, the
collision slots in use, and the growth ratio to the previous size.

Goals: linear growth (200 robots <= 4.5× the time of 50) and < 150 ms per step at 100
robots on a 2-core machine.

Usage::

    python benchmarks/scaling.py [--steps 30] [--sizes 5,20,50,100,200] [--seed 0]
    python benchmarks/scaling.py --profile 100     # cProfile of one size, top 25 entries
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from segsets.formation import parse_formation
from segsets.sim import formation_sets, simulate


def random_formation(
    n_robots: int, rng: np.random.Generator, *, horizon: int = 10, group_size: int = 3
) -> object:
    """A random formation of ``n_robots`` robots (see the module docstring)."""
    n_groups = math.ceil(n_robots / group_size)
    cols = math.ceil(math.sqrt(n_groups))
    goals = [(3.0 * (g % cols), 3.0 * (g // cols)) for g in range(n_groups)]
    starts: list[np.ndarray] = []

    def place(centre: np.ndarray) -> np.ndarray:
        for _ in range(10_000):
            p = centre + rng.uniform(-3.5, 3.5, 2)
            if all(np.linalg.norm(p - q) >= 0.6 for q in starts):
                starts.append(p)
                return p
        raise RuntimeError("could not place a start; enlarge the arena")

    robots, groups = [], []
    rid = 1
    left = n_robots
    for g in range(n_groups):
        size = min(group_size, left)
        left -= size
        lead = rid
        xl = place(np.asarray(goals[g]))
        robots.append({"id": lead, "position": xl.tolist(), "Q": 15.0, "R": 10.0})
        rid += 1
        fol = []
        for _ in range(size - 1):
            xf = place(xl)
            robots.append({"id": rid, "position": xf.tolist(), "Q": 25.0, "R": 10.0})
            fol.append(rid)
            rid += 1
        groups.append({"leader": lead, "goal": list(goals[g]), "followers": fol})
    span = 3.0 * cols + 10.0
    return parse_formation(
        {
            "scenario": {"name": f"random_{n_robots}"},
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": span},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": horizon, "cost": "set"},
            "formation": {"r": 0.4, "r_min": 0.4},
            # the paper's on-demand scheme with S = 4 slots, as measured in the README (new
            # formation files default to "safe"; benchmarks/avoidance.py compares the schemes)
            "avoidance": {"scheme": "paper"},
            "groups": groups,
            "robots": robots,
        }
    )


def run(n: int, steps: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    fm = random_formation(n, rng)
    t0 = time.perf_counter()
    sets = formation_sets(fm)
    t_sets = time.perf_counter() - t0
    # warm-up: builds (and caches) the controllers, so that setup is not in the timing
    t0 = time.perf_counter()
    simulate(fm, steps=1, sets=sets)
    t_build = time.perf_counter() - t0
    res = simulate(fm, steps=steps, sets=sets)
    st = np.asarray(res.step_time)
    return {
        "n": n,
        "sets_s": t_sets,
        "build_s": t_build,
        "mean_ms": 1e3 * st.mean(),
        "median_ms": 1e3 * float(np.median(st)),
        "solve_share": float(res.solve_time.sum() / st.sum()),
        "slots": float((res.n_constraints > 0).mean()),
        "fallbacks": res.n_fallbacks,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--sizes", default="5,20,50,100,200")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", type=int, default=None, metavar="N_ROBOTS")
    a = ap.parse_args()
    if a.profile:
        import cProfile
        import pstats

        rng = np.random.default_rng(a.seed)
        fm = random_formation(a.profile, rng)
        sets = formation_sets(fm)
        simulate(fm, steps=1, sets=sets)
        pr = cProfile.Profile()
        pr.enable()
        simulate(fm, steps=a.steps, sets=sets)
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(25)
        return
    sizes = [int(s) for s in a.sizes.split(",")]
    rows = [run(n, a.steps, a.seed) for n in sizes]
    print(f"closed loop, {a.steps} steps, N = 10, S = 4, collision avoidance on")
    print(
        f"{'robots':>6} {'ms/step':>9} {'median':>8} {'ms/robot':>9} {'in solves':>9} "
        f"{'w/ slots':>8} {'fallbk':>6} {'growth':>7} {'setup s':>8}"
    )
    prev = None
    for r in rows:
        g = "" if prev is None else f"{r['mean_ms'] / prev['mean_ms']:.2f}x"
        print(
            f"{r['n']:>6} {r['mean_ms']:>9.1f} {r['median_ms']:>8.1f} "
            f"{r['mean_ms'] / r['n']:>9.3f} {100 * r['solve_share']:>8.0f}% "
            f"{100 * r['slots']:>7.0f}% {r['fallbacks']:>6} {g:>7} "
            f"{r['sets_s'] + r['build_s']:>8.1f}"
        )
        prev = r
    by = {r["n"]: r for r in rows}
    if 50 in by and 200 in by:
        ratio = by[200]["mean_ms"] / by[50]["mean_ms"]
        verdict = "met" if ratio <= 4.5 else "MISSED"
        print(f"200 vs 50 robots: {ratio:.2f}x (goal <= 4.5x: {verdict})")
    if 100 in by:
        t = by[100]["mean_ms"]
        print(f"100 robots: {t:.1f} ms per step (goal < 150 ms: {'met' if t < 150 else 'MISSED'})")


if __name__ == "__main__":
    main()
