"""The suite's strategies reach their claims, and what building general plants showed.

1. Every family of :mod:`verification._support` builds each start in the layer it drew:
   ``min_steps(e0) = k`` (recomputed here from scratch, not from the strategy's ladder).
2. The starts reach far: at least 60% of the examples start two or more layers out (outside
   Θ_1(Ω, U)), at least 30% three or more, and some start in layer N_MAX − 2 or beyond.
   (The previous strategies, run backwards from Ω with averaged inputs, reached
   {0: 13, 1: 23, 2: 4} over 40 draws.)
3. ``covered`` can fail: it rejects a run whose premise share is below the stated one, or
   that never reached the stated layer, and accepts one that meets both.
4. Two findings on general (A, B), kept as counterexamples:

   * (fixed) ``desired_sets`` raised ``SolverError`` (HiGHS "model status unknown") for
     the rotation A = Rot(0.1875), B = 0.2·[[1, 1e-9], [0.078125, 1]], λ = 0.65, ρ = 0.25:
     the Θ_1 witness LP of ``_certify_theta1`` failed instead of returning "not
     certified". A failed witness LP is now "not certified" for that attempt (tested by
     injection, since whether HiGHS fails is machine-dependent), and this plant then
     certifies on the shrunk Θ_1.
   * ``desired_sets`` certifies Ω but **not** Θ_1(Ω, Φ) for the 4-D double integrator
     h = 0.2, u_max = 2, λ = 0.65, ρ = 0.2 (a λ-CIS witness lies 1e-8 outside Φ, and the
     shrink fallback does not help), so ``certify`` certifies nothing there although
     Q ≻ 0.
"""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given
from hypothesis import strategies as st

from segsets.bound import certify
from segsets.errors import SolverError
from segsets.sets import min_steps
from verification._support import (
    FAMILIES,
    N_MAX,
    covered,
    instances,
    note_instance,
    paper_leader,
    plant,
    premise,
)


def _check_layer(inst):
    k = note_instance(inst)
    premise("two_layers_out", k >= 2)
    premise("three_layers_out", k >= 3)
    assert k <= inst.N
    ms = min_steps(inst.system, inst.sets.Omega, inst.e0)
    assert ms.steps == k, (ms.steps, k)


@pytest.mark.parametrize("family", FAMILIES)
def test_starts_lie_in_their_drawn_layer(family):
    """Claims 1 and 2 for each family (one hypothesis run per family)."""

    @covered(two_layers_out=0.6, three_layers_out=0.3, top_layer=N_MAX[family] - 2)
    @given(inst=instances(family))
    def run(inst):
        _check_layer(inst)

    run()


def test_covered_fails_below_its_share():
    """Claim 3: the coverage check is not vacuous (premise met in 1 of 10 draws, 50% asked)."""
    inst = dataclasses.replace(paper_leader([0.3, 0.0], N=3), layer=2)

    def prop(i):
        note_instance(inst)
        premise("hit", i == 0)

    low = covered(hit=0.5)(given(i=st.integers(0, 9))(prop))
    with pytest.raises(AssertionError, match="below the required 50%"):
        low()
    far = covered(hit=0.0, top_layer=3)(given(i=st.integers(0, 9))(prop))
    with pytest.raises(AssertionError, match="no start in layer 3"):
        far()
    covered(hit=0.05, top_layer=2)(given(i=st.integers(0, 9))(prop))()


def test_rotation_with_tiny_B_entry_builds():
    """Finding 1 (fixed): this plant once made desired_sets raise SolverError (HiGHS
    "model status unknown" in the Θ_1 witness LP). A failed witness LP now means "not
    certified" for that attempt; here the retry on the shrunk Θ_1 then certifies."""
    p = plant("rotation2", (0.1875, 1.0, 1e-09, 0.078125, 0.65, 0.25))
    assert p.sets.omega.certified and p.sets.theta1_certified


def test_theta1_witness_solver_failure_is_not_certified(monkeypatch):
    """Whether HiGHS fails on an LP depends on the machine, so the failure is injected: a
    SolverError in the witness LP makes Θ_1 "not certified" with the reason, never a crash."""
    import segsets.sets as sets_mod

    p = plant("rotation2", (0.1875, 1.0, 0.0, 0.078125, 0.65, 0.25))

    def failing(*a, **k):
        raise SolverError("witness LP failed (HiGHS status 'unknown', injected)")

    monkeypatch.setattr(sets_mod, "_witness_inputs", failing)
    ok, why = sets_mod._certify_theta1(
        p.system, p.sets.Omega, p.sets.phi, p.sets.theta1, p.sets.omega
    )
    assert not ok and "witness LP" in why and "injected" in why


def test_rotation_without_tiny_B_entry_builds():
    """The same plant with the entry 0 or 1e-6 builds and is certified (so finding 1 is
    the LP, not the plant)."""
    for b0 in (0.0, 1e-6):
        p = plant("rotation2", (0.1875, 1.0, b0, 0.078125, 0.65, 0.25))
        assert p.sets.omega.certified and p.sets.theta1_certified


def test_double_integrator_theta1_not_certified():
    """Finding 2 (kept): Θ_1(Ω, Φ) of this double integrator fails its exact check, so
    ``certify`` certifies nothing from a start two layers out, although Q = I ≻ 0."""
    import numpy as np

    p = plant("double_integrator", (0.2, 2.0, 0.65, 0.2))
    assert p.sets.omega.certified and not p.sets.theta1_certified
    e0 = 0.5 * (p.layers[1].vertices[0] + p.layers[2].vertices[0])
    cert = certify(p.system, p.sets, np.eye(4), np.eye(2), 3, e0)
    assert cert.in_feasible_set and not cert.certified
    assert any("theta1" in r for r in cert.reasons), cert.reasons
