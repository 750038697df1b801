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
# # Sets gallery: the paper's desired sets, drawn and re-checked
#
# This notebook draws the sets of Sec. II and Remark 1 of the letter (Gupta, Kumar, Tripathy,
# Shah) for the paper's simulation model — `A = I`, `B = hI`, `h = 0.2`, `‖u_e‖∞ ≤ 2.5`,
# `λ = 0.65`, a λ-CIS of radius `ρ = 0.1` around `e_s` — for a leader (`e_s = 0`) and a
# follower (slot `e_s = (0.4, 0)`, i.e. `r = 0.4` along the first axis):
#
# * Ω_e, the input set Φ(Ω_e) (in input space), Θ_1(Ω_e, Φ(Ω_e)) and `d_m` of eq. (9);
# * the nested N-step controllable sets Θ_1 … Θ_N(Ω_e, U) for the paper's horizon `N = 10`;
#
# and then two systems whose maximal λ-CIS takes several iterations, drawn step by step.
#
# A picture proves nothing, so every certificate segsets returns is **re-checked here by
# calling the exact rational checkers of `segsets.exact` directly** (no solver involved), and
# the notebook ends in `assert` cells. `E` is taken as the box `‖e‖∞ ≤ 50` (the paper only
# says "closed, containing the origin"). Set `SEGSETS_FAST=1` to sample boundaries more
# coarsely (CI does); nothing here is expensive either way.

# %%
import math
import os
import sys
from fractions import Fraction
from itertools import pairwise

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # headless script run
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon as PolygonPatch

from segsets import Polytope, exact
from segsets.sets import (
    LinearSystem,
    controllable_sets,
    desired_sets,
    lambda_contractive_set,
    min_steps,
    reach_inputs,
)

FAST = os.environ.get("SEGSETS_FAST", "") not in ("", "0")
N_EDGE_SAMPLES = 50 if FAST else 400

H, U_MAX, LAM, RHO, R = 0.2, 2.5, 0.65, 0.1, 0.4
N_HORIZON = 10
E_MAX = 50.0
SLOTS = {"leader": np.array([0.0, 0.0]), "follower": np.array([R, 0.0])}

paper = LinearSystem.integrator(h=H, u_max=U_MAX, e_max=E_MAX)


def draw(ax, P, **kw):
    """Draw a 2-D polytope (its vertices are counter-clockwise) as a matplotlib patch."""
    kw.setdefault("fill", False)
    patch = PolygonPatch(np.asarray(P.vertices), closed=True, **kw)
    ax.add_patch(patch)
    return patch


def frame(ax, P, pad=0.1):
    V = P.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    w = pad * float(max(hi - lo))
    ax.set_xlim(lo[0] - w, hi[0] + w)
    ax.set_ylim(lo[1] - w, hi[1] + w)
    ax.set_aspect("equal")


def floats(points):
    return np.array([[float(c) for c in p] for p in points])


# %% [markdown]
# ## The leader's and the follower's desired sets
#
# `desired_sets` returns Ω_e (a certified λ-CIS, Remark 1), Φ(Ω_e), Θ_1(Ω_e, Φ(Ω_e)) and
# `d_m`. For this model the closed forms are (with `φ = min(u_max, (1+λ)ρ/h)`): Φ is the box
# of half-width φ about `u_s = 0`, Θ_1 the box of half-width `ρ + hφ` about `e_s`, and
# `d_m = hφ`; Θ_k(Ω_e, U) is the box of half-width `ρ + k h u_max`.

# %%
phi_hw = min(U_MAX, (1 + LAM) * RHO / H)
sets = {}
for name, e_s in SLOTS.items():
    ds = desired_sets(paper, e_s, RHO, LAM)
    thetas = controllable_sets(paper, ds.Omega, N_HORIZON)
    sets[name] = (ds, thetas)
    print(
        f"{name}: e_s = {e_s.tolist()}, Ω certified = {ds.omega.certified}, "
        f"Θ_1 certified = {ds.theta1_certified}, d_m = {ds.d_m.d_m:.12g} "
        f"(closed form hφ = {H * phi_hw:.12g}); note: {ds.note or '-'}"
    )

