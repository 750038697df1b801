r"""A real-time loop a lab can plug in: a :class:`Fleet` of robots, a clock, and a paced runner.

A **fleet** is anything that reads the robots' poses and sends them ``(v, ω)`` commands,
each held until the next: a ROS 2 node (``docs/ros2.md`` shows how one would implement
it), :class:`SimulatedFleet` (exact unicycles in process) or :class:`IRSimFleet` (IR-SIM).
A fleet's robots move on their own in time; both simulated fleets integrate the held
commands up to the clock's *now* whenever they are read or sent to.

:class:`RealtimeLoop` is a :class:`segsets.robots.Plant`: passed as ``plant=`` to
:func:`segsets.sim.simulate`, it makes the closed loop of segsets run against the fleet on
the clock's time, with ticks ``t_k = t_0 + k h``:

1. at ``t_k`` the look-ahead points are read (they are ``x[k]``); segsets then computes
   step ``k`` (relocate, measure, trigger, constrain, solve, predict);
2. at the send time ``t_s = t_k + c_k`` (``c_k`` the computation time) the robot has kept
   driving its previous command. The loop reads the pose *now* and sends the exact
   look-ahead inverse (:func:`segsets.robots.command`) that puts the point at
   ``x[k] + h u[k]`` at ``t_{k+1}``, over the remaining ``t_{k+1} − t_s``. So computation
   time costs speed (the same displacement in less time), never accuracy, while no limit
   binds;
3. a send after ``t_k + deadline`` (default ``deadline = h``) is a **deadline miss**; the
   command then covers a full ``h`` and the next tick moves to ``t_s + h``;
4. it sleeps until ``t_{k+1}`` and reads the poses again.

:meth:`RealtimeLoop.report` gives the computation time of every step, the misses, and the
commands a limit scaled down. Clocks are injected: :class:`WallClock` for real runs,
:class:`FakeClock` for tests (which never assert wall-clock times).

Examples
--------
>>> from segsets.robots import MODELS
>>> clock = FakeClock(costs=[0.05])
>>> m = MODELS["turtlebot3-waffle-pi"]
>>> fleet = SimulatedFleet(np.array([[0.0, 0.0, 0.0]]), clock=clock, model=m)
>>> loop = RealtimeLoop(fleet, m, clock=clock)
>>> loop.reset(look_ahead(fleet.poses(), m.offset), np.eye(2), 0.2 * np.eye(2))
>>> x1 = loop.advance(0, np.array([[0.1, 0.05]]))
>>> bool(np.allclose(x1, [[m.offset + 0.02, 0.01]])), loop.report()["misses"]
(True, [])
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from segsets.errors import ParameterError
from segsets.robots import (
    LIMIT_SLACK,
    RobotModel,
    advance_pose,
    command,
    look_ahead,
    min_body_gap,
    point_model_step,
)
from segsets.tolerance import FLOOR_SLACK, START_TOL

__all__ = [
    "Clock",
    "FakeClock",
    "Fleet",
    "IRSimFleet",
    "RealtimeLoop",
    "SimulatedFleet",
    "WallClock",
]

FloatArray = NDArray[np.float64]


class Clock(Protocol):
    """Seconds on a monotonic clock, and a way to wait."""

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class WallClock:
    """The machine's monotonic clock (``time.monotonic``)."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        dt = t - time.monotonic()
        if dt > 0:
            time.sleep(dt)


class FakeClock:
    """A clock for tests: time moves only by ``sleep_until`` and by scripted costs.

    Parameters
    ----------
    t0 : float
    costs : iterable of float
        ``costs[k]`` is step ``k``'s computation time: :class:`RealtimeLoop` calls
        :meth:`elapse_compute` just before it reads the send time (0 when they run out).
    """

    def __init__(self, t0: float = 0.0, costs: Iterable[float] = ()) -> None:
        self.t = float(t0)
        self._costs = [float(c) for c in costs]
        if any(not math.isfinite(c) or c < 0 for c in self._costs):
            raise ParameterError("costs: expected finite numbers >= 0")

    def now(self) -> float:
        return self.t

    def elapse_compute(self, k: int) -> None:
        """Let step ``k``'s scripted computation time pass."""
        if 0 <= k < len(self._costs):
            self.t += self._costs[k]

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, float(t))


