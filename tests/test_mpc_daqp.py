"""The DAQP backend of segsets.mpc (``solver="daqp"``) against Clarabel, and around it.

Agreement is asserted on the applied input where it is unique:

* the literal cost is strictly convex in ``U`` (R ≻ 0), so its minimiser is unique
  everywhere, with or without collision slots;
* the set cost on the paper's integrator (Q = qI, box sets) separates by coordinate, and
  a coordinate of ``e0`` more than one full step (h·u_max = 0.5) outside Ω = box 0.5 must
  move at full speed at step 0 (any other ``u0_i`` leaves ``e[1|k]`` strictly farther from
  Ω, and the rest of the plan can be matched); so on starts with both ``|e0_i| >= 1.05``
  the applied input is unique.

Elsewhere the set cost's minimiser is a face, and the two solvers may return different
points of it (the same optimal value): that is asserted too, as what it is.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import segsets.mpc as mpc_module
from segsets import Polytope
from segsets.errors import DimensionError, ParameterError
from segsets.formation import FormationError, parse_formation
from segsets.mpc import FiniteTimeMPC
from segsets.step import Memory, robot_step, shifted

H, U_MAX, N = 0.2, 2.5, 10
Q15, R10 = 15.0 * np.eye(2), 10.0 * np.eye(2)
AGREE = 1e-6  # the agreement in the applied input


def integrator() -> SimpleNamespace:
    return SimpleNamespace(
        A=np.eye(2), B=H * np.eye(2), U=Polytope.cube(2, U_MAX), E=Polytope.cube(2, 50.0)
    )


def pair(cost: str, **kw) -> tuple[FiniteTimeMPC, FiniteTimeMPC]:
    sys_ = integrator()
    Om = Polytope.cube(2, 0.5)
    mk = lambda s: FiniteTimeMPC(sys_, Om, sys_.U, Q15, R10, N, cost=cost, solver=s, **kw)  # noqa: E731
    return mk("clarabel"), mk("daqp")


def starts(rng: np.random.Generator, k: int, *, unique_set: bool) -> np.ndarray:
    """Starts in Θ_10 = box 5.5; with ``unique_set`` both coordinates 1.05 <= |e_i| <= 5.4."""
    if not unique_set:
        return rng.uniform(-5.4, 5.4, size=(k, 2))
    mag = rng.uniform(1.05, 5.4, size=(k, 2))
    return mag * rng.choice([-1.0, 1.0], size=(k, 2))


def test_daqp_builds_and_is_the_backend():
    ref, dq = pair("set")
    assert dq.backend == "daqp" and dq.daqp_note == ""
    assert ref.backend == "clarabel"
    assert dq.solve([3.0, 2.0]).path == "daqp"


@pytest.mark.parametrize("cost", ["set", "literal"])
def test_applied_input_agrees_where_unique(cost):
    ref, dq = pair(cost)
    rng = np.random.default_rng(7)
    E0 = starts(rng, 60, unique_set=cost == "set")
    UP = rng.uniform(-U_MAX, U_MAX, size=(60, 2))
    for e0, up in zip(E0, UP):
        a = ref.solve(e0, u_prev=up if cost == "literal" else None)
        b = dq.solve(e0, u_prev=up if cost == "literal" else None)
        assert a.status == b.status == "optimal"
        assert b.path == "daqp"
        assert np.abs(a.u0 - b.u0).max() <= AGREE, (e0, a.u0, b.u0)
        assert abs(a.V - b.V) <= AGREE * max(1.0, abs(a.V))
        # the plan DAQP returns meets (8): inputs in U, e[N] in Ω
        assert np.abs(b.U).max() <= U_MAX + 1e-8
        assert np.abs(b.E[-1]).max() <= 0.5 + 1e-8


def test_set_cost_face_same_value_maybe_other_point():
    """Near Ω the set cost's minimiser is not unique: same value, a point of the same face."""
    ref, dq = pair("set")
    rng = np.random.default_rng(3)
    for e0 in rng.uniform(-0.9, 0.9, size=(40, 2)):
        a, b = ref.solve(e0), dq.solve(e0)
        assert a.ok and b.ok
        assert abs(a.V - b.V) <= AGREE * max(1.0, abs(a.V))
        assert np.abs(b.U).max() <= U_MAX + 1e-8 and np.abs(b.E[-1]).max() <= 0.5 + 1e-8


