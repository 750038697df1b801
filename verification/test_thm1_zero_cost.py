"""Theorem 1, last step: inside Θ_1(Ω_e, Φ(Ω_e)) the optimal cost is zero.

Printed: "Since e*[1|τ] ∈ Ω_e, it can be inferred from (5) and (6) that V*(e[τ], Ω_e) = 0."

* Set reading, Q ≻ 0: holds, and more: for every e ∈ Θ_1, V*(e) = 0 and the next error is
  in Ω (one input of Φ into Ω, then the λ-CIS inputs, all in Φ, cost nothing).
* Literal reading: **refuted** — the fixed desired point e_kd = Π_Ω(e[0|k]) is one point,
  every predicted error is pulled toward it and inputs toward u_kd, so V* > 0 in Θ_1 \\ Ω
  (and the closed loop approaches the boundary point only asymptotically).

The points are drawn in Θ_1(Ω, Φ) ∖ Ω by construction (``theta1_points``: along a ray from
e_s, between its exits from Ω and Θ_1), on the paper's integrator and on general (A, B)
(rotations with one and two inputs, the 4-D double integrator). Coverage: at least 80% of
the points must lie outside Ω, where V* = 0 is not trivial.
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
    lambda_min,
    note_instance,
    paper_leader,
    premise,
    theta1_points,
)


def _check_zero_cost(inst, e):
    note_instance(inst)
    premise("outside_omega", not inst.sets.Omega.contains(e, tol=1e-9))
    assert inst.sets.theta1.contains(e, tol=1e-9)
    assert lambda_min(inst.Q) > 0  # the strategies draw Q ≻ 0, as the claim needs
    sol = inst.mpc("set").solve(e)
    assert sol.ok
    assert sol.V <= SOLVER_SLACK
    assert inst.sets.Omega.contains(sol.E[1], tol=1e-6)


@covered(outside_omega=0.8)
@given(pair=theta1_points("integrator"))
def test_set_reading_zero_cost_in_theta1(pair):
    """Set reading: e ∈ Θ_1(Ω, Φ) ⇒ V*(e) = 0 and e[1|k] ∈ Ω (the paper's integrator)."""
    _check_zero_cost(*pair)


@pytest.mark.parametrize("family", GENERAL_FAMILIES)
@covered(outside_omega=0.8)
@PER_FAMILY
@given(data=st.data())
def test_set_reading_zero_cost_in_theta1_general(family, data):
    """Set reading, non-identity A, B (one or two inputs, 2-D and 4-D): the same."""
    _check_zero_cost(*data.draw(theta1_points(family), label="pair"))


def test_literal_reading_positive_cost_in_theta1():
    """Counterexample (kept): literal reading, paper's leader, e = (0.2, 0.1) ∈ Θ_1 \\ Ω:
    V* > 0, so "V*(e[τ]) = 0" does not follow from (5)–(6)."""
    inst = paper_leader([0.2, 0.1], N=5)
    assert inst.sets.theta1.contains(inst.e0) and not inst.sets.Omega.contains(inst.e0)
    sol = inst.mpc("literal").solve(inst.e0)
    assert sol.ok and sol.V > 1e-3
