"""Unit tests of segsets.bound: the two bounds, nominal runs, and the certificate's contents."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from segsets import exact
from segsets.bound import certify, corrected_bound, nominal_run, paper_bound, set_cost_exact
from segsets.errors import DimensionError
from segsets.mpc import FiniteTimeMPC
from segsets.sets import LinearSystem, desired_sets


@pytest.fixture(scope="module")
def leader():
    system = LinearSystem.integrator(0.2, 2.5, 60.0)
    return system, desired_sets(system, [0.0, 0.0], 0.1, 0.65)


def test_bounds_closed_form():
    assert paper_bound(2.0, 0.5) == 9.0
    assert corrected_bound(Fraction(2), Fraction(1, 4), Fraction(1)) == 10
    assert corrected_bound(Fraction(0), Fraction(1, 4), Fraction(1)) == 2
    assert corrected_bound(2.0, 0.25, 2.0) == 6


@pytest.mark.parametrize("args", [(1.0, 0.0, 1.0), (1.0, 1.0, 0.0), (1.0, -1.0, 1.0)])
def test_corrected_bound_rejects_nonpositive(args):
    with pytest.raises(DimensionError):
        corrected_bound(*args)


def test_paper_bound_rejects_zero_dm():
    with pytest.raises(DimensionError):
        paper_bound(1.0, 0.0)


def test_nominal_run_reaches_omega(leader):
    system, ds = leader
    mpc = FiniteTimeMPC(system, ds.Omega, ds.phi, 15 * np.eye(2), 10 * np.eye(2), 10)
    run = nominal_run(mpc, [3.0, -2.0], omega=ds.Omega, theta1=ds.theta1)
    assert run.tau is not None and run.t_theta1 is not None and run.t_theta1 <= run.tau
    assert ds.Omega.contains(run.errors[run.tau], tol=1e-7)
    assert np.all(np.diff(run.values) <= 1e-6)  # V* is non-increasing (set reading)


def test_certificate_rechecks_independently(leader):
    """Recompute the certificate's exact pieces from its witnesses, with no solver."""
    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    cert = certify(system, ds, Q, R, 10, [3.0, -2.0])
    assert cert.certified and cert.tau_certified is not None
    # the witness sequence is admissible in exact arithmetic
    chk = exact.reach_check(system.A, system.B, cert.e0, cert.inputs, system.U.A, system.U.b,
                            system.E.A, system.E.b, ds.Omega.A, ds.Omega.b)
    assert chk.ok
    assert exact.points_in_halfspaces(ds.Omega.A, ds.Omega.b, cert.y_witness).ok
    assert exact.points_in_halfspaces(ds.phi.A, ds.phi.b, cert.v_witness).ok
    V = set_cost_exact(system, cert.e0, cert.inputs, cert.y_witness, cert.v_witness, Q, R)
    assert V == cert.V0_upper
    assert cert.tau_theorem1 == corrected_bound(V, cert.d_m_sq_lower, cert.q_lower)
    assert cert.tau_certified == min(cert.tau_theorem1, cert.tau_ladder)
    assert exact.is_positive_definite(Q - np.eye(2) * float(cert.q_lower))


def test_certify_singular_Q_not_certified(leader):
    system, ds = leader
    cert = certify(system, ds, np.diag([1.0, 0.0]), np.eye(2), 10, [1.0, 1.0])
    assert not cert.certified
    assert any("positive definite" in r for r in cert.reasons)
