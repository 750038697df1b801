r"""Metrics of a closed-loop run (Table II and Table IV of the paper), defined exactly.

Every function here reads a :class:`~segsets.sim.SimResult` (or plain arrays) and
returns frozen, JSON-serialisable values (:meth:`RunMetrics.to_dict`).

Definitions
-----------
Convergence step into a set ``X`` (Table II: "convergence time steps")
    The first state ``k`` **from which the true error stays in** ``X`` until the end of
    the run: ``k* = min {k : e[j] ∈ X for every j = k, …, T}``; ``None`` when the last
    state ``e[T]`` is outside ``X`` (the robot has not converged within the run).
    Membership is :meth:`Polytope.contains` with ``tol`` (permissive, default
    :data:`~segsets.tolerance.MEMBER_TOL` = 1e-7, the solver's accuracy). Computed for Ω_e and
    for Θ_1(Ω_e, Φ(Ω_e)); Table II reports, per robot type, the **maximum** over the
    robots of that type (:attr:`RunMetrics.leaders_theta1`, …; ``None`` if any robot of
    the type did not converge). A relocation that throws a robot out of the set restarts
    its count, as "stays" requires.
Minimum pairwise distance
    ``min over states k = 0..T and pairs i < j of ‖x_i[k] − x_j[k]‖`` (positions after
    that step's relocations), with the step and the pair where it occurs.
Collision-prone instances ``N_c`` (Table IV)
    *Actual*: the number of (state ``k``, unordered pair ``{i, j}``) with
    ``‖x_i[k] − x_j[k]‖ < r_min − tol``, ``k = 0..T``. *Predicted*: the number of
    (step ``k``, unordered pair) for which the paths predicted at step ``k``
    (``x_d[j|k] − e[j|k]``, ``j = 1..N``) come closer than ``r_min − tol`` at some
    prediction step ``j``; each pair counts at most once per step. ``tol`` defaults to
    :data:`~segsets.tolerance.NC_TOL` = 1e-6 so that a pair held at exactly ``r_min`` by an
    active constraint (to solver accuracy) is not counted.
No progress (issue #13's deadlock: "no progress over a window while outside Ω")
    Robot ``i`` makes no progress at state ``k >= W`` when ``e_i[k] ∉ Ω_e`` and
    ``‖e_i[k−W] − e_s‖ − ‖e_i[k] − e_s‖ < g · r_min``: over the last ``W`` steps it came
    less than ``g·r_min`` closer to its steady error (``W``, ``g``: the simulator's deadlock
    test, :data:`segsets.sim.DEADLOCK_WINDOW` = 8 and :data:`~segsets.sim.DEADLOCK_MOVE` =
    0.05). Windows that contain a relocation of the robot are skipped. Unlike that test,
    which also asks that the robot did not move (and so reports only robots standing
    still) and was outside Ω_e at every state of the window, a robot that jitters, backs
    off, detours or steps out of Ω_e without closing in counts here.
    :func:`no_progress` returns the maximal stretches of consecutive such states.
rms velocity and acceleration (Table IV)
    Per robot, over the ``T`` control steps: ``v_rms = sqrt(mean_k ‖u[k]‖²)`` of the
    applied velocity input ``u`` (not of position differences, which would count a
    relocation as a velocity), and ``a_rms = sqrt(mean_k ‖(u[k+1] − u[k]) / h‖²)`` over
    the ``T − 1`` finite differences (``h`` the sampling time; 1 when the formation gives
    ``A``, ``B`` instead of ``h``). Euclidean norms.

Examples
--------
>>> import numpy as np
>>> first_stay(np.array([False, True, False, True, True]))
3
>>> first_stay(np.array([True, True, False])) is None
True
>>> rms_profile(np.array([[3.0, 4.0], [3.0, 4.0], [0.0, 0.0]]), h=0.5)
(4.08248290463863, 7.0710678118654755)
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from segsets.errors import DimensionError, ParameterError
from segsets.polytope import Polytope
from segsets.tolerance import MEMBER_TOL, NC_TOL, ROUNDING_TOL

__all__ = [
    "NC_TOL",
    "NoProgress",
    "PairDistance",
    "RobotMetrics",
    "RunMetrics",
    "collision_instances",
    "convergence_step",
    "evaluate",
    "first_stay",
    "min_pair_distance",
    "no_progress",
    "no_progress_summary",
    "predicted_collision_instances",
    "rms_profile",
]

FloatArray = NDArray[np.float64]


def first_stay(inside: NDArray[np.bool_]) -> int | None:
    """The first index from which ``inside`` is True to the end; ``None`` if its last is False."""
    a = np.asarray(inside, dtype=bool)
    if a.ndim != 1:
        raise DimensionError(f"inside: expected a 1-D bool array, got shape {a.shape}")
    if a.size == 0 or not a[-1]:
        return None
    out = np.flatnonzero(~a)
    return 0 if out.size == 0 else int(out[-1] + 1)


def convergence_step(
    errors: FloatArray, target: Polytope, *, tol: float = MEMBER_TOL
) -> int | None:
    """First state from which the errors (shape (T+1, n)) stay in ``target``.

    Parameters
    ----------
    errors : ndarray, shape (T+1, n)
        The true errors ``e[0], …, e[T]``.
    target : Polytope
        The set, in ``R^n``.
    tol : float, keyword-only
        Membership tolerance (permissive; default :data:`~segsets.tolerance.MEMBER_TOL`).

    Examples
    --------
    >>> box = Polytope.cube(2, 1.0)
    >>> convergence_step(np.array([[3.0, 0.0], [0.5, 0.0], [2.0, 0.0], [0.0, 0.0]]), box)
    3
    """
    E = np.asarray(errors, dtype=float)
    if E.ndim != 2 or E.shape[1] != target.dim:
        raise DimensionError(f"errors: expected shape (T+1, {target.dim}), got {E.shape}")
    return first_stay(np.asarray(target.contains(E, tol=tol), dtype=bool).reshape(-1))


def rms_profile(u: FloatArray, h: float) -> tuple[float, float]:
    """``(v_rms, a_rms)`` of one robot's applied inputs ``u`` (shape (T, m)), see above."""
    U = np.asarray(u, dtype=float)
    if U.ndim != 2:
        raise DimensionError(f"u: expected shape (T, m), got {U.shape}")
    if not math.isfinite(h):
        raise DimensionError(f"h: expected a positive sampling time, got {h}")
    if h <= 0:
        raise ParameterError(f"h: expected a positive sampling time, got {h}")
    v = float(np.sqrt(np.mean(np.sum(U**2, axis=1)))) if len(U) else math.nan
    if len(U) < 2:
        return v, math.nan
    a = np.diff(U, axis=0) / h
    return v, float(np.sqrt(np.mean(np.sum(a**2, axis=1))))


