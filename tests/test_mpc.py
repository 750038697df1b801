"""Tests of segsets.mpc: prediction (4), constraints (8), both readings of cost (7),
collision slots, DPP, the fast path against ``problem.solve``, statuses and bad input.

Systems are built directly from :class:`Polytope` closed forms (the paper's leader:
A = I, B = 0.2 I, U = box 2.5, E = box 50, Ω = box ρ, Φ = U ∩ box((1+λ)ρ/h)), so the
tests do not depend on :mod:`segsets.sets`. Feasible starts are made by construction:
for the integrator Θ_N(Ω, U) is the box ρ + N h u_max; for other systems a start is
rolled backwards from a point of Ω with admissible inputs.
"""

from __future__ import annotations

import doctest
from types import SimpleNamespace

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import segsets.mpc as mpc_module
from segsets import Polytope
from segsets.errors import DimensionError, EmptySetError, InfeasibleError, ParameterError
from segsets.mpc import (
    CLARABEL_STATUS,
    FiniteTimeMPC,
    MPCSolution,
    min_horizon,
    stacked_prediction,
)

H, U_MAX, E_MAX, N = 0.2, 2.5, 50.0, 10
Q15, R10 = 15.0 * np.eye(2), 10.0 * np.eye(2)  # the paper's leader weights (Table II)
FEAS = 1e-7  # constraint violation allowed by the interior-point tolerance


def integrator(u_max: float = U_MAX, e_max: float = E_MAX) -> SimpleNamespace:
    """The paper's error model: A = I, B = hI, U = box u_max, E = box e_max."""
    return SimpleNamespace(
        A=np.eye(2), B=H * np.eye(2), U=Polytope.cube(2, u_max), E=Polytope.cube(2, e_max)
    )


def phi_closed_form(rho: float, lam: float = 0.65) -> Polytope:
    """Φ(Ω) for the integrator and Ω = box ρ: U ∩ box((1 + λ)ρ/h)."""
    return Polytope.cube(2, min(U_MAX, (1 + lam) * rho / H))


def double_integrator() -> SimpleNamespace:
    """A non-identity pair: position/velocity with one input (A upper-triangular, B 2×1)."""
    h = 0.5
    return SimpleNamespace(
        A=np.array([[1.0, h], [0.0, 1.0]]),
        B=np.array([[h * h / 2], [h]]),
        U=Polytope.cube(1, 1.0),
        E=Polytope.cube(2, 20.0),
    )


def rotation() -> SimpleNamespace:
    """A rotation-like, slightly unstable A with a single input."""
    t = 0.3
    A = 1.02 * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    return SimpleNamespace(
        A=A, B=np.array([[0.0], [0.5]]), U=Polytope.cube(1, 1.0), E=Polytope.cube(2, 10.0)
    )


