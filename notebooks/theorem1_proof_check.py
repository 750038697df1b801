# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Theorem 1, line by line: the proof checked along closed-loop runs
#
# Theorem 1 of the letter (Sec. III-B) claims that the finite-time MPC with cost (7) brings the
# error of every robot into Ω_e within
#
# $$\tau \le \frac{V^*(e[0], \Omega_e)}{d_m^2} + 1, \qquad
#   d_m = \min_{e_b \in \partial\Theta_1(\Omega_e, \Phi(\Omega_e))}\ \min_{e_y\in\Omega_e}
#   \|e_b - e_y\| \quad (9),$$
#
# for `e[0] ∈ Θ_N(Ω_e, U)`. This notebook takes the proof apart into the steps it uses and
# evaluates each one, **as an inequality with numbers**, at every step of closed-loop runs:
#
# * **(i)** the proof says: the shifted sequence `[u*[1|k], …, u*[N−1|k], u_e[N−1|k+1]]` is
#   feasible at `k+1`. Checked: admissibility of the shifted plan, its appended input in Φ
#   found by an LP.
# * **(ii)** `V*(k+1) − V*(k) ≤ −(e_kd[1] − e*[1|k])ᵀQ(·)`. Checked: `ΔV` against the first
#   stage `ℓ_e(k)`, through the shifted plan's cost `V_shift`.
# * **(iii)** `0 < d_m² ≤ ℓ_e(k)` for `k ≤ τ−2` ("Q with sufficiently high eigenvalues").
#   Checked: the printed form, and the corrected `ℓ_e(k) ≥ λ_min(Q) d_m²` when `e[1|k] ∉ Θ_1`.
# * **(iv)** `V*(e[τ]) = 0` because `e*[1|τ] ∈ Ω_e`. Checked: `V*(e) = 0` and `e[1|k] ∈ Ω`
#   whenever `e[k] ∈ Θ_1`.
# * **(v)** `τ ≤ V*(e[0])/d_m² + 1`. Checked: the printed bound vs the corrected bound vs the
#   observed τ.
#
# The runs use the paper's simulation model (`A = I`, `B = hI`, `h = 0.2`, `‖u_e‖∞ ≤ 2.5`,
# `λ = 0.65`, `ρ = 0.1`, `R = 10I`) on a **leader** (`e_s = 0`, `Q = 15I`) and a **follower**
# (slot `e_s = (0.4, 0)`, `Q = 25I`, the paper's `Q_2`), and **both readings of cost (7)**
# (see `docs/paper_notes.md` and `segsets.mpc`):
#
# * `"set"` — the desired-set cost of the paper's ref. [15]: `e_kd[j]`, `u_kd[j]` are the
#   projection points of the plan onto Ω_e and Φ(Ω_e), decision variables `Y`, `Vp`;
# * `"literal"` — the fixed desired points of (5)–(6): `e_kd = Π_Ω(e[0|k])` for every `j`,
#   `u_kd = Π_Φ(u_e[1|k−1])`.
#
# Then the counterexamples kept by the verification suite (`verification/test_thm1_*.py`)
# are reproduced, the corrected theorem of `segsets.bound` is stated, `certify` is run and its
# certificate re-checked in exact arithmetic, and the notebook ends in `assert` cells.
# `E` is the box `‖e‖∞ ≤ 60` (as in the suite). Set `SEGSETS_FAST=1` (CI does) to shrink the
# sweep over initial errors near the end; every claim asserted is the same in both modes.

# %%
import itertools
import os
import sys
import time
from fractions import Fraction

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # headless script run
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon as PolygonPatch

import segsets.bound
from segsets import exact
from segsets.bound import (
    certify,
    corrected_bound,
    descent_values,
    ladder_descent,
    nominal_run,
    paper_bound,
    recheck_ladder,
    set_cost_exact,
)
from segsets.errors import InfeasibleError
from segsets.mpc import FiniteTimeMPC
from segsets.sets import LinearSystem, controllable_sets, desired_sets, min_steps, reach_inputs

T_START = time.perf_counter()
FAST = os.environ.get("SEGSETS_FAST", "") not in ("", "0")

H, U_MAX, LAM, RHO = 0.2, 2.5, 0.65, 0.1
E_HALF = 60.0
N_HORIZON = 10
R_W = 10.0
ROBOTS = {  # name: (slot e_s, q of Q = qI, start e[0] = e_s + (3, −2))
    "leader": (np.array([0.0, 0.0]), 15.0),
    "follower": (np.array([0.4, 0.0]), 25.0),
}
START_OFFSET = np.array([3.0, -2.0])
READINGS = ("set", "literal")
#: Slack for comparisons with solver output (Clarabel at 1e-9), relative to max(1, |V|).
SLACK = 1e-6
#: Membership tolerance for solver points (permissive, as nominal_run's arrival test).
MEM_TOL = 1e-7

paper = LinearSystem.integrator(h=H, u_max=U_MAX, e_max=E_HALF)
_SETS: dict = {}


def sets_for(e_s=(0.0, 0.0), rho=RHO, lam=LAM):
    """Ω_e, Φ(Ω_e), Θ_1(Ω_e, Φ), d_m for one slot (cached: the same object for equal data)."""
    key = (tuple(np.asarray(e_s, float).tolist()), rho, lam)
    if key not in _SETS:
        _SETS[key] = desired_sets(paper, np.asarray(e_s, float), rho, lam)
    return _SETS[key]


def controller(ds, q, r, N, cost):
    return FiniteTimeMPC(paper, ds.Omega, ds.phi, q * np.eye(2), r * np.eye(2), N, cost=cost)


def run_of(mpc, ds, e0, **kw):
    return nominal_run(mpc, np.asarray(e0, float), omega=ds.Omega, theta1=ds.theta1, **kw)


def q_min(mpc):
    return float(np.linalg.eigvalsh(mpc.Q).min())


def first_stages(mpc, sol):
    """The proof's first-stage terms of plan ``sol``: (ℓ_e, ℓ_u).

    ℓ_e = (e_kd[1] − e*[1|k])ᵀ Q (·) and ℓ_u = (u_kd[0] − u*[0|k])ᵀ R (·); in the set reading
    e_kd[1], u_kd[0] are the plan's projection points y_1 ∈ Ω and v_0 ∈ Φ, in the literal one
    the fixed desired points (5), (6) of this solve.
    """
    if mpc.cost == "set":
        de, du = sol.Y[0] - sol.E[1], sol.Vp[0] - sol.U[0]
    else:
        de, du = sol.e_kd - sol.E[1], sol.u_kd - sol.U[0]
    return float(de @ mpc.Q @ de), float(du @ mpc.R @ du)


def shifted_plan(mpc, ds, sol):
    """Step (i): the proof's candidate at k+1 and its cost (7) in the same reading.

    ``[u*[1|k], …, u*[N−1|k], u_new]`` with ``u_new ∈ Φ`` keeping ``A e*[N|k] + B u_new`` in
    Ω (one LP: Ω is a λ-CIS whose inputs lie in Φ). Returns (admissible, V_shift).
    """
    sys_phi = LinearSystem(paper.A, paper.B, ds.phi, paper.E)
    try:
        u_new = reach_inputs(sys_phi, ds.Omega, sol.E[-1], 1)[0]
    except InfeasibleError:
        return False, np.nan
    U = np.vstack([sol.U[1:], u_new])
    E = [sol.E[1]]
    for u in U:
        E.append(paper.step(E[-1], u))
    E = np.array(E)
    ok = (
        all(paper.U.contains(u, tol=MEM_TOL) for u in U)
        and all(paper.E.contains(e, tol=MEM_TOL) for e in E[1:])
        and ds.Omega.contains(E[-1], tol=MEM_TOL)
        and ds.phi.contains(u_new, tol=MEM_TOL)
    )
    if mpc.cost == "set":
        # projection points: the old plan's y_2..y_N, v_1..v_{N−1}, and the new stage's own
        # point (it lies in Ω and its input in Φ, so the appended stage costs 0)
        V = mpc.cost_of(U, E, Y=np.vstack([sol.Y[1:], E[-1]]), Vp=np.vstack([sol.Vp[1:], u_new]))
    else:
        # the literal reading prices the same plan against the *new* desired points
        u_prev = sol.U[1] if mpc.N > 1 else sol.U[0]
        e_kd, u_kd = mpc.desired_points(E[0], u_prev=u_prev)
        V = mpc.cost_of(U, E, e_kd=e_kd, u_kd=u_kd)
    return bool(ok), float(V)


def proof_rows(mpc, ds, run):
    """Every inequality of the proof at every closed-loop step of ``run``."""
    q = q_min(mpc)
    d2 = ds.d_m.d_m**2
    rows = []
    for k, sol in enumerate(run.plans):
        le, lu = first_stages(mpc, sol)
        shift_ok, V_shift = shifted_plan(mpc, ds, sol)
        V = run.values[k]
        V_next = run.values[k + 1] if k + 1 < len(run.values) else np.nan
        tol = SLACK * max(1.0, abs(V))
        in_T1_next = bool(ds.theta1.contains(sol.E[1], tol=1e-9))
        in_T1 = bool(ds.theta1.contains(run.errors[k], tol=1e-9))
        rows.append(
            dict(
                k=k,
                e=run.errors[k],
                V=V,
                l_e=le,
                l_u=lu,
                V_shift=V_shift,
                dV=V_next - V,
                i=shift_ok,
                # (ii) as printed, and the two links of its proof: optimality, then the shift
                ii=(np.isnan(V_next) or V_next - V <= -le + tol),
                ii_opt=(np.isnan(V_next) or V_next <= V_shift + tol),
                ii_shift=V_shift <= V - le + tol,
                in_T1_next=in_T1_next,
                in_T1=in_T1,
                # (iii) printed: for k <= τ − 2; corrected: when e[1|k] ∉ Θ_1
                iii_printed=(None if run.tau is None or k > run.tau - 2 else le >= d2),
                iii_corrected=(None if in_T1_next else le >= q * d2 - SLACK),
                # (iv) V* = 0 and e[1|k] ∈ Ω when e[k] ∈ Θ_1
                iv=(
                    None
                    if not in_T1
                    else (V <= SLACK and bool(ds.Omega.contains(sol.E[1], tol=1e-6)))
                ),
            )
        )
    return rows


