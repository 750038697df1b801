"""Unit tests of segsets.bound: the two bounds, nominal runs, and the certificate's contents."""

from __future__ import annotations

import math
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
    chk = exact.reach_check(
        system.A,
        system.B,
        cert.e0,
        cert.inputs,
        system.U.A,
        system.U.b,
        system.E.A,
        system.E.b,
        ds.Omega.A,
        ds.Omega.b,
    )
    assert chk.ok
    assert exact.points_in_halfspaces(ds.Omega.A, ds.Omega.b, cert.y_witness).ok
    assert exact.points_in_halfspaces(ds.phi.A, ds.phi.b, cert.v_witness).ok
    V = set_cost_exact(
        system,
        cert.e0,
        cert.inputs,
        cert.y_witness,
        cert.v_witness,
        Q,
        R,
        omega=ds.Omega,
        phi=ds.phi,
    )
    assert V == cert.V0_upper
    assert cert.tau_theorem1 == corrected_bound(V, cert.d_m_sq_lower, cert.q_lower)
    certified = [b["tau"] for b in cert.tau_bounds.values() if b["certified"]]
    assert cert.tau_certified == min(certified)
    assert cert.tau_multistep is not None and cert.tau_multistep < cert.tau_ladder
    blk = cert.start_block
    from segsets.bound import recheck_ladder
    from segsets.multistep import recheck_start_block

    start = [tuple(Fraction(float(v)) for v in cert.e0)]
    ladder = cert.ladders[blk.ladder]
    assert all(recheck_ladder(ladder, system, ds, Q, R).values())
    assert all(recheck_start_block(blk, system, ds, Q, R, start, ladder).values())
    assert blk.V_upper == cert.V0_upper
    assert exact.is_positive_definite(Q - np.eye(2) * float(cert.q_lower))


def test_certify_singular_Q_not_certified(leader):
    system, ds = leader
    cert = certify(system, ds, np.diag([1.0, 0.0]), np.eye(2), 10, [1.0, 1.0])
    assert not cert.certified
    assert any("positive definite" in r for r in cert.reasons)


# ------------------------------------------------------------------ the ladder bound (#12)

from segsets.bound import (  # noqa: E402
    Ladder,
    box_region,
    certify_region,
    ladder_descent,
    recheck_ladder,
)


def _float_descent(V0: float, lad: Ladder) -> int:
    """An independent float re-implementation of the worst-case descent, by bisection on w."""
    R = [float(r) for r in lad.radii]
    M = [float(m) for m in lad.M]
    D, d2, s = float(lad.D), float(lad.delta_sq), float(lad.s)

    def rho(w: float) -> float:  # sup{r : M̄(r) < w}
        if w > M[-1]:
            return R[-1]
        return float(np.interp(w, M, R)) if len(R) > 1 else 0.0

    def h(w: float) -> float:
        r = rho(w)
        return w + D * r * r + 2 * s * r + d2

    v, k = V0, 0
    while v > 0:
        k += 1
        if v <= d2:
            v = 0.0
            continue
        lo, hi = 0.0, v
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if h(mid) <= v else (lo, mid)
        v = lo
    return k + 1


def test_ladder_descent_single_level_closed_form():
    """With no level above Θ_1 the descent is the δ²-step count: ⌈V0/δ²⌉ + 1."""
    for V0 in (Fraction(0), Fraction(1, 3), Fraction(1), Fraction(7, 2), Fraction(10)):
        lad = Ladder(
            "theta1", (Fraction(0),), (Fraction(0),), Fraction(1), Fraction(1), Fraction(1), 0
        )
        want = 1 if V0 == 0 else math.ceil(V0) + 1
        assert ladder_descent(V0, lad) == want


@pytest.mark.parametrize("V0", [Fraction(5), Fraction(41), Fraction(50), Fraction(1000)])
def test_ladder_descent_matches_float_recursion(V0):
    lad = Ladder(
        "q_polygon",
        (Fraction(0), Fraction(1), Fraction(2), Fraction(4)),
        (Fraction(0), Fraction(10), Fraction(40), Fraction(300)),
        Fraction(1),
        Fraction(1, 4),
        Fraction(1, 2),
        0,
    )
    exact_tau, float_tau = ladder_descent(V0, lad), _float_descent(float(V0), lad)
    assert float_tau <= exact_tau <= float_tau + 1
    assert ladder_descent(V0 + 1, lad) >= exact_tau  # monotone in V0