def rollout(A: np.ndarray, B: np.ndarray, e0: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Rows e[0..N] of the prediction (3) by a plain loop."""
    E = [np.asarray(e0, float)]
    for u in U:
        E.append(A @ E[-1] + B @ u)
    return np.array(E)


def backward_start(system, Omega: Polytope, steps: int, rng: np.random.Generator) -> np.ndarray:
    """A start that reaches Ω in ``steps`` steps with inputs in U (A invertible)."""
    V = Omega.vertices
    w = rng.dirichlet(np.ones(len(V)))
    e = w @ V
    Uv = system.U.vertices
    Ainv = np.linalg.inv(system.A)
    for _ in range(steps):
        u = rng.dirichlet(np.ones(len(Uv))) @ Uv
        e = Ainv @ (e - system.B @ u)
    return e


def weighted_set_cost(
    sol: MPCSolution, Omega: Polytope, Phi: Polytope, q: float, r: float
) -> float:
    """Σ q·dist(e_j, Ω)² + r·dist(u_j, Φ)², by Polytope.project_point (independent of mpc)."""
    de = [e - Omega.project_point(e) for e in sol.E[1:]]
    du = [u - Phi.project_point(u) for u in sol.U]
    return float(q * sum(d @ d for d in de) + r * sum(d @ d for d in du))


@pytest.fixture(scope="module")
def leaders() -> dict[str, FiniteTimeMPC]:
    """The paper's leader (ρ = 0.5, so Φ = U) under both readings, built once."""
    sys_ = integrator()
    Om = Polytope.cube(2, 0.5)
    return {
        c: FiniteTimeMPC(sys_, Om, phi_closed_form(0.5), Q15, R10, N, cost=c)
        for c in ("set", "literal")
    }


@pytest.fixture(scope="module")
def small_phi() -> dict[str, FiniteTimeMPC]:
    """ρ = 0.1: Φ = box 0.825 ⊊ U, so the set cost keeps its input term and Vp."""
    sys_ = integrator()
    Om = Polytope.cube(2, 0.1)
    return {
        c: FiniteTimeMPC(
            sys_, Om, phi_closed_form(0.1), 2.0 * np.eye(2), 3.0 * np.eye(2), N, cost=c
        )
        for c in ("set", "literal")
    }


# --------------------------------------------------------------------- prediction (4)


@pytest.mark.parametrize("seed", range(5))
def test_stacked_prediction_matches_rollout(seed):
    """E_k = Υ e0 + Ψ U_k equals the rollout of (3), for random (A, B, N)."""
    rng = np.random.default_rng(seed)
    n, m, Nh = rng.integers(1, 4), rng.integers(1, 3), int(rng.integers(1, 8))
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    e0 = rng.normal(size=n)
    U = rng.normal(size=(Nh, m))
    Ups, Psi = stacked_prediction(A, B, Nh)
    assert Ups.shape == (Nh * n, n) and Psi.shape == (Nh * n, Nh * m)
    np.testing.assert_allclose(
        (Ups @ e0 + Psi @ U.ravel()).reshape(Nh, n),
        rollout(A, B, e0, U)[1:],
        rtol=1e-12,
        atol=1e-12,
    )


def test_stacked_prediction_rejects_bad_arguments():
    """Non-square A, mismatched B and a horizon below 1 are refused by name."""
    with pytest.raises(DimensionError, match="A: expected a square"):
        stacked_prediction(np.ones((2, 3)), np.ones((2, 1)), 3)
    with pytest.raises(DimensionError, match="B"):
        stacked_prediction(np.eye(2), np.ones((3, 1)), 3)
    for bad in (0, -1, 2.5, True):
        with pytest.raises(DimensionError, match=r"N: expected a(n| positive) integer"):
            stacked_prediction(np.eye(2), np.ones((2, 1)), bad)


# --------------------------------------------------------------------------- DPP, build


@pytest.mark.parametrize("cost", ["set", "literal"])
@pytest.mark.parametrize("slots", [0, 2])
def test_problem_is_dpp_and_built_once(cost, slots):
    """The problem is DPP, built exactly once, and the fast path is active."""
    m = FiniteTimeMPC(
        integrator(),
        Polytope.cube(2, 0.5),
        phi_closed_form(0.5),
        Q15,
        R10,
        6,
        cost=cost,
        collision_slots=slots,
    )
    assert m.problem.is_dpp()
    assert m.build_count == 1
    assert m.path == "fast", m.path_note


# ------------------------------------------------------------------- constraints (8)


@pytest.mark.parametrize("cost", ["set", "literal"])
def test_plan_is_admissible(leaders, cost):
    """Inputs in U, errors in E (every row, also those left out as implied), e[N] ∈ Ω,
    E is the rollout of U, and row 0 is e0."""
    m = leaders[cost]
    rng = np.random.default_rng(1)
    for e0 in rng.uniform(-5.4, 5.4, size=(15, 2)):
        sol = m.solve(e0, u_prev=rng.uniform(-2.5, 2.5, 2))
        assert sol.status == "optimal" and sol.path == "fast"
        np.testing.assert_array_equal(sol.E[0], e0)
        np.testing.assert_allclose(sol.E, rollout(m.A, m.B, e0, sol.U), atol=1e-12)
        assert np.all(sol.U @ m.U.A.T - m.U.b <= FEAS)
        assert np.all(sol.E[1:] @ m.E.A.T - m.E.b <= FEAS)
        assert np.all(m.Omega.A @ sol.E[-1] - m.Omega.b <= FEAS)
        np.testing.assert_array_equal(sol.u0, sol.U[0])


def test_implied_rows_are_reported(leaders):
    """For the leader every E row is implied (Θ_10 = box 5.5 ⊂ box 50) and Vp is dropped."""
    assert leaders["set"].reductions == {"implied_E_rows": 40, "dropped_Vp": True}
    assert leaders["literal"].reductions["implied_E_rows"] == 40


def test_tight_error_set_is_enforced():
    """With E = box 3 (not implied), the plan from a start near E's edge stays in E."""
    sys_ = integrator(e_max=3.0)
    m = FiniteTimeMPC(sys_, Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, N)
    assert m.system is sys_
    assert m.reductions["implied_E_rows"] < 40
    sol = m.solve([2.9, -2.9])
    assert sol.ok
    assert np.all(np.abs(sol.E[1:]) <= 3.0 + FEAS)


# ------------------------------------------------------------------------- cost (7)


@pytest.mark.parametrize("fixture", ["leaders", "small_phi"])
def test_literal_cost_equals_formula(fixture, request):
    """Literal V = Σ (e_kd − e_j)ᵀQ(·) + (u_kd − u_{j−1})ᵀR(·) with e_kd = Π_Ω(e0) and
    u_kd = Π_Φ(u_prev), recomputed from the plan by a rollout and project_point."""
    m = request.getfixturevalue(fixture)["literal"]
    rng = np.random.default_rng(2)
    for e0, up in zip(rng.uniform(-1.4, 1.4, (10, 2)), rng.uniform(-2.5, 2.5, (10, 2))):
        sol = m.solve(e0, u_prev=up)
        assert sol.ok
        ekd, ukd = m.Omega.project_point(e0), m.Phi.project_point(up)
        np.testing.assert_allclose(sol.e_kd, ekd, atol=1e-15)
        np.testing.assert_allclose(sol.u_kd, ukd, atol=1e-15)
        E = rollout(m.A, m.B, e0, sol.U)
        V = sum((ekd - e) @ m.Q @ (ekd - e) for e in E[1:]) + sum(
            (ukd - u) @ m.R @ (ukd - u) for u in sol.U
        )
        assert sol.V == pytest.approx(V, rel=1e-9, abs=1e-9)


def test_literal_first_step_projects_origin(leaders):
    """At k = 0 (u_prev = None) the desired input is Π_Φ(0)."""
    sol = leaders["literal"].solve([3.0, 1.0])
    np.testing.assert_array_equal(sol.u_kd, [0.0, 0.0])


@pytest.mark.parametrize("fixture", ["leaders", "small_phi"])
def test_set_cost_equals_weighted_distances(fixture, request):
    """Set V = Σ q·dist(e_j, Ω)² + r·dist(u_j, Φ)² (Q = qI, R = rI), the distances by
    project_point on the returned plan, within 1e-6; Y ⊂ Ω and Vp ⊂ Φ."""
    m = request.getfixturevalue(fixture)["set"]
    q, r = m.Q[0, 0], m.R[0, 0]
    rng = np.random.default_rng(3)
    for e0 in rng.uniform(-1.4, 1.4, (10, 2)):
        sol = m.solve(e0)
        assert sol.ok
        assert sol.V == pytest.approx(weighted_set_cost(sol, m.Omega, m.Phi, q, r), abs=1e-6)
        assert np.all(sol.Y @ m.Omega.A.T - m.Omega.b <= FEAS)
        assert np.all(sol.Vp @ m.Phi.A.T - m.Phi.b <= FEAS)


def test_set_cost_keeps_input_term_when_phi_smaller(small_phi):
    """With Φ ⊊ U the set cost penalises inputs outside Φ: a far start pays r·dist(u, Φ)²."""
    m = small_phi["set"]
    assert m.reductions["dropped_Vp"] is False
    sol = m.solve([1.3, 1.3])
    du = sum(np.sum((u - m.Phi.project_point(u)) ** 2) for u in sol.U)
    assert du > 1e-3  # full-speed inputs (2.5 > 0.825) are worth it here
    assert sol.V >= m.R[0, 0] * du - 1e-6


@pytest.mark.parametrize("fixture,box", [("leaders", 1.0), ("small_phi", 0.265)])
def test_set_cost_zero_inside_theta1(fixture, box, request):
    """From e0 ∈ Θ_1(Ω, Φ) (box ρ + h φ) the set cost reaches 0: Ω is a λ-CIS with
    inputs in Φ, so the plan can enter Ω at j = 1 and stay."""
    m = request.getfixturevalue(fixture)["set"]
    rng = np.random.default_rng(4)
    for e0 in rng.uniform(-0.999 * box, 0.999 * box, (8, 2)):
        sol = m.solve(e0)
        assert sol.ok and sol.V <= 1e-7, (e0, sol.V)


def test_literal_cost_not_zero_inside_theta1(leaders):
    """The literal reading is not zero in Θ_1 \\ Ω: all predicted errors are pulled to the
    single point Π_Ω(e0) and inputs to Π_Φ(u_prev) (here 0), which no plan meets."""
    sol = leaders["literal"].solve([0.8, 0.0])
    assert sol.V > 1.0
    rest = leaders["literal"].solve([0.3, -0.2])  # e0 ∈ Ω, u_prev = None: stay put
    assert rest.V <= 1e-9
    np.testing.assert_allclose(rest.U, 0.0, atol=1e-6)


def test_singular_Q_is_accepted():
    """Q ⪰ 0 may be singular: a weight on the first coordinate only."""
    m = FiniteTimeMPC(
        integrator(),
        Polytope.cube(2, 0.5),
        phi_closed_form(0.5),
        np.diag([1.0, 0.0]),
        np.eye(2),
        N,
        cost="set",
    )
    sol = m.solve([3.0, 3.0])
    assert sol.ok and np.all(np.abs(sol.E[-1]) <= 0.5 + FEAS)
    assert sol.V == pytest.approx(sum(max(abs(e[0]) - 0.5, 0.0) ** 2 for e in sol.E[1:]), abs=1e-6)


# ---------------------------------------------------------------- fast path vs cvxpy


@given(
    e=st.tuples(st.floats(-0.98, 0.98), st.floats(-0.98, 0.98)),
    up=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    cost=st.sampled_from(["set", "literal"]),
)
def test_fast_path_agrees_with_problem_solve(leaders, e, up, cost):
    """On random feasible starts (e0 ∈ Θ_10 = box 5.5 by construction) the fast path and
    problem.solve(CLARABEL) agree on status and applied input to 1e-6, and on V."""
    m = leaders[cost]
    e0 = 5.5 * np.array(e)
    u_prev = U_MAX * np.array(up)
    fast = m.solve(e0, u_prev=u_prev)
    ref = m.solve(e0, u_prev=u_prev, path="cvxpy")
    assert (fast.path, ref.path) == ("fast", "cvxpy")
    assert fast.status == ref.status == "optimal"
    assert np.abs(fast.u0 - ref.u0).max() <= 1e-6
    assert fast.V == pytest.approx(ref.V, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("make", [double_integrator, rotation])
@pytest.mark.parametrize("cost", ["set", "literal"])
def test_non_identity_system(make, cost):
    """A non-identity (A, B) with a single input: admissible plan, rollout consistency,
    the cost formula, and fast path = problem.solve, from starts built backwards."""
    system = make()
    Om = Polytope.cube(2, 0.5)
    Phi = Polytope.cube(1, 0.6)
    m = FiniteTimeMPC(system, Om, Phi, 4.0 * np.eye(2), np.eye(1), 8, cost=cost)
    assert m.path == "fast", m.path_note
    rng = np.random.default_rng(5)
    for _ in range(6):
        e0 = backward_start(system, Om, 8, rng)
        up = rng.uniform(-1, 1, 1)
        sol = m.solve(e0, u_prev=up)
        ref = m.solve(e0, u_prev=up, path="cvxpy")
        assert sol.status == ref.status == "optimal"
        assert np.abs(sol.u0 - ref.u0).max() <= 1e-6
        np.testing.assert_allclose(sol.E, rollout(system.A, system.B, e0, sol.U), atol=1e-9)
        assert np.all(Om.A @ sol.E[-1] - Om.b <= FEAS)
        assert np.all(np.abs(sol.U) <= 1.0 + FEAS)
        if cost == "set":
            assert sol.V == pytest.approx(weighted_set_cost(sol, Om, Phi, 4.0, 1.0), abs=1e-6)
        else:
            ekd, ukd = Om.project_point(e0), Phi.project_point(up)
            V = 4.0 * sum(np.sum((ekd - e) ** 2) for e in sol.E[1:]) + sum(
                np.sum((ukd - u) ** 2) for u in sol.U
            )
            assert sol.V == pytest.approx(V, rel=1e-9, abs=1e-9)


def test_fallback_when_fast_path_fails(monkeypatch):
    """If the fast path cannot be built the controller says why and uses problem.solve."""

    def broken(self, mpc):
        raise RuntimeError("simulated")

    monkeypatch.setattr(mpc_module._FastPath, "_build", broken)
    m = FiniteTimeMPC(integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, 5)
    assert m.path == "cvxpy" and "simulated" in m.path_note
    sol = m.solve([1.0, 2.0])
    assert sol.ok and sol.path == "cvxpy"


def test_clarabel_statuses_are_all_mapped():
    """Every Clarabel SolverStatus has an explicit status."""
    import clarabel

    words = {s for s in dir(clarabel.SolverStatus) if not s.startswith("_")}
    assert words <= set(CLARABEL_STATUS)


# ----------------------------------------------------------------------- collisions


@pytest.mark.parametrize("cost", ["set", "literal"])
def test_collision_slot_activates_and_is_satisfied(cost):
    """An active slot −e_x[3|k] <= −2.2 cuts the free plan (e_x[3] = 1.5 from e0 = (3, 0)),
    the new plan meets it (tight), both paths agree, and a solve without slots gives the
    free plan again."""
    m = FiniteTimeMPC(
        integrator(),
        Polytope.cube(2, 0.5),
        phi_closed_form(0.5),
        Q15,
        R10,
        N,
        cost=cost,
        collision_slots=2,
    )
    e0 = np.array([3.0, 0.0])
    free = m.solve(e0)
    assert free.E[3, 0] < 2.2 - 0.1
    G = np.zeros((2, N, 2))
    G[0, 2] = [-1.0, 0.0]  # row j = 2 acts on e[3|k]
    c = np.array([-2.2, 1.0])  # slot 1 stays inactive (G = 0, c = 1)
    cons = m.solve(e0, collision=(G, c))
    ref = m.solve(e0, collision=(G, c), path="cvxpy")
    assert cons.ok and ref.ok
    slack = c[0] - np.sum(G[0] * cons.E[1:])
    assert -FEAS <= slack <= 1e-6  # satisfied and active
    assert np.abs(cons.u0 - ref.u0).max() <= 1e-6
    again = m.solve(e0)
    np.testing.assert_allclose(again.U, free.U, atol=1e-9)


def test_solve_keeps_no_state_between_calls():
    """A solve depends on its arguments only: interleaving solves with and without slots,
    at different starts, in any order, gives each call the answer it gets alone."""
    m = FiniteTimeMPC(
        integrator(),
        Polytope.cube(2, 0.5),
        phi_closed_form(0.5),
        Q15,
        R10,
        N,
        collision_slots=1,
        cost="literal",
    )
    G = np.zeros((1, N, 2))
    G[0, 2] = [-1.0, 0.0]
    calls = [
        ([3.0, 0.0], None, None),
        ([3.0, 0.0], (G, [-2.2]), None),
        ([2.0, -1.0], None, [1.0, 0.5]),
        ([3.0, 0.0], (G, [-2.2]), [0.5, 0.5]),
    ]
    alone = [
        FiniteTimeMPC(
            integrator(),
            Polytope.cube(2, 0.5),
            phi_closed_form(0.5),
            Q15,
            R10,
            N,
            collision_slots=1,
            cost="literal",
        ).solve(e, collision=col, u_prev=up)
        for e, col, up in calls
    ]
    for order in ([0, 1, 2, 3], [3, 1, 0, 2, 1, 3, 0]):
        for i in order:
            e, col, up = calls[i]
            np.testing.assert_allclose(
                m.solve(e, collision=col, u_prev=up).U, alone[i].U, atol=1e-9
            )


def test_slots_do_not_rebuild():
    """Turning slots on and off changes parameter values only: same problem object, same
    solver object, build count 1."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, N, collision_slots=3
    )
    prob, solver = m.problem, m._fast.solver
    G = np.zeros((3, N, 2))
    G[1, 4] = [0.0, 1.0]
    for _ in range(3):
        # e_y[5|k] <= 0.5 (reachable: 2 − 5·0.5)
        assert m.solve([2.0, 2.0], collision=(G, [1.0, 0.5, 1.0])).ok
        assert m.solve([2.0, 2.0]).ok
    assert m.problem is prob and m._fast.solver is solver and m.build_count == 1


def test_collision_argument_rejects_bad_shapes():
    """G must be (S, N, n) and c (S,), finite; anything else is named."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, 4, collision_slots=1
    )
    with pytest.raises(DimensionError, match=r"G: expected shape \(1, 4, 2\)"):
        m.solve([1.0, 0.0], collision=(np.zeros((1, 3, 2)), [1.0]))
    with pytest.raises(DimensionError, match="c: expected length 1"):
        m.solve([1.0, 0.0], collision=(np.zeros((1, 4, 2)), [1.0, 2.0]))
    with pytest.raises(DimensionError, match="finite"):
        m.solve([1.0, 0.0], collision=(np.full((1, 4, 2), np.nan), [1.0]))
    with pytest.raises(DimensionError, match="collision: expected None"):
        m.solve([1.0, 0.0], collision=3.0)


# ---------------------------------------------------------------------- infeasibility


def test_first_solve_names_smallest_horizon(leaders):
    """e0 = (9, 0) ∉ Θ_10 = box 5.5: InfeasibleError naming N = 17 = (9 − 0.5)/0.5, which
    is indeed the smallest horizon that is feasible."""
    with pytest.raises(InfeasibleError, match=r"smallest feasible horizon is N = 17"):
        leaders["set"].first_solve([9.0, 0.0])
    sys_, Om = integrator(), Polytope.cube(2, 0.5)
    assert min_horizon(sys_, Om, [9.0, 0.0]) == 17
    for k, ok in ((16, False), (17, True)):
        m = FiniteTimeMPC(sys_, Om, phi_closed_form(0.5), Q15, R10, k)
        assert m.solve([9.0, 0.0]).ok is ok


def test_first_solve_returns_solution_when_feasible(leaders):
    """Inside Θ_N, first_solve is solve."""
    sol = leaders["literal"].first_solve([5.0, -5.0])
    assert sol.ok


def test_first_solve_blames_collision_slots():
    """Feasible horizon but contradictory slots: the message says the slots are the cause."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, N, collision_slots=1
    )
    G = np.zeros((1, N, 2))
    G[0, N - 1] = [-1.0, 0.0]
    with pytest.raises(InfeasibleError, match="collision slots"):
        m.first_solve([1.0, 0.0], collision=(G, [-0.8]))  # e_x[N] >= 0.8 contradicts Ω


@pytest.mark.parametrize("path", ["auto", "cvxpy"])
def test_infeasible_mid_run_is_a_status(leaders, path):
    """solve() never raises on infeasibility: status 'infeasible', no arrays, V = NaN."""
    sol = leaders["set"].solve([9.0, 0.0], path=path)
    assert sol.status == "infeasible" and not sol.ok
    assert sol.U is None and sol.E is None and sol.u0 is None and np.isnan(sol.V)
    assert sol.solver_status in ("PrimalInfeasible", "infeasible")
    assert leaders["set"].solve([1.0, 0.0], path=path).ok  # and the next solve is fine


def test_min_horizon_unreachable():
    """A start no horizon up to K reaches raises, naming K."""
    with pytest.raises(InfeasibleError, match="K = 20"):
        min_horizon(integrator(), Polytope.cube(2, 0.5), [30.0, 0.0], K=20)


# ------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"Q": np.eye(3)}, r"Q: expected shape \(2, 2\)"),
        ({"Q": [[1.0, 0.5], [0.0, 1.0]]}, "Q: expected a symmetric"),
        ({"Q": np.diag([1.0, -1.0])}, "Q: expected a positive semidefinite"),
        ({"R": np.diag([1.0, 0.0])}, "R: expected a positive definite"),
        ({"R": np.eye(1)}, r"R: expected shape \(2, 2\)"),
        ({"R": [[1.0, np.nan], [np.nan, 1.0]]}, "R: expected finite"),
        ({"N": 0}, "N: expected a positive integer, got 0"),
        ({"N": 2.5}, "N: expected an integer, got 2.5"),
        ({"N": True}, "N: expected an integer, got True"),
        ({"cost": "paper"}, "cost: expected 'literal' or 'set'"),
        ({"collision_slots": -1}, "collision_slots: expected an integer"),
        ({"Omega": Polytope.cube(3, 0.5)}, r"Omega: expected a polytope in R\^2"),
        ({"Phi": Polytope.cube(1, 0.5)}, r"Phi: expected a polytope in R\^2"),
        ({"solver_tol": 0.0}, "solver_tol"),
    ],
)
def test_bad_arguments_are_refused(kwargs, match):
    """Every ill-formed argument raises DimensionError (a scalar out of range: ParameterError)
    naming it."""
    args = {
        "system": integrator(),
        "Omega": Polytope.cube(2, 0.5),
        "Phi": Polytope.cube(2, 2.5),
        "Q": np.eye(2),
        "R": np.eye(2),
        "N": 5,
    }
    args.update(kwargs)
    opts = {k: args.pop(k) for k in ("cost", "collision_slots", "solver_tol") if k in args}
    with pytest.raises((DimensionError, ParameterError), match=match):
        FiniteTimeMPC(
            args["system"], args["Omega"], args["Phi"], args["Q"], args["R"], args["N"], **opts
        )


def test_empty_and_foreign_sets_are_refused():
    """An empty Ω is an EmptySetError; a system without A, B, U, E a DimensionError."""
    empty = Polytope.cube(2, 1.0) & Polytope.cube(2, 0.5, center=[5.0, 5.0])
    with pytest.raises(EmptySetError, match="Omega"):
        FiniteTimeMPC(integrator(), empty, Polytope.cube(2, 2.5), np.eye(2), np.eye(2), 5)
    with pytest.raises(DimensionError, match="system"):
        FiniteTimeMPC(
            object(), Polytope.cube(2, 0.5), Polytope.cube(2, 2.5), np.eye(2), np.eye(2), 5
        )


def test_solve_rejects_bad_arguments(leaders):
    """e0 and u_prev of the wrong length, and an unknown path, are refused."""
    with pytest.raises(DimensionError, match="e0: expected length 2"):
        leaders["set"].solve([1.0, 2.0, 3.0])
    with pytest.raises(DimensionError, match="u_prev: expected length 2"):
        leaders["literal"].solve([1.0, 2.0], u_prev=[1.0])
    with pytest.raises(DimensionError, match="u_prev"):
        leaders["set"].solve([1.0, 2.0], u_prev=[1.0])
    with pytest.raises(DimensionError, match="path"):
        leaders["set"].solve([1.0, 2.0], path="osqp")


def test_solution_is_frozen(leaders):
    """MPCSolution is a frozen value."""
    sol = leaders["set"].solve([1.0, 1.0])
    with pytest.raises(AttributeError):
        sol.status = "x"


def test_module_doctests():
    """The module's examples (the paper's leader) run."""
    res = doctest.testmod(mpc_module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 5 and res.failed == 0


def test_problem_solve_is_the_reference():
    """problem.solve with Clarabel on the built problem gives the cvxpy-path solution."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, N, cost="literal"
    )
    sol = m.solve([2.0, -1.0], u_prev=[1.0, 1.0], path="cvxpy")
    assert m.problem.status == cp.OPTIMAL
    np.testing.assert_allclose(sol.U.ravel(), m._x.value[m._slices["U"]])