def mark(b):
    return "  ·" if b is None else ("  ✓" if b else "  ✗")


def print_rows(rows, limit=None):
    print(
        f"{'k':>3} {'e[k]':>17} {'V*(k)':>11} {'ℓ_e(k)':>11} {'ℓ_u(k)':>10} "
        f"{'V_shift':>11} {'ΔV':>11}   (i) (ii) (ii)s e1∈Θ1 (iii)p (iii)c (iv)"
    )
    shown = rows if limit is None else rows[:limit]
    for r in shown:
        e = f"({r['e'][0]:7.4f},{r['e'][1]:7.4f})"
        print(
            f"{r['k']:>3} {e:>17} {r['V']:11.4e} {r['l_e']:11.4e} {r['l_u']:10.3e} "
            f"{r['V_shift']:11.4e} {r['dV']:11.4e}  {mark(r['i'])} {mark(r['ii'])} "
            f"{mark(r['ii_shift'])}   {'yes' if r['in_T1_next'] else ' no'}  "
            f"{mark(r['iii_printed'])}    {mark(r['iii_corrected'])}   {mark(r['iv'])}"
        )
    if limit is not None and len(rows) > limit:
        print(
            f"    … {len(rows) - limit} more rows (k = {limit}…{len(rows) - 1}); the summary "
            f"below counts every row"
        )


def summary(rows):
    def count(key):
        vals = [r[key] for r in rows if r[key] is not None]
        return sum(bool(v) for v in vals), len(vals)

    return {
        key: count(key)
        for key in ("i", "ii", "ii_opt", "ii_shift", "iii_printed", "iii_corrected", "iv")
    }


def draw(ax, P, **kw):
    """A 2-D polytope (vertices counter-clockwise) as a matplotlib patch."""
    kw.setdefault("fill", False)
    ax.add_patch(PolygonPatch(np.asarray(P.vertices), closed=True, **kw))


def frame(ax, P, pad=0.1):
    V = P.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    w = pad * float(max(hi - lo))
    ax.set_xlim(lo[0] - w, hi[0] + w)
    ax.set_ylim(lo[1] - w, hi[1] + w)
    ax.set_aspect("equal")


def annotate_dm(ax, ds):
    """An arrow of length d_m from Ω's face to the closest facet of Θ_1(Ω, Φ)."""
    a = ds.theta1.A[ds.d_m.facet]
    V = ds.Omega.vertices
    x0 = V[np.isclose(V @ a, (V @ a).max())].mean(axis=0)
    x1 = x0 + ds.d_m.d_m * a
    ax.annotate("", xy=x1, xytext=x0, arrowprops=dict(arrowstyle="<->", color="tab:red", lw=1.5))
    ax.text(*(0.5 * (x0 + x1) + 0.012), f"d_m = {ds.d_m.d_m:.3f}", color="tab:red", fontsize=8)


# %% [markdown]
# ## The sets the proof uses
#
# `desired_sets` gives Ω_e (a certified λ-CIS, Remark 1), Φ(Ω_e), Θ_1(Ω_e, Φ(Ω_e)) and `d_m`;
# `controllable_sets` the nested Θ_1 ⊆ … ⊆ Θ_N(Ω_e, U). For this model Φ is the box of
# half-width `(1+λ)ρ/h = 0.825` (inside U), Θ_1(Ω, Φ) the box `ρ + hφ = 0.265` about `e_s`, so
# `d_m = 0.165` and `d_m² = 0.027225`; Θ_k(Ω, U) is the box `ρ + k h u_max`, so Θ_10 is the box
# 5.1 and the starts `e_s + (3, −2)` need `min_steps = 6 ≤ N = 10` steps: Theorem 1's
# hypothesis holds.

# %%
robots = {}
for name, (e_s, q) in ROBOTS.items():
    ds = sets_for(e_s)
    thetas = controllable_sets(paper, ds.Omega, N_HORIZON)
    e0 = e_s + START_OFFSET
    ms = min_steps(paper, ds.Omega, e0)
    robots[name] = dict(ds=ds, thetas=thetas, e0=e0, q=q, min_steps=ms.steps)
    print(
        f"{name}: e_s = {e_s.tolist()}, Q = {q:g}I, Ω certified = {ds.omega.certified}, "
        f"Θ_1 certified = {ds.theta1_certified}, d_m = {ds.d_m.d_m:.6g} (d_m² = "
        f"{ds.d_m.d_m**2:.6g}), e0 = {e0.tolist()}, min_steps = {ms.steps}, "
        f"e0 ∈ Θ_{N_HORIZON}: {thetas[-1].contains(e0)}"
    )

# %% [markdown]
# ## Closed-loop runs from inside Θ_N, both readings
#
# `nominal_run` applies the MPC (`N = 10`) on the nominal dynamics until two steps after
# arrival; `plans[k]` holds the whole optimal plan at step `k` (`U`, `E`, `Y`, `Vp` or `e_kd`,
# `u_kd`), which is what the proof's inequalities are about.

# %%
runs = {}
for name, rb in robots.items():
    for cost in READINGS:
        mpc = controller(rb["ds"], rb["q"], R_W, N_HORIZON, cost)
        run = run_of(mpc, rb["ds"], rb["e0"])
        runs[name, cost] = dict(mpc=mpc, run=run, rows=proof_rows(mpc, rb["ds"], run))
        print(
            f"{name:8s} {cost:7s}: τ = {run.tau}, first step in Θ_1 = {run.t_theta1}, "
            f"V*(e0) = {run.values[0]:.6g}, steps simulated = {len(run.plans)}, "
            f"statuses = {sorted(set(run.statuses))}"
        )

# %%
fig, axes = plt.subplots(2, 3, figsize=(15, 9.5))
colors = {"set": "tab:blue", "literal": "tab:purple"}
for row, (name, rb) in zip(axes, robots.items()):
    ds, thetas = rb["ds"], rb["thetas"]
    ax_zoom, ax_phi, ax_far = row
    draw(ax_zoom, ds.theta1, color="tab:blue", lw=2, label="Θ_1(Ω_e, Φ(Ω_e))")
    draw(ax_zoom, thetas[0], color="0.5", ls=":", lw=1, label="Θ_1(Ω_e, U)")
    draw(ax_zoom, ds.Omega, color="tab:green", fill=True, alpha=0.4, label="Ω_e")
    annotate_dm(ax_zoom, ds)
    for cost in READINGS:
        err = runs[name, cost]["run"].errors
        ax_zoom.plot(*err.T, ".-", color=colors[cost], ms=3, lw=0.8, label=f"e[k], {cost}")
    frame(ax_zoom, thetas[0], pad=0.1)
    ax_zoom.set_title(f"{name}: Ω_e, Θ_1(Ω_e, Φ), d_m (zoom)")
    ax_zoom.legend(loc="lower left", fontsize=7)
    draw(ax_phi, paper.U, color="k", ls="--", label="U")
    draw(ax_phi, ds.phi, color="tab:orange", fill=True, alpha=0.4, label="Φ(Ω_e)")
    for cost in READINGS:
        ins = runs[name, cost]["run"].inputs
        ax_phi.plot(*ins.T, ".-", color=colors[cost], ms=3, lw=0.8, label=f"u_e[k], {cost}")
    frame(ax_phi, paper.U)
    ax_phi.set_title(f"{name}: Φ(Ω_e) ⊆ U (input space)")
    ax_phi.legend(loc="lower left", fontsize=7)
    cmap = plt.get_cmap("viridis")
    for k, T in enumerate(thetas, start=1):
        draw(ax_far, T, color=cmap(k / (N_HORIZON + 1)), lw=1)
    draw(ax_far, ds.Omega, color="tab:green", fill=True)
    for cost in READINGS:
        ax_far.plot(
            *runs[name, cost]["run"].errors.T, ".-", color=colors[cost], ms=3, lw=0.8, label=cost
        )
    ax_far.plot(*rb["e0"], "k*", ms=9, label="e[0]")
    frame(ax_far, thetas[-1], pad=0.05)
    ax_far.set_title(f"{name}: Θ_1 … Θ_{N_HORIZON}(Ω_e, U) nested, closed loops")
    ax_far.legend(loc="upper left", fontsize=7)
fig.tight_layout()

# %% [markdown]
# ## Each inequality of the proof, step by step
#
# One table per run. Columns: `V*(k)` the optimal cost (7); `ℓ_e(k) = (e_kd[1] − e*[1|k])ᵀQ(·)`
# and `ℓ_u(k) = (u_kd[0] − u*[0|k])ᵀR(·)` the first stage; `V_shift` the cost (7) at `k+1` of
# the shifted sequence (in the same reading, i.e. with the desired points of step `k+1`);
# `ΔV = V*(k+1) − V*(k)`. Checks (✓ holds, ✗ fails, · does not apply):
#
# * **(i)** the shifted plan is admissible at `k+1` (inputs in U, errors in E, `e[N|k+1] ∈ Ω`,
#   appended input in Φ);
# * **(ii)** `ΔV ≤ −ℓ_e(k)` (slack 1e-6·max(1, V)); **(ii)s** the proof's link to it,
#   `V_shift ≤ V*(k) − ℓ_e(k)` (then `V*(k+1) ≤ V_shift` by optimality, which always holds);
# * **(iii)p** the printed `d_m² ≤ ℓ_e(k)`, claimed for `k ≤ τ − 2`;
#   **(iii)c** the corrected `ℓ_e(k) ≥ λ_min(Q)·d_m²`, claimed only when `e[1|k] ∉ Θ_1`;
# * **(iv)** when `e[k] ∈ Θ_1`: `V*(k) = 0` and `e[1|k] ∈ Ω`.
#
# The literal runs are long (they creep into Ω, see below): their tables show the first 24
# rows; the summaries count all of them.

