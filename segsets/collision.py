"""On-demand collision avoidance of Sec. III-C: detection and linearised half-spaces.

Pure numpy/scipy geometry; the MPC module consumes the output as parameter values
of a fixed number of half-space slots per robot.

Conventions
-----------
* Error and position: ``e = x_d - x`` (eq. (1)), so a predicted position is
  ``x_i[j] = x_d,i[j] - e_i[j]``. Positions have any dimension ``d >= 1``.
* ``paths`` of :func:`detect` are the positions predicted at step ``k-1``:
  ``paths[i, j] = x_d,i - e_i[j|k-1]``, row ``j`` meaning time ``k-1+j``.
* Robot ``i`` detects at ``k_c,i``, the first ``j >= 1`` at which some other robot is
  *strictly* closer than ``r_min`` (distances by :func:`math.dist`).
* The constraint is put "one step after detection" (the paper's variant): on the new
  predicted error ``e_i[k_c|k]`` (time ``k+k_c``; block ``k_c - 1`` of the stacked
  ``E_k = [e[1|k], ..., e[N|k]]``), with the neighbour frozen at its previously
  predicted position ``q = x_d,j - e_j[k_c|k-1]``.
* Every half-space is returned as ``g @ e <= c`` (the ``A U <= b`` convention of (11)),
  with ``g`` a unit vector, so ``c - g @ e`` is a distance.

The linearisation, derived
--------------------------
Let ``p0 = x_d,i - e_i[k_c|k-1]`` be the linearisation point, ``b = p0 - q``,
``d = ||b||`` and ``n = b / d``. The norm is convex, so its linearisation at ``p0`` is a
global under-estimator: ``||p - q|| >= n @ (p - q)`` for every ``p``. Requiring the
right-hand side to be ``>= r_min`` is therefore *sufficient* (conservative) for
``||p - q|| >= r_min``. Substituting ``p = x_d,i[k_c|k] - e`` (the desired position at
the time of the constrained error) gives::

    n @ e <= n @ (x_d,i[k_c|k] - q) - r_min.                                   (*)

With a constant desired position this is ``n @ e <= n @ e_i[k_c|k-1] + d - r_min``, or,
multiplied by ``d > 0``, ``b @ e <= b @ e_i[k_c|k-1] - (r_min d - d^2)``.

The paper prints ``b @ e >= (r_min d - d^2) + b @ e_i[k_c|k-1]``: the same right-hand
side (so its scale, length squared, is consistent and the missing ``1/d`` is harmless
for ``d > 0``) but the opposite inequality. It is the correct constraint for the
convention ``e = x - x_d``; with the paper's own ``e = x_d - x`` it pushes the robot
*towards* its neighbour (see :func:`paper_halfspace` and the tests). We implement (*).
When ``d = 0`` the printed form degenerates to ``0 >= 0`` (no constraint); any unit
vector is a subgradient of the norm at 0, so (*) stays valid with a chosen direction.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from segsets.errors import DimensionError, ParameterError
from segsets.tolerance import SEARCH_FLOOR, SEARCH_SLACK

__all__ = [
    "CollisionConstraint",
    "CollisionSlots",
    "Detection",
    "HalfSpace",
    "Stacked",
    "close_pairs",
    "constraint",
    "detect",
    "halfspace",
    "pairwise_min_distance",
    "paper_halfspace",
    "predicted_positions",
    "stacked",
    "to_slots",
]

# --------------------------------------------------------------------------- checking


def _array(name: str, value: ArrayLike, expected: str, ndim: int | tuple[int, ...]) -> NDArray:
    """``value`` as a finite float array with ``ndim`` axes, or a DimensionError naming it."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected {expected}, got {value!r}") from exc
    ndims = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in ndims:
        raise DimensionError(f"{name}: expected {expected}, got shape {arr.shape}")
    if arr.size == 0 and arr.ndim >= 1 and arr.shape[-1] == 0:
        raise DimensionError(f"{name}: expected {expected} with d >= 1, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name}: expected finite entries, got a NaN or infinity")
    return arr


