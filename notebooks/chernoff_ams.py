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
# # Chernoff-bound Asynchronous Motion Smoothing (Sec. IV), derived, calibrated and compared
#
# The AMS unit of the letter decides, at every step and for every robot, whether the MPC
# is fed the **measured** error `ē_i[k]` or the **predicted** `e_i[1|k−1]`. It watches the
# deviation `δ̄_i[k] = ‖ē_i[k] − e_i[1|k−1]‖` over a window of the last `w` steps,
# `d = [δ̄[k−w+1], …, δ̄[k]]`, and triggers when the quadratic statistic
# `χ = (d − μ̂)ᵀ M (d − μ̂)` reaches a bound `α` computed offline with a Chernoff inequality
# and a tail probability γ. Most of Sec. IV was lost in the text extraction; this notebook
# follows the reconstruction of `docs/paper_notes.md` (implemented in `segsets.ams`):
#
# 1. derives the bound and checks its optimality identity numerically;
# 2. calibrates it on the paper's scenario from nominal closed-loop runs (`segsets.calibrate`);
# 3. checks the bound against Monte Carlo on Gaussian windows with the calibrated Σ — and
#    against the real, non-Gaussian deviations;
# 4. runs the five trigger modes (no AMS, heuristic, Hoeffding, centralised and
#    decentralised Chernoff) on identical relocations and compares them;
# 5. ends in `assert` cells.
#
# **The scenario as printed is infeasible**: with N = 10 every start lies outside Θ_N. The
# runs use the closest faithful variant, the smallest feasible horizon (40) plus one step so
# that the noisy first measurement stays feasible: N = 41. Measurement noise σ = 0.05 (the
# paper prints none). `SEGSETS_FAST=1` (CI) shortens the runs; the claims asserted are the
# same.

# %%
import math
import os
import time

import numpy as np

from segsets.ams import (
    HeuristicTrigger,
    chernoff_tail_bound,
    chernoff_threshold,
    chi_statistic,
    detection_delay,
    windows,
)
from segsets.calibrate import DEFAULT_NOISE_STD, nominal_deviations
from segsets.formation import load_formation
from segsets.metrics import collision_instances, rms_profile
from segsets.sim import PAPER_PERTURBATION, auto_horizon, formation_sets, simulate

FAST = os.environ.get("SEGSETS_FAST", "") not in ("", "0")
T0 = time.perf_counter()
print("fast mode:", FAST)

# %% [markdown]
# ## 1. The bound
#
# Let the centred window be Gaussian, `d − μ ~ N(0, Σ)`, and `M ⪰ 0`. Diagonalise
# `M^{1/2} Σ M^{1/2} = V diag(λ_i) Vᵀ`: then `χ = Σ_i λ_i z_i²` with `z_i` independent
# standard normals, and its moment generating function is, for `0 < ζ < 1/(2 λ_max)`,
#
# $$\mathbb E\,[e^{\zeta\chi}] = \prod_i (1 - 2\zeta\lambda_i)^{-1/2}
#   = \det(I - 2\zeta M\Sigma)^{-1/2}.$$
#
# Markov's inequality on `e^{ζχ}` (the Chernoff bound) gives
# `P[χ ≥ α] ≤ e^{−ζα} det(I − 2ζMΣ)^{−1/2}`. Setting the right-hand side to γ and solving
# for α, every admissible ζ gives a valid threshold
#
# $$\alpha(\zeta) = -\frac1\zeta \ln\!\big(\gamma\sqrt{\det(I - 2\zeta M\Sigma)}\big)
#   = \frac{L + g(\zeta)}{\zeta},\qquad L = \ln\tfrac1\gamma,\quad
#   g(\zeta) = -\tfrac12\sum_i \ln(1 - 2\zeta\lambda_i),$$
#
# and the paper's α is the smallest, `α = min_ζ α(ζ)`. The objective is smooth and
# unimodal; at the optimum `d α/d ζ = (ζ g'(ζ) − L − g(ζ))/ζ² = 0`, i.e. `L + g = ζ g'`,
# hence the **optimality identity**
#
# $$\alpha^* = g'(\zeta^*) = \sum_i \frac{\lambda_i}{1 - 2\zeta^*\lambda_i}
#   = \operatorname{tr}\!\big(M\Sigma (I - 2\zeta^* M\Sigma)^{-1}\big).$$
#
# Two consequences used later: α is 1-homogeneous in Σ (so α ∝ σ² when the deviations scale
# with the noise σ), and α is **concave in L** (a minimum of functions affine in L).