# %%
for (name, cost), rr in runs.items():
    ds = robots[name]["ds"]
    print(
        f"=== {name}, {cost} reading: τ = {rr['run'].tau}, d_m² = {ds.d_m.d_m**2:.6g}, "
        f"λ_min(Q)·d_m² = {q_min(rr['mpc']) * ds.d_m.d_m**2:.6g}"
    )
    print_rows(rr["rows"], limit=None if cost == "set" else 24)
    s = summary(rr["rows"])
    print("  holds / applies: " + ", ".join(f"{k} {a}/{b}" for k, (a, b) in s.items()))
    print()

# %% [markdown]
# **What the tables show.**
#
# * (i) holds at every step in both readings: the constraints (8) do not depend on the
#   reading, and Ω is a λ-CIS with its inputs in Φ.
# * (ii) holds at every step of the **set** runs, and there `V_shift = V*(k) − ℓ_e − ℓ_u`
#   exactly (the appended stage costs 0): the proof's identity. In the **literal** runs the
#   shifted plan is priced against *new* desired points (`e_kd = Π_Ω(e[k+1])`,
#   `u_kd = Π_Φ(u*[1|k])`), so the proof's link `V_shift ≤ V*(k) − ℓ_e` (column (ii)s) fails
#   at almost every step; the decrease itself fails at k = 3 and k = 5 on the leader run, and
#   holds on the follower run only by luck of the numbers — nothing in the proof supports it.
# * (iii) as printed fails on the paper's own leader run: at `k = 8 = τ − 2`,
#   `e[1|8] ∈ Θ_1 \ Ω` and `ℓ_e = 0.018 < d_m² = 0.027`. The corrected form holds wherever it
#   applies (every `e[1|k] ∉ Θ_1`), with room to spare since `λ_min(Q) = 15, 25 ≥ 1`.
# * (iv) holds in the set reading (`V* = 0` from the step the error enters Θ_1, and the next
#   error is in Ω); in the literal reading `V* > 0` throughout Θ_1 \ Ω: the single desired point
#   `Π_Ω(e[0|k])` pulls every predicted error, and the inputs toward `u_kd`, so the closed loop
#   approaches a corner of Ω only geometrically (τ is then set by the arrival tolerance of
#   `nominal_run`, 1e-7; see the cell after the plots).

# %%
fig, axes = plt.subplots(2, 4, figsize=(17, 7.5))
for col, ((name, cost), rr) in enumerate(runs.items()):
    ds, rows, run = robots[name]["ds"], rr["rows"], rr["run"]
    ks = np.array([r["k"] for r in rows])
    le = np.array([r["l_e"] for r in rows])
    mdv = -np.array([r["dV"] for r in rows])
    V = np.array([r["V"] for r in rows])
    floor = 1e-12
    ax = axes[0, col]
    ax.semilogy(ks, np.maximum(V, floor), "k-", lw=0.8, label="V*(k)")
    ax.semilogy(ks, np.maximum(mdv, floor), "o", ms=4, mfc="none", label="−ΔV = V*(k) − V*(k+1)")
    ax.semilogy(ks, np.maximum(le, floor), "x", ms=4, label="ℓ_e(k)")
    bad = [r["k"] for r in rows if not r["ii"]]
    if bad:
        ax.semilogy(
            bad, np.maximum(mdv[bad], floor), "rs", ms=7, mfc="none", label="(ii) fails: −ΔV < ℓ_e"
        )
    ax.set_title(f"(ii) {name}, {cost}")
    ax.set_ylim(1e-9, None)
    ax.legend(fontsize=7)
    ax = axes[1, col]
    d2, q = ds.d_m.d_m**2, q_min(rr["mpc"])
    out = np.array([not r["in_T1_next"] for r in rows])
    ax.semilogy(ks[out], np.maximum(le[out], floor), "o", ms=4, label="ℓ_e, e[1|k] ∉ Θ_1")
    ax.semilogy(
        ks[~out], np.maximum(le[~out], floor), "o", ms=4, mfc="none", label="ℓ_e, e[1|k] ∈ Θ_1"
    )
    ax.axhline(d2, color="tab:red", lw=1, label="d_m² (printed)")
    ax.axhline(q * d2, color="tab:green", lw=1, ls="--", label="λ_min(Q) d_m² (corrected)")
    if run.tau is not None:
        ax.axvline(run.tau - 2, color="0.4", lw=0.8, ls=":", label="k = τ − 2")
    ax.set_ylim(1e-9, None)
    ax.set_title(f"(iii) {name}, {cost}")
    ax.set_xlabel("k")
    ax.legend(fontsize=7)
fig.tight_layout()

# %% [markdown]
# ### (v) The bound: printed, corrected, observed
#
# Printed: `V*(e[0])/d_m² + 1`. Corrected (`segsets.bound.corrected_bound`):
# `⌊V*(e[0])/(λ_min(Q) d_m²)⌋ + 2`, from the intermediate claim that the first step `T` in
# Θ_1 satisfies `T ≤ V*(e[0])/(λ_min(Q) d_m²) + 1`, and `τ ≤ T + 1` (V* = 0 in Θ_1). From
# these starts both bounds hold and both are very loose — V* is large far from Ω, and only
# the last few steps are "slow". The literal reading is not covered by the corrected theorem
# (it is refuted below); its τ is shown for comparison, with its dependence on the arrival
# tolerance.

# %%
bounds = {}
for (name, cost), rr in runs.items():
    ds, run, mpc = robots[name]["ds"], rr["run"], rr["mpc"]
    d2, q = ds.d_m.d_m**2, q_min(mpc)
    pb = paper_bound(run.values[0], ds.d_m.d_m)
    cb = corrected_bound(run.values[0], d2, q)
    T_lim = run.values[0] / (q * d2) + 1
    bounds[name, cost] = dict(tau=run.tau, T=run.t_theta1, pb=pb, cb=cb, T_lim=T_lim)
    print(
        f"{name:8s} {cost:7s}: τ = {run.tau:3d}, T (first in Θ_1) = {run.t_theta1:3d} "
        f"<= V*/(q d_m²) + 1 = {T_lim:9.2f}; printed bound = {pb:10.2f}, corrected bound = "
        f"{cb:5d}"
    )
for name, rb in robots.items():
    mpc = runs[name, "literal"]["mpc"]
    taus = {tol: run_of(mpc, rb["ds"], rb["e0"], tol=tol).tau for tol in (1e-5, 1e-7, 1e-9)}
    print(
        f"{name} literal: τ by arrival tolerance {taus}  (set reading: "
        f"{run_of(runs[name, 'set']['mpc'], rb['ds'], rb['e0'], tol=1e-9).tau} at 1e-9)"
    )

# %%
fig, ax = plt.subplots(figsize=(9, 4))
labels = [f"{n}\n{c}" for n, c in bounds]
x = np.arange(len(labels))
ax.bar(x - 0.25, [b["tau"] for b in bounds.values()], 0.25, label="τ observed")
ax.bar(x, [b["cb"] for b in bounds.values()], 0.25, label="corrected ⌊V*/(λ_min(Q) d_m²)⌋ + 2")
ax.bar(x + 0.25, [b["pb"] for b in bounds.values()], 0.25, label="printed V*/d_m² + 1")
ax.set_yscale("log")
ax.set_ylim(1, None)
ax.set_xticks(x, labels)
ax.set_ylabel("steps")
ax.set_title("(v) from e_s + (3, −2), N = 10 (literal: no certified bound)")
ax.legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# ## The counterexamples kept by the verification suite
#
# Each one reproduced with the suite's own data, then shown on a zoom of the sets.
#
# **CE1 — the printed bound is false** (`test_printed_bound_refuted_paper_weights`). The
# paper's leader and weights, `N = 3`, `e0 = (0.3, 0)`: `e0` is outside Θ_1(Ω, Φ) (box 0.265),
# so at least 2 steps are needed, yet V* is tiny. The same holds for the follower at
# `e_s + (0.27, 0)` with `Q = 25I` (the model is translation invariant).

# %%
ds_L = sets_for((0.0, 0.0))
d2_L = ds_L.d_m.d_m**2
mpc_L3 = controller(ds_L, 15.0, R_W, 3, "set")
run_ce1 = run_of(mpc_L3, ds_L, [0.3, 0.0])
pb_ce1 = paper_bound(run_ce1.values[0], ds_L.d_m.d_m)
cb_ce1 = corrected_bound(run_ce1.values[0], d2_L, q_min(mpc_L3))
print(
    f"CE1 leader   e0 = (0.3, 0), N = 3: V* = {run_ce1.values[0]:.4f}, printed bound = "
    f"{pb_ce1:.2f} < τ = {run_ce1.tau}; corrected bound = {cb_ce1}"
)
ds_F = sets_for((0.4, 0.0))
mpc_F3 = controller(ds_F, 25.0, R_W, 3, "set")
run_ce1f = run_of(mpc_F3, ds_F, [0.4 + 0.27, 0.0])
pb_ce1f = paper_bound(run_ce1f.values[0], ds_F.d_m.d_m)
cb_ce1f = corrected_bound(run_ce1f.values[0], ds_F.d_m.d_m**2, q_min(mpc_F3))
print(
    f"CE1 follower e0 = e_s + (0.27, 0), N = 3: V* = {run_ce1f.values[0]:.3g}, printed bound "
    f"= {pb_ce1f:.3f} < τ = {run_ce1f.tau}; corrected bound = {cb_ce1f}"
)

# %% [markdown]
# **CE1' — for any Q** (`test_printed_bound_refuted_for_any_Q`). With `ρ = 0.5`, Φ = U and
# Θ_1(Ω, Φ) = Θ_1(Ω, U) is the box 1.0. From `e0 = (1.002, 0)` *every* admissible controller
# needs 2 steps (`min_steps = 2`), while V* → 0 as `e0` approaches Θ_1: no choice of Q rescues
# the printed bound, because V* and d_m² do not see the "+1" that is missing.