def test_agrees_with_collision_slots():
    """Literal cost (unique) with active general slots and per-step rows."""
    sys_ = integrator()
    Om = Polytope.cube(2, 0.5)
    mk = lambda s: FiniteTimeMPC(  # noqa: E731
        sys_, Om, sys_.U, Q15, R10, N, cost="literal", solver=s, collision_slots=3, step_slots=2
    )
    ref, dq = mk("clarabel"), mk("daqp")
    rng = np.random.default_rng(11)
    used = 0
    for e0 in starts(rng, 40, unique_set=False):
        G = np.zeros((3, N, 2))
        c = np.ones(3)
        G[0, 2] = [1.0, 0.0]
        c[0] = e0[0] - 0.6 + rng.uniform(0.0, 1.0)  # often binding
        G[1, 4] = [0.0, -1.0]
        c[1] = -e0[1] + 0.4 + rng.uniform(0.0, 1.0)
        rows = ([3, 5], [[0.6, 0.8], [-0.8, 0.6]], [e0 @ [0.6, 0.8], 2.0])
        a = ref.solve(e0, collision=(G, c), step_rows=rows)
        b = dq.solve(e0, collision=(G, c), step_rows=rows)
        assert a.status == b.status
        if not a.ok:
            assert b.path in ("fast", "cvxpy")  # Clarabel decided the infeasible ones
            continue
        used += 1
        assert np.abs(a.u0 - b.u0).max() <= AGREE
    assert used >= 20  # the premise: most draws are feasible and compared


def test_infeasible_status_is_clarabels():
    ref, dq = pair("set")
    a, b = ref.solve([9.0, 0.0]), dq.solve([9.0, 0.0])
    assert a.status == b.status == "infeasible"
    assert b.path == "fast"  # DAQP gave up, Clarabel's verdict is reported


def test_daqp_failure_falls_back_to_clarabel(monkeypatch):
    """An injected DAQP failure (iteration limit) is re-solved by Clarabel."""
    ref, dq = pair("literal")
    monkeypatch.setattr(dq._daqp, "solve", lambda *a, **k: (-4, None, 7))
    a, b = ref.solve([3.0, -2.0]), dq.solve([3.0, -2.0])
    assert b.path == "fast" and b.ok
    assert np.abs(a.u0 - b.u0).max() <= AGREE


def test_stateless_order_does_not_matter():
    """One DAQP controller shared by robots: an answer depends on its arguments only.

    The draws include starts near Ω, where the set cost's minimiser is a face and DAQP's
    proximal iterations once picked its point from the previous solve's iterate."""
    for cost in ("set", "literal"):
        _, dq = pair(cost)
        rng = np.random.default_rng(5)
        E0 = rng.uniform(-5.4, 5.4, size=(12, 2))
        first = [dq.solve(e).U.copy() for e in E0]
        again = [dq.solve(e).U.copy() for e in E0[::-1]][::-1]
        assert all(np.array_equal(x, y) for x, y in zip(first, again)), cost


def test_warm_start_same_answer_and_checked():
    ref, dq = pair("literal")
    e = np.array([4.0, -3.0])
    s0 = robot_step(dq, e, Memory(), k=0, hold_input=np.zeros(2), first=True)
    e1 = e + H * s0.u_e
    warm = shifted(s0.memory, 1, N)
    assert warm is not None and np.array_equal(warm[:-1], s0.memory.plan[1:])
    a = dq.solve(e1, warm_start=warm)
    b = ref.solve(e1)
    assert np.abs(a.u0 - b.u0).max() <= AGREE
    with pytest.raises(DimensionError, match="warm_start"):
        dq.solve(e1, warm_start=np.zeros((N - 1, 2)))
    assert shifted(s0.memory, N, N) is None and shifted(Memory(), 1, N) is None


def test_unknown_solver_refused():
    sys_ = integrator()
    with pytest.raises(ParameterError, match="solver: expected one of"):
        FiniteTimeMPC(sys_, Polytope.cube(2, 0.5), sys_.U, Q15, R10, N, solver="osqp")


def _formation(**mpc):
    return {
        "dynamics": {"h": 0.2},
        "constraints": {"u_max": 2.5, "e_max": 20.0},
        "sets": {"lam": 0.65, "rho": 0.1},
        "mpc": {"horizon": 8, **mpc},
        "formation": {"r": 0.4, "r_min": 0.4},
        "groups": [{"leader": 1, "goal": [0.0, 0.0]}],
        "robots": [{"id": 1, "position": [2.0, 1.0], "Q": 15.0, "R": 10.0}],
    }