@dataclass(frozen=True)
class PairDistance:
    """The smallest inter-robot distance of a run, where (state ``step``) and who (ids).

    Attributes
    ----------
    distance : float
        The smallest ``‖x_i[k] − x_j[k]‖`` (position units); ``inf`` for fewer than two robots.
    step : int
        The state index ``k`` (0..T) where it occurs (the first such state on ties).
    pair : (int, int)
        The two robots' ids, smaller first; ``(-1, -1)`` for an empty fleet.
    """

    distance: float
    step: int
    pair: tuple[int, int]


def min_pair_distance(positions: FloatArray, *, ids: Any = None) -> PairDistance:
    """Smallest ``‖x_i[k] − x_j[k]‖`` over states and pairs (``positions`` (T+1, n, d)).

    Examples
    --------
    >>> P = np.array([[[0.0, 0.0], [3.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]])
    >>> min_pair_distance(P, ids=[7, 9])
    PairDistance(distance=1.0, step=1, pair=(7, 9))
    """
    P = np.asarray(positions, dtype=float)
    if P.ndim != 3:
        raise DimensionError(f"positions: expected shape (T+1, n, d), got {P.shape}")
    n = P.shape[1]
    names = list(range(n)) if ids is None else [int(i) for i in ids]
    if n < 2:
        return PairDistance(math.inf, 0, (names[0], names[0]) if n else (-1, -1))
    best = (math.inf, 0, (0, 1))
    for k in range(P.shape[0]):
        d, idx = cKDTree(P[k]).query(P[k], k=2)
        i = int(np.argmin(d[:, 1]))
        if d[i, 1] < best[0]:
            j = int(idx[i, 1]) if int(idx[i, 1]) != i else int(idx[i, 0])  # coincident
            best = (float(d[i, 1]), k, (min(i, j), max(i, j)))
    dist, k, (i, j) = best
    return PairDistance(dist, k, (names[i], names[j]))