# %%
ds_05 = sets_for((0.0, 0.0), rho=0.5)
ce1b = []
for q in (1.0, 15.0, 100.0):
    mpc = controller(ds_05, q, R_W, 3, "set")
    run = run_of(mpc, ds_05, [1.002, 0.0])
    ms = min_steps(paper, ds_05.Omega, np.array([1.002, 0.0])).steps
    pb = paper_bound(run.values[0], ds_05.d_m.d_m)
    ce1b.append((q, ms, run.tau, pb, corrected_bound(run.values[0], ds_05.d_m.d_m**2, q)))
    print(
        f"CE1' Q = {q:5g}I: min_steps = {ms}, τ = {run.tau}, V* = {run.values[0]:.3g}, "
        f"printed bound = {pb:.4f} < 2; corrected = {ce1b[-1][-1]}"
    )

# %% [markdown]
# **CE2 — the printed decrease fails in the literal reading**
# (`test_literal_reading_cost_decrease_is_refuted`). The paper's leader, `N = 5`,
# `e0 = (0.27, 0)`: at `k = 1` and `k = 2`, `ΔV > −ℓ_e`. The reason is visible in the desired
# points: `e_kd = Π_Ω(e[0|k])` and `u_kd = Π_Φ(u_e[1|k−1])` move with `k`, so the shifted plan
# of step `k` is priced at `k+1` against other targets.

# %%
mpc_L5_lit = controller(ds_L, 15.0, R_W, 5, "literal")
run_ce2 = run_of(mpc_L5_lit, ds_L, [0.27, 0.0])
rows_ce2 = proof_rows(mpc_L5_lit, ds_L, run_ce2)
print_rows(rows_ce2)
for k, sol in enumerate(run_ce2.plans[:4]):
    print(
        f"  k = {k}: e_kd = {np.round(sol.e_kd, 5).tolist()}, u_kd = "
        f"{np.round(sol.u_kd, 5).tolist()}"
    )
ce2_fail = [r["k"] for r in rows_ce2 if not r["ii"]]
print(f"CE2: the printed decrease fails at k = {ce2_fail}")
mpc_L5_set = controller(ds_L, 15.0, R_W, 5, "set")
run_ce2s = run_of(mpc_L5_set, ds_L, [0.27, 0.0])
rows_ce2s = proof_rows(mpc_L5_set, ds_L, run_ce2s)
print(
    f"     the set reading from the same start: (ii) holds at "
    f"{sum(r['ii'] for r in rows_ce2s)}/{len(rows_ce2s)} steps, τ = {run_ce2s.tau}"
)

# %% [markdown]
# **CE3 — the literal reading violates even the corrected bound**
# (`test_literal_reading_violates_corrected_bound`): same run, `τ = 7 > 6`. (This one does not
# hinge on the arrival tolerance: the error enters Ω at step 7 at every tolerance tried.)

# %%
cb_ce3 = corrected_bound(run_ce2.values[0], d2_L, q_min(mpc_L5_lit))
taus_ce3 = {tol: run_of(mpc_L5_lit, ds_L, [0.27, 0.0], tol=tol).tau for tol in (1e-5, 1e-9, 0.0)}
print(
    f"CE3 literal e0 = (0.27, 0), N = 5: V* = {run_ce2.values[0]:.4f}, τ = {run_ce2.tau} > "
    f"corrected bound {cb_ce3}; τ by arrival tolerance: {taus_ce3}"
)

# %% [markdown]
# **CE4 — `d_m² ≤ ℓ_e` before arrival is false**
# (`test_printed_dm_claim_is_refuted_with_paper_weights`).
# Leader, `N = 3`, `e0 = (0.27, 0)`: `τ = 2`, so the printed claim applies at `k = 0`, but
# `e[1|0]` lies in Θ_1 \ Ω, about 0.005 from Ω, and `ℓ_e(0) ≈ 3.3e-4 ≪ d_m² = 0.0272`. The
# proof's "worst case `e[1|τ−1] ∈ ∂Θ_1`" is not the worst case: a predicted error can sit
# anywhere in Θ_1 \ Ω, arbitrarily close to Ω.

# %%
run_ce4 = run_of(mpc_L3, ds_L, [0.27, 0.0])
le_ce4, _ = first_stages(mpc_L3, run_ce4.plans[0])
e1_ce4 = run_ce4.plans[0].E[1]
print(
    f"CE4: τ = {run_ce4.tau}, e[1|0] = {np.round(e1_ce4, 5).tolist()} (in Θ_1: "
    f"{ds_L.theta1.contains(e1_ce4)}, in Ω: {ds_L.Omega.contains(e1_ce4, tol=1e-9)}, distance "
    f"to Ω {ds_L.Omega.distance(e1_ce4):.4f}); ℓ_e(0) = {le_ce4:.3g} vs d_m² = {d2_L:.4g}"
)

# %% [markdown]
# **CE5 — the λ_min(Q) ≥ 1 issue** (`test_printed_dm_claim_needs_lambda_min_Q_at_least_one`).
# Even outside Θ_1, `ℓ_e ≥ λ_min(Q)·dist(e[1|k], Ω)² ≥ λ_min(Q)·d_m²` is all one gets; with
# `Q = 0.05I` (`R = 10I`, `N = 10`, `e0 = (3, 0)`) steps far outside Θ_1 decrease by less
# than d_m² — the proof's "Q with sufficiently high eigenvalues" means `λ_min(Q) ≥ 1`, which the
# corrected theorem replaces by dividing by `λ_min(Q)`. The corrected bound still holds.

# %%
mpc_q005 = controller(ds_L, 0.05, R_W, 10, "set")
run_ce5 = run_of(mpc_q005, ds_L, [3.0, 0.0])
rows_ce5 = proof_rows(mpc_q005, ds_L, run_ce5)
out5 = [r for r in rows_ce5 if not r["in_T1_next"]]
below5 = [r["k"] for r in out5 if r["l_e"] < d2_L]
cb_ce5 = corrected_bound(run_ce5.values[0], d2_L, 0.05)
print(
    f"CE5: {len(out5)} steps with e[1|k] ∉ Θ_1; ℓ_e < d_m² at k = {below5} "
    f"(min ℓ_e there {min(r['l_e'] for r in out5):.4g} vs d_m² = {d2_L:.4g}, "
    f"λ_min(Q) d_m² = {0.05 * d2_L:.4g}); corrected (iii) holds at "
    f"{sum(bool(r['iii_corrected']) for r in out5)}/{len(out5)}; τ = {run_ce5.tau} <= "
    f"corrected bound {cb_ce5}; printed bound {paper_bound(run_ce5.values[0], ds_L.d_m.d_m):.2f}"
)

# %% [markdown]
# **CE6 — Remark 2 ("τ increases with larger Q, R")**
# (`test_remark2_scaling_leaves_closed_loop_unchanged`).
# Scaling Q and R together by `c` multiplies cost (7) by `c`: the minimiser, hence the closed
# loop and τ, are unchanged, while V* and the printed bound scale by `c`. Remark 2 describes the
# printed bound, not τ. (Leader, `e0 = (2, −1)`, `N = 8`; the corrected bound is invariant
# too, up to the floor, since λ_min(cQ) = c λ_min(Q).)
#
# "Unchanged" means: the same *set* of optimal plans. Where the minimiser is not unique (once
# the plan's tail can sit in Ω with inputs in Φ at zero cost, the optimal face is not a point)
# the solver may return a different optimal plan for each `c`, so the trajectories can differ
# slightly from some step on; the exact invariant is `V*_c(e) = c·V*_1(e)` at every `e`, which
# is checked below at the errors of the `c = 1` run.

# %%
ce6 = []
for c in (0.1, 1.0, 10.0) if FAST else (0.01, 0.1, 1.0, 10.0, 100.0):
    mpc = controller(ds_L, 15.0 * c, R_W * c, 8, "set")
    run = run_of(mpc, ds_L, [2.0, -1.0])
    ce6.append(
        (
            c,
            run.tau,
            run.values[0],
            paper_bound(run.values[0], ds_L.d_m.d_m),
            corrected_bound(run.values[0], d2_L, q_min(mpc)),
            run.errors,
            mpc,
        )
    )
    print(
        f"CE6 c = {c:6g} (Q = {15 * c:g}I, R = {10 * c:g}I): τ = {run.tau}, V* = "
        f"{run.values[0]:.6g}, printed bound = {ce6[-1][3]:.1f}, corrected = {ce6[-1][4]}"
    )
ref6 = next(r for r in ce6 if r[0] == 1.0)
ce6_scaling = []  # max relative error of V*_c(e) = c V*_1(e) along the c = 1 run
for c, _, _, _, _, errs, mpc in ce6:
    V1 = np.array([ref6[6].solve(e).V for e in ref6[5]])
    Vc = np.array([mpc.solve(e).V for e in ref6[5]])
    ce6_scaling.append(float(np.max(np.abs(Vc - c * V1) / np.maximum(1.0, c * V1))))
    n = min(len(errs), len(ref6[5]))
    print(
        f"    c = {c:6g}: max |V*_c − c V*_1| / max(1, c V*_1) = {ce6_scaling[-1]:.1e}; "
        f"trajectory differs from c = 1 by {np.abs(errs[:n] - ref6[5][:n]).max():.1e}"
    )

# %% [markdown]
# **CE7 — "V*(e[τ]) = 0" fails in the literal reading**
# (`test_literal_reading_positive_cost_in_theta1`): at `e = (0.2, 0.1) ∈ Θ_1 \ Ω` (`N = 5`) the
# literal optimum is positive, so step (iv) does not follow from (5)–(6).

# %%
sol_ce7 = mpc_L5_lit.solve([0.2, 0.1])
sol_ce7s = mpc_L5_set.solve([0.2, 0.1])
print(
    f"CE7: e = (0.2, 0.1) in Θ_1: {ds_L.theta1.contains(np.array([0.2, 0.1]))}, in Ω: "
    f"{ds_L.Omega.contains(np.array([0.2, 0.1]))}; literal V* = {sol_ce7.V:.4g}, set V* = "
    f"{sol_ce7s.V:.3g} (e[1|k] ∈ Ω: {ds_L.Omega.contains(sol_ce7s.E[1], tol=1e-6)})"
)

