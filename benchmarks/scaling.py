"""Scaling of the closed loop (segsets.sim) with the number of robots. A script, not a test.

Random formations of 50 … 1000 robots: groups of one leader and two followers (the last
group smaller when needed), goals on a grid 3 apart, every start within 3.5 (∞-norm) of its
target and at least 0.6 from every other start, so each start is in Θ_N for N = 10 (the
paper's h = 0.2, ‖u_e‖∞ <= 2.5, ρ = 0.1, λ = 0.65, r = r_min = 0.4, Q = 15 I leaders /
25 I followers, R = 10 I). Each formation runs a few steps with the paper's collision
avoidance (S = 4 slots), once per backend (``--solvers``, default Clarabel, today's path,
and DAQP).

Printed per size and backend, each with the 1-minute load average beside it (the machine is
shared: read every number with its load):

* mean and median wall time per step (everything: detection, slot filling, solves,
  bookkeeping; the MPC builds before the first step are excluded), and per robot;
* the share of the step spent inside the MPC calls;
* growth: the step time against that of the smallest size (linear is the ratio of sizes);
* ``cpu ms``: CPU time of this process per step (``time.process_time``, mean over the run).
  Wall time on a shared machine includes the time the process waits for a core; CPU time
  does not, so it estimates the step on a core of its own.

Then, on the *same* solve instances of the DAQP run (the errors the robots were fed, the
instances without collision slots, every robot's own controller), interleaved instance by
instance: the backend's whole ``FiniteTimeMPC.solve`` call (DAQP), the same call on the
Clarabel fast path, and the DAQP-with-reductions floor of ``benchmarks/mpc_solve.py`` (one
``daqp.Model`` per controller, reused; no segsets code in the call). Printed: median µs of
each, per-solve ratio to the floor, and the set-cost speedup of DAQP over Clarabel.

``--pool`` also measures whether two worker processes beat one on a step's solves, and
whether one Clarabel call on the block-diagonal QP of many robots beats one call each.

Goals (issue #16): 1000 robots, median step < h = 200 ms; per-robot solve within 1.5× of
the floor; growth 50 → 1000 at most 22×; set-cost fast path >= 3× faster than Clarabel.

Usage::

    python benchmarks/scaling.py [--sizes 50,100,200,500,1000] [--steps 5] [--seed 0]
                                 [--solvers clarabel,daqp] [--pool]
    python benchmarks/scaling.py --profile 200 --solvers daqp   # cProfile of one size
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from segsets.formation import parse_formation
from segsets.sim import _controller, formation_sets, simulate

H_STEP = 0.2


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def random_formation(
    n_robots: int, rng: np.random.Generator, *, horizon: int = 10, group_size: int = 3
) -> object:
    """A random formation of ``n_robots`` robots (see the module docstring)."""
    n_groups = math.ceil(n_robots / group_size)
    cols = math.ceil(math.sqrt(n_groups))
    goals = [(3.0 * (g % cols), 3.0 * (g // cols)) for g in range(n_groups)]
    starts: list[np.ndarray] = []
    cell: dict[tuple[int, int], list[np.ndarray]] = {}  # a grid of 0.6 cells: O(1) checks

    def free(p: np.ndarray) -> bool:
        ci, cj = int(p[0] // 0.6), int(p[1] // 0.6)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for q in cell.get((ci + di, cj + dj), ()):
                    if np.linalg.norm(p - q) < 0.6:
                        return False
        return True

    def place(centre: np.ndarray) -> np.ndarray:
        for _ in range(10_000):
            p = centre + rng.uniform(-3.5, 3.5, 2)
            if free(p):
                starts.append(p)
                cell.setdefault((int(p[0] // 0.6), int(p[1] // 0.6)), []).append(p)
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
            "dynamics": {"h": H_STEP},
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


def controllers(fm, sets, solver: str) -> list:
    """Each robot's controller as simulate builds it (shared by identical data)."""
    return [
        _controller(fm.system, sets[rb.id], rb.Q, rb.R, fm.horizon, fm.cost, 4, solver=solver)
        for rb in fm.robots
    ]


def run(fm, sets, steps: int, solver: str) -> dict:
    f = replace(fm, solver=solver)
    t0 = time.perf_counter()
    simulate(f, steps=1, sets=sets)  # builds (and caches) the controllers
    t_build = time.perf_counter() - t0
    c0 = time.process_time()
    res = simulate(f, steps=steps, sets=sets)
    cpu = (time.process_time() - c0) / steps
    st = np.asarray(res.step_time)
    return {
        "res": res,
        "cpu_ms": 1e3 * cpu,
        "build_s": t_build,
        "mean_ms": 1e3 * st.mean(),
        "median_ms": 1e3 * float(np.median(st)),
        "solve_share": float(res.solve_time.sum() / st.sum()),
        "slots": float((res.n_constraints > 0).mean()),
        "fallbacks": res.n_fallbacks,
        "load": os.getloadavg()[0],
    }


