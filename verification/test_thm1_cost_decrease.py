"""Theorem 1, proof step 2: the optimal cost decreases along the closed loop.

Printed claim: V*(e[k+1]) − V*(e[k]) <= −(e_kd[1] − e*[1|k])ᵀ Q (e_kd[1] − e*[1|k]).

* Set reading of (7) (e_kd[1] = the projection witness y_1 ∈ Ω): holds — the shifted
  sequence costs V*(k) minus the first stage, and its appended stage costs 0.
* Literal reading (fixed desired points from e[0|k] and u_e[1|k−1]): **refuted**. The
  desired points of (5), (6) are recomputed at every k, so the shifted sequence is priced
  against different targets and the cost can rise above the claimed decrement. The
  counterexample is the paper's own leader and weights; it is kept below.

Checked on the paper's integrator and on general (A, B) (rotations with one and two inputs,
the 4-D double integrator). Coverage: the claim bites at a step whose decrement is strictly
positive (stage term > SOLVER_SLACK); at least 50% of the examples must check one, and at
least 20% must check three or more.
"""

from __future__ import annotations

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from verification._support import (
    GENERAL_FAMILIES,
    PER_FAMILY,
    SOLVER_SLACK,
    covered,
    instances,
    integrator_instances,
    note_instance,
    paper_leader,
    premise,
    stage_term,
)


def _violations(inst, cost):
    mpc, run = inst.run(cost)
    bad, biting = [], 0
    for k in range(len(run.values) - 1):
        lhs = run.values[k + 1] - run.values[k]
        rhs = -stage_term(mpc, run.plans[k])
        biting += rhs < -SOLVER_SLACK
        if lhs > rhs + SOLVER_SLACK * max(1.0, abs(run.values[k])):
            bad.append((k, lhs, rhs))
    return run, bad, biting


def _check_set_decrease(inst):
    note_instance(inst)
    run, bad, biting = _violations(inst, "set")
    premise("positive_decrement", biting >= 1)
    premise("three_positive_decrements", biting >= 3)
    assert run.tau is not None, "the closed loop never reached Ω"
    assert not bad, f"decrease violated at (k, ΔV, −stage) = {bad[:3]}"


@covered(positive_decrement=0.5, three_positive_decrements=0.2, top_layer=6)
@given(inst=integrator_instances())
@example(inst=paper_leader([0.27, 0.0], N=5))
def test_set_reading_cost_decreases_integrator(inst):
    """Set reading: V*(k+1) − V*(k) <= −(y_1 − e*[1|k])ᵀQ(·) at every closed-loop step."""
    _check_set_decrease(inst)


@pytest.mark.parametrize("family", GENERAL_FAMILIES)
@covered(positive_decrement=0.5, three_positive_decrements=0.2, top_layer=4)
@PER_FAMILY
@given(data=st.data())
def test_set_reading_cost_decreases_general(family, data):
    """Set reading, non-identity A and B (one or two inputs, 2-D and 4-D): the same decrease."""
    _check_set_decrease(data.draw(instances(family), label="inst"))


@pytest.mark.parametrize("e0", [(0.27, 0.0), (1.0, 0.5)])
def test_literal_reading_cost_decrease_is_refuted(e0):
    """Counterexample (kept): literal reading, the paper's leader and weights (Q = 15I,
    R = 10I, λ = 0.65, ρ = 0.1, N = 5): the printed decrease fails at k = 1 and 2.

    Corrected statement: the decrease holds for the set reading (tests above); for the
    literal reading no Lyapunov decrease of this form is available.
    """
    _, bad, _ = _violations(paper_leader(e0, N=5), "literal")
    ks = [k for k, _, _ in bad]
    assert 1 in ks and 2 in ks, f"expected the printed decrease to fail at k = 1, 2; got {bad}"
