"""Benchmark: one solve of the paper's per-robot QP (N = 10, the paper's leader).

A script, not a test::

    python benchmarks/mpc_solve.py [--instances 200] [--reps 3] [--seed 0] [--cost both]
                                   [--solver-tol 1e-9]

On the same random feasible instances (``e0`` uniform in the box 5.4, inside
Θ_10(Ω, U) = box 5.5; for the literal cost ``u_prev`` uniform in U) it times

* ``cvxpy``      — :meth:`FiniteTimeMPC.solve` with ``path="cvxpy"`` (``problem.solve`` with
  Clarabel, DPP cache warm);
* ``fast``       — :meth:`FiniteTimeMPC.solve` on the fast path (direct Clarabel);
* ``qpoases``    — CasADi's Opti stack (``Opti("conic")``) with qpOASES, called through
  ``opti.to_function`` (faster than ``opti.solve``, which is timed as ``qpoases-opti``);
* ``ipopt``      — CasADi's Opti stack with IPOPT (``to_function``), tol 1e-9;
* ``daqp``       — DAQP on the condensed QP (``E`` eliminated by (4); literal: ``U`` only;
  set: ``U, Y, V``), with DAQP's simple bounds for the boxes, one ``daqp.Model`` reused;
* ``daqp-red``   — the same with the reductions segsets applies (implied ``E`` rows left
  out; set cost: ``V`` dropped because ``U ⊆ Φ``), the floor.

Every call is timed whole, including the Python work of turning ``e0`` into solver data
and reading the solution back. Methods are interleaved instance by instance so that a
noisy machine affects all alike. Printed: median and p99 (µs), the ratio to the fast path,
the max deviation of the applied input ``u0`` from the fast path, and of the optimal value.

For the set cost the applied input is not unique where a coordinate of ``e0`` is within
one step of Ω (|e0_i| < 1: then u0_i anywhere in an interval gives the same cost), so the
deviation is also reported on the instances where it is unique (both |e0_i| >= 1.05).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Callable
from types import SimpleNamespace

import numpy as np

from segsets import Polytope
from segsets.mpc import FiniteTimeMPC, _implied_error_rows, stacked_prediction

N = 10
H_STEP, U_MAX, E_MAX, RHO, LAM = 0.2, 2.5, 50.0, 0.5, 0.65
Q = 15.0 * np.eye(2)  # the paper's Table II: Q_1 = 15 I, R_1 = 10 I (leader 1)
R = 10.0 * np.eye(2)


def leader() -> tuple[object, Polytope, Polytope, str]:
    """The paper's leader: sets from segsets.sets when it imports, else closed forms."""
    try:
        from segsets.sets import LinearSystem, desired_sets

        system = LinearSystem.integrator(H_STEP, U_MAX, E_MAX)
        ds = desired_sets(system, [0.0, 0.0], RHO, LAM)
        return system, ds.Omega, ds.phi, "segsets.sets.desired_sets"
    except Exception as exc:  # sets.py unfinished: the closed forms of the integrator
        U = Polytope.cube(2, U_MAX)
        system = SimpleNamespace(A=np.eye(2), B=H_STEP * np.eye(2), U=U, E=Polytope.cube(2, E_MAX))
        # Ω = box ρ is a λ-CIS ((1−λ)ρ <= h u_max); Φ = U ∩ box((1+λ)ρ/h) = U here
        phi_r = min(U_MAX, (1 + LAM) * RHO / H_STEP)
        return (
            system,
            Polytope.cube(2, RHO),
            Polytope.cube(2, phi_r),
            (f"closed forms (segsets.sets unavailable: {type(exc).__name__})"),
        )


def box_bounds(P: Polytope, *, strict: bool = True) -> tuple[np.ndarray, np.ndarray]:
    V = P.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    if strict and not P.equals(Polytope.box(lo, hi)):
        raise SystemExit("the benchmark's DAQP model needs box sets")
    return lo, hi


# ---------------------------------------------------------------------------- DAQP