def same_instances(fm, sets, res, *, limit: int = 600, seed: int = 0) -> dict:
    """Time DAQP backend, Clarabel fast path and the floor on the same slot-free instances."""
    from mpc_solve import daqp_method

    ours = controllers(fm, sets, "daqp")
    clar = controllers(fm, sets, "clarabel")
    floors: dict[int, object] = {}
    T, n = res.n_constraints.shape
    cand = [(k, i) for k in range(T) for i in range(n) if res.n_constraints[k, i] == 0]
    rng = np.random.default_rng(seed)
    if len(cand) > limit:
        cand = [cand[j] for j in sorted(rng.choice(len(cand), limit, replace=False))]
    t = {"daqp": [], "clarabel": [], "floor": []}
    dev = 0.0
    for k, i in cand:
        e0 = np.asarray(res.fed[k, i])
        a, b = ours[i], clar[i]
        key = id(a)
        if key not in floors:
            rb = fm.robots[i]
            floors[key] = daqp_method(
                fm.system, a.Omega, a.Phi, fm.cost, True, Q=rb.Q, R=rb.R, N=fm.horizon
            )
        fl = floors[key]
        t0 = time.perf_counter()
        sa = a.solve(e0)
        t1 = time.perf_counter()
        sb = b.solve(e0)
        t2 = time.perf_counter()
        fl(e0)
        t3 = time.perf_counter()
        t["daqp"].append(t1 - t0)
        t["clarabel"].append(t2 - t1)
        t["floor"].append(t3 - t2)
        if sa.ok and sb.ok:
            dev = max(dev, abs(sa.V - sb.V) / max(1.0, abs(sb.V)))
    med = {k_: 1e6 * float(np.median(v)) for k_, v in t.items()}
    med["count"] = len(cand)
    med["max_rel_dV"] = dev
    med["load"] = os.getloadavg()[0]
    return med