# %%
fig, axes = plt.subplots(1, 3, figsize=(16, 5))
ax = axes[0]
draw(ax, ds_L.theta1, color="tab:blue", lw=2, label="Θ_1(Ω, Φ)")
theta1_U = controllable_sets(paper, ds_L.Omega, 1)[0]
draw(ax, theta1_U, color="0.5", ls=":", label="Θ_1(Ω, U)")
draw(ax, ds_L.Omega, color="tab:green", fill=True, alpha=0.4, label="Ω")
annotate_dm(ax, ds_L)
ax.plot(*run_ce1.errors.T, "o-", color="tab:blue", ms=4, label=f"CE1 set, τ = {run_ce1.tau}")
ax.plot(
    *run_ce2.errors.T,
    "s-",
    color="tab:purple",
    ms=3,
    lw=0.8,
    label=f"CE2/3 literal N=5, τ = {run_ce2.tau}",
)
ax.plot(*run_ce4.plans[0].E[:2].T, "x--", color="tab:red", ms=7, label="CE4 e[0], e[1|0]")
ax.plot(0.2, 0.1, "k^", label="CE7 (0.2, 0.1)")
frame(ax, theta1_U, pad=0.05)
ax.set_title("leader: CE1–CE4, CE7")
ax.legend(fontsize=7, loc="lower left")
ax = axes[1]
ax.plot([r["k"] for r in rows_ce5], [r["l_e"] for r in rows_ce5], "o", label="ℓ_e(k), Q = 0.05I")
ax.axhline(d2_L, color="tab:red", label="d_m²")
ax.axhline(0.05 * d2_L, color="tab:green", ls="--", label="λ_min(Q) d_m²")
ax.set_yscale("log")
ax.set_xlabel("k")
ax.set_title(f"CE5: Q = 0.05I from (3, 0), τ = {run_ce5.tau}")
ax.legend(fontsize=7)
ax = axes[2]
cs = [r[0] for r in ce6]
ax.loglog(cs, [r[3] for r in ce6], "o-", label="printed bound")
ax.loglog(cs, [r[4] for r in ce6], "s-", label="corrected bound")
ax.loglog(cs, [r[1] for r in ce6], "k^-", label="τ observed")
ax.set_xlabel("c  (Q = 15c·I, R = 10c·I)")
ax.set_title("CE6: Remark 2 — scaling Q, R")
ax.legend(fontsize=7)
fig.tight_layout()

# %% [markdown]
# ## The corrected statement (`segsets.bound`, module docstring)
#
# **Corrected theorem.** Assume: the *set* reading of (7) with Q ≻ 0 (q = λ_min(Q) > 0) and
# R ≻ 0; nominal dynamics and an exactly optimal MPC; Ω a λ-CIS whose invariance inputs lie in
# Φ ⊆ U; Ω ⊆ E; Ω in the interior of Θ_1 = Θ_1(Ω, Φ); e[0] ∈ Θ_N(Ω, U), N >= 1. Then
#
# 1. from any e ∈ Θ_1 the plan "one step into Ω with an input in Φ, then stay with inputs
#    in Φ" is feasible and costs 0, so V*(e) = 0 and the next error lies in Ω;
# 2. the shifted sequence is feasible and `V*(e[k+1]) <= V*(e[k]) − dist_Q(e[k+1], Ω)²`;
# 3. a point outside Θ_1 is at distance >= d_m from Ω (Θ_1 convex), so while
#    `e[k+1] ∉ Θ_1` the decrease is at least `q d_m²`.
#
# Hence the first step T with e[T] ∈ Θ_1 satisfies `T <= V*(e[0])/(q d_m²) + 1`, and the
# closed loop is in Ω (and stays) from step `T + 1`:
#
# $$\tau \le \left\lfloor \frac{V^*(e[0])}{\lambda_{\min}(Q)\, d_m^2} \right\rfloor + 2.$$
#
# Items 1–3 are steps (iv), (i)+(ii) and (iii)c above. (In item 2, `dist_Q(e[k+1], Ω)²` is
# `ℓ_e(k)` of the set reading: at the optimum `y_1` is the Q-projection of `e*[1|k]`.)
#
# The next cell checks that this text is the one in `segsets/bound.py` (so the two cannot
# drift apart silently).

# %%
doc = " ".join(segsets.bound.__doc__.split())
section = doc[doc.index("Corrected theorem") : doc.index(":func:`certify` evaluates")]
print(section)
STATEMENT_FRAGMENTS = [
    "Assume: the *set* reading of (7) with Q ≻ 0 (q = λ_min(Q) > 0) and R ≻ 0; nominal dynamics "
    "and an exactly optimal MPC; Ω a λ-CIS whose invariance inputs lie in Φ ⊆ U; Ω ⊆ E; Ω in "
    "the interior of Θ_1 = Θ_1(Ω, Φ); e[0] ∈ Θ_N(Ω, U), N >= 1. Then",
    '1. from any e ∈ Θ_1 the plan "one step into Ω with an input in Φ, then stay with inputs in '
    'Φ" is feasible and costs 0, so V*(e) = 0 and the next error lies in Ω;',
    "2. the shifted sequence is feasible and ``V*(e[k+1]) <= V*(e[k]) − dist_Q(e[k+1], Ω)²``;",
    "3. a point outside Θ_1 is at distance >= d_m from Ω (Θ_1 convex), so while ``e[k+1] ∉ Θ_1`` "
    "the decrease is at least ``q d_m²``.",
    "Hence the first step T with e[T] ∈ Θ_1 satisfies ``T <= V*(e[0])/(q d_m²) + 1``, and the "
    "closed loop is in Ω (and stays) from step ``T + 1``:",
    r"\tau \le \left\lfloor \frac{V^*(e[0])}{\lambda_{\min}(Q)\, d_m^2} \right\rfloor + 2.",
]
statement_in_docstring = [f in section for f in STATEMENT_FRAGMENTS]
print("statement fragments found in bound.py:", statement_in_docstring)

# %% [markdown]
# ## `certify`: the corrected bound on exactly re-checked quantities
#
# `segsets.bound.certify` evaluates the corrected bound from: `V0_upper`, the exact rational
# cost of an admissible witness sequence (an upper bound on V*(e[0]), with witness points in Ω
# and Φ); `d_m_sq_lower`, an exact lower bound on d_m²; `q_lower`, an exact lower bound on
# λ_min(Q); and the certificates of Ω, Φ ⊆ U and Θ_1. Run on the leader's (and the follower's)
# start, then every field is re-checked here with `segsets.exact` (no solver).

# %%
certs = {}
for name, rb in robots.items():
    q = rb["q"]
    cert = certify(paper, rb["ds"], q * np.eye(2), R_W * np.eye(2), N_HORIZON, rb["e0"])
    tau_obs = runs[name, "set"]["run"].tau
    certs[name] = cert
    print(f"--- {name}: certify(e0 = {rb['e0'].tolist()}, N = {N_HORIZON}, cost = 'set')")
    print(f"  certified      = {cert.certified}   (reasons: {list(cert.reasons) or 'none'})")
    print(f"  in Θ_N         = {cert.in_feasible_set}, min_steps = {cert.min_steps}")
    print(f"  V0 (float)     = {cert.V0!r}")
    print(f"  V0_upper       = {cert.V0_upper!r}")
    print(f"                 ≈ {float(cert.V0_upper)!r}")
    print(f"  d_m            = {cert.d_m!r}")
    print(f"  d_m_sq_lower   = {cert.d_m_sq_lower!r}")
    print(f"                 ≈ {float(cert.d_m_sq_lower)!r}  (d_m² = {cert.d_m**2!r})")
    print(f"  q_lower        = {cert.q_lower!r}  ≈ {float(cert.q_lower)!r} (λ_min(Q) = {q:g})")
    print(f"  tau_paper      = {cert.tau_paper!r}")
    print(f"  tau_certified  = {cert.tau_certified}   vs τ observed = {tau_obs}")
    print(f"  checks         = {cert.checks}")
cert_lit = certify(
    paper,
    ds_L,
    15.0 * np.eye(2),
    R_W * np.eye(2),
    N_HORIZON,
    robots["leader"]["e0"],
    cost="literal",
)
print(
    f"--- leader, cost = 'literal': certified = {cert_lit.certified}, tau_certified = "
    f"{cert_lit.tau_certified}, reasons = {list(cert_lit.reasons)}"
)

# %% [markdown]
# ### Re-checking the certificate
#
# * the witness inputs are admissible, exactly (`exact.reach_check`: inputs in U, errors in E,
#   `e[N] ∈ Ω` on the exact rational rollout);
# * the witness points lie in Ω and Φ exactly, and `set_cost_exact` on them reproduces
#   `V0_upper` (so it is the cost (7) of an admissible plan, hence `>= V*(e[0])`);
# * `0 < d_m_sq_lower <= d_m²` exactly, with d_m² recomputed by `exact.facet_margin_sq` from
#   the exact vertices of Ω and the rows of Θ_1, and `q_lower < λ_min(Q)` exactly (for
#   `Q = qI`, λ_min is `q`);
# * `corrected_bound(V0_upper, d_m_sq_lower, q_lower)` is `tau_theorem1` (the certificate's
#   `tau_certified` is the smaller of it and the ladder bound below), computed in Fractions.

