"""Theorem 1, proof step 3: the per-step decrement is at least d_m².

Printed claim: for k <= τ − 2, 0 < d_m² <= (e_kd[1] − e[1|k])ᵀ Q (e_kd[1] − e[1|k]), because
e[1|k] ∈ Θ_1(Ω_e, Φ(Ω_e)) \\ Ω_e before arrival ("Q chosen to have sufficiently high
eigenvalues").

**Refuted.** A predicted error inside Θ_1 \\ Ω can be arbitrarily close to Ω, so its
weighted distance to Ω can be far below d_m²; and even outside Θ_1 the weighted distance is
only >= λ_min(Q)·d_m², which is below d_m² when λ_min(Q) < 1.

Corrected statement (used by the corrected theorem): if e[1|k] ∉ Θ_1 then
dist_Q(e[1|k], Ω)² >= λ_min(Q) d_m², because every point outside the convex Θ_1 is at
Euclidean distance >= d_m from Ω.

Coverage: the corrected claim says something only at a step with e[1|k] ∉ Θ_1; a start in
layer >= 3 (outside Θ_2(Ω, U)) guarantees one at k = 0. At least 50% of the examples must
check such a step, on the paper's integrator and on general (A, B) (rotations with one and
two inputs, the 4-D double integrator). (The previous strategies met it in 0 of 12 general
and 4 of 20 integrator examples.)
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from verification._support import (
    GENERAL_FAMILIES,
    PER_FAMILY,
    SOLVER_SLACK,
    covered,
    instances,
    integrator_instances,
    lambda_min,
    note_instance,
    paper_leader,
    premise,
    stage_term,
)


def test_printed_dm_claim_is_refuted_with_paper_weights():
    """Counterexample (kept): the paper's leader, Q = 15I, R = 10I, N = 3, e0 = (0.27, 0).

    τ = 2, so the claim applies at k = 0, but the first-stage term is 3.3e-4 < d_m² = 0.0272
    (e[1|0] lies in Θ_1 \\ Ω, 0.005 from Ω).
    """
    inst = paper_leader([0.27, 0.0], N=3)
    mpc, run = inst.run("set")
    assert run.tau == 2
    d2 = inst.sets.d_m.d_m**2
    assert stage_term(mpc, run.plans[0]) < 0.05 * d2


def test_printed_dm_claim_needs_lambda_min_Q_at_least_one():
    """Counterexample (kept): with Q = 0.05I even a step far outside Θ_1 decreases < d_m²."""
    inst = paper_leader([3.0, 0.0], Q=0.05, R=10.0, N=10)
    mpc, run = inst.run("set")
    outside = [
        k
        for k in range(len(run.plans))
        if not inst.sets.theta1.contains(run.plans[k].E[1], tol=1e-9)
    ]
    assert outside
    d2 = inst.sets.d_m.d_m**2
    assert any(stage_term(mpc, run.plans[k]) < d2 for k in outside)


def _corrected_holds(inst):
    note_instance(inst)
    mpc, run = inst.run("set")
    q = lambda_min(mpc.Q)
    d2 = inst.sets.d_m.d_m**2
    outside = [
        k for k, sol in enumerate(run.plans) if not inst.sets.theta1.contains(sol.E[1], tol=1e-9)
    ]
    premise("step_outside_theta1", bool(outside))
    for k in outside:
        st = stage_term(mpc, run.plans[k])
        assert st >= q * d2 - SOLVER_SLACK, (k, st, q * d2)


@covered(step_outside_theta1=0.5, top_layer=6)
@given(inst=integrator_instances())
def test_corrected_dm_claim_integrator(inst):
    """Corrected: e[1|k] ∉ Θ_1 ⇒ (y_1 − e[1|k])ᵀQ(·) >= λ_min(Q)·d_m² (integrator family)."""
    _corrected_holds(inst)


@pytest.mark.parametrize("family", GENERAL_FAMILIES)
@covered(step_outside_theta1=0.5, top_layer=4)
@PER_FAMILY
@given(data=st.data())
def test_corrected_dm_claim_general(family, data):
    """Corrected: the same for non-identity A, B (one or two inputs, 2-D and 4-D)."""
    _corrected_holds(data.draw(instances(family), label="inst"))