def _positive(name: str, value: float) -> float:
    """``value`` as a positive finite float: DimensionError if not a finite number (as
    :func:`segsets._validate.as_scalar`), ParameterError if <= 0."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name}: expected a positive finite number, got {value!r}") from exc
    if not math.isfinite(v):
        raise DimensionError(f"{name}: expected a positive finite number, got {v}")
    if v <= 0.0:
        raise ParameterError(f"{name}: expected a positive finite number, got {v}")
    return v


def _nonnegative(name: str, value: float) -> float:
    """``value`` as a finite float >= 0: DimensionError if not a finite number, else
    ParameterError if negative."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise DimensionError(
            f"{name}: expected a non-negative finite number, got {value!r}"
        ) from exc
    if not math.isfinite(v):
        raise DimensionError(f"{name}: expected a non-negative finite number, got {v}")
    if v < 0.0:
        raise ParameterError(f"{name}: expected a non-negative finite number, got {v}")
    return v


def _readonly(arr: NDArray) -> NDArray:
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- positions


def predicted_positions(x_d: ArrayLike, E_pred: ArrayLike) -> NDArray[np.float64]:
    """Predicted positions ``x[j] = x_d[j] - e[j]`` (the convention ``e = x_d - x``).

    Parameters
    ----------
    x_d : array_like, shape (d,) or (N+1, d)
        Desired position, constant or a desired trajectory aligned row by row with
        ``E_pred`` (a follower's desired position is its leader's moving position).
    E_pred : array_like, shape (N+1, d)
        Predicted errors ``e[j|.]`` for ``j = 0..N``.

    Returns
    -------
    ndarray, shape (N+1, d)

    Examples
    --------
    >>> predicted_positions([1.0, 1.0], [[0.0, 0.0], [0.5, -0.5]])
    array([[1. , 1. ],
           [0.5, 1.5]])
    """
    E = _array("E_pred", E_pred, "an array of shape (N+1, d)", 2)
    xd = _array("x_d", x_d, f"shape ({E.shape[1]},) or {E.shape}", (1, 2))
    if xd.shape not in ((E.shape[1],), E.shape):
        raise DimensionError(
            f"x_d: expected shape ({E.shape[1]},) or {E.shape} to match E_pred, got {xd.shape}"
        )
    return xd - E


