"""How far *any* one-step descent certificate can go (issue #12): a lower bound on its τ.

A script, not a test::

    python benchmarks/certify_limit.py [--seed 0] [--index 5 53 189] [--grid 60] [--rays 300]

(the kept rotation of :func:`kept_rotation` first, then the drawn instances by index).

The ladder bounds of ``segsets.bound`` (``ladder``, ``value_ladder``) are certificates of one
kind: they know an upper bound on V*(e[0]) and, at each step, only the two facts
``V*(e[k+1]) <= V*(e[k]) − dist_Q(e[k+1], Ω)²`` and "V*(e[k+1]) = w", with V* itself
(however exactly it is known). Whatever levels they use, their worst case is then a
sequence ``w_0 = V*(e[0]) > w_1 > …`` with ``w_{k+1} + m(w_{k+1}) <= w_k``, where

    m(w) = inf { dist_Q(x, Ω)² : x ∈ Θ_N, V*(x) >= w },

and they cannot prove arrival before such a sequence is forced to 0. Replacing the infimum
by the minimum over sampled points x gives ``m̂ >= m``, so every sequence allowed by m̂ is
allowed by m: the longest sequence under m̂ (the greedy ``w_{k+1} = max{w : w + m̂(w) <= w_k}``
over the sampled values) has T steps, and **no certificate of this kind gives fewer than
T + 1 steps**. V* and the distances are float solver values (Clarabel at 1e-9), so this is a
computation, not a certificate; it shows where the 1.5×/3× goals are out of reach for the
whole kind, and that the rest needs the dynamics (multi-step costs), not better levels.

Instances are those of ``benchmarks/certify.py`` (same seed, same draws), by index, after
the kept rotation of :func:`kept_rotation`. Measured (``--grid 120 --rays 400``): the kept
rotation τ_obs = 7, bound 26 (3.71×); instance 5 (double integrator, N = 3) τ_obs = 3, bound 8
(2.67×); instance 189 (double integrator, N = 4, the worst ratio of the benchmark) τ_obs = 4,
bound 13 (3.25×); instance 53 (one-input rotation) τ_obs = 2, bound 5 (2.5×).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from certify import draw_instance  # noqa: E402

from segsets.bound import nominal_run  # noqa: E402
from segsets.mpc import FiniteTimeMPC  # noqa: E402
from segsets.polytope import Polytope  # noqa: E402
from segsets.sets import controllable_set  # noqa: E402


def q_dist_sq(Omega: Polytope, Q: np.ndarray, x: np.ndarray) -> float:
    """``min_{y ∈ Ω} (x − y)ᵀ Q (x − y)`` (a small QP, by scipy's SLSQP from the centre)."""
    from scipy.optimize import minimize

    c = Omega.vertices.mean(axis=0)
    res = minimize(
        lambda y: float((x - y) @ Q @ (x - y)),
        c,
        jac=lambda y: -2.0 * Q @ (x - y),
        constraints=[
            {"type": "ineq", "fun": lambda y: Omega.b - Omega.A @ y, "jac": lambda y: -Omega.A}
        ],
        method="SLSQP",
        options={"ftol": 1e-13, "maxiter": 200},
    )
    return float(res.fun)


def samples(inst: dict, *, grid: int, rays: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Points of Θ_N (a grid in 2-D, points along random rays otherwise) with V* and dist²."""
    s, ds, N = inst["system"], inst["ds"], inst["N"]
    TN = controllable_set(s, ds.Omega, N)
    mpc = FiniteTimeMPC(s, ds.Omega, ds.phi, inst["Q"], inst["R"], N)
    if s.n == 2:
        V = TN.vertices
        lo, hi = V.min(axis=0), V.max(axis=0)
        g = np.stack(np.meshgrid(*[np.linspace(lo[i], hi[i], grid) for i in range(2)]), -1)
        pts = g.reshape(-1, 2)
    else:
        rng = np.random.default_rng(seed)
        c = ds.Omega.vertices.mean(axis=0)
        d = rng.normal(size=(rays, s.n))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        out = []
        for di in d:
            ad = TN.A @ di
            t1 = float(((TN.b - TN.A @ c)[ad > 0] / ad[ad > 0]).min())
            out += [c + t * di for t in np.linspace(0, t1, 40)[1:]]
        pts = np.array(out)
    pts = pts[TN.contains(pts, tol=0.0)]
    vals, dist = [], []
    Qs = 0.5 * (inst["Q"] + inst["Q"].T)
    for x in pts:
        sol = mpc.solve(x)
        if not sol.ok:
            continue
        vals.append(float(sol.V))
        dist.append(q_dist_sq(ds.Omega, Qs, x))
    return np.array(vals), np.array(dist)


def ideal_steps(V0: float, vals: np.ndarray, dist: np.ndarray, *, tiny: float = 1e-9) -> int:
    """T + 1 for the longest sequence under the sampled m̂ (see the module docstring)."""
    order = np.argsort(vals)
    w = vals[order]
    # m̂(w_i) = min dist over samples with V* >= w_i: a suffix minimum
    m = np.minimum.accumulate(dist[order][::-1])[::-1]
    keep = w > tiny
    w, m = w[keep], m[keep]
    v, T = V0, 0
    while True:
        ok = w + m <= v
        if not ok.any():
            return T + 1  # no sampled w > 0 fits: the sequence can stop at 0 after T steps
        v = float(w[ok].max())
        T += 1


def kept_rotation() -> dict:
    """The kept instance where no one-step descent certificate is within 3× τ_observed.

    A = 1.02·Rot(0.3), one input B = (0, 0.3)ᵀ, |u| <= 1, E = [−30, 30]², Ω for ρ = 0.3,
    λ = 0.9 around 0; Q = [[2, 0.5], [0.5, 1]], R = 1, N = 7; e0 on the ray (1, 0) from Ω's
    centre, 90% of the way from Θ_5 to Θ_6. τ_observed = 7; with a 120 × 120 grid the bound of
    :func:`ideal_steps` is 26 (3.7×), with 60 × 60 already 24 (notebook
    ``theorem1_proof_check.py``, "How far any one-step descent can go").
    """
    from segsets.sets import LinearSystem, controllable_sets, desired_sets

    th = 0.3
    A = 1.02 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    system = LinearSystem(
        A, np.array([[0.0], [0.3]]), Polytope.cube(1, 1.0), Polytope.cube(2, 30.0)
    )
    ds = desired_sets(system, np.zeros(2), 0.3, 0.9)
    N = 7
    layers = controllable_sets(system, ds.Omega, N)
    c, d = ds.Omega.vertices.mean(axis=0), np.array([1.0, 0.0])

    def exit_t(P: Polytope) -> float:
        ad = P.A @ d
        return float(((P.b - P.A @ c)[ad > 1e-12] / ad[ad > 1e-12]).min())

    t5, t6 = exit_t(layers[4]), exit_t(layers[5])
    e0 = c + (t5 + 0.9 * (t6 - t5)) * d
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    return dict(family="rotation1", system=system, ds=ds, Q=Q, R=np.eye(1), N=N, e0=e0)


def report(i: int | str, inst: dict, *, grid: int, rays: int) -> int:
    """Print and return the lower bound of :func:`ideal_steps` for one instance."""
    s, ds = inst["system"], inst["ds"]
    mpc = FiniteTimeMPC(s, ds.Omega, ds.phi, inst["Q"], inst["R"], inst["N"])
    run = nominal_run(mpc, inst["e0"], omega=ds.Omega, max_steps=300)
    vals, dist = samples(inst, grid=grid, rays=rays)
    T = ideal_steps(float(run.values[0]), vals, dist)
    print(
        f"instance {i} ({inst['family']}, N = {inst['N']}): τ_obs = {run.tau}, "
        f"V*(e0) = {run.values[0]:.4g}; any one-step descent certificate >= {T} steps "
        f"({T / run.tau:.2f}× τ_obs; {len(vals)} samples)"
    )
    return T


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--index", type=int, nargs="*", default=[5, 53, 189])
    p.add_argument("--grid", type=int, default=60, help="grid points per axis (2-D)")
    p.add_argument("--rays", type=int, default=300, help="rays (n > 2)")
    a = p.parse_args(argv)
    report("kept rotation", kept_rotation(), grid=a.grid, rays=a.rays)
    rng = np.random.default_rng(a.seed)
    insts = [draw_instance(rng) for _ in range(max(a.index) + 1)] if a.index else []
    for i in a.index:
        report(i, insts[i], grid=a.grid, rays=a.rays)
    return 0


if __name__ == "__main__":
    sys.exit(main())