def test_ladder_descent_rejects_negative():
    lad = Ladder("theta1", (Fraction(0),), (Fraction(0),), Fraction(1), Fraction(1), Fraction(1), 0)
    with pytest.raises(DimensionError):
        ladder_descent(Fraction(-1), lad)


def test_nondiagonal_Q_witness_uses_Q_projections():
    """Issue #12: with Euclidean projections V0_upper was 33.95 for V* = 27.0 here."""
    system = LinearSystem.integrator(0.2, 2.5, 50.0)
    ds = desired_sets(system, [0.0, 0.0], 0.5, 0.65)
    Q = np.array([[10.0, 8.0], [8.0, 10.0]])
    cert = certify(system, ds, Q, np.eye(2), 10, [3.0, -2.0])
    assert cert.certified
    assert cert.V0 <= float(cert.V0_upper) <= cert.V0 * (1 + 1e-3)
    assert cert.tau_ladder is not None and cert.tau_ladder < cert.tau_theorem1


def test_ladder_bound_holds_and_is_tight(leader):
    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    for e0 in ([3.0, -2.0], [1.2, 0.4]):
        cert = certify(system, ds, Q, R, 10, e0)
        run = nominal_run(FiniteTimeMPC(system, ds.Omega, ds.phi, Q, R, 10), e0, omega=ds.Omega)
        assert cert.tau_bounds["ladder"]["certified"]
        assert cert.min_steps <= run.tau <= cert.tau_ladder <= 2 * run.tau + 2
        assert cert.tau_certified == min(
            b["tau"] for b in cert.tau_bounds.values() if b["certified"]
        )
        assert run.tau <= cert.tau_certified <= cert.tau_ladder
        lad = cert.ladder
        assert lad.radii[0] == 0 and lad.M[0] == 0 and list(lad.M) == sorted(lad.M)
        checks = recheck_ladder(lad, system, ds, Q, R)  # exact, no solver
        assert all(checks.values()), checks
        assert ladder_descent(cert.V0_upper, lad) == cert.tau_ladder


def test_recheck_ladder_catches_a_tampered_level(leader):
    """The solver-free re-check is not vacuous: a lowered M_i or a moved vertex fails it."""
    import dataclasses

    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    lad = certify(system, ds, Q, R, 10, [3.0, -2.0]).ladder
    M = list(lad.M)
    M[-1] = M[-1] / 2
    assert not recheck_ladder(dataclasses.replace(lad, M=tuple(M)), system, ds, Q, R)[
        "plans_and_costs"
    ]
    (x, U, Y, Vp), *rest = lad.witnesses[0]
    moved = ((tuple(v + Fraction(1, 8) for v in x), U, Y, Vp), *rest)
    bad = dataclasses.replace(lad, witnesses=(moved, *lad.witnesses[1:]))
    assert not recheck_ladder(bad, system, ds, Q, R)["vertices"]
    assert not recheck_ladder(dataclasses.replace(lad, D=lad.D * 2), system, ds, Q, R)["D"]


def test_region_certificate_covers_its_starts(leader):
    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    reg, note = box_region(system, ds, 10, [3.0, -2.0], 0.5)
    rc = certify_region(system, ds, Q, R, 10, reg, note=note)
    assert rc.certified and rc.tau_certified == min(
        b["tau"] for b in rc.tau_bounds.values() if b["certified"]
    )
    mpc = FiniteTimeMPC(system, ds.Omega, ds.phi, Q, R, 10)
    rng = np.random.default_rng(0)
    pts = list(rc.vertices) + [
        reg.vertices.T @ rng.dirichlet(np.ones(len(reg.vertices))) for _ in range(4)
    ]
    for x in pts:
        assert nominal_run(mpc, x, omega=ds.Omega).tau <= rc.tau_certified


def test_region_with_a_start_outside_theta_N_is_not_certified(leader):
    system, ds = leader
    rc = certify_region(
        system,
        ds,
        15 * np.eye(2),
        10 * np.eye(2),
        3,
        np.array([[0.5, 0.0], [9.0, 0.0], [0.5, 1.0]]),
    )
    assert not rc.certified and rc.tau_certified is None
    assert any("no witness plan" in r for r in rc.reasons)