def daqp_method(system, Omega, Phi, cost: str, reduced: bool, *, Q=Q, R=R, N=N) -> Callable | None:
    """DAQP on the condensed QP (see the module docstring); ``Q, R, N`` default to the
    paper leader's. Box sets are simple bounds; a set that is not a box (a follower's Φ)
    becomes rows (``benchmarks/scaling.py`` uses this as its floor)."""
    try:
        import daqp
    except ImportError:
        print("daqp not installed (pip install daqp): skipped")
        return None
    A, B = np.asarray(system.A), np.asarray(system.B)
    n, m = B.shape
    Ups, Psi = stacked_prediction(A, B, N)
    Qs, Rs = np.kron(np.eye(N), Q), np.kron(np.eye(N), R)
    ulo, uhi = box_bounds(system.U)
    ylo, yhi = box_bounds(Omega)
    phi_box = Phi.equals(Polytope.box(*box_bounds(Phi, strict=False)))
    vlo, vhi = box_bounds(Phi, strict=False) if phi_box else (None, None)
    drop_v = cost == "set" and reduced and system.U.is_subset(Phi)
    keep = (
        _implied_error_rows(A, B, system.U, system.E, Omega, N).ravel()
        if reduced
        else np.ones(N * system.E.n_halfspaces, dtype=bool)
    )
    EA = np.kron(np.eye(N), system.E.A)[keep]
    Eb = np.tile(system.E.b, N)[keep]
    PsiN = Psi[(N - 1) * n :]
    nu, ne = N * m, N * n
    if cost == "literal":
        H = 2 * (Psi.T @ Qs @ Psi + Rs)
        nz = nu
        lo_s, hi_s = np.tile(ulo, N), np.tile(uhi, N)
        Arows = np.vstack([EA @ Psi, Omega.A @ PsiN])
    else:
        nz = nu + ne + (0 if drop_v else nu)
        H = np.zeros((nz, nz))
        H[:nu, :nu] = Psi.T @ Qs @ Psi + (0 if drop_v else Rs)
        H[:nu, nu : nu + ne] = -Psi.T @ Qs
        H[nu : nu + ne, :nu] = -Qs @ Psi
        H[nu : nu + ne, nu : nu + ne] = Qs
        if not drop_v:
            H[:nu, nu + ne :] = -Rs
            H[nu + ne :, :nu] = -Rs
            H[nu + ne :, nu + ne :] = Rs
        H *= 2
        inf = np.full(nu, 1e30)
        vl = [] if drop_v else [np.tile(vlo, N) if phi_box else -inf]
        vh = [] if drop_v else [np.tile(vhi, N) if phi_box else inf]
        lo_s = np.concatenate([np.tile(ulo, N), np.tile(ylo, N), *vl])
        hi_s = np.concatenate([np.tile(uhi, N), np.tile(yhi, N), *vh])
        Z = np.zeros((1, nz - nu))
        blocks = [
            np.hstack([EA @ Psi, np.zeros((len(EA), nz - nu))]),
            np.hstack([Omega.A @ PsiN, np.repeat(Z, len(Omega.b), axis=0)]),
        ]
        if not drop_v and not phi_box:  # Φ as rows on Vp
            PA = np.kron(np.eye(N), Phi.A)
            blocks.append(np.hstack([np.zeros((len(PA), nu + ne)), PA]))
        Arows = np.vstack(blocks)
    n_rows = Arows.shape[0]
    model = daqp.Model()
    f0 = np.zeros(nz)
    bu0 = np.concatenate([hi_s, np.zeros(n_rows)])
    n_term = len(Omega.b)
    if cost == "set" and not drop_v and not phi_box:
        bu0[len(hi_s) + len(Eb) + n_term :] = np.tile(Phi.b, N)
    bl0 = np.concatenate([lo_s, np.full(n_rows, -1e30)])
    flag = model.setup(H, f0, Arows, bu0, bl0, np.zeros(len(bu0), dtype=np.int32))
    if isinstance(flag, tuple):
        flag = flag[0]
    if flag < 0:
        print(f"daqp setup failed ({flag}): skipped")
        return None
    RsTm = Rs @ np.kron(np.ones((N, 1)), np.eye(m))
    Tn = np.kron(np.ones((N, 1)), np.eye(n))
    bu = bu0.copy()
    nb = len(hi_s)

    def solve(e0, ekd=None, ukd=None):
        free = Ups @ e0
        if cost == "literal":
            r = free - Tn @ ekd
            f = 2 * (Psi.T @ (Qs @ r) - RsTm @ ukd)
            const = r @ Qs @ r + N * ukd @ R @ ukd
        else:
            g = Qs @ free
            f = np.zeros(nz)
            f[:nu] = 2 * Psi.T @ g
            f[nu : nu + ne] = -2 * g
            const = free @ g
        bu[nb : nb + len(Eb)] = Eb - EA @ free
        bu[nb + len(Eb) : nb + len(Eb) + n_term] = Omega.b - Omega.A @ free[(N - 1) * n :]
        model.update(f=f, bupper=bu)
        x, fval, exitflag, _ = model.solve()
        if exitflag < 1:
            return None, np.nan
        return np.asarray(x[:m]), fval + const

    return solve


