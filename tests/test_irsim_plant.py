"""IR-SIM as the world (segsets.irsim_plant): agreement with the exact model, contacts."""

from __future__ import annotations

import numpy as np
import pytest

# ir-sim is a dev dependency: these tests fail (IRSimMissingError), not skip, without it;
# the adapter imports it lazily, keeping matplotlib's backend (segsets.plot.backend_kept)
from _robot_formations import dense_formation

from segsets.errors import ParameterError
from segsets.fleet import FakeClock, IRSimFleet, RealtimeLoop
from segsets.irsim_plant import IRSimPlant, IRSimWorld, euler_bound
from segsets.robots import (
    MODELS,
    KinematicPlant,
    advance_pose,
    fold_formation,
    initial_poses,
    speed_budget,
    start_targets,
)
from segsets.sim import auto_horizon, simulate

WAFFLE = MODELS["turtlebot3-waffle-pi"]


def test_same_commands_agree_within_the_euler_bound():
    """Open loop, the same (v, ω): IR-SIM's Euler sub-steps and the exact arcs differ by at
    most K·v_max·ω_max·h·dt/2 after K steps (segsets.irsim_plant docstring)."""
    h, M, K = 0.2, 20, 25
    rng = np.random.default_rng(0)
    P = np.array([[0.0, 0.0, 0.3], [1.5, 0.0, -2.0], [0.0, 1.5, 1.0]])
    world = IRSimWorld(WAFFLE, P, dt=h / M)
    exact = P.copy()
    for _ in range(K):
        vw = np.column_stack(
            [rng.uniform(-WAFFLE.v_max, WAFFLE.v_max, 3), rng.uniform(-1.8, 1.8, 3)]
        )
        world.step(vw, count=M)
        exact = advance_pose(exact, vw, h)
    got = world.poses()
    gap = float(np.linalg.norm(got[:, :2] - exact[:, :2], axis=1).max())
    assert gap <= K * euler_bound(WAFFLE, h, h / M)
    dth = np.angle(np.exp(1j * (got[:, 2] - exact[:, 2])))
    np.testing.assert_allclose(dth, 0.0, atol=1e-9)


def test_closed_loop_irsim_tracks_the_kinematic_plant():
    """Closed loop, no limit binding: IR-SIM's look-ahead points stay within the open-loop
    bound of the exact plant's (stated tolerance: steps · e_Euler). On the first draw of
    seed 1, a formation on which the two closed loops make the same decisions."""
    fm, f = fold_formation(dense_formation(1, targets_apart=False))
    N = auto_horizon(fm).horizon
    T = start_targets(fm)
    steps = 12
    kin = KinematicPlant(f.model, targets=lambda x: T)
    a = simulate(fm, steps=steps, horizon=N, plant=kin)
    ir = IRSimPlant(f.model, targets=lambda x: T)
    b = simulate(fm, steps=steps, horizon=N, plant=ir)
    assert kin.limited == 0 and ir.limited == 0
    tol = steps * euler_bound(f.model, fm.h, fm.h / ir.substeps)
    assert float(np.abs(a.positions - b.positions).max()) <= tol


@pytest.mark.parametrize("seed", [0, 2])
def test_safe_scheme_irsim_records_no_contact_on_dense_formations(seed):
    fm, f = fold_formation(dense_formation(seed))
    T = start_targets(fm)
    ir = IRSimPlant(f.model, targets=lambda x: T)
    simulate(fm, steps=20, horizon=auto_horizon(fm).horizon, avoidance="safe", plant=ir)
    assert ir.limited == 0
    assert ir.contact_steps() == []


def test_irsim_detects_contact_when_bodies_overlap():
    """The contact counter can fail: two bodies driven into each other are flagged."""
    P = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, np.pi]])
    world = IRSimWorld(WAFFLE, P, dt=0.01)
    world.step(np.array([[0.26, 0.0], [0.26, 0.0]]), count=100)
    assert world.contacts and {(i, j) for _, i, j in world.contacts} == {(0, 1)}


def test_safe_scheme_on_the_experiment_scenario_starts_without_contact():
    """The Waffle Pi experiment (N = 131) is long (about 377 steps of a few seconds each); the
    test runs its first steps under the safe scheme only, where the robots leave their starts.
    The full run, with 0 IR-SIM contacts, is the README's command (a measurement, not a test)."""
    from segsets.formation import load_formation

    fm, f = fold_formation(load_formation("scenarios/paper_experiment.toml"), model=WAFFLE)
    T = start_targets(fm)
    ir = IRSimPlant(f.model, targets=lambda x: T)
    simulate(fm, steps=3, horizon=auto_horizon(fm).horizon, avoidance="safe", plant=ir)
    assert ir.contact_steps() == [] and ir.limited == 0


def test_irsim_fleet_in_the_paced_loop():
    fm, f = fold_formation(dense_formation(0))
    m = f.model
    clock = FakeClock(costs=[0.02] * 6)
    x0 = np.array([rb.x0 for rb in fm.robots])
    fleet = IRSimFleet(
        initial_poses(x0, start_targets(fm), m.offset), clock=clock, model=m, dt=0.01
    )
    loop = RealtimeLoop(fleet, m, clock=clock)
    res = simulate(fm, steps=6, horizon=auto_horizon(fm).horizon, plant=loop)
    rep = loop.report()
    assert rep["misses"] == [] and rep["compute"] == pytest.approx([0.02] * 6)
    # IR-SIM's Euler steps and the 20 ms latency: within the per-step Euler bound of x + h u
    err = np.abs(np.diff(res.positions, axis=0) - fm.h * res.u).max()
    assert err <= euler_bound(m, fm.h, 0.01) + 1e-9
    assert fleet.world.contacts == []


def test_substeps_checked():
    with pytest.raises(ParameterError, match="substeps"):
        IRSimPlant(WAFFLE, substeps=0)
    assert speed_budget(WAFFLE, 0.2) > 0
