r"""The multi-step start block (issue #12): costs summed over the first m steps.

Every ladder of :mod:`segsets.bound` knows one thing per step, the one-step floor
``V*(e[k+1]) <= V*(e[k]) − dist_Q(e[k+1], Ω)²``, and ``benchmarks/certify_limit.py`` shows
that no certificate built on that alone can come within 3× of the observed steps on some
plants. The start block adds the dynamics for the first m steps, where the start is known.

F11. (Start block.) Under the assumptions of the ladder bound (``segsets.bound``, F1–F9),
let X_0 be a polytope containing e[0] (a point, or a region of starts) with
``V*(x) <= V_up`` on X_0, and for m >= 1 let

.. math:: J_m(X_0) = \min_{x ∈ X_0,\; u_0, …, u_{m−1} ∈ U}\; \sum_{t=1}^{m}
          \operatorname{dist}_Q(e_t, Ω)^2 + \operatorname{dist}_R(u_{t−1}, Φ)^2,
          \qquad e_t = A e_{t−1} + B u_{t−1},\ e_0 = x .

Summing F1 over the first m steps of the closed loop,
``V*(e[m]) <= V*(e[0]) − Σ_{k<m} ℓ_k``; the closed loop's own inputs lie in U and its start
in X_0, so the sum is one of the values minimised in J_m: ``V*(e[m]) <= V_up − J_m(X_0)``.
Any ``J_lower <= J_m(X_0)`` will do, and the ladder's worst-case descent (F8), which holds
from any time with V* below its start value, then runs from ``c = max(0, V_up − J_lower)``:
if it reaches 0 after T steps, e[m + T] ∈ Θ_1 and the closed loop is in Ω from step
``m + T + 1`` on, so ``τ <= m + ladder_descent(c)``.

The lower bound is weak duality, exact. With multipliers μ_t ∈ R^n (for ``y_t = e_t − z_t``)
and ν_s ∈ R^m (for ``q_s = u_s − w_s``), z_t ∈ Ω and w_s ∈ Φ the projection points, the
Lagrangian separates, and for **every** (μ, ν)

.. math:: J_m(X_0) \ge g(μ, ν) = \sum_t \big(−\tfrac14 μ_tᵀQ^{−1}μ_t − h_Ω(μ_t)\big)
          + \sum_s \big(−\tfrac14 ν_sᵀR^{−1}ν_s − h_Φ(ν_s)\big)
          + \sum_s \min_{u∈U} c_sᵀu + \min_{x∈X_0} (Ax)ᵀλ_1 ,

with the costates ``λ_{m+1} = 0``, ``λ_t = μ_t + Aᵀλ_{t+1}`` and ``c_s = Bᵀλ_{s+1} + ν_s``;
h_P is the support function, a maximum over P's exact vertices, and the two minima are over
the exact vertices of U and X_0 (linear functions on polytopes). Proof: minimise
``yᵀQy − μᵀy`` at ``y = Q⁻¹μ/2`` (likewise q), z over Ω, w over Φ, each u_s over U and x over
X_0; the inner minimum of the Lagrangian over a superset of the feasible set is at most its
value at the minimiser (the equality terms vanish there). Q and R are their exact symmetric
parts (Q, R ≻ 0 as the ladder assumes; with R singular ν = 0, dropping the input term,
which is >= 0). The multipliers come from a float QP (``μ_t = 2Q y_t``, ``ν_s = 2R q_s`` at
its optimum, the stationarity conditions), but g is evaluated in ``Fraction``s from them, so
a poor solve gives a smaller J_lower, never a wrong one. :func:`recheck_start_block`
re-evaluates g from the stored multipliers with no solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets import exact

if TYPE_CHECKING:
    from segsets.bound import Ladder
    from segsets.sets import DesiredSets, LinearSystem

__all__ = [
    "MULTISTEP",
    "StartBlock",
    "block_lengths",
    "j_lower",
    "recheck_start_block",
    "start_block",
]

FloatArray = NDArray[np.float64]

#: Name of the start-block bound in ``tau_bounds``.
MULTISTEP = "multistep"
#: Block lengths tried beyond the horizon (the loop may need a few steps more than N).
EXTRA_LENGTHS = 2
#: Above this many candidate lengths, only a geometric selection is solved.
ALL_LENGTHS_UP_TO = 12


@dataclass(frozen=True, eq=False)
class StartBlock:
    """One start block: ``τ <= m + ladder_descent(max(0, V_up − J_lower))``.

    Attributes
    ----------
    m : int
        Block length (steps whose costs are summed).
    mu : tuple of tuple of float
        The multipliers μ_1..μ_m (of ``e_t − z_t``), as floats read exactly.
    nu : tuple of tuple of float
        The multipliers ν_0..ν_{m−1} (of ``u_s − w_s``); zeros when R is not ≻ 0.
    J_lower : Fraction
        ``max(0, g(μ, ν))``, the exact lower bound on J_m over the starts.
    V_upper : Fraction
        The exact upper bound of V* over the starts that the block starts from.
    c : Fraction
        ``max(0, V_upper − J_lower)``: a bound on V*(e[m]).
    ladder : str
        The ladder method (``"ladder"`` or ``"value_ladder"``) whose descent runs from c.
    tau : int
        The bound ``m + ladder_descent(c)``.
    """

    m: int
    mu: tuple
    nu: tuple
    J_lower: Fraction
    V_upper: Fraction
    c: Fraction
    ladder: str
    tau: int


def block_lengths(N: int) -> list[int]:
    """The block lengths m tried: all of 1..N+2 for short horizons, else a geometric set.

    Parameters
    ----------
    N : int
        The horizon.

    Examples
    --------
    >>> block_lengths(3)
    [1, 2, 3, 4, 5]
    >>> block_lengths(40)
    [1, 2, 3, 4, 6, 8, 11, 16, 23, 32, 40, 41, 42]
    """
    top = int(N) + EXTRA_LENGTHS
    if top <= ALL_LENGTHS_UP_TO:
        return list(range(1, top + 1))
    out = {1, 2, 3, 4}
    v = 4.0
    while v < N:
        out.add(int(round(v)))
        v *= np.sqrt(2.0)
    out.update(range(int(N), top + 1))
    return sorted(m for m in out if 1 <= m <= top)


class _Data:
    """The exact data g needs: A, B, Q⁻¹, R⁻¹ (or None) and the exact vertices of Ω, Φ, U."""

    def __init__(self, system: LinearSystem, sets: DesiredSets, Q: FloatArray, R: FloatArray):
        from segsets.bound import _exact_matrix, _exact_pts

        self.n, self.p = system.n, system.m
        self.A = _exact_matrix(system.A, name="A")
        self.B = _exact_matrix(system.B, name="B")
        Qf, Rf = _exact_matrix(Q, name="Q"), _exact_matrix(R, name="R")
        self.Qs = [[(Qf[i][j] + Qf[j][i]) / 2 for j in range(self.n)] for i in range(self.n)]
        self.Rs = [[(Rf[i][j] + Rf[j][i]) / 2 for j in range(self.p)] for i in range(self.p)]
        if not _positive_definite(self.Qs):
            raise exact.ExactCheckError("Q is not positive definite: no start block")
        self.Qinv = _inverse(self.Qs)
        # R not ≻ 0: ν = 0 (the input term is dropped)
        self.Rinv: list | None = _inverse(self.Rs) if _positive_definite(self.Rs) else None
        # exact vertices of the H-representations the MPC and PlanChecker use (not
        # .minimal(), whose rows of a flat set are rebuilt from float vertices)
        self.VO = _exact_pts(sets.Omega)
        self.VP = _exact_pts(sets.phi)
        self.VU = _exact_pts(system.U)


def _positive_definite(M: list) -> bool:
    """An exactly symmetric Fraction matrix is ≻ 0: every pivot of its elimination is > 0."""
    a = [list(r) for r in M]
    k = len(a)
    for c in range(k):
        if a[c][c] <= 0:
            return False
        for r in range(c + 1, k):
            f = a[r][c] / a[c][c]
            if f:
                a[r] = [x - f * y for x, y in zip(a[r], a[c])]
    return True


def _inverse(M: list) -> list:
    """``M⁻¹`` exactly, column by column (:func:`segsets.bound._solve_exact`)."""
    from segsets.bound import _solve_exact

    k = len(M)
    cols = [_solve_exact(M, [Fraction(int(i == j)) for i in range(k)]) for j in range(k)]
    return [[cols[j][i] for j in range(k)] for i in range(k)]


def _dot(a: list, b: tuple | list) -> Fraction:
    return sum((x * y for x, y in zip(a, b)), Fraction(0))


def _matT_vec(M: list, v: list) -> list:
    """``Mᵀ v`` exactly."""
    return [sum((M[i][j] * v[i] for i in range(len(M))), Fraction(0)) for j in range(len(M[0]))]


def j_lower(data: _Data, starts: list, mu: tuple, nu: tuple) -> Fraction:
    """The exact weak-dual value ``g(μ, ν)`` of F11 (module docstring), not clipped at 0.

    Parameters
    ----------
    data : _Data
        The exact A, B, Q⁻¹, R⁻¹ and vertex sets.
    starts : list of tuple of Fraction
        The exact vertices of X_0 (one point for a single start).
    mu, nu : tuple of sequences of float
        The multipliers μ_1..μ_m and ν_0..ν_{m−1}, read exactly.
    """
    from segsets.bound import _qform

    m = len(mu)
    M = [[Fraction(float(v)) for v in row] for row in mu]
    Nu = [[Fraction(float(v)) for v in row] for row in nu]
    if data.Rinv is None:
        Nu = [[Fraction(0)] * data.p for _ in range(m)]
    g = Fraction(0)
    for mt in M:
        g -= _qform(mt, data.Qinv) / 4 + max(_dot(mt, v) for v in data.VO)
    for ns in Nu:
        if any(ns):
            assert data.Rinv is not None
            g -= _qform(ns, data.Rinv) / 4 + max(_dot(ns, v) for v in data.VP)
    lam = [Fraction(0)] * data.n  # λ_{m+1}
    lams: list[list[Fraction]] = [lam] * (m + 2)
    for t in range(m, 0, -1):  # λ_t = μ_t + Aᵀ λ_{t+1}
        lams[t] = [a + b for a, b in zip(M[t - 1], _matT_vec(data.A, lams[t + 1]))]
    for s in range(m):  # c_s = Bᵀ λ_{s+1} + ν_s, minimised over U's vertices
        cs = [a + b for a, b in zip(_matT_vec(data.B, lams[s + 1]), Nu[s])]
        g += min(_dot(cs, u) for u in data.VU)
    Al = _matT_vec(data.A, lams[1])  # (A x)ᵀ λ_1 = xᵀ (Aᵀ λ_1)
    g += min(_dot(Al, x) for x in starts)
    return g


def _block_c(
    data: _Data, starts: list, mu: tuple, nu: tuple, V_upper: Fraction
) -> tuple[Fraction, Fraction]:
    """``(J_lower, c)``: ``max(0, g(μ, ν))`` and ``max(0, V_upper − J_lower)``."""
    J = max(Fraction(0), j_lower(data, starts, mu, nu))
    return J, max(Fraction(0), V_upper - J)


def _float_block(
    system: LinearSystem,
    sets: DesiredSets,
    Q: FloatArray,
    R: FloatArray,
    starts: FloatArray,
    m: int,
) -> tuple[tuple, tuple] | None:
    """Multipliers (μ, ν) from the float QP of J_m over conv(starts), or None on failure."""
    import cvxpy as cp

    from segsets.mpc import _clarabel_options, stacked_prediction
    from segsets.tolerance import SOLVER_TOL

    n, p = system.n, system.m
    Qs, Rs = 0.5 * (Q + Q.T), 0.5 * (R + R.T)
    Lq = np.linalg.cholesky(Qs)
    try:
        Lr = np.linalg.cholesky(Rs)
    except np.linalg.LinAlgError:
        Lr = None
    # stacked prediction: vec(e_1..e_m) = F x + G vec(u_0..u_{m-1})
    F, G = stacked_prediction(system.A, system.B, m)
    th = cp.Variable(len(starts), nonneg=True)
    u, z, w = cp.Variable((m, p)), cp.Variable((m, n)), cp.Variable((m, p))
    es = F @ (starts.T @ th) + G @ cp.vec(u.T, order="F")
    cons = [
        cp.sum(th) == 1,
        system.U.A @ u.T <= system.U.b[:, None],
        sets.Omega.A @ z.T <= sets.Omega.b[:, None],
        sets.phi.A @ w.T <= sets.phi.b[:, None],
    ]
    Yd = cp.reshape(es, (n, m), order="F") - z.T  # column t: e_{t+1} − z_t
    cost = cp.sum_squares(Lq.T @ Yd)
    if Lr is not None:
        cost = cost + cp.sum_squares(Lr.T @ (u - w).T)
    prob = cp.Problem(cp.Minimize(cost), cons)
    try:
        prob.solve(solver=cp.CLARABEL, **_clarabel_options(SOLVER_TOL))
    except cp.error.SolverError:
        return None
    if prob.status not in ("optimal", "optimal_inaccurate"):
        return None
    if u.value is None or w.value is None or Yd.value is None:
        return None
    Y, Uv, Wv = np.asarray(Yd.value), np.asarray(u.value), np.asarray(w.value)
    mu = tuple(tuple((2.0 * Qs @ Y[:, t]).tolist()) for t in range(m))
    if Lr is None:
        nu = tuple((0.0,) * p for _ in range(m))
    else:
        nu = tuple(tuple((2.0 * Rs @ (Uv[t] - Wv[t])).tolist()) for t in range(m))
    return mu, nu


def start_block(
    system: LinearSystem,
    sets: DesiredSets,
    Q: FloatArray,
    R: FloatArray,
    N: int,
    *,
    starts: list,
    V_upper: Fraction,
    ladders: dict,
    lengths: list[int] | None = None,
    plan_costs: list[float] | None = None,
) -> StartBlock | None:
    """The best start block over the block lengths and the certified ladders (F11).

    Parameters
    ----------
    system : LinearSystem
        The error dynamics with input set U.
    sets : DesiredSets
        The desired sets (Ω, Φ).
    Q, R : ndarray
        Weights of (7).
    N : int
        The horizon (sets the lengths tried, :func:`block_lengths`).
    starts : list of tuple of Fraction, keyword-only
        The exact vertices of the region of starts (one point for a single start).
    V_upper : Fraction, keyword-only
        An exact upper bound of V* over the starts (witness plans).
    ladders : dict of str to Ladder, keyword-only
        The certified ladders; the descent after the block uses each and keeps the best.
    lengths : list of int, keyword-only
        Block lengths to try (default :func:`block_lengths`).
    plan_costs : list of float, keyword-only
        The stage costs of a float plan from the start (a single start's witness plan), only
        to save solves: J_m is at most that plan's first m costs, so ``V_up −`` their sum
        bounds the block's c from below and the descent from it bounds the block's τ from
        below (up to float rounding). The lengths are solved in that predicted order until
        none can beat the best found. The bound itself does not depend on it.

    Returns
    -------
    StartBlock or None
        None when no length gave a certified bound (a failed solve only loses that length).
    """
    from segsets.bound import ladder_descent

    if not ladders or V_upper <= 0:
        return None
    try:
        data = _Data(system, sets, np.asarray(Q, float), np.asarray(R, float))
    except (exact.ExactCheckError, ValueError, np.linalg.LinAlgError):
        return None
    Sf = np.array([[float(c) for c in x] for x in starts])
    todo = list(lengths or block_lengths(N))
    bound_of: dict[int, int] = {}
    if plan_costs is not None:
        # J_m <= the plan's first m costs, so c >= V_up − those and the bound is at least the
        # one predicted from them: solve in predicted order, stop when none can do better
        cum = np.cumsum([0.0, *plan_costs])
        for m in todo:
            c_hat = max(0.0, float(V_upper) - float(cum[min(m, len(cum) - 1)]))
            ts = [ladder_descent(Fraction(c_hat), lad) for lad in ladders.values()]
            bound_of[m] = min((m + t for t in ts if t is not None), default=10**9)
        todo.sort(key=lambda m: (bound_of[m], m))
    best: StartBlock | None = None
    for m in todo:
        if best is not None and bound_of.get(m, 0) >= best.tau:
            break  # predicted order: no later length can beat the best one
        try:
            got = _float_block(system, sets, np.asarray(Q, float), np.asarray(R, float), Sf, m)
        except (np.linalg.LinAlgError, ValueError):  # e.g. a float Cholesky of Q that fails
            got = None
        if got is None:  # this length proposes no multipliers: it only loses its bound
            continue
        mu, nu = got
        J, c = _block_c(data, starts, mu, nu, V_upper)
        for name, lad in ladders.items():
            T = ladder_descent(c, lad)
            if T is None:
                continue
            if best is None or m + T < best.tau:
                best = StartBlock(m, mu, nu, J, V_upper, c, name, m + T)
    return best


def recheck_start_block(
    block: StartBlock,
    system: LinearSystem,
    sets: DesiredSets,
    Q: ArrayLike,
    R: ArrayLike,
    starts: list,
    ladder: Ladder,
) -> dict[str, bool]:
    """Re-check a start block in exact arithmetic, with no solver.

    Recomputes ``g(μ, ν)`` from the stored multipliers (:func:`j_lower`), ``c`` and the
    ladder's descent from it; the ladder itself is re-checked by
    :func:`segsets.bound.recheck_ladder`, and ``V_upper`` by the witness plans it came from.

    Parameters
    ----------
    block : StartBlock
        The block to re-check.
    system : LinearSystem
        The error dynamics it was built for.
    sets : DesiredSets
        The desired sets (Ω, Φ).
    Q, R : array_like
        Weights of (7).
    starts : list of tuple of Fraction
        The exact vertices of the region of starts.
    ladder : Ladder
        The ladder named by ``block.ladder``.

    Returns
    -------
    dict of str to bool
        ``"J_lower"``, ``"c"``, ``"tau"`` and ``"lengths"``; the block is sound when all hold
        and the ladder and V_upper are.
    """
    from segsets.bound import ladder_descent

    data = _Data(system, sets, np.asarray(Q, float), np.asarray(R, float))
    J, c = _block_c(data, starts, block.mu, block.nu, block.V_upper)
    T = ladder_descent(c, ladder)
    return {
        "lengths": block.m >= 1 and len(block.mu) == block.m and len(block.nu) == block.m,
        "J_lower": J == block.J_lower,
        "c": c == block.c,
        "tau": T is not None and block.m + T == block.tau,
    }