# %%
rng = np.random.default_rng(0)
Q_, _ = np.linalg.qr(rng.normal(size=(6, 6)))
Sigma = (Q_ * np.array([2.0, 1.0, 0.5, 0.3, 0.1, 0.02])) @ Q_.T
Mw = np.diag([1.0, 2.0, 1.0, 0.5, 1.0, 1.0])
thr = chernoff_threshold(Sigma, 0.01, M=Mw)
MS = Mw @ Sigma
identity = float(np.trace(MS @ np.linalg.inv(np.eye(6) - 2 * thr.zeta * MS)))
objective = -math.log(0.01 * math.sqrt(np.linalg.det(np.eye(6) - 2 * thr.zeta * MS))) / thr.zeta
zgrid = np.linspace(1e-4, 0.999, 2000) / (2 * thr.lambda_max)
obj_grid = np.array(
    [-math.log(0.01 * math.sqrt(np.linalg.det(np.eye(6) - 2 * z * MS))) / z for z in zgrid]
)
print(
    f"α* = {thr.alpha:.10f}, objective at ζ* = {objective:.10f}, "
    f"tr(MΣ(I − 2ζ*MΣ)⁻¹) = {identity:.10f}, grid minimum = {obj_grid.min():.10f}"
)
print(f"bound at α*: {chernoff_tail_bound(Sigma, thr.alpha, M=Mw):.6f} (γ = 0.01)")

# MGF formula by Monte Carlo at ζ = ζ*/2
z = 0.5 * thr.zeta
lam, V = np.linalg.eigh(Sigma)
draws = rng.standard_normal((400_000, 6)) @ (V * np.sqrt(lam)).T
chi_mc = chi_statistic(draws, np.zeros(6), M=Mw)
mgf_mc = float(np.mean(np.exp(z * chi_mc)))
mgf = float(np.linalg.det(np.eye(6) - 2 * z * MS) ** -0.5)
print(f"E[exp(ζχ)]: Monte Carlo {mgf_mc:.4f}, det(I − 2ζMΣ)^(-1/2) = {mgf:.4f}")

# %% [markdown]
# ## 2. Calibration on the paper's scenario
#
# The paper: "a deviation δ dataset was generated during simulations of nominal multi-robot
# operation under random measurement noise, starting from varied initial positions without
# perturbations". `segsets.calibrate.nominal_deviations` does exactly that: runs fed their
# measurement at every step, no relocations, every start moved in a box of ±2 and redrawn
# until every robot is in Θ_N (and its noisy first measurement too), seeded per run.

# %%
fm = load_formation("scenarios/paper_simulation.toml")
sets = formation_sets(fm)
ah = auto_horizon(fm, sets=sets)
N = ah.horizon + 1
SIGMA_NOISE = DEFAULT_NOISE_STD
print(
    f"printed N = {fm.horizon}: robots outside Θ_N: {list(ah.outside)} "
    f"(min_steps {ah.needs}); smallest feasible N = {ah.horizon}; used N = {N}"
)
t = time.perf_counter()
data = nominal_deviations(
    fm,
    runs=4 if FAST else 12,
    steps=30 if FAST else 60,
    noise_std=SIGMA_NOISE,
    seed=0,
    horizon=N,
    progress=False,
    sets=sets,
)
b = data.bounds(0.01, 3)
print(
    f"{data.n_runs} runs × {data.steps} steps, {b.n_windows} windows per robot "
    f"({time.perf_counter() - t:.1f} s)"
)
print("decentralised α_i:", np.round(b.alpha, 4), " paper: [1.1405 1.2277 1.3173 1.4932 0.7834]")
print(f"centralised α: {b.alpha_central:.4f}  paper: 2.7395")
print("Hoeffding thresholds:", np.round(b.hoeffding, 4))

# %% [markdown]
# The absolute values cannot match: for the paper's model (A = I, B = hI) a nominal
# deviation is exactly the norm of a difference of two measurement noises,
# `δ̄[k] = ‖ν[k] − ν[k−1]‖` (the MPC cancels out; see
# `verification/test_ams_false_trigger_rate.py` (a1)), so Σ ∝ σ² and α ∝ σ², and the paper
# prints no σ. What *can* be compared does not depend on σ: Table III's ratios and shape.

