"""Theorem 1, last step: inside Θ_1(Ω_e, Φ(Ω_e)) the optimal cost is zero.

Printed: "Since e*[1|τ] ∈ Ω_e, it can be inferred from (5) and (6) that V*(e[τ], Ω_e) = 0."

* Set reading, Q ≻ 0: holds, and more: for every e ∈ Θ_1, V*(e) = 0 and the next error is
  in Ω (one input of Φ into Ω, then the λ-CIS inputs, all in Φ, cost nothing).
* Literal reading: **refuted** — the fixed desired point e_kd = Π_Ω(e[0|k]) is one point,
  every predicted error is pulled toward it and inputs toward u_kd, so V* > 0 in Θ_1 \\ Ω
  (and the closed loop approaches the boundary point only asymptotically).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from verification._support import SOLVER_SLACK, integrator_instances, paper_leader


@st.composite
def _theta1_points(draw):
    inst = draw(integrator_instances())
    V = inst.sets.theta1.vertices
    w = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=len(V), max_size=len(V)))) + 1e-3
    e = (w / w.sum()) @ V
    return inst, e


@settings(max_examples=25)
@given(pair=_theta1_points())
def test_set_reading_zero_cost_in_theta1(pair):
    """Set reading: e ∈ Θ_1(Ω, Φ) ⇒ V*(e) = 0 and e[1|k] ∈ Ω."""
    inst, e = pair
    if np.linalg.eigvalsh(inst.Q).min() <= 0:
        return
    sol = inst.mpc("set").solve(e)
    assert sol.ok
    assert sol.V <= SOLVER_SLACK
    assert inst.sets.Omega.contains(sol.E[1], tol=1e-6)


def test_literal_reading_positive_cost_in_theta1():
    """Counterexample (kept): literal reading, paper's leader, e = (0.2, 0.1) ∈ Θ_1 \\ Ω:
    V* > 0, so "V*(e[τ]) = 0" does not follow from (5)–(6)."""
    inst = paper_leader([0.2, 0.1], N=5)
    assert inst.sets.theta1.contains(inst.e0) and not inst.sets.Omega.contains(inst.e0)
    sol = inst.mpc("literal").solve(inst.e0)
    assert sol.ok and sol.V > 1e-3
