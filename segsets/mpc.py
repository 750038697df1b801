r"""Finite-time MPC of Sec. III-A (eqs. (3)–(8)) with the collision room of (10)/(11).

This is the only module of segsets that builds cvxpy problems. One
:class:`FiniteTimeMPC` per robot is compiled once (DPP); afterwards only
:class:`cvxpy.Parameter` values change: the current error ``e[0|k]``, the desired
points of the literal cost, and the ``S`` collision slots.

The problem :math:`\mathcal P(e[k], \Omega_e)` solved at step ``k`` is

.. math::

    \min_{U_k}\ \mathbf V(e[k], \Omega_e; U_k) \quad\text{s.t.}\quad
    e[j+1|k] = A e[j|k] + B u_e[j|k] \ (3),\quad u_e[j|k] \in \mathcal U,\
    e[j+1|k] \in \mathcal E,\ e[N|k] \in \Omega_e \ (8),\quad
    \textstyle\sum_j G_s[j]\, e[j|k] \le c_s \ (10)/(11).

Cost (7), two readings (``cost=``)
----------------------------------
The paper's (5) defines the desired error ``e_kd[j]`` as the point of Ω_e closest to
``e[0|k]`` — the same point for every ``j`` — and (6) the desired input as the point of
Φ(Ω_e) closest to ``u_e[0|k]``, approximated by ``u_e[1|k-1]``. Both readings are offered
(see ``docs/paper_notes.md``, "Cost (7)"):

``"literal"``
    fixed desired points computed outside cvxpy by :meth:`Polytope.project_point`,
    ``e_kd = Π_Ω(e[0|k])`` and ``u_kd = Π_Φ(u_prev)`` with ``u_prev = u_e[1|k-1]``
    (at ``k = 0``, when there is no previous plan, ``u_kd = Π_Φ(0)``)::

        V = Σ_{j=1}^N (e_kd − e[j|k])ᵀ Q (·) + (u_kd − u_e[j−1|k])ᵀ R (·).

``"set"``
    the desired-set cost of the paper's ref. [15]: the projection points become decision
    variables ``y_j ∈ Ω_e`` (j = 1..N) and ``v_j ∈ Φ(Ω_e)`` (j = 0..N−1)::

        V = Σ_{j=1}^N (e[j|k] − y_j)ᵀ Q (·) + (u_e[j−1|k] − v_{j−1})ᵀ R (·),

    i.e. the sum of the Q- and R-weighted squared distances of the plan to Ω_e and Φ(Ω_e)
    (Euclidean distances times q, r when ``Q = qI``, ``R = rI``). A convex QP, no
    approximation; zero exactly when the plan enters Ω_e at ``j = 1`` with inputs in Φ.

The model
---------
The problem is condensed by the stacked prediction (4), ``E_k = Υ e[0|k] + Ψ U_k``: the
decision variable is ``U_k`` (literal) or ``[U_k; Y; Vp]`` (set), cost (7) is one
``quad_form`` with a constant PSD block matrix plus a parameter-affine linear term, and the
constraints (8) are rows in ``U_k`` whose right-hand sides are affine in ``e[0|k]``. Rows
of ``e ∈ E`` implied by the others and, for the set cost, ``Vp`` when ``U ⊆ Φ`` are left
out (exact reductions, see :meth:`FiniteTimeMPC._build`). :attr:`MPCSolution.V` is (7)
evaluated on the returned plan (:meth:`FiniteTimeMPC.cost_of`), the same on both paths.

Solving: the fast path
----------------------
cvxpy stays the modelling layer. At construction the compiled Clarabel data of the
problem is read through the public :meth:`cvxpy.Problem.get_problem_data`. DPP makes
that data (``P, q, A, b``) *affine* in the vector θ of parameter values, so the map
θ ↦ (q, b, A) is recovered **exactly** by evaluating the data at θ = 0 and at the unit
vectors of θ (p + 1 evaluations, each a sparse product inside cvxpy; no fitting). The
sparsity pattern of ``A`` is the union over those evaluations, kept with explicit zeros so
that Clarabel's ``update`` can change values. ``P`` and the cone sizes must not depend on
θ (they do not for this model; the build checks it). One :class:`clarabel.DefaultSolver`
is then created and reused: each solve updates ``q`` and ``b`` (and ``A`` when the
collision slots passed to :meth:`FiniteTimeMPC.solve` differ from the last solve's) and
calls ``solve``. The plan is read from the
solver's ``x`` at the column offset of the model's variable in the compiled problem
(``data["param_prob"].var_id_to_col``, a cvxpy internal), and the cones are made by
cvxpy's own ``clarabel_conif.dims_to_solver_cones``.

The path is accepted only after (i) the map reproduces ``get_problem_data`` at the test
parameter values to 1e-12 and (ii) status and applied input of a fast solve agree with
``problem.solve(solver=CLARABEL)`` to 1e-6 at two test points. Otherwise the controller
falls back to ``problem.solve`` and says why in :attr:`FiniteTimeMPC.path_note`. Both paths
use the same Clarabel settings (:func:`_clarabel_options`), so they take the same path
through the same data and agree even where the minimiser is not unique.

Backends (``solver=``, :mod:`segsets.backends`)
---------------------------------------------
``"clarabel"`` (the default) is the path above. ``"daqp"`` solves the *same* condensed QP,
with the same exact reductions, by DAQP's dual active-set method (:class:`_DaqpPath`): box
sets become simple bounds, the other rows of (8) and the collision slots keep their
right-hand sides affine in ``e0``, and one DAQP workspace per controller is reused (one
more with the slot rows, whose ``A`` is pushed only when the slots change). It is about 3×
faster than the Clarabel path on the paper's instances (``benchmarks/scaling.py``).
What DAQP does not solve to optimality, an infeasible problem included, is solved again by
Clarabel, so a status other than ``optimal`` is always Clarabel's verdict; a build whose
DAQP disagrees with Clarabel at test points (status, or the optimal value by more than
1e-6 relative) stays on Clarabel and says why in :attr:`FiniteTimeMPC.daqp_note`.

Two things keep a DAQP solve a function of its arguments (controllers are shared):

* its initial working set is passed every time (``sense``): empty, or the constraints of
  ``U`` active at ``warm_start`` (the shifted previous plan, an argument like ``u_prev``);
* the set cost's Hessian is singular (flat along ``U`` and ``Y`` moving together), and DAQP
  would then iterate proximal points from the workspace's last iterate, i.e. from another
  robot's solution. A tie-break ``ε‖U‖²``, ``ε = DAQP_TIKHONOV · max diag H`` (1e-7
  relative), makes it definite; the value moves by at most ``ε‖U*‖²`` and
  :attr:`MPCSolution.V` is still the plan's own cost (7).

Where the set cost's minimiser is not unique (a coordinate of ``e0`` within one step of Ω),
Clarabel and DAQP return different points of the same optimal face, so closed loops differ
between backends there; where it is unique the applied inputs agree to 1e-6
(``tests/test_mpc_daqp.py``). Certificates never depend on the backend: every witness is
re-checked in exact arithmetic (:mod:`segsets.bound`).

Examples
--------
The paper's leader: ``A = I``, ``B = 0.2 I``, ``U`` the box 2.5, ``E`` the box 50,
Ω_e the box 0.5 (ρ = 0.5, λ = 0.65, so Φ(Ω_e) = U):

>>> import numpy as np
>>> from types import SimpleNamespace
>>> from segsets import Polytope
>>> U = Polytope.cube(2, 2.5)
>>> leader = SimpleNamespace(A=np.eye(2), B=0.2 * np.eye(2), U=U, E=Polytope.cube(2, 50.0))
>>> mpc = FiniteTimeMPC(leader, Polytope.cube(2, 0.5), U, np.eye(2), np.eye(2), 10)
>>> mpc.path
'fast'
>>> sol = mpc.solve([3.0, 2.0])
>>> sol.status, sol.u0.round(6).tolist()
('optimal', [-2.5, -2.5])
>>> bool(np.all(np.abs(sol.E[-1]) <= 0.5 + 1e-7))
True
>>> mpc.solve([9.0, 0.0]).status          # outside Θ_10 = box 5.5: a status, no exception
'infeasible'
>>> mpc.first_solve([9.0, 0.0])
Traceback (most recent call last):
    ...
segsets.errors.InfeasibleError: e0: [9.0, 0.0] is not in Θ_10(Ω, U): ... horizon is N = 17
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from segsets._validate import as_int, as_matrix, as_scalar, as_vector
from segsets.backends import DEFAULT_SOLVER, check_solver
from segsets.errors import (
    DimensionError,
    EmptySetError,
    InfeasibleError,
    SegsetsError,
    SolverError,
)
from segsets.limits import check_horizon
from segsets.polytope import Polytope
from segsets.tolerance import (
    BOX_ROW_TOL,
    DAQP_FLAT_RTOL,
    DAQP_INF,
    DAQP_PRIMAL_TOL,
    DAQP_SINGULAR_RTOL,
    DAQP_TIKHONOV,
    DATA_MAP_TOL,
    FAST_PATH_CHECK_TOL,
    MATRIX_TOL,
    PROOF_MARGIN,
    PRUNE_COND_MAX,
    SOLVER_TOL,
    UNIT_ENTRY_TOL,
    WARM_ACTIVE_TOL,
)

__all__ = [
    "FiniteTimeMPC",
    "MPCSolution",
    "min_horizon",
    "stacked_prediction",
]

FloatArray = NDArray[np.float64]
CostReading = Literal["literal", "set"]

#: Clarabel's status words mapped to the explicit statuses of :class:`MPCSolution`
#: (cvxpy's vocabulary, so both paths speak the same language).
CLARABEL_STATUS: dict[str, str] = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
    "Unsolved": "solver_error",
    "CallbackTerminated": "user_limit",
}

#: Statuses that come with a primal solution.
SOLUTION_STATUSES = frozenset({"optimal", "optimal_inaccurate"})


class _System(Protocol):
    """What the MPC reads of a system (read-only: a frozen LinearSystem qualifies)."""

    @property
    def A(self) -> Any: ...
    @property
    def B(self) -> Any: ...
    @property
    def U(self) -> Polytope: ...
    @property
    def E(self) -> Polytope: ...


# ------------------------------------------------------------------- prediction (4)


def stacked_prediction(A: ArrayLike, B: ArrayLike, N: int) -> tuple[FloatArray, FloatArray]:
    """Υ and Ψ of the stacked prediction (4), ``E_k = Υ e[0|k] + Ψ U_k``.

    ``E_k = [e[1|k]; …; e[N|k]]`` (N n) and ``U_k = [u[0|k]; …; u[N−1|k]]`` (N m) stack the
    predictions of (3): block row ``j`` of Υ is ``A^{j+1}``, block ``(j, i)`` of Ψ is
    ``A^{j−i} B`` for ``i <= j`` and zero above the diagonal.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    N : int
        Prediction horizon, ``N >= 1``.

    Returns
    -------
    Upsilon : ndarray, shape (N n, n)
    Psi : ndarray, shape (N n, N m)

    Examples
    --------
    >>> Y, P = stacked_prediction([[1.0]], [[0.5]], 3)
    >>> Y.ravel().tolist(), P.tolist()
    ([1.0, 1.0, 1.0], [[0.5, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.5, 0.5]])
    """
    Am = as_matrix("A", A)
    n = Am.shape[0]
    if Am.shape != (n, n):
        raise DimensionError(f"A: expected a square matrix, got shape {Am.shape}")
    Bm = as_matrix("B", B, (n, None))
    N = _check_horizon(N)
    m = Bm.shape[1]
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(Am @ powers[-1])
    Upsilon = np.vstack(powers[1:])
    Psi = np.zeros((N * n, N * m))
    for j in range(N):
        for i in range(j + 1):
            Psi[j * n : (j + 1) * n, i * m : (i + 1) * m] = powers[j - i] @ Bm
    return Upsilon, Psi


def _check_horizon(N: Any, name: str = "N") -> int:
    """A horizon: a positive integer (DimensionError, as the MPC's other shape checks), at
    most MAX_HORIZON (refused before any allocation)."""
    return check_horizon(as_int(name, N, low=1, error=DimensionError), name=name)


# ------------------------------------------------------------- smallest horizon


def _horizon_feasible(
    A: FloatArray, B: FloatArray, U: Polytope, E: Polytope, Omega: Polytope, e0: FloatArray, k: int
) -> bool:
    """Is the admissible set (8) with horizon ``k`` non-empty at ``e0``? (one LP, HiGHS)."""
    Y, P = stacked_prediction(A, B, k)
    n, m = B.shape
    free = Y @ e0
    rows = [np.kron(np.eye(k), U.A)]
    rhs = [np.tile(U.b, k)]
    if k > 1:
        EA = np.kron(np.eye(k - 1), E.A)
        rows.append(EA @ P[: (k - 1) * n])
        rhs.append(np.tile(E.b, k - 1) - EA @ free[: (k - 1) * n])
    T = np.vstack([E.A, Omega.A])
    rows.append(T @ P[(k - 1) * n :])
    rhs.append(np.concatenate([E.b, Omega.b]) - T @ free[(k - 1) * n :])
    res = linprog(
        np.zeros(k * m),
        A_ub=np.vstack(rows),
        b_ub=np.concatenate(rhs),
        bounds=[(None, None)] * (k * m),
        method="highs",
    )
    if res.status == 0:
        return True
    if res.status == 2:
        return False
    raise SolverError(f"horizon LP failed (HiGHS status {res.status}): {res.message}")


def min_horizon(system: _System, Omega: Polytope, e0: ArrayLike, *, K: int = 200) -> int:
    """The smallest horizon ``N <= K`` for which the admissible set (8) is non-empty at ``e0``.

    That is the smallest ``N`` with ``e0 ∈ Θ_N(Ω, U)`` in the sense of (8): some input
    sequence in ``U`` keeps ``e[1..N]`` in ``E`` and ends in Ω at step ``N``. When
    :func:`segsets.sets.min_steps` is importable its answer (the smallest ``k`` with
    ``e0 ∈ Θ_k``, a lower bound) starts the scan; each candidate is confirmed by an LP.
    For a control-invariant Ω both agree; for other Ω the LP has the last word.

    Parameters
    ----------
    system : LinearSystem or object with ``A``, ``B``, ``U``, ``E``
        The error dynamics ``e⁺ = A e + B u`` with input set ``U`` and state set ``E``
        (a duck-typed object is searched from ``N = 1``, without the sets' lower bound).
    Omega : Polytope
        The terminal set Ω the plan must end in at step ``N``.
    e0 : array_like (n,)
        The start error.
    K : int, keyword-only
        The largest horizon tried (default 200); a positive integer.

    Returns
    -------
    int
        The smallest feasible horizon ``N`` in ``1..K``.

    Raises
    ------
    InfeasibleError
        No horizon up to ``K`` is feasible.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> sys = SimpleNamespace(A=np.eye(2), B=0.2 * np.eye(2), U=Polytope.cube(2, 2.5),
    ...                       E=Polytope.cube(2, 50.0))
    >>> min_horizon(sys, Polytope.cube(2, 0.5), [5.0, -2.0])
    9
    """
    A, B, U, E = _system_data(system)
    x0 = as_vector("e0", e0, A.shape[0])
    K = _check_horizon(K, "K")
    start = 1
    from segsets.sets import LinearSystem, min_steps  # (lazy: sets imports nothing of the MPC)

    if isinstance(system, LinearSystem) and E.contains(x0):
        try:  # a lower bound from the sets: the search below starts there
            start = max(1, int(min_steps(system, Omega, x0, K=K).steps))
        except InfeasibleError:
            start = K + 1
        except SegsetsError:  # the bound is only a shortcut: search from 1
            start = 1
    for k in range(start, K + 1):
        if _horizon_feasible(A, B, U, E, Omega, x0, k):
            return k
    raise InfeasibleError(
        f"e0: {x0.tolist()} cannot reach Omega within any horizon N <= K = {K} (e0 ∉ Θ_K(Ω, U))"
    )


def _implied_error_rows(
    A: FloatArray, B: FloatArray, U: Polytope, E: Polytope, Omega: Polytope, N: int
) -> NDArray[np.bool_]:
    """Which rows of ``e[j|k] ∈ E`` (j = 1..N) the rest of (8) does not imply: ``keep[j-1, i]``.

    Any admissible ``e[j|k]`` reaches Ω in ``k = N − j`` steps with inputs in ``U``, so for
    invertible ``A`` it lies in ``A^{-k} Ω ⊕ ⨁_t (−A^{-1-t} B U)``, whose support in the
    direction ``a_i`` is ``h_Ω(A^{-kᵀ} a_i) + Σ_{t<k} h_U(−(A^{-1-t} B)ᵀ a_i)`` (exact, from
    the vertices). A row with support below ``b_i`` by a margin is implied and may be left
    out without changing (8). With ``A`` (nearly) singular every row is kept.
    """
    keep = np.ones((N, E.n_halfspaces), dtype=bool)
    if np.linalg.cond(A) > PRUNE_COND_MAX or len(Omega.vertices) == 0 or len(U.vertices) == 0:
        return keep
    Ainv = np.linalg.inv(A)
    margin = PROOF_MARGIN * max(1.0, float(np.abs(E.b).max()))
    D = E.A.T.copy()  # columns: A^{-kᵀ} a_i
    hU = np.zeros(E.n_halfspaces)
    M = Ainv @ B  # A^{-1-t} B, t = 0, 1, …
    for k in range(N):  # block j = N − k
        h = Omega.support(D.T) + hU
        keep[N - 1 - k] = h > E.b - margin
        hU = hU + U.support(-(M.T @ E.A.T).T)
        M = Ainv @ M
        D = Ainv.T @ D
    return keep


# ----------------------------------------------------------------------- solution


@dataclass(frozen=True, eq=False)
class MPCSolution:
    """One solve of the finite-time MPC.

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"``, ``"infeasible_inaccurate"``,
        ``"unbounded"``, ``"user_limit"`` or ``"solver_error"`` (cvxpy's words).
    solver_status : str
        The solver's own word (Clarabel's ``SolverStatus`` on the fast path; cvxpy's status,
        or the text of cvxpy's ``SolverError``, on the cvxpy path).
    U : ndarray (N, m) or None
        Inputs ``u_e[0|k] … u_e[N−1|k]``; ``None`` unless :attr:`ok`.
    E : ndarray (N+1, n) or None
        Errors ``e[0|k] … e[N|k]``; row 0 is ``e0``.
    V : float
        The optimal cost (7) in the chosen reading, evaluated on the returned plan
        (:meth:`FiniteTimeMPC.cost_of`; for the set cost with the returned ``Y``, ``Vp``);
        NaN unless :attr:`ok`.
    u0 : ndarray (m,) or None
        The applied input ``u_e[0|k]`` (= ``U[0]``).
    Y, Vp : ndarray or None
        Set cost only: the projection points ``y_1..y_N`` ∈ Ω (N×n) and
        ``v_0..v_{N−1}`` ∈ Φ (N×m).
    e_kd, u_kd : ndarray or None
        Literal cost only: the desired points (5) and (6) used in this solve.
    solve_time : float
        Wall-clock seconds of the whole call (parameter update, solve, recovery).
    iterations : int
        Interior-point or active-set iterations (−1 if unknown).
    path : str
        ``"daqp"`` (DAQP), ``"fast"`` (direct Clarabel) or ``"cvxpy"`` (``problem.solve``).
    """

    status: str
    solver_status: str
    U: FloatArray | None
    E: FloatArray | None
    V: float
    u0: FloatArray | None
    Y: FloatArray | None
    Vp: FloatArray | None
    e_kd: FloatArray | None
    u_kd: FloatArray | None
    solve_time: float
    iterations: int
    path: str

    @property
    def ok(self) -> bool:
        """A primal solution is present (status optimal or optimal_inaccurate)."""
        return self.status in SOLUTION_STATUSES


# ------------------------------------------------------------------- validation


def _system_data(system: Any) -> tuple[FloatArray, FloatArray, Polytope, Polytope]:
    for attr in ("A", "B", "U", "E"):
        if not hasattr(system, attr):
            raise DimensionError(
                f"system: expected an object with A, B, U, E (a LinearSystem), "
                f"got {type(system).__name__} without {attr!r}"
            )
    A = as_matrix("system.A", system.A)
    n = A.shape[0]
    if A.shape != (n, n):
        raise DimensionError(f"system.A: expected a square matrix, got shape {A.shape}")
    B = as_matrix("system.B", system.B, (n, None))
    m = B.shape[1]
    for name, P, dim in (("system.U", system.U, m), ("system.E", system.E, n)):
        if not isinstance(P, Polytope):
            raise DimensionError(f"{name}: expected a Polytope, got {type(P).__name__}")
        if P.dim != dim:
            raise DimensionError(f"{name}: expected a polytope in R^{dim}, got R^{P.dim}")
    return A, B, system.U, system.E


def _weight_factor(name: str, W: ArrayLike, k: int, *, definite: bool) -> FloatArray:
    """Check a weight (symmetric, PSD or PD) and return ``L`` with ``LᵀL = W`` (rank rows)."""
    M = as_matrix(name, W)
    if M.shape != (k, k):
        raise DimensionError(f"{name}: expected shape ({k}, {k}), got {M.shape}")
    scale = max(1.0, float(np.abs(M).max()))
    if not np.allclose(M, M.T, rtol=0.0, atol=MATRIX_TOL * scale):
        raise DimensionError(
            f"{name}: expected a symmetric matrix, got asymmetry {float(np.abs(M - M.T).max()):.3g}"
        )
    M = 0.5 * (M + M.T)
    w, V = np.linalg.eigh(M)
    floor = MATRIX_TOL * scale
    if definite and w[0] <= floor:
        raise DimensionError(
            f"{name}: expected a positive definite matrix (R ≻ 0), got smallest "
            f"eigenvalue {w[0]:.3g}"
        )
    if not definite and w[0] < -floor:
        raise DimensionError(
            f"{name}: expected a positive semidefinite matrix (Q ⪰ 0), got "
            f"smallest eigenvalue {w[0]:.3g}"
        )
    if definite:
        return np.asarray(np.linalg.cholesky(M).T, dtype=np.float64)
    keep = w > floor
    out: FloatArray = np.sqrt(w[keep])[:, None] * V[:, keep].T
    return out


def _check_set(name: str, P: Any, dim: int) -> Polytope:
    if not isinstance(P, Polytope):
        raise DimensionError(f"{name}: expected a Polytope, got {type(P).__name__}")
    if P.dim != dim:
        raise DimensionError(f"{name}: expected a polytope in R^{dim}, got R^{P.dim}")
    if P.is_empty:
        raise EmptySetError(f"{name}: expected a non-empty polytope, got an empty one")
    return P


def _projector(P: Polytope) -> Any:
    """Euclidean projection onto ``P``: clipping for an axis-aligned box, else ``project_point``."""
    A = P.A
    nz = np.abs(A) > 0
    if np.all(nz.sum(axis=1) == 1) and np.allclose(np.abs(A[nz]), 1.0, rtol=0, atol=UNIT_ENTRY_TOL):
        axis = np.argmax(nz, axis=1)
        sign = A[np.arange(len(A)), axis]
        hi = np.full(P.dim, np.inf)
        lo = np.full(P.dim, -np.inf)
        for i, (k, sg) in enumerate(zip(axis, sign)):
            if sg > 0:
                hi[k] = min(hi[k], P.b[i])
            else:
                lo[k] = max(lo[k], -P.b[i])
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi):
            return lambda x: np.minimum(np.maximum(x, lo), hi)
    return P.project_point


# --------------------------------------------------------------------- the MPC


class FiniteTimeMPC:
    """The per-robot finite-time MPC of Sec. III-A, compiled once, re-solved by parameters.

    Parameters
    ----------
    system : LinearSystem
        Anything with ``A`` (n×n), ``B`` (n×m), ``U`` (Polytope in R^m), ``E`` (in R^n):
        the prediction model (3) and the sets of (8).
    Omega : Polytope
        Ω_e ⊂ R^n: terminal set of (8) and target of the cost.
    Phi : Polytope
        Φ(Ω_e) ⊂ R^m: the desired input set of (6) and of the set cost.
    Q : array_like (n, n)
        Symmetric, positive semidefinite (may be singular).
    R : array_like (m, m)
        Symmetric, positive definite.
    N : int
        Prediction horizon, ``N >= 1``.
    cost : {"set", "literal"}, keyword-only
        The reading of cost (7), see the module docstring.
    collision_slots : int, keyword-only
        Number ``S`` of half-space slots ``Σ_j G_s[j]·e[j|k] <= c_s`` (10)/(11); inactive
        slots are ``0 <= 1``.
    solver_tol : float, keyword-only
        Clarabel's ``tol_gap_abs``, ``tol_gap_rel`` and ``tol_feas`` (both paths).
    step_slots : int, keyword-only
        ``K`` half-space slots *per prediction step*: ``h · e[j|k] <= c`` on one
        ``e[j|k]`` each, ``K`` for every ``j = 1 … N`` (the safe avoidance scheme's rows,
        :mod:`segsets.avoidance`). They cost ``N·K·(n + 2)`` parameters where a general
        slot costs ``N·n + 2``, which keeps the fast path's build cheap.
    terminal : Polytope, keyword-only, optional
        The terminal set of (8), Ω_e by default. The safe avoidance scheme also builds a
        *relaxed* controller with ``terminal = E`` (no terminal constraint), for steps at
        which its half-spaces leave the finite-time problem infeasible
        (:mod:`segsets.avoidance`); the cost still pulls toward Ω_e.
    solver : {"clarabel", "daqp", "auto"}, keyword-only
        The QP backend (:mod:`segsets.backends`). ``"daqp"``/``"auto"``: DAQP's dual
        active-set method on the same condensed QP (:class:`_DaqpPath`), checked against
        Clarabel at build (else Clarabel, with the reason in :attr:`daqp_note`); every
        solve DAQP does not finish with a solution is solved again by Clarabel.

    Attributes
    ----------
    problem : cvxpy.Problem
        The compiled problem (DPP); never rebuilt.
    build_count : int
        How many times a cvxpy problem was built by this object (always 1).
    path : str
        ``"fast"`` or ``"cvxpy"``; :attr:`path_note` says why when it is ``"cvxpy"``.
    backend : str
        ``"daqp"`` or ``"clarabel"``: the solver of a default solve.
    reductions : dict
        The exact reductions applied (see :meth:`_build`).
    Upsilon, Psi : ndarray
        The stacked prediction (4) used by the model.

    Raises
    ------
    DimensionError
        Shapes, symmetry or definiteness of ``Q``, ``R``; ``N``; ``cost``; ``collision_slots``.
    EmptySetError
        Ω or Φ is empty.
    """

    def __init__(
        self,
        system: _System,
        Omega: Polytope,
        Phi: Polytope,
        Q: ArrayLike,
        R: ArrayLike,
        N: int,
        *,
        cost: CostReading = "set",
        collision_slots: int = 0,
        solver_tol: float = SOLVER_TOL,
        terminal: Polytope | None = None,
        step_slots: int = 0,
        solver: str = DEFAULT_SOLVER,
    ) -> None:
        A, B, U, E = _system_data(system)
        n, m = B.shape
        self._system = system
        self.A, self.B, self.U, self.E = A, B, U, E
        self.n, self.m = n, m
        self.N = _check_horizon(N)
        self.Omega = _check_set("Omega", Omega, n)
        self.terminal = self.Omega if terminal is None else _check_set("terminal", terminal, n)
        self.Phi = _check_set("Phi", Phi, m)
        self._proj_Omega = _projector(self.Omega)
        self._proj_Phi = _projector(self.Phi)
        LQ = _weight_factor("Q", Q, n, definite=False)
        LR = _weight_factor("R", R, m, definite=True)
        self.Q = LQ.T @ LQ
        self.R = LR.T @ LR
        if cost not in ("literal", "set"):
            raise DimensionError(f"cost: expected 'literal' or 'set', got {cost!r}")
        self.cost: CostReading = cost
        S = collision_slots
        if isinstance(S, bool) or not isinstance(S, int | np.integer) or S < 0:
            raise DimensionError(f"collision_slots: expected an integer >= 0, got {S!r}")
        self.S = int(S)
        K = step_slots
        if isinstance(K, bool) or not isinstance(K, int | np.integer) or K < 0:
            raise DimensionError(f"step_slots: expected an integer >= 0, got {K!r}")
        self.K = int(K)
        self.solver_tol = as_scalar(
            "solver_tol", solver_tol, low=0.0, high=1.0, low_open=True, high_open=True
        )
        self.Upsilon, self.Psi = stacked_prediction(A, B, self.N)
        self.build_count = 0
        self._G = np.zeros((self.S, self.N * n))
        self._c = np.ones(self.S)
        self._Hv = np.zeros((self.N * self.K, n))
        self._hc = np.ones(self.N * self.K)
        self._params_stale = False
        self._slots_idle = True  # _G, _c are the inactive slots (a shortcut for collision=None)
        self._rows_idle = True
        self._build()
        self._fast: _FastPath | None = None
        self._fast_stale = False
        self._fast, self.path_note = _FastPath.try_build(self)
        self.solver = check_solver(solver)
        self._daqp: _DaqpPath | None = None
        self.daqp_note = ""
        nz = int(self._x.size)
        if self.solver == "auto" and nz > DAQP_AUTO_MAX_VARS:
            self.daqp_note = (
                f"auto: Clarabel, the QP has {nz} variables (> {DAQP_AUTO_MAX_VARS}, where "
                f"DAQP's dense factorisation stops paying)"
            )
        elif self.solver in ("auto", "daqp"):
            self._daqp, self.daqp_note = _DaqpPath.try_build(self)

    # ----------------------------------------------------------------- building

    def _build(self) -> None:
        """Build the cvxpy problem (called once, from ``__init__``).

        The model is condensed by (4): ``E_k = Υ e0 + Ψ U_k`` is an expression, and the
        decision variable is ``x = [U_k; Y; Vp]`` (set cost) or ``U_k`` (literal). Cost (7)
        is then one ``quad_form(x, H)`` with a constant block matrix, PSD by construction,
        plus a linear term affine in the parameters; its parameter-quadratic constant is
        not DPP and is left out of cvxpy — :attr:`MPCSolution.V` is (7) evaluated on the
        returned plan instead. cvxpy adds no auxiliary variables. Two exact reductions
        shrink the QP (recorded in :attr:`reductions`):

        * rows of ``e[j|k] ∈ E`` implied by the terminal constraint and ``u ∈ U``
          (:func:`_implied_error_rows`) are left out — the admissible set (8) is unchanged;
        * for the set cost, when ``U ⊆ Φ`` (the paper's leader: Φ = U) the input term
          vanishes on every admissible plan and ``Vp`` is dropped (then ``Vp = U``).

        The collision slots need ``G Υ e0``, a product of two parameters (not DPP): it is
        the parameter ``g0``, computed outside cvxpy like the desired points.
        """
        n, m, N = self.n, self.m, self.N
        self.build_count += 1
        nu, ne = N * m, N * n
        Ups, Psi = self.Upsilon, self.Psi
        self._e0 = cp.Parameter(n, name="e0")
        self._e0.value = np.zeros(n)
        keepE = _implied_error_rows(self.A, self.B, self.U, self.E, self.terminal, N).ravel()
        self._keepE = keepE
        self._drop_v = self.cost == "set" and self.U.is_subset(self.Phi)
        self.reductions = {
            "implied_E_rows": int(keepE.size - keepE.sum()),
            "dropped_Vp": bool(self._drop_v),
        }
        blocks = {"U": nu}
        if self.cost == "set":
            blocks["Y"] = ne
            if not self._drop_v:
                blocks["Vp"] = nu
        self._slices, o = {}, 0
        for k, size in blocks.items():
            self._slices[k] = slice(o, o + size)
            o += size
        x = cp.Variable(o, name="x")
        self._x = x
        Uf = x[self._slices["U"]]
        eye = np.eye(N)
        # (8): u ∈ U, e ∈ E (rows not implied), e[N] ∈ Ω, with e = Υ e0 + Ψ U  (4)
        cons = [sp.kron(eye, self.U.A, format="csc") @ Uf <= np.tile(self.U.b, N)]
        EA = np.kron(eye, self.E.A)[keepE]
        if EA.shape[0]:
            cons.append(EA @ Psi @ Uf + (EA @ Ups) @ self._e0 <= np.tile(self.E.b, N)[keepE])
        last = slice((N - 1) * n, N * n)
        T = self.terminal  # e[N] ∈ Ω (8)
        cons.append(T.A @ Psi[last] @ Uf + (T.A @ Ups[last]) @ self._e0 <= T.b)
        if self.S:  # (10)/(11)
            self._Gp = cp.Parameter((self.S, ne), name="G")
            self._cp = cp.Parameter(self.S, name="c")
            self._g0 = cp.Parameter(self.S, name="g0")  # G Υ e0
            self._Gp.value = self._G
            self._cp.value = self._c
            self._g0.value = np.zeros(self.S)
            cons.append(self._Gp @ (Psi @ Uf) + self._g0 <= self._cp)
        if self.K:  # per-step slots
            NK, K = N * self.K, self.K
            self._Hp = cp.Parameter((NK, n), name="H")
            self._hcp = cp.Parameter(NK, name="hc")
            self._h0 = cp.Parameter(NK, name="h0")  # H · (Υ e0)_j
            self._Hp.value = self._Hv
            self._hcp.value = self._hc
            self._h0.value = np.zeros(NK)
            for j in range(N):
                rs = slice(j * K, (j + 1) * K)
                cons.append(
                    self._Hp[rs] @ (Psi[j * n : (j + 1) * n] @ Uf) + self._h0[rs] <= self._hcp[rs]
                )
        Qs = np.kron(eye, self.Q)
        Rs = np.kron(eye, self.R)
        QsPsi = Qs @ Psi
        H = np.zeros((o, o))
        su = self._slices["U"]
        H[su, su] = Psi.T @ QsPsi
        if not self._drop_v:
            H[su, su] += Rs
        if self.cost == "literal":
            # (7) = Uᵀ(ΨᵀQsΨ + Rs)U + 2(Υe0 − 1⊗e_kd)ᵀQsΨ U − 2(1⊗u_kd)ᵀRs U + const
            self._ekd = cp.Parameter(n, name="e_kd")
            self._ukd = cp.Parameter(m, name="u_kd")
            self._ekd.value = np.zeros(n)
            self._ukd.value = np.zeros(m)
            Tn = np.kron(np.ones((N, 1)), np.eye(n))
            Tm = np.kron(np.ones((N, 1)), np.eye(m))
            lin = 2 * (
                (self._e0 @ (Ups.T @ QsPsi) - self._ekd @ (Tn.T @ QsPsi)) @ Uf
                - self._ukd @ (Tm.T @ Rs) @ Uf
            )
        else:
            # (7), set reading: (ΨU + Υe0 − Y)ᵀQs(·) + (U − Vp)ᵀRs(·)
            sy = self._slices["Y"]
            Yf = x[sy]
            H[su, sy] = -QsPsi.T
            H[sy, su] = -QsPsi
            H[sy, sy] = Qs
            cons.append(sp.kron(eye, self.Omega.A, format="csc") @ Yf <= np.tile(self.Omega.b, N))
            lin = 2 * (self._e0 @ (Ups.T @ QsPsi) @ Uf - self._e0 @ (Ups.T @ Qs) @ Yf)
            if not self._drop_v:
                sv = self._slices["Vp"]
                H[su, sv] = -Rs
                H[sv, su] = -Rs
                H[sv, sv] = Rs
                cons.append(
                    sp.kron(eye, self.Phi.A, format="csc") @ x[sv] <= np.tile(self.Phi.b, N)
                )
        self._H = sp.csc_matrix(H)
        obj = cp.quad_form(x, cp.psd_wrap(self._H)) + lin
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        if not self.problem.is_dpp():  # pragma: no cover - a bug in this module
            raise SolverError("internal: the MPC problem is not DPP")

    def _plan(self, xv: FloatArray, e0: FloatArray) -> dict[str, FloatArray]:
        """Split the solver's ``x`` into the plan; ``E`` by the prediction (4)."""
        N, n, m = self.N, self.n, self.m
        U = xv[self._slices["U"]]
        E = np.empty((N + 1, n))
        E[0] = e0
        E[1:] = (self.Upsilon @ e0 + self.Psi @ U).reshape(N, n)
        out = {"U": U.reshape(N, m), "E": E}
        if self.cost == "set":
            out["Y"] = xv[self._slices["Y"]].reshape(N, n)
            out["Vp"] = out["U"].copy() if self._drop_v else xv[self._slices["Vp"]].reshape(N, m)
        return out

    def cost_of(
        self,
        U: ArrayLike,
        E: ArrayLike,
        *,
        Y: ArrayLike | None = None,
        Vp: ArrayLike | None = None,
        e_kd: ArrayLike | None = None,
        u_kd: ArrayLike | None = None,
    ) -> float:
        """Cost (7) of a plan in this controller's reading.

        ``U`` (N×m), ``E`` (N+1×n, row 0 = e0). Literal: needs ``e_kd``, ``u_kd``;
        set: needs the projection points ``Y`` (N×n), ``Vp`` (N×m).

        Parameters
        ----------
        U : array_like (N, m)
            The input sequence ``u_e[1..N|k]``.
        E : array_like (N+1, n)
            The error sequence, row 0 the start ``e[0|k]`` (not costed), rows 1..N costed.
        Y : array_like (N, n), optional, keyword-only
            Set cost: the per-step projection points of the errors onto Ω (``None`` for the
            literal cost).
        Vp : array_like (N, m), optional, keyword-only
            Set cost: the per-step projection points of the inputs onto Φ.
        e_kd : array_like (n,), optional, keyword-only
            Literal cost: the desired error (5) ``Π_Ω(e0)`` (:meth:`desired_points`).
        u_kd : array_like (m,), optional, keyword-only
            Literal cost: the desired input (6) ``Π_Φ(u_prev)``.

        Returns
        -------
        float
            ``Σ_j ‖e[j] − target‖²_Q + ‖u[j] − target‖²_R`` over ``j = 1..N``.

        Raises
        ------
        DimensionError
            A shape does not match, or a point the reading needs is missing.
        """
        N, n, m = self.N, self.n, self.m
        Ua = as_matrix("U", U, (N, m))
        Ea = as_matrix("E", E, (N + 1, n))
        if self.cost == "literal":
            if e_kd is None or u_kd is None:
                raise DimensionError("e_kd, u_kd: the literal cost needs both desired points")
            return self._cost(Ua, Ea, as_vector("e_kd", e_kd, n), as_vector("u_kd", u_kd, m))
        if Y is None or Vp is None:
            raise DimensionError("Y, Vp: the set cost needs both sets of projection points")
        return self._cost(Ua, Ea, as_matrix("Y", Y, (N, n)), as_matrix("Vp", Vp, (N, m)))

    def _cost(self, U: FloatArray, E: FloatArray, pe: FloatArray, pu: FloatArray) -> float:
        """(7) with ``pe``/``pu`` the targets: points (literal) or per-step points (set)."""
        de = E[1:] - pe
        du = U - pu
        return float(((de @ self.Q) * de).sum() + ((du @ self.R) * du).sum())

    # ------------------------------------------------------------ parameters

    @property
    def system(self) -> _System:
        """The system the controller was built for."""
        return self._system

    @property
    def path(self) -> str:
        """``"fast"`` when the direct Clarabel path is active, else ``"cvxpy"``."""
        return "fast" if self._fast is not None else "cvxpy"

    @property
    def backend(self) -> str:
        """The solver of the default solve: ``"daqp"``, or ``"clarabel"`` (fast or cvxpy path).

        ``"daqp"`` only when it was asked for (``solver="daqp"`` or ``"auto"``) and its
        build check passed; :attr:`daqp_note` says why not otherwise.
        """
        return "daqp" if self._daqp is not None else "clarabel"

    @property
    def parameters(self) -> list[cp.Parameter]:
        """The parameters, in the order of the vector θ of the fast path."""
        ps = [self._e0]
        if self.cost == "literal":
            ps += [self._ekd, self._ukd]
        if self.S:
            ps += [self._g0]
        if self.K:
            ps += [self._h0]
        if self.S:
            ps += [self._Gp, self._cp]
        if self.K:
            ps += [self._Hp, self._hcp]
        return ps

    def _collision_data(self, collision: Any) -> tuple[FloatArray, FloatArray]:
        """``(G (S, N·n), c (S,))`` of a solve's ``collision`` argument, checked.

        ``None`` means every slot inactive (``G = 0, c = 1``). Otherwise a pair ``(G, c)``
        or an object with ``G`` and ``c`` attributes
        (:class:`segsets.collision.CollisionSlots`), with ``G`` of shape ``(S, N, n)``:
        ``Σ_j G[s, j] · e[j+1|k] <= c[s]`` (10)/(11), row ``j`` of ``G[s]`` acting on
        ``e[j+1|k]`` (block ``j`` of ``E_k``). An inactive slot is ``G[s] = 0, c[s] = 1``.
        """
        if collision is None:
            return np.zeros((self.S, self.N * self.n)), np.ones(self.S)
        if hasattr(collision, "G") and hasattr(collision, "c"):
            G, c = collision.G, collision.c
        else:
            try:
                G, c = collision
            except (TypeError, ValueError):
                raise DimensionError(
                    f"collision: expected None, a pair (G, c) or slots with "
                    f"G and c, got {type(collision).__name__}"
                ) from None
        Ga = np.asarray(G, dtype=float)
        if Ga.shape != (self.S, self.N, self.n):
            raise DimensionError(
                f"G: expected shape ({self.S}, {self.N}, {self.n}), got {Ga.shape}"
            )
        if not np.all(np.isfinite(Ga)):
            raise DimensionError("G: expected finite numbers, got NaN or inf")
        ca = as_vector("c", c, self.S)
        return Ga.reshape(self.S, self.N * self.n), ca

    def _step_data(self, step_rows: Any) -> tuple[FloatArray, FloatArray]:
        """``(H (N·K, n), c (N·K,))`` of a solve's ``step_rows = (steps, g, c)``, checked.

        Row ``r`` is ``g[r] · e[steps[r]|k] <= c[r]`` with ``1 <= steps[r] <= N``; at most
        ``K`` rows per step (:meth:`fits`). Unused slots are ``0 <= 1``.
        """
        H, hc = np.zeros((self.N * self.K, self.n)), np.ones(self.N * self.K)
        if step_rows is None:
            return H, hc
        try:
            st, g, c = step_rows
        except (TypeError, ValueError):
            raise DimensionError(
                f"step_rows: expected None or (steps, g, c), got {type(step_rows).__name__}"
            ) from None
        st = np.asarray(st, dtype=np.int64).ravel()
        g = (
            np.asarray(g, dtype=float).reshape(len(st), self.n)
            if len(st)
            else np.zeros((0, self.n))
        )
        c = as_vector("step_rows c", c, len(st)) if len(st) else np.zeros(0)
        if not np.all(np.isfinite(g)):
            raise DimensionError("step_rows g: expected finite numbers, got NaN or inf")
        if len(st) and (st.min() < 1 or st.max() > self.N):
            raise DimensionError(f"step_rows steps: expected 1 <= step <= N = {self.N}")
        if not self.fits(st):
            raise DimensionError(f"step_rows: more than K = {self.K} rows on one step")
        used = np.zeros(self.N, dtype=np.int64)
        for r in range(len(st)):
            j = int(st[r]) - 1
            row = j * self.K + int(used[j])
            used[j] += 1
            H[row] = g[r]
            hc[row] = c[r]
        return H, hc

    def fits(self, steps: ArrayLike) -> bool:
        """Do rows on these prediction steps fit in the ``K`` slots per step?"""
        st = np.asarray(steps, dtype=np.int64).ravel()
        return bool(len(st) == 0 or np.bincount(st, minlength=self.N + 1).max() <= self.K)

    def _write_step_rows(self, H: FloatArray, hc: FloatArray) -> None:
        if self.K == 0 or (np.array_equal(H, self._Hv) and np.array_equal(hc, self._hc)):
            return
        self._Hv = H.copy()
        self._hc = hc.copy()
        self._rows_idle = False
        self._params_stale = True  # the cvxpy Parameters are written when cvxpy needs them
        self._slots_changed()

    def _slots_changed(self) -> None:
        """Push new slot values into the backend; Clarabel's update waits for its next use
        when DAQP is the backend (Clarabel then only re-solves what DAQP did not)."""
        if self._daqp is not None:
            self._daqp.collision_changed(self)
            self._fast_stale = self._fast is not None
        elif self._fast is not None:
            self._fast.collision_changed(self)

    def _fast_solve(
        self, e0: FloatArray, ekd: FloatArray | None, ukd: FloatArray | None
    ) -> tuple[str, str, FloatArray | None, int]:
        assert self._fast is not None
        if self._fast_stale:
            self._fast.collision_changed(self)
            self._fast_stale = False
        return self._fast.solve(self, e0, ekd, ukd)

    def _write_collision(self, G: FloatArray, c: FloatArray) -> None:
        """Write the slots into the compiled problem when they differ from the last solve's.

        This is a cache of parameter values, not state: every solve passes its slots, so
        the answer depends on the arguments only (and controllers may be shared).
        """
        if self.S == 0 or (np.array_equal(G, self._G) and np.array_equal(c, self._c)):
            return
        self._G = G.copy()
        self._c = c.copy()
        self._slots_idle = False
        self._params_stale = True
        self._slots_changed()

    def desired_points(
        self, e0: ArrayLike, *, u_prev: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """The literal cost's ``(e_kd, u_kd)``: (5) ``Π_Ω(e0)`` and (6) ``Π_Φ(u_prev)``.

        ``u_prev`` is ``u_e[1|k−1]`` (the previous plan's second input, the paper's
        approximation of ``u_e[0|k]``); ``None`` (at ``k = 0``) projects the origin.
        Euclidean projections, equal to :meth:`Polytope.project_point` (an axis-aligned box
        is projected by clipping, which is the same point).
        """
        x0 = as_vector("e0", e0, self.n)
        up = np.zeros(self.m) if u_prev is None else as_vector("u_prev", u_prev, self.m)
        return self._proj_Omega(x0), self._proj_Phi(up)

    def _desired(
        self, e0: FloatArray, u_prev: ArrayLike | None
    ) -> tuple[FloatArray | None, FloatArray | None]:
        if self.cost != "literal":
            if u_prev is not None:
                as_vector("u_prev", u_prev, self.m)
            return None, None
        return self.desired_points(e0, u_prev=u_prev)

    def _push_parameters(
        self, e0: FloatArray, ekd: FloatArray | None, ukd: FloatArray | None
    ) -> None:
        """Write the per-solve values into the cvxpy Parameters (cvxpy path only)."""
        if self._params_stale:  # the slots of this solve (written lazily, see _write_*)
            if self.S:
                self._Gp.value = self._G
                self._cp.value = self._c
            if self.K:
                self._Hp.value = self._Hv
                self._hcp.value = self._hc
            self._params_stale = False
        self._e0.value = e0
        if self.cost == "literal":
            self._ekd.value = ekd
            self._ukd.value = ukd
        if self.S:
            self._g0.value = self._G @ (self.Upsilon @ e0)
        if self.K:
            self._h0.value = self._h_free(e0)

    def _h_free(self, e0: FloatArray) -> FloatArray:
        """``H · (Υ e0)_j`` row by row (the per-step slots' share of the free response)."""
        free = (self.Upsilon @ e0).reshape(self.N, self.n)
        return np.einsum("rn,rn->r", self._Hv, np.repeat(free, self.K, axis=0))

    # ----------------------------------------------------------------- solving

    def solve(
        self,
        e0: ArrayLike,
        *,
        u_prev: ArrayLike | None = None,
        collision: Any = None,
        step_rows: Any = None,
        path: Literal["auto", "cvxpy"] = "auto",
        warm_start: ArrayLike | None = None,
    ) -> MPCSolution:
        """Solve 𝒫(e[k], Ω_e) at ``e[0|k] = e0``; never raises on infeasibility.

        The solve keeps no state between calls: its answer is a function of its arguments
        (one controller may serve several robots in any order).

        Parameters
        ----------
        e0 : array_like (n,)
            The current error ``e[0|k]`` (measured or, under AMS, predicted).
        u_prev : array_like (m,), optional, keyword-only
            Literal cost: ``u_e[1|k−1]`` for (6); ``None`` at ``k = 0`` (then ``u_kd = Π_Φ(0)``).
            Checked but unused by the set cost.
        collision : None, (G, c) or CollisionSlots, keyword-only
            The collision half-spaces of this solve (10)/(11), ``G`` of shape ``(S, N, n)``
            and ``c`` of shape ``(S,)``; ``None`` = no active slot.
        step_rows : None or (steps, g, c), keyword-only
            Rows ``g[r] · e[steps[r]|k] <= c[r]`` for the per-step slots (``step_slots``).
        path : {"auto", "cvxpy"}, keyword-only
            ``"auto"`` uses the backend (:attr:`backend`: DAQP, else the Clarabel fast path
            when active); ``"cvxpy"`` forces ``problem.solve``.
        warm_start : array_like (N, m), optional, keyword-only
            An input sequence to start the active-set solver from, typically the previous
            plan shifted by one (:func:`segsets.step.shifted`). Only DAQP uses it (its
            initial working set is the constraints active there); it changes the work, not
            the answer where the minimiser is unique. Ignored by Clarabel.

        Returns
        -------
        MPCSolution
            With an explicit ``status``; arrays are ``None`` unless ``status`` is optimal.
            ``V`` is (7) evaluated on the returned plan (:meth:`cost_of`).
        """
        if path not in ("auto", "cvxpy"):
            raise DimensionError(f"path: expected 'auto' or 'cvxpy', got {path!r}")
        t0 = time.perf_counter()
        x0 = as_vector("e0", e0, self.n)
        ekd, ukd = self._desired(x0, u_prev)
        if collision is not None or not self._slots_idle:
            self._write_collision(*self._collision_data(collision))
            self._slots_idle = collision is None
        if self.K and (step_rows is not None or not self._rows_idle):
            self._write_step_rows(*self._step_data(step_rows))
            self._rows_idle = step_rows is None
        elif step_rows is not None and len(step_rows[0]):
            raise DimensionError("step_rows: this controller has no per-step slots (step_slots=0)")
        xv = None
        if path == "auto" and self._daqp is not None:
            _, xv, iters = self._daqp.solve(self, x0, ekd, ukd, self._warm_x(warm_start, x0))
            status, word, p = "optimal", "DAQP exit 1", "daqp"
        if xv is not None:
            pass
        elif path == "auto" and self._fast is not None:
            status, word, xv, iters = self._fast_solve(x0, ekd, ukd)
            p = "fast"
        else:
            status, word, xv, iters = self._solve_cvxpy(x0, ekd, ukd)
            p = "cvxpy"
        if xv is None:
            return MPCSolution(
                status,
                word,
                None,
                None,
                math.nan,
                None,
                None,
                None,
                ekd,
                ukd,
                time.perf_counter() - t0,
                iters,
                p,
            )
        plan = self._plan(xv, x0)
        if ekd is None:
            V = self._cost(plan["U"], plan["E"], plan["Y"], plan["Vp"])
        else:
            assert ukd is not None  # the literal cost passes both
            V = self._cost(plan["U"], plan["E"], ekd, ukd)
        return MPCSolution(
            status,
            word,
            plan["U"],
            plan["E"],
            V,
            plan["U"][0].copy(),
            plan.get("Y"),
            plan.get("Vp"),
            ekd,
            ukd,
            time.perf_counter() - t0,
            iters,
            p,
        )

    def _value(
        self, xv: FloatArray, e0: FloatArray, ekd: FloatArray | None, ukd: FloatArray | None
    ) -> float:
        """Cost (7) of the solver's ``x`` (as :attr:`MPCSolution.V`)."""
        plan = self._plan(xv, e0)
        if ekd is None:
            return self._cost(plan["U"], plan["E"], plan["Y"], plan["Vp"])
        assert ukd is not None  # the literal cost passes both
        return self._cost(plan["U"], plan["E"], ekd, ukd)

    def _warm_x(self, warm: ArrayLike | None, e0: FloatArray) -> FloatArray | None:
        """The stacked inputs ``U`` of a warm-start sequence, checked (None: no warm start)."""
        if warm is None:
            return None
        W = np.asarray(warm, dtype=float)
        if W.shape != (self.N, self.m):
            raise DimensionError(f"warm_start: expected shape ({self.N}, {self.m}), got {W.shape}")
        if not np.all(np.isfinite(W)):
            raise DimensionError("warm_start: expected finite numbers, got NaN or inf")
        return W.ravel()

    def _solve_cvxpy(
        self, e0: FloatArray, ekd: FloatArray | None, ukd: FloatArray | None
    ) -> tuple[str, str, FloatArray | None, int]:
        self._push_parameters(e0, ekd, ukd)
        try:
            self.problem.solve(solver=cp.CLARABEL, **_clarabel_options(self.solver_tol))
            if str(self.problem.status) not in ("optimal", "infeasible"):
                # the same retry as the fast path
                self.problem.solve(
                    solver=cp.CLARABEL, **_clarabel_options(self.solver_tol, retry=True)
                )
        except cp.error.SolverError as exc:
            return "solver_error", str(exc), None, -1
        status = str(self.problem.status)
        stats = self.problem.solver_stats
        iters = -1 if stats is None or stats.num_iters is None else int(stats.num_iters)
        if status not in SOLUTION_STATUSES:
            return status, status, None, iters
        return status, status, np.asarray(self._x.value, dtype=float), iters

    def first_solve(
        self,
        e0: ArrayLike,
        *,
        u_prev: ArrayLike | None = None,
        collision: Any = None,
        step_rows: Any = None,
        K: int = 200,
    ) -> MPCSolution:
        """:meth:`solve` that refuses a start outside Θ_N(Ω, U) (Theorem 1's hypothesis).

        Parameters
        ----------
        e0 : array_like (n,)
            The start error ``e[0|0]``.
        u_prev : array_like (m,), optional, keyword-only
            As for :meth:`solve` (literal cost's (6); ``None`` at ``k = 0``).
        collision : None, (G, c) or CollisionSlots, keyword-only
            The collision half-spaces of this solve, as for :meth:`solve`.
        step_rows : None or (steps, g, c), keyword-only
            Per-step rows, as for :meth:`solve`.
        K : int, keyword-only
            The largest horizon :func:`min_horizon` tries when naming the smallest feasible
            horizon in the error message (default 200).

        Returns
        -------
        MPCSolution
            The optimal solution (``status`` optimal).

        Raises
        ------
        InfeasibleError
            The problem is infeasible at ``e0``; the message names the smallest feasible
            horizon (:func:`min_horizon`, up to ``K``), or says that the active collision
            slots, not the horizon, make it infeasible.
        SolverError
            The solver failed for another reason (status other than optimal/infeasible).
        """
        x0 = as_vector("e0", e0, self.n)
        sol = self.solve(x0, u_prev=u_prev, collision=collision, step_rows=step_rows)
        if sol.ok:
            return sol
        if not sol.status.startswith("infeasible"):
            raise SolverError(
                f"e0: the MPC at {x0.tolist()} returned status {sol.status!r} ({sol.solver_status})"
            )
        try:
            k = min_horizon(self._system, self.Omega, x0, K=K)
        except InfeasibleError as exc:
            raise InfeasibleError(
                f"e0: {x0.tolist()} is not in Θ_{self.N}(Ω, U) and no horizon up to K = {K} "
                f"reaches Ω from it"
            ) from exc
        slotted = (self.S and np.any(self._collision_data(collision)[0])) or (
            step_rows is not None and len(step_rows[0])
        )
        if k <= self.N and slotted:
            raise InfeasibleError(
                f"e0: {x0.tolist()} is in Θ_{self.N}(Ω, U) but the active collision slots make "
                f"the problem infeasible (status {sol.status!r})"
            )
        raise InfeasibleError(
            f"e0: {x0.tolist()} is not in Θ_{self.N}(Ω, U): horizon N = {self.N} is infeasible; "
            f"the smallest feasible horizon is N = {k}"
        )

    def __repr__(self) -> str:
        return (
            f"FiniteTimeMPC(n={self.n}, m={self.m}, N={self.N}, cost={self.cost!r}, "
            f"collision_slots={self.S}, path={self.path!r})"
        )


def _clarabel_options(tol: float, *, retry: bool = False) -> dict[str, Any]:
    """Clarabel settings of both paths.

    Tight tolerances; presolve off (keeps data updates allowed); equilibration off,
    because Clarabel keeps the scaling computed at setup through ``update``, so a
    reused solver would otherwise follow a different path than a fresh one (the cvxpy
    path) and, where the minimiser is not unique (the set cost from inside Θ_1), stop at
    a different point of the optimal face; iterative refinement off (a third of a solve
    on these small QPs). A solve that ends neither ``Solved`` nor ``PrimalInfeasible`` is
    retried once with both turned back on (``retry=True``).
    """
    return {
        "tol_gap_abs": tol,
        "tol_gap_rel": tol,
        "tol_feas": tol,
        "presolve_enable": False,
        "equilibrate_enable": retry,
        "iterative_refinement_enable": retry,
    }


# ------------------------------------------------------------------ fast path


class _FastPath:
    """Direct Clarabel on the compiled data of :attr:`FiniteTimeMPC.problem`.

    Holds the exact affine map θ ↦ (q, b, A-values) (see the module docstring), one
    :class:`clarabel.DefaultSolver`, and the offset of the variable ``x`` in its ``x``.
    θ = [e0, (e_kd, u_kd), (g0)] ‖ [G, c]: the first group changes every solve and may
    move only ``q`` and ``b``; the second (collision slots) may also move ``A``.
    """

    def __init__(self) -> None:
        self.solver: Any = None
        self.retry: Any = None
        self.retry_stale = False

    # ---- construction

    @classmethod
    def try_build(cls, mpc: FiniteTimeMPC) -> tuple[_FastPath | None, str]:
        try:
            import clarabel  # noqa: F401
        except ImportError:  # pragma: no cover - clarabel is a dependency
            return None, "clarabel is not importable"
        saved = [np.array(p.value, copy=True) for p in mpc.parameters]
        fp = cls()
        try:
            note = fp._build(mpc)
        except Exception as exc:  # any failure means: use problem.solve
            note = f"fast path unavailable ({type(exc).__name__}: {exc})"
        finally:
            for p, v in zip(mpc.parameters, saved):
                p.value = v
        if not note:
            fp.collision_changed(mpc)
            note = fp._check(mpc)
        return (None, note) if note else (fp, "")

    @staticmethod
    def _data(mpc: FiniteTimeMPC) -> tuple[Any, ...]:
        data, _, _ = mpc.problem.get_problem_data(cp.CLARABEL, enforce_dpp=True)
        return (
            sp.csc_matrix(data["P"]),
            np.asarray(data["c"], dtype=float),
            sp.csc_matrix(data["A"]),
            np.asarray(data["b"], dtype=float),
            data,
        )

    def _build(self, mpc: FiniteTimeMPC) -> str:
        import clarabel

        params = mpc.parameters
        sizes = [int(np.prod(p.shape)) for p in params]
        n_fast = 1 + (2 if mpc.cost == "literal" else 0) + (1 if mpc.S else 0) + (1 if mpc.K else 0)
        self.split = int(sum(sizes[:n_fast]))
        p_tot = int(sum(sizes))
        offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)

        def set_theta(theta: FloatArray) -> None:
            for k, p in enumerate(params):
                p.value = theta[offs[k] : offs[k + 1]].reshape(p.shape)

        set_theta(np.zeros(p_tot))
        P0, q0, A0, b0, data = self._data(mpc)
        dims = str(data["dims"])
        families = self._slot_families(mpc, params, offs)

        def probe(th: FloatArray) -> tuple[Any, ...] | str:
            set_theta(th)
            Pi, qi, Ai, bi, di = self._data(mpc)
            if Pi.shape != P0.shape or abs(Pi - P0).max() > 0 or Ai.shape != A0.shape:
                return "fast path unavailable: P or the shape of A depends on the parameters"
            if str(di["dims"]) != dims:
                return "fast path unavailable: the cone sizes depend on the parameters"
            return qi, Ai, bi

        evals: list[Any] = [(q0, A0, b0)] + [None] * p_tot
        for fam in families:
            got = self._probe_rows(fam, p_tot, probe, (q0, A0, b0))
            if isinstance(got, str):
                return got
            for i, ev in got.items():
                evals[1 + i] = ev
        for i in range(p_tot):
            if evals[1 + i] is not None:
                continue
            th = np.zeros(p_tot)
            th[i] = 1.0
            one = probe(th)
            if isinstance(one, str):
                return one
            evals[1 + i] = one
        # each parameter's change of the data, kept sparse: with hundreds of slot parameters
        # a dense (entries of A) × (parameters) table took seconds and hundreds of MB
        nrows, ncols = A0.shape
        base = A0.tocoo()
        base.sum_duplicates()
        bkeys = base.col.astype(np.int64) * nrows + base.row
        deltas = []
        for qi, Ai, bi in evals[1:]:
            d = (Ai - A0).tocoo() if not isinstance(Ai, tuple) else Ai[1]
            deltas.append((qi - q0, d, bi - b0))
        dkeys = [d.col.astype(np.int64) * nrows + d.row for _, d, _ in deltas]
        keys = np.unique(np.concatenate([bkeys, *dkeys]))  # union pattern, zeros kept
        a0 = np.zeros(len(keys))
        a0[np.searchsorted(keys, bkeys)] = base.data
        r_l, c_l, v_l = [], [], []
        for col_j, ((_, d, _), k) in enumerate(zip(deltas, dkeys)):
            if len(k):
                r_l.append(np.searchsorted(keys, k))
                c_l.append(np.full(len(k), col_j))
                v_l.append(d.data)
        if r_l:
            MA = sp.csc_matrix(
                (np.concatenate(v_l), (np.concatenate(r_l), np.concatenate(c_l))),
                shape=(len(keys), p_tot),
            )
            MA.sum_duplicates()
            MA.eliminate_zeros()
        else:
            MA = sp.csc_matrix((len(keys), p_tot))
        if MA[:, : self.split].nnz:
            return "fast path unavailable: A depends on e0 or the desired points"
        cols, rows = np.divmod(keys, nrows)
        self.A_indices = rows.astype(np.int64)
        self.A_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=ncols))]).astype(
            np.int64
        )
        self.A_shape = (nrows, ncols)
        self.A0 = a0
        self.MA_c = sp.csr_matrix(MA[:, self.split :])
        Mq = np.column_stack([dq for dq, _, _ in deltas]) if deltas else np.zeros((len(q0), 0))
        Mb = np.column_stack([db for _, _, db in deltas]) if deltas else np.zeros((len(b0), 0))
        self.q0, self.b0 = q0.copy(), b0.copy()
        # CSR: a row of these maps holds at most 3 entries (one with the set cost, so the
        # product is then exactly the dense one); dense, the collision maps (zero for q)
        # cost rows × 3·N·K multiplications at every change of the slots
        self.Mq_f, self.Mq_c = (
            sp.csr_matrix(Mq[:, : self.split]),
            sp.csr_matrix(Mq[:, self.split :]),
        )
        self.Mb_f, self.Mb_c = (
            sp.csr_matrix(Mb[:, : self.split]),
            sp.csr_matrix(Mb[:, self.split :]),
        )
        self.P = sp.triu(P0).tocsc()
        # offset of mpc's x in the solver's x (cvxpy internal: ParamConeProg.var_id_to_col);
        # x must be the only variable and come through with its size
        col = data["param_prob"].var_id_to_col
        if mpc._x.id not in col or P0.shape[0] != mpc._x.size:
            return "fast path unavailable: cvxpy changed the variables of the problem"
        self.x_slice = slice(col[mpc._x.id], col[mpc._x.id] + mpc._x.size)
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        self.cones = dims_to_solver_cones(data["dims"])
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        for k, v in _clarabel_options(mpc.solver_tol).items():
            setattr(self.settings, k, v)
        self.settings_retry = clarabel.DefaultSettings()
        self.settings_retry.verbose = False
        for k, v in _clarabel_options(mpc.solver_tol, retry=True).items():
            setattr(self.settings_retry, k, v)
        return ""

    @staticmethod
    def _slot_families(mpc: FiniteTimeMPC, params: list[Any], offs: Any) -> list[dict[str, int]]:
        """The slot parameter families, each a set of rows ``g · x + b0 <= c``.

        The general slots (G, c, g0: ``S`` rows of width ``N·n``) and the per-step slots
        (H, hc, h0: ``N·K`` rows of width ``n``); offsets in θ, row count and width.
        """
        where = {id(p): int(offs[k]) for k, p in enumerate(params)}
        fams = []
        if mpc.S:
            fams.append(
                {
                    "b0": where[id(mpc._g0)],
                    "g": where[id(mpc._Gp)],
                    "c": where[id(mpc._cp)],
                    "rows": mpc.S,
                    "width": mpc.N * mpc.n,
                }
            )
        if mpc.K:
            fams.append(
                {
                    "b0": where[id(mpc._h0)],
                    "g": where[id(mpc._Hp)],
                    "c": where[id(mpc._hcp)],
                    "rows": mpc.N * mpc.K,
                    "width": mpc.n,
                }
            )
        return fams

    @staticmethod
    def _probe_rows(
        fam: dict[str, int], p_tot: int, probe: Any, base: tuple[Any, ...]
    ) -> dict[int, tuple[Any, ...]] | str:
        """The data of each slot parameter from ``width + 2`` probes instead of one each.

        Slot row ``r`` is one constraint row, touched by ``g[r, :]``, ``c[r]`` and ``b0[r]``
        only, and different rows are different rows of the data. So all rows are probed at
        once: ``c = 1, 2, …`` (distinct values) finds each slot's data row from ``Δb``;
        ``b0`` likewise; ``g[:, j] = 1`` for every row gives column ``j`` of every row in one
        probe, split by data row. The resulting map is still checked against cvxpy's own data
        before the fast path is used (:meth:`_verify_map`, :meth:`_check`).
        """
        q0, A0, b0 = base
        NK, n = fam["rows"], fam["width"]
        vals = np.arange(1.0, NK + 1.0)
        out: dict[int, tuple[Any, ...]] = {}
        rows: dict[str, NDArray[np.int64]] = {}
        refused = "fast path unavailable: slots do not map row by row"
        for name in ("c", "b0"):
            th = np.zeros(p_tot)
            th[fam[name] : fam[name] + NK] = vals
            ev = probe(th)
            if isinstance(ev, str):
                return ev
            qi, Ai, bi = ev
            db = bi - b0
            hit = np.flatnonzero(db)
            if np.abs(qi - q0).max(initial=0.0) > 0 or abs(Ai - A0).max() > 0 or len(hit) != NK:
                return refused
            r_of = np.rint(np.abs(db[hit])).astype(np.int64) - 1
            if sorted(r_of.tolist()) != list(range(NK)) or np.any(
                np.abs(np.abs(db[hit]) - vals[r_of]) > 0
            ):
                return refused
            row = np.empty(NK, dtype=np.int64)
            row[r_of] = hit
            sign = np.sign(db[row])
            rows[name] = row
            empty = sp.coo_matrix(A0.shape)
            for r in range(NK):
                b = b0.copy()
                b[row[r]] += sign[r]
                out[fam[name] + r] = (q0, ("delta", empty), b)
        if not np.array_equal(rows["c"], rows["b0"]):
            return refused
        slot_of = {int(dr): r for r, dr in enumerate(rows["c"])}
        for c in range(n):
            th = np.zeros(p_tot)
            th[fam["g"] + c : fam["g"] + NK * n : n] = 1.0
            ev = probe(th)
            if isinstance(ev, str):
                return ev
            qi, Ai, bi = ev
            if np.abs(qi - q0).max(initial=0.0) > 0 or np.abs(bi - b0).max(initial=0.0) > 0:
                return refused
            dA = (Ai - A0).tocoo()
            per: dict[int, list[int]] = {}
            for k_, rr in enumerate(dA.row.tolist()):
                if rr not in slot_of:
                    return refused
                per.setdefault(slot_of[rr], []).append(k_)
            for r in range(NK):
                ks = per.get(r, [])
                d = sp.coo_matrix((dA.data[ks], (dA.row[ks], dA.col[ks])), shape=A0.shape)
                out[fam["g"] + r * n + c] = (q0, ("delta", d), b0)
        return out

    def _theta_fast(
        self, mpc: FiniteTimeMPC, e0: FloatArray, ekd: FloatArray | None, ukd: FloatArray | None
    ) -> FloatArray:
        parts = [e0]
        if ekd is not None:
            assert ukd is not None  # the literal cost passes both
            parts += [ekd, ukd]
        if mpc.S:
            parts.append(mpc._G @ (mpc.Upsilon @ e0))
        if mpc.K:
            parts.append(mpc._h_free(e0))
        return np.concatenate(parts) if len(parts) > 1 else e0

    def _verify_map(self, mpc: FiniteTimeMPC) -> str:
        """The map at the current parameter values against cvxpy's own data."""
        theta = np.concatenate([np.ravel(np.asarray(p.value)) for p in mpc.parameters])
        P, q, A, b, _ = self._data(mpc)
        tf, tc = theta[: self.split], theta[self.split :]
        qm = self.q0 + self.Mq_f @ tf + self.Mq_c @ tc
        bm = self.b0 + self.Mb_f @ tf + self.Mb_c @ tc
        Am = sp.csc_matrix(
            (self.A0 + self.MA_c @ tc, self.A_indices, self.A_indptr), shape=self.A_shape
        )
        err = max(
            np.abs(qm - q).max(initial=0.0),
            np.abs(bm - b).max(initial=0.0),
            abs(Am - A).max(),
            abs(sp.triu(P) - self.P).max(),
        )
        scale = max(1.0, np.abs(b).max(initial=0.0), np.abs(q).max(initial=0.0))
        if err > DATA_MAP_TOL * scale:
            return f"fast path rejected: the affine data map misses cvxpy's data by {err:.3g}"
        return ""

    def _check(self, mpc: FiniteTimeMPC) -> str:
        """Compare with ``problem.solve`` at test points; an empty string means accepted."""
        saved = [np.array(p.value, copy=True) for p in mpc.parameters]
        try:
            centre = mpc.Omega.chebyshev_ball().center
            uc = mpc.Phi.chebyshev_ball().center
            lo = mpc.U.vertices.min(axis=0)
            # Ω's centre, and a start one half-input step away from it
            for x0 in (centre - mpc.B @ (0.5 * (lo - uc)), centre):
                ekd, ukd = mpc._desired(x0, None)
                if ekd is not None:
                    ekd, ukd = mpc.desired_points(x0, u_prev=uc + 0.3 * (lo - uc))
                mpc._push_parameters(x0, ekd, ukd)
                note = self._verify_map(mpc)
                if note:
                    return note
                fast = self.solve(mpc, x0, ekd, ukd)
                ref = mpc._solve_cvxpy(x0, ekd, ukd)
                if fast[0] != ref[0]:
                    return (
                        f"fast path rejected: status {fast[0]!r} but problem.solve says "
                        f"{ref[0]!r} at e0 = {x0.tolist()}"
                    )
                if fast[2] is None or ref[2] is None:
                    continue
                su = mpc._slices["U"]
                dev = float(np.abs(fast[2][su][: mpc.m] - ref[2][su][: mpc.m]).max())
                if dev > FAST_PATH_CHECK_TOL:
                    return (
                        f"fast path rejected: applied input differs from problem.solve by "
                        f"{dev:.3g} at e0 = {x0.tolist()}"
                    )
            return ""
        finally:
            for p, v in zip(mpc.parameters, saved):
                p.value = v

    # ---- per solve

    def collision_changed(self, mpc: FiniteTimeMPC) -> None:
        """Recompute the collision part of (q, b, A) and push ``A`` into the solver."""
        import clarabel

        parts = [mpc._G.ravel(), mpc._c] if mpc.S else []
        if mpc.K:
            parts += [mpc._Hv.ravel(), mpc._hc]
        th = np.concatenate(parts) if parts else np.zeros(0)
        self.qc = self.q0 + self.Mq_c @ th
        self.bc = self.b0 + self.Mb_c @ th
        self.Avals = self.A0 + self.MA_c @ th
        if self.solver is None:
            A = sp.csc_matrix((self.Avals, self.A_indices, self.A_indptr), shape=self.A_shape)
            self.solver = clarabel.DefaultSolver(
                self.P, self.qc, A, self.bc, self.cones, self.settings
            )
        else:
            self.solver.update(A=self.Avals)
        self.retry_stale = self.retry is not None  # its A is pushed when it is next used

    def solve(
        self, mpc: FiniteTimeMPC, e0: FloatArray, ekd: FloatArray | None, ukd: FloatArray | None
    ) -> tuple[str, str, FloatArray | None, int]:
        th = self._theta_fast(mpc, e0, ekd, ukd)
        q = self.qc + self.Mq_f @ th
        b = self.bc + self.Mb_f @ th
        self.solver.update(q=q, b=b)
        sol = self.solver.solve()
        word = str(sol.status)
        if word not in ("Solved", "PrimalInfeasible"):
            sol = self._retry(q, b)
            word = str(sol.status)
        status = CLARABEL_STATUS.get(word, "solver_error")
        if status not in SOLUTION_STATUSES:
            return status, word, None, int(sol.iterations)
        return status, word, np.asarray(sol.x)[self.x_slice], int(sol.iterations)

    def _retry(self, q: FloatArray, b: FloatArray) -> Any:
        """Solve again with iterative refinement on (a second solver, created on demand)."""
        import clarabel

        if self.retry is None:
            A = sp.csc_matrix((self.Avals, self.A_indices, self.A_indptr), shape=self.A_shape)
            self.retry = clarabel.DefaultSolver(self.P, q, A, b, self.cones, self.settings_retry)
        elif self.retry_stale:
            self.retry.update(q=q, A=self.Avals, b=b)
        else:
            self.retry.update(q=q, b=b)
        self.retry_stale = False
        return self.retry.solve()


