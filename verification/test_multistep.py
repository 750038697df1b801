"""The multi-step start block (F11, ``segsets.multistep``), claim by claim, on general (A, B).

Claims, under the ladder bound's assumptions (``segsets.bound``; proof in the module
docstring of ``segsets.multistep`` and in ``notebooks/theorem1_proof_check.py``):

M1. *Weak duality.* ``J_lower = max(0, g(μ, ν))`` is at most the cost of **any** m
    admissible steps from the start; in particular at most the float optimum of J_m and at
    most the closed loop's own first m stage costs ``Σ_{k<m} ℓ_k``.
M2. *Block.* Along the closed loop, ``V*(e[m]) <= V_upper − J_lower``.
M3. *Bound.* ``min_steps(e[0]) <= τ_observed <= τ_multistep`` (0 instances with
    τ_obs > τ_cert), and the block is re-checked with no solver (``recheck_start_block``).

The instances are those of ``verification/test_ladder_bound.py`` (integrator with non-diagonal
Q, one-input rotation, 4-D double integrator; starts in a drawn outer layer Θ_k ∖ Θ_{k−1}).
:func:`test_premise_coverage` checks that the claims were reached: starts two or more layers
out, a block built in most examples, and the block strictly better than the ladder in a
stated share (else M3 would only repeat the ladder's test).
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
from hypothesis import event, example, given

from segsets.bound import certify, nominal_run, recheck_ladder
from segsets.mpc import FiniteTimeMPC
from segsets.multistep import _Data, j_lower, recheck_start_block
from segsets.sets import desired_sets
from verification.test_ladder_bound import (
    KEPT_ROTATION,
    SLACK,
    Case,
    _start,
    cases,
    certified_start,
)

#: Required share of examples whose start is at least two layers out.
MIN_OUTER_SHARE = 0.6
#: Required share of examples with a certified start block (so M1–M3 are exercised). Over
#: 12 random seeds (session 15; 30 examples each) a block was built exactly at the starts
#: two or more layers out, in 61–97 % of examples, below 80 % (the bound before) on 4 of
#: them: the derandomised seed had passed 0.8 by luck. Half stays below every share seen.
MIN_BUILT_SHARE = 0.5
#: Required share of examples where the block beats the ladder bound by at least one step.
MIN_BETTER_SHARE = 0.2

_SEEN: list[dict] = []


def _stage_costs(case: Case, ds, run) -> list[float]:
    """The closed loop's ℓ_k = dist_Q(e[k+1], Ω)² + dist_R(u[k], Φ)², from its plans' points."""
    Qs, Rs = 0.5 * (case.Q + case.Q.T), 0.5 * (case.R + case.R.T)
    out = []
    for k in range(len(run.plans)):
        plan = run.plans[k]
        de = run.errors[k + 1] - plan.Y[0]
        u0 = plan.U[0]
        vp = plan.Vp[0] if plan.Vp is not None else u0
        out.append(float(de @ Qs @ de + (u0 - vp) @ Rs @ (u0 - vp)))
    return out


def _check(case: Case) -> None:
    ds, e0, k0, cert = certified_start(case)
    blk = cert.start_block
    rec = {"family": case.family, "layer": k0, "built": blk is not None, "better": False}
    _SEEN.append(rec)
    event(f"start block built: {rec['built']}")
    if blk is None:
        return
    rec["better"] = cert.tau_ladder is not None and blk.tau < cert.tau_ladder
    event(f"start block beats the ladder: {rec['better']}")
    mpc = FiniteTimeMPC(case.system, ds.Omega, ds.phi, case.Q, case.R, case.N)
    run = nominal_run(mpc, e0, omega=ds.Omega, max_steps=max(3 * blk.tau, blk.m) + 10)
    # M3: the bound, and the solver-free re-check
    assert run.tau is not None
    assert k0 <= run.tau <= blk.tau == cert.tau_multistep, (run.tau, blk.tau)
    start = [tuple(Fraction(float(v)) for v in e0)]
    lad = cert.ladders[blk.ladder]
    assert all(recheck_start_block(blk, case.system, ds, case.Q, case.R, start, lad).values())
    assert all(recheck_ladder(lad, case.system, ds, case.Q, case.R).values())
    assert blk.V_upper == cert.V0_upper
    # M1: below the closed loop's own first m stage costs
    ell = _stage_costs(case, ds, run)
    spent = sum(ell[: blk.m])
    J = float(blk.J_lower)
    assert J <= spent + SLACK * max(1.0, spent), (J, spent)
    # M2: V*(e[m]) <= V_upper − J_lower
    vm = float(run.values[blk.m]) if blk.m < len(run.values) else 0.0
    assert vm <= float(blk.c) + SLACK * max(1.0, float(blk.V_upper)), (vm, float(blk.c))
    event("claims M1-M3 checked")


@given(cases())
@example(KEPT_ROTATION)
def test_start_block_claims_general(case):
    _check(case)


def test_kept_rotation_reaches_the_observed_steps():
    """Where one-step descents cannot get below 26 steps, the block certifies τ_obs = 7."""
    ds = desired_sets(KEPT_ROTATION.system, KEPT_ROTATION.e_s, 0.3, 0.9)
    e0 = _start(KEPT_ROTATION, ds)
    cert = certify(KEPT_ROTATION.system, ds, KEPT_ROTATION.Q, KEPT_ROTATION.R, 7, e0)
    mpc = FiniteTimeMPC(KEPT_ROTATION.system, ds.Omega, ds.phi, KEPT_ROTATION.Q, np.eye(1), 7)
    tau = nominal_run(mpc, e0, omega=ds.Omega).tau
    assert tau == 7 and cert.tau_certified == cert.tau_multistep
    assert cert.tau_multistep <= 1.5 * tau < cert.tau_ladder


def test_recheck_catches_a_tampered_block():
    """The solver-free re-check is not vacuous: a raised J_lower, changed multipliers or a
    lowered V_upper each fail it."""
    case = KEPT_ROTATION
    ds = desired_sets(case.system, case.e_s, case.rho, case.lam)
    e0 = _start(case, ds)
    cert = certify(case.system, ds, case.Q, case.R, case.N, e0)
    blk, lad = cert.start_block, cert.ladders[cert.start_block.ladder]
    start = [tuple(Fraction(float(v)) for v in e0)]

    def ok(b):
        return recheck_start_block(b, case.system, ds, case.Q, case.R, start, lad)

    assert all(ok(blk).values())
    assert not ok(dataclasses.replace(blk, J_lower=blk.J_lower * 2))["J_lower"]
    mu = ((blk.mu[0][0] * 3, blk.mu[0][1]), *blk.mu[1:])
    assert not ok(dataclasses.replace(blk, mu=mu))["J_lower"]
    assert not ok(dataclasses.replace(blk, V_upper=blk.V_upper / 2))["c"]
    assert not ok(dataclasses.replace(blk, tau=blk.tau - 1))["tau"]


def test_weak_duality_for_any_multipliers():
    """M1 does not depend on the solver: g(μ, ν) for arbitrary multipliers stays below the
    exact cost of a feasible m-step plan (here: zero inputs, points the nearest vertex)."""
    case = KEPT_ROTATION
    ds = desired_sets(case.system, case.e_s, case.rho, case.lam)
    data = _Data(case.system, ds, case.Q, case.R)
    e0 = _start(case, ds)
    rng = np.random.default_rng(0)
    m = 4
    A, B = case.system.A, case.system.B
    # the cost of the plan u = 0 with z_t = Ω's centre and w = 0: an upper bound on J_m
    c = ds.Omega.vertices.mean(axis=0)
    e, plan_cost = e0.copy(), 0.0
    for _ in range(m):
        e = A @ e + B @ np.zeros(1)
        plan_cost += float((e - c) @ case.Q @ (e - c))
    start = [tuple(Fraction(float(v)) for v in e0)]
    for _ in range(20):
        mu = tuple(tuple(rng.normal(scale=2.0, size=2).tolist()) for _ in range(m))
        nu = tuple(tuple(rng.normal(scale=2.0, size=1).tolist()) for _ in range(m))
        assert float(j_lower(data, start, mu, nu)) <= plan_cost + SLACK * max(1.0, plan_cost)


def test_region_block_covers_its_starts():
    """certify_region's block minimises J_m over the region (x in the inner minimum)."""
    from segsets.bound import box_region, certify_region

    case = KEPT_ROTATION
    ds = desired_sets(case.system, case.e_s, case.rho, case.lam)
    e0 = _start(case, ds)
    reg, note = box_region(case.system, ds, case.N, e0, 0.1)
    rc = certify_region(case.system, ds, case.Q, case.R, case.N, reg, note=note)
    assert rc.certified and rc.start_block is not None
    assert rc.tau_certified <= rc.tau_bounds["ladder"]["tau"]
    mpc = FiniteTimeMPC(case.system, ds.Omega, ds.phi, case.Q, case.R, case.N)
    rng = np.random.default_rng(1)
    V = reg.vertices
    pts = list(V) + [V.T @ rng.dirichlet(np.ones(len(V))) for _ in range(4)]
    for x in pts:
        assert nominal_run(mpc, x, omega=ds.Omega).tau <= rc.tau_certified


def test_premise_coverage():
    """The property test must reach its premise: outer starts, a block in most examples, and
    a block that beats the ladder in a stated share, in every family."""
    if not _SEEN:  # run alone: exercise the property test first
        test_start_block_claims_general()
    n = len(_SEEN)
    outer = sum(r["layer"] >= 2 for r in _SEEN) / n
    built = sum(r["built"] for r in _SEEN) / n
    better = sum(r["better"] for r in _SEEN) / n
    assert outer >= MIN_OUTER_SHARE, (outer, _SEEN)
    assert built >= MIN_BUILT_SHARE, (built, _SEEN)
    assert better >= MIN_BETTER_SHARE, (better, _SEEN)
    families = {r["family"] for r in _SEEN if r["layer"] >= 2 and r["built"]}
    assert families == {"integrator", "rotation1", "double4"}, families
