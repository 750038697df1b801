"""segsets.bound.certify is sound: a certified τ bounds the observed closed loop, and every
quantity behind it re-checks.

Claims: (1) certified ⇒ τ_observed <= τ_certified; (2) V0_upper >= V*(e0) (the float
optimum) up to solver accuracy; (3) d_m_sq_lower <= d_m² (the float d_m is exact
to rounding only: 1e-12 relative); (4) q_lower < λ_min(Q);
(5) the literal reading is never certified; (6) a start outside Θ_N is reported, not
certified, and raises nothing.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from segsets.bound import certify
from verification._support import integrator_instances, lambda_min, paper_leader


@settings(max_examples=15)
@given(inst=integrator_instances())
def test_certified_bound_covers_observed(inst):
    """Claims (1)–(4) on drawn integrator instances."""
    cert = certify(inst.system, inst.sets, inst.Q, inst.R, inst.N, inst.e0)
    assert cert.in_feasible_set
    if lambda_min(inst.Q) > 0:
        assert cert.certified, cert.reasons
    _, run = inst.run("set")
    if cert.certified:
        assert run.tau is not None and run.tau <= cert.tau_certified
        assert float(cert.V0_upper) >= cert.V0 - 1e-6 * max(1.0, cert.V0)
        # d_m = 0.25 exactly was once returned as 0.24999999999999994 with the bound 1/16
        assert float(cert.d_m_sq_lower) <= inst.sets.d_m.d_m ** 2 * (1 + 1e-12)
        assert float(cert.q_lower) < lambda_min(inst.Q)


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