# %%
recheck = {}
for name, cert in certs.items():
    ds, q = robots[name]["ds"], robots[name]["q"]
    reach = exact.reach_check(
        paper.A,
        paper.B,
        cert.e0,
        cert.inputs,
        paper.U.A,
        paper.U.b,
        paper.E.A,
        paper.E.b,
        ds.Omega.A,
        ds.Omega.b,
    )
    y_in = exact.points_in_halfspaces(ds.Omega.A, ds.Omega.b, cert.y_witness)
    v_in = exact.points_in_halfspaces(ds.phi.A, ds.phi.b, cert.v_witness)
    V_re = set_cost_exact(
        paper,
        cert.e0,
        cert.inputs,
        cert.y_witness,
        cert.v_witness,
        q * np.eye(2),
        R_W * np.eye(2),
        omega=ds.Omega,
        phi=ds.phi,
    )
    # the exact squared margin of Ω (exact vertices) inside the float Θ_1(Ω, Φ)
    Vx = exact.exact_vertices(ds.Omega.A, ds.Omega.b, ds.Omega.vertices)
    margin = exact.facet_margin_sq(ds.theta1.A, ds.theta1.b, Vx)
    tau_re = corrected_bound(cert.V0_upper, cert.d_m_sq_lower, cert.q_lower)
    recheck[name] = dict(
        reach=reach.ok,
        y_in=y_in.ok,
        v_in=v_in.ok,
        V_same=V_re == cert.V0_upper,
        V_upper=float(cert.V0_upper) >= cert.V0 - SLACK * max(1.0, cert.V0),
        d_lower=margin.ok and 0 < cert.d_m_sq_lower <= margin.worst,
        q_lower=cert.q_lower < Fraction(q),
        tau_same=tau_re == cert.tau_theorem1,
        fraction_types=all(
            isinstance(x, Fraction) for x in (cert.V0_upper, cert.d_m_sq_lower, cert.q_lower)
        ),
    )
    print(f"{name}: {recheck[name]}")

# %% [markdown]
# ## The ladder bound: the same proof, charged level by level
#
# The corrected bound divides V*(e[0]) by the decrease of a step *just* outside Θ_1, so it is
# orders of magnitude above τ. The ladder bound (`segsets.bound.ladder_descent`, proof F1–F9
# in the module docstring of `segsets.bound`) uses the same decrease F1,
# `V*(k+1) <= V*(k) − ℓ_k`, with two more facts:
#
# * **V* is convex on Θ_N** (F2: the partial minimum of a jointly convex quadratic over a
#   polyhedron). So on the level sets `S(r) = T ⊕ rP` (T the certified Θ_1, P a polygon
#   circumscribing the ellipse `zᵀQz <= 1`) V* is at most the largest exact witness cost at
#   the vertices, `M_i` at `r_i` (F4), and at most the interpolant `M̄(r)` in between (F5:
#   `S(r)` is a Minkowski convex combination of the neighbouring levels).
# * **Outside `S(r)` the error is far from Ω** (F6): `dist_Q(x, Ω) >= √D r + δ`, with
#   `D = min_k 1/(g_kᵀQ⁻¹g_k)` over P's rows and δ the Q-distance from Ω to ∂T (the segment
#   from the nearest point of Ω to x leaves T through a face, then travels more than r in P's
#   gauge). So `ℓ_k >= g(r) = D r² + 2 s r + δ²` whenever `V*(e[k+1]) > M̄(r)` (F7).
#
# A worst-case descent `ṽ_{k+1}` = the largest value that can follow `ṽ_k` under F7 then
# dominates the closed loop, `V*(e[k]) <= ṽ_k` (F8, by induction: the map is monotone); when
# `ṽ_T = 0`, `e[T] ∈ Θ_1` and the loop is in Ω from `T + 1` on (F9). Below, each step is
# evaluated along the two closed-loop runs, and each ladder is re-checked exactly without a
# solver (`recheck_ladder`: geometry, witness plans, their costs, monotonicity, `s² <= Dδ²`).

# %%
ladder_rows = {}
ladder_checks = {}
for name, rb in robots.items():
    cert, run = certs[name], runs[name, "set"]["run"]
    lad = cert.ladder
    q = rb["q"]
    ladder_checks[name] = recheck_ladder(lad, paper, rb["ds"], q * np.eye(2), R_W * np.eye(2))
    vt = descent_values(Fraction(cert.V0_upper), lad)
    R_ = [float(r) for r in lad.radii]
    M_ = [float(m) for m in lad.M]
    D, d2, s_ = float(lad.D), float(lad.delta_sq), float(lad.s)
    rows = []
    for k in range(len(run.values) - 1):
        v1 = float(run.values[k + 1])
        dd = run.errors[k + 1] - run.plans[k].Y[0]
        ell = float(dd @ (q * np.eye(2)) @ dd)  # ℓ_k >= dist_Q(e[k+1], Ω)²
        w = v1 - SLACK * max(1.0, v1)
        rho = R_[-1] if w > M_[-1] else float(np.interp(w, M_, R_))
        rows.append(
            dict(
                k=k,
                V=float(run.values[k]),
                v_tilde=float(vt[k]) if k < len(vt) else 0.0,
                ell=ell,
                g_rho=D * rho * rho + 2 * s_ * rho + d2 if v1 > SLACK else 0.0,
            )
        )
    ladder_rows[name] = rows
    print(
        f"--- {name}: {len(lad.radii) - 1} levels, {lad.n_witnesses} witness plans; "
        f"D = {float(lad.D):.4g}, δ² = {float(lad.delta_sq):.4g}; recheck: "
        f"{all(ladder_checks[name].values())}"
    )
    print(
        f"  τ observed = {run.tau}, ladder bound = {cert.tau_ladder}, corrected Theorem 1 = "
        f"{cert.tau_theorem1}, min_steps = {cert.min_steps}"
    )
    print("   k       V*(e[k])   ṽ_k (descent)   ℓ_k   g(ρ(V*(e[k+1])))")
    for r in rows:
        print(
            f"  {r['k']:2d} {r['V']:13.4f} {r['v_tilde']:14.4f} {r['ell']:9.4f} {r['g_rho']:9.4f}"
        )

# %% [markdown]
# ## Value-shaped levels: the same proof, with levels that follow V*
#
# Where the ladder loses (a rotation with one input, the 4-D double integrator) its levels
# do not follow V*: on `S(r) = T ⊕ rP` the largest witness cost `M_i` sits at one vertex,
# while elsewhere on the boundary V* is far smaller, so a state just outside `S(r_i)` may
# be close to Ω although V* is above `M_i`. The value-shaped ladder
# (`segsets.bound.value_ladder`, method `"value_ladder"` of `tau_bounds`) keeps the proof and
# changes only the levels. **What the proof needs of the levels** (F4' of `segsets.bound`,
# in any dimension):
#
# * `S_0 = T` (the certified Θ_1, V* = 0 on it) with margin `d_0 = ⌊δ⌋`;
# * for `i >= 1` an exact H-polytope `S_i = {A_i x <= b_i}` whose **exact vertex set**
#   (`exact.exact_vertices`, proved complete by its solver-free walk) carries witness plans
#   of exact cost `<= M_i`: then `S_i ⊆ Θ_N` and, V* being convex (F2), `V* <= M_i` on `S_i`;
#   `M` nondecreasing;
# * a margin `d_i <= min_f (b_f − h_Ω(a_f)) / ‖a_f‖_{Q⁻¹}` over the rows: by Cauchy–Schwarz,
#   a point beyond row f is at Q-distance `>= (b_f − h_Ω(a_f))/‖a_f‖_{Q⁻¹}` from Ω, so
#   `S_i ⊇ Ω ⊕ d_i·{zᵀQz <= 1}`.
#
# Nesting is not needed. For `r = i + t` the Minkowski combination `(1−t)S_i + tS_{i+1}`
# contains `Ω ⊕ ((1−t)d_i + t d_{i+1})·{zᵀQz <= 1}` (Ω and the ellipsoid are convex) and
# carries `V* <= (1−t)M_i + tM_{i+1}` (convexity of V*); if `V*(x)` exceeds that, x is outside
# it, and outside every `S_j` with `M_j <=` that value, so its Q-distance to Ω is at least
# `max(e_i, d̄(r))` (e_i the running maximum of the margins). That is F5–F7 with this `g`;
# F8–F9 are unchanged. How the rows were chosen (the float V* of the witness problem, sampled
# along rays from Ω's centre and read off at levels `c_i = V0 (i/L)²`, the hull of those points
# and of T's vertices) is not part of the proof: a bad choice gives a worse bound, never a
# wrong one. `recheck_ladder` re-checks a value ladder with no solver: the exact vertices of
# every stored H-polytope against the witness plans' points, the plans and their costs, each
# margin (squared, against the exact Q-distance²), `d_0² <= δ²`, and monotonicity.
#
# Below: a rotation with one input, the classic and the value-shaped ladders, the closed loop,
# each step of the proof along it, and the exact re-check.

# %%
from segsets.bound import VALUE_LADDER  # noqa: E402

sys.path.insert(0, "benchmarks")
from certify_limit import ideal_steps, kept_rotation, samples  # noqa: E402

kept = kept_rotation()  # A = 1.02·Rot(0.3), B = (0, 0.3)ᵀ, Q = [[2, .5], [.5, 1]], R = 1, N = 7
rot, ds_rot, Q_rot, R_rot = kept["system"], kept["ds"], kept["Q"], kept["R"]
N_rot, e0_rot = kept["N"], kept["e0"]  # e0 in layer 6 of Θ_7
c_rot = ds_rot.Omega.vertices.mean(axis=0)
cert_rot = certify(rot, ds_rot, Q_rot, R_rot, N_rot, e0_rot, value_levels="always")
vlad = cert_rot.ladders[VALUE_LADDER]
run_rot = nominal_run(
    FiniteTimeMPC(rot, ds_rot.Omega, ds_rot.phi, Q_rot, R_rot, N_rot),
    e0_rot,
    omega=ds_rot.Omega,
    max_steps=200,
)
vcheck = recheck_ladder(vlad, rot, ds_rot, Q_rot, R_rot)
vt_rot = descent_values(Fraction(cert_rot.V0_upper), vlad)
v_rows = []
Qs_rot = 0.5 * (Q_rot + Q_rot.T)
for k in range(len(run_rot.values) - 1):
    v1 = float(run_rot.values[k + 1])
    dd = run_rot.errors[k + 1] - run_rot.plans[k].Y[0]
    ell = float(dd @ Qs_rot @ dd)
    # the largest level index r with M̄(r) < V*(e[k+1]) (a float search; g is exact)
    Mv = [float(m) for m in vlad.M]
    w = v1 - SLACK * max(1.0, v1)
    if w <= 0:
        g_here = 0.0
    elif w > Mv[-1]:
        g_here = float(vlad.g(vlad.radii[-1]))
    else:
        i = next(j for j in range(len(Mv)) if Mv[j] >= w)
        r = 0.0 if i == 0 else (i - 1) + (w - Mv[i - 1]) / (Mv[i] - Mv[i - 1])
        g_here = float(vlad.g(Fraction(r)))
    v_rows.append(
        dict(
            k=k,
            V=float(run_rot.values[k]),
            vt=float(vt_rot[k]) if k < len(vt_rot) else 0.0,
            ell=ell,
            g=g_here,
        )
    )
