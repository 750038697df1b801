r"""Collision avoidance with a closed-loop guarantee: the ``safe`` scheme, and obstacles.

Three schemes are offered by :func:`segsets.sim.simulate` (``avoidance=``):

``"paper"``
    Sec. III-C as printed (with the sign of (10) corrected, :mod:`segsets.collision`): one
    linearised half-space on the predicted error at the first predicted conflict. It does
    **not** keep pairs apart in closed loop (``verification/test_closed_loop_collisions.py``).
``"safe"``
    The scheme of this module (below). Every robot is constrained over its **whole**
    horizon by separating half-spaces from the other robots' trajectories, and its
    fallback follows its own committed trajectory, which those half-spaces already keep
    apart. The robots plan in turn, each keeping the whole margin from the others'
    latest trajectories (``planning = "sequential"``, the default), or all at once with
    the margin split between the two robots of a pair (``"simultaneous"``).
``"off"``
    No avoidance.

The committed trajectory
------------------------
At step ``k`` the committed trajectory of robot ``i`` is what it would do if it never
solved again: the positions its last step predicted, shifted by one,
``P_i(k+j) = x_i[j+1|k−1]`` for ``j = 0 … N−1``, then held, ``P_i(k+N) = x_i[N|k−1]``
(:func:`committed`). At ``k = 0`` it is the start, held. Its first point is the robot's
position now (nominal dynamics).

Only the first ``N_c`` steps of a plan are committed (``[avoidance] commit``, default
:data:`segsets.sim.SAFE_COMMIT` = 4, at most N): ``P_i(k+j) = x_i[min(j+1, N_c)|k−1]``, the
plan up to ``N_c`` and then held (:func:`commitment`). The pair rows below constrain a new
plan at ``j = 1 … N_c``; its later steps steer the robot toward its goal but reserve no room,
and the row at ``N_c`` keeps the two held points apart ever after. Measured on
``benchmarks/avoidance.py``'s formations (README), committing the whole horizon reserved so
much room that robots were pinned to their old held points: every robot of a crowd planned
tight around the others' reservations, each step, and a robot whose plan left its own held
point was pushed back to it (3 of 12 development formations did not converge in 150 steps;
all did with ``N_c = 4`` and the right-hand rule of :func:`safe_rows`, ``bias``).

A **roundabout** (``[avoidance] roundabout``; by default ``"crowded"``, open only where many
robots' ways meet, :func:`crossing_count`) is a traffic rule on top:
a robot whose straight way passes near a centre heads for a point on its counter-clockwise
way around it (:func:`roundabout_point`), so that robots swapping sides through one point
circulate instead of meeting in the middle. It moves only the point the MPC aims at, never
a half-space or a fallback, so the guarantee below holds with it as without it. So do two
more rules of :func:`segsets.sim.simulate` that move only aims: a follower far from its slot
heads for its final slot (:data:`segsets.sim.FOLLOWER_FAR`), and a robot parked on its
target steps off the way of a robot passing it (:func:`give_way_points`,
:data:`segsets.sim.GIVE_WAY`).

The half-spaces (for the single-integrator position model ``x⁺ = x + B u``, ``B``
invertible)
---------------------------------------------------------------------------------------
For every pair ``{i, l}`` and every ``j = 1 … N_c`` let ``d = P_i(k+j) − P_l(k+j)``,
``n = d/‖d‖`` and ``m`` the midpoint. Robot ``i`` must keep ``nᵀ(x_i[j|k] − m) >= r/2`` and
robot ``l`` the mirror image, with ``r = r_min`` plus a tiny margin
(:data:`~segsets.tolerance.SAFETY_MARGIN`, so that solver rounding never costs the exact
certificate). If both hold, ``nᵀ(x_i − x_l) >= r``, so ``‖x_i − x_l‖ >= r`` — whatever the two
robots decide **at the same step**, because both use the same hyperplane. For an obstacle
``O`` with clearance ``c``, let ``o`` be the point of ``O(k+j)`` closest to ``P_i(k+j)`` and
``n`` the unit vector from ``o`` to it: robot ``i`` keeps ``nᵀ(x_i[j|k] − o) >= c``, which
gives ``dist(x_i, O(k+j)) >= c`` since ``O(k+j)`` lies behind its supporting line at ``o``.

**Sequential planning** (the default) keeps the whole margin instead. The robots plan
in a fixed order (leaders first, so that a follower sees its leader's new plan); robot
``i``'s *latest* view of robot ``l`` is ``L_l``: ``l``'s new plan if ``l`` has already
planned at this step, else its committed trajectory. Robot ``i`` keeps
``nᵀ(x_i[j|k] − L_l(k+j)) >= r`` with ``n = (P_i − L_l)/‖P_i − L_l‖``, so
``‖x_i − L_l‖ >= r``. Before each robot plans the latest trajectories are pairwise ``>= r``
apart (they start as the committed ones, and each robot replaces its own by a plan that
keeps its rows, or keeps it), so its committed trajectory keeps all its rows, and after
the last robot every pair of new plans is separated. The split rule gives each robot of a
close pair half the slack; the sequential rule gives the first all of it, and the second
the room the first's new plan leaves. On a leader pushing its own follower ahead of it
the split rule caps the pair's speed at half the gap's slack per step (the numbers of
``benchmarks/avoidance.py`` for both rules are in the README). The price is
an order: on a real fleet, robots within reach of each other must plan in turn (rounds
of a colouring of the neighbour graph), where the split rule needs one exchange per step.

With ``x_i[j|k] = x_d,i[j|k] − e_i[j|k]`` each is one affine row on ``e_i[j|k]``
(:class:`Rows`), a slot of the MPC (10)/(11).

What it guarantees (proved in ``verification/test_safe_avoidance.py``)
---------------------------------------------------------------------
Assume nominal dynamics (no measurement noise, no relocation), obstacles that are
convex (discs and polygons) with known motion, and a start at which every pair is at
least ``r_min`` apart and every robot at least its clearance from every obstacle. Then at
every sampled step every pair is ``>= r_min`` apart and every robot ``>= clearance`` from
every static obstacle, by induction on ``k``: each robot either follows a plan that keeps
its half-spaces, or its committed trajectory, and committed trajectories are separated
(they were a step's plans, or committed trajectories, of the step before) — under either
way of planning. A committed
trajectory ends by holding still, so a **moving** obstacle is avoided while robots
plan, but nothing can stop a moving obstacle from running into a robot that holds still.

Outside the assumption, a pair that a relocation left closer than ``r_min`` gets rows that keep
its committed distance instead of ``r`` (no plan could reach ``r`` in one step, and with
``N_c < N`` falling back means holding still for good): the pair can then only move apart,
until it is ``r_min`` apart again (``test_a_pair_relocated_below_r_min_moves_apart_...``).

Between samples the robots move on straight segments, and the bound degrades gracefully:
if every robot moves at most ``δ`` per step, a pair ``>= r`` apart at both ends of a step
is ``>= sqrt(r² − δ²)`` apart throughout it (:func:`between_samples`; the chord of a
circle of radius ``r`` of length ``2δ``). Raising ``r`` to ``sqrt(r_min² + δ²)`` keeps
``r_min`` at all times.

With ``N_c = N`` leaders keep their finite-time convergence: the shifted plan with the
held last point (``u_e = 0 ∈ Φ``) is feasible for the new half-spaces and the terminal
set, so the argument of Theorem 1 goes through unchanged. With ``N_c < N`` that shifted
plan's step ``N_c`` was not committed, so others may have planned through it, and a leader
whose finite-time problem becomes infeasible plans with the relaxed MPC (below) or follows
its committed trajectory; the collision guarantee is unchanged. A follower's positions depend on its
leader's new plan, so its constrained problem can be infeasible; it then follows its
committed trajectory, which is collision-free. **Deadlock** — robots that stop making
progress outside Ω_e, each waiting for the other — is possible in every scheme of this
family; :func:`segsets.sim.simulate` detects it (no progress over a window) and reports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets.errors import DimensionError, ParameterError
from segsets.tolerance import SAFETY_MARGIN

__all__ = [
    "AVOIDANCE_SCHEMES",
    "ROUNDABOUT_ENTER",
    "Obstacle",
    "Rows",
    "SafetyCertificate",
    "between_samples",
    "certify_safety",
    "commitment",
    "committed",
    "crossing_count",
    "give_way_points",
    "roundabout_point",
    "safe_rows",
]

FloatArray = NDArray[np.float64]

#: The schemes :func:`segsets.sim.simulate` accepts.
AVOIDANCE_SCHEMES = ("paper", "safe", "off")


# ------------------------------------------------------------------------ obstacles


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A convex obstacle (a disc or a polygon) with a known motion and a clearance.

    The shape is given relative to a reference point whose position at (possibly
    fractional) step ``t`` interpolates ``waypoints`` linearly and is constant before the
    first and after the last one (a static obstacle has one waypoint).

    Attributes
    ----------
    name : str
    kind : {"disc", "polygon"}
    clearance : float
        The distance every robot keeps from it (> 0).
    radius : float
        Disc only (> 0).
    vertices : ndarray (p, 2)
        Polygon only: the vertices relative to the reference point, counter-clockwise.
    waypoints : ndarray (w, 3)
        Rows ``(t, x, y)``, ``t`` in steps, increasing.
    """

    name: str
    kind: str
    clearance: float
    radius: float
    vertices: FloatArray
    waypoints: FloatArray

    @staticmethod
    def disc(
        center: ArrayLike,
        radius: float,
        *,
        clearance: float,
        name: str = "disc",
        waypoints: ArrayLike | None = None,
    ) -> Obstacle:
        """A disc of ``radius`` at ``center`` (static unless ``waypoints`` are given).

        Parameters
        ----------
        center : array_like, shape (2,)
            Centre at the first waypoint (the reference point).
        radius : float
            Radius (> 0).
        clearance : float
            The distance every robot keeps from the disc (> 0).
        name : str
            Name used in messages, logs and figures.
        waypoints : array_like, shape (w, 3), optional
            Rows ``(t, x, y)`` of the centre's motion, ``t`` in steps, increasing.
        """
        c = _point("center", center)
        r = _pos("radius", radius)
        wp = _waypoints(waypoints, c)
        return Obstacle(name, "disc", _pos("clearance", clearance), r, np.zeros((0, 2)), wp)

    @staticmethod
    def polygon(
        vertices: ArrayLike,
        *,
        clearance: float,
        name: str = "polygon",
        waypoints: ArrayLike | None = None,
    ) -> Obstacle:
        """A convex polygon with these (absolute) ``vertices`` at its first waypoint.

        Parameters
        ----------
        vertices : array_like, shape (p, 2)
            The polygon's vertices, p >= 3, every one extreme (either orientation).
        clearance : float
            The distance every robot keeps from the polygon (> 0).
        name : str
            Name used in messages, logs and figures.
        waypoints : array_like, shape (w, 3), optional
            Rows ``(t, x, y)`` of the vertices' centroid, ``t`` in steps, increasing.
        """
        from shapely.geometry import MultiPoint

        V = np.asarray(vertices, dtype=float)
        if V.ndim != 2 or V.shape[1] != 2 or len(V) < 3 or not np.all(np.isfinite(V)):
            raise DimensionError(
                f"{name}: vertices: expected at least 3 finite points (x, y), got shape {V.shape}"
            )
        hull = MultiPoint([tuple(p) for p in V]).convex_hull
        if hull.geom_type != "Polygon" or hull.area <= 0:
            raise DimensionError(f"{name}: vertices: the polygon has no area")
        H = np.asarray(hull.exterior.coords)[:-1]
        if len(H) != len(V):
            raise ParameterError(
                f"{name}: vertices: expected a convex polygon; "
                f"{len(V) - len(H)} of its {len(V)} vertices are not extreme"
            )
        H = H[::-1] if _signed_area(H) < 0 else H  # counter-clockwise
        ref = H.mean(axis=0)
        wp = _waypoints(waypoints, ref)
        return Obstacle(name, "polygon", _pos("clearance", clearance), 0.0, H - ref, wp)

    def reference(self, t: float | FloatArray) -> FloatArray:
        """Position of the reference point at step(s) ``t``."""
        w = self.waypoints
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, w[:, 0], w[:, 1]), np.interp(t, w[:, 0], w[:, 2])], axis=-1)

    @property
    def moving(self) -> bool:
        return len(self.waypoints) > 1

    def closest_point(self, p: ArrayLike, t: float) -> FloatArray:
        """The point of the obstacle at step ``t`` closest to ``p``."""
        return self._closest(np.asarray(p, dtype=float)[None], self.reference(t)[None])[0]

    def support(self, n: ArrayLike, t: float) -> float:
        """``max over y in the obstacle at step t of n · y``."""
        return float(self._support(np.asarray(n, dtype=float)[None], self.reference(t)[None])[0])

    def distance(self, p: ArrayLike, t: float) -> float:
        """Euclidean distance from ``p`` to the obstacle at step ``t`` (0 inside)."""
        p = np.asarray(p, dtype=float)
        c = self.reference(t)
        if self.kind == "disc":
            return max(0.0, float(np.hypot(*(p - c))) - self.radius)
        V = self.vertices + c
        if _inside_polygon(p, V):
            return 0.0
        return float(np.hypot(*(p - _closest_on_polygon(p, V))))

    # row by row, with the reference points ``c`` (r, 2) known: safe_rows computes them once
    # for all of an obstacle's rows, and the methods above are the case r = 1

    def _closest(self, p: FloatArray, c: FloatArray) -> FloatArray:
        """The point of the obstacle (reference ``c[k]``) closest to each ``p[k]``, (r, 2)."""
        if self.kind == "disc":
            d = p - c
            nd = np.hypot(d[:, 0], d[:, 1])
            at_c = nd == 0.0  # any boundary point will do: (radius, 0) from the centre
            return np.where(
                at_c[:, None],
                c + np.array([self.radius, 0.0]),
                c + self.radius * d / np.where(at_c, 1.0, nd)[:, None],
            )
        return _closest_on_polygons(p, self.vertices[None] + c[:, None])

    def _support(self, n: FloatArray, c: FloatArray) -> FloatArray:
        """``max over y in the obstacle (reference c[k]) of n[k] · y``, (r,)."""
        if self.kind == "disc":
            return _dots(n, c) + self.radius * np.hypot(n[:, 0], n[:, 1])
        V = self.vertices[None] + c[:, None]
        return np.max((V @ n[:, :, None])[..., 0], axis=1)  # ``V @ n`` per row, same bits

    def _away(self, p: FloatArray, c: FloatArray) -> FloatArray:
        """Unit normals pointing from the obstacle (reference ``c[k]``) to each ``p[k]``:
        from the closest point to ``p``, reversed for a point inside, ``(1, 0)`` for a point
        on the boundary."""
        v = p - self._closest(p, c)
        nv = np.hypot(v[:, 0], v[:, 1])
        if self.kind == "disc":
            d = p - c
            inside = np.hypot(d[:, 0], d[:, 1]) - self.radius <= 0.0
        else:  # inside, or on the boundary (distance 0)
            inside = _inside_polygons(p, self.vertices[None] + c[:, None]) | (nv <= 0.0)
        flat = nv <= 0
        v = np.where(flat[:, None], np.array([1.0, 0.0]), v)
        nv = np.where(flat, 1.0, nv)
        return v / nv[:, None] * np.where(inside, -1.0, 1.0)[:, None]

    def outline(self, t: float, *, n: int = 64) -> FloatArray:
        """Points of the boundary at step ``t`` (for figures)."""
        c = self.reference(t)
        if self.kind == "disc":
            a = np.linspace(0, 2 * math.pi, n)
            return c + self.radius * np.column_stack([np.cos(a), np.sin(a)])
        return np.vstack([self.vertices, self.vertices[:1]]) + c