# ----------------------------------------------------------------------- DAQP path

#: Exit flags of DAQP (``daqp.solve``/``Model.solve``) in cvxpy's words; only 1 is used as a
#: solution. Anything else (infeasible included) is re-solved by Clarabel, which keeps the
#: status semantics of the Clarabel path (an infeasibility verdict near the boundary of Θ_N
#: is Clarabel's, not the active-set solver's).
DAQP_STATUS: dict[int, str] = {
    1: "optimal",
    2: "optimal",  # soft-optimal: cannot occur (no soft constraints), kept for the name
    -1: "infeasible",
    -2: "solver_error",  # cycling
    -3: "unbounded",
    -4: "user_limit",  # iteration limit
    -5: "solver_error",  # non-convex
    -6: "solver_error",  # over-determined initial active set (a bad warm start)
}


#: ``solver="auto"`` uses DAQP up to this many QP variables, Clarabel above. Measured
#: (``benchmarks/scaling.py``, and the paper positions scenario at N = 50, load ~13 on 2
#: cores): N = 10, 40–60 variables, DAQP's whole solve 3.7× faster than Clarabel's; N = 50,
#: 150–250 variables, 0.8–1.2× (dense active-set work grows with the square of the size).
DAQP_AUTO_MAX_VARS: int = 100