print(
    f"rotation, one input: τ observed = {run_rot.tau}, min_steps = {cert_rot.min_steps}, "
    f"ladder = {cert_rot.tau_ladder}, value ladder = {cert_rot.tau_value_ladder}, "
    f"corrected Theorem 1 = {cert_rot.tau_theorem1}; τ_certified = {cert_rot.tau_certified}"
)
print(f"value ladder: {len(vlad.radii) - 1} levels; exact re-check {vcheck}")
print("   k       V*(e[k])   ṽ_k (descent)   ℓ_k   g at V*(e[k+1])")
for r in v_rows:
    print(f"  {r['k']:2d} {r['V']:13.4f} {r['vt']:14.4f} {r['ell']:9.4f} {r['g']:9.4f}")

fig, ax = plt.subplots(1, 2, figsize=(10, 4.6))
for a, lad, title in (
    (ax[0], cert_rot.ladder, "ladder (T ⊕ rP, clipped)"),
    (ax[1], vlad, "value-shaped"),
):
    for plans in lad.witnesses:
        P = np.array([[float(c) for c in p[0]] for p in plans])
        ctr = P.mean(axis=0)
        P = P[np.argsort(np.arctan2(P[:, 1] - ctr[1], P[:, 0] - ctr[0]))]
        a.add_patch(PolygonPatch(P, fill=False, lw=0.8, color="tab:blue"))
    a.add_patch(
        PolygonPatch(
            ds_rot.Omega.vertices[np.argsort(np.arctan2(*(ds_rot.Omega.vertices - c_rot).T[::-1]))],
            color="tab:green",
            alpha=0.5,
        )
    )
    a.plot(run_rot.errors[:, 0], run_rot.errors[:, 1], "k.-", lw=1)
    a.set_title(title)
    a.set_aspect("equal")
    a.autoscale()
plt.show()

# %% [markdown]
# ### How far any one-step descent can go
#
# Both ladders are certificates of one kind: they use only the V* values and the one-step
# floor `V*(e[k+1]) <= V*(e[k]) − dist_Q(e[k+1], Ω)²`. However exactly V* is known, their
# worst case is a sequence `w_{k+1} + m(w_{k+1}) <= w_k` with
# `m(w) = inf{dist_Q(x, Ω)² : x ∈ Θ_N, V*(x) >= w}`; sampling x gives `m̂ >= m`, so the
# longest sequence under `m̂` (`benchmarks/certify_limit.py`) is a **lower bound on the τ of
# every certificate of this kind** (a float computation from solver values, not a
# certificate). On this instance it exceeds **3× τ_observed** (24 steps from a 60 × 60 grid,
# 26 from 120 × 120, against τ = 7): the goal "max ratio <= 3" is out of reach for
# every descent certificate built on the one-step floor, whatever its levels. What is left
# needs the dynamics over several steps, not better levels: the start block below.

# %%
lim_vals, lim_dist = samples(kept, grid=60 if FAST else 120, rays=0)
lim_rot = ideal_steps(float(run_rot.values[0]), lim_vals, lim_dist)
print(
    f"any one-step descent certificate needs >= {lim_rot} steps here ({len(lim_vals)} samples);"
    f" τ observed = {run_rot.tau}, value ladder = {cert_rot.tau_value_ladder}"
)

# %%
assert all(vcheck.values()), vcheck
assert cert_rot.certified and cert_rot.tau_bounds[VALUE_LADDER]["certified"]
for r in v_rows:
    assert r["V"] <= r["vt"] + SLACK * max(1.0, r["vt"]), r  # F8 with value-shaped levels
    assert r["ell"] >= r["g"] - SLACK * max(1.0, r["ell"]), r  # F7 with value-shaped levels
assert cert_rot.min_steps <= run_rot.tau <= cert_rot.tau_certified
assert cert_rot.tau_certified == min(
    b["tau"] for b in cert_rot.tau_bounds.values() if b["certified"]
)
assert run_rot.tau <= lim_rot <= cert_rot.tau_value_ladder
assert lim_rot > 3 * run_rot.tau, (lim_rot, run_rot.tau)  # the 3× goal is out of reach here

# %% [markdown]
# ## The multi-step start block (F11, `segsets.multistep`)
#
# At the start the state is known, so the first m steps can be charged their **joint** cost
# instead of m one-step floors. Let
# `J_m(e0) = min_{u_0..u_{m−1} ∈ U} Σ_{t=1}^{m} dist_Q(e_t, Ω)² + dist_R(u_{t−1}, Φ)²`
# (free dynamics, no state or terminal constraint: a relaxation).
#
# 1. Summing F1 over the first m closed-loop steps: `V*(e[m]) <= V*(e[0]) − Σ_{k<m} ℓ_k`.
# 2. The closed loop's inputs are in U, so `Σ_{k<m} ℓ_k` is one of the values J_m minimises:
#    `V*(e[m]) <= V_up − J_m(e0)`, with `V_up` the exact witness bound.
# 3. Any lower bound of J_m will do. Weak duality gives one for **any** multipliers μ_t, ν_s
#    (formula in `segsets.multistep`): the Lagrangian's inner minimum separates into
#    `−¼ μᵀQ⁻¹μ` terms, support functions of Ω and Φ (maxima over their exact vertices), a
#    linear function of each u_s minimised over U's exact vertices, and `(A e0)ᵀλ_1`. It is
#    evaluated in `Fraction`s; the float QP only proposes the multipliers
#    (`μ_t = 2Q y_t`, `ν_s = 2R q_s` at its optimum).
# 4. The ladder's worst-case descent (F8) holds from any time with V* below its start value,
#    so from `c = max(0, V_up − J_lower)` at step m: `τ <= m + ladder_descent(c)`.
#
# For a region of starts (or the reachable set after the last relocation) the start x joins
# the inner minimum, a linear function minimised over the region's exact vertices.
#
# Below, on the kept rotation: the block's bound for every length m, the two inequalities
# (2) and (3) along the closed loop, and the solver-free re-check.

# %%
from segsets.multistep import recheck_start_block, start_block  # noqa: E402

blk = cert_rot.start_block
start_rot = [tuple(Fraction(float(v)) for v in e0_rot)]
ms_check = recheck_start_block(
    blk, rot, ds_rot, Q_rot, R_rot, start_rot, cert_rot.ladders[blk.ladder]
)
ell_rot = []
for k in range(len(run_rot.plans)):
    pl = run_rot.plans[k]
    de = run_rot.errors[k + 1] - pl.Y[0]
    du = pl.U[0] - (pl.Vp[0] if pl.Vp is not None else pl.U[0])
    ell_rot.append(float(de @ (0.5 * (Q_rot + Q_rot.T)) @ de + du @ R_rot @ du))
ms_rows = []
for m in range(1, N_rot + 3):
    b = start_block(
        rot,
        ds_rot,
        Q_rot,
        R_rot,
        N_rot,
        starts=start_rot,
        V_upper=cert_rot.V0_upper,
        ladders=cert_rot.ladders,
        lengths=[m],
    )
    vm = float(run_rot.values[m]) if m < len(run_rot.values) else 0.0
    ms_rows.append(
        dict(m=m, J=float(b.J_lower), spent=sum(ell_rot[:m]), V_m=vm, c=float(b.c), tau=b.tau)
    )
print(f"tau_obs = {run_rot.tau}; one-step kind >= {lim_rot}; ladder {cert_rot.tau_ladder}")
print(" m   J_lower   Σ ℓ (loop)   V*(e[m])   c = V_up − J   τ <= m + descent(c)")
for r in ms_rows:
    print(
        f"{r['m']:2d}  {r['J']:8.4f}  {r['spent']:10.4f}  {r['V_m']:9.5f}  {r['c']:12.6f}"
        f"  {r['tau']:4d}"
    )
print(f"best: m = {blk.m}, τ_multistep = {cert_rot.tau_multistep}; re-check {ms_check}")

# %%
assert all(ms_check.values()), ms_check
for r in ms_rows:
    assert r["J"] <= r["spent"] + SLACK * max(1.0, r["spent"]), r  # (2)-(3): below the loop's
    assert r["V_m"] <= r["c"] + SLACK * max(1.0, float(cert_rot.V0_upper)), r  # V*(e[m]) <= c
    assert r["tau"] >= run_rot.tau, r  # every length's bound holds
assert cert_rot.tau_certified == cert_rot.tau_multistep == min(r["tau"] for r in ms_rows)
assert cert_rot.tau_multistep <= 1.5 * run_rot.tau < 3 * run_rot.tau < lim_rot

# %% [markdown]
# ## A sweep over Θ_N: where the printed bound fails, and that the corrected one never does
#
# Set reading, `N = 10`, starts on a grid of Θ_10 (box 5.1 about `e_s`) plus a shell of
# starts just outside Θ_1(Ω, Φ) (∞-distance 0.27–0.35 from `e_s`, where V* is small). The
# printed bound fails only in that thin shell — exactly where its missing "+1" matters — and is
# loose by orders of magnitude elsewhere; the corrected bound holds everywhere. (SEGSETS_FAST
# shrinks the grid.)
#
# The sweep also shows that τ can exceed N: from starts with `min_steps = 10 = N` the closed
# loop needs more than 10 steps, because the receding horizon re-plans and the terminal
# constraint moves with it. Neither the printed nor the corrected theorem claims `τ ≤ N`.

