"""Benchmark: how tight and how fast the certified τ bounds are (issue #12).

A script, not a test::

    python benchmarks/certify.py [--instances 200] [--seed 0] [--skip-paper] [--levels 16]
                                 [--polygon 16]

1. **The paper scenario** (``scenarios/paper_simulation.toml`` at ``--horizon auto``): for
   every robot τ_observed (nominal closed loop), both certified bounds and their ratio to
   τ_observed; the wall time of certifying all five robots (``certify_formation`` without
   the observed runs is what ``segsets certify`` spends on certificates).
2. **A seeded random set** of ``--instances`` formations and starts, drawn from three
   families: the paper's integrator (A = I, B = hI, drawn h, u_max, ρ, λ, leader or
   follower slot, non-diagonal Q and R), a rotation-like A with one input, and a 4-D double
   integrator (about one instance in eight). Each start lies in an outer layer
   ``Θ_k ∖ Θ_{k−1}`` (k drawn in 1..N, a random direction from Ω's centre). Printed per
   bound and family: median, p90 and max of τ_certified/τ_observed, the instances with
   τ_observed > τ_certified (must be 0), and the time per certificate. The value ladder is
   asked for with ``value_levels="auto"``: it is built (2-D only) where the ladder exceeds
   1.5× min_steps ("not built" counts the others). The multi-step start block
   (``"multistep"``, F11 of ``segsets.multistep``) is built wherever a ladder is certified.
   ``--family`` certifies one family only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from segsets._progress import progress  # noqa: E402
from segsets.bound import LADDER, THEOREM1, VALUE_LADDER, certify, nominal_run  # noqa: E402
from segsets.errors import SegsetsError  # noqa: E402
from segsets.mpc import FiniteTimeMPC  # noqa: E402
from segsets.multistep import MULTISTEP  # noqa: E402
from segsets.polytope import Polytope  # noqa: E402
from segsets.sets import LinearSystem, controllable_sets, desired_sets, min_steps  # noqa: E402

METHODS = (THEOREM1, LADDER, VALUE_LADDER, MULTISTEP)
#: The best certified bound (``tau_certified``), reported beside the methods.
BEST = "tau_certified"


def _spd(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    M = rng.uniform(-1.0, 1.0, (n, n))
    return scale * (M @ M.T / n + 0.3 * np.eye(n))


def _ray_exit(P: Polytope, c: np.ndarray, d: np.ndarray) -> float:
    ad = P.A @ d
    pos = ad > 1e-12
    return float(((P.b - P.A @ c)[pos] / ad[pos]).min())


def draw_instance(rng: np.random.Generator) -> dict:
    """One random (system, sets, Q, R, N, e0), the start in an outer layer of Θ_N."""
    u = rng.uniform()
    if u < 0.5:
        family = "integrator"
        h = float(rng.choice([0.1, 0.2, 0.5]))
        system = LinearSystem.integrator(h, float(rng.uniform(0.5, 3.0)), 40.0)
        rho, lam = float(rng.uniform(0.05, 0.5)), float(rng.choice([0.65, 0.9]))
        N = int(rng.integers(2, 16))
        e_s = np.zeros(2)
        if rng.uniform() < 0.5:  # a follower's slot
            ang = rng.uniform(0, 2 * np.pi)
            e_s = rng.uniform(0.2, 1.0) * np.array([np.cos(ang), np.sin(ang)])
    elif u < 0.875:
        family = "rotation1"
        th, s = rng.uniform(0.15, 0.5), rng.uniform(0.95, 1.03)
        A = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        B = np.array([[0.0], [rng.uniform(0.2, 0.5)]])
        system = LinearSystem(A, B, Polytope.cube(1, 1.0), Polytope.cube(2, 40.0))
        rho, lam, N, e_s = float(rng.uniform(0.2, 0.5)), 0.9, int(rng.integers(2, 10)), np.zeros(2)
    else:
        family = "double4"
        h = float(rng.choice([0.4, 0.6]))
        A1 = np.array([[1.0, h], [0.0, 1.0]])
        B1 = np.array([[h * h / 2], [h]])
        Z, z = np.zeros((2, 2)), np.zeros((2, 1))
        system = LinearSystem(
            np.block([[A1, Z], [Z, A1]]),
            np.block([[B1, z], [z, B1]]),
            Polytope.cube(2, 1.0),
            Polytope.cube(4, 40.0),
        )
        rho, lam, N, e_s = float(rng.uniform(0.3, 0.6)), 0.9, int(rng.integers(2, 5)), np.zeros(4)
    n = system.n
    Q = _spd(rng, n, float(rng.choice([1.0, 15.0, 25.0])))
    R = _spd(rng, system.m, float(rng.choice([0.1, 1.0, 10.0])))
    ds = desired_sets(system, e_s, rho, lam)
    layer = int(rng.integers(1, N + 1))
    d = rng.normal(size=n)
    d /= np.linalg.norm(d)
    c = ds.Omega.vertices.mean(axis=0)
    layers = [ds.Omega, *controllable_sets(system, ds.Omega, layer)]
    t0, t1 = _ray_exit(layers[layer - 1], c, d), _ray_exit(layers[layer], c, d)
    e0 = c + (t0 + rng.uniform(0.2, 0.95) * (t1 - t0)) * d
    return dict(family=family, system=system, ds=ds, Q=Q, R=R, N=N, e0=e0)


def _stats(x: list[float]) -> str:
    if not x:
        return "n/a"
    a = np.asarray(x, float)
    return f"median {np.median(a):8.3f}  p90 {np.quantile(a, 0.9):8.3f}  max {a.max():10.3f}"


def paper(levels: int, polygon: int) -> None:
    from segsets.cli import certify_formation
    from segsets.formation import load_formation

    path = str(ROOT / "scenarios" / "paper_simulation.toml")
    t0 = time.perf_counter()
    out = certify_formation(path, "auto")
    wall = time.perf_counter() - t0
    # the certificates alone (no observed runs), with the CLI's shared witness cache
    fm = load_formation(path)
    cache: dict = {}
    t1 = time.perf_counter()
    for rb in fm.robots:
        ds = desired_sets(fm.system, rb.e_s, fm.rho, fm.lam)
        certify(
            fm.system,
            ds,
            rb.Q,
            rb.R,
            out["horizon"],
            rb.e0,
            cache=cache,
            levels=levels,
            polygon=polygon,
            value_levels="auto",
        )
    t_cert = time.perf_counter() - t1
    print(f"paper scenario, horizon N = {out['horizon']} (auto)")
    print(
        f"{'robot':>5} {'τ_obs':>6} {'min_steps':>9} {'theorem1':>9} {'ladder':>7} "
        f"{'multistep':>9} {'certified':>9} {'thm1/obs':>9} {'ladder/obs':>10} {'best/obs':>9}"
    )
    for r in out["robots"]:
        b = r["tau_bounds"]
        t1b, lb, obs = b[THEOREM1]["tau"], b[LADDER]["tau"], r["tau_observed"]
        mb = b.get(MULTISTEP, {}).get("tau")
        best = r["tau_certified"]
        print(
            f"{r['id']:>5} {obs:>6} {r['min_steps']:>9} {t1b:>9} {lb:>7} {mb!s:>9} {best:>9} "
            f"{t1b / obs:>9.1f} {lb / obs:>10.3f} {best / obs:>9.3f}"
        )
    print(
        f"certifying all five robots: {t_cert:.2f} s (segsets certify with observed runs: "
        f"{wall:.2f} s)\n"
    )


def random_set(
    n_inst: int, seed: int, levels: int, polygon: int, family: str | None = None
) -> None:
    rng = np.random.default_rng(seed)
    ratios: dict[str, list[float]] = {m: [] for m in (*METHODS, BEST)}
    fam_ratio: dict[tuple[str, str], list[float]] = {}
    violations = {m: 0 for m in (*METHODS, BEST)}
    uncertified = {m: 0 for m in (*METHODS, BEST)}
    not_built = {m: 0 for m in (*METHODS, BEST)}
    times, skipped = [], 0
    worst: tuple[float, str] = (0.0, "")
    with progress(total=n_inst, desc="random set", unit="instance") as bar:
        for i in range(n_inst):
            try:
                inst = draw_instance(rng)
            except SegsetsError as exc:  # a drawn Ω that does not exist: say so, draw on
                skipped += 1
                bar.update(1, skipped=skipped)
                print(f"  instance {i}: skipped ({type(exc).__name__}: {exc})", file=sys.stderr)
                continue
            if family is not None and inst["family"] != family:
                bar.update(1, skipped=skipped)
                continue
            s, ds = inst["system"], inst["ds"]
            t0 = time.perf_counter()
            cert = certify(
                s,
                ds,
                inst["Q"],
                inst["R"],
                inst["N"],
                inst["e0"],
                levels=levels,
                polygon=polygon,
                value_levels="auto",
            )
            times.append(time.perf_counter() - t0)
            mpc = FiniteTimeMPC(s, ds.Omega, ds.phi, inst["Q"], inst["R"], inst["N"])
            cap = 4 * max(cert.tau_certified or 0, 50)
            run = nominal_run(mpc, inst["e0"], omega=ds.Omega, max_steps=cap)
            obs = run.tau
            for m in (*METHODS, BEST):
                b = (
                    {"certified": cert.certified, "tau": cert.tau_certified}
                    if m == BEST
                    else cert.tau_bounds.get(m, {})
                )
                if m != BEST and m not in cert.tau_bounds:
                    not_built[m] += 1  # value_levels="auto" skipped it (or n != 2)
                    continue
                if not b.get("certified"):
                    uncertified[m] += 1
                    continue
                if obs is None or obs > b["tau"]:
                    violations[m] += 1
                    continue
                ratios[m].append(b["tau"] / max(obs, 1))
                fam_ratio.setdefault((inst["family"], m), []).append(b["tau"] / max(obs, 1))
            if cert.tau_certified is not None and obs:
                r = cert.tau_certified / obs
                if r > worst[0]:
                    worst = (
                        r,
                        f"{inst['family']} N={inst['N']} e0={np.round(inst['e0'], 3)}"
                        f" τ_obs={obs} τ_cert={cert.tau_certified} "
                        f"min_steps={min_steps(s, ds.Omega, inst['e0']).steps}",
                    )
            bar.update(1, skipped=skipped)
    done = len(times)
    print(f"random set: {done} instances (seed {seed}; {skipped} drawn sets skipped)")
    for m in (*METHODS, BEST):
        print(
            f"  {m:>19}: τ_cert/τ_obs {_stats(ratios[m])}   τ_obs > τ_cert: {violations[m]}"
            f"   not certified: {uncertified[m]}   not built: {not_built[m]}"
        )
    for (fam, m), r in sorted(fam_ratio.items()):
        print(f"  {fam:>10}, {m:>19} ({len(r):3d}): {_stats(r)}")
    print(f"  worst τ_certified ratio: {worst[0]:.3f} ({worst[1]})")
    print(
        f"  time per certificate: median {np.median(times):.3f} s, p90 "
        f"{np.quantile(times, 0.9):.3f} s, max {max(times):.3f} s"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--instances", type=int, default=200, help="size of the random set")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--levels", type=int, default=16, help="ladder levels")
    p.add_argument("--polygon", type=int, default=16, help="facets of the 2-D Q polygon")
    p.add_argument("--skip-paper", action="store_true")
    p.add_argument(
        "--family",
        choices=("integrator", "rotation1", "double4"),
        help="certify only this family's instances (the draws, and so the seeds, are unchanged)",
    )
    a = p.parse_args(argv)
    if not a.skip_paper:
        paper(a.levels, a.polygon)
    if a.instances > 0:
        random_set(a.instances, a.seed, a.levels, a.polygon, a.family)
    return 0


if __name__ == "__main__":
    sys.exit(main())