# --------------------------------------------------------------------------- CasADi


@contextlib.contextmanager
def quiet_stdout():
    """Silence C-level prints (qpOASES' banner) while building solvers."""
    sys.stdout.flush()
    fd = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(fd, 1)
            os.close(fd)


def casadi_method(
    system, Omega, Phi, cost: str, solver: str, via_opti: bool = False
) -> Callable | None:
    try:
        import casadi as ca
    except ImportError:
        print("casadi not installed (pip install casadi): skipped")
        return None
    A, B = np.asarray(system.A), np.asarray(system.B)
    n, m = B.shape
    opti = ca.Opti("conic") if solver == "qpoases" else ca.Opti()
    U = opti.variable(m, N)
    E = opti.variable(n, N)
    e0 = opti.parameter(n)
    prev = e0
    for j in range(N):
        opti.subject_to(E[:, j] == A @ prev + B @ U[:, j])
        prev = E[:, j]
    for j in range(N):
        opti.subject_to(ca.mtimes(system.U.A, U[:, j]) <= system.U.b)
        opti.subject_to(ca.mtimes(system.E.A, E[:, j]) <= system.E.b)
    opti.subject_to(ca.mtimes(Omega.A, E[:, N - 1]) <= Omega.b)
    if cost == "literal":
        ekd = opti.parameter(n)
        ukd = opti.parameter(m)
        V = 0
        for j in range(N):
            de, du = ekd - E[:, j], ukd - U[:, j]
            V += ca.bilin(Q, de, de) + ca.bilin(R, du, du)
        params = [e0, ekd, ukd]
    else:
        Y = opti.variable(n, N)
        Vp = opti.variable(m, N)
        V = 0
        for j in range(N):
            opti.subject_to(ca.mtimes(Omega.A, Y[:, j]) <= Omega.b)
            opti.subject_to(ca.mtimes(Phi.A, Vp[:, j]) <= Phi.b)
            de, du = E[:, j] - Y[:, j], U[:, j] - Vp[:, j]
            V += ca.bilin(Q, de, de) + ca.bilin(R, du, du)
        params = [e0]
    opti.minimize(V)
    if solver == "qpoases":
        opts = {"printLevel": "none", "error_on_fail": False}
    else:
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-9,
            "error_on_fail": False,
        }
    warm = [np.zeros(n), np.zeros(n), np.zeros(m)][: len(params)]
    with quiet_stdout():  # qpOASES prints its banner when a solver memory is made
        opti.solver(solver, opts)
        fn = opti.to_function("mpc", params, [U[:, 0], V])
        for p, v in zip(params, warm):
            opti.set_value(p, v)
        fn(*warm)
        opti.solve()

    if via_opti:

        def solve(e, ekd_v=None, ukd_v=None):
            opti.set_value(e0, e)
            if cost == "literal":
                opti.set_value(params[1], ekd_v)
                opti.set_value(params[2], ukd_v)
            sol = opti.solve()
            return np.asarray(sol.value(U[:, 0])).ravel(), float(sol.value(V))

        return solve

    def solve(e, ekd_v=None, ukd_v=None):
        args = [e] if cost == "set" else [e, ekd_v, ukd_v]
        u, v = fn(*args)
        return np.asarray(u).ravel(), float(v)

    return solve


# ------------------------------------------------------------------------- harness


