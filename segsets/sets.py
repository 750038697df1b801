r"""The paper's sets (Sec. II and Remark 1): λ-CIS, Φ(Ω), Θ_k, d_m (eq. (9)), minimum steps.

Everything is for the error dynamics (1) in general form

.. math:: e[k+1] = A e[k] + B u_e[k], \qquad e \in \mathcal E,\ u_e \in \mathcal U,

with ``A`` (n×n), ``B`` (n×m) and polytopes ``U`` ⊂ R^m, ``E`` ⊂ R^n held by a
:class:`LinearSystem`. The paper's simulation uses ``A = I``, ``B = hI`` and a box ``U``
(:meth:`LinearSystem.integrator`).

λ-contraction is about a steady error ``e_s`` (Remark 1): ``Ω`` is λ-contractive when
every ``e ∈ Ω`` has some ``u ∈ U`` with ``A e + B u ∈ e_s + λ(Ω − e_s)``. This needs
``e_s`` to be an equilibrium: ``A e_s + B u_s = e_s`` for some ``u_s ∈ U``
(:meth:`LinearSystem.equilibrium_input`); for ``A = I`` that is ``u_s = 0``.

Definitions used (the paper's Sec. II with the contraction centre made explicit):

* ``Pre(X; V) = {e ∈ E : ∃ u ∈ V, A e + B u ∈ X}`` — :func:`pre`;
* ``Φ(Ω) = {u ∈ U : ∃ e ∈ Ω, A e + B u ∈ e_s + λ(Ω − e_s)}`` — :func:`input_set`;
* ``Θ_k(Ω, V)``: errors from which some input sequence of length ``k`` in ``V`` reaches
  ``Ω`` while every intermediate error stays in ``E``: ``Θ_0 = Ω``,
  ``Θ_k = Pre(Θ_{k-1}; V)`` — :func:`controllable_set`, :func:`controllable_sets`;
* ``d_m`` (eq. (9)): the distance from ``∂Θ_1(Ω, Φ(Ω))`` to ``Ω`` — :func:`boundary_distance`.

Every set that carries a claim comes with witnesses checked in exact rational arithmetic
by :mod:`segsets.exact`; ``certified`` is ``True`` only when that check passed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets import exact
from segsets._validate import as_matrix, as_scalar, as_vector, check_lambda
from segsets.errors import (
    DimensionError,
    EmptySetError,
    InfeasibleError,
    ParameterError,
    SolverError,
)
from segsets.polytope import Polytope, image, intersection, minkowski_sum
from segsets.polytope._solvers import _lp
from segsets.tolerance import (
    CERT_MARGIN,
    COND_MAX,
    EQUILIBRIUM_TOL,
    FIXPOINT_TOL,
    GEOM_TOL,
    LAMBDA_ONE_MARGIN,
    THETA1_SHRINKS,
)

__all__ = [
    "BoundaryDistance",
    "DesiredSets",
    "InvariantSetResult",
    "LinearSystem",
    "MinSteps",
    "boundary_distance",
    "controllable_set",
    "controllable_sets",
    "desired_sets",
    "input_set",
    "lambda_contractive_set",
    "min_steps",
    "pre",
    "small_lambda_cis",
]

FloatArray = NDArray[np.float64]

# ----------------------------------------------------------------------------- system


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """Error dynamics ``e⁺ = A e + B u`` with input set ``U`` and error set ``E``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
        State matrix (read-only).
    B : ndarray, shape (n, m)
        Input matrix (read-only).
    U : Polytope
        The input set, in R^m (non-empty).
    E : Polytope
        The error (state) set, in R^n (non-empty).

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=50.0)
    >>> sys.A.tolist(), sys.B.tolist()
    ([[1.0, 0.0], [0.0, 1.0]], [[0.2, 0.0], [0.0, 0.2]])
    """

    A: FloatArray
    B: FloatArray
    U: Polytope
    E: Polytope

    def __post_init__(self) -> None:
        A = as_matrix("A", self.A)
        n = A.shape[0]
        if A.shape != (n, n):
            raise DimensionError(f"A: expected a square matrix, got shape {A.shape}")
        B = as_matrix("B", self.B, (n, None))
        if not isinstance(self.U, Polytope) or not isinstance(self.E, Polytope):
            raise DimensionError("U, E: expected Polytope values")
        if self.U.dim != B.shape[1]:
            raise DimensionError(
                f"U: expected a polytope in R^{B.shape[1]} (columns of B), got R^{self.U.dim}"
            )
        if self.E.dim != n:
            raise DimensionError(f"E: expected a polytope in R^{n} (rows of A), got R^{self.E.dim}")
        for name, P in (("U", self.U), ("E", self.E)):
            if P.is_empty:
                raise EmptySetError(f"{name}: expected a non-empty polytope, got an empty one")
        A.setflags(write=False)
        B.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)

    @classmethod
    def integrator(
        cls, h: float, u_max: float, e_max: float | ArrayLike, *, n: int = 2
    ) -> LinearSystem:
        """The paper's model: ``A = I``, ``B = hI``, ``U = {‖u‖∞ <= u_max}``, ``E`` a box.

        ``e_max`` is the half-width of the box ``E`` (scalar or per axis).

        Parameters
        ----------
        h : float
            Sampling time, ``> 0`` (``B = hI``).
        u_max : float
            Bound of the inputs, ``> 0``: ``U = {‖u‖∞ <= u_max}``.
        e_max : float or array_like, shape (n,)
            Half-widths of the box ``E``, ``> 0``.
        n : int, keyword-only
            Dimension (default 2, the plane).
        """
        h = as_scalar("h", h, low=0.0, low_open=True)
        u_max = as_scalar("u_max", u_max, low=0.0, low_open=True)
        em = np.broadcast_to(np.asarray(e_max, dtype=float), (n,))
        em = as_vector("e_max", em, n)
        if np.any(em <= 0):
            raise ParameterError(f"e_max: expected positive half-widths, got {em.tolist()}")
        return cls(np.eye(n), h * np.eye(n), Polytope.cube(n, u_max), Polytope.box(-em, em))

    @property
    def n(self) -> int:
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        return int(self.B.shape[1])

    def step(self, e: ArrayLike, u: ArrayLike) -> FloatArray:
        """One step of the dynamics."""
        return self.A @ as_vector("e", e, self.n) + self.B @ as_vector("u", u, self.m)

    def equilibrium_input(self, e_s: ArrayLike) -> FloatArray:
        """An input ``u_s ∈ U`` with ``A e_s + B u_s = e_s``, the most interior one.

        Raises
        ------
        InfeasibleError
            ``e_s`` is not an equilibrium of the dynamics with an admissible input.
        """
        es = as_vector("e_s", e_s, self.n)
        rhs = es - self.A @ es
        if np.allclose(rhs, 0.0, atol=EQUILIBRIUM_TOL) and self.U.contains(np.zeros(self.m)):
            return np.zeros(self.m)
        # maximise t s.t. B u = rhs, A_U u + t <= b_U
        m = self.m
        c = np.zeros(m + 1)
        c[-1] = -1.0
        A_ub = np.hstack([self.U.A, np.ones((self.U.n_halfspaces, 1))])
        A_eq = np.hstack([self.B, np.zeros((self.n, 1))])
        res = _lp(
            c, A_ub, self.U.b, A_eq=A_eq, b_eq=rhs, bounds=[(None, None)] * m + [(None, None)]
        )
        if res is None or res.x[-1] < -GEOM_TOL:
            raise InfeasibleError(
                f"e_s: expected an equilibrium (A e_s + B u_s = e_s with u_s in U), got "
                f"e_s = {es.tolist()}, which needs B u_s = {rhs.tolist()} with no admissible u_s"
            )
        return np.asarray(res.x[:m])

    def shifted(self, e_s: FloatArray, u_s: FloatArray) -> LinearSystem:
        """The same dynamics in coordinates centred on the equilibrium ``(e_s, u_s)``."""
        return LinearSystem(self.A, self.B, self.U.translate(-u_s), self.E.translate(-e_s))


# ---------------------------------------------------------------------- Pre and Φ


def _project_lifted(A: FloatArray, b: FloatArray, dims: np.ndarray) -> Polytope:
    """Projection of the bounded lifted polytope ``{z : A z <= b}`` onto coordinates ``dims``."""
    L = Polytope._trusted(A, b)
    if L.is_empty:
        return Polytope._trusted(*_empty_rows(len(dims)))
    return L.project(dims)


def _empty_rows(n: int) -> tuple[FloatArray, FloatArray]:
    A = np.zeros((2, n))
    A[0, 0], A[1, 0] = 1.0, -1.0
    return A, np.array([-1.0, -1.0])


def pre(system: LinearSystem, X: Polytope, *, inputs: Polytope | None = None) -> Polytope:
    """One-step backward reachable set inside ``E``: ``{e ∈ E : ∃ u ∈ V, A e + B u ∈ X}``.

    With ``A`` invertible this is ``A⁻¹ (X ⊕ (−B V)) ∩ E`` (exact, vertex based);
    otherwise the projection of the lifted set in ``(e, u)``.

    Parameters
    ----------
    system : LinearSystem
        The dynamics, ``E`` and ``U``.
    X : Polytope
        The set to reach in one step, in ``R^n``.
    inputs : Polytope, keyword-only
        The admissible inputs ``V``; ``U`` by default.

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.5, u_max=1.0, e_max=10.0)
    >>> pre(sys, Polytope.cube(2, 1.0)).equals(Polytope.cube(2, 1.5))
    True
    """
    V = system.U if inputs is None else inputs
    if X.dim != system.n or V.dim != system.m:
        raise DimensionError(
            f"X, inputs: expected dimensions {system.n} and {system.m}, got {X.dim} and {V.dim}"
        )
    if X.is_empty:
        return X
    A, B = system.A, system.B
    if np.linalg.cond(A) < COND_MAX:
        BV = image(-B, V) if B.shape[0] != B.shape[1] else (-B) @ V
        S = minkowski_sum(X, BV)
        if not np.array_equal(A, np.eye(system.n)):
            S = image(np.linalg.inv(A), S)
        return _clip(S, system.E)
    n, m = system.n, system.m
    Al = np.vstack(
        [
            np.hstack([X.A @ A, X.A @ B]),
            np.hstack([np.zeros((V.n_halfspaces, n)), V.A]),
            np.hstack([system.E.A, np.zeros((system.E.n_halfspaces, m))]),
        ]
    )
    bl = np.concatenate([X.b, V.b, system.E.b])
    return _project_lifted(Al, bl, np.arange(n))


def _clip(S: Polytope, E: Polytope) -> Polytope:
    """``S ∩ E``, skipping the intersection when ``S ⊆ E`` already (cheap vertex test)."""
    if S.is_subset(E, tol=0.0):
        return S
    return intersection(S, E).minimal()


def _contraction_target(Omega: Polytope, lam: float, e_s: FloatArray) -> Polytope:
    """``e_s + λ (Ω − e_s)``."""
    return Omega.scale(lam, about=e_s)


def input_set(
    system: LinearSystem, Omega: Polytope, lam: float, *, e_s: ArrayLike | None = None
) -> Polytope:
    """Φ(Ω) = ``{u ∈ U : ∃ e ∈ Ω, A e + B u ∈ e_s + λ(Ω − e_s)}`` (Sec. II), exactly.

    The projection onto ``u`` of a lifted polytope in ``(e, u)``; with ``B`` square and
    invertible, ``U ∩ B⁻¹((e_s + λ(Ω − e_s)) ⊕ (−A Ω))``.

    Parameters
    ----------
    system : LinearSystem
        The dynamics and ``U``.
    Omega : Polytope
        The λ-contractive set Ω, in ``R^n``.
    lam : float
        λ in (0, 1].
    e_s : array_like, shape (n,), keyword-only
        Contraction centre; the origin by default.

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=50.0)
    >>> Phi = input_set(sys, Polytope.cube(2, 0.1), 0.65)
    >>> Phi.equals(Polytope.cube(2, 0.825))   # (1 + λ) ρ / h
    True
    """
    lam = check_lambda(lam)
    es = np.zeros(system.n) if e_s is None else as_vector("e_s", e_s, system.n)
    if Omega.dim != system.n:
        raise DimensionError(f"Omega: expected a polytope in R^{system.n}, got R^{Omega.dim}")
    if Omega.is_empty:
        raise EmptySetError("Omega: expected a non-empty set, got an empty one")
    T = _contraction_target(Omega, lam, es)
    A, B = system.A, system.B
    if B.shape[0] == B.shape[1] and np.linalg.cond(B) < COND_MAX:
        S = minkowski_sum(T, (-A) @ Omega if np.linalg.cond(A) < COND_MAX else image(-A, Omega))
        return _with_rows(image(np.linalg.inv(B), S), system.U, "Phi")
    n, m = system.n, system.m
    Al = np.vstack(
        [
            np.hstack([Omega.A, np.zeros((Omega.n_halfspaces, m))]),
            np.hstack([T.A @ A, T.A @ B]),
            np.hstack([np.zeros((system.U.n_halfspaces, n)), system.U.A]),
        ]
    )
    bl = np.concatenate([Omega.b, T.b, system.U.b])
    return _with_rows(_project_lifted(Al, bl, np.arange(n, n + m)), system.U, "Phi")


def _with_rows(S: Polytope, C: Polytope, name: str) -> Polytope:
    """``S ∩ C`` keeping every row of ``C``, so exact vertices satisfy ``C`` exactly.

    (Pruning ``C``'s rows as redundant within a tolerance would let a vertex sit one ulp
    outside ``C``, and an exact ``S ⊆ C`` check would then fail.)
    """
    M = S.minimal() if not S.is_empty else S
    out = Polytope._trusted(np.vstack([M.A, C.A]), np.concatenate([M.b, C.b]), normalised=True)
    if out.is_empty:
        what = (
            "no admissible input keeps any point of Omega in λ·Omega"
            if name == "Phi"
            else "the set is empty"
        )
        raise EmptySetError(f"{name}: {what}")
    return out


# ---------------------------------------------------------------- λ-CIS and witnesses


@dataclass(frozen=True, eq=False)
class InvariantSetResult:
    """A λ-contractive set with its certificate.

    Attributes
    ----------
    set : Polytope
        Ω (in the original coordinates).
    lam : float
        The λ asked for.
    e_s, u_s : ndarray
        Contraction centre and its equilibrium input.
    converged : bool
        ``False`` when the iteration hit ``max_iter``: then ``set`` is the last iterate,
        which is **not** claimed invariant and ``certified`` is ``False``.
    iterations : int
    vertices, witnesses : ndarray
        For every vertex ``v`` of Ω an input ``u_v ∈ U`` with
        ``A v + B u_v ∈ e_s + λ_cert (Ω − e_s)``.
    certified : bool
        The exact rational check passed (:func:`segsets.exact` on the rationalised floats).
    lam_certified : Fraction | None
        The λ the exact check proved; equals ``lam`` unless a rounding miss forced a
        slightly larger one, which ``note`` then says.
    note : str
        What the certificate needed (a larger λ, the λ = 1 margin) or why it failed; empty
        when there is nothing to say.
    history : tuple of Polytope
        The iterates ``Ω_0, Ω_1, …`` of the fixed-point iteration, when
        ``lambda_contractive_set(..., keep_history=True)``; empty otherwise.
    """

    set: Polytope
    lam: float
    e_s: FloatArray
    u_s: FloatArray
    converged: bool
    iterations: int
    vertices: FloatArray
    witnesses: FloatArray
    certified: bool
    lam_certified: Fraction | None
    note: str = ""
    history: tuple[Polytope, ...] = field(default=(), repr=False)


def _witness_inputs(
    system: LinearSystem, Omega: Polytope, lam: float, e_s: FloatArray, V: FloatArray
) -> FloatArray:
    """For each vertex, the most interior ``u ∈ U`` with ``A v + B u ∈ e_s + λ(Ω − e_s)``."""
    T = _contraction_target(Omega, lam, e_s)
    m = system.m
    W = np.empty((len(V), m))
    A_ub = np.vstack(
        [
            np.hstack([T.A @ system.B, np.ones((T.n_halfspaces, 1))]),
            np.hstack([system.U.A, np.ones((system.U.n_halfspaces, 1))]),
        ]
    )
    c = np.zeros(m + 1)
    c[-1] = -1.0
    for i, v in enumerate(V):
        b_ub = np.concatenate([T.b - T.A @ (system.A @ v), system.U.b])
        res = _lp(c, A_ub, b_ub, bounds=[(None, None)] * m + [(None, 1.0)], tight=True)
        if res is None:
            raise InfeasibleError(
                f"Omega: vertex {v.tolist()} has no admissible input into "
                f"λ·Omega (λ = {lam}); the set is not λ-contractive"
            )
        W[i] = res.x[:m]
    return W


def _floats(V_exact: list) -> FloatArray:
    return np.array([[float(c) for c in v] for v in V_exact], dtype=float)


def certify_lambda_cis(
    system: LinearSystem,
    Omega: Polytope,
    lam: float,
    e_s: FloatArray,
    *,
    witnesses: FloatArray | None = None,
) -> tuple[bool, Fraction | None, FloatArray, FloatArray, str]:
    """Exactly check that ``Omega`` is λ-contractive about ``e_s``.

    Returns ``(certified, lam_certified, vertices, witnesses, note)``. The vertices are
    recomputed exactly (:func:`segsets.exact.exact_vertices`); a rounding miss is retried
    with λ enlarged by :data:`~segsets.tolerance.CERT_MARGIN` (relative), and said.

    Parameters
    ----------
    system : LinearSystem
        The dynamics and ``U``.
    Omega : Polytope
        The set to certify.
    lam : float
        The claimed λ.
    e_s : ndarray, shape (n,)
        Contraction centre.
    witnesses : ndarray, shape (k, m), keyword-only
        Inputs, one per vertex of ``Omega`` in the order of the exact vertices; solved for
        (one LP per vertex) when absent or of another length.
    """
    Om = Omega.minimal()
    try:
        Vx = exact.exact_vertices(Om.A, Om.b, Om.vertices)
    except exact.ExactCheckError as exc:
        W = _witness_inputs(system, Om, lam, e_s, Om.vertices)
        return False, None, Om.vertices, W, f"exact vertex enumeration failed: {exc}"
    V = _floats(Vx)
    if witnesses is None or len(witnesses) != len(V):
        witnesses = _witness_inputs(system, Om, lam, e_s, V)
    # Retry a rounding miss: pull the witnesses a little toward U's centre and allow λ to
    # grow by the same relative amount (the claim proved is then λ-contraction for that λ).
    cU = system.U.chebyshev_ball().center
    note = ""
    chk = None
    for eps in (0.0, *(f * CERT_MARGIN for f in (1, 3, 10, 30, 100, 1e3, 1e4))):
        # pulling a witness by ε moves its successor by O(ε); λ grows by 100 ε to absorb it
        lam_f = Fraction(lam) * (1 + 100 * Fraction(eps))
        if lam_f > 1 and eps > 0:
            break
        W = (1.0 - eps) * witnesses + eps * cU
        chk = exact.lambda_cis_check(
            system.A, system.B, system.U.A, system.U.b, Om.A, Om.b, lam_f, e_s, Vx, W
        )
        if chk.ok:
            if eps > 0:
                note = (
                    f"exact check missed by rounding; certified with witnesses pulled by "
                    f"{eps:g} toward U's centre and λ enlarged to {float(lam_f):.12g} (the "
                    f"iteration stops within {FIXPOINT_TOL:g} of its fixed point)"
                )
            return True, lam_f, V, W, note
    detail = chk.detail if chk is not None else "λ = 1 leaves no room for rounding"
    return False, None, V, witnesses, f"exact λ-CIS check failed: {detail}"


def lambda_contractive_set(
    system: LinearSystem,
    *,
    X: Polytope | None = None,
    lam: float = 1.0,
    e_s: ArrayLike | None = None,
    max_iter: int = 200,
    tol: float = FIXPOINT_TOL,
    keep_history: bool = False,
) -> InvariantSetResult:
    """The maximal λ-contractive (control invariant) set contained in ``X ∩ E``.

    Iterates ``Ω_0 = X ∩ E``, ``Ω_{k+1} = Ω_k ∩ Pre(e_s + λ(Ω_k − e_s))`` until
    ``Ω_k ⊆ Pre(e_s + λ(Ω_k − e_s))`` within ``tol`` (then ``Ω_k`` is the fixed point),
    at most ``max_iter`` times. A run that does not converge is returned with
    ``converged=False`` and ``certified=False`` — never as an invariant set.

    Parameters
    ----------
    system : LinearSystem
        The dynamics, ``U`` and ``E``.
    X : Polytope, optional
        The set to stay in (default: ``E``).
    lam : float in (0, 1]
        The contraction factor λ (default 1: a control invariant set).
    e_s : array_like, optional
        Contraction centre (default the origin); must be an equilibrium.
    max_iter : int, keyword-only
        Iterations at most (default 200); beyond it the result has ``converged=False``.
    tol : float, keyword-only
        Tolerance of the fixed-point test ``Ω_k ⊆ Pre(…)`` and of the centre staying in the
        set (default :data:`~segsets.tolerance.FIXPOINT_TOL`).
    keep_history : bool, keyword-only
        Keep every iterate in :attr:`InvariantSetResult.history` (default False).

    Returns
    -------
    InvariantSetResult

    Raises
    ------
    InfeasibleError
        ``e_s`` is no equilibrium, or lies outside ``X ∩ E``.
    EmptySetError
        The iteration emptied the set (no λ-CIS inside ``X`` contains ``e_s``).

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=1.0)
    >>> res = lambda_contractive_set(sys, X=Polytope.cube(2, 0.5), lam=0.65)
    >>> res.converged, res.certified, res.iterations
    (True, True, 0)
    """
    lam = check_lambda(lam)
    es = np.zeros(system.n) if e_s is None else as_vector("e_s", e_s, system.n)
    X = system.E if X is None else X
    if X.dim != system.n:
        raise DimensionError(f"X: expected a polytope in R^{system.n}, got R^{X.dim}")
    us = system.equilibrium_input(es)
    # For λ = 1 the exact check has no room for rounding (λ cannot be enlarged); iterate with
    # λ_it = 1 − LAMBDA_ONE_MARGIN instead: the result is a (1 − margin)-contractive set, hence
    # control invariant, a hair inside the maximal CIS, and certifiable.
    lam_it = lam if lam < 1.0 else 1.0 - LAMBDA_ONE_MARGIN
    Omega = intersection(X, system.E).minimal()
    if Omega.is_empty or not Omega.contains(es):
        raise InfeasibleError(f"e_s: expected a point of X ∩ E, got {es.tolist()}")
    history = [Omega] if keep_history else []
    converged = False
    it = 0
    for it in range(max_iter + 1):
        P = pre(system, _contraction_target(Omega, lam_it, es))
        if Omega.is_subset(P, tol=tol):
            converged = True
            break
        if it == max_iter:
            break
        Omega = intersection(Omega, P).minimal()
        if Omega.is_empty or not Omega.contains(es, tol=tol):
            raise EmptySetError(
                f"X: the λ-CIS iteration emptied the set after {it + 1} steps (λ = {lam}); no "
                f"λ-contractive set around e_s = {es.tolist()} fits inside X"
            )
        if keep_history:
            history.append(Omega)
    V = Omega.vertices
    if not converged:
        return InvariantSetResult(
            Omega,
            lam,
            es,
            us,
            False,
            it,
            V,
            np.zeros((0, system.m)),
            False,
            None,
            f"did not converge in {max_iter} iterations",
            tuple(history),
        )
    ok, lam_c, V, W, note = certify_lambda_cis(system, Omega, lam, es)
    if not ok and lam_it != lam:
        ok, lam_c, V, W, note = certify_lambda_cis(system, Omega, lam_it, es)
    if lam_it != lam and it > 0:
        note = (
            f"λ = 1: iterated with λ = 1 − {LAMBDA_ONE_MARGIN:g}, so the set is control "
            f"invariant with room for rounding, a hair inside the maximal CIS. {note}"
        ).strip()
    return InvariantSetResult(
        Omega.minimal(), lam, es, us, True, it, V, W, ok, lam_c, note, tuple(history)
    )


def small_lambda_cis(
    system: LinearSystem, e_s: ArrayLike, rho: float, lam: float, *, max_iter: int = 200
) -> InvariantSetResult:
    """Remark 1: ``Ω_e = e_s ⊕ Ω̃_e``, a small λ-CIS of size ``rho`` around ``e_s``.

    Ω̃_e is the maximal λ-contractive set (about ``e_s``) inside the ∞-norm ball of
    radius ``rho`` around ``e_s``, intersected with ``E``. For the paper's integrator
    with ``(1 − λ) ρ <= h u_max`` that is the whole box.

    Parameters
    ----------
    system : LinearSystem
        The dynamics, ``E`` and ``U``.
    e_s : array_like, shape (n,)
        The steady error (an equilibrium with an input in ``U``), inside ``E``.
    rho : float
        Radius (∞-norm) of the box around ``e_s``, ``> 0``.
    lam : float
        λ in (0, 1].
    max_iter : int, keyword-only
        Cap on the iterations ``Ω ← Ω ∩ Pre(λ Ω)``.

    Raises
    ------
    ParameterError
        ``rho`` is not positive, or ``lam`` is not in (0, 1].
    InfeasibleError
        ``e_s`` is no equilibrium, or is not inside ``E``.

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=50.0)
    >>> res = small_lambda_cis(sys, [0.4, 0.0], 0.1, 0.65)
    >>> res.set.equals(Polytope.cube(2, 0.1, center=[0.4, 0.0])), res.certified
    (True, True)
    """
    rho = as_scalar("rho", rho, low=0.0, low_open=True)
    es = as_vector("e_s", e_s, system.n)
    if not system.E.contains(es):
        raise InfeasibleError(f"e_s: expected a point inside E, got {es.tolist()}")
    X = Polytope.cube(system.n, rho, center=es)
    return lambda_contractive_set(system, X=X, lam=lam, e_s=es, max_iter=max_iter)


# ------------------------------------------------------------------ controllable sets


def controllable_set(
    system: LinearSystem, target: Polytope, k: int, *, inputs: Polytope | None = None
) -> Polytope:
    """Θ_k(target, inputs): errors that reach ``target`` in ``k`` steps inside ``E``.

    ``inputs`` defaults to ``U`` (Θ_k(Ω, U)); pass Φ(Ω) for the paper's Θ_1(Ω, Φ(Ω)).

    Parameters
    ----------
    system : LinearSystem
        The dynamics and ``E``.
    target : Polytope
        Θ_0, in ``R^n``.
    k : int
        Number of steps, ``>= 1``.
    inputs : Polytope, keyword-only
        Admissible inputs; ``U`` by default.

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=50.0)
    >>> controllable_set(sys, Polytope.cube(2, 0.5), 3).equals(Polytope.cube(2, 2.0))
    True
    """
    return controllable_sets(system, target, k, inputs=inputs)[-1]


def controllable_sets(
    system: LinearSystem, target: Polytope, K: int, *, inputs: Polytope | None = None
) -> list[Polytope]:
    """``[Θ_1, …, Θ_K]`` (nested when ``target`` is control invariant under ``inputs``).

    Parameters
    ----------
    system : LinearSystem
        The dynamics and ``E``.
    target : Polytope
        Θ_0, in ``R^n``, non-empty.
    K : int
        Number of sets, ``>= 1``.
    inputs : Polytope, keyword-only
        Admissible inputs; ``U`` by default.
    """
    if int(K) != K or K < 1:
        raise ParameterError(f"K: expected a positive integer, got {K!r}")
    if target.dim != system.n:
        raise DimensionError(f"target: expected a polytope in R^{system.n}, got R^{target.dim}")
    if target.is_empty:
        raise EmptySetError("target: expected a non-empty set, got an empty one")
    if not target.is_subset(system.E):
        raise InfeasibleError("target: expected a set inside E, got one that leaves E")
    out: list[Polytope] = []
    X = target
    for _ in range(int(K)):
        X = pre(system, X, inputs=inputs)
        out.append(X)
    return out


@dataclass(frozen=True, eq=False)
class MinSteps:
    """The smallest ``k`` with ``e0 ∈ Θ_k(target, inputs)``, with a witness.

    ``inputs_sequence`` (k×m) drives ``e0`` into ``target`` through ``E``; ``certified`` means
    the exact rational rollout of that sequence satisfied every constraint. Minimality
    (``e0 ∉ Θ_{k−1}``) is a float membership test, permissive by its tolerance.

    Attributes
    ----------
    steps : int
        The smallest ``k`` (0 when ``e0`` already lies in ``target``).
    inputs_sequence : ndarray, shape (k, m)
        The witness inputs ``u[0], …, u[k−1]``, each in the input set.
    certified : bool
        The exact rational rollout of ``inputs_sequence`` from ``e0`` satisfied every
        constraint: inputs in the input set, errors in ``E``, the last one in ``target``.
    """

    steps: int
    inputs_sequence: FloatArray
    certified: bool


def min_steps(
    system: LinearSystem,
    target: Polytope,
    e0: ArrayLike,
    *,
    K: int = 200,
    inputs: Polytope | None = None,
    sets: list[Polytope] | None = None,
    tol: float = GEOM_TOL,
) -> MinSteps:
    """The smallest ``k <= K`` with ``e0 ∈ Θ_k(target, inputs)`` (``0`` if ``e0 ∈ target``).

    A lower bound on the steps any admissible controller needs from ``e0``.

    Parameters
    ----------
    system : LinearSystem
        The dynamics, ``E`` and ``U``.
    target : Polytope
        The set to reach, in ``R^n``.
    e0 : array_like, shape (n,)
        The initial error, inside ``E``.
    K : int, keyword-only
        Largest number of steps searched (default 200).
    inputs : Polytope, keyword-only
        Admissible inputs; ``U`` by default.
    sets : list of Polytope, keyword-only
        ``[Θ_1, Θ_2, …]`` already computed for ``target`` and ``inputs`` (used as far as
        they go; the rest is computed).
    tol : float, keyword-only
        Membership tolerance (permissive; default :data:`~segsets.tolerance.GEOM_TOL`). The
        returned inputs are re-checked exactly (:attr:`MinSteps.certified`).

    Raises
    ------
    InfeasibleError
        ``e0`` is not reachable within ``K`` steps.

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=50.0)
    >>> min_steps(sys, Polytope.cube(2, 0.5), [5.0, -2.0]).steps
    9
    """
    V = system.U if inputs is None else inputs
    x0 = as_vector("e0", e0, system.n)
    if target.contains(x0, tol=tol):
        return MinSteps(0, np.zeros((0, system.m)), True)
    if not system.E.contains(x0, tol=tol):
        raise InfeasibleError(f"e0: expected an initial error inside E, got {x0.tolist()}")
    seq = sets if sets is not None else None
    X = target
    for k in range(1, int(K) + 1):
        X = seq[k - 1] if seq is not None and k <= len(seq) else pre(system, X, inputs=V)
        if X.contains(x0, tol=tol):
            U_seq = reach_inputs(system, target, x0, k, inputs=V)
            ok = exact.reach_check(
                system.A, system.B, x0, U_seq, V.A, V.b, system.E.A, system.E.b, target.A, target.b
            ).ok
            return MinSteps(k, U_seq, ok)
    raise InfeasibleError(f"e0: {x0.tolist()} is not reachable within K = {K} steps")


def reach_inputs(
    system: LinearSystem,
    target: Polytope,
    e0: FloatArray,
    k: int,
    *,
    inputs: Polytope | None = None,
) -> FloatArray:
    """An input sequence (k×m) in ``inputs`` taking ``e0`` to ``target`` inside ``E``.

    One LP maximising the smallest slack, so the sequence survives an exact re-check.

    Parameters
    ----------
    system : LinearSystem
        The dynamics and ``E``.
    target : Polytope
        The set to reach.
    e0 : ndarray, shape (n,)
        The initial error.
    k : int
        Number of steps.
    inputs : Polytope, keyword-only
        Admissible inputs; ``U`` by default.
    """
    V = system.U if inputs is None else inputs
    n, m = system.n, system.m
    A, B = system.A, system.B
    # e_j = A^j e0 + sum_{i<j} A^{j-1-i} B u_i
    Apow = [np.linalg.matrix_power(A, j) for j in range(k + 1)]
    rows, rhs = [], []
    nv = k * m + 1
    for j in range(1, k + 1):
        G = np.zeros((n, k * m))
        for i in range(j):
            G[:, i * m : (i + 1) * m] = Apow[j - 1 - i] @ B
        free = Apow[j] @ e0
        P = target if j == k else system.E
        rows.append(np.hstack([P.A @ G, np.ones((P.n_halfspaces, 1))]))
        rhs.append(P.b - P.A @ free)
    for i in range(k):
        R = np.zeros((V.n_halfspaces, nv))
        R[:, i * m : (i + 1) * m] = V.A
        R[:, -1] = 1.0
        rows.append(R)
        rhs.append(V.b)
    c = np.zeros(nv)
    c[-1] = -1.0
    res = _lp(
        c,
        np.vstack(rows),
        np.concatenate(rhs),
        bounds=[(None, None)] * (nv - 1) + [(None, 1.0)],
        tight=True,
    )
    if res is None or res.x[-1] < -GEOM_TOL:
        raise InfeasibleError(f"e0: {e0.tolist()} cannot reach the target in {k} steps")
    return res.x[:-1].reshape(k, m)


# ----------------------------------------------------------------------------- d_m


@dataclass(frozen=True, eq=False)
class BoundaryDistance:
    """d_m of eq. (9) and its exact lower bound.

    Attributes
    ----------
    d_m : float
        ``min_i (b_i − h_Ω(a_i))`` over the facets of Θ_1 (rows of unit norm).
    facet : int
        Index of the closest row of ``theta1`` (a facet: no redundant row is closer).
    d_m_sq_lower : Fraction | None
        An exact rational ``q`` with ``q <= d_m²``, from the exact vertices of Ω and the
        rationalised rows of Θ_1; ``None`` if the exact check failed.
    certified : bool
    """

    d_m: float
    facet: int
    d_m_sq_lower: Fraction | None
    certified: bool


def boundary_distance(theta1: Polytope, omega: Polytope) -> BoundaryDistance:
    """d_m (eq. (9)): the distance from ``∂Θ_1`` to ``Ω`` for convex Ω inside Θ_1.

    For Ω in the interior of Θ_1 it is the minimum over facets ``a_iᵀx <= b_i`` of Θ_1 of
    ``(b_i − h_Ω(a_i)) / ‖a_i‖``; it is taken over all rows of ``theta1`` as given, which
    is the same number (a redundant row is never closer) and keeps the exact lower bound
    sound for that very set, with no tolerance in choosing facets.

    Raises
    ------
    InfeasibleError
        Ω is not in the interior of Θ_1 (then d_m = 0 and Theorem 1 says nothing).

    Examples
    --------
    >>> boundary_distance(Polytope.cube(2, 0.6), Polytope.cube(2, 0.1)).d_m
    0.5
    """
    if theta1.dim != omega.dim:
        raise DimensionError(f"omega: expected dimension {theta1.dim}, got {omega.dim}")
    if omega.is_empty or theta1.is_empty:
        raise EmptySetError("theta1, omega: expected non-empty sets")
    # Every row of Θ_1, not only its facets: Ω + rB ⊆ Θ_1 exactly when r <= b_i − h_Ω(a_i)
    # for each row, so a redundant row is never the closest and the minimum is d_m. (The
    # irredundant rows of .minimal() are chosen within GEOM_TOL: a row 1.6e-8 from
    # parallel to another was dropped there, and d_m and its exact bound came out 3.4e-9
    # too large for the Θ_1 given; found at 400 hypothesis examples.)
    T = theta1
    margins = T.b - omega.support(T.A)
    i = int(np.argmin(margins))
    d = float(margins[i])
    if d <= 0:
        raise InfeasibleError(
            f"omega: expected a set in the interior of Θ_1, got one touching or leaving it "
            f"(facet {i} margin {d:.3g}); d_m = 0"
        )
    Om = omega.minimal()
    try:
        Vx = exact.exact_vertices(Om.A, Om.b, Om.vertices)
        chk = exact.facet_margin_sq(T.A, T.b, Vx)
        q = chk.worst if chk.ok else None
    except exact.ExactCheckError:
        q = None
    return BoundaryDistance(d, i, q, q is not None)


# --------------------------------------------------------------- the paper's bundle


@dataclass(frozen=True, eq=False)
class DesiredSets:
    """Ω_e, Φ(Ω_e), Θ_1(Ω_e, Φ(Ω_e)) and d_m for one robot (Sec. II, Remark 1, eq. (9)).

    Built by :func:`desired_sets`.

    Attributes
    ----------
    system : LinearSystem
        The dynamics, ``U`` and ``E`` the sets are about.
    omega : InvariantSetResult
        Ω_e, the small λ-CIS around the robot's steady error, with its certificate
        (:attr:`Omega` is its polytope).
    phi : Polytope
        Φ(Ω_e) ⊆ U, the inputs that keep Ω_e λ-contractive (:func:`input_set`).
    theta1 : Polytope
        Θ_1(Ω_e, Φ(Ω_e)): the errors in E that one input of Φ brings into Ω_e.
    d_m : BoundaryDistance
        ``d_m`` of eq. (9), Ω_e's distance to the boundary of Θ_1, with its exact lower bound.
    theta1_certified : bool
        Θ_1 passed the exact rational check (per-vertex witnesses in Φ into Ω_e).
    note : str
        Why a certificate needed a fallback or failed (empty: nothing to say).
    theta1_cert : Polytope or None
        The Θ_1 polytope the certificate is about (``theta1`` itself, or a slightly shrunk
        one when rounding forced that); None when Θ_1 is not certified.
    """

    system: LinearSystem
    omega: InvariantSetResult
    phi: Polytope
    theta1: Polytope
    d_m: BoundaryDistance
    theta1_certified: bool
    note: str = ""
    #: The Θ_1 polytope the certificate is about (``theta1`` itself, or the slightly shrunk
    #: one when rounding forced that); ``None`` when Θ_1 is not certified.
    theta1_cert: Polytope | None = None

    @property
    def Omega(self) -> Polytope:
        return self.omega.set


def desired_sets(system: LinearSystem, e_s: ArrayLike, rho: float, lam: float) -> DesiredSets:
    """All of one robot's desired sets, each certified.

    Θ_1(Ω, Φ) is certified by per-vertex witnesses ``w ∈ Φ`` with ``A v + B w ∈ Ω``
    (exact), Φ ⊆ U, and the λ-CIS witnesses of Ω lying in Φ (so the zero-cost
    continuation used by the corrected Theorem 1 exists).

    Parameters
    ----------
    system : LinearSystem
        The dynamics, ``E`` and ``U``.
    e_s : array_like, shape (n,)
        The robot's steady error (its slot; 0 for a leader).
    rho : float
        Size of Ω (Remark 1), ``> 0``.
    lam : float
        λ in (0, 1].

    Examples
    --------
    >>> sys = LinearSystem.integrator(h=0.2, u_max=2.5, e_max=50.0)
    >>> ds = desired_sets(sys, [0.0, 0.0], 0.5, 0.65)
    >>> round(ds.d_m.d_m, 12), ds.theta1_certified
    (0.5, True)
    """
    om = small_lambda_cis(system, e_s, rho, lam)
    if not om.converged:
        raise InfeasibleError(f"rho: the λ-CIS iteration did not converge ({om.note})")
    Omega = om.set
    Phi = input_set(system, Omega, lam, e_s=om.e_s)
    theta1 = _with_rows(controllable_set(system, Omega, 1, inputs=Phi), system.E, "theta1")
    ok, note = _certify_theta1(system, Omega, Phi, theta1, om)
    certified_theta1 = theta1
    if not ok and om.certified:
        # Vertices of Θ_1 need an input on ∂Φ that lands on ∂Ω: exactly tight, so rounding
        # can miss. Certify a slightly smaller Θ_1 instead (d_m shrinks by the same δ).
        scale = max(1.0, float(np.abs(theta1.vertices).max()))
        for delta in THETA1_SHRINKS:
            T = Polytope._trusted(theta1.A, theta1.b - delta * scale, normalised=True)
            ok2, _ = _certify_theta1(system, Omega, Phi, T, om)
            if ok2:
                ok, certified_theta1 = True, T
                note = (
                    f"Θ_1 certified after shrinking its facets by {delta * scale:.1e} "
                    f"(rounding); d_m's exact lower bound uses the shrunk Θ_1"
                )
                break
    dm = boundary_distance(theta1, Omega)
    if certified_theta1 is not theta1:
        dmc = boundary_distance(certified_theta1, Omega)
        dm = BoundaryDistance(dm.d_m, dm.facet, dmc.d_m_sq_lower, dmc.certified)
    return DesiredSets(system, om, Phi, theta1, dm, ok, note, certified_theta1 if ok else None)


def _certify_theta1(
    system: LinearSystem, Omega: Polytope, Phi: Polytope, theta1: Polytope, om: InvariantSetResult
) -> tuple[bool, str]:
    try:
        Vt = exact.exact_vertices(theta1.A, theta1.b, theta1.vertices)
        Vp = exact.exact_vertices(Phi.A, Phi.b, Phi.vertices)
    except exact.ExactCheckError as exc:
        return False, f"exact vertices failed: {exc}"
    Vt_f = _floats(Vt)
    sysPhi = LinearSystem(system.A, system.B, Phi, system.E)
    try:
        W = _witness_inputs(sysPhi, Omega, 1.0, np.zeros(system.n), Vt_f)
    except InfeasibleError as exc:
        return False, f"a vertex of Θ_1 has no input in Φ into Ω: {exc}"
    except SolverError as exc:  # no witness, no certificate (found: HiGHS "unknown" status)
        return False, f"the witness LP of a vertex of Θ_1 failed: {str(exc).splitlines()[0]}"
    checks = [
        exact.reach_check(
            system.A,
            system.B,
            v,
            w[None, :],
            Phi.A,
            Phi.b,
            system.E.A,
            system.E.b,
            Omega.A,
            Omega.b,
        )
        for v, w in zip(Vt, W)
    ]
    checks.append(exact.subset_check(Vp, system.U.A, system.U.b))
    checks.append(exact.subset_check(Vt, system.E.A, system.E.b))
    checks.append(exact.points_in_halfspaces(Phi.A, Phi.b, om.witnesses))
    bad = [c for c in checks if not c.ok]
    if not om.certified:
        return False, "Ω is not certified"
    if bad:
        return False, "; ".join(c.detail or c.what for c in bad)
    return True, ""