def _count_close(points: FloatArray, r: float) -> set[tuple[int, int]]:
    if r <= 0 or points.shape[0] < 2:
        return set()
    pairs = cKDTree(points).query_pairs(r * (1 + ROUNDING_TOL), output_type="ndarray")
    keep = [tuple(sorted(p)) for p in pairs.tolist() if math.dist(points[p[0]], points[p[1]]) < r]
    return set(keep)


def collision_instances(positions: FloatArray, r_min: float, *, tol: float = NC_TOL) -> int:
    """Actual N_c: (state, pair) with distance ``< r_min − tol`` (``positions`` (T+1, n, d)).

    Parameters
    ----------
    positions : ndarray, shape (T+1, n, d)
        Positions of the ``n`` robots at every state.
    r_min : float
        Minimum distance.
    tol : float, keyword-only
        A pair counts when closer than ``r_min − tol`` (default
        :data:`~segsets.tolerance.NC_TOL`).

    Examples
    --------
    >>> P = np.array([[[0.0, 0.0], [0.3, 0.0], [5.0, 0.0]], [[0.0, 0.0], [1.0, 0.0], [1.2, 0]]])
    >>> collision_instances(P, 0.4)
    2
    """
    P = np.asarray(positions, dtype=float)
    if P.ndim != 3:
        raise DimensionError(f"positions: expected shape (T+1, n, d), got {P.shape}")
    return int(sum(len(_count_close(P[k], r_min - tol)) for k in range(P.shape[0])))


def predicted_collision_instances(
    predicted: FloatArray, r_min: float, *, tol: float = NC_TOL
) -> int:
    """Predicted N_c: (step, pair) whose predicted paths (``(T, n, N+1, d)``, rows 1..N)
    come closer than ``r_min − tol`` at some prediction step.

    Parameters
    ----------
    predicted : ndarray, shape (T, n, N+1, d)
        The positions predicted at each step (rows 1..N are used).
    r_min : float
        Minimum distance.
    tol : float, keyword-only
        A pair counts when closer than ``r_min − tol`` (default
        :data:`~segsets.tolerance.NC_TOL`).
    """
    P = np.asarray(predicted, dtype=float)
    if P.ndim != 4:
        raise DimensionError(f"predicted: expected shape (T, n, N+1, d), got {P.shape}")
    total = 0
    for k in range(P.shape[0]):
        pairs: set[tuple[int, int]] = set()
        for j in range(1, P.shape[2]):
            pairs |= _count_close(P[k, :, j], r_min - tol)
        total += len(pairs)
    return total


@dataclass(frozen=True)
class NoProgress:
    """States ``first … last`` at each of which one robot made no progress (module
    docstring: "No progress"); ``steps`` of them.

    Attributes
    ----------
    robot : int
        The robot's id.
    first, last : int
        The first and the last state of the stretch (each closes a window without progress).
    """

    robot: int
    first: int
    last: int

    @property
    def steps(self) -> int:
        return self.last - self.first + 1


def no_progress(
    result: Any,
    *,
    window: int | None = None,
    gain: float | None = None,
    member_tol: float | None = None,
) -> tuple[NoProgress, ...]:
    """Every maximal stretch of states at which a robot outside Ω_e made no progress.

    Parameters
    ----------
    result : SimResult
        A closed-loop run (its ``errors``, ``e_s``, ``r_min``, ``ids``, ``perturbations``
        and ``in_omega``).
    window : int, keyword-only
        ``W`` (>= 1); None: :data:`segsets.sim.DEADLOCK_WINDOW`.
    gain : float, keyword-only
        ``g``, in units of r_min (>= 0); None: :data:`segsets.sim.DEADLOCK_MOVE`.
    member_tol : float, keyword-only
        Membership tolerance for Ω_e; None: :data:`~segsets.tolerance.MEMBER_TOL`.

    Returns
    -------
    tuple of NoProgress
        Sorted by robot, then by first state.
    """
    import segsets.sim as sim

    W = sim.DEADLOCK_WINDOW if window is None else int(window)
    g = sim.DEADLOCK_MOVE if gain is None else float(gain)
    if W < 1 or not g >= 0:
        raise ParameterError(f"no_progress: expected window >= 1 and gain >= 0, got {W}, {g}")
    tol = MEMBER_TOL if member_tol is None else float(member_tol)
    d = np.linalg.norm(np.asarray(result.errors) - np.asarray(result.e_s)[None], axis=2)
    T, n = d.shape[0] - 1, d.shape[1]
    flag = np.zeros((T + 1, n), dtype=bool)
    if T >= W:
        out = ~np.array([result.in_omega(k, tol=tol) for k in range(W, T + 1)])
        flag[W:] = out & (d[:-W] - d[W:] < g * float(result.r_min))
    pos = {int(r): i for i, r in enumerate(result.ids)}
    for p in result.perturbations:  # a jump is not a lack of progress
        flag[p.step : p.step + W, pos[int(p.robot)]] = False
    found = []
    for i in range(n):
        f = np.concatenate([[False], flag[:, i], [False]])
        edges = np.flatnonzero(f[1:] != f[:-1])
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            found.append(NoProgress(int(result.ids[i]), int(a), int(b) - 1))
    return tuple(found)