def test_box_region_clips_to_theta_N(leader):
    system, ds = leader
    reg, note = box_region(system, ds, 3, [1.5, 0.0], 1.0)
    assert "clipped" in note and reg.vertices[:, 0].max() < 1.6
    with pytest.raises(DimensionError):
        box_region(system, ds, 3, [1.5, 0.0], 0.0)


def test_relocation_certificate_bounds_simulate_perturb(tmp_path):
    """`simulate --perturb SPEC` (nominal: no collision constraints, no noise) never settles
    in Ω later than `certify --perturb SPEC` says, on several seeds and both kinds."""
    from _formations import SMALL

    from segsets.cli import certify_formation
    from segsets.formation import load_formation
    from segsets.metrics import evaluate
    from segsets.sim import parse_perturbation_spec, simulate

    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    spec_text = "robots=all;steps=2,4;size=0.3"
    out = certify_formation(str(f), perturb=spec_text)
    bound = {r["id"]: r["tau_certified_perturbed"] for r in out["robots"]}
    assert all(v is not None for v in bound.values()), out["robots"]
    assert "Remark 3" in out["perturb_assumptions"]
    fm = load_formation(str(f))
    ids = [rb.id for rb in fm.robots]
    for seed, kind in ((0, "box"), (1, "box"), (2, "edge"), (3, "edge")):
        spec = parse_perturbation_spec(f"{spec_text};seed={seed};kind={kind}")
        res = simulate(fm, collision=False, perturbations=spec.draw(ids), horizon=out["horizon"])
        assert all(c.in_theta_N for c in res.remark3)
        for rm in evaluate(res).robots:
            assert rm.k_omega is not None and rm.k_omega <= bound[rm.id], (seed, kind, rm.id)


@pytest.mark.parametrize("cost", ["Set", "bogus", ""])
def test_bad_cost_reading_is_a_parameter_error(leader, cost):
    """``cost`` is checked as a reading of (7) before the MPC is built: one error naming it."""
    from segsets.bound import certify_region, observed_tau
    from segsets.errors import ParameterError

    system, ds = leader
    with pytest.raises(ParameterError, match=r"^cost: expected 'literal' or 'set'"):
        certify(system, ds, np.eye(2), np.eye(2), 5, [1.0, 0.0], cost=cost)
    with pytest.raises(ParameterError, match=r"^cost: "):  # not an uncertified region
        certify_region(system, ds, np.eye(2), np.eye(2), 5, [[1.0, 0.0], [0.0, 1.0]], cost=cost)
    with pytest.raises(ParameterError, match=r"^cost: "):
        observed_tau(system, ds, np.eye(2), np.eye(2), 5, [1.0, 0.0], cost=cost)


def test_cost_reading_passes_the_two_readings():
    from segsets.bound import _cost_reading

    assert _cost_reading("set") == "set" and _cost_reading("literal") == "literal"


def test_state_in_omega_is_its_own_witness_point(leader):
    """A plan whose states lie in Ω and inputs in Φ costs exactly 0, whatever points it has.

    The condition is injected: the witness points are moved off the states (staying in Ω),
    as a float solver leaves them, so the cost with the given points would be > 0.
    """
    from segsets.bound import PlanChecker

    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    chk = PlanChecker(system, ds.Omega, ds.phi, Q, R)
    x = (Fraction(0), Fraction(0))  # the centre of Ω: zero inputs keep it there
    U = np.zeros((3, 2))
    Y = np.full((3, 2), 0.01)  # in Ω (ρ = 0.1) but off the states
    Vp = np.full((3, 2), 0.01)  # in Φ but off the inputs
    assert exact.points_in_halfspaces(ds.Omega.A, ds.Omega.b, Y).ok
    assert exact.points_in_halfspaces(ds.phi.A, ds.phi.b, Vp).ok
    v, why = chk.cost(x, U, Y, Vp)
    assert why == "" and v == 0
    # the independent checker agrees only when told about Ω and Φ
    e0 = np.zeros(2)
    assert set_cost_exact(system, e0, U, Y, Vp, Q, R, omega=ds.Omega, phi=ds.phi) == 0
    assert set_cost_exact(system, e0, U, Y, Vp, Q, R) > 0


