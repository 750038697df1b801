"""segsets.bound.certify is sound: a certified τ bounds the observed closed loop, and every
quantity behind it re-checks.

Claims: (1) certified ⇒ τ_observed <= τ_certified; (2) V0_upper >= V*(e0) (the float
optimum) up to solver accuracy; (3) d_m_sq_lower <= d_m² (the float d_m is exact
to rounding only: 1e-12 relative); (4) q_lower < λ_min(Q);
(5) the literal reading is never certified; (6) a start outside Θ_N is reported, not
certified, and raises nothing.

Completeness (Q ≻ 0 ⇒ certified) is asserted only where Θ_1(Ω, Φ) itself is certified:
**it fails** on the 4-D double integrator h = 0.2, u_max = 2, λ = 0.65, ρ = 0.2, whose Θ_1
check misses by rounding (kept in ``test_general_plants.py``).

Claims (1)–(4) are checked on the paper's integrator and on general (A, B) (rotations with
one and two inputs, the 4-D double integrator). Coverage: claim (1) decides something only
when τ_observed >= 3 (every bound is >= 2); at least 35% of the examples must be certified
with τ_observed >= 3.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from segsets.bound import certify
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


def _check_certificate(inst):
    note_instance(inst)
    cert = certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0)
    _, run = inst.run("set")
    premise("certified_tau_above_floor", cert.certified and run.tau is not None and run.tau >= 3)
    assert cert.in_feasible_set
    if lambda_min(inst.Q) > 0 and inst.sets.theta1_certified:
        # Completeness needs Θ_1(Ω, Φ) certified too: on one double-integrator plant its
        # exact check misses by rounding (kept: test_general_plants.py::
        # test_double_integrator_theta1_not_certified).
        assert cert.certified, cert.reasons
    if cert.certified:
        assert run.tau is not None and run.tau <= cert.tau_certified
        assert float(cert.V0_upper) >= cert.V0 - 1e-6 * max(1.0, cert.V0)
        # d_m = 0.25 exactly was once returned as 0.24999999999999994 with the bound 1/16
        assert float(cert.d_m_sq_lower) <= inst.sets.d_m.d_m**2 * (1 + 1e-12)
        assert float(cert.q_lower) < lambda_min(inst.Q)


#: certify re-checks every witness in exact arithmetic and builds its own MPC: the most
#: expensive example of the suite (~0.2 s), so the integrator test runs half the profile's
#: count (the general one runs PER_FAMILY, a third per family: fewer would leave a share
#: decided by one or two examples).
HALF = settings(max_examples=max(10, settings.default.max_examples // 2))


@covered(certified_tau_above_floor=0.35, top_layer=6)
@HALF
@given(inst=integrator_instances())
def test_certified_bound_covers_observed(inst):
    """Claims (1)–(4) on drawn integrator instances."""
    _check_certificate(inst)


@pytest.mark.parametrize("family", GENERAL_FAMILIES)
@covered(certified_tau_above_floor=0.35, top_layer=4)
@PER_FAMILY
@given(data=st.data())
def test_certified_bound_covers_observed_general(family, data):
    """Claims (1)–(4) for non-identity A, B (one or two inputs, 2-D and 4-D)."""
    _check_certificate(data.draw(instances(family), label="inst"))


def test_literal_never_certified():
    """Claim (5)."""
    inst = paper_leader([2.0, 1.0], N=8)
    cert = certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0, cost="literal")
    assert not cert.certified and cert.tau_certified is None
    assert any("literal" in r for r in cert.reasons)


def test_outside_theta_N_reported():
    """Claim (6): the paper's printed start (20, 5) with N = 10 is outside Θ_10."""
    inst = paper_leader([20.0, 5.0], N=10)
    cert = certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0)
    assert not cert.in_feasible_set and not cert.certified
    assert cert.min_steps == 40
    assert np.isfinite(cert.d_m)
