"""Theorem 1 itself: the number of steps to reach Ω_e.

Printed: τ <= V*(e[0], Ω_e)/d_m² + 1.   **Refuted** (counterexamples kept below):

1. the paper's own leader and weights (Q = 15I, R = 10I, λ = 0.65, ρ = 0.1, N = 3) from
   e0 = (0.3, 0): V* = 0.0173, so the bound says τ <= 1.64, yet τ = 2;
2. for any Q: a start just outside Θ_1(Ω, U) needs two steps under every admissible
   controller, while V* -> 0 as the start approaches Θ_1(Ω, U) (ρ = 0.5 so Φ = U);
3. Remark 2 ("τ increases with larger Q, R") holds for the printed bound only: scaling Q and
   R together by c leaves the minimisers unchanged and scales V*, hence the bound, by c.

Corrected (segsets.bound.corrected_bound): under the set reading of (7), Q ≻ 0, R ≻ 0,
nominal dynamics, Ω a λ-CIS with invariance inputs in Φ ⊆ U, Ω in the interior of Θ_1 and
e[0] ∈ Θ_N(Ω, U):  τ <= ⌊V*(e[0]) / (λ_min(Q) d_m²)⌋ + 2.   Holds on every draw below; the
literal reading violates even the corrected bound (counterexample kept).

Checked on the paper's integrator and on general (A, B) (rotations with one and two inputs,
the 4-D double integrator). Coverage: the corrected bound is at least 2, so it decides
nothing unless τ >= 3; at least 40% of the examples must have τ >= 3.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from segsets.bound import corrected_bound, paper_bound
from segsets.sets import min_steps
from verification._support import (
    GENERAL_FAMILIES,
    PER_FAMILY,
    covered,
    instances,
    integrator_instances,
    lambda_min,
    note_instance,
    paper_leader,
    premise,
)


def test_printed_bound_refuted_paper_weights():
    """Counterexample 1 (kept): the printed bound is below the observed τ."""
    inst = paper_leader([0.3, 0.0], N=3)
    _, run = inst.run("set")
    pb = paper_bound(run.values[0], inst.sets.d_m.d_m)
    assert run.tau == 2 and pb < 2, (run.tau, pb)


def test_printed_bound_refuted_for_any_Q():
    """Counterexample 2 (kept): e0 just outside Θ_1(Ω, U) — τ >= 2 for every controller
    (min_steps = 2), yet V*/d_m² + 1 < 2, even with Q = 100 I."""
    for q in (1.0, 15.0, 100.0):
        inst = paper_leader([1.0 + 0.002, 0.0], rho=0.5, lam=0.65, Q=q, R=10.0, N=3)
        assert min_steps(inst.system, inst.sets.Omega, inst.e0).steps == 2
        _, run = inst.run("set")
        assert run.tau >= 2
        assert paper_bound(run.values[0], inst.sets.d_m.d_m) < 2


def test_remark2_scaling_scales_cost_not_dynamics():
    """Remark 2 refined: Q, R -> cQ, cR leaves the optimisation's minimisers unchanged and
    multiplies V* by c at every error, so the printed bound grows with c while the set of
    optimal closed loops (hence the achievable τ) does not change. (The set-reading QP can
    have several optimal plans; we compare optimal values, which are unique.)"""
    a = paper_leader([2.0, -1.0], Q=15.0, R=10.0, N=8)
    b = paper_leader([2.0, -1.0], Q=150.0, R=100.0, N=8)
    _, ra = a.run("set")
    mb = b.mpc("set")
    for e in ra.errors[: ra.tau]:
        vb = mb.solve(e).V
        va = a.mpc("set").solve(e).V
        assert np.isclose(vb, 10 * va, rtol=1e-5, atol=1e-7)
    pa = paper_bound(ra.values[0], a.sets.d_m.d_m)
    pb = paper_bound(mb.solve(b.e0).V, b.sets.d_m.d_m)
    assert pb > 9 * (pa - 1)


def _corrected(inst, cost="set"):
    mpc, run = inst.run(cost)
    assert run.tau is not None, "no arrival"
    q = lambda_min(mpc.Q)
    return run.tau, corrected_bound(run.values[0], inst.sets.d_m.d_m**2, q)


def _check_corrected(inst):
    note_instance(inst)
    tau, cb = _corrected(inst)
    premise("tau_above_floor", tau >= 3)
    assert tau <= cb, (tau, cb)


@covered(tau_above_floor=0.4, top_layer=6)
@given(inst=integrator_instances())
@example(inst=paper_leader([0.3, 0.0], N=3))
@example(inst=paper_leader([1.002, 0.0], rho=0.5, N=3))
def test_corrected_bound_holds_integrator(inst):
    """Corrected Theorem 1 (set reading): τ <= ⌊V*/(λ_min(Q) d_m²)⌋ + 2."""
    _check_corrected(inst)


@pytest.mark.parametrize("family", GENERAL_FAMILIES)
@covered(tau_above_floor=0.4, top_layer=4)
@PER_FAMILY
@given(data=st.data())
def test_corrected_bound_holds_general(family, data):
    """Corrected Theorem 1 (set reading) for non-identity A, B (one or two inputs, 2-D, 4-D)."""
    _check_corrected(data.draw(instances(family), label="inst"))


def test_literal_reading_violates_corrected_bound():
    """Counterexample (kept): literal reading, paper's leader and weights, N = 5,
    e0 = (0.27, 0): τ = 7 > ⌊V*/(λ_min(Q) d_m²)⌋ + 2 = 6. No bound is certified for it."""
    tau, cb = _corrected(paper_leader([0.27, 0.0], N=5), "literal")
    assert tau > cb, (tau, cb)
