"""Theorem 1, proof step 1: the shifted input sequence is feasible at k + 1 (nominal).

Claim (printed): if 𝒫(e[k], Ω_e) is feasible with optimum U*_k, then
U_{k+1} = [u*[1|k], …, u*[N−1|k], u_e[N−1|k+1]] is feasible for 𝒫(e[k+1], Ω_e), where the
appended input lies in Φ(Ω_e) and keeps e[N|k+1] = A e*[N|k] + B u in Ω_e (Ω_e a λ-CIS).
The constraints (8) are the same in both readings of the cost, so the claim is checked
once per reading, on the paper's integrator and on general (A, B) (rotations with one and
two inputs, the 4-D double integrator).

Coverage: the shift is exercised in earnest when e[0] starts outside Θ_1(Ω, U) (layer >= 2:
the optimal plan then needs all of its first steps); at least 50% of the examples must.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from segsets.polytope._solvers import _lp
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
)


def _appended_input(inst, eN):
    """An input in Φ with A eN + B u ∈ Ω (LP); exists because Ω is a λ-CIS with inputs in Φ."""
    sysm, Om, Phi = inst.system, inst.sets.Omega, inst.sets.phi
    A_ub = np.vstack([Om.A @ sysm.B, Phi.A])
    b_ub = np.concatenate([Om.b - Om.A @ (sysm.A @ eN), Phi.b])
    res = _lp(np.zeros(sysm.m), A_ub, b_ub)
    return None if res is None else res.x


def _check_shift(inst, cost):
    premise("two_layers_out", note_instance(inst) >= 2)
    mpc = inst.mpc(cost)
    sol = mpc.solve(inst.e0)
    assert sol.ok, f"e0 was built inside Θ_N, yet the MPC says {sol.status}"
    u_new = _appended_input(inst, sol.E[-1])
    assert u_new is not None, "no input of Φ keeps e*[N|k] in Ω: Ω is not a λ-CIS under Φ"
    U = np.vstack([sol.U[1:], u_new])
    e = sol.E[1].copy()
    sysm = inst.system
    for j in range(mpc.N):
        assert sysm.U.contains(U[j], tol=SOLVER_SLACK)
        e = sysm.step(e, U[j])
        assert sysm.E.contains(e, tol=SOLVER_SLACK)
    assert inst.sets.Omega.contains(e, tol=SOLVER_SLACK), "shifted plan misses the terminal set"
    # and the solver agrees that 𝒫(e[k+1]) is feasible
    assert mpc.solve(sol.E[1]).ok


@pytest.mark.parametrize("cost", ["set", "literal"])
@covered(two_layers_out=0.5, top_layer=6)
@given(inst=integrator_instances())
def test_shifted_sequence_feasible_integrator(inst, cost):
    """The shifted sequence is admissible at k+1 (A = I, B = hI, drawn h, U, λ, ρ, N, Q, R)."""
    _check_shift(inst, cost)


@pytest.mark.parametrize("cost", ["set", "literal"])
@pytest.mark.parametrize("family", GENERAL_FAMILIES)
@covered(two_layers_out=0.5, top_layer=4)
@PER_FAMILY
@given(data=st.data())
def test_shifted_sequence_feasible_general(family, data, cost):
    """The shifted sequence is admissible at k+1 for non-identity A, B (one or two inputs, 2-D
    and 4-D)."""
    _check_shift(data.draw(instances(family), label="inst"), cost)


def test_shifted_sequence_feasible_paper_leader():
    """The paper's own leader (h = 0.2, ‖u‖∞ <= 2.5, λ = 0.65, Q = 15I, R = 10I, N = 10)."""
    _check_shift(paper_leader([3.0, -2.0]), "set")
    _check_shift(paper_leader([3.0, -2.0]), "literal")