# %%
fig, axes = plt.subplots(2, 3, figsize=(14, 9))
for row, (name, (ds, thetas)) in zip(axes, sets.items()):
    e_s = SLOTS[name]
    ax_zoom, ax_phi, ax_far = row
    # Ω_e, Θ_1(Ω_e, Φ) and d_m
    draw(ax_zoom, ds.theta1, color="tab:blue", lw=2, label="Θ_1(Ω_e, Φ(Ω_e))")
    draw(ax_zoom, ds.Omega, color="tab:green", fill=True, alpha=0.4, label="Ω_e")
    i = ds.d_m.facet
    a = ds.theta1.A[i]
    # from the middle of Ω_e's face that is extreme along the closest facet's normal a
    V_om = ds.Omega.vertices
    x_om = V_om[np.isclose(V_om @ a, (V_om @ a).max())].mean(axis=0)
    x_th = x_om + ds.d_m.d_m * a
    ax_zoom.annotate(
        "", xy=x_th, xytext=x_om, arrowprops=dict(arrowstyle="<->", color="tab:red", lw=1.5)
    )
    ax_zoom.text(*(0.5 * (x_om + x_th) + 0.01), f"d_m = {ds.d_m.d_m:.3f}", color="tab:red")
    ax_zoom.plot(*e_s, "k+")
    frame(ax_zoom, ds.theta1, pad=0.15)
    ax_zoom.set_title(f"{name}: Ω_e and Θ_1(Ω_e, Φ), e_s = {tuple(e_s.tolist())}")
    ax_zoom.legend(loc="lower left", fontsize=8)
    # Φ(Ω_e) in input space, inside U
    draw(ax_phi, paper.U, color="k", ls="--", label="U")
    draw(ax_phi, ds.phi, color="tab:orange", fill=True, alpha=0.4, label="Φ(Ω_e)")
    ax_phi.plot(*ds.omega.witnesses.T, "k.", ms=4, label="λ-CIS witnesses")
    frame(ax_phi, paper.U)
    ax_phi.set_title(f"{name}: Φ(Ω_e) ⊆ U (input space)")
    ax_phi.legend(loc="lower left", fontsize=8)
    # nested Θ_1 … Θ_N(Ω_e, U)
    cmap = plt.get_cmap("viridis")
    for k, T in enumerate(thetas, start=1):
        draw(ax_far, T, color=cmap(k / (N_HORIZON + 1)), lw=1)
    draw(ax_far, ds.Omega, color="tab:green", fill=True)
    frame(ax_far, thetas[-1], pad=0.05)
    ax_far.set_title(f"{name}: Θ_1 … Θ_{N_HORIZON}(Ω_e, U)")
fig.tight_layout()

# %% [markdown]
# ### Re-checking the certificates of the paper's sets, exactly
#
# * **λ-CIS:** the exact vertices of Ω_e (recomputed with `exact.exact_vertices`) and the
#   returned witness inputs satisfy `A v + B w ∈ e_s + λ_cert(Ω − e_s)`, `w ∈ U`
#   (`exact.lambda_cis_check`).
# * **Θ_1(Ω_e, Φ):** each exact vertex of Θ_1, shrunk by the same 1e-9 the library uses when
#   rounding bites (see the note above), has a one-step witness in Φ landing in Ω_e
#   (`exact.reach_check`). By convexity this proves the shrunk Θ_1 lies in the true Θ_1.
# * **`d_m`:** `exact.facet_margin_sq` gives the exact squared margin of Ω_e in Θ_1; the
#   library's exact lower bound must not exceed it, and both must agree with the float
#   `d_m` and with distances sampled on ∂Θ_1.

# %%
checks = {}
for name, (ds, _) in sets.items():
    om = ds.omega
    Om = om.set
    Vx = exact.exact_vertices(Om.A, Om.b, om.vertices)
    cis = exact.lambda_cis_check(
        paper.A,
        paper.B,
        paper.U.A,
        paper.U.b,
        Om.A,
        Om.b,
        om.lam_certified,
        om.e_s,
        Vx,
        om.witnesses,
    )
    # Θ_1 witnesses, vertex by vertex
    T = ds.theta1
    scale = max(1.0, float(np.abs(T.b).max()))
    T_in = Polytope.from_halfspaces(T.A, T.b - 1e-9 * scale)
    VT = exact.exact_vertices(T_in.A, T_in.b, T_in.vertices)
    sys_phi = LinearSystem(paper.A, paper.B, ds.phi, paper.E)
    reach = []
    for v in VT:
        w = reach_inputs(sys_phi, Om, np.array([float(c) for c in v]), 1)
        reach.append(
            exact.reach_check(
                paper.A, paper.B, v, w, ds.phi.A, ds.phi.b, paper.E.A, paper.E.b, Om.A, Om.b
            )
        )
    phi_in_U = exact.subset_check(
        exact.exact_vertices(ds.phi.A, ds.phi.b, ds.phi.vertices), paper.U.A, paper.U.b
    )
    # d_m: exact squared margin of Ω in the float Θ_1, and sampled boundary distances
    margin = exact.facet_margin_sq(T.A, T.b, Vx)
    VTf = T.vertices
    edges = [(VTf[j], VTf[(j + 1) % len(VTf)]) for j in range(len(VTf))]
    s = np.linspace(0.0, 1.0, N_EDGE_SAMPLES)
    samples = np.vstack([p + s[:, None] * (q - p) for p, q in edges])
    sampled = np.array([Om.distance(x) for x in samples])
    checks[name] = dict(
        cis=cis, reach=reach, phi_in_U=phi_in_U, margin=margin, sampled_min=float(sampled.min())
    )
    print(
        f"{name}: λ-CIS exact check ok={cis.ok} at λ_cert = {float(om.lam_certified):.12g}; "
        f"{sum(c.ok for c in reach)}/{len(reach)} Θ_1 vertex witnesses ok; Φ ⊆ U ok="
        f"{phi_in_U.ok}"
    )
    print(
        f"    d_m = {ds.d_m.d_m:.15g}, exact margin² of the float Θ_1 = "
        f"{float(margin.worst):.15g} (√ = {math.sqrt(margin.worst):.15g}), library lower "
        f"bound = {float(ds.d_m.d_m_sq_lower):.15g}, sampled min distance = "
        f"{checks[name]['sampled_min']:.15g}"
    )

