r"""Closed loop of a whole formation: every robot runs its finite-time MPC at every step.

One :class:`~segsets.mpc.FiniteTimeMPC` per robot is built once (with ``S`` collision slots
as parameters) and re-solved at every step; :func:`simulate` returns a :class:`SimResult`
holding the complete log.

Models and coordinates
----------------------
State in positions, control in error coordinates (eq. (1)). Robot ``i`` has position
``x_i`` and applies the velocity ``u_i``; the position model is ``x⁺ = A x + B u`` (the
paper: ``A = I``, ``B = hI``, i.e. ``x⁺ = x + h u``).

* A **leader** tracks its goal: ``x_d = x_s`` (constant) and ``u_d`` the input that keeps
  ``x_s`` still (``(I − A) x_s = B u_d``; ``u_d = 0`` for ``A = I``).
* A **follower** tracks its leader: ``x_d = x_L`` (the leader's position) and ``u_d = u_L``
  (the leader's *applied* velocity).

With ``e = x_d − x`` and ``u_e = u_d − u`` the error obeys ``e[k+1] = A e[k] + B u_e[k]``
**exactly**, for leaders and followers alike, whatever the leader does. The MPC decides
``u_e``; the robot applies ``u = u_d − u_e``. (``U`` bounds ``u_e``, as in the paper, not
``u``: a follower's velocity ``u_L − u_e`` may reach twice ``u_max``.)

Timing within step ``k`` (decided here)
---------------------------------------
1. **Relocations** scheduled for step ``k`` move positions (``x ← x + p``); the log's
   ``positions[k]`` is the position *after* them. Remark 3 is then checked on the new
   error of every robot whose error changed (the perturbed robot, and the followers of a
   perturbed leader): ``min_steps(e) <= N``, i.e. still in Θ_N(Ω_e, U).
2. **Measurement**: ``x̄ = x + ν``, ``ν ~ N(0, σ² I)`` drawn from ``rng`` (positions are
   measured; a follower's measured error ``x̄_L − x̄_f`` carries both noises; a leader's
   ``x_s − x̄``).
3. **Trigger** (the AMS hook): from ``k >= 1``, the deviations
   ``δ̄_i[k] = ‖ē_i[k] − e_i[1|k−1]‖`` of all robots go to ``trigger.update``, which
   returns, per robot, ``True`` = feed the MPC the measured ``ē_i[k]``, ``False`` = feed
   the prediction ``e_i[1|k−1]``. At ``k = 0`` there is no prediction: every robot is fed
   its measurement and the trigger is not called. The default trigger,
   :class:`segsets.ams.AlwaysMeasured`, always feeds the measurement.
   ``e_i[1|k−1]`` is the first predicted error of whatever robot ``i`` applied at
   ``k − 1`` (its MPC plan, or its fallback, see below).
4. **Collision slots** (Sec. III-C, :mod:`segsets.collision`): :func:`~segsets.collision.
   detect` on the positions predicted at ``k − 1`` (robot i's first predicted conflict
   step k_c,i, every neighbour closer than r_min there; ``detection="pair"`` takes each
   pair's own first conflict step instead); every detected neighbour gives one half-space
   on ``e_i[k_c|k]`` (the module's corrected sign; the neighbour frozen at its position
   predicted for time k−1+k_c; ``timing="derived"`` puts it on ``e_i[k_c−1|k]``, the
   same time as the neighbour, the paper's derivation before its "one step after"
   choice), the ``S`` nearest kept; none when nothing is predicted (nor at ``k = 0``).
   For a follower the half-space uses its desired position at the constrained time, the
   leader's position predicted at this step. Every half-space is logged
   (:class:`CollisionRecord`). What this scheme does and does not guarantee in closed
   loop is established in ``verification/test_closed_loop_collisions.py``: each plan
   keeps its half-spaces, but pairs can still come closer than r_min.
5. **Leaders solve first, then followers**. A follower's error dynamics do not depend
   on its leader's input, so its *optimisation* needs nothing from the leader except,
   when collision constraints are active, its desired trajectory ``x_d[j|k]`` — the
   leader's predicted positions, which the leaders' solves of this very step provide.
   The follower's *applied* velocity is ``u_f = u_L[k] − u_e,f[k]`` with ``u_L[k]`` the
   leader's **applied** input of the same step (not its plan): that is what makes the
   follower's error obey (1) exactly, even when the leader falls back on a tail or holds
   still. (This needs the leader's command at zero latency — a central computer, as in
   the paper's experiment.)
6. **Prediction for the next step**: positions ``x_i[j|k] = x_d,i[j|k] − e_i[j|k]``, with
   ``x_d[j|k] = x_s`` for a leader and the leader's predicted positions for a follower.
7. **Move**: ``x[k+1] = A x[k] + B u[k]``.

Solve failures (never a crash)
------------------------------
A solve without a solution at ``k >= 1`` (e.g. collision slots that contradict the
terminal set) makes the robot follow the **shifted tail** of its last feasible plan
(from step ``k0``: ``u_e = U_{k0}[k − k0]``) while ``k − k0 < N``; the event is logged
(``mode = "tail"``). With no tail left the robot **holds still**: ``u = 0``, i.e.
``u_e = u_d``, logged as ``mode = "hold"`` and listed in :attr:`SimResult.held`. The
robot keeps solving at every step and resumes when a solve succeeds. The *first* solve
(``k = 0``) is different: it checks Theorem 1's hypothesis ``e[0] ∈ Θ_N`` and raises
:class:`~segsets.errors.InfeasibleError` naming the smallest feasible horizon
(:meth:`~segsets.mpc.FiniteTimeMPC.first_solve`). The paper's scenario as printed
(N = 10) raises; pass ``horizon=`` (e.g. :func:`auto_horizon`).

Controllers are compiled once per process for each distinct (system, Ω_e, Φ, Q, R, N,
cost, S) and shared by the robots and runs with that data (:func:`_controller`). A solve
keeps no state (its slots, e0 and u_prev are arguments), so sharing never changes an
answer. Each robot's step is :func:`segsets.step.robot_step`, the same function that
:func:`segsets.bound.nominal_run` uses; what a robot carries between steps is its
:class:`segsets.step.Memory` (the last feasible plan, and the literal cost's
``u_prev = u_e[1|k−1]`` of eq. (6)).

Examples
--------
>>> from segsets.formation import parse_formation
>>> fm = parse_formation({
...     "dynamics": {"h": 0.2}, "constraints": {"u_max": 2.5, "e_max": 20.0},
...     "sets": {"lam": 0.65, "rho": 0.1}, "mpc": {"horizon": 8},
...     "formation": {"r": 0.4, "r_min": 0.4},
...     "groups": [{"leader": 1, "goal": [0.0, 0.0], "followers": [2]}],
...     "robots": [{"id": 1, "position": [2.0, 1.0], "Q": 15.0, "R": 10.0},
...                {"id": 2, "position": [3.0, 2.0], "Q": 25.0, "R": 10.0}]})
>>> res = simulate(fm, steps=20)
>>> res.positions.shape, res.plans.shape
((21, 2, 2), (20, 2, 9, 2))
>>> bool(res.in_omega(-1).all()), res.held
(True, ())
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from segsets._validate import as_int
from segsets.avoidance import (
    AVOIDANCE_SCHEMES,
    Rows,
    commitment,
    committed,
    crossing_count,
    give_way_points,
    roundabout_point,
    safe_rows,
)
from segsets.backends import DEFAULT_SOLVER
from segsets.collision import (
    CollisionConstraint,
    CollisionSlots,
    Detection,
    HalfSpace,
    close_pairs,
    detect,
)
from segsets.errors import DimensionError, InfeasibleError, ParameterError, SegsetsError
from segsets.formation import Formation, TargetConflictWarning, target_conflicts
from segsets.limits import MAX_HORIZON, MAX_STEPS, check_count, check_magnitude
from segsets.mpc import FiniteTimeMPC
from segsets.polytope import Polytope
from segsets.sets import DesiredSets, controllable_sets, desired_sets, min_steps
from segsets.step import Memory, fall_back, robot_step
from segsets.tolerance import (
    EQUILIBRIUM_RESIDUAL,
    EQUILIBRIUM_TOL,
    INVERTIBLE_DET_TOL,
    MEMBER_TOL,
    REACH_PAD,
    ROW_TOL,
)

__all__ = [
    "DEADLOCK_WINDOW",
    "DEFAULT_MAX_STEPS",
    "DEFAULT_SLOTS",
    "ESCAPE_FROM_CONTACT",
    "FOLLOWER_FAR",
    "GIVE_WAY",
    "GIVE_WAY_MOST",
    "GIVE_WAY_NEAR",
    "GIVE_WAY_TRACKING",
    "MEMBER_TOL",
    "OBSTACLE_SLOTS",
    "PAPER_PERTURBATION",
    "PASS_RIGHT",
    "ROUNDABOUT_CROWD",
    "ROUNDABOUT_KAPPA",
    "ROUNDABOUT_LOOKAHEAD",
    "ROUNDABOUT_MIN",
    "ROUNDABOUT_NEAR",
    "SAFE_COMMIT",
    "SAFE_SLOTS",
    "SETTLE_STEPS",
    "AutoHorizon",
    "CollisionRecord",
    "Perturbation",
    "PerturbationSpec",
    "Remark3Check",
    "SimEvent",
    "SimResult",
    "auto_horizon",
    "check_noise",
    "check_relocation_size",
    "detached_followers",
    "formation_sets",
    "load_log",
    "parse_perturbation_spec",
    "simulate",
]

FloatArray = NDArray[np.float64]

#: Collision slots per robot (half-spaces available to Sec. III-C at each step).
DEFAULT_SLOTS: int = 4

#: Slots per robot and prediction step of the safe scheme (its rows cover the whole
#: horizon). Six neighbours or obstacles can bind at one step of a robot before it must
#: fall back; a ring of six robots swapping sides needs that many (three were not enough).
SAFE_SLOTS: int = 6

#: The safe scheme's commitment horizon N_c (``[avoidance] commit``): a plan commits its
#: robot to its first N_c steps, then to holding still (:func:`segsets.avoidance.committed`).
SAFE_COMMIT: int = 4

#: The safe scheme's right-hand rule: every pair's line is turned by this many radians, as
#: far as the committed trajectories allow (:func:`segsets.avoidance.safe_rows`, ``bias``),
#: so that robots that meet pass on their right instead of pressing head-on.
PASS_RIGHT: float = 0.3

#: The roundabout (``[avoidance] roundabout``, safe scheme; by default ``"crowded"``,
#: below): a robot whose straight way passes near the centre heads for the point
#: ROUNDABOUT_LOOKAHEAD steps at full speed (at most the disc's radius) along its
#: counter-clockwise way around a disc of ROUNDABOUT_KAPPA times the lesser of its start's
#: and final target's distances from the centre (:func:`segsets.avoidance.roundabout_point`;
#: chosen on the development formations of ``benchmarks/avoidance_sweep.py``, numbers in
#: the README).
ROUNDABOUT_KAPPA: float = 0.5
ROUNDABOUT_LOOKAHEAD: float = 6.0
#: ... except, with ROUNDABOUT_MIN > 0, a robot whose disc is smaller than
#: ROUNDABOUT_MIN·r_min (its start or final target lies within 2·ROUNDABOUT_MIN r_min of the
#: centre): it heads for its target. Routed, its lookahead is that disc's radius, so it aims
#: that little ahead and crawls: in a 35-robot formation one aimed 0.15 m ahead and moved
#: at a fifth of its speed for 30 steps (77 steps against 26 without avoidance; 29 with
#: ROUNDABOUT_MIN = 1). On the 150 smallest formations of benchmarks/avoidance.py, paired,
#: 1 was sooner in 15 and later in 10 (sign test p = 0.42), so the default is still 0
#: (every robot whose way passes near the centre is routed; README, session 16).
ROUNDABOUT_MIN: float = 0.0
#: ``roundabout = "crowded"``: the roundabout opens only when at least ROUNDABOUT_CROWD
#: robots' straight ways (start to final target) pass within ROUNDABOUT_NEAR·r_min of the
#: centroid (:func:`segsets.avoidance.crossing_count`), decided once from the formation.
#: Where fewer meet, the right-hand rule lets them pass and the detour only costs time
#: (chosen on the development formations of ``benchmarks/avoidance_sweep.py --set all``;
#: numbers in the README).
ROUNDABOUT_CROWD: int = 11
ROUNDABOUT_NEAR: float = 2.0

#: The safe scheme's detached followers: a follower farther than FOLLOWER_FAR·r_min from its
#: slot (‖e − e_s‖, its distance from where its leader is now minus e_s) heads for its
#: *final* slot (its leader's goal − e_s) instead, through the roundabout when that is open,
#: and tracks its leader again once within that distance (:func:`detached_followers`). It
#: moves only the point the follower's MPC aims at (the relaxed MPC plans those steps), never
#: a half-space or a fallback, so the guarantee holds with it. Followers cut off from their
#: leaders in a crowd otherwise head back across the stream to them (README, session 12).
#: 0: followers always track their leader (the scheme before session 12).
FOLLOWER_FAR: float = 4.0

#: The safe scheme's give-way rule: a parked robot (in Ω_e, not escaping) whose target
#: lies within GIVE_WAY·r_min of the straight way of a robot outside Ω_e that is within
#: GIVE_WAY_NEAR·r_min of it, and ahead of that robot, aims at its target moved off that way
#: to GIVE_WAY·r_min (at most GIVE_WAY_MOST·r_min aside;
#: :func:`segsets.avoidance.give_way_points`), and goes back once no such way is near. Its
#: aim stands still, as a detached follower's does. It moves only the point the robot's MPC
#: aims at, never a half-space or a fallback, so the guarantee holds with it. Groups whose
#: reflected goals lie near the centre arrive first and otherwise stand in the others' way
#: (README, session 13: GIVE_WAY 2 chosen over 1.5 and 2.5 on 15 paired formations;
#: GIVE_WAY_NEAR 5 was worse than 3 in a scratch version; GIVE_WAY_MOST is not tuned).
#: 0: parked robots stay on their targets (the scheme before session 13).
GIVE_WAY: float = 2.0
GIVE_WAY_NEAR: float = 3.0
GIVE_WAY_MOST: float = 2.0
#: ... and a follower in Ω_e gives way while its leader is still arriving (its target, its
#: slot beside the leader, moves on with the leader). False: only robots whose leader is in
#: Ω_e too (session 13). Adjacent groups' target centres may be as close as
#: r_min + 4√2 ρ: a follower settled beside its arriving leader can stand on the other
#: group's leader's target while that group's follower stands in its own leader's way, and
#: neither moves until its leader does (README, session 14).
GIVE_WAY_TRACKING: bool = True

#: Slots per prediction step for obstacles under the paper scheme.
OBSTACLE_SLOTS: int = 2

#: Deadlock: a robot outside Ω_e (over the whole window: DEADLOCK_WHOLE_WINDOW) that neither
#: moved nor came DEADLOCK_MOVE·r_min closer to its steady error over the last
#: DEADLOCK_WINDOW steps is reported, and (safe scheme) the hyperplanes of its pairs are
#: turned by DEADLOCK_TURN radians for the next DEADLOCK_HOLD steps (right-hand rule).
DEADLOCK_WINDOW: int = 8
DEADLOCK_MOVE: float = 0.05
DEADLOCK_TURN: float = 0.4

#: ... and a deadlocked robot heads, for up to DEADLOCK_HOLD steps, for the escape point of
#: :func:`_escape_point`, fixed at detection (DEADLOCK_ESCAPE; False: the earlier rule, a
#: point this many r_min to the right of, and half of it behind, its way to its target,
#: re-aimed at every step, which is also the escape point of a boxed-in robot). (Settings
#: compared on the same formations with ``benchmarks/avoidance.py --deadlock
#: WINDOW,SIDESTEP,HOLD``; the numbers are in the README.)
DEADLOCK_SIDESTEP: float = 3.0
DEADLOCK_HOLD: int = 15
DEADLOCK_ESCAPE: bool = True
#: ... and that point's way out is judged from where the robot stands: it may come no
#: nearer any robot than 1.1 r_min, or than that robot is now (a robot pressed against a
#: neighbour may move off it), and near-ties go to the right (:func:`_escape_point`). False:
#: the rule before session 14, under which a robot closer than 1.1 r_min to any other, as
#: every robot stuck in a crowd is, had no way out and always took the side step (29 of the
#: 41 escapes of a 187-robot run).
ESCAPE_FROM_CONTACT: bool = True
#: Under the safe scheme, a robot stalled by the same test over this shorter window already
#: heads for its escape point (no event: a stall that ends is not a deadlock). A deadlock is
#: still reported after DEADLOCK_WINDOW stalled steps, escaping or not, once per
#: DEADLOCK_HOLD steps. 0: escape only on a reported deadlock (the earlier rule).
STALL_WINDOW: int = 2
#: Both tests (the report and the stall) ask that the robot was outside Ω_e at every state
#: of their window, as issue #13 words it ("no progress over a window while outside Ω").
#: False: outside Ω_e at the window's last state only, the rule before session 15, which
#: reported and sent off to an escape point a parked robot that had stepped aside for a
#: passer-by and was back where it stood a window earlier (2 of the 6 runs with a deadlock
#: event among the 150 smallest reflected formations of ``benchmarks/avoidance.py``).
DEADLOCK_WHOLE_WINDOW: bool = True

#: With ``steps=None``: stop once every robot has been in Ω_e for this many consecutive
#: states after the last relocation ...
SETTLE_STEPS: int = 5

#: ... or after this many steps at most.
DEFAULT_MAX_STEPS: int = 400


def check_noise(name: str, sigma: float, formation: Formation) -> float:
    """Refuse measurement noise whose std exceeds the error set's half-width ``e_max``.

    Beyond it nearly every measured error leaves E, so no MPC problem of the run is
    meaningful (``--noise 1e300`` once surfaced as an MPC ``solver_error``).

    Parameters
    ----------
    name : str
        The argument named in the error (``"noise_std"``, ``"--noise"``).
    sigma : float
        Standard deviation of the measurement noise on positions (length units).
    formation : Formation
        Gives ``e_max``, the half-width of the error set E (its largest axis counts).

    Returns
    -------
    float
        ``sigma``, unchanged.

    Raises
    ------
    ParameterError
        ``sigma > max(e_max)``.
    """
    emax = float(np.max(formation.e_max))
    if sigma > emax:
        raise ParameterError(
            f"{name}: {sigma:g} exceeds the error set's half-width e_max = "
            f"{emax:g} (constraints.e_max): measured errors would leave E"
        )
    return sigma


def check_relocation_size(name: str, size: float, formation: Formation) -> float:
    """Refuse relocations larger than the error set's width (``2·e_max`` per axis).

    Parameters
    ----------
    name : str
        The argument named in the error (e.g. ``"--perturb size"``).
    size : float
        The relocation's ∞-norm bound ``‖p‖∞ <= size`` (length units).
    formation : Formation
        Gives ``e_max``, the half-width of the error set E (its largest axis counts).

    Returns
    -------
    float
        ``size``, unchanged.

    Raises
    ------
    ParameterError
        ``size > 2·max(e_max)``: every relocated error would leave E.
    """
    emax = float(np.max(formation.e_max))
    if size > 2 * emax:
        raise ParameterError(
            f"{name}: {size:g} exceeds the width of the error set E, "
            f"2·e_max = {2 * emax:g}: every relocated error would leave E"
        )
    return size


# --------------------------------------------------------------------- perturbations


@dataclass(frozen=True)
class Perturbation:
    """A relocation: robot ``robot`` (its id) jumps by ``displacement`` at step ``step``.

    Applied at the start of step ``step``, before measuring (see the module docstring).

    Attributes
    ----------
    step : int
        The control step (>= 0) at whose start the robot is displaced.
    robot : int
        The robot's id (as in the formation file, not its index).
    displacement : tuple of float
        The jump ``p`` added to the robot's position (length units; one entry per axis).
    """

    step: int
    robot: int
    displacement: tuple[float, ...]

    def __post_init__(self) -> None:
        if (
            isinstance(self.step, bool)
            or not isinstance(self.step, int | np.integer)
            or self.step < 0
        ):
            raise ParameterError(f"step: expected an integer >= 0, got {self.step!r}")
        if isinstance(self.robot, bool) or not isinstance(self.robot, int | np.integer):
            raise ParameterError(f"robot: expected a robot id (int), got {self.robot!r}")
        d = tuple(float(v) for v in np.atleast_1d(np.asarray(self.displacement, dtype=float)))
        if not all(math.isfinite(v) for v in d):
            raise ParameterError(f"displacement: expected finite numbers, got {d}")
        object.__setattr__(self, "step", int(self.step))
        object.__setattr__(self, "robot", int(self.robot))
        object.__setattr__(self, "displacement", d)


@dataclass(frozen=True)
class PerturbationSpec:
    """Random relocations: every robot of ``robots`` at every step of ``steps``.

    Each displacement is drawn from ``numpy.random.default_rng(seed)`` in the order
    steps (ascending) × robots (as listed): ``kind="box"`` draws it uniformly from the
    ∞-norm ball ``‖p‖∞ <= size`` (the paper's "p : ‖p‖∞ <= 0.6"); ``kind="edge"`` on its
    boundary (one coordinate ``±size``, the other uniform), so every jump has
    ``‖p‖∞ = size`` exactly. ``robots=None`` means every robot of the formation.

    Attributes
    ----------
    robots : tuple of int or None
        Ids of the robots relocated (distinct); None: every robot of the formation.
    steps : tuple of int
        The control steps (distinct, >= 0) at which each of them is relocated.
    size : float
        ``‖p‖∞`` bound of each displacement (positive, length units).
    seed : int
        Seed (>= 0) of ``numpy.random.default_rng`` that draws the displacements; default 0.
    kind : {"box", "edge"}
        Uniform in the ∞-norm ball (default) or on its boundary (``‖p‖∞ = size``).

    Examples
    --------
    >>> spec = parse_perturbation_spec("robots=2,4;steps=8,10,12;size=0.6;seed=0")
    >>> spec.robots, spec.steps, spec.size, spec.seed, spec.kind
    ((2, 4), (8, 10, 12), 0.6, 0, 'box')
    >>> [(p.step, p.robot) for p in spec.draw([1, 2, 3, 4, 5])][:3]
    [(8, 2), (8, 4), (10, 2)]
    """

    robots: tuple[int, ...] | None
    steps: tuple[int, ...]
    size: float
    seed: int = 0
    kind: str = "box"

    def __post_init__(self) -> None:
        if not self.steps or any(isinstance(s, bool) or int(s) != s or s < 0 for s in self.steps):
            raise ParameterError(f"steps: expected integers >= 0, got {self.steps!r}")
        if len(set(self.steps)) != len(self.steps):
            raise ParameterError(f"steps: expected distinct steps, got {self.steps!r}")
        if self.robots is not None and (
            not self.robots or len(set(self.robots)) != len(self.robots)
        ):
            raise ParameterError(f"robots: expected distinct robot ids, got {self.robots!r}")
        if not (isinstance(self.size, int | float) and math.isfinite(self.size) and self.size > 0):
            raise ParameterError(f"size: expected a positive number, got {self.size!r}")
        check_magnitude("size", self.size)
        if self.kind not in ("box", "edge"):
            raise ParameterError(f"kind: expected 'box' or 'edge', got {self.kind!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed: expected an integer >= 0, got {self.seed!r}")

    def draw(self, robot_ids: Sequence[int]) -> tuple[Perturbation, ...]:
        """The concrete relocations for a formation whose robots have ``robot_ids``.

        Raises
        ------
        ParameterError
            A robot of the spec is not in ``robot_ids``.
        """
        ids = [int(i) for i in robot_ids]
        robots = tuple(ids) if self.robots is None else self.robots
        unknown = [r for r in robots if r not in ids]
        if unknown:
            raise ParameterError(
                f"--perturb robots: no robot with id {unknown} in the formation (ids: {ids})"
            )
        rng = np.random.default_rng(self.seed)
        out = []
        for k in sorted(self.steps):
            for r in robots:
                p = rng.uniform(-self.size, self.size, 2)
                if self.kind == "edge":
                    axis = int(rng.integers(2))
                    p[axis] = self.size if rng.uniform() < 0.5 else -self.size
                out.append(Perturbation(int(k), int(r), tuple(p.tolist())))
        return tuple(out)

    def describe(self) -> str:
        rob = "all" if self.robots is None else ",".join(map(str, self.robots))
        return (
            f"robots={rob};steps={','.join(map(str, self.steps))};size={self.size:g};"
            f"seed={self.seed};kind={self.kind}"
        )


#: The paper's Scenario 1 (Sec. V-A): "perturbations p : ‖p‖∞ <= 0.6 at k = 8, 10, 12".
#: The text does not say which robots: every robot is perturbed here (Fig. 4 marks
#: perturbation instants for every robot); drawn uniformly in the box, seed 0.
PAPER_PERTURBATION = PerturbationSpec(robots=None, steps=(8, 10, 12), size=0.6, seed=0)


def _int_list(key: str, text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in text.split(",") if v.strip() != "")
    except ValueError:
        raise ParameterError(
            f"--perturb {key}: expected comma-separated integers, got {text!r}"
        ) from None
    if not vals:
        raise ParameterError(f"--perturb {key}: expected at least one integer, got {text!r}")
    return vals


def parse_perturbation_spec(spec: str) -> PerturbationSpec:
    """Parse ``--perturb``: ``"paper"`` or ``"key=value;key=value;..."``.

    Keys: ``robots`` (comma-separated ids, or ``all``; default ``all``), ``steps``
    (comma-separated steps >= 0; required), ``size`` (``‖p‖∞`` bound > 0; required),
    ``seed`` (integer >= 0; default 0), ``kind`` (``box`` or ``edge``; default ``box``).
    ``"paper"`` is :data:`PAPER_PERTURBATION`.

    Raises
    ------
    ParameterError
        Unknown, repeated or missing keys, or bad values; the message names the key.

    Examples
    --------
    >>> parse_perturbation_spec("paper") == PAPER_PERTURBATION
    True
    >>> parse_perturbation_spec("steps=3;size=0.5").describe()
    'robots=all;steps=3;size=0.5;seed=0;kind=box'
    >>> parse_perturbation_spec("steps=3;size=-1")
    Traceback (most recent call last):
        ...
    segsets.errors.ParameterError: --perturb size: expected a positive number, got -1.0
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ParameterError(f"--perturb: expected 'paper' or 'key=value;...', got {spec!r}")
    s = spec.strip()
    if s == "paper":
        return PAPER_PERTURBATION
    allowed = ("robots", "steps", "size", "seed", "kind")
    kv: dict[str, str] = {}
    for part in s.split(";"):
        if not part.strip():
            continue
        if "=" not in part:
            raise ParameterError(
                f"--perturb: expected key=value, got {part.strip()!r} (keys: {', '.join(allowed)})"
            )
        k, v = (t.strip() for t in part.split("=", 1))
        if k not in allowed:
            raise ParameterError(f"--perturb: unknown key {k!r} (keys: {', '.join(allowed)})")
        if k in kv:
            raise ParameterError(f"--perturb: key {k!r} given twice")
        kv[k] = v
    for k in ("steps", "size"):
        if k not in kv:
            raise ParameterError(f"--perturb: missing key {k!r} in {spec!r}")
    robots = None if kv.get("robots", "all") == "all" else _int_list("robots", kv["robots"])
    try:
        size = float(kv["size"])
    except ValueError:
        raise ParameterError(f"--perturb size: expected a number, got {kv['size']!r}") from None
    seed = _int_list("seed", kv.get("seed", "0"))
    if len(seed) != 1:
        raise ParameterError(f"--perturb seed: expected one integer, got {kv['seed']!r}")
    try:
        return PerturbationSpec(
            robots, _int_list("steps", kv["steps"]), size, seed[0], kv.get("kind", "box")
        )
    except ParameterError as exc:  # name the option the text came from
        msg = str(exc)
        raise ParameterError(msg if msg.startswith("--perturb") else f"--perturb {msg}") from None


# ------------------------------------------------------------------------- records


@dataclass(frozen=True)
class SimEvent:
    """Something worth reporting that happened to one robot at one step.

    Attributes
    ----------
    step : int
        The control step.
    robot : int
        The robot's id.
    kind : str
        What happened: ``"perturbation"`` (relocated), ``"tail"`` (followed the tail of its
        previous plan), ``"hold"`` (no plan, no tail: held still), ``"resumed"``,
        ``"slots_dropped"`` (more collision constraints than slots), ``"deadlock"``.
    detail : str
        One human-readable line (e.g. the displacement, the solver status).
    """

    step: int
    robot: int
    kind: str
    detail: str


@dataclass(frozen=True)
class CollisionRecord:
    """One collision half-space given to robot ``robot``'s MPC at step ``step``.

    It acts on ``e[k_c|k]`` (``k_c`` = ``constrained_step``): ``g @ e <= c``, which keeps
    the planned position ``x_d[k_c|k] − e`` at least r_min from ``neighbour_position``
    (the neighbour's position predicted at step − 1, frozen). ``distance`` is the
    predicted distance that triggered it.

    Attributes
    ----------
    step : int
        The control step ``k`` of the solve.
    robot : int
        Id of the robot whose MPC got the half-space.
    neighbour : int
        Id of the robot it keeps clear of.
    constrained_step : int
        ``k_c``: the prediction step (1..N) whose error ``e[k_c|k]`` is constrained.
    distance : float
        The predicted distance between the two robots at ``k_c`` that triggered it.
    neighbour_position : tuple of float
        The neighbour's frozen predicted position (length units).
    g : tuple of float
        The half-space's normal, acting on the error ``e[k_c|k]``.
    c : float
        Its offset: the constraint is ``g @ e[k_c|k] <= c``.
    """

    step: int
    robot: int
    neighbour: int
    constrained_step: int
    distance: float
    neighbour_position: tuple[float, ...]
    g: tuple[float, ...]
    c: float


@dataclass(frozen=True)
class Remark3Check:
    """Remark 3 after a relocation: is the robot's new error still in Θ_N(Ω_e, U)?

    ``steps`` is ``min_steps`` of the new error (``None``: more than ``N``);
    ``in_theta_N`` is ``steps is not None`` (i.e. ``steps <= N``). ``clear_of_obstacles``:
    the robot's position is at least every obstacle's clearance from it (an obstacle the
    relocation put it into is named in ``obstacle``).

    Attributes
    ----------
    step : int
        The control step of the relocation.
    robot : int
        The relocated robot's id.
    error : tuple of float
        Its error ``e = x_d − x`` right after the relocation.
    steps : int or None
        ``min_steps`` of that error to Ω_e; None: more than the horizon ``N``.
    in_theta_N : bool
        ``steps is not None``: the error is in Θ_N(Ω_e, U) (Remark 3 holds).
    clear_of_obstacles : bool
        The new position is clear of every obstacle; default True (also when there are none).
    obstacle : str or None
        The name of the obstacle the relocation put the robot into; None when clear.
    """

    step: int
    robot: int
    error: tuple[float, ...]
    steps: int | None
    in_theta_N: bool  # noqa: N815 - the paper's Θ_N
    clear_of_obstacles: bool = True
    obstacle: str | None = None


@dataclass(frozen=True)
class AutoHorizon:
    """The smallest horizon that puts every robot's start in Θ_N (``--horizon auto``).

    ``needs[id]`` is ``min_steps`` of that robot's initial error; ``horizon`` their maximum;
    ``outside`` the ids that are not in Θ_N for the formation file's own horizon.

    Attributes
    ----------
    horizon : int
        The smallest sufficient N: ``max(1, max(needs.values()))``.
    file_horizon : int
        The formation file's own horizon (``[mpc] horizon``).
    needs : dict of int to int
        Robot id -> ``min_steps`` of its initial error to its Ω_e.
    outside : tuple of int
        Ids of the robots whose start is not in Θ_N for ``file_horizon`` (empty: the file's
        horizon is feasible, :attr:`file_feasible`).
    """

    horizon: int
    file_horizon: int
    needs: dict[int, int]
    outside: tuple[int, ...]

    @property
    def file_feasible(self) -> bool:
        return not self.outside


def formation_sets(formation: Formation) -> dict[int, DesiredSets]:
    """Ω_e, Φ(Ω_e), Θ_1 of every robot (computed once per distinct steady error ``e_s``)."""
    cache: dict[tuple[float, ...], DesiredSets] = {}
    out: dict[int, DesiredSets] = {}
    for rb in formation.robots:
        key = tuple(np.round(rb.e_s, 12).tolist())
        if key not in cache:
            cache[key] = desired_sets(formation.system, rb.e_s, formation.rho, formation.lam)
        out[rb.id] = cache[key]
    return out


def auto_horizon(
    formation: Formation, *, sets: dict[int, DesiredSets] | None = None, K: int = MAX_HORIZON
) -> AutoHorizon:
    """The smallest N with every ``e_i[0] ∈ Θ_N(Ω_e,i, U)``: ``max_i min_steps(e_i[0])``.

    Parameters
    ----------
    formation : Formation
        The robots' initial errors, dynamics and sets.
    sets : dict of int to DesiredSets, keyword-only, optional
        Precomputed :func:`formation_sets` by robot id (saves recomputing them); default:
        computed here.
    K : int, keyword-only
        The largest horizon searched (default :data:`MAX_HORIZON`).

    Returns
    -------
    AutoHorizon

    Raises
    ------
    InfeasibleError
        Some robot cannot reach its Ω_e within ``K`` steps.

    Examples
    --------
    The paper's leader 1 (Sec. V-A: e[0] = (20, 5), ‖u_e‖∞ <= 2.5, h = 0.2, ρ = 0.1) with
    the printed N = 10 needs ⌈(20 − 0.1) / 0.5⌉ = 40 steps:

    >>> from segsets.formation import parse_formation
    >>> fm = parse_formation({
    ...     "dynamics": {"h": 0.2}, "constraints": {"u_max": 2.5, "e_max": 60.0},
    ...     "sets": {"lam": 0.65, "rho": 0.1}, "mpc": {"horizon": 10},
    ...     "formation": {"r": 0.4, "r_min": 0.4},
    ...     "groups": [{"leader": 1, "goal": [20.0, 10.0]}],
    ...     "robots": [{"id": 1, "initial_error": [20.0, 5.0], "Q": 15.0, "R": 10.0}]})
    >>> ah = auto_horizon(fm)
    >>> ah.horizon, ah.file_horizon, ah.outside
    (40, 10, (1,))
    """
    S = formation_sets(formation) if sets is None else sets
    needs: dict[int, int] = {}
    for rb in formation.robots:
        try:
            needs[rb.id] = int(min_steps(formation.system, S[rb.id].Omega, rb.e0, K=K).steps)
        except InfeasibleError:
            raise InfeasibleError(
                f"robot {rb.id}: its start e[0] = {rb.e0.tolist()} cannot "
                f"reach Ω_e within {K} steps"
            ) from None
    N = max(1, max(needs.values()))
    outside = tuple(i for i, v in needs.items() if v > formation.horizon)
    return AutoHorizon(N, formation.horizon, needs, outside)


# --------------------------------------------------------------------------- result


def _ro(a: Any) -> Any:
    a = np.asarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class SimResult:
    """The log of one closed-loop run (``T`` control steps, ``n`` robots, horizon ``N``).

    Robots are in the formation's order (ascending id); arrays are read-only. State
    arrays have ``T + 1`` rows (states 0..T); per-step arrays ``T`` rows (steps 0..T−1).

    Attributes
    ----------
    name : str
        The formation's name.
    source : str
        Where the formation came from (its file path; ``"<formation>"`` for a parsed table).
    horizon : int
        The MPC horizon ``N`` of the run.
    h : float
        Sampling time in seconds (1.0 when the formation gives no ``h``: discrete time).
    r, r_min : float
        The formation's slot distance ``r`` and minimum distance ``r_min`` (length units).
    rho : float
        ``ρ`` (``[sets] rho``): the half-width of the cube around ``e_s`` whose λ-CIS is
        Ω_e (Remark 1).
    collision : bool
        Collision avoidance was on (``avoidance != "off"``).
    collision_slots : int
        Half-spaces per robot and step (paper) or per prediction step (safe); 0 when off.
    noise_std : float
        Standard deviation of the measurement noise on positions (0: none).
    trigger_name : str
        Class name of the AMS trigger (``"AlwaysMeasured"`` by default).
    ids, roles, leaders, groups : ndarray (n,)
        Robot id, ``"leader"``/``"follower"``, its leader's id, its group index.
    goals : ndarray (n, 2)
        ``x_s`` of each robot's group (a follower's target moves with its leader).
    e_s : ndarray (n, 2)
        Steady errors (slots).
    positions : ndarray (T+1, n, 2)
        Positions, after the relocations of that step.
    errors : ndarray (T+1, n, 2)
        True errors ``e = x_d − x``.
    measured, fed : ndarray (T, n, 2)
        Measured error ``ē[k]`` and the error given to the MPC (measured or ``e[1|k−1]``).
    u, u_e : ndarray (T, n, m)
        Applied velocity ``u_i`` and error input ``u_e = u_d − u_i``.
    plans : ndarray (T, n, N+1, 2)
        Predicted errors ``e[0..N|k]`` of what the robot applied (MPC plan or fallback).
    predicted_positions : ndarray (T, n, N+1, 2)
        ``x_d[j|k] − e[j|k]``.
    n_constraints : ndarray (T, n) of int
        Active collision slots in the solve.
    status : ndarray (T, n) of str
        The MPC's status (cvxpy's words).
    mode : ndarray (T, n) of str
        ``"mpc"``, ``"tail"`` or ``"hold"``.
    solve_time : ndarray (T, n)
        Seconds of the MPC call.
    trigger : ndarray (T, n) of bool
        True = the measured error was fed.
    deviation : ndarray (T, n)
        ``δ̄[k] = ‖ē[k] − e[1|k−1]‖`` (NaN at ``k = 0``).
    trigger_statistic : ndarray (T, s)
        The trigger's ``last_statistic`` after each update (χ per robot for a
        decentralised trigger, one χ for a centralised one; NaN at ``k = 0`` and where
        the trigger has none); ``s`` is its largest length.
    step_time : ndarray (T,)
        Wall-clock seconds of each step (everything, solves included).
    perturbations : tuple of Perturbation
    remark3 : tuple of Remark3Check
    collisions : tuple of CollisionRecord
        Every half-space given to an MPC (robot ids, not indices).
    events : tuple of SimEvent
    omegas, theta1s : tuple of Polytope
        Each robot's Ω_e and Θ_1(Ω_e, Φ(Ω_e)) (not saved in the log).
    wall_time : float
        Wall-clock seconds of the whole run (default 0.0: not measured).
    avoidance : {"paper", "safe", "off"}
        The collision-avoidance scheme (:mod:`segsets.avoidance`); default ``"paper"``.
    obstacles : tuple
        The formation's obstacles avoided in the run (empty when avoidance is off).
    roundabout : (float, float) or None
        The centre of the roundabout the run used (None: none, also when
        ``roundabout = "crowded"`` found too few ways meeting there).
    """

    name: str
    source: str
    horizon: int
    h: float
    r: float
    r_min: float
    rho: float
    collision: bool
    collision_slots: int
    noise_std: float
    trigger_name: str
    ids: NDArray[np.int64]
    roles: NDArray[np.str_]
    leaders: NDArray[np.int64]
    groups: NDArray[np.int64]
    goals: FloatArray
    e_s: FloatArray
    positions: FloatArray
    errors: FloatArray
    measured: FloatArray
    fed: FloatArray
    u: FloatArray
    u_e: FloatArray
    plans: FloatArray
    predicted_positions: FloatArray
    n_constraints: NDArray[np.int64]
    status: NDArray[np.str_]
    mode: NDArray[np.str_]
    solve_time: FloatArray
    trigger: NDArray[np.bool_]
    deviation: FloatArray
    trigger_statistic: FloatArray
    step_time: FloatArray
    perturbations: tuple[Perturbation, ...]
    remark3: tuple[Remark3Check, ...]
    collisions: tuple[CollisionRecord, ...]
    events: tuple[SimEvent, ...]
    omegas: tuple[Polytope, ...] = field(repr=False)
    theta1s: tuple[Polytope, ...] = field(repr=False)
    wall_time: float = 0.0
    avoidance: str = "paper"
    obstacles: tuple[Any, ...] = field(default=(), repr=False)
    roundabout: tuple[float, float] | None = None

    @property
    def steps(self) -> int:
        """Number of control steps ``T``."""
        return int(self.u.shape[0])

    @property
    def n_robots(self) -> int:
        return int(self.ids.shape[0])

    @property
    def held(self) -> tuple[int, ...]:
        """Ids of robots that had to hold still at some step (no plan, no tail)."""
        return tuple(int(i) for i in self.ids[(self.mode == "hold").any(axis=0)])

    @property
    def n_fallbacks(self) -> int:
        """Number of (step, robot) that followed no plan of this step (tail, hold, or the
        safe scheme's committed trajectory); "relaxed" plans are plans, not fallbacks."""
        return int(np.isin(self.mode, ("tail", "hold", "committed")).sum())

    def index(self, robot_id: int) -> int:
        """Position of robot ``robot_id`` in the arrays."""
        hit = np.flatnonzero(self.ids == robot_id)
        if hit.size == 0:
            raise ParameterError(
                f"robot_id: no robot with id {robot_id} (ids: {self.ids.tolist()})"
            )
        return int(hit[0])

    def in_omega(self, k: int, *, tol: float = MEMBER_TOL) -> NDArray[np.bool_]:
        """Per robot: is the true error of state ``k`` in its Ω_e (permissive by ``tol``)?"""
        return np.array([bool(O.contains(e, tol=tol)) for O, e in zip(self.omegas, self.errors[k])])

    # ---------------------------------------------------------------- saving

    def arrays(self) -> dict[str, NDArray]:
        """Everything of the log as plain arrays (what :meth:`save` writes to ``log.npz``)."""
        ev = self.events
        pt = self.perturbations
        r3 = self.remark3
        cl = self.collisions
        d = int(self.positions.shape[-1])
        return {
            "ids": np.asarray(self.ids),
            "roles": np.asarray(self.roles),
            "leaders": np.asarray(self.leaders),
            "groups": np.asarray(self.groups),
            "goals": np.asarray(self.goals),
            "e_s": np.asarray(self.e_s),
            "positions": np.asarray(self.positions),
            "errors": np.asarray(self.errors),
            "measured": np.asarray(self.measured),
            "fed": np.asarray(self.fed),
            "u": np.asarray(self.u),
            "u_e": np.asarray(self.u_e),
            "plans": np.asarray(self.plans),
            "predicted_positions": np.asarray(self.predicted_positions),
            "n_constraints": np.asarray(self.n_constraints),
            "status": np.asarray(self.status),
            "mode": np.asarray(self.mode),
            "solve_time": np.asarray(self.solve_time),
            "trigger": np.asarray(self.trigger),
            "deviation": np.asarray(self.deviation),
            "step_time": np.asarray(self.step_time),
            "trigger_statistic": np.asarray(self.trigger_statistic),
            "perturbation_step": np.array([p.step for p in pt], dtype=np.int64),
            "perturbation_robot": np.array([p.robot for p in pt], dtype=np.int64),
            "perturbation_displacement": np.array(
                [p.displacement for p in pt], dtype=float
            ).reshape(len(pt), d),
            "collision_step": np.array([c.step for c in cl], dtype=np.int64),
            "collision_robot": np.array([c.robot for c in cl], dtype=np.int64),
            "collision_neighbour": np.array([c.neighbour for c in cl], dtype=np.int64),
            "collision_constrained_step": np.array(
                [c.constrained_step for c in cl], dtype=np.int64
            ),
            "collision_distance": np.array([c.distance for c in cl], dtype=float),
            "collision_q": np.array([c.neighbour_position for c in cl], dtype=float).reshape(
                len(cl), d
            ),
            "collision_g": np.array([c.g for c in cl], dtype=float).reshape(len(cl), d),
            "collision_c": np.array([c.c for c in cl], dtype=float),
            "remark3_step": np.array([c.step for c in r3], dtype=np.int64),
            "remark3_robot": np.array([c.robot for c in r3], dtype=np.int64),
            "remark3_steps": np.array(
                [-1 if c.steps is None else c.steps for c in r3], dtype=np.int64
            ),
            "remark3_in_theta_N": np.array([c.in_theta_N for c in r3], dtype=bool),
            "event_step": np.array([e.step for e in ev], dtype=np.int64),
            "event_robot": np.array([e.robot for e in ev], dtype=np.int64),
            "event_kind": np.array([e.kind for e in ev], dtype=np.str_),
            "event_detail": np.array([e.detail for e in ev], dtype=np.str_),
            "meta_name": np.array(self.name),
            "meta_source": np.array(self.source),
            "meta_trigger": np.array(self.trigger_name),
            "meta_avoidance": np.array(self.avoidance),
            "meta_scalars": np.array(
                [
                    self.horizon,
                    self.h,
                    self.r,
                    self.r_min,
                    self.rho,
                    float(self.collision),
                    self.collision_slots,
                    self.noise_std,
                    self.wall_time,
                ]
            ),
        }

    def summary_rows(self, *, tol: float = MEMBER_TOL) -> list[dict[str, Any]]:
        """One row per robot: final state, fallbacks, collision work, solve times."""
        final_in = self.in_omega(self.steps, tol=tol)
        rows = []
        for i in range(self.n_robots):
            st = self.solve_time[:, i]
            rows.append(
                {
                    "id": int(self.ids[i]),
                    "role": str(self.roles[i]),
                    "leader": int(self.leaders[i]),
                    "group": int(self.groups[i]),
                    "final_x": float(self.positions[-1, i, 0]),
                    "final_y": float(self.positions[-1, i, 1]),
                    "final_ex": float(self.errors[-1, i, 0]),
                    "final_ey": float(self.errors[-1, i, 1]),
                    "final_in_omega": bool(final_in[i]),
                    "steps_tail": int((self.mode[:, i] == "tail").sum()),
                    "steps_hold": int((self.mode[:, i] == "hold").sum()),
                    "steps_with_constraints": int((self.n_constraints[:, i] > 0).sum()),
                    "measured_fed": int(self.trigger[:, i].sum()),
                    "solve_ms_mean": float(1e3 * st.mean()) if st.size else math.nan,
                    "solve_ms_max": float(1e3 * st.max()) if st.size else math.nan,
                }
            )
        return rows

    def save(self, directory: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write ``log.npz`` and ``summary.csv`` into ``directory`` (created if missing).

        Each file is written to a temporary file in the same directory and moved into
        place with :func:`os.replace`, so an interrupted save leaves either the complete
        new file or none (no half-written file, no temporary left behind).
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        arrays = self.arrays()

        def write_npz(fh: Any) -> None:
            np.savez_compressed(fh, allow_pickle=False, **arrays)

        buf = io.StringIO()
        rows = self.summary_rows()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["id"], lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in r.items()})
        text = buf.getvalue().encode("utf-8")
        p_log = atomic_write(d / "log.npz", write_npz)
        p_sum = atomic_write(d / "summary.csv", lambda fh: fh.write(text))
        return p_log, p_sum