class Fleet(Protocol):
    """Robots to read and command: ``poses() -> (n, 3)`` of ``(x, y, θ)`` of the axle
    centres, ``send(vw)`` with ``(n, 2)`` commands ``(v, ω)``, each held until the next."""

    def poses(self) -> FloatArray: ...

    def send(self, vw: FloatArray) -> None: ...


class SimulatedFleet:
    """Exact unicycles in process, moving on ``clock``'s time (IR-SIM-free reference).

    Parameters
    ----------
    poses : array (n, 3)
    clock : Clock
    model : RobotModel
        Its limits are applied to every command (clipped, as a motor driver would).
    """

    def __init__(self, poses: Any, *, clock: Any, model: RobotModel) -> None:
        self.pose = np.array(poses, dtype=float)
        if self.pose.ndim != 2 or self.pose.shape[1] != 3:
            raise ParameterError(f"poses: expected an (n, 3) array, got {self.pose.shape}")
        self.clock, self.model = clock, model
        self.vw = np.zeros((self.pose.shape[0], 2))
        self._t = float(clock.now())

    def _catch_up(self, t: float) -> None:
        if t > self._t:
            self.pose = advance_pose(self.pose, self.vw, t - self._t)
            self._t = t

    def _time(self) -> float:
        return float(self.clock.now())

    def poses(self) -> FloatArray:
        self._catch_up(self._time())
        return self.pose.copy()

    def send(self, vw: FloatArray) -> None:
        self._catch_up(self._time())
        m = self.model
        V = np.asarray(vw, dtype=float).reshape(-1, 2)
        self.vw = np.column_stack(
            [np.clip(V[:, 0], -m.v_max, m.v_max), np.clip(V[:, 1], -m.omega_max, m.omega_max)]
        )

    def displace(self, i: int, pose: Any) -> None:
        """Put robot ``i`` at ``pose`` (a relocation; a real fleet is pushed by hand)."""
        self._catch_up(self._time())
        self.pose[i] = np.asarray(pose, dtype=float)


class IRSimFleet(SimulatedFleet):
    """IR-SIM robots moving on ``clock``'s time (whole IR-SIM steps of ``dt``).

    Parameters
    ----------
    poses : array (n, 3)
    clock : Clock
    model : RobotModel
    dt : float
        IR-SIM's step (s).
    """

    def __init__(self, poses: Any, *, clock: Any, model: RobotModel, dt: float) -> None:
        from segsets.irsim_plant import IRSimWorld

        super().__init__(poses, clock=clock, model=model)
        self.world = IRSimWorld(model, self.pose, dt=dt)

    def _catch_up(self, t: float) -> None:
        steps = int(math.floor((t - self._t) / self.world.dt + FLOOR_SLACK))
        if steps > 0:
            self.world.step(self.vw, count=steps)
            self._t += steps * self.world.dt
        self.pose = self.world.poses()

    def displace(self, i: int, pose: Any) -> None:
        self._catch_up(self._time())
        P = self.world.poses()
        P[i] = np.asarray(pose, dtype=float)
        self.world.set_poses(P)
        self.pose = self.world.poses()