def _close_pairs(points: NDArray, r: float) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Pairs ``i < j`` with ``math.dist(points[i], points[j]) < r``, lexicographic order."""
    if points.shape[0] < 2:
        return np.empty((0, 2), dtype=np.intp), np.empty(0)
    tree = cKDTree(points)
    radius = max(r * (1.0 + SEARCH_SLACK), SEARCH_FLOOR)
    cand = tree.query_pairs(radius, output_type="ndarray")
    if cand.shape[0] == 0:
        return np.empty((0, 2), dtype=np.intp), np.empty(0)
    cand = np.sort(cand, axis=1)
    dist = np.array([math.dist(points[a], points[b]) for a, b in cand])
    keep = dist < r
    pairs, dist = cand[keep].astype(np.intp), dist[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], dist[order]


def close_pairs(positions: ArrayLike, r: float) -> NDArray[np.intp]:
    """Index pairs ``(i, j)``, ``i < j``, of points strictly closer than ``r``.

    Uses a k-d tree (not all pairs), so it scales to hundreds of robots. Distances are
    those of :func:`math.dist`; the order is lexicographic.

    Parameters
    ----------
    positions : array_like, shape (n, d)
    r : float
        Positive radius; pairs at distance exactly ``r`` are not reported.

    Returns
    -------
    ndarray of int, shape (m, 2)

    Examples
    --------
    >>> close_pairs([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0]], 1.0)
    array([[0, 1]])
    """
    pts = _array("positions", positions, "an array of shape (n, d)", 2)
    return _close_pairs(pts, _positive("r", r))[0]


def pairwise_min_distance(positions: ArrayLike) -> float:
    """Smallest distance between two distinct points (``inf`` for fewer than two).

    Examples
    --------
    >>> pairwise_min_distance([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0]])
    5.0
    """
    pts = _array("positions", positions, "an array of shape (n, d)", 2)
    if pts.shape[0] < 2:
        return math.inf
    tree = cKDTree(pts)
    nearest = float(tree.query(pts, k=2)[0][:, 1].min())
    # Re-measure with math.dist every pair the tree puts within rounding of its minimum,
    # so that the answer is exactly the all-pairs minimum of math.dist.
    radius = max(nearest * (1.0 + 4 * SEARCH_SLACK), SEARCH_FLOOR)
    cand = tree.query_pairs(radius, output_type="ndarray")
    return min(math.dist(pts[a], pts[b]) for a, b in cand)


# --------------------------------------------------------------------------- detection


@dataclass(frozen=True)
class Detection:
    """Robot ``robot`` predicts, at step ``step`` = k_c of the previous prediction, that
    ``neighbour`` is closer than ``r_min``.

    Attributes
    ----------
    robot, neighbour : int
        Indices into the ``paths`` given to :func:`detect`.
    step : int
        ``k_c >= 1``; the positions are those predicted for time ``k-1+k_c``.
    distance : float
        ``d_ij = math.dist(position, neighbour_position) < r_min``.
    position, neighbour_position : tuple of float
        ``x_d,i - e_i[k_c|k-1]`` (the linearisation point) and ``x_d,j - e_j[k_c|k-1]``
        (where the neighbour is frozen).
    """

    robot: int
    neighbour: int
    step: int
    distance: float
    position: tuple[float, ...]
    neighbour_position: tuple[float, ...]

    @property
    def b(self) -> NDArray[np.float64]:
        """``b_ij = position - neighbour_position`` (the paper's b_ij)."""
        return np.subtract(self.position, self.neighbour_position)


def detect(paths: ArrayLike, r_min: float) -> list[Detection]:
    """First predicted conflicts of every robot (Sec. III-C, the activation test).

    For each robot ``i``, ``k_c,i`` is the first step ``j >= 1`` at which some robot
    ``j != i`` is strictly closer than ``r_min``; all such neighbours at that step are
    reported. Row 0 (time ``k-1``, already past) is never used.

    Parameters
    ----------
    paths : array_like, shape (n_robots, N+1, d)
        Previously predicted positions, aligned in time (row ``j`` is time ``k-1+j``).
    r_min : float
        Positive minimum distance.

    Returns
    -------
    list of Detection
        Sorted by robot, then neighbour. Robots without conflict are absent.

    One k-d tree query finds every close pair of every step at once (the steps are kept
    apart by an extra coordinate); the candidates are re-measured with :func:`math.dist`,
    so the result is that of a pair-by-pair test at every step.

    Examples
    --------
    >>> paths = [[[-2.0, 0.0], [-1.0, 0.0], [-0.2, 0.0]],
    ...          [[2.0, 0.0], [1.0, 0.0], [0.2, 0.0]]]
    >>> [(h.robot, h.neighbour, h.step, round(h.distance, 3)) for h in detect(paths, 1.0)]
    [(0, 1, 2, 0.4), (1, 0, 2, 0.4)]
    """
    P = _array("paths", paths, "an array of shape (n_robots, N+1, d) with N >= 1", 3)
    if P.shape[1] < 2:
        raise DimensionError(
            f"paths: expected shape (n_robots, N+1, d) with N >= 1, got shape {P.shape}"
        )
    r = _positive("r_min", r_min)
    n, N = P.shape[0], P.shape[1] - 1
    if n < 2:
        return []
    # one k-d tree over every (robot, step) point of the formation: an extra coordinate
    # step·sep, with sep beyond the search radius, keeps points of different steps apart
    # (same-step pairs differ by exactly 0 in it, so their tree distance is unchanged)
    radius = max(r * (1.0 + SEARCH_SLACK), SEARCH_FLOOR)
    sep = 4.0 * radius + 1.0
    pts = P[:, 1:, :].reshape(n * N, -1)
    steps = np.tile(np.arange(1, N + 1), n)
    aug = np.column_stack([pts, steps * sep])
    cand = cKDTree(aug).query_pairs(radius, output_type="ndarray")
    if cand.shape[0] == 0:
        return []
    ra, rb = cand[:, 0] // N, cand[:, 1] // N
    st = steps[cand[:, 0]]
    same = steps[cand[:, 1]] == st
    ra, rb, st, cand = ra[same], rb[same], st[same], cand[same]
    # distances as the per-step search measured them: math.dist on (lower, higher) robot
    lo_first = ra < rb
    ia = np.where(lo_first, cand[:, 0], cand[:, 1])
    ib = np.where(lo_first, cand[:, 1], cand[:, 0])
    dist = np.array([math.dist(pts[a], pts[b]) for a, b in zip(ia.tolist(), ib.tolist())])
    keep = dist < r
    if not keep.any():
        return []
    ia, ib, st, dist = ia[keep], ib[keep], st[keep], dist[keep]
    # directed: each robot of a pair sees the other; robot i's k_c is its first such step
    rob = np.concatenate([ia // N, ib // N])
    nb = np.concatenate([ib // N, ia // N])
    own = np.concatenate([ia, ib])
    other = np.concatenate([ib, ia])
    stp = np.concatenate([st, st])
    dd = np.concatenate([dist, dist])
    first = np.full(n, N + 1)
    np.minimum.at(first, rob, stp)
    hit = stp == first[rob]
    order = np.lexsort((nb[hit], rob[hit]))
    idx = np.flatnonzero(hit)[order]
    return [
        Detection(
            int(rob[t]),
            int(nb[t]),
            int(stp[t]),
            float(dd[t]),
            tuple(pts[own[t]].tolist()),
            tuple(pts[other[t]].tolist()),
        )
        for t in idx.tolist()
    ]


# --------------------------------------------------------------------------- half-spaces


@dataclass(frozen=True)
class HalfSpace:
    """The set ``{e : g @ e <= c}`` of one predicted error.

    Attributes
    ----------
    g : tuple of float
        Row of the constraint (unit norm for :func:`halfspace`, not for
        :func:`paper_halfspace`).
    c : float
        Right-hand side.
    """

    g: tuple[float, ...]
    c: float

    @property
    def row(self) -> NDArray[np.float64]:
        """``g`` as an array."""
        return np.array(self.g, dtype=float)

    def slack(self, e: ArrayLike) -> float:
        """``c - g @ e`` (non-negative inside; a distance when ``g`` has unit norm)."""
        ev = _array("e", e, f"shape ({len(self.g)},)", 1)
        if ev.shape != (len(self.g),):
            raise DimensionError(f"e: expected shape ({len(self.g)},), got {ev.shape}")
        return float(self.c - self.row @ ev)


def halfspace(
    position: ArrayLike,
    neighbour_position: ArrayLike,
    desired: ArrayLike,
    r_min: float,
    *,
    margin: float = 0.0,
    tie_normal: ArrayLike | None = None,
) -> HalfSpace:
    """Supporting half-space in error coordinates that keeps a robot ``r_min`` away.

    With ``n = (position - neighbour_position) / ||...||`` returns ``g = n`` and
    ``c = n @ (desired - neighbour_position) - r_min - margin``. Every error ``e`` with
    ``g @ e <= c`` puts the robot at ``desired - e``, at distance at least
    ``r_min + margin`` from ``neighbour_position`` (convexity of the norm; the
    constraint is conservative, it never admits a closer point).

    Parameters
    ----------
    position : array_like, shape (d,)
        Linearisation point ``x_d,i - e_i[k_c|k-1]``.
    neighbour_position : array_like, shape (d,)
        Frozen neighbour ``x_d,j - e_j[k_c|k-1]``.
    desired : array_like, shape (d,)
        Desired position of the robot *at the time of the constrained error*
        (``x_d,i[k_c|k]``, time ``k+k_c``); equal to the one inside ``position`` when the
        desired position is constant.
    r_min : float
        Positive minimum distance.
    margin : float, keyword-only
        Extra non-negative clearance (e.g. the QP solver's feasibility tolerance).
    tie_normal : array_like, shape (d,), optional
        Direction used when ``position == neighbour_position`` (any unit vector is a
        subgradient there); normalised; defaults to the first coordinate axis.

    Examples
    --------
    >>> h = halfspace([0.25, 0.0], [-0.25, 0.0], [0.25, 0.0], 1.0)
    >>> h.g, h.c
    ((1.0, 0.0), -0.5)
    """
    p0 = _array("position", position, "an array of shape (d,)", 1)
    d = p0.shape[0]
    q = _array("neighbour_position", neighbour_position, f"shape ({d},)", 1)
    xd = _array("desired", desired, f"shape ({d},)", 1)
    for name, arr in (("neighbour_position", q), ("desired", xd)):
        if arr.shape != (d,):
            raise DimensionError(f"{name}: expected shape ({d},) like position, got {arr.shape}")
    r = _positive("r_min", r_min)
    m = _nonnegative("margin", margin)
    b = p0 - q
    dist = float(np.linalg.norm(b))
    if dist > 0.0:
        n = b / dist
    else:
        if tie_normal is None:
            n = np.zeros(d)
            n[0] = 1.0
        else:
            t = _array("tie_normal", tie_normal, f"shape ({d},)", 1)
            if t.shape != (d,) or not np.any(t):
                raise DimensionError(
                    f"tie_normal: expected a non-zero vector of shape ({d},), got {t!r}"
                )
            n = t / np.linalg.norm(t)
    n = n / np.linalg.norm(n)
    c = float(n @ (xd - q)) - r - m
    return HalfSpace(tuple(n.tolist()), c)


def paper_halfspace(
    position: ArrayLike, neighbour_position: ArrayLike, e_prev: ArrayLike, r_min: float
) -> HalfSpace:
    """The paper's printed constraint, evaluated literally and turned into ``g @ e <= c``.

    Sec. III-C prints ``b^T e_i[k_c|k] >= (r_min d - d^2) + b^T e_i[k_c|k-1]`` with
    ``b = position - neighbour_position`` and ``d = ||b||``; this returns ``g = -b`` and
    ``c = -(r_min d - d^2) - b @ e_prev``. Kept to exhibit the sign error: with
    ``e = x_d - x`` it admits positions closer than ``r_min`` (use :func:`halfspace`).

    Parameters
    ----------
    position : array_like, shape (d,)
        The robot's position ``x_i[k]``.
    neighbour_position : array_like, shape (d,)
        The neighbour's position ``x_j[k]``.
    e_prev : array_like, shape (d,)
        The previous prediction ``e_i[k_c|k-1]``.
    r_min : float
        Minimum distance, ``> 0``.

    Examples
    --------
    >>> h = paper_halfspace([0.25, 0.0], [-0.25, 0.0], [0.0, 0.0], 1.0)
    >>> h.g, h.c
    ((-0.5, -0.0), -0.25)
    """
    p0 = _array("position", position, "an array of shape (d,)", 1)
    d = p0.shape[0]
    q = _array("neighbour_position", neighbour_position, f"shape ({d},)", 1)
    ep = _array("e_prev", e_prev, f"shape ({d},)", 1)
    for name, arr in (("neighbour_position", q), ("e_prev", ep)):
        if arr.shape != (d,):
            raise DimensionError(f"{name}: expected shape ({d},) like position, got {arr.shape}")
    r = _positive("r_min", r_min)
    b = p0 - q
    dist = float(np.linalg.norm(b))
    return HalfSpace(tuple((-b).tolist()), float(-(r * dist - dist**2) - b @ ep))


@dataclass(frozen=True)
class CollisionConstraint:
    """A half-space on robot ``detection.robot``'s predicted error ``e[step|k]``.

    The MPC imposes ``halfspace.g @ e[step|k] <= halfspace.c``, i.e. on block
    ``step - 1`` of the stacked ``E_k = Upsilon e[0|k] + Psi U_k`` (see :func:`stacked`).
    """

    detection: Detection
    halfspace: HalfSpace

    @property
    def step(self) -> int:
        """Prediction step ``k_c`` of the constrained error ``e[k_c|k]`` (1..N)."""
        return self.detection.step


def constraint(
    detection: Detection, desired: ArrayLike, r_min: float, *, margin: float = 0.0
) -> CollisionConstraint:
    """The half-space (*) of a detection, on the new predicted error ``e_i[k_c|k]``.

    Parameters
    ----------
    detection : Detection
    desired : array_like, shape (d,) or (N+1, d)
        Robot ``i``'s desired position, constant or the desired trajectory of the *new*
        prediction, ``desired[j] = x_d,i[j|k]`` at time ``k+j``; row ``k_c`` is used. (Row
        ``k_c`` of a trajectory aligned with ``paths``, time ``k-1+k_c``, would be one step
        early, and unsafe when the desired position moves.)
    r_min : float
    margin : float, keyword-only
        Extra clearance, see :func:`halfspace`.

    Returns
    -------
    CollisionConstraint
        Coincident positions use the tie direction ``+e_1`` for ``robot < neighbour`` and
        ``-e_1`` otherwise, so that the two robots are pushed apart.
    """
    d = len(detection.position)
    xd = _array("desired", desired, f"shape ({d},) or (N+1, {d})", (1, 2))
    if xd.ndim == 2:
        if xd.shape[1] != d or xd.shape[0] <= detection.step:
            raise DimensionError(
                f"desired: expected shape ({d},) or (N+1, {d}) with N >= {detection.step}, "
                f"got {xd.shape}"
            )
        xd = xd[detection.step]
    elif xd.shape != (d,):
        raise DimensionError(f"desired: expected shape ({d},) or (N+1, {d}), got {xd.shape}")
    tie = np.zeros(d)
    tie[0] = 1.0 if detection.robot < detection.neighbour else -1.0
    h = halfspace(
        detection.position, detection.neighbour_position, xd, r_min, margin=margin, tie_normal=tie
    )
    return CollisionConstraint(detection, h)


# --------------------------------------------------------------------------- stacked form


class Stacked(NamedTuple):
    """Rows of ``A @ U <= b`` on the stacked inputs ``U_k`` (the form of (11))."""

    A: NDArray[np.float64]
    b: NDArray[np.float64]


def _check_prediction(
    Upsilon: ArrayLike, Psi: ArrayLike, e0: ArrayLike, d: int
) -> tuple[NDArray, NDArray, NDArray, int]:
    Y = _array("Upsilon", Upsilon, f"an array of shape (N*{d}, {d})", 2)
    if Y.shape[1] != d or Y.shape[0] % d or Y.shape[0] == 0:
        raise DimensionError(f"Upsilon: expected shape (N*{d}, {d}), got {Y.shape}")
    N = Y.shape[0] // d
    P = _array("Psi", Psi, f"an array of shape ({N * d}, {N * d})", 2)
    if P.shape != (N * d, N * d):
        raise DimensionError(f"Psi: expected shape ({N * d}, {N * d}), got {P.shape}")
    e = _array("e0", e0, f"shape ({d},)", 1)
    if e.shape != (d,):
        raise DimensionError(f"e0: expected shape ({d},), got {e.shape}")
    return Y, P, e, N


def stacked(
    item: CollisionConstraint, Upsilon: ArrayLike, Psi: ArrayLike, e0: ArrayLike
) -> Stacked:
    """Eq. (10)/(11) with the corrected sign: one row ``A_coll U <= b_coll``.

    With ``G = [0_{d(k_c-1)}, g, 0_{d(N-k_c)}]`` and ``E = Upsilon e0 + Psi U``, the
    constraint ``g @ e[k_c|k] <= c`` reads ``(G @ Psi) U <= c - G @ Upsilon e0``.
    (The paper's (11) has ``A = -G Psi`` because its (10) is a ``>=``.)

    Parameters
    ----------
    item : CollisionConstraint
        One constraint ``g @ e[k_c|k] <= c`` at prediction step ``k_c``.
    Upsilon : array_like, shape (N d, d)
        Free response of the stacked prediction ``E = Upsilon e0 + Psi U``.
    Psi : array_like, shape (N d, N d)
        Forced response.
    e0 : array_like, shape (d,)
        The current error.

    Returns
    -------
    Stacked
        ``A`` of shape (1, N d) and ``b`` of shape (1,).
    """
    g = item.halfspace.row
    Y, P, e, N = _check_prediction(Upsilon, Psi, e0, g.shape[0])
    if not 1 <= item.step <= N:
        raise DimensionError(f"item.step: expected 1 <= step <= N = {N}, got {item.step}")
    d = g.shape[0]
    G = np.zeros(N * d)
    G[(item.step - 1) * d : item.step * d] = g
    return Stacked(_readonly((G @ P)[None, :]), _readonly(np.array([item.halfspace.c - G @ Y @ e])))


# --------------------------------------------------------------------------- slots


@dataclass(frozen=True, eq=False)
class CollisionSlots:
    """Parameter values of ``S`` fixed half-space slots of one robot's MPC.

    Slot ``s`` is ``sum_j G[s, j] @ e[j+1|k] <= c[s]`` (row ``j`` of ``G`` acts on
    ``e[j+1|k]``, i.e. block ``j`` of ``E_k``). Unused slots are ``0 <= 1``.

    Attributes
    ----------
    G : ndarray, shape (S, N, d)
    c : ndarray, shape (S,)
    kept : tuple of CollisionConstraint
        The constraints placed in slots ``0..len(kept)-1``, nearest first.
    dropped : int
        How many constraints did not fit (the farthest ones).
    """

    G: NDArray[np.float64]
    c: NDArray[np.float64]
    kept: tuple[CollisionConstraint, ...] = field(default=())
    dropped: int = 0

    @property
    def n_active(self) -> int:
        """Number of slots holding a constraint."""
        return len(self.kept)

    def stacked(self, Upsilon: ArrayLike, Psi: ArrayLike, e0: ArrayLike) -> Stacked:
        """All slots as ``A U <= b`` with ``A`` (S, N d) and ``b`` (S,); unused rows ``0 <= 1``.

        Parameters
        ----------
        Upsilon : array_like, shape (N d, d)
            Free response of the stacked prediction ``E = Upsilon e0 + Psi U``.
        Psi : array_like, shape (N d, N d)
            Forced response.
        e0 : array_like, shape (d,)
            The current error.
        """
        S, N, d = self.G.shape
        Y, P, e, n_pred = _check_prediction(Upsilon, Psi, e0, d)
        if n_pred != N:
            raise DimensionError(f"Upsilon: expected shape ({N * d}, {d}), got {Y.shape}")
        Gf = self.G.reshape(S, N * d)
        return Stacked(_readonly(Gf @ P), _readonly(self.c - Gf @ (Y @ e)))


def to_slots(constraints: Iterable[CollisionConstraint], S: int, N: int, d: int) -> CollisionSlots:
    """Fill ``S`` slots with one robot's constraints, nearest neighbours first.

    Parameters
    ----------
    constraints : iterable of CollisionConstraint
        All for the same robot, each with ``1 <= step <= N`` and ``len(g) == d``.
    S, N, d : int
        Slots (``S >= 0``), horizon (``N >= 1``), dimension (``d >= 1``).

    Returns
    -------
    CollisionSlots
        When there are more than ``S`` constraints, the ``S`` with the smallest
        detection distance are kept (ties by neighbour index); ``dropped`` counts the rest.

    Examples
    --------
    >>> h = constraint(detect([[[0, 0], [0, 0]], [[1, 0], [0.5, 0]]], 1.0)[0], [0, 0], 1.0)
    >>> slots = to_slots([h], 2, 1, 2)
    >>> slots.G[:, 0], slots.c, slots.dropped
    (array([[-1., -0.], [ 0.,  0.]]), array([-0.5,  1. ]), 0)
    """
    for name, v, lo in (("S", S, 0), ("N", N, 1), ("d", d, 1)):
        if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < lo:
            raise ParameterError(f"{name}: expected an integer >= {lo}, got {v!r}")
    items: Sequence[CollisionConstraint] = list(constraints)
    robots = {it.detection.robot for it in items}
    if len(robots) > 1:
        raise ParameterError(f"constraints: expected one robot's constraints, got robots {robots}")
    for it in items:
        if len(it.halfspace.g) != d:
            raise DimensionError(
                f"constraints: expected rows of dimension d = {d}, got {len(it.halfspace.g)}"
            )
        if not 1 <= it.step <= N:
            raise DimensionError(f"constraints: expected 1 <= step <= N = {N}, got {it.step}")
    ranked = sorted(items, key=lambda it: (it.detection.distance, it.detection.neighbour))
    kept = tuple(ranked[:S])
    G = np.zeros((S, N, d))
    c = np.ones(S)
    for s, it in enumerate(kept):
        G[s, it.step - 1] = it.halfspace.row
        c[s] = it.halfspace.c
    return CollisionSlots(_readonly(G), _readonly(c), kept, len(ranked) - len(kept))