def test_cost_of_matches_solution_and_refuses_missing_points(leaders, small_phi):
    """cost_of(plan) is the reported V; a reading's missing points are refused by name."""
    lit, st_ = leaders["literal"], small_phi["set"]
    a = lit.solve([2.0, 1.0], u_prev=[0.5, 0.5])
    assert lit.cost_of(a.U, a.E, e_kd=a.e_kd, u_kd=a.u_kd) == pytest.approx(a.V, rel=1e-12)
    b = st_.solve([1.0, -1.0])
    assert st_.cost_of(b.U, b.E, Y=b.Y, Vp=b.Vp) == pytest.approx(b.V, rel=1e-12)
    with pytest.raises(DimensionError, match="e_kd, u_kd"):
        lit.cost_of(a.U, a.E)
    with pytest.raises(DimensionError, match="Y, Vp"):
        st_.cost_of(b.U, b.E)
    with pytest.raises(DimensionError, match=r"U: expected shape \(10, 2\)"):
        st_.cost_of(b.U[:3], b.E, Y=b.Y, Vp=b.Vp)


def test_step_slots_agree_across_paths_and_keep_no_state():
    """Per-step slots (the safe scheme's rows): the fast path agrees with problem.solve,
    each row holds on the plan, and a solve without rows is the free plan again."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, N, step_slots=2
    )
    e0 = np.array([3.0, 0.0])
    free = m.solve(e0)
    rows = (
        np.array([3, 3, 5]),
        np.array([[-1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]]),
        np.array([-2.2, 0.1, -1.5]),
    )
    a = m.solve(e0, step_rows=rows)
    b = m.solve(e0, step_rows=rows, path="cvxpy")
    assert a.ok and b.ok and np.abs(a.u0 - b.u0).max() <= 1e-6
    for st_, g, c in zip(*rows):
        assert g @ a.E[st_] <= c + FEAS
    assert a.E[3, 0] >= 2.2 - FEAS and free.E[3, 0] < 2.2 - 0.1
    np.testing.assert_allclose(m.solve(e0).U, free.U, atol=1e-9)


def test_step_slots_refuse_overfull_and_bad_rows():
    """More than K rows on one step, steps outside 1..N, or rows without per-step slots."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, 4, step_slots=1
    )
    two = (np.array([2, 2]), np.ones((2, 2)), np.ones(2))
    assert not m.fits(two[0]) and m.fits([1, 2, 3, 4])
    with pytest.raises(DimensionError, match="more than K = 1 rows on one step"):
        m.solve([1.0, 0.0], step_rows=two)
    with pytest.raises(DimensionError, match="1 <= step <= N = 4"):
        m.solve([1.0, 0.0], step_rows=(np.array([5]), np.ones((1, 2)), np.ones(1)))
    plain = FiniteTimeMPC(integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, 4)
    with pytest.raises(DimensionError, match="no per-step slots"):
        plain.solve([1.0, 0.0], step_rows=(np.array([1]), np.ones((1, 2)), np.ones(1)))