def no_progress_summary(stretches: tuple[NoProgress, ...]) -> dict[str, Any]:
    """JSON-ready summary of :func:`no_progress`: how many robots had a stretch, the
    longest stretch (in states) and its robot, and every stretch.

    Examples
    --------
    >>> s = no_progress_summary((NoProgress(2, 8, 10), NoProgress(1, 9, 9)))
    >>> s["robots"], s["longest"], s["longest_robot"]
    (2, 3, 2)
    """
    longest = max(stretches, key=lambda s: s.steps, default=None)
    return {
        "robots": len({s.robot for s in stretches}),
        "longest": 0 if longest is None else longest.steps,
        "longest_robot": None if longest is None else longest.robot,
        "stretches": [{"robot": s.robot, "first": s.first, "last": s.last} for s in stretches],
    }


@dataclass(frozen=True)
class RobotMetrics:
    """One robot's numbers (see the module docstring for the definitions).

    Attributes
    ----------
    id : int
        The robot's id.
    role : str
        ``"leader"`` or ``"follower"``.
    k_theta1, k_omega : int or None
        Convergence step (first state from which the true error stays in the set until the
        end) into Θ_1 and into Ω_e; ``None`` when the last state is outside.
    final_in_omega : bool
        Whether the last true error ``e[T]`` is in Ω_e (with the membership tolerance).
    v_rms : float
        rms of the applied velocity input over the ``T`` control steps (velocity units).
    a_rms : float
        rms of the input's finite differences divided by ``h`` over ``T − 1`` steps
        (acceleration units); ``nan`` when ``T < 2``.
    steps_fallback : int
        Control steps on a fallback mode (``"tail"``, ``"hold"`` or ``"committed"``).
    steps_hold : int
        Control steps on the ``"hold"`` fallback only.
    steps_constrained : int
        Control steps whose MPC carried at least one collision constraint.
    """

    id: int
    role: str
    k_theta1: int | None
    k_omega: int | None
    final_in_omega: bool
    v_rms: float
    a_rms: float
    steps_fallback: int
    steps_hold: int
    steps_constrained: int


@dataclass(frozen=True)
class RunMetrics:
    """The metrics of one run; ``to_dict()`` is JSON-ready (``None`` for "never").

    Attributes
    ----------
    steps : int
        The number ``T`` of control steps of the run.
    horizon : int
        The MPC horizon ``N`` the run used.
    r_min : float
        The minimum inter-robot distance of the formation (position units).
    robots : tuple of RobotMetrics
        Per-robot numbers, in the run's robot order.
    leaders_theta1, leaders_omega : int or None
        Table II: the largest convergence step into Θ_1 (resp. Ω_e) over the leaders;
        ``None`` if any leader did not converge.
    followers_theta1, followers_omega : int or None
        The same over the followers; ``None`` also when there are no followers.
    min_distance : PairDistance
        The smallest pairwise distance over all states, with where and who.
    n_c_actual : int
        Table IV's actual collision-prone instances: (state, pair) closer than
        ``r_min − nc_tol``.
    n_c_predicted : int
        Table IV's predicted instances: (step, pair) whose predicted paths come closer than
        ``r_min − nc_tol`` at some prediction step.
    nc_tol : float
        The tolerance used for both ``N_c`` counts.
    member_tol : float
        The set-membership tolerance used for the convergence steps.
    all_converged : bool
        Whether every robot's convergence step into Ω_e exists.
    """

    steps: int
    horizon: int
    r_min: float
    robots: tuple[RobotMetrics, ...]
    leaders_theta1: int | None
    leaders_omega: int | None
    followers_theta1: int | None
    followers_omega: int | None
    min_distance: PairDistance
    n_c_actual: int
    n_c_predicted: int
    nc_tol: float
    member_tol: float
    all_converged: bool

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["min_distance"] = asdict(self.min_distance)
        d["min_distance"]["pair"] = list(self.min_distance.pair)
        for r in d["robots"]:
            for key in ("v_rms", "a_rms"):
                if not math.isfinite(r[key]):
                    r[key] = None
        if not math.isfinite(d["min_distance"]["distance"]):
            d["min_distance"]["distance"] = None
        return d

    def to_json(self, **kw: Any) -> str:
        return json.dumps(self.to_dict(), **kw)