def _box(P: Polytope) -> tuple[FloatArray, FloatArray] | None:
    """``(lo, hi)`` when ``P`` is an axis-aligned box given by unit rows (entries below
    :data:`BOX_ROW_TOL` read as zeros; redundant rows allowed), else None."""
    A = P.A
    nz = np.abs(A) > BOX_ROW_TOL
    if not (
        np.all(nz.sum(axis=1) == 1) and np.allclose(np.abs(A[nz]), 1.0, rtol=0, atol=UNIT_ENTRY_TOL)
    ):
        return None
    axis = np.argmax(nz, axis=1)
    sign = A[np.arange(len(A)), axis]
    hi = np.full(P.dim, np.inf)
    lo = np.full(P.dim, -np.inf)
    for i, (k, sg) in enumerate(zip(axis, sign)):
        if sg > 0:
            hi[k] = min(hi[k], P.b[i] / abs(A[i, k]))
        else:
            lo[k] = max(lo[k], -P.b[i] / abs(A[i, k]))
    if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi):
        return lo, hi
    return None


class _DaqpPath:
    """DAQP (dual active-set) on the condensed QP of :meth:`FiniteTimeMPC._build`.

    The same model as the cvxpy problem, written out directly: ``x = [U; Y; Vp]`` (set) or
    ``U`` (literal), cost ``xᵀHx + fᵀx`` with ``f`` affine in ``(e0, e_kd, u_kd)``, box sets
    as DAQP's simple bounds, the other rows of (8) with right-hand sides affine in ``e0``,
    and the same exact reductions (implied E rows out, ``Vp`` dropped when ``U ⊆ Φ``).

    Two DAQP workspaces: one without collision rows (most solves), one with the ``S``
    general and ``N·K`` per-step slot rows, whose ``A`` is pushed when the slots change
    (:meth:`collision_changed`). Unused slot rows are a unit row with infinite bounds.

    Stateless: every solve passes DAQP its initial working set explicitly (``sense``), the
    empty set or the one read off the warm start, so the answer depends on the arguments
    only, never on which robot used the workspace before.
    """

    def __init__(self, mpc: FiniteTimeMPC) -> None:
        import daqp

        N, n, m = mpc.N, mpc.n, mpc.m
        sl = mpc._slices
        nz = int(sum(s.stop - s.start for s in sl.values()))
        self.nz = nz
        Ups, Psi = mpc.Upsilon, mpc.Psi
        eye = np.eye(N)
        Qs = np.kron(eye, mpc.Q)
        QsPsi = Qs @ Psi
        # linear term f = Fe0 e0 (+ Fekd e_kd + Fukd u_kd): the coefficients of `lin` in _build
        su = sl["U"]
        self.H = 2.0 * mpc._H.toarray()
        ev = np.linalg.eigvalsh(self.H)
        # The set cost's H is singular (the cost is flat along U and Y moving together):
        # DAQP would then run proximal-point iterations from the workspace's last iterate,
        # another robot's solution, and pick the point of a non-unique optimal face by
        # history. A tie-break ε·‖U‖² (ε = DAQP_TIKHONOV · max diag H) makes H definite, so
        # every solve is a function of its arguments; it moves the value by at most
        # ε·‖U*‖² (the returned V is the plan's own cost (7), computed exactly as always).
        self.tikhonov = 0.0
        if ev[0] <= DAQP_SINGULAR_RTOL * max(1.0, float(ev[-1])):
            self.tikhonov = DAQP_TIKHONOV * float(np.abs(np.diag(self.H)).max())
            self.H[su, su] += self.tikhonov * np.eye(su.stop - su.start)
            ev = np.linalg.eigvalsh(self.H)
            if ev[0] <= DAQP_FLAT_RTOL * ev[-1]:  # Q singular: flat in Y too
                raise SolverError("the cost is flat beyond U (Q singular): left to Clarabel")
        self.Fe0 = np.zeros((nz, n))
        self.Fe0[su] = 2.0 * (Ups.T @ QsPsi).T
        self.Fekd: FloatArray | None = None
        self.Fukd: FloatArray | None = None
        if mpc.cost == "literal":
            Rs = np.kron(eye, mpc.R)
            Tn = np.kron(np.ones((N, 1)), np.eye(n))
            Tm = np.kron(np.ones((N, 1)), np.eye(m))
            self.Fekd = np.zeros((nz, n))
            self.Fekd[su] = -2.0 * (Tn.T @ QsPsi).T
            self.Fukd = np.zeros((nz, m))
            self.Fukd[su] = -2.0 * (Tm.T @ Rs).T
        else:
            self.Fe0[sl["Y"]] = -2.0 * (Ups.T @ Qs).T
        # simple bounds (boxes) and the general rows of (8), rhs = r0 + Re0 e0
        lo = np.full(nz, -DAQP_INF)
        hi = np.full(nz, DAQP_INF)
        rows: list[FloatArray] = []
        r0: list[FloatArray] = []
        re0: list[FloatArray] = []
        blocks = [("U", mpc.U)]
        if mpc.cost == "set":
            blocks.append(("Y", mpc.Omega))
            if not mpc._drop_v:
                blocks.append(("Vp", mpc.Phi))
        for name, P in blocks:
            s = sl[name]
            bx = _box(P)
            if bx is not None:
                lo[s], hi[s] = np.tile(bx[0], N), np.tile(bx[1], N)
            else:
                M = np.zeros((N * P.n_halfspaces, nz))
                M[:, s] = np.kron(eye, P.A)
                rows.append(M)
                r0.append(np.tile(P.b, N))
                re0.append(np.zeros((N * P.n_halfspaces, n)))
        keepE = mpc._keepE
        EA = np.kron(eye, mpc.E.A)[keepE]
        if EA.shape[0]:
            M = np.zeros((EA.shape[0], nz))
            M[:, su] = EA @ Psi
            rows.append(M)
            r0.append(np.tile(mpc.E.b, N)[keepE])
            re0.append(-(EA @ Ups))
        last = slice((N - 1) * n, N * n)
        T = mpc.terminal
        M = np.zeros((T.n_halfspaces, nz))
        M[:, su] = T.A @ Psi[last]
        rows.append(M)
        r0.append(T.b.copy())
        re0.append(-(T.A @ Ups[last]))
        self.A_fixed = np.vstack(rows)
        other = np.ones(nz, dtype=bool)
        other[su] = False
        self.u_rows = ~np.any(self.A_fixed[:, other] != 0, axis=1)  # rows on U alone
        self.r0 = np.concatenate(r0)
        self.Re0 = np.vstack(re0)
        self.lo, self.hi = lo, hi
        self.nb = nz
        self.n_fixed = self.A_fixed.shape[0]
        self.n_slot = mpc.S + N * mpc.K
        self.su = su
        self.Psi = Psi
        self.Ups = Ups
        self.Psi3 = Psi.reshape(N, n, N * m)
        self.Ups3 = Ups.reshape(N, n, n)
        settings = {"primal_tol": DAQP_PRIMAL_TOL, "eps_prox": 0.0}  # no proximal iterations

        def model(A: FloatArray, bu: FloatArray, bl: FloatArray) -> Any:
            mdl = daqp.Model()
            flag = mdl.setup(self.H, np.zeros(nz), A, bu, bl, np.zeros(len(bu), dtype=np.int32))
            if isinstance(flag, tuple):
                flag = flag[0]
            if flag < 0:
                raise SolverError(f"DAQP setup failed (exit flag {flag})")
            s = dict(mdl.settings)
            s.update(settings)
            mdl.settings = s
            return mdl

        bu0 = np.concatenate([hi, self.r0])
        bl0 = np.concatenate([lo, np.full(self.n_fixed, -DAQP_INF)])
        self.base = model(self.A_fixed, bu0, bl0)
        self.slotted: Any = None
        if self.n_slot:
            self.A_slot = np.vstack([self.A_fixed, self._idle_rows(self.n_slot)])
            bu = np.concatenate([bu0, np.full(self.n_slot, DAQP_INF)])
            bl = np.concatenate([bl0, np.full(self.n_slot, -DAQP_INF)])
            self.slotted = model(self.A_slot, bu, bl)
        self.active_slots = False
        self.slot_rows = np.zeros((self.n_slot, nz))
        self.slot_c = np.full(self.n_slot, DAQP_INF)
        self.slot_Re0 = np.zeros((self.n_slot, n))

    @classmethod
    def try_build(cls, mpc: FiniteTimeMPC) -> tuple[_DaqpPath | None, str]:
        """The DAQP path, or ``(None, why not)``: DAQP missing, its setup failed, or it
        disagrees with Clarabel at the build's test points (status, or the optimal value
        by more than :data:`FAST_PATH_CHECK_TOL` relative)."""
        try:
            import daqp  # noqa: F401
        except ImportError:
            return None, "DAQP unavailable: daqp is not importable (pip install daqp)"
        try:
            dp = cls(mpc)
            note = dp._check(mpc)
        except Exception as exc:  # any failure means: stay with Clarabel
            return None, f"DAQP unavailable ({type(exc).__name__}: {exc})"
        return (None, note) if note else (dp, "")

    def _check(self, mpc: FiniteTimeMPC) -> str:
        """DAQP against Clarabel at the Clarabel path's two test points (and a third, one
        full input step out): same status, same optimal value."""
        centre = mpc.Omega.chebyshev_ball().center
        uc = mpc.Phi.chebyshev_ball().center
        lo = mpc.U.vertices.min(axis=0)
        for x0 in (centre - mpc.B @ (0.5 * (lo - uc)), centre, centre - mpc.B @ (lo - uc)):
            ekd, ukd = (None, None)
            if mpc.cost == "literal":
                ekd, ukd = mpc.desired_points(x0, u_prev=uc + 0.3 * (lo - uc))
            flag, xd, _ = self.solve(mpc, x0, ekd, ukd, None)
            if mpc._fast is not None:
                st, _, xr, _ = mpc._fast_solve(x0, ekd, ukd)
            else:
                st, _, xr, _ = mpc._solve_cvxpy(x0, ekd, ukd)
            if (xd is not None) != (st in SOLUTION_STATUSES):
                return (
                    f"DAQP rejected: exit flag {flag} but Clarabel says {st!r} at "
                    f"e0 = {x0.tolist()}"
                )
            if xd is None or xr is None:
                continue
            vd, vr = (mpc._value(x, x0, ekd, ukd) for x in (xd, xr))
            if abs(vd - vr) > FAST_PATH_CHECK_TOL * max(1.0, abs(vr)):
                return (
                    f"DAQP rejected: optimal value {vd:.9g} but Clarabel's is {vr:.9g} at "
                    f"e0 = {x0.tolist()}"
                )
        return ""

    def _idle_rows(self, k: int) -> FloatArray:
        R = np.zeros((k, self.nz))
        R[:, 0] = 1.0
        return R

    def collision_changed(self, mpc: FiniteTimeMPC) -> None:
        """Rebuild the slot rows from the controller's current slots; push them."""
        n, K, S = mpc.n, mpc.K, mpc.S
        rows = self._idle_rows(self.n_slot)
        c = np.full(self.n_slot, DAQP_INF)
        Re0 = np.zeros((self.n_slot, n))
        su = self.su
        if S:
            idx = np.flatnonzero(np.any(mpc._G != 0, axis=1))
            if len(idx):
                G = mpc._G[idx]
                rows[idx, 0] = 0.0
                rows[idx, su] = G @ self.Psi
                c[idx] = mpc._c[idx]
                Re0[idx] = -(G @ self.Ups)
        if K:
            idx = np.flatnonzero(np.any(mpc._Hv != 0, axis=1))
            if len(idx):
                j = idx // K
                h = mpc._Hv[idx]  # row r acts on e[j+1|k]: block j of Ψ and Υ
                rows[S + idx, 0] = 0.0
                rows[S + idx, su] = np.einsum("rn,rnu->ru", h, self.Psi3[j])
                c[S + idx] = mpc._hc[idx]
                Re0[S + idx] = -np.einsum("rn,rnk->rk", h, self.Ups3[j])
        self.slot_rows, self.slot_c, self.slot_Re0 = rows, c, Re0
        self.active_slots = bool(np.any(c < DAQP_INF))
        if self.active_slots and self.slotted is not None:
            self.A_all = np.vstack([self.A_fixed, rows])
            self.slotted.update(A=self.A_all)

    def _bounds(self, e0: FloatArray) -> tuple[Any, FloatArray, FloatArray, FloatArray]:
        """The workspace to use, its (A-row part of) upper/lower bounds, and its A."""
        bu_rows = self.r0 + self.Re0 @ e0
        if self.active_slots:
            bs = self.slot_c + self.slot_Re0 @ e0
            bs[self.slot_c >= DAQP_INF] = DAQP_INF
            bu = np.concatenate([self.hi, bu_rows, bs])
            bl = np.concatenate([self.lo, np.full(self.n_fixed + self.n_slot, -DAQP_INF)])
            return self.slotted, bu, bl, self.A_all
        bu = np.concatenate([self.hi, bu_rows])
        bl = np.concatenate([self.lo, np.full(self.n_fixed, -DAQP_INF)])
        return self.base, bu, bl, self.A_fixed

    def _sense(
        self, warm: FloatArray | None, A: FloatArray, bu: FloatArray, bl: FloatArray
    ) -> NDArray[np.int32]:
        """DAQP's initial working set: empty, or the constraints active at ``warm``.

        ``warm`` is the stacked inputs ``U`` only, so only constraints on ``U`` alone are
        looked at: the bounds of ``U`` and the rows of (8) and of the slots (all in ``U``).
        The working set is a start, not a claim: DAQP drops what does not belong.
        """
        sense = np.zeros(len(bu), dtype=np.int32)
        if warm is None:
            return sense
        su = self.su
        hi, lo = bu[su], bl[su]
        up = hi - warm <= WARM_ACTIVE_TOL * np.maximum(1.0, np.abs(hi))
        low = (warm - lo <= WARM_ACTIVE_TOL * np.maximum(1.0, np.abs(lo))) & ~up
        sense[su][up] = 1
        sense[su][low] = 3  # ACTIVE | LOWER
        return sense
        su = self.su
        nb = self.nb
        rows = A[: self.n_fixed][self.u_rows] if self.n_fixed else A[:0]
        idx = np.concatenate([np.arange(su.start, su.stop), nb + np.flatnonzero(self.u_rows)])
        ax = np.concatenate([warm, rows[:, su] @ warm])
        if A.shape[0] > self.n_fixed:  # slot rows, all on U
            idx = np.concatenate([idx, nb + np.arange(self.n_fixed, A.shape[0])])
            ax = np.concatenate([ax, A[self.n_fixed :, su] @ warm])
        u, lw = bu[idx], bl[idx]
        up = (u < DAQP_INF) & (u - ax <= WARM_ACTIVE_TOL * np.maximum(1.0, np.abs(u)))
        low = (lw > -DAQP_INF) & (ax - lw <= WARM_ACTIVE_TOL * np.maximum(1.0, np.abs(lw)))
        sense[idx[up]] = 1
        sense[idx[low & ~up]] = 3  # ACTIVE | LOWER
        act = np.flatnonzero(sense)  # at most nz; bounds come first (always independent)
        if len(act) > self.nz:
            sense[act[self.nz :]] = 0
        return sense

    def _run(
        self, mdl: Any, f: FloatArray, A: FloatArray, bu: FloatArray, bl: FloatArray, sense: Any
    ) -> tuple[Any, int, int]:
        """One DAQP solve on a reused workspace: ``H`` is definite (see ``tikhonov``) and
        the initial working set ``sense`` is given every time, so nothing of the previous
        solve carries over."""
        mdl.update(f=f, bupper=bu, blower=bl, sense=sense)
        x, _, flag, info = mdl.solve()
        iters = int(info.get("iterations", -1)) if isinstance(info, dict) else -1
        return x, int(flag), iters

    def solve(
        self,
        mpc: FiniteTimeMPC,
        e0: FloatArray,
        ekd: FloatArray | None,
        ukd: FloatArray | None,
        warm: FloatArray | None,
    ) -> tuple[int, FloatArray | None, int]:
        """``(exit flag, x or None, iterations)``; a failed warm start is retried cold."""
        f = self.Fe0 @ e0
        if self.Fekd is not None and self.Fukd is not None:
            assert ekd is not None and ukd is not None  # the literal cost's points
            f = f + self.Fekd @ ekd + self.Fukd @ ukd
        mdl, bu, bl, A = self._bounds(e0)
        sense = self._sense(warm, A, bu, bl)
        x, flag, iters = self._run(mdl, f, A, bu, bl, sense)
        if flag != 1 and warm is not None and sense.any():
            x, flag, it2 = self._run(mdl, f, A, bu, bl, np.zeros(len(bu), dtype=np.int32))
            iters += it2
        if flag != 1:
            return int(flag), None, iters
        return 1, np.asarray(x, dtype=float), iters
