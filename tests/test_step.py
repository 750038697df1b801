"""The single closed-loop step (segsets.step): simulate and nominal_run share it, so they agree."""

from __future__ import annotations

import numpy as np
import pytest

from segsets.bound import nominal_run
from segsets.formation import parse_formation
from segsets.mpc import FiniteTimeMPC
from segsets.polytope import Polytope
from segsets.sim import formation_sets, simulate
from segsets.step import Memory, robot_step


def _leader(cost: str, N: int = 12):
    return parse_formation(
        {
            "dynamics": {"h": 0.2},
            "constraints": {"u_max": 2.5, "e_max": 20.0},
            "sets": {"lam": 0.65, "rho": 0.1},
            "mpc": {"horizon": N, "cost": cost},
            "formation": {"r": 0.4, "r_min": 0.4},
            "groups": [{"leader": 1, "goal": [0.0, 0.0]}],
            "robots": [
                {"id": 1, "initial_error": [3.3, -1.7], "Q": [[15.0, 4.0], [4.0, 9.0]], "R": 10.0}
            ],
        }
    )


@pytest.mark.parametrize("cost", ["set", "literal"])
def test_simulate_and_nominal_run_agree_step_for_step(cost):
    """On nominal dynamics a one-leader formation's simulate and bound.nominal_run apply the
    same inputs at every step, for both readings of (7). (simulate once never passed the
    literal cost's u_prev = u_e[1|k−1], so it used u_kd = Π_Φ(0) at every step.)"""
    fm = _leader(cost)
    ds = formation_sets(fm)[1]
    rb = fm.robots[0]
    mpc = FiniteTimeMPC(fm.system, ds.Omega, ds.phi, rb.Q, rb.R, fm.horizon, cost=cost)
    run = nominal_run(mpc, rb.e0, omega=ds.Omega, theta1=ds.theta1, extra=3)
    T = len(run.inputs)
    res = simulate(fm, steps=T, collision=False)
    assert T >= 8
    np.testing.assert_allclose(res.u_e[:, 0, :], run.inputs, atol=1e-9)
    np.testing.assert_allclose(res.errors[:, 0, :], run.errors, atol=1e-9)


def test_literal_cost_receives_the_previous_plans_second_input():
    """robot_step feeds the literal cost u_prev = u_e[1|k−1] of what was followed, so the
    desired input u_kd of step k is Π_Φ(u_e[1|k−1]); the set cost gets none."""
    fm = _leader("literal")
    ds = formation_sets(fm)[1]
    rb = fm.robots[0]
    mpc = FiniteTimeMPC(fm.system, ds.Omega, ds.phi, rb.Q, rb.R, fm.horizon, cost="literal")
    s0 = robot_step(mpc, rb.e0, Memory(), k=0, hold_input=np.zeros(2))
    e1 = fm.system.step(rb.e0, s0.u_e)
    s1 = robot_step(mpc, e1, s0.memory, k=1, hold_input=np.zeros(2))
    np.testing.assert_allclose(s0.memory.u_next, s0.solution.U[1])
    np.testing.assert_allclose(s1.solution.u_kd, ds.phi.project_point(s0.solution.U[1]), atol=1e-12)
    np.testing.assert_allclose(s0.solution.u_kd, ds.phi.project_point(np.zeros(2)), atol=1e-12)


def test_fallback_follows_the_tail_then_holds():
    """A failed solve follows the shifted tail of the last plan while one is left, then
    holds still (u_e = hold input); each change of mode is reported once."""
    from types import SimpleNamespace

    U = Polytope.cube(2, 2.5)
    sys_ = SimpleNamespace(A=np.eye(2), B=0.2 * np.eye(2), U=U, E=Polytope.cube(2, 50.0))
    mpc = FiniteTimeMPC(sys_, Polytope.cube(2, 0.5), U, np.eye(2), np.eye(2), 3, collision_slots=1)
    s0 = robot_step(mpc, [1.0, 0.0], Memory(), k=0, hold_input=np.zeros(2))
    G = np.zeros((1, 3, 2))
    G[0, 2] = [-1.0, 0.0]
    bad = (G, [-0.8])  # e_x[3] >= 0.8 contradicts the terminal set
    mem, modes, events = s0.memory, [], []
    for k in range(1, 6):
        out = robot_step(mpc, [0.9, 0.0], mem, k=k, hold_input=np.array([0.1, 0.2]), collision=bad)
        mem = out.memory
        modes.append(out.mode)
        events.append(out.event and out.event[0])
        if out.mode == "tail":
            np.testing.assert_allclose(out.u_e, s0.solution.U[k])
        else:
            np.testing.assert_allclose(out.u_e, [0.1, 0.2])
    assert modes == ["tail", "tail", "hold", "hold", "hold"]
    assert events == ["tail", None, "hold", None, None]
    back = robot_step(mpc, [0.9, 0.0], mem, k=6, hold_input=np.zeros(2))
    assert back.mode == "mpc" and back.event[0] == "resumed"