def _max_or_none(vals: list[int | None]) -> int | None:
    if not vals or any(v is None for v in vals):
        return None
    return max(v for v in vals if v is not None)


def evaluate(result: Any, *, member_tol: float | None = None, nc_tol: float = NC_TOL) -> RunMetrics:
    """All metrics of a :class:`~segsets.sim.SimResult`.

    Parameters
    ----------
    result : SimResult
        A closed-loop run.
    member_tol : float, keyword-only
        Membership tolerance of the convergence steps; ``None`` for
        :data:`~segsets.tolerance.MEMBER_TOL`.
    nc_tol : float, keyword-only
        Tolerance of the N_c counts (default :data:`~segsets.tolerance.NC_TOL`).

    Examples
    --------
    >>> from segsets.formation import parse_formation
    >>> from segsets.sim import simulate
    >>> fm = parse_formation({
    ...     "dynamics": {"h": 0.2}, "constraints": {"u_max": 2.5, "e_max": 20.0},
    ...     "sets": {"lam": 0.65, "rho": 0.1}, "mpc": {"horizon": 8},
    ...     "formation": {"r": 0.4, "r_min": 0.4},
    ...     "groups": [{"leader": 1, "goal": [0.0, 0.0]}],
    ...     "robots": [{"id": 1, "position": [3.0, 0.0], "Q": 15.0, "R": 10.0}]})
    >>> m = evaluate(simulate(fm, steps=12, collision=False))
    >>> m.leaders_omega, m.followers_omega, m.n_c_actual
    (10, None, 0)
    """
    tol = MEMBER_TOL if member_tol is None else float(member_tol)
    rows = []
    for i in range(result.n_robots):
        E = result.errors[:, i]
        v, a = rms_profile(result.u[:, i], result.h)
        mode = result.mode[:, i]
        rows.append(
            RobotMetrics(
                id=int(result.ids[i]),
                role=str(result.roles[i]),
                k_theta1=convergence_step(E, result.theta1s[i], tol=tol),
                k_omega=convergence_step(E, result.omegas[i], tol=tol),
                final_in_omega=bool(result.omegas[i].contains(E[-1], tol=tol)),
                v_rms=v,
                a_rms=a,
                steps_fallback=int(np.isin(mode, ("tail", "hold", "committed")).sum()),
                steps_hold=int((mode == "hold").sum()),
                steps_constrained=int((result.n_constraints[:, i] > 0).sum()),
            )
        )
    lead = [r for r in rows if r.role == "leader"]
    fol = [r for r in rows if r.role == "follower"]
    return RunMetrics(
        steps=int(result.steps),
        horizon=int(result.horizon),
        r_min=float(result.r_min),
        robots=tuple(rows),
        leaders_theta1=_max_or_none([r.k_theta1 for r in lead]),
        leaders_omega=_max_or_none([r.k_omega for r in lead]),
        followers_theta1=_max_or_none([r.k_theta1 for r in fol]) if fol else None,
        followers_omega=_max_or_none([r.k_omega for r in fol]) if fol else None,
        min_distance=min_pair_distance(result.positions, ids=result.ids),
        n_c_actual=collision_instances(result.positions, result.r_min, tol=nc_tol),
        n_c_predicted=predicted_collision_instances(
            result.predicted_positions, result.r_min, tol=nc_tol
        ),
        nc_tol=float(nc_tol),
        member_tol=tol,
        all_converged=all(r.k_omega is not None for r in rows),
    )