def test_state_outside_omega_keeps_its_witness_point(leader):
    """Only states exactly in Ω are paired with themselves: outside, the given point counts."""
    from segsets.bound import PlanChecker

    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    chk = PlanChecker(system, ds.Omega, ds.phi, Q, R)
    e0 = np.array([0.3, 0.0])  # outside Ω (ρ = 0.1); e[1] = (0.2, 0) outside, e[2] = 0 inside
    U = np.array([[-0.5, 0.0], [-1.0, 0.0]])  # in U and in Φ (|u| <= 0.825 is not needed)
    Y = np.array([[0.05, 0.0], [0.05, 0.0]])
    Vp = np.array([[-0.5, 0.0], [-0.8, 0.0]])
    v, why = chk.cost(tuple(Fraction(float(t)) for t in e0), U, Y, Vp)
    assert why == ""
    # e[1]'s term uses its point; e[2] ∈ Ω and u[0] ∈ Φ cost 0; u[1] ∉ Φ uses its point
    e1 = Fraction(0.3) + Fraction(0.2) * Fraction(-0.5)
    want = 15 * (e1 - Fraction(0.05)) ** 2 + 10 * (Fraction(-1.0) - Fraction(-0.8)) ** 2
    assert v == want == set_cost_exact(system, e0, U, Y, Vp, Q, R, omega=ds.Omega, phi=ds.phi)
    assert set_cost_exact(system, e0, U, Y, Vp, Q, R) > want  # without: e[2]'s point counts


def test_start_one_step_from_omega_certifies_one_step(leader):
    """A start in Θ_1(Ω, Φ) has V* = 0 exactly, so the certificate is τ <= 1 (not 2)."""
    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    T = ds.theta1_cert
    c = ds.Omega.vertices.mean(axis=0)
    e0 = c + 0.5 * (T.vertices[0] - c)  # halfway to a vertex of the certified Θ_1
    assert not ds.Omega.contains(e0) and T.contains(e0)
    cert = certify(system, ds, Q, R, 10, e0)
    assert cert.certified and cert.V0_upper == 0
    mpc = FiniteTimeMPC(system, ds.Omega, ds.phi, Q, R, 10)
    assert nominal_run(mpc, e0, omega=ds.Omega).tau == 1 == cert.tau_certified


def test_failed_start_block_solve_leaves_the_ladder(leader, monkeypatch):
    """A float QP that fails for every block length (injected) costs the start block only:
    it is reported as not certified, with its reason, and τ_certified is the ladder's."""
    import segsets.multistep as ms

    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    monkeypatch.setattr(ms, "_float_block", lambda *a, **k: None)
    cert = certify(system, ds, Q, R, 10, [3.0, -2.0])
    assert cert.certified and cert.start_block is None
    assert not cert.tau_bounds["multistep"]["certified"]
    assert any("multistep" in r for r in cert.reasons)
    assert cert.tau_certified == min(cert.tau_ladder, cert.tau_bounds["value_ladder"]["tau"])


def test_any_multipliers_give_a_sound_block(leader, monkeypatch):
    """The float QP only proposes multipliers: replaced by poor ones (injected), the block is
    looser or absent but never below the observed steps."""
    import segsets.multistep as ms

    system, ds = leader
    Q, R = 15 * np.eye(2), 10 * np.eye(2)
    real = ms._float_block
    good = certify(system, ds, Q, R, 10, [3.0, -2.0]).start_block

    def poor(*a, **k):
        got = real(*a, **k)
        if got is None:
            return None
        mu, nu = got
        return tuple(tuple(0.5 * v for v in row) for row in mu), nu

    monkeypatch.setattr(ms, "_float_block", poor)
    cert = certify(system, ds, Q, R, 10, [3.0, -2.0])
    run = nominal_run(
        FiniteTimeMPC(system, ds.Omega, ds.phi, Q, R, 10), [3.0, -2.0], omega=ds.Omega
    )
    assert good is not None and cert.start_block is not None
    assert cert.start_block.J_lower < good.J_lower  # the poor multipliers are visibly worse
    assert run.tau <= good.tau <= cert.tau_multistep