# %%
n_grid = 7 if FAST else 17
n_shell = 8 if FAST else 24
sweep = {}
for name, rb in robots.items():
    ds, e_s = rb["ds"], ROBOTS[name][0]
    mpc = runs[name, "set"]["mpc"]
    g = np.linspace(-5.0, 5.0, n_grid)
    starts = [e_s + np.array([a, b]) for a in g for b in g]
    for s in np.linspace(0.27, 0.35, 3):
        for th in np.linspace(0.0, 2 * np.pi, n_shell, endpoint=False):
            d = np.array([np.cos(th), np.sin(th)])
            starts.append(e_s + s * d / np.abs(d).max())
    res = []
    for e0 in starts:
        run = run_of(mpc, ds, e0)
        pb = paper_bound(run.values[0], ds.d_m.d_m)
        cb = corrected_bound(run.values[0], ds.d_m.d_m**2, q_min(mpc))
        ms = (
            0
            if ds.Omega.contains(e0)
            else next(k for k, T in enumerate(rb["thetas"], start=1) if T.contains(e0))
        )
        res.append((run.values[0], run.tau, pb, cb, ms))
    sweep[name] = np.array(res, dtype=float)
    arr = sweep[name]
    n_pb, n_cb = int((arr[:, 1] > arr[:, 2]).sum()), int((arr[:, 1] > arr[:, 3]).sum())
    print(
        f"{name}: {len(arr)} starts; printed bound violated at {n_pb}, corrected bound "
        f"violated at {n_cb}; max τ = {int(arr[:, 1].max())}, max τ − min_steps = "
        f"{int((arr[:, 1] - arr[:, 4]).max())}, starts with τ > N: "
        f"{int((arr[:, 1] > N_HORIZON).sum())}"
    )

# %%
fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
for ax, (name, arr) in zip(axes, sweep.items()):
    pos = arr[:, 0] > 1e-9
    ax.semilogx(arr[pos, 0], arr[pos, 1], "k.", label="τ observed")
    viol = pos & (arr[:, 1] > arr[:, 2])
    ax.semilogx(arr[viol, 0], arr[viol, 1], "ro", mfc="none", ms=8, label="printed bound fails")
    v = np.logspace(np.log10(arr[pos, 0].min()), np.log10(arr[pos, 0].max()), 400)
    d2, q = robots[name]["ds"].d_m.d_m ** 2, robots[name]["q"]
    ax.semilogx(v, v / d2 + 1, "-", label="printed V*/d_m² + 1")
    ax.semilogx(v, np.floor(v / (q * d2)) + 2, "-", label="corrected ⌊V*/(q d_m²)⌋ + 2")
    ax.set_ylim(0, max(14, arr[:, 1].max() + 2))
    ax.set_xlabel("V*(e[0])")
    ax.set_ylabel("steps")
    ax.set_title(f"{name}: starts in Θ_10, set reading (V* > 0)")
    ax.legend(fontsize=7)
fig.tight_layout()

# %% [markdown]
# ## Assertions
#
# Everything claimed above, checked. First the **set reading** along the two runs: every
# step of the proof, in its corrected form, holds at every closed-loop step; the proof's
# identity `V_shift = V*(k) − ℓ_e − ℓ_u` holds; the bound holds, with the certificate.

# %%
for name, rb in robots.items():  # the sets as described
    assert rb["ds"].omega.certified and rb["ds"].theta1_certified, name
    assert abs(rb["ds"].d_m.d_m - (1 + LAM) * RHO) < 1e-12, name  # h·φ, φ = (1+λ)ρ/h
    assert all(a.is_subset(b) for a, b in itertools.pairwise(rb["thetas"])), name  # nested
    assert rb["thetas"][-1].contains(rb["e0"]) and rb["min_steps"] == 6, name
for name in robots:
    rr = runs[name, "set"]
    run, rows, ds = rr["run"], rr["rows"], robots[name]["ds"]
    assert run.tau is not None and run.statuses and set(run.statuses) <= {"optimal"}, name
    assert all(r["i"] for r in rows), (name, "(i)")
    assert all(r["ii"] and r["ii_opt"] and r["ii_shift"] for r in rows), (name, "(ii)")
    for r in rows:  # the proof's identity in the set reading
        assert abs(r["V_shift"] - (r["V"] - r["l_e"] - r["l_u"])) <= SLACK * max(1.0, r["V"])
    assert all(r["iii_corrected"] for r in rows if r["iii_corrected"] is not None), name
    assert any(r["iii_corrected"] is not None for r in rows), name
    assert all(r["iv"] for r in rows if r["iv"] is not None), (name, "(iv)")
    assert run.values[run.tau] <= SLACK, name  # V*(e[τ]) = 0
    b = bounds[name, "set"]
    assert b["T"] <= b["T_lim"], name  # first step in Θ_1
    assert b["tau"] <= b["T"] + 1, name
    assert b["tau"] <= b["cb"], name  # corrected bound
    cert = certs[name]
    assert cert.certified and cert.in_feasible_set, (name, cert.reasons)
    assert b["tau"] <= cert.tau_certified, name  # certified bound
    assert all(recheck[name].values()), (name, recheck[name])
    assert cert.min_steps == robots[name]["min_steps"] <= N_HORIZON, name
# the ladder bound: every step of its proof along the runs, the exact re-check, the bound
for name in robots:
    cert, run = certs[name], runs[name, "set"]["run"]
    assert all(ladder_checks[name].values()), (name, ladder_checks[name])  # F4, F6
    for r in ladder_rows[name]:
        assert r["V"] <= r["v_tilde"] + SLACK * max(1.0, r["v_tilde"]), (name, r)  # F8
        assert r["ell"] >= r["g_rho"] - SLACK * max(1.0, r["ell"]), (name, r)  # F7
    assert ladder_descent(cert.V0_upper, cert.ladder) == cert.tau_ladder  # F9
    assert cert.min_steps <= run.tau <= cert.tau_ladder < cert.tau_theorem1, name
    assert cert.tau_certified == min(cert.tau_ladder, cert.tau_multistep or cert.tau_ladder), name
# the literal reading is never certified
assert not cert_lit.certified and cert_lit.tau_certified is None
assert any("literal" in r for r in cert_lit.reasons)
# the corrected statement shown above is bound.py's
assert all(statement_in_docstring), statement_in_docstring
# the sweep: the corrected bound never fails; the printed one does, in the shell
for name, arr in sweep.items():
    assert np.all(arr[:, 1] <= arr[:, 3]), name
    assert np.any(arr[:, 1] > arr[:, 2]), name

# %% [markdown]
# The **printed** claims: the bound is violated in the kept counterexample (and for any Q);
# `d_m² ≤ ℓ_e` before arrival fails in the kept counterexample, on the paper's own leader run
# (k = 8 = τ − 2), and for `λ_min(Q) < 1` even outside Θ_1; Remark 2 describes V* and the
# printed bound, not τ.

# %%
assert run_ce1.tau == 2 and pb_ce1 < 2 and abs(pb_ce1 - 1.64) < 0.01, (run_ce1.tau, pb_ce1)
assert abs(run_ce1.values[0] - 0.0173) < 1e-4
assert run_ce1.tau <= cb_ce1 == 2
assert run_ce1f.tau == 2 and pb_ce1f < 2 and run_ce1f.tau <= cb_ce1f
for q, ms, tau, pb, cb in ce1b:
    assert ms == 2 and tau >= 2 and pb < 2 and tau <= cb, q
assert run_ce4.tau == 2 and le_ce4 < 0.05 * d2_L
assert ds_L.theta1.contains(e1_ce4) and not ds_L.Omega.contains(e1_ce4, tol=1e-9)
leader_rows = runs["leader", "set"]["rows"]
assert [r["k"] for r in leader_rows if r["iii_printed"] is False] == [8]
assert below5 and all(bool(r["iii_corrected"]) for r in out5) and run_ce5.tau <= cb_ce5
taus6 = {r[1] for r in ce6}
assert len(taus6) == 1, taus6  # τ does not move with c
for (c1, _, V1, pb1, *_), (c2, _, V2, pb2, *_) in itertools.pairwise(ce6):
    assert np.isclose(V2 / V1, c2 / c1, rtol=1e-5) and pb2 > pb1
assert max(ce6_scaling) < 1e-5, ce6_scaling  # V*_c = c V*_1 everywhere

# %% [markdown]
# The **literal** reading: recursive feasibility holds, but the printed decrease fails at
# `k = 1, 2` of the kept counterexample (and at `k = 3, 5` of the leader run from (3, −2)),
# the proof's link `V_shift ≤ V*(k) − ℓ_e` fails at most steps of both runs, the corrected
# bound fails (`τ = 7 > 6`), and V* > 0 inside Θ_1 \ Ω.

# %%
assert 1 in ce2_fail and 2 in ce2_fail, ce2_fail
assert all(r["ii"] for r in rows_ce2s)
assert run_ce2.tau == 7 and cb_ce3 == 6 and run_ce2.tau > cb_ce3
assert set(taus_ce3.values()) == {7}
assert sol_ce7.ok and sol_ce7.V > 1e-3 and sol_ce7s.V <= SLACK
for name in robots:
    rows = runs[name, "literal"]["rows"]
    assert all(r["i"] for r in rows), name  # (i) holds
    assert all(r["ii_opt"] for r in rows), name  # optimality link holds
    assert sum(not r["ii_shift"] for r in rows) > len(rows) // 2, name  # the shift link fails
    assert any(r["iv"] is False for r in rows), name  # V* > 0 somewhere in Θ_1
assert [r["k"] for r in runs["leader", "literal"]["rows"] if not r["ii"]] == [3, 5]
elapsed = time.perf_counter() - T_START
print(f"all assertions passed ({elapsed:.1f} s, SEGSETS_FAST={int(FAST)})")

# %%
plt.close("all")