# %% [markdown]
# ### How many steps from the paper's initial errors?
#
# `min_steps` is the smallest `k` with `e[0] ∈ Θ_k(Ω_e, U)`; for this model it is
# `⌈(‖e[0] − e_s‖∞ − ρ)/(h u_max)⌉`. Its witness input sequence is replayed exactly with
# `exact.reach_check`. Note what this says about Theorem 1's assumption
# `e[0] ∈ Θ_N(Ω_e, U)`: with `N = 10`, Θ_10 is the box of half-width `ρ + 10·h·u_max = 5.1`,
# and **none** of the paper's initial errors (all with `‖e[0]‖∞ ≥ 10`) lies in it — the
# theorem's hypothesis does not hold at `k = 0` in the paper's own scenario.

# %%
initial_errors = {
    1: ([20, 5], "leader"),
    2: ([5, 10], "follower"),
    3: ([5, 20], "leader"),
    4: ([10, 5], "follower"),
    5: ([10, -5], "follower"),
}
steps = {}
for robot, (e0, role) in initial_errors.items():
    ds, thetas = sets[role]
    e0 = np.array(e0, dtype=float)
    ms = min_steps(paper, ds.Omega, e0)
    chk = exact.reach_check(
        paper.A,
        paper.B,
        e0,
        ms.inputs_sequence,
        paper.U.A,
        paper.U.b,
        paper.E.A,
        paper.E.b,
        ds.Omega.A,
        ds.Omega.b,
    )
    closed = math.ceil((np.abs(e0 - SLOTS[role]).max() - RHO) / (H * U_MAX))
    in_theta_N = bool(thetas[-1].contains(e0))
    steps[robot] = (ms, chk, closed, in_theta_N)
    print(
        f"robot {robot} ({role}) e0 = {e0.tolist()}: min steps = {ms.steps} (closed form "
        f"{closed}), witness exact ok = {chk.ok}, e0 ∈ Θ_{N_HORIZON}: {in_theta_N}"
    )

# %% [markdown]
# ## A maximal λ-CIS that takes several iterations: a double integrator
#
# `A = [[1, 0.5], [0, 1]]`, `B = [[0.125], [0.5]]`, `U = [−0.5, 0.5]`, `X = E = ‖e‖∞ ≤ 1`,
# `λ = 0.9`. `keep_history=True` returns every iterate `Ω_{k+1} = Ω_k ∩ Pre(λ Ω_k)`.
# Arrows go from each vertex `v` of the final set to `A v + B w_v`, its witness successor,
# which lands in `λ Ω`.


# %%
def cis_figure(system, res, title):
    fig, ax = plt.subplots(figsize=(8, 6))
    cmap = plt.get_cmap("plasma")
    n = len(res.history)
    for k, P in enumerate(res.history):
        draw(ax, P, color=cmap(k / max(1, n)), lw=1, label=f"Ω_{k}")
    draw(ax, res.set, color="k", lw=2.5, label=f"Ω (fixed point, {res.iterations} it.)")
    draw(
        ax,
        res.set.scale(res.lam, about=res.e_s),
        color="tab:green",
        fill=True,
        alpha=0.25,
        label=f"λΩ, λ = {res.lam}",
    )
    for v, w in zip(res.vertices, res.witnesses):
        y = system.step(v, w)
        ax.annotate("", xy=y, xytext=v, arrowprops=dict(arrowstyle="->", color="0.4", lw=0.8))
    frame(ax, res.history[0], pad=0.1)
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)
    return fig


def recheck_cis(system, res):
    """The exact re-check of a λ-CIS certificate, from the set's own rows."""
    Vx = exact.exact_vertices(res.set.A, res.set.b, res.vertices)
    # match each exact vertex to the returned (float) vertex, hence to its witness
    idx = [
        int(np.argmin(np.abs(res.vertices - np.array([float(c) for c in v])).sum(axis=1)))
        for v in Vx
    ]
    return exact.lambda_cis_check(
        system.A,
        system.B,
        system.U.A,
        system.U.b,
        res.set.A,
        res.set.b,
        res.lam_certified,
        res.e_s,
        Vx,
        res.witnesses[idx],
    )


