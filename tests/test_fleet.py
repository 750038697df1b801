"""segsets.fleet: the paced loop on an injected clock (no wall-clock time is asserted)."""

from __future__ import annotations

import numpy as np
import pytest
from _robot_formations import dense_formation

from segsets.errors import ParameterError
from segsets.fleet import FakeClock, RealtimeLoop, SimulatedFleet, WallClock
from segsets.robots import KinematicPlant, fold_formation, initial_poses, look_ahead, start_targets
from segsets.sim import Perturbation, auto_horizon, simulate

H = 0.2


def _loop(costs, *, deadline=None, n=2):
    fm, f = fold_formation(dense_formation(0))
    m = f.model
    clock = FakeClock(costs=costs)
    x0 = np.array([rb.x0 for rb in fm.robots])
    poses = initial_poses(x0, start_targets(fm), m.offset)
    fleet = SimulatedFleet(poses, clock=clock, model=m)
    return fm, m, clock, fleet, RealtimeLoop(fleet, m, clock=clock, deadline=deadline)


def test_paced_loop_reproduces_the_kinematic_plant_without_latency():
    fm, m, clock, _fleet, loop = _loop([])
    N = auto_horizon(fm).horizon
    T = start_targets(fm)
    a = simulate(fm, steps=10, horizon=N, plant=loop)
    b = simulate(fm, steps=10, horizon=N, plant=KinematicPlant(m, targets=lambda x: T))
    # each step lands exactly on x + h u; the two runs differ only by rounding that the
    # QP solver (accuracy ~1e-7) amplifies, so they agree to 1e-5
    np.testing.assert_allclose(np.diff(a.positions, axis=0), H * a.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-5)
    rep = loop.report()
    assert rep["misses"] == [] and rep["compute"] == [0.0] * 10
    assert clock.t == pytest.approx(10 * H)


def test_computation_time_costs_speed_not_accuracy():
    # 50 ms of computation each step: the command covers the remaining 150 ms and the
    # point still lands on x + h u at the tick
    fm, _m, clock, _fleet, loop = _loop([0.05] * 10)
    N = auto_horizon(fm).horizon
    res = simulate(fm, steps=10, horizon=N, plant=loop)
    step = np.diff(res.positions, axis=0)
    np.testing.assert_allclose(step, H * res.u, rtol=0, atol=1e-9)
    rep = loop.report()
    assert rep["compute"] == pytest.approx([0.05] * 10)
    assert rep["misses"] == []
    assert clock.t == pytest.approx(10 * H)


def test_deadline_misses_are_reported_and_shift_the_ticks():
    costs = [0.0, 0.25, 0.0, 0.12, 0.0]
    fm, _m, clock, _fleet, loop = _loop(costs, deadline=0.1)
    N = auto_horizon(fm).horizon
    res = simulate(fm, steps=5, horizon=N, plant=loop)
    rep = loop.report()
    assert rep["misses"] == [1, 3]  # 0.25 s is past the tick, 0.12 s past the 0.1 s deadline
    assert rep["compute"] == pytest.approx(costs)
    # a miss sends a full step at the send time: 0.2·5 + 0.25 + 0.12 of elapsed time
    assert clock.t == pytest.approx(5 * H + 0.25 + 0.12)
    np.testing.assert_allclose(np.diff(res.positions, axis=0), H * res.u, atol=1e-9)


def test_fleet_must_start_at_the_formation():
    fm, _m, _clock, fleet, loop = _loop([])
    fleet.pose[0, 0] += 0.1
    with pytest.raises(ParameterError, match="not at the formation's starts"):
        simulate(fm, steps=2, horizon=auto_horizon(fm).horizon, plant=loop)


def test_relocation_of_a_simulated_fleet_and_refusal_for_a_real_one():
    fm, m, clock, fleet, loop = _loop([])
    N = auto_horizon(fm).horizon
    res = simulate(
        fm, steps=4, horizon=N, plant=loop, perturbations=(Perturbation(2, 3, (0.1, 0.0)),)
    )
    np.testing.assert_allclose(look_ahead(fleet.poses(), m.offset), res.positions[-1], atol=1e-9)

    class Real:
        def __init__(self, inner):
            self.inner = inner

        def poses(self):
            return self.inner.poses()

        def send(self, vw):
            self.inner.send(vw)

    fm, m, clock, fleet, _ = _loop([])
    loop = RealtimeLoop(Real(fleet), m, clock=clock)
    with pytest.raises(ParameterError, match="cannot be relocated"):
        simulate(
            fm, steps=4, horizon=N, plant=loop, perturbations=(Perturbation(2, 3, (0.1, 0.0)),)
        )


def test_bad_fleet_and_clock_arguments():
    _fm, m, clock, fleet, _unused = _loop([])
    with pytest.raises(ParameterError, match="poses"):
        RealtimeLoop(object(), m, clock=clock)
    with pytest.raises(ParameterError, match="deadline"):
        RealtimeLoop(fleet, m, clock=clock, deadline=0.0)
    with pytest.raises(ParameterError, match="costs"):
        FakeClock(costs=[-1.0])


def test_wall_clock_is_monotonic_and_sleeps_forward():
    c = WallClock()
    t = c.now()
    c.sleep_until(t - 1.0)  # in the past: returns at once
    assert c.now() >= t