def test_relaxed_terminal_set():
    """terminal=E drops e[N] ∈ Ω: a start outside Θ_N is then feasible, and the plan still
    moves toward Ω (the cost)."""
    sys_ = integrator()
    m = FiniteTimeMPC(
        sys_, Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, 4, terminal=sys_.E
    )
    strict = FiniteTimeMPC(sys_, Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, 4)
    assert not strict.solve([9.0, 0.0]).ok
    sol = m.solve([9.0, 0.0])
    assert sol.ok and sol.E[-1, 0] < 9.0 - 1.0


def test_fast_path_probes_slot_rows_together(monkeypatch):
    """Slot rows are probed all at once (width + 2 compilations per slot family), not one
    compilation per parameter; the fast path is still accepted and agrees with cvxpy."""
    from segsets.mpc import _FastPath

    calls = {"n": 0}
    orig = _FastPath._data

    def counting(mpc):
        calls["n"] += 1
        return orig(mpc)

    monkeypatch.setattr(_FastPath, "_data", staticmethod(counting))
    m = FiniteTimeMPC(
        integrator(),
        Polytope.cube(2, 0.5),
        phi_closed_form(0.5),
        Q15,
        R10,
        N,
        collision_slots=4,
        step_slots=2,
    )
    per_parameter = 4 * (N * 2 + 2) + N * 2 * (2 + 2)
    assert m.path == "fast" and calls["n"] < per_parameter // 4
    G = np.zeros((4, N, 2))
    G[0, 2] = [-1.0, 0.0]
    rows = (np.array([4]), np.array([[0.0, -1.0]]), np.array([0.2]))
    a = m.solve([3.0, 0.0], collision=(G, [-2.2, 1, 1, 1]), step_rows=rows)
    b = m.solve([3.0, 0.0], collision=(G, [-2.2, 1, 1, 1]), step_rows=rows, path="cvxpy")
    assert a.ok and b.ok and np.abs(a.u0 - b.u0).max() <= 1e-6