def run(cost: str, instances: int, reps: int, seed: int, solver_tol: float = 1e-9) -> None:
    system, Omega, Phi, origin = leader()
    rng = np.random.default_rng(seed)
    E0 = rng.uniform(-5.4, 5.4, size=(instances, 2))
    Up = rng.uniform(-U_MAX, U_MAX, size=(instances, 2))
    mpc = FiniteTimeMPC(system, Omega, Phi, Q, R, N, cost=cost, solver_tol=solver_tol)
    print(
        f"\n=== cost={cost!r}: {instances} instances x {reps} reps, sets from {origin}; "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
        f"solver_tol {solver_tol:g}; fast path: {mpc.path} {mpc.path_note}; "
        f"reductions {mpc.reductions}"
    )

    def ours(path):
        def solve(e0, ekd=None, ukd=None, up=None):
            s = mpc.solve(e0, u_prev=up, path=path)
            return (s.u0, s.V) if s.ok else (None, np.nan)

        return solve

    methods: dict[str, Callable] = {"cvxpy": ours("cvxpy"), "fast": ours("auto")}
    for name, maker in [
        ("qpoases", lambda: casadi_method(system, Omega, Phi, cost, "qpoases")),
        ("qpoases-opti", lambda: casadi_method(system, Omega, Phi, cost, "qpoases", True)),
        ("ipopt", lambda: casadi_method(system, Omega, Phi, cost, "ipopt")),
        ("daqp", lambda: daqp_method(system, Omega, Phi, cost, reduced=False)),
        ("daqp-red", lambda: daqp_method(system, Omega, Phi, cost, reduced=True)),
    ]:
        f = maker()
        if f is not None:
            methods[name] = f
    times = {k: [] for k in methods}
    u0 = {k: np.full((instances, 2), np.nan) for k in methods}
    val = {k: np.full(instances, np.nan) for k in methods}
    for _ in range(reps):
        for i in range(instances):
            e0, up = E0[i], Up[i]
            ekd, ukd = mpc.desired_points(e0, u_prev=up) if cost == "literal" else (None, None)
            for name, f in methods.items():
                t = time.perf_counter()
                if name in ("cvxpy", "fast"):
                    u, v = f(e0, up=up)
                else:
                    u, v = f(e0, ekd, ukd)
                times[name].append(time.perf_counter() - t)
                if u is not None:
                    u0[name][i] = u
                    val[name][i] = v
    unique = np.all(np.abs(E0) >= 1.05, axis=1)
    tf = np.median(times["fast"])
    print(
        f"{'method':14s} {'median us':>10s} {'p99 us':>9s} {'/fast':>7s} {'max|du0|':>10s} "
        f"{'unique-du0':>10s} {'max|dV|/V':>10s} {'failed':>6s}"
    )
    for name in methods:
        t = np.asarray(times[name]) * 1e6
        du = np.abs(u0[name] - u0["fast"]).max(axis=1)
        dV = np.abs(val[name] - val["fast"]) / np.maximum(1.0, np.abs(val["fast"]))
        fails = int(np.isnan(val[name]).sum())
        ok = ~np.isnan(du)
        uq = ok & unique
        print(
            f"{name:14s} {np.median(t):10.1f} {np.percentile(t, 99):9.1f} "
            f"{np.median(t) / (tf * 1e6):7.2f} {du[ok].max(initial=0):10.2e} "
            f"{du[uq].max(initial=0) if cost == 'set' else float('nan'):10.2e} "
            f"{dV[~np.isnan(dV)].max(initial=0):10.2e} {fails:6d}"
        )
    med = {k: np.median(v) for k, v in times.items()}
    print("goals:")
    print(
        f"  fast >= 6x faster than prob.solve():     {med['cvxpy'] / tf:6.2f}x  "
        f"{'MET' if med['cvxpy'] / tf >= 6 else 'MISSED'}"
    )
    if "qpoases" in med:
        best = min(med["qpoases"], med.get("qpoases-opti", np.inf))
        print(
            f"  fast >= 4x faster than CasADi+qpOASES:   {best / tf:6.2f}x  "
            f"{'MET' if best / tf >= 4 else 'MISSED'}"
        )
    for k in ("daqp", "daqp-red"):
        if k in med:
            print(
                f"  fast within 6x of {k + ':':21s} {tf / med[k]:6.2f}x  "
                f"{'MET' if tf / med[k] <= 6 else 'MISSED'}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=200)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cost", choices=["set", "literal", "both"], default="both")
    ap.add_argument(
        "--solver-tol",
        type=float,
        default=1e-9,
        help="FiniteTimeMPC's solver_tol (Clarabel gap and feasibility tolerances)",
    )
    a = ap.parse_args()
    for cost in ["set", "literal"] if a.cost == "both" else [a.cost]:
        run(cost, a.instances, a.reps, a.seed, a.solver_tol)


if __name__ == "__main__":
    main()