class RealtimeLoop:
    """A :class:`segsets.robots.Plant` that paces :func:`segsets.sim.simulate` on a clock
    and drives a :class:`Fleet` (see the module docstring for the timing).

    Parameters
    ----------
    fleet : Fleet
    model : RobotModel
    clock : Clock
    deadline : float, optional
        Latest send after a tick (s); default the sampling time ``h``.

    Attributes
    ----------
    compute : list of float
        Computation time of every step (send time minus tick).
    misses : list of int
        Steps whose command was sent after the deadline.
    limited : int
        (step, robot) commands a limit scaled down.
    """

    def __init__(
        self, fleet: Any, model: RobotModel, *, clock: Any, deadline: float | None = None
    ) -> None:
        for name in ("poses", "send"):
            if not callable(getattr(fleet, name, None)):
                raise ParameterError(f"fleet: expected poses() and send(vw), missing {name}()")
        if deadline is not None and not (math.isfinite(deadline) and deadline > 0):
            raise ParameterError(f"deadline: expected a number > 0, got {deadline!r}")
        self.fleet, self.model, self.clock, self.deadline = fleet, model, clock, deadline
        self.h = 0.0
        self.compute: list[float] = []
        self.misses: list[int] = []
        self.limited = 0
        self.poses: list[FloatArray] = []
        self.relocations: list[tuple[int, int, float]] = []
        self._tick = 0.0
        self._x = np.zeros((0, 2))
        self._contacts: set[tuple[int, int, int]] = set()

    def reset(self, x0: FloatArray, A: FloatArray, B: FloatArray) -> None:
        """Check that the fleet stands at the formation's starts; start the clock; clear logs.

        The fleet is not moved: its robots' look-ahead points must already be at ``x0``.

        Parameters
        ----------
        x0 : ndarray, shape (n, 2)
            The formation's start positions of the look-ahead points (m).
        A, B : ndarray, shapes (2, 2)
            The point model; must be ``A = I, B = hI`` (``h`` becomes the control period, s).

        Raises
        ------
        ParameterError
            Another model, another number of robots, or a look-ahead point farther than
            ``START_TOL`` from its start.
        """
        self.h = point_model_step(A, B)
        P = np.asarray(self.fleet.poses(), dtype=float)
        pts = look_ahead(P, self.model.offset)
        X = np.asarray(x0, dtype=float)
        if pts.shape != X.shape:
            raise ParameterError(f"fleet: {pts.shape[0]} robots, the formation has {X.shape[0]}")
        gap = float(np.abs(pts - X).max())
        if gap > START_TOL:
            raise ParameterError(
                "fleet: the robots' look-ahead points are not at the formation's starts "
                f"(largest difference {gap:.3g} m)"
            )
        self._tick = self.clock.now()
        self._x = X.copy()
        self.compute, self.misses, self.limited, self.relocations = [], [], 0, []
        self.poses = [P]

    def relocate(self, i: int, p: FloatArray) -> None:
        displace = getattr(self.fleet, "displace", None)
        if displace is None:
            raise ParameterError(
                "perturbations: a real fleet cannot be relocated by software (push the robot "
                "instead); run without --perturb"
            )
        P = np.asarray(self.fleet.poses(), dtype=float)
        pose = P[i].copy()
        pose[:2] += np.asarray(p, dtype=float)
        displace(i, pose)
        self._x[i] += np.asarray(p, dtype=float)
        self.relocations.append((len(self.compute), i, 0.0))

    def advance(self, k: int, u: FloatArray) -> FloatArray:
        elapse = getattr(self.clock, "elapse_compute", None)
        if elapse is not None:  # a test clock: the scripted computation time passes
            elapse(k)
        t_send = self.clock.now()
        c = t_send - self._tick
        self.compute.append(c)
        budget = self.h if self.deadline is None else self.deadline
        next_tick = self._tick + self.h
        if c > budget or next_tick - t_send <= 0:
            self.misses.append(k)
            next_tick = t_send + self.h
        target = self._x + self.h * np.asarray(u, dtype=float)
        P = np.asarray(self.fleet.poses(), dtype=float)
        tau = next_tick - t_send
        m = self.model
        vw, scale = command(
            P,
            (target - look_ahead(P, m.offset)) / tau,
            h=tau,
            offset=m.offset,
            v_max=m.v_max,
            omega_max=m.omega_max,
        )
        self.limited += int(np.sum(scale < 1.0 - LIMIT_SLACK))
        world = getattr(self.fleet, "world", None)
        seen = len(world.contacts) if world is not None else 0
        self.fleet.send(vw)
        self.clock.sleep_until(next_tick)
        self._tick = next_tick
        P = np.asarray(self.fleet.poses(), dtype=float)
        if world is not None:
            self._contacts |= {(k, i, j) for _, i, j in world.contacts[seen:]}
        self.poses.append(P)
        self._x = look_ahead(P, m.offset)
        return self._x.copy()

    def report(self) -> dict[str, Any]:
        """Computation time per step, deadline misses, limited commands."""
        c = np.array(self.compute)
        return {
            "period": self.h,
            "deadline": self.h if self.deadline is None else self.deadline,
            "steps": len(self.compute),
            "compute": c.tolist(),
            "compute_max": float(c.max()) if c.size else 0.0,
            "compute_mean": float(c.mean()) if c.size else 0.0,
            "misses": list(self.misses),
            "limited_commands": self.limited,
        }

    def contact_steps(self) -> list[tuple[int, int, int]]:
        """``(step, i, j)``: IR-SIM contacts of an :class:`IRSimFleet` during each step."""
        return sorted(self._contacts)

    # the same reading interface as KinematicPlant
    def pose_log(self) -> FloatArray:
        return np.array(self.poses)

    def min_body_gap(self) -> float:
        return min_body_gap(self.pose_log(), self.model.radius)