# %%
tab = {(g, w): data.bounds(g, w).alpha_central for g in (1e-4, 1e-3, 1e-2) for w in (3, 6)}
paper3 = {
    (1e-4, 3): 3.6531,
    (1e-3, 3): 3.1310,
    (1e-2, 3): 2.7395,
    (1e-4, 6): 5.5787,
    (1e-3, 6): 4.8639,
    (1e-2, 6): 4.0963,
}
for w in (3, 6):
    ours = [tab[(g, w)] for g in (1e-2, 1e-3, 1e-4)]
    pap = [paper3[(g, w)] for g in (1e-2, 1e-3, 1e-4)]
    print(
        f"w = {w}: α ours {np.round(ours, 4)}, ratio to γ = 0.01 "
        f"{np.round(np.array(ours) / ours[0], 3)} | paper {pap}, ratio "
        f"{np.round(np.array(pap) / pap[0], 3)}"
    )
    print(
        f"        second difference in ln(1/γ): ours {ours[2] - 2 * ours[1] + ours[0]:+.4f}, "
        f"paper {pap[2] - 2 * pap[1] + pap[0]:+.4f}"
    )
sigma_star = SIGMA_NOISE * math.sqrt(2.7395 / tab[(1e-2, 3)])
print(f"our α(0.01, 3) would equal the paper's at noise σ* ≈ {sigma_star:.3f}")

# %% [markdown]
# ## 3. The bound against Monte Carlo
#
# With the calibrated covariances, Gaussian windows `N(0, Σ)` must trigger with probability
# at most γ; the bound is loose, so they trigger far less often (printed below as a
# fraction of γ). The real nominal windows are not Gaussian: they are Rayleigh-like norms
# with a heavier upper tail, and trigger several times more often than Gaussian windows with
# the same Σ. At γ = 0.01 that is still below γ; further out it is not (the verification
# suite measures ≈ 6 γ for the centralised trigger at γ = 1e-4, with 10⁶ windows).

# %%
n_mc = 100_000 if FAST else 400_000
mc = {}
for name, S_, a_ in [("centralised", b.Sigma_central, b.alpha_central)] + [
    (f"robot {rid}", b.Sigma[i], b.alpha[i]) for i, rid in enumerate(data.robot_ids)
]:
    lam, V = np.linalg.eigh(S_)
    dd = rng.standard_normal((n_mc, S_.shape[0])) @ (V * np.sqrt(np.clip(lam, 0, None))).T
    mc[name] = float(np.mean(chi_statistic(dd, np.zeros(S_.shape[0])) >= a_))
margin_mc = 4 * math.sqrt(0.01 * 0.99 / n_mc)
print(
    "Gaussian Monte Carlo P[χ ≥ α] / γ:",
    {k: round(v / 0.01, 3) for k, v in mc.items()},
    f"(γ = 0.01, margin {margin_mc:.4f})",
)

# real windows of a held-out nominal data set (other seed)
held = nominal_deviations(
    fm,
    runs=3 if FAST else 8,
    steps=30 if FAST else 60,
    noise_std=SIGMA_NOISE,
    seed=1000,
    horizon=N,
    progress=False,
    sets=sets,
)
Wh = np.concatenate([windows(x, 3) for x in held.series])
real_dec = (chi_statistic(Wh, b.mu) >= b.alpha).mean(axis=0)
real_cen = float(np.mean(chi_statistic(Wh.reshape(len(Wh), -1), b.mu_central) >= b.alpha_central))
margin_real = 4 * math.sqrt(0.01 * 0.99 * 3 / len(Wh))
print(
    f"held-out simulated windows ({len(Wh)}): decentralised {np.round(real_dec, 4)}, "
    f"centralised {real_cen:.4f} (bound γ + margin = {0.01 + margin_real:.4f})"
)

# %% [markdown]
# ## 4. The five trigger modes on identical relocations (Scenario 2)
#
# Every robot is relocated by `p`, `‖p‖∞ ≤ 0.6` (uniform, seed 0), at k = 8, 10, 12; collision
# avoidance on; the same noise draw for every mode. Per mode, robot 5 (Table IV): triggers
# `N_T` (steps k ≥ 1 fed the measurement), `v_rms`, `a_rms` of its applied velocity,
# detection delay `D_t` from k = 8 (0 = in that very step; None = never), and the formation's
# collision-prone instances `N_c` (state, pair closer than r_min).

# %%
perts = PAPER_PERTURBATION.draw([rb.id for rb in fm.robots])
# the paper's feed rule (statistic only); for the default "capped" rule see
# verification/test_ams_convergence_rule.py
modes = {
    "no AMS": None,
    "heuristic (3)": HeuristicTrigger(rule="paper"),
    "Hoeffding": b.hoeffding_trigger(rule="paper"),
    "centralised Chernoff": b.centralised_trigger(rule="paper"),
    "decentralised Chernoff": b.decentralised_trigger(rule="paper"),
}
T = 40 if FAST else 60
runs = {}
for name, trig in modes.items():
    runs[name] = simulate(
        fm,
        steps=T,
        perturbations=perts,
        noise_std=SIGMA_NOISE,
        rng=11,
        horizon=N,
        sets=sets,
        trigger=trig,
    )