def pool_measurement(fm, sets, res, *, reps: int = 3) -> None:
    """Two processes vs one on one step's solves; one block-diagonal Clarabel call vs many."""
    import concurrent.futures as cf

    import clarabel
    import scipy.sparse as sp

    n = res.n_constraints.shape[1]
    k = res.n_constraints.shape[0] - 1
    E0 = np.asarray(res.fed[k])
    ctrl = controllers(fm, sets, "daqp")

    def seq() -> float:
        t0 = time.perf_counter()
        for i in range(n):
            ctrl[i].solve(E0[i])
        return time.perf_counter() - t0

    best_seq = min(seq() for _ in range(reps))
    global _POOL_STATE
    _POOL_STATE = (fm, sets, E0)
    ctx = __import__("multiprocessing").get_context("fork")
    with cf.ProcessPoolExecutor(2, mp_context=ctx, initializer=_pool_init) as ex:
        list(ex.map(_pool_solve, [range(0, 1), range(1, 2)]))  # warm the workers
        halves = [range(0, n // 2), range(n // 2, n)]
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            list(ex.map(_pool_solve, halves))
            times.append(time.perf_counter() - t0)
    best_pool = min(times)
    print(
        f"  one step's {n} solves (no slots), DAQP: one process {1e3 * best_seq:.1f} ms, "
        f"two worker processes {1e3 * best_pool:.1f} ms "
        f"({best_seq / best_pool:.2f}x; {load()}; includes sending e0 and returning plans)"
    )
    # batching: one Clarabel call on the block-diagonal QP of the leaders' problems
    lead = [i for i, rb in enumerate(fm.robots) if rb.role == "leader"]
    fps = [controllers(fm, sets, "clarabel")[i] for i in lead]
    fp0 = fps[0]._fast
    same = [i for i, c in zip(lead, fps) if c is fps[0]]
    if fp0 is None or len(same) < 2:
        print("  batching: skipped (no shared Clarabel fast path)")
        return
    qs, bs = [], []
    for i in same:
        th = fp0._theta_fast(fps[0], E0[i], None, None)
        qs.append(fp0.qc + fp0.Mq_f @ th)
        bs.append(fp0.bc + fp0.Mb_f @ th)
    A1 = sp.csc_matrix((fp0.Avals, fp0.A_indices, fp0.A_indptr), shape=fp0.A_shape)
    m = len(same)
    P = sp.block_diag([fp0.P] * m, format="csc")
    A = sp.block_diag([A1] * m, format="csc")
    cones = list(fp0.cones) * m
    t0 = time.perf_counter()
    s = clarabel.DefaultSolver(P, np.concatenate(qs), A, np.concatenate(bs), cones, fp0.settings)
    out = s.solve()
    t_batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in same:
        fps[0].solve(E0[i], path="auto")
    t_each = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in same:
        ctrl[i].solve(E0[i])
    t_daqp = time.perf_counter() - t0
    print(
        f"  batching {m} leaders' QPs: one block-diagonal Clarabel call {1e3 * t_batch:.1f} ms "
        f"({out.status}), one Clarabel call each {1e3 * t_each:.1f} ms, one DAQP call each "
        f"{1e3 * t_daqp:.1f} ms ({load()})"
    )


def warm_vs_cold(*, runs: int = 30, steps: int = 12, seed: int = 1) -> None:
    """DAQP started from the shifted previous plan against a cold start, same instances.

    The paper's leader and a follower-like weight (N = 10, ρ = 0.1), closed loops from
    random starts; at every step both solves are timed (whole ``FiniteTimeMPC.solve``).
    """
    from types import SimpleNamespace

    from segsets import Polytope
    from segsets.mpc import FiniteTimeMPC
    from segsets.step import Memory, robot_step, shifted

    U = Polytope.cube(2, 2.5)
    sys_ = SimpleNamespace(A=np.eye(2), B=0.2 * np.eye(2), U=U, E=Polytope.cube(2, 50.0))
    for cost in ("set", "literal"):
        mpc = FiniteTimeMPC(
            sys_,
            Polytope.cube(2, 0.1),
            U,
            15 * np.eye(2),
            10 * np.eye(2),
            10,
            solver="daqp",
            cost=cost,
        )
        rng = np.random.default_rng(seed)
        stats: dict[str, list] = {"warm": [], "cold": []}
        for _ in range(runs):
            e = rng.uniform(-4.9, 4.9, 2)
            mem = Memory()
            for k in range(steps):
                out = robot_step(mpc, e, mem, k=k, hold_input=np.zeros(2), first=k == 0)
                up = mem.u_next if cost == "literal" else None
                for name, ws in (("warm", shifted(mem, k, mpc.N)), ("cold", None)):
                    t0 = time.perf_counter()
                    sol = mpc.solve(e, u_prev=up, warm_start=ws)
                    stats[name].append((sol.iterations, time.perf_counter() - t0))
                mem = out.memory
                e = e + 0.2 * out.u_e
        w, c = np.array(stats["warm"]), np.array(stats["cold"])
        print(
            f"  warm start, {cost} cost: {w[:, 0].mean():.1f} iterations, "
            f"{1e6 * np.median(w[:, 1]):.1f} us; cold: {c[:, 0].mean():.1f} iterations, "
            f"{1e6 * np.median(c[:, 1]):.1f} us ({load()})"
        )


_POOL_STATE: tuple | None = None
_POOL_CTRL: list | None = None


def _pool_init() -> None:
    global _POOL_CTRL
    fm, sets, _ = _POOL_STATE
    _POOL_CTRL = controllers(fm, sets, "daqp")


def _pool_solve(idx: range) -> list:
    _, _, E0 = _POOL_STATE
    return [_POOL_CTRL[i].solve(E0[i]).E for i in idx]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--sizes", default="50,100,200,500,1000")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--solvers", default="clarabel,daqp")
    ap.add_argument("--instances", type=int, default=600, help="same-instance timings per size")
    ap.add_argument("--pool", action="store_true", help="measure a process pool and batching")
    ap.add_argument("--warm", action="store_true", help="measure DAQP's warm start")
    ap.add_argument("--profile", type=int, default=None, metavar="N_ROBOTS")
    a = ap.parse_args()
    solvers = a.solvers.split(",")
    if a.profile:
        import cProfile
        import pstats

        fm = replace(random_formation(a.profile, np.random.default_rng(a.seed)), solver=solvers[-1])
        sets = formation_sets(fm)
        simulate(fm, steps=1, sets=sets)
        pr = cProfile.Profile()
        pr.enable()
        simulate(fm, steps=a.steps, sets=sets)
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(25)
        return
    sizes = [int(s) for s in a.sizes.split(",")]
    if a.warm:
        print("DAQP warm start from the shifted plan vs cold start (same instances):")
        warm_vs_cold()
    print(
        f"closed loop, {a.steps} steps, N = 10, S = 4, paper avoidance on; "
        f"{os.cpu_count()} CPUs; every line carries the 1-min load average it was measured at"
    )
    print(
        f"{'robots':>6} {'solver':>8} {'ms/step':>8} {'median':>8} {'ms/robot':>8} "
        f"{'in solves':>9} {'w/ slots':>8} {'fallbk':>6} {'growth':>7} {'cpu ms':>7} {'load':>5}"
    )
    rows: dict[tuple[int, str], dict] = {}
    same: dict[int, dict] = {}
    for n in sizes:
        fm = random_formation(n, np.random.default_rng(a.seed))
        sets = formation_sets(fm)
        for solver in solvers:
            r = run(fm, sets, a.steps, solver)
            rows[(n, solver)] = r
            base = rows.get((sizes[0], solver))
            g = "" if n == sizes[0] else f"{r['median_ms'] / base['median_ms']:.1f}x"
            print(
                f"{n:>6} {solver:>8} {r['mean_ms']:>8.1f} {r['median_ms']:>8.1f} "
                f"{r['median_ms'] / n:>8.3f} {100 * r['solve_share']:>8.0f}% "
                f"{100 * r['slots']:>7.0f}% {r['fallbacks']:>6} {g:>7} {r['cpu_ms']:>7.1f} "
                f"{r['load']:>5.2f}",
                flush=True,
            )
        if "daqp" in solvers:
            same[n] = same_instances(fm, sets, rows[(n, "daqp")]["res"], limit=a.instances)
        if a.pool and n == sizes[-1] and "daqp" in solvers:
            print(f"process pool / batching at {n} robots:")
            pool_measurement(fm, sets, rows[(n, "daqp")]["res"])
    if same:
        print(
            "same instances (slot-free solves of the DAQP run), median µs per call: "
            "whole FiniteTimeMPC.solve on DAQP and on Clarabel, and the DAQP floor"
        )
        print(
            f"{'robots':>6} {'count':>6} {'daqp':>8} {'clarabel':>9} {'floor':>7} "
            f"{'daqp/floor':>10} {'clar/daqp':>9} {'max|dV|/V':>10} {'load':>5}"
        )
        for n, m in same.items():
            print(
                f"{n:>6} {m['count']:>6} {m['daqp']:>8.1f} {m['clarabel']:>9.1f} "
                f"{m['floor']:>7.1f} {m['daqp'] / m['floor']:>10.2f} "
                f"{m['clarabel'] / m['daqp']:>9.2f} {m['max_rel_dV']:>10.1e} {m['load']:>5.2f}"
            )
    print("goals:")
    big, small = sizes[-1], sizes[0]
    for solver in solvers:
        if (big, solver) in rows:
            c, ld = rows[(big, solver)]["cpu_ms"], rows[(big, solver)]["load"]
            print(
                f"  {solver}: {big} robots CPU time per step {c:.0f} ms (an estimate of the "
                f"step on an unshared core; goal < {1e3 * H_STEP:.0f} ms: "
                f"{'met' if c < 1e3 * H_STEP else 'NOT met'}) [load {ld:.2f}]"
            )
    for solver in solvers:
        if (big, solver) in rows:
            t = rows[(big, solver)]["median_ms"]
            v = "met" if t < 1e3 * H_STEP else "NOT met"
            print(
                f"  {solver}: {big} robots median step {t:.0f} ms (goal < {1e3 * H_STEP:.0f} ms): "
                f"{v} [load {rows[(big, solver)]['load']:.2f}]"
            )
        if (big, solver) in rows and (small, solver) in rows:
            lin = big / small
            lim = 1.1 * lin
            for what, key in (("median wall", "median_ms"), ("CPU", "cpu_ms")):
                gr = rows[(big, solver)][key] / rows[(small, solver)][key]
                print(
                    f"  {solver}: growth {small} -> {big} ({what} time per step): {gr:.1f}x "
                    f"(linear {lin:.0f}x, goal <= {lim:.0f}x): {'met' if gr <= lim else 'NOT met'}"
                )
    if same:
        m = same[big] if big in same else next(iter(same.values()))
        r = m["daqp"] / m["floor"]
        s_ = m["clarabel"] / m["daqp"]
        print(
            f"  per-robot solve / floor: {r:.2f}x (goal <= 1.5x): "
            f"{'met' if r <= 1.5 else 'NOT met'} [load {m['load']:.2f}]"
        )
        print(
            f"  set-cost fast path (DAQP) vs Clarabel path: {s_:.2f}x faster (goal >= 3x): "
            f"{'met' if s_ >= 3 else 'NOT met'} [load {m['load']:.2f}]"
        )


if __name__ == "__main__":
    main()