def test_retry_solver_sees_the_current_slots(monkeypatch):
    """A Clarabel solve that ends neither Solved nor PrimalInfeasible is solved again by a
    second solver (refinement on). Its constraint matrix is pushed only when it is used, so
    the failure is injected (Clarabel does not fail on these QPs): after the slots change,
    the retry must answer for the new slots, as the first solver does."""
    m = FiniteTimeMPC(
        integrator(), Polytope.cube(2, 0.5), phi_closed_form(0.5), Q15, R10, N, step_slots=2
    )
    assert m.path == "fast" and m._fast is not None
    fast = m._fast
    e0 = np.array([3.0, 2.0])
    first = (np.array([3]), np.array([[-1.0, 0.0]]), np.array([-2.2]))
    second = (np.array([5]), np.array([[0.0, -1.0]]), np.array([-0.4]))
    want = {id(r): m.solve(e0, step_rows=r) for r in (first, second)}
    assert want[id(first)].ok and want[id(second)].ok
    other = {id(first): second, id(second): first}
    real = type(fast.solver)  # from here on, its every answer is a failure
    calls = {"retry": 0}

    class Failing:
        def __init__(self, inner):
            self.inner = inner

        def update(self, **kw):
            self.inner.update(**kw)

        def solve(self):
            return SimpleNamespace(status="MaxIterations", x=None, iterations=0)

    retry = fast._retry

    def counted(q, b):
        calls["retry"] += 1
        return retry(q, b)

    monkeypatch.setattr(fast, "solver", Failing(fast.solver))
    monkeypatch.setattr(fast, "_retry", counted)
    assert isinstance(fast.solver.inner, real)
    for rows in (first, second, first):  # the retry solver is created, then reused twice
        got = m.solve(e0, step_rows=rows)
        assert got.ok, got.status
        # the optimal value is unique (the plan need not be: the set cost is flat in places)
        assert got.V == pytest.approx(want[id(rows)].V, rel=1e-6)
        assert got.V != pytest.approx(want[id(other[id(rows)])].V, rel=1e-3)
        for st_, g, c in zip(*rows):
            assert g @ got.E[st_] <= c + FEAS
    assert calls["retry"] == 3 and fast.retry is not None