i5 = runs["no AMS"].index(5)
rows = {}
print(f"{'mode':24s} {'N_T':>4s} {'v_rms':>7s} {'a_rms':>7s} {'D_t':>5s} {'N_c':>4s}  in Ω_e at T")
for name, r in runs.items():
    v, a = rms_profile(r.u[:, i5], r.h)
    rows[name] = {
        "N_T": int(r.trigger[1:, i5].sum()),
        "v": v,
        "a": a,
        "D_t": detection_delay(r.trigger[:, i5], 8),
        "N_c": collision_instances(r.positions, r.r_min),
        "in_omega": int(r.in_omega(r.steps).sum()),
        "max_dev": float(np.nanmax(r.deviation)),
    }
    x = rows[name]
    print(
        f"{name:24s} {x['N_T']:4d} {v:7.3f} {a:7.3f} {x['D_t']!s:>5s} {x['N_c']:4d}  "
        f"{x['in_omega']}/5"
    )

# %% [markdown]
# Reading the table: the Chernoff triggers feed the relocation back at once (D_t ≤ 1 here),
# then keep triggering for up to `w` steps because the window still holds the jump. The
# heuristic threshold 3 never fires: a single relocation with `‖p‖∞ ≤ 0.6` changes an error by
# at most 0.85 (1.7 for a follower whose leader moves too) — the heuristic is not slow but
# blind, and its robots end with their relocation offsets, outside Ω_e. Its low `a_rms` is the
# smoothness of a controller that ignores what happened. Whether the decentralised trigger is
# smoother than the centralised one, and both than no AMS (the paper's claim), varies with the
# noise draw: `python -m paper_figures --only table4` evaluates it over ten seeds (it holds on
# average for "either Chernoff trigger vs no AMS", not for the finer ordering).

# %% [markdown]
# ## 5. Asserts

# %%
# (1) optimality identity and minimality of α
assert abs(thr.alpha - identity) <= 1e-9 * thr.alpha
assert abs(thr.alpha - objective) <= 1e-9 * thr.alpha
assert thr.alpha <= obj_grid.min() + 1e-9
assert abs(chernoff_tail_bound(Sigma, thr.alpha, M=Mw) - 0.01) < 1e-9
# the MGF formula (Monte Carlo within 2 %)
assert abs(mgf_mc / mgf - 1) < 0.02
# (2) Table III: monotone in γ and w, concave in ln(1/γ) (ours), the paper's w = 3 column is not
for w in (3, 6):
    assert tab[(1e-4, w)] > tab[(1e-3, w)] > tab[(1e-2, w)]
    assert tab[(1e-4, w)] - 2 * tab[(1e-3, w)] + tab[(1e-2, w)] <= 1e-12
for g in (1e-4, 1e-3, 1e-2):
    assert tab[(g, 6)] > tab[(g, 3)]
assert paper3[(1e-4, 3)] - 2 * paper3[(1e-3, 3)] + paper3[(1e-2, 3)] > 0.13
assert b.alpha_central >= b.alpha.max()  # each Σ_i is a principal submatrix of the stacked Σ
# (3) Gaussian windows with the calibrated Σ: rate <= γ (+ 4 standard errors); real windows too
assert all(v <= 0.01 + margin_mc for v in mc.values()), mc
assert np.all(real_dec <= 0.01 + margin_real) and real_cen <= 0.01 + margin_real
# (4) detection: both Chernoff triggers within one window, no slower than Hoeffding; the
# heuristic never fires (every deviation < 3) and then leaves robots outside Ω_e
for name in ("centralised Chernoff", "decentralised Chernoff"):
    assert rows[name]["D_t"] is not None and rows[name]["D_t"] <= 2, rows[name]
    dh = rows["Hoeffding"]["D_t"]
    assert dh is None or rows[name]["D_t"] <= dh
assert rows["heuristic (3)"]["N_T"] == 0 and rows["heuristic (3)"]["max_dev"] < 3.0
assert rows["heuristic (3)"]["in_omega"] < 5
assert rows["decentralised Chernoff"]["N_T"] <= rows["centralised Chernoff"]["N_T"]
assert rows["no AMS"]["N_T"] == T - 1
print(f"all asserts passed ({time.perf_counter() - T0:.1f} s)")