def atomic_write(path: str | os.PathLike[str], writer: Any) -> Path:
    """Call ``writer(binary_file)`` on a temporary file next to ``path``, then rename it.

    On any exception (or ``KeyboardInterrupt``) the temporary file is removed and
    ``path`` is untouched; the file's mode follows the umask (see :mod:`segsets._io`).
    """
    from segsets._io import atomic_write as _aw

    return _aw(path, writer)


def load_log(directory: str | os.PathLike[str]) -> dict[str, NDArray]:
    """The arrays of a saved ``log.npz`` (no pickles)."""
    with np.load(Path(directory) / "log.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


# ------------------------------------------------------------------------ simulate


@dataclass
class _Robot:
    """A robot's fixed data for one run (internal); what changes lives in its Memory."""

    idx: int
    id: int
    leader_idx: int
    is_leader: bool
    mpc: FiniteTimeMPC
    sets: DesiredSets
    goal: FloatArray
    u_d_const: FloatArray  # leaders: the input that keeps x_s still
    theta_seq: list[Polytope] | None = None  # Θ_1..Θ_N, computed on first need (Remark 3)
    relaxed: FiniteTimeMPC | None = None  # safe scheme: the same MPC without e[N] ∈ Ω


class _Log:
    """The one accumulator of a run's per-step records (internal).

    Preallocated arrays, one row per step, grown by doubling when a run without a fixed
    step count goes on (so a step costs no list of per-step arrays, and the result is one
    slice). :meth:`next` hands out the views of the next row for the step to fill in.
    """

    FIELDS = (
        "measured",
        "fed",
        "u",
        "u_e",
        "plans",
        "predicted_positions",
        "n_constraints",
        "status",
        "mode",
        "solve_time",
        "trigger",
        "deviation",
        "step_time",
    )

    def __init__(self, n: int, N: int, d: int, m: int, capacity: int) -> None:
        self.spec: dict[str, tuple[tuple[int, ...], Any]] = {
            "measured": ((n, d), float),
            "fed": ((n, d), float),
            "u": ((n, m), float),
            "u_e": ((n, m), float),
            "plans": ((n, N + 1, d), float),
            "predicted_positions": ((n, N + 1, d), float),
            "n_constraints": ((n,), np.int64),
            "status": ((n,), object),
            "mode": ((n,), object),
            "solve_time": ((n,), float),
            "trigger": ((n,), bool),
            "deviation": ((n,), float),
            "step_time": ((), float),
        }
        self.size = 0
        self.capacity = max(1, int(capacity))
        self.buf = {
            f: np.zeros((self.capacity, *sh), dtype=dt) for f, (sh, dt) in self.spec.items()
        }
        self.statistics: list[FloatArray] = []  # steps 1.. (the trigger is not called at 0)

    def next(self) -> dict[str, NDArray]:
        """Views of the next row (zeroed), to be filled during the step; then :meth:`commit`."""
        if self.size == self.capacity:
            self.capacity *= 2
            for f, (sh, dt) in self.spec.items():
                grown = np.zeros((self.capacity, *sh), dtype=dt)
                grown[: self.size] = self.buf[f][: self.size]
                self.buf[f] = grown
        return {f: self.buf[f][self.size] for f in self.FIELDS if self.spec[f][0]}

    def commit(self, step_time: float) -> None:
        self.buf["step_time"][self.size] = step_time
        self.size += 1

    def __len__(self) -> int:
        return self.size

    def array(self, f: str, dtype: Any = None) -> NDArray:
        a = self.buf[f][: self.size]
        return _ro(a.astype(dtype) if dtype is not None else a.copy())


#: Controllers built so far, by their exact data (:func:`_controller`).
_CONTROLLERS: dict[tuple, FiniteTimeMPC] = {}

#: At most this many controllers are kept (the oldest is dropped first).
_CONTROLLER_CACHE_SIZE: int = 256


def _controller(
    system: Any,
    ds: DesiredSets,
    Q: FloatArray,
    R: FloatArray,
    N: int,
    cost: str,
    S: int,
    *,
    relaxed: bool = False,
    K: int = 0,
    solver: str = DEFAULT_SOLVER,
) -> FiniteTimeMPC:
    """A compiled :class:`FiniteTimeMPC` for this data, built once per process.

    Building one with collision slots costs ~(S·N·n) cvxpy data evaluations (the fast
    path's exact affine map), about 2 s at N = 40, S = 4; the solve itself is a pure
    function of its arguments (e0, u_prev and the slots), so robots and runs with
    identical data (system, Ω, Φ, Q, R, N, cost, S) share one object.
    """

    def b(a: Any) -> bytes:
        return np.ascontiguousarray(a, dtype=float).tobytes()

    key = (
        b(system.A),
        b(system.B),
        b(system.U.A),
        b(system.U.b),
        b(system.E.A),
        b(system.E.b),
        b(ds.Omega.A),
        b(ds.Omega.b),
        b(ds.phi.A),
        b(ds.phi.b),
        b(Q),
        b(R),
        int(N),
        str(cost),
        int(S),
        bool(relaxed),
        int(K),
        str(solver),
    )
    mpc = _CONTROLLERS.get(key)
    if mpc is None:
        mpc = FiniteTimeMPC(
            system,
            ds.Omega,
            ds.phi,
            Q,
            R,
            N,
            cost=_reading(cost),
            collision_slots=S,
            terminal=system.E if relaxed else None,
            step_slots=K,
            solver=solver,
        )
        if len(_CONTROLLERS) >= _CONTROLLER_CACHE_SIZE:
            _CONTROLLERS.pop(next(iter(_CONTROLLERS)))
        _CONTROLLERS[key] = mpc
    return mpc


def _reading(cost: str) -> Literal["literal", "set"]:
    """The cost reading of a formation (checked by the parser; checked again for the type)."""
    if cost == "literal":
        return "literal"
    if cost == "set":
        return "set"
    raise ParameterError(f"mpc.cost: expected 'set' or 'literal', got {cost!r}")


def _make_rng(rng: Any) -> np.random.Generator | None:
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise ParameterError(f"rng: expected a numpy Generator or an integer seed, got {rng!r}")


def _leader_hold_input(formation: Formation, goal: FloatArray) -> FloatArray:
    """``u_d`` of a leader: ``(I − A) x_s = B u_d`` (zero for the integrator)."""
    A, B = formation.system.A, formation.system.B
    rhs = goal - A @ goal
    if np.allclose(rhs, 0.0, atol=EQUILIBRIUM_TOL):
        return np.zeros(B.shape[1])
    u = np.asarray(np.linalg.lstsq(B, rhs, rcond=None)[0], dtype=np.float64)
    if np.abs(B @ u - rhs).max() > EQUILIBRIUM_RESIDUAL * max(1.0, float(np.abs(goal).max())):
        raise InfeasibleError(
            f"goal: {goal.tolist()} is not an equilibrium of the position "
            f"model x⁺ = A x + B u, so a leader cannot stay there"
        )
    return u


def simulate(
    formation: Formation,
    *,
    steps: int | None = None,
    collision: bool = True,
    perturbations: Iterable[Perturbation] = (),
    noise_std: float = 0.0,
    rng: np.random.Generator | int | None = None,
    trigger: Any = None,
    progress: bool = False,
    horizon: int | None = None,
    collision_slots: int | None = None,
    max_steps: int = DEFAULT_MAX_STEPS,
    sets: dict[int, DesiredSets] | None = None,
    detection: str = "robot",
    timing: str = "paper",
    avoidance: str | None = None,
    plant: Any = None,
) -> SimResult:
    """Run the formation's closed loop (see the module docstring for the timing).

    Parameters
    ----------
    formation : Formation
    steps : int, optional
        Number of control steps ``T``. ``None``: until every robot has been in Ω_e for
        :data:`SETTLE_STEPS` consecutive states after the last relocation, at most
        ``max_steps``.
    collision : bool
        False switches avoidance off (``avoidance="off"``), whatever else is said.
    avoidance : {"paper", "safe", "off"}, optional
        The scheme (:mod:`segsets.avoidance`); default the formation's (``[avoidance]
        scheme``, "safe" unless the file says otherwise). Obstacles of the formation are
        avoided by "paper" and "safe" alike.
    perturbations : iterable of Perturbation
        Relocations (e.g. ``PAPER_PERTURBATION.draw(ids)``); each step must be < ``steps``.
    noise_std : float
        Standard deviation of the Gaussian noise on measured positions (needs ``rng``).
    rng : numpy.random.Generator or int, optional
        The only source of randomness (an int is a seed).
    trigger : object with ``update(deviations) -> bool array``, optional
        The AMS hook (:mod:`segsets.ams`); default :class:`~segsets.ams.AlwaysMeasured`.
    progress : bool
        Report on stderr (:mod:`segsets._progress`): steps done (of ``steps`` when given)
        and how many robots are in Ω_e; a bar on a terminal, plain lines otherwise.
    horizon : int, optional
        MPC horizon N; default the formation's.
    collision_slots : int, optional
        Paper scheme: ``S``, half-spaces per robot and step. Safe scheme: ``K``, half-spaces
        per robot and *prediction* step. Default the formation's ``avoidance.slots``, else
        :data:`DEFAULT_SLOTS` (paper) or :data:`SAFE_SLOTS` (safe).
    max_steps : int
        Cap for ``steps=None``.
    sets : dict, optional
        Precomputed :func:`formation_sets` (saves recomputing them).
    detection : {"robot", "pair"}
        Conflict detection: :func:`segsets.collision.detect` (robot i's first conflict
        step) or each pair's first conflict step.
    timing : {"paper", "derived"}
        Constrain ``e_i[k_c|k]`` (the paper) or ``e_i[k_c−1|k]`` (time-consistent with the
        frozen neighbour; ``k_c = 1`` stays on ``e_i[1|k]``).
    plant : segsets.robots.Plant, optional
        The world the controlled points live in (e.g. :class:`segsets.robots.KinematicPlant`,
        unicycles carrying look-ahead points, or :class:`segsets.irsim_plant.IRSimPlant`).
        ``reset`` before step 0, ``relocate`` for each relocation, and phase 7 ("move")
        becomes ``x = plant.advance(k, u)``. Default: the point model ``x⁺ = A x + B u``.

    Returns
    -------
    SimResult

    Raises
    ------
    InfeasibleError
        A robot's first solve is infeasible: its start is outside Θ_N (the message names
        the robot and the smallest feasible horizon).
    ParameterError, DimensionError
        Bad arguments (the message names the argument).
    """
    from segsets.ams import AlwaysMeasured

    if not isinstance(formation, Formation):
        raise ParameterError(
            f"formation: expected a Formation (segsets.formation), got {type(formation).__name__}"
        )
    T_fixed = None if steps is None else as_int("steps", steps, low=1)
    cap = T_fixed if T_fixed is not None else as_int("max_steps", max_steps, low=1)
    check_count(
        "steps" if T_fixed is not None else "max_steps",
        cap,
        MAX_STEPS,
        "every step logs every robot's plan; see segsets.limits",
    )
    N = formation.horizon if horizon is None else as_int("horizon", horizon, low=1)
    scheme = "off" if not collision else (formation.avoidance if avoidance is None else avoidance)
    if scheme not in AVOIDANCE_SCHEMES:
        raise ParameterError(f"avoidance: expected one of {AVOIDANCE_SCHEMES}, got {scheme!r}")
    if collision_slots is None:
        collision_slots = (
            formation.avoidance_slots
            if formation.avoidance_slots is not None
            else SAFE_SLOTS
            if scheme == "safe"
            else DEFAULT_SLOTS
        )
    S = as_int("collision_slots", collision_slots, low=0)
    sequential = formation.avoidance_planning == "sequential"
    commit = formation.avoidance_commit if formation.avoidance_commit is not None else SAFE_COMMIT
    # the safe scheme commits a plan's first N_c steps; the paper scheme's obstacle rows
    # keep the whole horizon
    Nc = min(commit, N) if scheme == "safe" else N
    obstacles = tuple(formation.obstacles) if scheme != "off" else ()
    # per-step slots: the safe scheme's rows, or the paper scheme's obstacle rows
    K = S if scheme == "safe" else (OBSTACLE_SLOTS if obstacles and scheme == "paper" else 0)
    try:
        sigma = float(noise_std)
    except (TypeError, ValueError):
        raise ParameterError(f"noise_std: expected a number >= 0, got {noise_std!r}") from None
    if not math.isfinite(sigma) or sigma < 0:
        raise ParameterError(f"noise_std: expected a finite number >= 0, got {noise_std!r}")
    check_noise("noise_std", sigma, formation)
    gen = _make_rng(rng)
    if sigma > 0 and gen is None:
        raise ParameterError(
            "rng: measurement noise (noise_std > 0) needs a random generator "
            "(rng=numpy.random.default_rng(seed) or an integer seed)"
        )
    if detection not in ("robot", "pair"):
        raise ParameterError(f"detection: expected 'robot' or 'pair', got {detection!r}")
    if timing not in ("paper", "derived"):
        raise ParameterError(f"timing: expected 'paper' or 'derived', got {timing!r}")
    trig = AlwaysMeasured() if trigger is None else trigger
    if not callable(getattr(trig, "update", None)):
        raise ParameterError(
            f"trigger: expected an object with update(deviations), got {type(trig).__name__}"
        )
    sys_ = formation.system
    A, B = np.asarray(sys_.A), np.asarray(sys_.B)
    n_dim, m = B.shape
    specs = formation.robots
    n = len(specs)
    ids = [rb.id for rb in specs]
    pos_of = {rid: i for i, rid in enumerate(ids)}
    perts = tuple(perturbations)
    for p in perts:
        if not isinstance(p, Perturbation):
            raise ParameterError(
                f"perturbations: expected Perturbation items, got {type(p).__name__}"
            )
        if p.robot not in pos_of:
            raise ParameterError(f"perturbations: no robot with id {p.robot} (ids: {ids})")
        if len(p.displacement) != n_dim:
            raise DimensionError(
                f"perturbations: expected displacements of length {n_dim}, "
                f"got {len(p.displacement)} for robot {p.robot}"
            )
        if p.step >= cap:
            raise ParameterError(
                f"perturbations: step {p.step} (robot {p.robot}) is not "
                f"before the end of the run ({cap} steps)"
            )
    by_step: dict[int, list[Perturbation]] = {}
    for p in perts:
        by_step.setdefault(p.step, []).append(p)
    last_pert = max(by_step) if by_step else -1

    dsets = formation_sets(formation) if sets is None else sets
    goals = {g: np.asarray(gr.goal, dtype=float) for g, gr in enumerate(formation.groups)}
    robots: list[_Robot] = []
    for i, rb in enumerate(specs):
        ds = dsets[rb.id]
        lead = rb.role == "leader"
        goal = goals[rb.group]
        robots.append(
            _Robot(
                i,
                rb.id,
                pos_of[rb.leader],
                lead,
                _controller(
                    sys_,
                    ds,
                    rb.Q,
                    rb.R,
                    N,
                    formation.cost,
                    S if scheme == "paper" else 0,
                    K=K,
                    solver=formation.solver,
                ),
                ds,
                goal,
                _leader_hold_input(formation, goal) if lead else np.zeros(m),
            )
        )
    if scheme == "safe" or obstacles:
        for r in robots:
            rb = specs[r.idx]
            r.relaxed = _controller(
                sys_,
                r.sets,
                rb.Q,
                rb.R,
                N,
                formation.cost,
                S if scheme == "paper" else 0,
                relaxed=True,
                K=K,
                solver=formation.solver,
            )
    # leaders first: a follower needs its leader's predicted positions and applied input
    order = [r for r in robots if r.is_leader] + [r for r in robots if not r.is_leader]
    lidx = np.array([r.leader_idx for r in robots])
    is_lead = np.array([r.is_leader for r in robots])
    goal_arr = np.array([r.goal for r in robots])
    es_arr = np.array([rb.e_s for rb in specs], dtype=float)
    followers_of: dict[int, list[int]] = {r.idx: [] for r in robots}
    for r in robots:
        if not r.is_leader:
            followers_of[r.leader_idx].append(r.idx)

    def desired_now(x: FloatArray) -> FloatArray:
        return np.where(is_lead[:, None], goal_arr, x[lidx])

    if scheme == "safe":
        if B.shape[0] != B.shape[1] or abs(np.linalg.det(B)) < INVERTIBLE_DET_TOL:
            raise ParameterError(
                "avoidance: the safe scheme needs the position model "
                "x⁺ = A x + B u with B invertible (a robot must be able to "
                "follow its committed path); use 'paper' or 'off'"
            )
        _check_separated(np.array([rb.x0 for rb in specs]), ids, formation.r_min)
        _warn_target_conflicts(formation)
    # an upper bound on how far a new plan's position at j can stray from the committed one:
    # a leader moves at most vmax per step, a follower twice that (leader + error); rows
    # whose committed margin exceeds it cannot be violated (exact pruning)
    vmax = float(max(np.linalg.norm(B @ v) for v in sys_.U.vertices))
    reach: FloatArray = 4.0 * vmax * np.arange(N + 1, dtype=float) * (1 + REACH_PAD) + REACH_PAD
    # the run's state: positions, predictions, and each robot's Memory
    x = np.array([rb.x0 for rb in specs], dtype=float)
    # the roundabout's centre, and the radius of each robot's disc around it
    ring: tuple[FloatArray, FloatArray] | None = None
    finals = goal_arr - es_arr  # where each robot ends (x_d − e_s)
    if scheme == "safe" and formation.avoidance_roundabout is not None and n_dim == 2:
        starts = x
        centre = (
            np.vstack([starts, finals]).mean(axis=0)
            if formation.avoidance_roundabout in ("auto", "crowded")
            else np.array(formation.avoidance_roundabout, dtype=float)
        )
        radius = ROUNDABOUT_KAPPA * np.minimum(
            np.linalg.norm(starts - centre, axis=1), np.linalg.norm(finals - centre, axis=1)
        )
        if formation.avoidance_roundabout != "crowded" or (
            crossing_count(starts, finals, centre, ROUNDABOUT_NEAR * formation.r_min)
            >= ROUNDABOUT_CROWD
        ):
            ring = (centre, radius)
    turn_until = np.full(n, -1)
    reported_at = np.full(n, -(10**9))  # step of each robot's last deadlock event
    aside = np.full((n, n_dim), np.inf)  # a deadlocked robot's escape point (none: inf)
    memory = [Memory() for _ in robots]
    e_pred = np.zeros((n, n_dim))
    paths_prev: FloatArray | None = None
    # the run's records
    log = _Log(n, N, n_dim, m, cap if T_fixed is not None else min(cap, 64))
    X = [x.copy()]
    Etrue: list[FloatArray] = []
    was_inside: list[NDArray[np.bool_]] = []  # who is in Ω_e, at each state
    events: list[SimEvent] = []
    remark3: list[Remark3Check] = []
    coll_log: list[CollisionRecord] = []
    applied: list[Perturbation] = []
    settled = 0
    t_run = time.perf_counter()
    if plant is not None:
        plant.reset(x.copy(), A, B)

    from segsets._progress import progress as _progress

    # the step count (of T when fixed; the stopping step is not known in advance) and how
    # many robots are in Ω_e now: a bar on a terminal, plain lines otherwise
    bar = _progress(
        total=T_fixed, desc=formation.name or "simulate", unit="step", enabled=bool(progress)
    )
    with bar:
        for k in range(cap):
            t_step = time.perf_counter()
            # 1. relocate
            touched = _relocate(
                x, by_step.get(k, ()), pos_of, robots, followers_of, k, applied, events
            )
            if plant is not None:
                for p_ in by_step.get(k, ()):
                    plant.relocate(pos_of[p_.robot], np.asarray(p_.displacement, dtype=float))
            X[-1] = x.copy()  # positions[k] is after the relocation
            e_true = desired_now(x) - x
            Etrue.append(e_true.copy())
            # which robots are in Ω_e now (the deadlock tests and the give-way rule use it)
            inside = np.array(
                [r.sets.Omega.contains(e_true[r.idx], tol=MEMBER_TOL) for r in robots]
            )
            was_inside.append(inside)
            for i in touched:
                check = _remark3(robots[i], sys_, e_true[i], N, k)
                hit = next(
                    (
                        ob.name
                        for ob in formation.obstacles
                        if ob.distance(x[i], float(k)) < ob.clearance
                    ),
                    None,
                )
                if hit is not None:
                    check = replace(check, clear_of_obstacles=False, obstacle=hit)
                remark3.append(check)
            # 2. measure
            xm = x
            if sigma > 0:
                assert gen is not None  # noise needs rng (checked above)
                xm = x + gen.normal(0.0, sigma, size=x.shape)
            e_meas = desired_now(xm) - xm
            # 3. trigger: feed the measurement, or the prediction
            dev, feed = _trigger(trig, k, e_meas, e_pred, log)
            e_fed = np.where(feed[:, None], e_meas, e_pred)
            # 4. constrain: half-spaces from last step's predicted paths (paper), or from
            # everybody's committed trajectory (safe, and obstacles in both schemes)
            dets_by: dict[int, list[Detection]] = {}
            if scheme == "paper" and S and paths_prev is not None:
                for d in _detections(paths_prev, formation.r_min, detection, timing):
                    dets_by.setdefault(d.robot, []).append(d)
            P = ahead = None
            if scheme == "safe" or obstacles:
                P = committed(paths_prev, x, N, commit=Nc)
                # obstacle rows beyond N_c are drawn along the whole shifted plans
                ahead = committed(paths_prev, x, N) if obstacles and Nc < N else None
                for p_ in by_step.get(k, ()):  # a relocated robot's old path is void
                    P[pos_of[p_.robot]] = x[pos_of[p_.robot]]
                    if ahead is not None:
                        ahead[pos_of[p_.robot]] = x[pos_of[p_.robot]]
            escape: set[int] = set()  # robots that start turning (and escaping) this step
            if k >= DEADLOCK_WINDOW:
                stuck = _deadlocked(X, Etrue, k, robots, es_arr, formation.r_min, inside=was_inside)
                for i in map(int, np.flatnonzero(stuck & (reported_at + DEADLOCK_HOLD < k))):
                    events.append(
                        SimEvent(
                            k,
                            robots[i].id,
                            "deadlock",
                            f"outside Ω_e, moved < {DEADLOCK_MOVE:g}·r_min and came "
                            f"< {DEADLOCK_MOVE:g}·r_min closer in {DEADLOCK_WINDOW} steps",
                        )
                    )
                    reported_at[i] = k
                    if turn_until[i] < k:
                        escape.add(i)
            if scheme == "safe" and 0 < STALL_WINDOW <= k and DEADLOCK_ESCAPE and n_dim == 2:
                stall = _deadlocked(
                    X, Etrue, k, robots, es_arr, formation.r_min, STALL_WINDOW, inside=was_inside
                )
                escape.update(map(int, np.flatnonzero(stall & (turn_until < k))))
            for i in sorted(escape):
                turn_until[i] = k + DEADLOCK_HOLD
                if DEADLOCK_ESCAPE and n_dim == 2:
                    target = x[i] + e_true[i] - es_arr[i]
                    aside[i] = _escape_point(
                        x, i, target, formation.r_min, from_contact=ESCAPE_FROM_CONTACT
                    )
            if DEADLOCK_ESCAPE:
                reached = np.linalg.norm(x - aside, axis=1) < 0.5 * formation.r_min
                turn_until[reached & (turn_until >= k)] = k - 1
                aside[reached] = np.inf
            turning = turn_until >= k
            # a point to head for instead of the target (none: inf): a detached follower's
            # final slot, and the roundabout's point on the way to the target
            via = np.full((n, n_dim), np.inf)
            aim_at = x + e_true - es_arr  # each robot's target now
            detached = np.zeros(n, dtype=bool)
            if scheme == "safe":
                detached = detached_followers(e_true, es_arr, is_lead, formation.r_min) & ~turning
                aim_at[detached] = finals[detached]
                via[detached] = finals[detached]
            still = detached.copy()  # robots whose aim stands still for this step
            if scheme == "safe" and GIVE_WAY > 0 and n_dim == 2:
                # in Ω_e, and its leader too unless GIVE_WAY_TRACKING
                parked = inside & (inside[lidx] | GIVE_WAY_TRACKING) & ~turning
                aside_to = give_way_points(
                    x,
                    aim_at,
                    parked,
                    ~inside,
                    formation.r_min,
                    clear=GIVE_WAY,
                    near=GIVE_WAY_NEAR,
                    most=GIVE_WAY_MOST,
                )
                giving = np.isfinite(aside_to).all(axis=1)
                aim_at[giving] = via[giving] = aside_to[giving]
                still |= giving
            if ring is not None:
                routed = ~turning & (ring[1] >= ROUNDABOUT_MIN * formation.r_min)
                for i in map(int, np.flatnonzero(routed)):
                    w = roundabout_point(
                        x[i],
                        aim_at[i],
                        ring[0],
                        float(ring[1][i]),
                        min(ROUNDABOUT_LOOKAHEAD * vmax, float(ring[1][i])),
                    )
                    if w is not None:
                        via[i] = w
            # sequential planning: the others' latest trajectories (new plans once made)
            latest = P.copy() if P is not None and scheme == "safe" and sequential else None
            # 5. solve (or fall back), leaders first; 6. predict
            rec = log.next()  # this step's row of the log, filled in place
            U_app, Ue_app = rec["u"], rec["u_e"]
            plans, ppos = rec["plans"], rec["predicted_positions"]
            nc, st, md, tsolve = rec["n_constraints"], rec["status"], rec["mode"], rec["solve_time"]
            for r in order:
                i = r.idx
                if r.is_leader:
                    xd_traj = np.broadcast_to(r.goal, (N + 1, n_dim))
                    u_d = r.u_d_const
                else:
                    xd_traj = ppos[r.leader_idx]
                    u_d = U_app[r.leader_idx]
                slots = None
                if dets_by.get(i):
                    slots = _slots(
                        r,
                        dets_by[i],
                        xd_traj,
                        formation.r_min,
                        S,
                        N,
                        n_dim,
                        k,
                        ids,
                        coll_log,
                        events,
                    )
                    nc[i] = slots.n_active
                try:
                    if P is None:
                        out = robot_step(
                            r.mpc,
                            e_fed[i],
                            memory[i],
                            k=k,
                            hold_input=u_d,
                            collision=slots,
                            first=k == 0,
                        )
                    else:
                        e_i, xd_i, ctrl = e_fed[i], xd_traj, r.mpc
                        if r.relaxed is not None and (turning[i] or np.isfinite(via[i]).all()):
                            # aim at its escape point (or the right-hand side step), or at
                            # its roundabout point: the same error dynamics with a shifted
                            # goal, and no terminal set
                            aim = aside[i] if turning[i] else via[i]
                            if turning[i] and not (DEADLOCK_ESCAPE and np.isfinite(aim).all()):
                                e_i = _sidestep(e_fed[i], specs[i].e_s, formation.r_min)
                            else:
                                e_i = e_fed[i] + aim - (xd_traj[0] - specs[i].e_s)
                            xd_i = xd_traj + (e_i - e_fed[i])
                            ctrl = r.relaxed
                            if still[i]:
                                # its aim stands still (it does not move on with the leader's
                                # predicted path), held by the input that holds that point
                                xd_i = np.broadcast_to(xd_i[0], xd_i.shape)
                                u_d = _leader_hold_input(formation, xd_i[0])
                        # the committed trajectory's fallback: in the still aim's frame for a
                        # detached follower or a robot giving way, else in the leader's
                        fb = None
                        if scheme == "safe":
                            fb = (
                                _committed_fallback(P[i], xd_i, e_i, A, B)
                                if still[i]
                                else _committed_fallback(P[i], xd_traj, e_fed[i], A, B)
                            )
                        rows = safe_rows(
                            P,
                            i,
                            xd_i,
                            formation.r_min,
                            obstacles,
                            k=k,
                            turning=turning,
                            turn=DEADLOCK_TURN,
                            pairs=scheme == "safe",
                            latest=latest,
                            commit=Nc,
                            bias=PASS_RIGHT if scheme == "safe" else 0.0,
                            ahead=ahead,
                        )
                        out, nc[i] = _solve_with_rows(
                            ctrl, r.relaxed, rows, slots, e_i, memory[i], k, u_d, fb, S, reach
                        )
                        if still[i] and out.E is not None:
                            out = replace(out, E=out.E - (xd_i - xd_traj))  # any mode
                        elif e_i is not e_fed[i] and out.E is not None and out.mode != "committed":
                            out = replace(out, E=out.E - (e_i - e_fed[i]))
                except InfeasibleError as exc:
                    raise InfeasibleError(f"robot {r.id} ({specs[i].role}): {exc}") from None
                memory[i] = out.memory
                if out.event is not None:
                    events.append(SimEvent(k, r.id, *out.event))
                tsolve[i] = out.solution.solve_time
                st[i] = out.status
                md[i] = out.mode
                U_app[i] = np.asarray(u_d, dtype=float) - out.u_e
                # logged in the leader's frame, u = u_L − u_e, or a leader's, u = u_d − u_e
                # (a robot with a still aim planned in that aim's frame)
                if still[i]:
                    Ue_app[i] = (r.u_d_const if r.is_leader else U_app[r.leader_idx]) - U_app[i]
                else:
                    Ue_app[i] = out.u_e
                plans[i] = out.E if out.E is not None else _held_errors(A, xd_traj, e_fed[i], N)
                ppos[i] = xd_traj - plans[i]
                if latest is not None:
                    latest[i] = commitment(ppos[i], Nc)
            e_pred = plans[:, 1, :].copy()
            paths_prev = ppos
            # 7. move
            if plant is None:
                x = x @ A.T + U_app @ B.T
            else:
                x = np.array(plant.advance(k, U_app.copy()), dtype=float)
            X.append(x.copy())
            rec["measured"][:] = e_meas
            rec["fed"][:] = e_fed
            rec["trigger"][:] = feed
            rec["deviation"][:] = dev
            log.commit(time.perf_counter() - t_step)
            if T_fixed is None or progress:
                e_next = desired_now(x) - x
                n_in = sum(
                    bool(r.sets.Omega.contains(e_next[r.idx], tol=MEMBER_TOL)) for r in robots
                )
                bar.update(1, converged=f"{n_in}/{n}")
            if T_fixed is None:
                settled = settled + 1 if n_in == n else 0
                if settled >= SETTLE_STEPS and k + 1 > last_pert:
                    break
    Etrue.append(desired_now(x) - x)
    T = len(log)
    return SimResult(
        name=formation.name,
        source=formation.source,
        horizon=N,
        h=float(formation.h) if formation.h is not None else 1.0,
        r=formation.r,
        r_min=formation.r_min,
        rho=formation.rho,
        collision=scheme != "off",
        collision_slots=S if scheme != "off" else 0,
        noise_std=sigma,
        trigger_name=type(trig).__name__,
        ids=_ro(np.array(ids, dtype=np.int64)),
        roles=_ro(np.array([rb.role for rb in specs], dtype=np.str_)),
        leaders=_ro(np.array([rb.leader for rb in specs], dtype=np.int64)),
        groups=_ro(np.array([rb.group for rb in specs], dtype=np.int64)),
        goals=_ro(goal_arr),
        e_s=_ro(np.array([rb.e_s for rb in specs], dtype=float)),
        positions=_ro(np.array(X)),
        errors=_ro(np.array(Etrue)),
        measured=log.array("measured"),
        fed=log.array("fed"),
        u=log.array("u"),
        u_e=log.array("u_e"),
        plans=log.array("plans"),
        predicted_positions=log.array("predicted_positions"),
        n_constraints=log.array("n_constraints"),
        status=log.array("status", np.str_),
        mode=log.array("mode", np.str_),
        solve_time=log.array("solve_time"),
        trigger=log.array("trigger"),
        deviation=log.array("deviation"),
        trigger_statistic=_ro(_pad_rows(log.statistics, T)),
        step_time=log.array("step_time"),
        perturbations=tuple(applied),
        remark3=tuple(remark3),
        collisions=tuple(coll_log),
        events=tuple(events),
        omegas=tuple(r.sets.Omega for r in robots),
        theta1s=tuple(r.sets.theta1 for r in robots),
        wall_time=time.perf_counter() - t_run,
        avoidance=scheme,
        obstacles=obstacles,
        roundabout=None if ring is None else (float(ring[0][0]), float(ring[0][1])),
    )


#: Rounds of constraint generation per robot and step (solve, add the violated rows).
_ROUNDS: int = 4


def _solve_with_rows(
    mpc: FiniteTimeMPC,
    relaxed: FiniteTimeMPC | None,
    rows: Rows,
    base: Any,
    e: FloatArray,
    mem: Memory,
    k: int,
    u_d: FloatArray,
    fb: tuple[FloatArray, FloatArray] | None,
    S: int,
    reach: FloatArray,
) -> tuple[Any, int]:
    """Phase 5 with the safe scheme's rows (and/or obstacle rows): constraint generation.

    Only rows that can be violated (committed margin below the reach) are candidates; the
    tightest fill the per-step slots, the plan is checked against every candidate, violated
    ones are added and the problem solved again. A plan is used only if it keeps every
    candidate. When the finite-time problem cannot, the ``relaxed`` one (no terminal
    constraint, mode "relaxed") is tried the same way; otherwise the robot falls back (its
    committed trajectory under "safe").
    """
    nb = base.n_active if base is not None else 0
    if k == 0:
        mpc.first_solve(e, collision=base)  # Theorem 1's hypothesis e[0] ∈ Θ_N
    live = np.flatnonzero(rows.margin < reach[rows.step])
    live = live[np.argsort(rows.margin[live], kind="stable")]
    Kj = mpc.K
    out, why, used = None, "", nb
    for ctrl in (mpc, relaxed):
        if ctrl is None:
            continue
        count = np.zeros(mpc.N + 1, dtype=np.int64)
        active: list[int] = []
        for rr in live:  # the tightest rows first, at most half the slots of each step
            if count[rows.step[rr]] < max(1, Kj // 2):
                active.append(int(rr))
                count[rows.step[rr]] += 1
        for _ in range(_ROUNDS):
            a = np.array(active, dtype=np.int64)
            out = robot_step(
                ctrl,
                e,
                mem,
                k=k,
                hold_input=u_d,
                collision=base,
                step_rows=(rows.step[a], rows.g[a], rows.c[a]),
                fallback=fb,
            )
            used = nb + len(active)
            if out.mode != "mpc":
                why = f"MPC status {out.status!r}"
                break
            assert out.E is not None  # an "mpc" step has a plan
            v = rows.violation(out.E)[live] if len(live) else np.zeros(0)
            bad = [int(live[j]) for j in np.argsort(-v) if v[j] > ROW_TOL]
            bad = [b for b in bad if b not in active]
            if not bad:
                if ctrl is relaxed:
                    out = replace(out, mode="relaxed", memory=replace(out.memory, mode="relaxed"))
                return out, used
            added = 0
            for b in bad:
                if count[rows.step[b]] < Kj:
                    active.append(b)
                    count[rows.step[b]] += 1
                    added += 1
            if added == 0:
                why = f"its half-spaces do not fit in {Kj} slots per step"
                break
        else:
            why = f"its half-spaces were still violated after {_ROUNDS} rounds"
    assert out is not None
    return fall_back(mpc, e, mem, out.solution, k=k, hold_input=u_d, fallback=fb, why=why), used


def _committed_fallback(
    Pi: FloatArray, xd: FloatArray, e: FloatArray, A: FloatArray, B: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """A robot's fallback under "safe": the input that takes it to its committed next
    position, and the errors of its committed trajectory (``e = x_d − P``)."""
    E = xd - Pi
    E[0] = e
    u_e = np.linalg.solve(B, E[1] - A @ e)
    return u_e, E


def _warn_target_conflicts(formation: Formation) -> None:
    """Warn (once per run) when two groups' target regions come closer than r_min."""
    found = target_conflicts(formation)
    if found:
        more = f" ({len(found) - 1} more such pairs)" if len(found) > 1 else ""
        warnings.warn(
            TargetConflictWarning(f"{found[0].describe(formation.r_min)}{more}"), stacklevel=3
        )


def detached_followers(
    e: FloatArray, e_s: FloatArray, leader: NDArray[np.bool_], r_min: float
) -> NDArray[np.bool_]:
    """The followers that head for their final slot (:data:`FOLLOWER_FAR`): those farther
    than ``FOLLOWER_FAR · r_min`` from their slot, ``‖e − e_s‖``; never a leader, and none
    when ``FOLLOWER_FAR <= 0`` (the rule off).

    Parameters
    ----------
    e, e_s : ndarray (n, d)
        Each robot's error now and its steady error.
    leader : bool array (n,)
        Which robots lead their group.
    r_min : float
        The pair distance the threshold is counted in.

    Examples
    --------
    >>> e = np.array([[5.0, 0.0], [1.0, 0.0], [5.0, 0.0]])
    >>> detached_followers(e, np.zeros((3, 2)), np.array([False, False, True]), 0.4)
    array([ True, False, False])
    """
    gap = np.linalg.norm(np.asarray(e, dtype=float) - np.asarray(e_s, dtype=float), axis=1)
    return ~np.asarray(leader, dtype=bool) & (gap > FOLLOWER_FAR * r_min) & (FOLLOWER_FAR > 0)


def _check_separated(x0: FloatArray, ids: list[int], r_min: float) -> None:
    """The safe scheme's guarantee starts from a start with every pair >= r_min apart."""
    pairs = close_pairs(x0, r_min)
    if len(pairs):
        a, b = pairs[0]
        raise InfeasibleError(
            f"avoidance: robots {ids[a]} and {ids[b]} start "
            f"{math.dist(x0[a], x0[b]):.4g} apart, closer than r_min = "
            f"{r_min:g}: no scheme can keep that pair apart (the safe "
            f"scheme's guarantee starts from a separated start)"
        )


def _escape_point(
    x: FloatArray, i: int, target: FloatArray, r_min: float, *, from_contact: bool = True
) -> FloatArray:
    """Where a stuck robot ``i`` heads for: of the points at 2, 4 and 6 r_min around it
    (24 directions) whose straight way from it comes no nearer to any other robot than
    1.1 r_min, or than that robot is now if it is nearer, the one nearest its target; of
    those within ``0.1·r_min`` of that, the one farthest to its right (two robots head on
    both turn right, and pass). None: the right-hand side step.

    ``from_contact=False`` (:data:`ESCAPE_FROM_CONTACT`): a way must keep 1.1 r_min from
    every robot all along, and the first nearest point is taken. A robot pressed against a
    neighbour (closer than 1.1 r_min, as robots stuck in a crowd are) then never has a way,
    so it always took the side step."""
    p = x[i]
    others = np.delete(x, i, axis=0)
    need = np.full(len(others), 1.1 * r_min)
    if from_contact:
        need = np.minimum(need, np.linalg.norm(others - p, axis=1))
    ang = 2 * np.pi * np.arange(24) / 24
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    cands = []
    for rad in (2.0, 4.0, 6.0):
        for q in p + rad * r_min * dirs:
            seg = q - p
            t = np.clip(((others - p) @ seg) / float(seg @ seg), 0.0, 1.0)
            if (np.linalg.norm(others - (p + t[:, None] * seg), axis=1) >= need).all():
                cands.append(q)
    if not cands:  # the side step, as an offset from the robot (e − e_s = target − p)
        return p + _sidestep(target - p, np.zeros_like(p), r_min)
    Q = np.array(cands)
    dq = np.linalg.norm(Q - target, axis=1)
    if not from_contact:
        return Q[int(np.argmin(dq))]
    g = target - p
    right = np.array([g[1], -g[0]]) / max(float(np.linalg.norm(g)), np.finfo(float).tiny)
    near = dq <= dq.min() + 0.1 * r_min
    return Q[near][int(np.argmax((Q[near] - p) @ right))]


def _sidestep(e: FloatArray, e_s: FloatArray, r_min: float) -> FloatArray:
    """The error of a point ``DEADLOCK_SIDESTEP·r_min`` to the robot's right (facing its
    target, which is where the error ``e_s`` would be): ``e' = e_s + s·right``."""
    g = e - e_s
    ng = float(np.linalg.norm(g))
    if ng == 0.0:
        return e
    right = np.array([g[1], -g[0]]) / ng
    return e_s + DEADLOCK_SIDESTEP * r_min * right - 0.5 * DEADLOCK_SIDESTEP * r_min * g / ng


def _deadlocked(
    X: list[FloatArray],
    Etrue: list[FloatArray],
    k: int,
    robots: list[_Robot],
    es: FloatArray,
    r_min: float,
    window: int = DEADLOCK_WINDOW,
    *,
    inside: Sequence[NDArray[np.bool_]] | None = None,
) -> NDArray[np.bool_]:
    """Robots outside Ω_e at every state of the last ``window`` steps (at the last one
    only unless :data:`DEADLOCK_WHOLE_WINDOW`) that neither moved nor came closer to their
    steady error by DEADLOCK_MOVE·r_min over them (a follower that waits while its leader
    closes the gap is progressing, not stuck). ``inside``: which robots are in Ω_e at each
    state ``0..k``, when the caller has it (else computed from ``Etrue``)."""
    moved = np.linalg.norm(X[k] - X[k - window], axis=1)
    then = np.linalg.norm(Etrue[k - window] - es, axis=1)
    now = np.linalg.norm(Etrue[k] - es, axis=1)
    states = range(k - window, k + 1) if DEADLOCK_WHOLE_WINDOW else range(k, k + 1)
    if inside is None:
        member = [
            np.array([r.sets.Omega.contains(Etrue[t][r.idx], tol=MEMBER_TOL) for r in robots])
            for t in states
        ]
    else:
        member = [inside[t] for t in states]
    out = ~np.any(member, axis=0)
    small = DEADLOCK_MOVE * r_min
    return out & (moved < small) & (then - now < small)


def _relocate(
    x: FloatArray,
    due: Iterable[Perturbation],
    pos_of: dict[int, int],
    robots: list[_Robot],
    followers_of: dict[int, list[int]],
    k: int,
    applied: list[Perturbation],
    events: list[SimEvent],
) -> list[int]:
    """Phase 1: move the relocated robots (in place); the robots whose error changed."""
    touched: list[int] = []
    for p in due:
        i = pos_of[p.robot]
        x[i] += np.asarray(p.displacement)
        applied.append(p)
        events.append(
            SimEvent(
                k, p.robot, "perturbation", f"displaced by {list(np.round(p.displacement, 6))}"
            )
        )
        touched.append(i)
        if robots[i].is_leader:
            touched.extend(followers_of[i])
    return sorted(set(touched))


def _trigger(
    trig: Any, k: int, e_meas: FloatArray, e_pred: FloatArray, log: _Log
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Phase 3: the deviations and the AMS decision (True = feed the measurement)."""
    n = e_meas.shape[0]
    if k == 0:  # no prediction yet: every robot is fed its measurement
        return np.full(n, np.nan), np.ones(n, dtype=bool)
    dev = np.linalg.norm(e_meas - e_pred, axis=1)
    feed = np.asarray(trig.update(dev), dtype=bool)
    stat = getattr(trig, "last_statistic", None)
    log.statistics.append(
        np.atleast_1d(np.asarray(stat, dtype=float)).ravel() if stat is not None else np.zeros(0)
    )
    if feed.shape != (n,):
        raise DimensionError(
            f"trigger.update: expected a bool array of shape ({n},), got shape {feed.shape}"
        )
    return dev, feed


def _slots(
    r: _Robot,
    dets: list[Detection],
    xd_traj: FloatArray,
    r_min: float,
    S: int,
    N: int,
    n_dim: int,
    k: int,
    ids: list[int],
    coll_log: list[CollisionRecord],
    events: list[SimEvent],
) -> Any:
    """Phase 4 for one robot: its half-spaces, the S nearest in slots, and their records.

    The arithmetic of :func:`segsets.collision.constraint` and :func:`~segsets.collision.
    to_slots`, operation for operation (so the same bits), without their argument checks:
    the detections come from :func:`~segsets.collision.detect` on checked paths.
    """
    ranked = sorted(dets, key=lambda d: (d.distance, d.neighbour))
    kept = []
    G = np.zeros((S, N, n_dim))
    c = np.ones(S)
    for s_, d in enumerate(ranked[:S]):
        q = np.asarray(d.neighbour_position, dtype=float)
        b = np.asarray(d.position, dtype=float) - q
        dist = float(np.linalg.norm(b))
        if dist > 0.0:
            nrm = b / dist
        else:  # coincident: the tie direction of constraint(), ±e_1 by index order
            nrm = np.zeros(n_dim)
            nrm[0] = 1.0 if d.robot < d.neighbour else -1.0
        nrm = nrm / np.linalg.norm(nrm)
        cs = float(nrm @ (xd_traj[d.step] - q)) - r_min
        hs = HalfSpace(tuple(nrm.tolist()), cs)
        kept.append(CollisionConstraint(d, hs))
        G[s_, d.step - 1] = hs.g
        c[s_] = cs
        coll_log.append(
            CollisionRecord(
                k, r.id, ids[d.neighbour], d.step, d.distance, d.neighbour_position, hs.g, cs
            )
        )
    G.setflags(write=False)
    c.setflags(write=False)
    sl = CollisionSlots(G, c, tuple(kept), len(ranked) - len(kept))
    if sl.dropped:
        events.append(
            SimEvent(
                k,
                r.id,
                "slots_dropped",
                f"{sl.dropped} farther constraint(s) did not fit in {S} slots",
            )
        )
    return sl


def _held_errors(A: FloatArray, xd_traj: FloatArray, e0: FloatArray, N: int) -> FloatArray:
    """Predicted errors of a robot holding still: ``u = 0``, ``x[j+1] = A x[j]``."""
    xs = np.empty((N + 1, e0.shape[0]))
    xs[0] = xd_traj[0] - e0
    for jj in range(N):
        xs[jj + 1] = A @ xs[jj]
    E = xd_traj - xs
    E[0] = e0
    return E


def _detections(paths: FloatArray, r_min: float, mode: str, timing: str) -> list[Detection]:
    """Detections on the previous step's predicted positions (see :func:`simulate`).

    ``mode="robot"``: :func:`segsets.collision.detect` (robot i's first conflict step
    k_c,i and every neighbour closer than r_min at that step). ``mode="pair"``: for every
    pair its own first conflict step. ``timing="derived"`` moves each constraint from
    e_i[k_c|k] to e_i[k_c−1|k] (when k_c >= 2), the time of the frozen neighbour.
    """
    if mode == "robot":
        dets = detect(paths, r_min)
    else:
        first: dict[tuple[int, int], Detection] = {}
        for j in range(1, paths.shape[1]):
            pts = paths[:, j]
            for a, b in close_pairs(pts, r_min).tolist():
                if (a, b) in first:
                    continue
                dist = math.dist(pts[a], pts[b])
                pa, pb = tuple(pts[a].tolist()), tuple(pts[b].tolist())
                first[(a, b)] = Detection(a, b, j, dist, pa, pb)
                first[(b, a)] = Detection(b, a, j, dist, pb, pa)
        dets = sorted(first.values(), key=lambda d: (d.robot, d.neighbour))
    if timing == "derived":
        dets = [replace(d, step=d.step - 1) if d.step >= 2 else d for d in dets]
    return dets


def _pad_rows(rows: list[FloatArray], T: int) -> FloatArray:
    """Stack per-step statistics of steps 1..T−1 into (T, s), NaN-padded (row 0 all NaN)."""
    s = max((len(r) for r in rows), default=0)
    out = np.full((T, s), np.nan)
    for k, r in enumerate(rows, start=1):
        out[k, : len(r)] = r
    return out


def _remark3(r: _Robot, system: Any, e: FloatArray, N: int, k: int) -> Remark3Check:
    """Remark 3: ``min_steps(e) <= N`` for the relocated error (Θ_1..Θ_N cached per robot)."""
    if r.theta_seq is None:
        r.theta_seq = controllable_sets(system, r.sets.Omega, N)
    try:
        s: int | None = int(min_steps(system, r.sets.Omega, e, K=N, sets=r.theta_seq).steps)
    except SegsetsError:
        s = None
    return Remark3Check(k, r.id, tuple(float(v) for v in e), s, s is not None)