dint = LinearSystem(
    np.array([[1.0, 0.5], [0.0, 1.0]]),
    np.array([[0.125], [0.5]]),
    Polytope.cube(1, 0.5),
    Polytope.cube(2, 1.0),
)
res_dint = lambda_contractive_set(dint, lam=0.9, keep_history=True)
chk_dint = recheck_cis(dint, res_dint)
print(
    f"converged={res_dint.converged} iterations={res_dint.iterations} "
    f"certified={res_dint.certified} exact re-check ok={chk_dint.ok} "
    f"λ_cert={float(res_dint.lam_certified):.12g}; {res_dint.note}"
)
fig_dint = cis_figure(dint, res_dint, "double integrator: maximal 0.9-CIS in ‖e‖∞ ≤ 1")

# %% [markdown]
# ## A rotation-like system with one input
#
# `A` = rotation by 0.3 rad, `B = [[0], [1]]`, `U = [−1, 1]`, `E = ‖e‖∞ ≤ 5`, `λ = 0.9`.
# A rotation does not contract anything on its own; the single input must do all the work.

# %%
th = 0.3
rot = LinearSystem(
    np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]),
    np.array([[0.0], [1.0]]),
    Polytope.cube(1, 1.0),
    Polytope.cube(2, 5.0),
)
res_rot = lambda_contractive_set(rot, lam=0.9, keep_history=True)
chk_rot = recheck_cis(rot, res_rot)
print(
    f"converged={res_rot.converged} iterations={res_rot.iterations} "
    f"certified={res_rot.certified} exact re-check ok={chk_rot.ok} "
    f"λ_cert={float(res_rot.lam_certified):.12g}; {res_rot.note}"
)
fig_rot = cis_figure(rot, res_rot, "rotation by 0.3 rad, one input: maximal 0.9-CIS in E")

# %% [markdown]
# ## Assertions
#
# Everything drawn above, stated as claims and checked.

# %%
for name, (ds, thetas) in sets.items():
    e_s = SLOTS[name]
    c = checks[name]
    # closed forms
    assert ds.Omega.equals(Polytope.cube(2, RHO, center=e_s)), name
    assert ds.phi.equals(Polytope.cube(2, phi_hw)), name
    assert ds.theta1.equals(Polytope.cube(2, RHO + H * phi_hw, center=e_s)), name
    for k, T in enumerate(thetas, start=1):
        assert T.equals(Polytope.cube(2, RHO + k * H * U_MAX, center=e_s), tol=1e-9), (name, k)
    assert abs(ds.d_m.d_m - H * phi_hw) < 1e-12, name
    # certificates, re-checked exactly here
    assert ds.omega.certified and c["cis"].ok, name
    assert ds.theta1_certified and all(r.ok for r in c["reach"]), name
    assert c["phi_in_U"].ok, name
    assert c["margin"].ok, name
    assert ds.d_m.certified and ds.d_m.d_m_sq_lower is not None, name
    assert 0 < ds.d_m.d_m_sq_lower <= c["margin"].worst, name  # a lower bound of d_m²
    assert abs(math.sqrt(c["margin"].worst) - ds.d_m.d_m) < 1e-12, name
    assert abs(math.sqrt(ds.d_m.d_m_sq_lower) - ds.d_m.d_m) < 1e-8, name
    # sampled ∂Θ_1: no boundary point is closer than d_m, and the closest one attains it
    assert c["sampled_min"] >= ds.d_m.d_m - 1e-12, name
    assert abs(c["sampled_min"] - ds.d_m.d_m) < 1e-9, name

# %%
for robot, (ms, chk, closed, in_theta_N) in steps.items():
    assert ms.steps == closed, robot
    assert ms.certified and chk.ok, robot
    assert not in_theta_N, robot  # Theorem 1's e[0] ∈ Θ_N(Ω_e, U) fails for every robot

# %%
for res, chk in ((res_dint, chk_dint), (res_rot, chk_rot)):
    assert res.converged and res.certified and chk.ok
    assert res.iterations >= 3
    assert len(res.history) == res.iterations + 1
    assert res.lam_certified >= Fraction(res.lam)
    assert res.lam_certified <= Fraction(res.lam) * (1 + Fraction(1, 10**3))  # see the note
    for earlier, later in pairwise(res.history):
        assert later.is_subset(earlier)  # the iteration only ever shrinks
    assert res.set.is_subset(res.history[-1]) and res.history[-1].is_subset(res.set)
print("all assertions passed")

# %%
plt.close("all")