def _signed_area(V: FloatArray) -> float:
    x, y = V[:, 0], V[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _dots(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise ``a · b`` of (r, 2) arrays."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]


def _inside_polygons(p: FloatArray, V: FloatArray) -> NDArray[np.bool_]:
    """Each point ``p[k]`` (r, 2) in its counter-clockwise polygon ``V[k]`` (r, m, 2),
    boundary included."""
    e = np.roll(V, -1, axis=1) - V
    w = p[:, None] - V
    return np.all(e[..., 0] * w[..., 1] - e[..., 1] * w[..., 0] >= 0, axis=1)


def _closest_on_polygons(p: FloatArray, V: FloatArray) -> FloatArray:
    """The point of each polygon ``V[k]`` (r, m, 2) closest to ``p[k]`` (r, 2); written out
    coordinate by coordinate (each sum is then of two products, in one order)."""
    a, b = V, np.roll(V, -1, axis=1)
    e = b - a
    w = p[:, None] - a
    t = np.clip(
        (w[..., 0] * e[..., 0] + w[..., 1] * e[..., 1])
        / (e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]),
        0.0,
        1.0,
    )
    q = a + t[..., None] * e
    dq = q - p[:, None]
    best = np.argmin(dq[..., 0] * dq[..., 0] + dq[..., 1] * dq[..., 1], axis=1)
    return q[np.arange(len(p)), best]


def _inside_polygon(p: FloatArray, V: FloatArray) -> bool:
    """``p`` (2,) in the counter-clockwise polygon ``V`` (m, 2), boundary included."""
    return bool(_inside_polygons(p[None], V[None])[0])


def _closest_on_polygon(p: FloatArray, V: FloatArray) -> FloatArray:
    """The point of the polygon ``V`` (m, 2) closest to ``p`` (2,)."""
    return _closest_on_polygons(p[None], V[None])[0]


def _point(name: str, x: ArrayLike) -> FloatArray:
    v = np.asarray(x, dtype=float)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise DimensionError(f"{name}: expected a finite point (x, y), got {x!r}")
    return v


def _pos(name: str, v: Any) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a positive number, got {v!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise ParameterError(f"{name}: expected a positive number, got {v!r}")
    return f


def _waypoints(w: ArrayLike | None, ref: FloatArray) -> FloatArray:
    if w is None:
        return np.array([[0.0, ref[0], ref[1]]])
    W = np.asarray(w, dtype=float)
    if W.ndim != 2 or W.shape[1] != 3 or len(W) < 1 or not np.all(np.isfinite(W)):
        raise DimensionError(f"waypoints: expected rows (t, x, y), got shape {W.shape}")
    if np.any(np.diff(W[:, 0]) <= 0):
        raise ParameterError("waypoints: expected strictly increasing times")
    return W


# ------------------------------------------------------------------- committed paths


def committed(
    paths_prev: FloatArray | None, x_now: ArrayLike, N: int, *, commit: int | None = None
) -> FloatArray:
    """Every robot's committed trajectory ``P[i, j] = P_i(k+j)``, ``j = 0 … N``.

    ``paths_prev[i, j]`` is the position robot ``i`` predicted at step ``k−1`` for time
    ``k−1+j`` (None at ``k = 0``: everybody holds its start). Row 0 is the position now.
    With ``commit = N_c`` only the first ``N_c`` steps of a plan are committed:
    ``P_i(k+j) = x_i[min(j+1, N_c)|k−1]`` (held from ``j = N_c − 1`` on).

    Parameters
    ----------
    paths_prev : ndarray (n, N+1, d) or None
        Last step's predicted positions of every robot.
    x_now : array_like (n, d)
        The positions now.
    N : int
        Horizon.
    commit : int, keyword-only, optional
        The commitment horizon ``N_c`` (default N: the whole plan).
    """
    x = np.asarray(x_now, dtype=float)
    n, d = x.shape
    if paths_prev is None:
        return np.broadcast_to(x[:, None, :], (n, N + 1, d)).copy()
    Nc = _commit_steps(commit, N)
    P = np.asarray(paths_prev, dtype=float)[:, np.minimum(np.arange(1, N + 2), Nc)].copy()
    P[:, 0] = x
    return P


def commitment(plan: FloatArray, commit: int) -> FloatArray:
    """What a plan commits its robot to: its positions ``plan[min(j, N_c)]``, ``j = 0 … N``
    (the plan up to ``N_c``, then held). ``plan`` is (N+1, d) or (n, N+1, d)."""
    N = plan.shape[-2] - 1
    return plan[..., np.minimum(np.arange(N + 1), _commit_steps(commit, N)), :]


def _commit_steps(commit: int | None, N: int) -> int:
    """The commitment horizon in ``[1, N]`` (None: N, the whole plan)."""
    return N if commit is None else max(1, min(int(commit), N))


@dataclass(frozen=True, eq=False)
class Rows:
    """One robot's affine rows ``g · e[step|k] <= c`` (``g`` unit, so slack is a distance).

    Attributes
    ----------
    g : ndarray (r, d)
        Unit normals.
    step : ndarray (r,) of int
        The prediction step ``j`` each row constrains.
    c : ndarray (r,)
        Offsets.
    other : ndarray (r,) of int
        The neighbour's index (``>= 0``) or ``−1 − o`` for obstacle ``o``.
    margin : ndarray (r,)
        The slack of the committed trajectory (how far the robot may stray).
    """

    g: FloatArray
    step: NDArray[np.int64]
    c: FloatArray
    other: NDArray[np.int64]
    margin: FloatArray

    def __len__(self) -> int:
        return len(self.c)

    def violation(self, E: FloatArray) -> FloatArray:
        """``g · E[step] − c`` per row for a plan's errors ``E`` (N+1, d); > 0 is violated."""
        return np.einsum("kd,kd->k", self.g, E[self.step]) - self.c


def safe_rows(
    P: FloatArray,
    i: int,
    xd: FloatArray,
    r_min: float,
    obstacles: tuple[Obstacle, ...],
    *,
    k: int = 0,
    turning: NDArray[np.bool_] | None = None,
    turn: float = 0.0,
    pairs: bool = True,
    latest: FloatArray | None = None,
    commit: int | None = None,
    bias: float = 0.0,
    ahead: FloatArray | None = None,
) -> Rows:
    """Robot ``i``'s half-spaces of the safe scheme at step ``k`` (see the module docstring).

    Parameters
    ----------
    P : ndarray (n, N+1, d)
        Committed trajectories (:func:`committed`).
    i : int
        The robot.
    xd : ndarray (N+1, d)
        Its desired positions ``x_d,i[j|k]`` (its goal, or its leader's predicted path).
    r_min : float
        The distance every pair keeps (split: ``r_min/2`` each, plus SAFETY_MARGIN).
    obstacles : tuple of Obstacle
    k : int
        The step (obstacles move with it).
    turning, turn : bool array (n,), float
        Deadlock resolution by a right-hand rule: the hyperplane of every pair with a
        turning robot is turned counter-clockwise by ``turn``, limited so that the
        committed trajectories still satisfy it (split rule: both robots of a pair
        compute the same line, so the pair stays separated; a pair pressed together at
        ``r`` cannot turn). Turning without the limit (sound under the sequential rule,
        whose fallback needs no row) left two formations of ``benchmarks/avoidance.py``
        (31 and 42 robots) unconverged that converge with it.
        A turning robot's obstacle lines are turned too, about the obstacle (any supporting
        line of a convex obstacle keeps it behind, so there is no limit there).
    pairs : bool
        False gives the obstacle rows only (the paper scheme's obstacles).
    latest : ndarray (n, N+1, d) or None
        Sequential planning: every other robot's *latest* trajectory (its new plan when it
        has already planned at this step, else its committed one). Robot ``i`` then keeps
        the whole ``r`` from it, on the line through its point normal to
        ``P_i − latest_l``; None: the split rule from the committed trajectories.
    bias : float
        The right-hand rule for every pair: its line is turned counter-clockwise by
        ``bias`` radians (``turn`` instead for a pair with a turning robot), limited like
        the turn, so that two robots that meet both veer to their right
        (:data:`segsets.sim.PASS_RIGHT`; 0: lines normal to the pair).
    ahead : ndarray (n, N+1, d), optional
        With ``commit < N``: every robot's last plan shifted by one, whole
        (:func:`committed` without ``commit``). An obstacle row at ``j > N_c`` is drawn at
        its point (the held point would pin the plan to one face of the obstacle); its
        margin is still the committed trajectory's, so the pruning stays exact.
    commit : int, optional
        The commitment horizon ``N_c`` (default N). Pair rows constrain ``e[j]`` for
        ``j = 1 … N_c`` only (the plan beyond is not committed; the row at ``N_c`` keeps the
        two held points apart for every later step). Obstacle rows constrain every step (they
        steer the plan around the obstacle and reserve no room), and a moving obstacle has
        rows on the held point ``e[N_c]`` against its positions at ``k + j``, ``j > N_c``.
    """
    n, N1, d = P.shape
    N = N1 - 1
    r = r_min * (1.0 + SAFETY_MARGIN) + SAFETY_MARGIN
    gs, steps, cs, others, margins = [], [], [], [], []
    js = np.arange(1, N + 1)
    M = _commit_steps(commit, N)
    if pairs and n > 1:
        mask = np.arange(n) != i
        own = P[i, 1 : M + 1][None]  # its committed points at j = 1 … N_c
        ref = P[mask, 1 : M + 1] if latest is None else latest[mask, 1 : M + 1]  # the other
        D = own - ref  # (n−1, M, d)
        dist = np.linalg.norm(D, axis=-1)
        # committed trajectories that meet (a relocation, or a start closer than r_min):
        # any line will do, the same for both robots (the pair cannot be kept apart)
        lower = (np.arange(n)[mask] > i)[:, None, None]
        fixed = np.where(lower, 1.0, -1.0) * np.eye(d)[0]
        safe_dist = np.where(dist > 0, dist, 1.0)
        nrm = np.where((dist > 0)[..., None], D / safe_dist[..., None], fixed)
        # a pair whose committed points are already closer than r_min (a relocation put
        # them there) keeps at least that distance instead: the committed trajectory keeps
        # the row, so the robots can move apart, where a row at r would leave both on their
        # committed trajectories for good (with N_c < N: holding still)
        rp = np.where(dist < r_min, dist, r)
        if d == 2 and (bias or (turn and turning is not None)):
            # R(θ)(−ν) = −R(θ)ν: turning both robots' own normals by +θ turns one line
            # turned only as far as the committed trajectory keeps the row
            lim = np.arccos(np.clip(rp / safe_dist, -1.0, 1.0))
            on = (turning[i] | turning[mask])[:, None] if turning is not None else False
            th = np.where(on, np.minimum(turn, lim), np.minimum(bias, lim))
            cth, sth = np.cos(th), np.sin(th)
            nrm = np.stack(
                [cth * nrm[..., 0] - sth * nrm[..., 1], sth * nrm[..., 0] + cth * nrm[..., 1]],
                axis=-1,
            )
        if latest is None:  # split: the midpoint and r/2
            mid, half = 0.5 * (own + ref), 0.5 * rp
        else:  # whole margin: the other's latest point and r
            mid, half = ref, rp
        # n·x_i >= n·m + r/2 with x_i = xd − e  ⇔  n·e <= n·(xd − m) − r/2
        c = np.einsum("lnd,lnd->ln", nrm, xd[1 : M + 1][None] - mid) - half
        marg = np.einsum("lnd,lnd->ln", nrm, own - mid) - half
        gs.append(nrm.reshape(-1, d))
        steps.append(np.broadcast_to(js[:M], dist.shape).reshape(-1))
        cs.append(c.reshape(-1))
        others.append(np.broadcast_to(np.arange(n)[mask][:, None], dist.shape).reshape(-1))
        margins.append(marg.reshape(-1))
    spin = bool(turn and turning is not None and turning[i] and d == 2)
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    for o, ob in enumerate(obstacles):
        cl = ob.clearance * (1.0 + SAFETY_MARGIN) + SAFETY_MARGIN
        # every step of the plan keeps clear of the obstacle (beyond N_c that steers the plan
        # around it, and costs no room: the committed trajectory keeps these rows); the held
        # point e[N_c] is kept clear of a moving obstacle at its later positions too
        ob_js = np.concatenate([js, js[M:] if ob.moving else js[:0]])
        ob_at = np.concatenate([js, np.full(len(ob_js) - N, M)]).astype(np.int64)
        at = ob.reference(k + ob_js)  # its reference point at each row's step k + j
        p = P[i, ob_js]
        # beyond N_c the line is drawn at the shifted whole plan (``ahead``), which goes on
        # around the obstacle, not at the held point
        ref = p
        if ahead is not None:
            far = (ob_js > M) & (np.arange(len(ob_js)) < N)
            ref = np.where(far[:, None], ahead[i, ob_js], p)
        nn = ob._away(ref, at)
        if spin:  # any supporting line keeps the obstacle behind it: turn it (no limit)
            nn = (rot[None] @ nn[:, :, None])[..., 0]  # ``rot @ nn`` row by row, same bits
        # n·x >= h_O(n) + clearance  ⇒  dist(x, O) >= clearance;  x = xd − e
        hO = ob._support(nn, at)
        gs.append(nn)
        steps.append(ob_at)
        cs.append(_dots(nn, xd[ob_at]) - hO - cl)
        others.append(np.full(len(ob_js), -1 - o))
        margins.append(_dots(nn, p) - hO - cl)
    if not gs:
        return Rows(
            np.zeros((0, d)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64), np.zeros(0)
        )
    return Rows(
        np.vstack(gs),
        np.concatenate(steps).astype(np.int64),
        np.concatenate(cs),
        np.concatenate(others).astype(np.int64),
        np.concatenate(margins),
    )


def between_samples(r: float, delta: float) -> float:
    """Least distance of two robots ``>= r`` apart at both ends of a step, when each moves at
    most ``delta`` along a straight segment: ``sqrt(r² − δ²)`` (0 when ``δ >= r``).

    The relative position moves along a segment of length at most ``2δ`` whose ends are
    ``>= r`` from the origin; its point nearest the origin splits it into parts ``a + b <=
    2δ``, and ``ρ² + min(a, b)² >= r²`` with ``min(a, b) <= δ``.

    Examples
    --------
    >>> round(between_samples(0.4, 0.1), 6)
    0.387298
    """
    if delta >= r:
        return 0.0
    return math.sqrt(r * r - delta * delta)


# --------------------------------------------------------------------- roundabout

#: A robot is routed around its roundabout disc only while its straight way to its target
#: passes within this fraction of the disc's radius of the centre, and not once it is
#: this far inside the disc (so a robot on the circle, or just leaving it, does not switch
#: between the two rules at every step).
ROUNDABOUT_ENTER: float = 0.9


def roundabout_point(
    p: ArrayLike, target: ArrayLike, centre: ArrayLike, radius: float, lookahead: float
) -> FloatArray | None:
    """Where a robot at ``p`` heads for under the roundabout rule, or None (its target).

    The way is the shortest one from ``p`` to ``target`` that goes **counter-clockwise**
    around the disc of ``radius`` about ``centre``: the tangent from ``p``, the arc, the
    tangent to ``target``. The point returned lies ``lookahead`` along it (a robot that
    heads for it cuts the corner, as in pure pursuit, and the point moves on as the robot
    does). None — head for the target — when the straight way passes the centre farther
    than :data:`ROUNDABOUT_ENTER`·radius, when ``target`` is in the disc, when ``p`` is
    that deep inside it, or when ``lookahead`` reaches ``target``. Every robot that uses the
    rule turns the same way, so robots whose ways cross the centre (a swap through a point)
    circulate instead of meeting head-on.

    Parameters
    ----------
    p, target, centre : array_like, shape (2,)
        The robot, its target point and the roundabout's centre.
    radius : float
        The disc the way goes around (>= 0; 0: no roundabout).
    lookahead : float
        How far along the way the returned point lies (> 0).

    Examples
    --------
    A robot at (2, 0) whose target is across the centre goes up and around (anticlockwise):

    >>> roundabout_point([2.0, 0.0], [-2.0, 0.0], [0.0, 0.0], 1.0, 0.5).round(3)
    array([1.567, 0.25 ])
    >>> roundabout_point([2.0, 3.0], [-2.0, 3.0], [0.0, 0.0], 1.0, 0.5) is None
    True
    """
    P, G, C = (np.asarray(v, dtype=float) for v in (p, target, centre))
    a = float(radius)
    if not a > 0 or not lookahead > 0:
        return None
    d, dg = float(np.hypot(*(P - C))), float(np.hypot(*(G - C)))
    if d < ROUNDABOUT_ENTER * a or dg <= a:
        return None
    seg = G - P
    t = float(np.clip((C - P) @ seg / max(float(seg @ seg), np.finfo(float).tiny), 0.0, 1.0))
    if float(np.hypot(*(P + t * seg - C))) >= ROUNDABOUT_ENTER * a:
        return None
    d = max(d, a)  # just inside the disc: on its circle
    phi_t = math.atan2(P[1] - C[1], P[0] - C[0]) + math.acos(min(1.0, a / d))
    tangent = math.sqrt(max(d * d - a * a, 0.0))
    if lookahead <= tangent:
        on = C + a * np.array([math.cos(phi_t), math.sin(phi_t)])
        return P + (on - P) * (lookahead / tangent)
    phi_x = math.atan2(G[1] - C[1], G[0] - C[0]) - math.acos(a / dg)
    arc = (phi_x - phi_t) % (2 * math.pi)
    rest = lookahead - tangent
    if rest <= a * arc:
        ang = phi_t + rest / a
        return C + a * np.array([math.cos(ang), math.sin(ang)])
    rest -= a * arc
    last = math.sqrt(max(dg * dg - a * a, 0.0))
    if rest >= last:
        return None
    leave = C + a * np.array([math.cos(phi_x), math.sin(phi_x)])
    return leave + (G - leave) * (rest / last)


def crossing_count(starts: ArrayLike, targets: ArrayLike, centre: ArrayLike, within: float) -> int:
    """How many of the straight ways ``starts[i] → targets[i]`` pass within ``within`` of
    ``centre`` (closest point of the segment, not of its line).

    The crowding test of ``[avoidance] roundabout = "crowded"``: the roundabout opens only
    where many robots' ways meet (:data:`segsets.sim.ROUNDABOUT_CROWD`).

    Parameters
    ----------
    starts, targets : array_like, shape (n, d)
        Each robot's start and its final target.
    centre : array_like, shape (d,)
        The point the ways are measured from.
    within : float
        The distance (>= 0); a way at exactly ``within`` is not counted.

    Examples
    --------
    >>> crossing_count([[-2, 0], [-2, 3], [1, 1]], [[2, 0], [2, 3], [3, 3]], [0, 0], 1.0)
    1
    """
    S = np.atleast_2d(np.asarray(starts, dtype=float))
    G = np.atleast_2d(np.asarray(targets, dtype=float))
    C = np.asarray(centre, dtype=float)
    if S.shape != G.shape or C.shape != S.shape[1:]:
        raise DimensionError(
            f"crossing_count: starts {S.shape}, targets {G.shape} and centre {C.shape} do not match"
        )
    if not (np.isfinite(S).all() and np.isfinite(G).all() and np.isfinite(C).all()):
        raise DimensionError("crossing_count: starts, targets and centre must be finite")
    if not within >= 0 or not math.isfinite(within):
        raise ParameterError(f"crossing_count: within must be finite and >= 0, got {within!r}")
    seg = G - S
    t = np.clip(
        np.einsum("ij,ij->i", C - S, seg)
        / np.maximum(np.einsum("ij,ij->i", seg, seg), np.finfo(float).tiny),
        0.0,
        1.0,
    )
    return int(np.count_nonzero(np.linalg.norm(S + t[:, None] * seg - C, axis=1) < within))


def give_way_points(
    x: ArrayLike,
    targets: ArrayLike,
    parked: ArrayLike,
    moving: ArrayLike,
    r_min: float,
    *,
    clear: float,
    near: float,
    most: float,
) -> FloatArray:
    """Where each parked robot steps aside to, so that moving robots pass (inf: stays).

    The safe scheme's give-way rule (:data:`segsets.sim.GIVE_WAY`). Robot ``i`` is parked
    (``parked[i]``: the simulator parks a robot in Ω_e that is not escaping) and its target
    ``q_i = targets[i]`` lies within ``clear·r_min`` of the straight way ``x_j → targets[j]``
    of a moving robot ``j`` (``moving[j]``, not parked) within ``near·r_min`` of it, and
    ahead of ``j`` (the foot of the perpendicular strictly between the way's ends). It then
    aims at ``q_i`` moved perpendicularly off every such way to ``clear·r_min`` from it (the
    offsets of several ways add up, their sum capped at ``most·r_min``); a target on the way
    itself steps to the mover's left, because movers keep right (:func:`safe_rows`,
    ``bias``). The point
    depends on the target, not on where the robot stands, so it holds still while the mover
    passes and goes back to the target once no way is near. Like the roundabout it moves
    only the point a robot aims at, never a half-space or a fallback, so the safe scheme's
    guarantee holds with it.

    Parameters
    ----------
    x, targets : array_like, shape (n, 2)
        Each robot's position now and its target now (``x_d − e_s``).
    parked, moving : array_like of bool, shape (n,)
        The robots that may step aside, and those whose ways they clear.
    r_min : float
        The pair distance the lengths are counted in (> 0).
    clear : float
        How far from a way, in r_min, a parked target is moved to (0: the rule off).
    near : float
        How close, in r_min, a mover must be to be given way.
    most : float
        The longest step aside, in r_min.

    Examples
    --------
    Robot 0 is parked at (0, 0.2), in the way of robot 1, which heads from (−1, 0) to
    (3, 0): robot 0 steps up to 0.6 (1.5 r_min) off that way; robot 2, behind the mover, stays:

    >>> x = np.array([[0.0, 0.2], [-1.0, 0.0], [-2.0, 0.0]])
    >>> parked, moving = np.array([True, False, True]), np.array([False, True, False])
    >>> give_way_points(x, [[0, 0.2], [3, 0], [-2, 0]], parked, moving, 0.4,
    ...                 clear=1.5, near=3.0, most=2.0)
    array([[0. , 0.6],
           [inf, inf],
           [inf, inf]])
    """
    X = np.atleast_2d(np.asarray(x, dtype=float))
    T = np.atleast_2d(np.asarray(targets, dtype=float))
    pk = np.asarray(parked, dtype=bool)
    mv = np.asarray(moving, dtype=bool) & ~pk
    n = len(X)
    if X.shape != T.shape or X.shape[1:] != (2,) or pk.shape != (n,) or mv.shape != (n,):
        raise DimensionError(
            f"give_way_points: x {X.shape}, targets {T.shape}, parked {pk.shape} and moving "
            f"{mv.shape} must be (n, 2), (n, 2), (n,) and (n,)"
        )
    if not (np.isfinite(X).all() and np.isfinite(T).all()):
        raise DimensionError("give_way_points: positions and targets must be finite")
    if not (math.isfinite(r_min) and r_min > 0):
        raise ParameterError(f"give_way_points: r_min must be finite and > 0, got {r_min!r}")
    for name, v in (("clear", clear), ("near", near), ("most", most)):
        if not (math.isfinite(v) and v >= 0):
            raise ParameterError(f"give_way_points: {name} must be finite and >= 0, got {v!r}")
    out = np.full_like(X, np.inf)
    P, M = np.flatnonzero(pk), np.flatnonzero(mv)
    if clear == 0 or not len(P) or not len(M):
        return out
    q, a = T[P], X[M]
    seg = T[M] - a
    L2 = np.einsum("ij,ij->i", seg, seg)
    long = L2 > 0
    t = np.einsum("pmj,mj->pm", q[:, None, :] - a[None], seg) / np.where(long, L2, 1.0)
    d = q[:, None, :] - (a[None] + t[..., None] * seg[None])  # (p, m, 2): way → target
    nd = np.linalg.norm(d, axis=2)
    left = np.column_stack([-seg[:, 1], seg[:, 0]]) / np.sqrt(np.where(long, L2, 1.0))[:, None]
    unit = np.where((nd > 0)[..., None], d / np.where(nd > 0, nd, 1.0)[..., None], left[None])
    close = np.linalg.norm(X[P][:, None, :] - a[None], axis=2) <= near * r_min
    need = clear * r_min - nd
    act = close & long[None] & (t > 0) & (t < 1) & (need > 0)
    off = np.einsum("pm,pmj->pj", np.where(act, need, 0.0), unit)
    size = np.linalg.norm(off, axis=1)
    yes = size > 0
    scale = np.minimum(1.0, most * r_min / np.where(yes, size, 1.0))
    out[P[yes]] = q[yes] + off[yes] * scale[yes, None]
    return out


# -------------------------------------------------------------------- certificate


@dataclass(frozen=True)
class SafetyCertificate:
    """The exact post-run check of :func:`certify_safety`.

    ``certified`` is True when every pair distance and every robot–obstacle distance at
    every logged step is at least its bound, decided in rational arithmetic from the logged
    float positions (no tolerance, no solver). The minimum distances are floats for reading.

    Attributes
    ----------
    certified : bool
        Every pair and robot–obstacle distance met its bound at every logged step.
    min_pair_distance : float
        Smallest distance between two robots.
    min_pair : (step, robot id, robot id) or None
        Where it occurred.
    min_obstacle_distance : float or None
        Smallest robot–obstacle distance (None without obstacles).
    min_obstacle : (step, robot id, obstacle name) or None
        Where it occurred.
    pair_violations, obstacle_violations : int
        How many (step, pair) and (step, robot, obstacle) fell short.
    steps : int
        Logged steps checked.
    violations : tuple of (step, robot id, other)
        The first 100 violations (``other`` a robot id or an obstacle name, as text).
    """

    certified: bool
    min_pair_distance: float
    min_pair: tuple[int, int, int] | None  # (step, robot id, robot id)
    min_obstacle_distance: float | None
    min_obstacle: tuple[int, int, str] | None  # (step, robot id, obstacle)
    pair_violations: int
    obstacle_violations: int
    steps: int
    violations: tuple[tuple[int, int, str], ...] = ()  # (step, robot id, other), first 100

    def to_dict(self) -> dict[str, Any]:
        return {
            "safety_certified": self.certified,
            "min_pair_distance": self.min_pair_distance,
            "min_pair": list(self.min_pair) if self.min_pair else None,
            "min_obstacle_distance": self.min_obstacle_distance,
            "min_obstacle": list(self.min_obstacle) if self.min_obstacle else None,
            "pair_violations": self.pair_violations,
            "obstacle_violations": self.obstacle_violations,
            "steps_checked": self.steps,
            "violations": [list(v) for v in self.violations],
        }


def _fr(x: float) -> Fraction:
    return Fraction(float(x))


def _exact_disc_ok(p: FloatArray, c: FloatArray, radius: float, cl: float) -> bool:
    dx, dy = _fr(p[0]) - _fr(c[0]), _fr(p[1]) - _fr(c[1])
    return dx * dx + dy * dy >= (_fr(radius) + _fr(cl)) ** 2


def _exact_polygon_ok(p: FloatArray, V: FloatArray, cl: float) -> bool:
    """dist(p, conv V) >= cl, exactly (V counter-clockwise, float vertices as rationals)."""
    P = [(_fr(v[0]), _fr(v[1])) for v in V]
    x, y = _fr(p[0]), _fr(p[1])
    cl2 = _fr(cl) ** 2
    inside = True
    best: Fraction | None = None
    for (ax, ay), (bx, by) in zip(P, P[1:] + P[:1]):
        ex, ey = bx - ax, by - ay
        wx, wy = x - ax, y - ay
        if ex * wy - ey * wx < 0:
            inside = False
        ee = ex * ex + ey * ey
        t = (wx * ex + wy * ey) / ee
        t = min(max(t, Fraction(0)), Fraction(1))
        qx, qy = ax + t * ex - x, ay + t * ey - y
        d2 = qx * qx + qy * qy
        best = d2 if best is None or d2 < best else best
    return (not inside) and best is not None and best >= cl2


def certify_safety(
    positions: ArrayLike,
    ids: ArrayLike,
    r_min: float,
    obstacles: tuple[Obstacle, ...],
    *,
    steps: ArrayLike | None = None,
) -> SafetyCertificate:
    """Exact check that the logged positions keep every bound at every step.

    Pairs: ``‖x_i − x_l‖² >= r_min²`` at every logged step, decided in ``Fraction`` from
    the float positions (which are exact binary rationals). Obstacles: a disc's
    ``‖x − c‖² >= (radius + clearance)²``; a polygon's squared distance to its nearest edge,
    and the point outside, again in ``Fraction``. Float distances prefilter the pairs that
    could be violated; every pair closer than ``r_min + 1e-6·(1 + r_min)`` in floats is
    decided exactly (the prefilter errs by far less than that margin).

    Parameters
    ----------
    positions : array_like (T, n, 2)
    ids : array_like (n,)
    r_min : float
    obstacles : tuple of Obstacle
    steps : array_like (T,), optional
        The step index of each row (default ``0 … T−1``); obstacles move with it.
    """
    from segsets.collision import close_pairs

    X = np.asarray(positions, dtype=float)
    if X.ndim != 3 or X.shape[2] != 2:
        raise DimensionError(f"positions: expected shape (T, n, 2), got {X.shape}")
    ids = np.asarray(ids)
    T, n, _ = X.shape
    ks = np.arange(T) if steps is None else np.asarray(steps, dtype=float)
    from scipy.spatial import cKDTree

    screen = r_min + SAFETY_MARGIN * (1.0 + r_min)
    r2 = _fr(r_min) ** 2
    pv = 0
    viol: list[tuple[int, int, str]] = []
    best: tuple[float, tuple[int, int, int] | None] = (math.inf, None)
    for t in range(T):
        pts = X[t]
        if n > 1:  # the float minimum, for the report
            dd, jj = cKDTree(pts).query(pts, k=2)
            a = int(np.argmin(dd[:, 1]))
            if dd[a, 1] < best[0]:
                best = (float(dd[a, 1]), (int(ks[t]), int(ids[a]), int(ids[int(jj[a, 1])])))
        for a, b in close_pairs(pts, screen).tolist():  # the exact decision
            dx, dy = _fr(pts[a][0]) - _fr(pts[b][0]), _fr(pts[a][1]) - _fr(pts[b][1])
            if dx * dx + dy * dy < r2:
                pv += 1
                if len(viol) < 100:
                    viol.append((int(ks[t]), int(ids[a]), f"robot {int(ids[b])}"))
    ov = 0
    obest: tuple[float, tuple[int, int, str] | None] = (math.inf, None)
    for ob in obstacles:
        for t in range(T):
            for a in range(n):
                p = X[t, a]
                dist = ob.distance(p, float(ks[t]))
                if dist < obest[0]:
                    obest = (dist, (int(ks[t]), int(ids[a]), ob.name))
                if dist > ob.clearance + SAFETY_MARGIN * (1.0 + ob.clearance):
                    continue
                c = ob.reference(float(ks[t]))
                ok = (
                    _exact_disc_ok(p, c, ob.radius, ob.clearance)
                    if ob.kind == "disc"
                    else _exact_polygon_ok(p, ob.vertices + c, ob.clearance)
                )
                if not ok:
                    ov += 1
                    if len(viol) < 100:
                        viol.append((int(ks[t]), int(ids[a]), ob.name))
    return SafetyCertificate(
        pv == 0 and ov == 0,
        float(best[0]),
        best[1],
        float(obest[0]) if obstacles else None,
        obest[1],
        pv,
        ov,
        T,
        tuple(viol),
    )