def test_formation_solver_key():
    assert parse_formation(_formation()).solver == "clarabel"
    assert parse_formation(_formation(solver="daqp")).solver == "daqp"
    with pytest.raises(FormationError, match=r"mpc\.solver: expected one of") as ei:
        parse_formation(_formation(solver="gurobi"))
    assert "\n" not in str(ei.value)


def test_simulate_with_daqp_uses_it():
    from segsets import sim
    from segsets.sim import simulate

    fm = parse_formation(_formation(solver="daqp"))
    sim._CONTROLLERS.clear()
    res = simulate(fm, steps=15)
    assert bool(res.in_omega(-1).all())
    built = list(sim._CONTROLLERS.values())
    assert built and all(c.backend == "daqp" for c in built)


# ------------------------------------------------------------ certification


class _DaqpMPC(FiniteTimeMPC):
    """FiniteTimeMPC with DAQP forced, for code that builds its own controllers."""

    built = 0

    def __init__(self, *a, **k):
        k["solver"] = "daqp"
        super().__init__(*a, **k)
        assert self.backend == "daqp", self.daqp_note
        type(self).built += 1


def _leader_cert():
    from segsets.bound import certify
    from segsets.sets import LinearSystem, desired_sets

    system = LinearSystem.integrator(0.2, 2.5, 50.0)
    ds = desired_sets(system, np.zeros(2), 0.1, 0.65)
    return certify(system, ds, Q15, R10, 10, np.array([3.0, -2.0]))


def test_certification_unaffected_by_the_solver(monkeypatch):
    """certify's witnesses re-check exactly whichever solver produced them."""
    ref = _leader_cert()
    monkeypatch.setattr(mpc_module, "FiniteTimeMPC", _DaqpMPC)
    _DaqpMPC.built = 0
    got = _leader_cert()
    assert _DaqpMPC.built >= 1  # certify really solved with DAQP
    assert ref.certified and got.certified
    assert got.checks["witness_plan_exact"]
    for name in ("theorem1_corrected", "ladder"):
        assert got.tau_bounds[name]["certified"] == ref.tau_bounds[name]["certified"]
    assert abs(float(got.V0_upper) - float(ref.V0_upper)) <= 1e-6 * max(1.0, float(ref.V0))


def test_wrong_witness_from_daqp_is_not_certified(monkeypatch):
    """A DAQP 'solution' outside U is caught by the exact re-check, not trusted."""
    real = mpc_module._DaqpPath.solve

    def bad(self, mpc, e0, ekd, ukd, warm):
        flag, x, it = real(self, mpc, e0, ekd, ukd, warm)
        if x is not None:
            x = x.copy()
            x[self.su] = 1.01 * U_MAX  # every input outside U
        return flag, x, it

    monkeypatch.setattr(mpc_module, "FiniteTimeMPC", _DaqpMPC)
    monkeypatch.setattr(mpc_module._DaqpPath, "solve", bad)
    monkeypatch.setattr(mpc_module._DaqpPath, "_check", lambda self, mpc: "")
    got = _leader_cert()
    assert not got.checks["witness_plan_exact"]
    assert not got.certified


def test_auto_picks_by_size():
    """``auto``: DAQP on the small QP, Clarabel past DAQP_AUTO_MAX_VARS variables."""
    sys_ = integrator()
    Om = Polytope.cube(2, 0.5)
    small = FiniteTimeMPC(sys_, Om, sys_.U, Q15, R10, N, solver="auto")
    assert small.backend == "daqp"
    big_N = mpc_module.DAQP_AUTO_MAX_VARS // 4 + 1  # set cost: 4 variables per step here
    big = FiniteTimeMPC(sys_, Om, sys_.U, Q15, R10, big_N, solver="auto")
    assert big.backend == "clarabel" and "auto: Clarabel" in big.daqp_note
    forced = FiniteTimeMPC(sys_, Om, sys_.U, Q15, R10, big_N, solver="daqp")
    assert forced.backend == "daqp"


def test_singular_q_stays_on_clarabel():
    """Q ⪰ 0 singular: the set cost is flat in Y too, no tie-break on U fixes that."""
    sys_ = integrator()
    mpc = FiniteTimeMPC(
        sys_, Polytope.cube(2, 0.5), sys_.U, np.diag([15.0, 0.0]), R10, N, solver="daqp"
    )
    assert mpc.backend == "clarabel" and "Q singular" in mpc.daqp_note
    assert mpc.solve([3.0, 2.0]).path == "fast"
