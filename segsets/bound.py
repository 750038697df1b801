r"""Theorem 1 (Sec. III-B): the convergence bound, as printed and as corrected, and `certify`.

As printed
----------
For ``e[0] ∈ Θ_N(Ω_e, U)``, with V*(e[0]) the optimal cost (7) and d_m of eq. (9),
the paper claims that the closed loop reaches Ω_e within

.. math:: \tau \le V^*(e[0]) / d_m^2 + 1 \qquad\text{(:func:`paper_bound`)}.

What the verification suite finds (``verification/``)
-------------------------------------------------------
* Recursive feasibility of the shifted sequence holds (both cost readings).
* The cost decrease ``V*(k+1) − V*(k) <= −(e_kd[1] − e*[1|k])ᵀ Q (·)`` holds for the
  *set* reading of (7); the *literal* reading (fixed desired points recomputed from
  e[0|k] and u_e[1|k−1]) violates it — the desired points move with k.
* ``d_m² <= (e_kd[1] − e[1|k])ᵀ Q (·)`` before arrival is **false**: a predicted error
  inside Θ_1 \ Ω can be arbitrarily close to Ω; and even outside Θ_1 it needs
  ``λ_min(Q) >= 1`` — the proof's "sufficiently high eigenvalues".
* The bound itself is **false**: a start just outside Θ_1(Ω, U) needs two steps while
  ``V*/d_m² + 1 < 2``, for any Q; scaling Q and R down shrinks V* and the bound while the
  closed loop is unchanged.

Corrected theorem (:func:`corrected_bound`)
-------------------------------------------
Assume: the *set* reading of (7) with Q ≻ 0 (q = λ_min(Q) > 0) and R ≻ 0; nominal
dynamics and an exactly optimal MPC; Ω a λ-CIS whose invariance inputs lie in Φ ⊆ U;
Ω ⊆ E; Ω in the interior of Θ_1 = Θ_1(Ω, Φ); e[0] ∈ Θ_N(Ω, U), N >= 1. Then

1. from any e ∈ Θ_1 the plan "one step into Ω with an input in Φ, then stay with inputs
   in Φ" is feasible and costs 0, so V*(e) = 0 and the next error lies in Ω;
2. the shifted sequence is feasible and ``V*(e[k+1]) <= V*(e[k]) − dist_Q(e[k+1], Ω)²``;
3. a point outside Θ_1 is at distance >= d_m from Ω (Θ_1 convex), so while
   ``e[k+1] ∉ Θ_1`` the decrease is at least ``q d_m²``.

Hence the first step T with e[T] ∈ Θ_1 satisfies ``T <= V*(e[0])/(q d_m²) + 1``, and the
closed loop is in Ω (and stays) from step ``T + 1``:

.. math:: \tau \le \left\lfloor \frac{V^*(e[0])}{\lambda_{\min}(Q)\, d_m^2} \right\rfloor + 2.

:func:`certify` evaluates the corrected bound from quantities re-checked in exact
rational arithmetic: an admissible input sequence whose exact cost bounds V* from above
(with witness points in Ω and Φ), the exact lower bound on d_m², an exact lower bound on
λ_min(Q), and the certificates of Ω (λ-CIS), Φ ⊆ U and Θ_1. The bound is called
certified only for the set reading: the literal reading is refuted by the suite.

The ladder bound (:func:`ladder_descent`, issue #12)
-----------------------------------------------------
The corrected theorem charges every step the decrease of a step just outside Θ_1, so it is
10³–10⁴ times the observed steps. The ladder bound uses the same two facts more carefully.
Assumptions: those of the corrected theorem; T is the certified Θ_1 polytope
(``DesiredSets.theta1_cert``: T ⊆ Θ_1(Ω, Φ), Ω in its interior). Write
``v_k = V*(e[k])`` and ``ℓ_k = dist_Q(e[k+1], Ω)² + dist_R(u[k], Φ)²``.

F1. ``v_{k+1} <= v_k − ℓ_k`` (step 2 above), and e[k] ∈ Θ_N for every k.
F2. V* is convex on Θ_N: it is the partial minimum of a jointly convex quadratic over a
    polyhedron in (e, plan), whose projection Θ_N is convex.
F3. V* = 0 on T; if ``v_T = 0`` the applied plan costs 0, so e[T+1] ∈ Ω, and then
    ``v_{T+1} = 0`` again: e[k] ∈ Ω for every k >= T + 1.
F4. Levels. ``S(r) = T ⊕ rP`` with ``P = {z : g_kᵀz <= 1}`` (a polygon circumscribing
    the ellipse ``zᵀQz <= 1`` in 2-D, else ``P = T − c``). At radii ``0 = r_0 < … < r_L``
    every vertex x of ``S(r_i)`` has an exactly admissible witness plan of exact cost c(x):
    so x ∈ Θ_N, and by F2 ``S(r_i) ⊆ Θ_N`` and ``V* <= M_i := max(M_{i−1}, max_x c(x))`` on
    it; ``M_0 = 0`` (F3).
F5. Interpolation. For ``r = (1−t) r_i + t r_{i+1}``, ``S(r) = (1−t) S(r_i) + t S(r_{i+1})``
    (T, P convex), so by F2 ``V* <= M̄(r)`` on S(r), M̄ the piecewise-linear interpolant.
F6. Distance. If ``x ∉ S(r)`` then ``dist_Q(x, Ω) >= √D r + δ``, with
    ``D = min_k 1/(g_kᵀQ⁻¹g_k)`` and ``δ² = min_f (b_f − h_Ω(a_f))² / (a_fᵀQ⁻¹a_f)`` over the
    rows ``a_fᵀx <= b_f`` of T. Proof: let y be a Q-nearest point of Ω and z the last point
    of T on the segment [y, x]; z is on a face ``a_fᵀz = b_f``, so by Cauchy–Schwarz
    ``‖z − y‖_Q >= (b_f − h_Ω(a_f))/‖a_f‖_{Q⁻¹} >= δ``; ``x − z ∉ rP`` (else x ∈ S(r)), so
    some ``g_kᵀ(x − z) > r`` and ``‖x − z‖_Q > √D r``; the three points are collinear.
    Squared: ``ℓ >= g(r) := D r² + 2 s r + δ²`` with a rational ``0 <= s <= √(D δ²)``.
F7. If ``v_{k+1} > 0``: for every r with ``M̄(r) < v_{k+1}``, e[k+1] ∉ S(r) (F5), so
    ``ℓ_k >= g(r)``; with ``ρ(w) = sup{r <= r_L : M̄(r) < w}`` and F1,
    ``h(v_{k+1}) := v_{k+1} + g(ρ(v_{k+1})) <= v_k``.
F8. Comparison. If ``h(w) <= v`` and ``M̄(r̂) + g(r̂) >= v`` then ``w <= M̄(r̂)`` (else
    ``ρ(w) >= r̂`` and ``h(w) > M̄(r̂) + g(r̂)``); also ``w <= v − δ²``, ``w <= v − g(r_L)``
    when ``w > M_L``, and no ``w > 0`` has ``h(w) <= v <= δ²``. So :func:`descent_values`
    maps an upper bound ``ṽ_k >= v_k`` to ``ṽ_{k+1} >= v_{k+1}``; from ``ṽ_0 = V0_upper``,
    ``v_k <= ṽ_k`` for all k by induction.
F4'. Clipped levels (shape ``"q_clip"``, 2-D). Any nested exact polygons S_i with witness
    plans at their vertices will do, e.g. ``(T ⊕ r_iP) ∩ C`` for a polygon C near Θ_N
    (C need not be certified: the witnesses show ``S_i ⊆ Θ_N``). Then F6 is replaced by the
    exact margins d_i (Q-distance from Ω to the edges of S_i, rooted downwards): the
    Minkowski combination ``(1−t)S_i + tS_{i+1}`` contains
    ``Ω ⊕ ((1−t)d_i + t d_{i+1})·{zᵀQz <= 1}``, and F5 holds on it as before; g is the
    square of the running maximum of the interpolated margins.
F9. Hence ``ṽ_T = 0`` gives ``v_T = 0`` and (F3) the closed loop is in Ω from step
    ``T + 1 = len(descent_values(...))`` on: that is :func:`ladder_descent`.

F10. Value-shaped levels (:func:`value_ladder`, method ``"value_ladder"``). F4' asks
    nothing of the levels but this, in any dimension: ``S_0 = T`` with margin ``d_0 = ⌊δ⌋``;
    for i >= 1 an exact H-polytope ``S_i = {A_i x <= b_i}`` whose exact vertex set (proved
    complete by the solver-free walk of :func:`segsets.exact.exact_vertices`) carries
    witness plans of cost <= M_i (so ``S_i ⊆ Θ_N`` and ``V* <= M_i`` on it, F2), M
    nondecreasing, and ``d_i <= min_f (b_f − h_Ω(a_f))/‖a_f‖_{Q⁻¹}`` (Cauchy–Schwarz per row:
    ``S_i ⊇ Ω ⊕ d_i·{zᵀQz <= 1}``). Nesting is not needed. The Minkowski combination
    ``(1−t)S_i + tS_{i+1}`` contains ``Ω ⊕ ((1−t)d_i + t d_{i+1})·{zᵀQz <= 1}`` (Ω and the
    ellipsoid convex) and carries ``V* <= (1−t)M_i + tM_{i+1}``; a point with larger V* is
    outside it and outside every S_j with ``M_j`` below, so F5–F9 hold with the clipped
    ladder's g. The rows are chosen from float samples of V* along rays (levels
    ``c_i = V0 (i/L)²``, hull of the ray points and of T's vertices), which the proof does
    not use. Limit of the kind: every ladder here uses only V* values and the one-step floor
    ``dist_Q(e[k+1], Ω)²``; ``benchmarks/certify_limit.py`` computes a lower bound on the τ
    of *any* certificate of that kind: 3.7× τ_obs on a kept one-input rotation
    (``kept_rotation``, asserted in the notebook), 3.25× on the benchmark's worst double
    integrator (instance 189 of seed 0), so the issue's "max ratio <= 3" is out of reach for
    the whole kind; what is left needs costs over several steps of the dynamics.

F11. Multi-step start block (:mod:`segsets.multistep`, method ``"multistep"``). At the start
    the state is known: ``V*(e[m]) <= V_up − J_m(e0)``, with J_m the least cost of any m
    admissible steps (a weak-dual bound evaluated exactly), and the ladder's descent runs
    from there: ``τ <= m + ladder_descent(max(0, V_up − J_lower))``. On the kept rotation
    it certifies the observed 7 steps (the one-step kind needs >= 24).

Every number in it is exact: the witness plans' admissibility and costs (in ``Fraction``,
:class:`PlanChecker`), D, δ², s, the interpolation and the descent (rational radii, each
root rounded up and checked). :func:`recheck_ladder` re-verifies a ladder with no solver.
The same argument gives one τ for a polytope of starts (:func:`certify_region`: V* convex,
witnesses at its vertices) and, through polytope reachable sets, for relocations
(:func:`certify_relocations`, assumptions in :data:`RELOCATION_ASSUMPTIONS`).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets import exact
from segsets._validate import as_choice, as_matrix, as_vector
from segsets.errors import DimensionError, InfeasibleError, ParameterError
from segsets.multistep import MULTISTEP, StartBlock
from segsets.polytope import Polytope
from segsets.sets import DesiredSets, LinearSystem, min_steps
from segsets.tolerance import (
    FACET_MERGE_TOL,
    MEMBER_TOL,
    PROPAGATION_PAD,
    RAY_SAMPLE_BACKOFF,
    ROUNDING_TOL,
    START_BOX,
    WITNESS_TIGHTEN,
)

if TYPE_CHECKING:
    from segsets.mpc import CostReading

__all__ = [
    "RELOCATION_ASSUMPTIONS",
    "BoundCertificate",
    "Ladder",
    "NominalRun",
    "PlanChecker",
    "RegionCertificate",
    "RelocationCertificate",
    "box_region",
    "build_ladder",
    "certificate_record",
    "certify",
    "certify_region",
    "certify_relocations",
    "corrected_bound",
    "descent_values",
    "ladder_descent",
    "nominal_run",
    "observed_tau",
    "paper_bound",
    "recheck_ladder",
    "value_ladder",
]

FloatArray = NDArray[np.float64]


def _cost_reading(cost: str) -> CostReading:
    """``cost`` as a reading of (7) (``'literal'`` or ``'set'``), or a ParameterError."""
    if cost == "literal":
        return "literal"
    if cost == "set":
        return "set"
    raise ParameterError(f"cost: expected 'literal' or 'set', got {cost!r}")


def paper_bound(V0: float, d_m: float) -> float:
    """Theorem 1 as printed: ``V*(e[0]) / d_m² + 1`` (refuted; see the module docstring).

    Examples
    --------
    >>> paper_bound(2.0, 0.5)
    9.0
    """
    if d_m <= 0:
        raise DimensionError(f"d_m: expected a positive distance, got {d_m}")
    return float(V0) / float(d_m) ** 2 + 1.0


def corrected_bound(V0: float | Fraction, d_m_sq: float | Fraction, q: float | Fraction) -> int:
    """The corrected Theorem 1: ``⌊V*(e[0]) / (λ_min(Q) d_m²)⌋ + 2``.

    Exact when given Fractions (``d_m_sq`` is d_m squared, ``q`` a lower bound on λ_min(Q)).

    Parameters
    ----------
    V0 : float or Fraction
        An upper bound on the optimal cost V*(e[0]) of the set reading of (7) (>= 0).
    d_m_sq : float or Fraction
        A lower bound on d_m², the squared distance of (13) from Ω to the complement of
        Θ_1 (squared units of the error), > 0.
    q : float or Fraction
        A lower bound on λ_min(Q), > 0.

    Returns
    -------
    int
        The bound on τ; computed in exact arithmetic when all three are Fractions, in floats
        otherwise.

    Examples
    --------
    >>> corrected_bound(Fraction(2), Fraction(1, 4), Fraction(1))
    10
    """
    if d_m_sq <= 0 or q <= 0:
        raise DimensionError(f"d_m_sq, q: expected positive numbers, got {d_m_sq} and {q}")
    if isinstance(V0, Fraction) and isinstance(d_m_sq, Fraction) and isinstance(q, Fraction):
        return int(math.floor(V0 / (q * d_m_sq))) + 2
    return int(math.floor(float(V0) / (float(q) * float(d_m_sq)))) + 2


# ------------------------------------------------------------------- nominal closed loop


@dataclass(frozen=True, eq=False)
class NominalRun:
    """A single robot's nominal closed loop in error coordinates (no collisions, no noise).

    Attributes
    ----------
    errors : ndarray of shape (K + 1, n)
        ``errors[k]`` is e[k], row 0 the start.
    inputs : ndarray of shape (K, m)
        ``inputs[k]`` is the input u_e[k] applied at step k.
    values : ndarray of shape (K,)
        ``values[k]`` is the solver's optimal cost V*(e[k]) (float).
    plans : tuple
        ``plans[k]`` is the MPC's solution object at step k.
    statuses : tuple of str
        The solver status of every solve attempted, the failed last one included.
    tau : int or None
        The first k with e[k] ∈ Ω (membership tolerance ``tol`` of :func:`nominal_run`);
        None if the run ended before.
    t_theta1 : int or None
        The first k with e[k] ∈ Θ_1; None if never reached or no Θ_1 was given.
    """

    errors: FloatArray
    inputs: FloatArray
    values: FloatArray
    plans: tuple = field(repr=False)
    statuses: tuple[str, ...]
    tau: int | None
    t_theta1: int | None


def nominal_run(
    mpc,
    e0: ArrayLike,
    *,
    omega: Polytope,
    theta1: Polytope | None = None,
    max_steps: int = 300,
    extra: int = 2,
    tol: float = MEMBER_TOL,
) -> NominalRun:
    """Run the MPC on the nominal dynamics from ``e0`` until ``extra`` steps after arrival.

    ``mpc`` is a :class:`segsets.mpc.FiniteTimeMPC`. Arrival uses ``omega.contains`` with
    ``tol`` (permissive, matching the solver's accuracy).

    Parameters
    ----------
    mpc : FiniteTimeMPC
        The controller; its ``system`` gives the nominal dynamics.
    e0 : array_like of shape (n,)
        The initial error.
    omega : Polytope, keyword-only
        The target set Ω; ``tau`` is the first step in it.
    theta1 : Polytope or None, keyword-only
        Θ_1, for ``t_theta1``; None (the default) does not track it.
    max_steps : int, keyword-only
        The most closed-loop steps run (default 300).
    extra : int, keyword-only
        Steps run after arrival in Ω before stopping (default 2).
    tol : float, keyword-only
        Absolute membership tolerance of the Ω and Θ_1 tests (permissive; default
        :data:`segsets.tolerance.MEMBER_TOL`).

    Returns
    -------
    NominalRun
        The run; it stops early at the first failed solve.
    """
    from segsets.step import Memory, robot_step

    system = mpc.system
    e = as_vector("e0", e0, system.n)
    errs, ins, vals, plans, stats = [e], [], [], [], []
    tau = t1 = None
    memory = Memory()
    hold = np.zeros(system.m)
    for k in range(max_steps + 1):
        if t1 is None and theta1 is not None and theta1.contains(e, tol=tol):
            t1 = k
        if tau is None and omega.contains(e, tol=tol):
            tau = k
        if tau is not None and k >= tau + extra:
            break
        # the closed loop's own step (segsets.step), as in segsets.sim.simulate
        out = robot_step(mpc, e, memory, k=k, hold_input=hold)
        stats.append(out.status)
        if out.mode != "mpc":  # the nominal run stops at the first failed solve
            break
        memory = out.memory
        plans.append(out.solution)
        vals.append(out.solution.V)
        ins.append(out.u_e)
        e = system.step(e, out.u_e)
        errs.append(e)
    return NominalRun(
        np.array(errs),
        np.array(ins).reshape(-1, system.m),
        np.array(vals),
        tuple(plans),
        tuple(stats),
        tau,
        t1,
    )


# ------------------------------------------------------------------------- certify


@dataclass(frozen=True, eq=False)
class BoundCertificate:
    """The certified convergence bound for one robot, with everything needed to re-check it.

    Attributes
    ----------
    e0 : ndarray of shape (n,)
        The initial error certified.
    horizon : int
        The MPC horizon N.
    cost : {"set", "literal"}
        The reading of (7) used.
    in_feasible_set : bool
        False when ``e0`` is outside Θ_N (then nothing else is computed).
    min_steps : int or None
        The fewest steps any admissible input sequence needs from ``e0`` into Ω (a lower
        bound on τ); None when the search found none.
    tau_certified : int | None
        The smallest certified bound of ``tau_bounds`` (the corrected Theorem 1, the ladder
        and the value ladder, each evaluated on exactly re-checked quantities); ``None`` when
        any check failed or no theorem applies (literal cost, singular Q, start outside Θ_N).
    certified : bool
        True exactly when ``tau_certified`` is not None.
    tau_paper : float | None
        The printed bound ``V0 / d_m² + 1`` with the float V0 (refuted; reported only).
    V0 : float | None
        The float optimal cost at e[0].
    V0_upper : Fraction | None
        Exact cost of the witness sequence: an upper bound on V*(e[0]).
    d_m, d_m_sq_lower : float, Fraction | None
    q_lower : Fraction | None
        Exact lower bound on λ_min(Q).
    inputs, y_witness, v_witness : ndarray
        The witness input sequence and its projection witnesses in Ω and Φ.
    checks : dict[str, bool]
        Each exact check by name.
    reasons : tuple[str, ...]
        Why ``certified`` is False, if it is, and why a bound was not built.
    tau_bounds : dict[str, dict]
        Per method (:data:`THEOREM1`, :data:`LADDER`, :data:`VALUE_LADDER`,
        :data:`MULTISTEP`) a dict with ``"tau"``, ``"certified"`` and, for ladders, ``"shape"``
        (for the start block: the ladder it descends on). The value ladder and the start block
        appear only where built (the block: wherever a ladder is certified and V_up > 0).
    ladder : Ladder or None
        The certified ladder of the ladder bound, for :func:`recheck_ladder`.
    ladders : dict[str, Ladder]
        Per ladder method (``"ladder"``, ``"value_ladder"``) the certified Ladder.
    start_block : StartBlock or None
        The start block of the ``"multistep"`` bound (F11), for
        :func:`segsets.multistep.recheck_start_block`.
    """

    e0: FloatArray
    horizon: int
    cost: str
    in_feasible_set: bool
    min_steps: int | None
    V0: float | None
    V0_upper: Fraction | None
    d_m: float
    d_m_sq_lower: Fraction | None
    q_lower: Fraction | None
    tau_paper: float | None
    tau_certified: int | None
    certified: bool
    inputs: FloatArray
    y_witness: FloatArray
    v_witness: FloatArray
    checks: dict
    reasons: tuple[str, ...]
    tau_bounds: dict = field(default_factory=dict)
    ladder: Ladder | None = field(default=None, repr=False)
    #: Per ladder method (``"ladder"``, ``"value_ladder"``) the certified Ladder, for
    #: :func:`recheck_ladder`.
    ladders: dict = field(default_factory=dict, repr=False)
    #: The start block of the ``"multistep"`` bound (F11), for
    #: :func:`segsets.multistep.recheck_start_block`; None when not built.
    start_block: StartBlock | None = field(default=None, repr=False)

    @property
    def tau_theorem1(self) -> int | None:
        """The corrected Theorem 1's bound (None unless certified)."""
        return self.tau_bounds.get(THEOREM1, {}).get("tau")

    @property
    def tau_ladder(self) -> int | None:
        """The ladder bound (None unless certified)."""
        return self.tau_bounds.get(LADDER, {}).get("tau")

    @property
    def tau_value_ladder(self) -> int | None:
        """The value-shaped ladder bound (None unless certified)."""
        return self.tau_bounds.get(VALUE_LADDER, {}).get("tau")

    @property
    def tau_multistep(self) -> int | None:
        """The start-block bound (F11; None unless certified)."""
        return self.tau_bounds.get(MULTISTEP, {}).get("tau")


def _shrunk(P: Polytope, delta: float) -> Polytope:
    return Polytope._trusted(P.A, P.b - delta, normalised=True)


def certify(
    system: LinearSystem,
    sets: DesiredSets,
    Q: ArrayLike,
    R: ArrayLike,
    N: int,
    e0: ArrayLike,
    *,
    cost: str = "set",
    K: int = 400,
    ladder: bool = True,
    levels: int = 16,
    polygon: int = 16,
    shape: str = "auto",
    cache: dict | None = None,
    value_levels: str = "auto",
) -> BoundCertificate:
    """Certified upper bounds on the closed-loop steps from ``e0`` into Ω.

    Bounds from the same proof, each from exactly re-checked quantities: the corrected
    Theorem 1 (:func:`corrected_bound`), the ladder bound (:func:`ladder_descent`, proof in
    its docstring and in ``notebooks/theorem1_proof_check.py``), where asked the value-shaped
    ladder, and the multi-step start block (F11, :mod:`segsets.multistep`) on the best of
    them. ``tau_certified`` is the smallest certified one.

    Parameters
    ----------
    system : LinearSystem
        The error dynamics with input set U and state set E.
    sets : DesiredSets
        From :func:`segsets.sets.desired_sets` (certified Ω, Φ, Θ_1, d_m).
    Q, R : array_like
        Weights of (7), shapes (n, n) and (m, m); the bound needs Q ≻ 0.
    N : int
        Horizon.
    e0 : array_like of shape (n,)
        Initial error.
    cost : {"set", "literal"}, keyword-only
        The reading of (7). Only "set" can be certified (the suite refutes the literal one).
    K : int, keyword-only
        Step limit of the ``min_steps`` search.
    ladder : bool, keyword-only
        Also compute the ladder bound (default True).
    levels, polygon, shape : keyword-only
        Ladder options (:func:`build_ladder`, :class:`_LadderGeometry`).
    cache : dict, keyword-only
        Shared between calls to reuse witness plans of robots with the same data.
    value_levels : {"auto", "always", "never"}, keyword-only
        When to build the value-shaped ladder (:func:`value_ladder`, 2-D only): ``"auto"``
        only where it can matter, i.e. when the ladder bound is not certified or exceeds
        :data:`VALUE_TRIGGER` times ``min_steps`` (τ_obs >= min_steps, so below that the
        ladder is already within that factor of the observed steps; the default);
        ``"always"``; ``"never"``. ``tau_bounds`` has a ``"value_ladder"`` entry exactly
        when it was built, and ``tau_certified`` is then the best of all three.

    Returns
    -------
    BoundCertificate
        ``certified`` only when every exact check passed and a theorem applies.
        A start outside Θ_N gives ``in_feasible_set=False`` and no bound (no exception).
    """
    x0 = as_vector("e0", e0, system.n)
    Qm = as_matrix("Q", Q, (system.n, system.n))
    Rm = as_matrix("R", R, (system.m, system.m))
    ctx = _Context.make(system, sets, Qm, Rm, int(N), cost, cache)
    try:
        ms = min_steps(system, sets.Omega, x0, K=K)
        steps: int | None = ms.steps
    except InfeasibleError:
        steps = None
    feasible = steps is not None and steps <= N
    empty = np.zeros((0, system.m))
    if not feasible:
        reasons = [
            f"e0 is outside Θ_N(Ω, U) for N = {N} (needs "
            f"{'more than ' + str(K) if steps is None else steps} steps)"
        ]
        return BoundCertificate(
            x0,
            int(N),
            cost,
            False,
            steps,
            None,
            None,
            sets.d_m.d_m,
            sets.d_m.d_m_sq_lower,
            None,
            None,
            None,
            False,
            empty,
            np.zeros((0, system.n)),
            empty,
            dict(ctx.checks),
            tuple(reasons),
            tau_bounds=_no_bounds(),
        )
    from segsets.mpc import FiniteTimeMPC

    mpc = FiniteTimeMPC(system, sets.Omega, sets.phi, Qm, Rm, int(N), cost=_cost_reading(cost))
    sol = mpc.solve(x0)
    V0 = float(sol.V) if sol.ok else None
    tau_paper = paper_bound(V0, sets.d_m.d_m) if V0 is not None else None
    checks = dict(ctx.checks)
    reasons = list(ctx.reasons)
    xf = tuple(Fraction(float(v)) for v in x0)
    V_up, why, U_w, Y_w, Vp_w = ctx.oracle.plan(xf) if ctx.oracle else (None, "", None, None, None)
    if V_up is None and sol.ok and ctx.oracle is not None and sol.Y is not None:
        # the tightened problem failed: try the untightened optimum itself
        Vp = sol.Vp if sol.Vp is not None else sol.U
        V_up, why2 = ctx.oracle.cost(xf, np.asarray(sol.U), np.asarray(sol.Y), np.asarray(Vp))
        if V_up is not None:
            U_w, Y_w, Vp_w = np.asarray(sol.U), np.asarray(sol.Y), np.asarray(Vp)
        else:
            why = why + "; untightened: " + why2
    checks["witness_plan_exact"] = V_up is not None
    if V_up is None and ctx.oracle is not None:
        reasons.append(f"witness plan at e0 not certified: {why}")
    as_choice("value_levels", value_levels, VALUE_LEVELS)
    bounds = _bounds(
        ctx,
        V_up,
        [x0],
        sets,
        levels=levels,
        polygon=polygon,
        shape=shape,
        ladder=ladder,
        value_levels=value_levels,
        min_steps=steps,
        exact_starts=[xf],
        plan_costs=_stage_costs(system, x0, U_w, Y_w, Vp_w, Qm, Rm),
    )
    for name, b in bounds.items():
        if b.get("reason"):
            reasons.append(f"{name}: {b['reason']}")
    certified = [b["tau"] for b in bounds.values() if b["certified"]]
    tau_c = min(certified) if certified else None
    if tau_c is not None and steps is not None and tau_c < steps:  # pragma: no cover - a bug
        reasons.append(f"certified τ {tau_c} < min_steps {steps}: refusing (a bug)")
        tau_c = None
    ok = tau_c is not None
    if not ok and not reasons:
        reasons.append("an exact check failed: " + ", ".join(k for k, v in checks.items() if not v))
    return BoundCertificate(
        x0,
        int(N),
        cost,
        True,
        steps,
        V0,
        V_up,
        sets.d_m.d_m,
        sets.d_m.d_m_sq_lower,
        ctx.q if ctx.q > 0 else None,
        tau_paper,
        tau_c,
        ok,
        U_w if U_w is not None else empty,
        Y_w if Y_w is not None else np.zeros((0, system.n)),
        Vp_w if Vp_w is not None else empty,
        checks,
        tuple(reasons),
        tau_bounds={
            k: {kk: v[kk] for kk in ("tau", "certified", "shape") if kk in v}
            for k, v in bounds.items()
        },
        ladder=bounds[LADDER].get("ladder"),
        ladders={k: v["ladder"] for k, v in bounds.items() if v.get("ladder") is not None},
        start_block=bounds.get(MULTISTEP, {}).get("block"),
    )


@dataclass(frozen=True, eq=False)
class RegionCertificate:
    """One certified τ for **every** start in a polytope of starts.

    Attributes
    ----------
    vertices : ndarray
        The region's vertices (floats of the exact points that were checked).
    V_upper : Fraction | None
        ``max`` over the vertices of exact witness-plan costs: since V* is convex on Θ_N
        and every vertex has an admissible plan (so the region lies in Θ_N), it bounds V*
        on the whole region.
    tau_certified : int | None
        The smaller certified bound; every start in the region reaches Ω within it.
    tau_bounds : dict
        Per method, as in :class:`BoundCertificate`.
    certified : bool
        True exactly when ``tau_certified`` is not None.
    reasons : tuple of str
        Why a bound is missing (a vertex without a witness plan, a failed check).
    note : str
        How the region was formed (e.g. clipped to Θ_N).
    ladder : Ladder or None
        The certified ladder of the ladder bound, for :func:`recheck_ladder`.
    ladders : dict[str, Ladder]
        Per ladder method (``"ladder"``, ``"value_ladder"``) the certified Ladder.
    start_block : StartBlock or None
        The start block of the ``"multistep"`` bound over the region (F11), or None.
    """

    vertices: FloatArray
    V_upper: Fraction | None
    tau_certified: int | None
    tau_bounds: dict
    certified: bool
    reasons: tuple[str, ...]
    note: str = ""
    ladder: Ladder | None = field(default=None, repr=False)
    ladders: dict = field(default_factory=dict, repr=False)
    start_block: StartBlock | None = field(default=None, repr=False)


def certify_region(
    system: LinearSystem,
    sets: DesiredSets,
    Q: ArrayLike,
    R: ArrayLike,
    N: int,
    starts: Polytope | ArrayLike,
    *,
    cost: str = "set",
    levels: int = 16,
    polygon: int = 16,
    shape: str = "auto",
    cache: dict | None = None,
    note: str = "",
    value_levels: str = "auto",
) -> RegionCertificate:
    """Certified τ valid for every start in ``conv(starts)`` (a Polytope, or its points).

    V* is convex on Θ_N, so its maximum over the region is at most the largest exact
    witness cost at the region's vertices; every bound then holds from every start with
    ``V* <= V_upper``. ``value_levels``: as in :func:`certify`, but ``"auto"`` builds no
    value ladder here (there is no single ``min_steps``); ``"always"`` does. A vertex without
    a certified witness plan (outside Θ_N, or a failed exact check) leaves the region
    uncertified.

    Parameters
    ----------
    system : LinearSystem
        The error dynamics with input set U and state set E.
    sets : DesiredSets
        From :func:`segsets.sets.desired_sets` (certified Ω, Φ, Θ_1, d_m).
    Q, R : array_like
        Weights of (7), shapes (n, n) and (m, m); the bound needs Q ≻ 0.
    N : int
        Horizon.
    starts : Polytope or array_like of shape (k, n)
        The region: a non-empty polytope in R^n, or points whose convex hull it is.
    cost : {"set", "literal"}, keyword-only
        The reading of (7); only "set" can be certified.
    levels, polygon, shape : keyword-only
        Ladder options, as in :func:`certify` (:func:`build_ladder`).
    cache : dict or None, keyword-only
        Shared between calls to reuse witness plans of robots with the same data; None
        (the default) shares nothing.
    note : str, keyword-only
        Stored as the certificate's ``note`` (how the region was formed).
    value_levels : {"auto", "always", "never"}, keyword-only
        When to build the value-shaped ladder; ``"auto"`` (the default) builds none here.

    Returns
    -------
    RegionCertificate
        ``certified`` only when every vertex has a checked witness plan and a bound applies.
    """
    Qm = as_matrix("Q", Q, (system.n, system.n))
    Rm = as_matrix("R", R, (system.m, system.m))
    if isinstance(starts, Polytope):
        if starts.dim != system.n:
            raise DimensionError(f"starts: expected a polytope in R^{system.n}, got R^{starts.dim}")
        if starts.is_empty:
            raise DimensionError("starts: expected a non-empty region, got an empty one")
        try:
            pts = [tuple(v) for v in exact.exact_vertices(starts.A, starts.b, starts.vertices)]
        except exact.ExactCheckError as exc:
            raise DimensionError(f"starts: no exact vertices ({exc})") from None
    else:
        arr = as_matrix("starts", starts, (None, system.n))
        if arr.shape[0] == 0:
            raise DimensionError("starts: expected at least one point, got none")
        pts = [tuple(Fraction(float(v)) for v in row) for row in arr]
    ctx = _Context.make(system, sets, Qm, Rm, int(N), cost, cache)
    reasons = list(ctx.reasons)
    V_up: Fraction | None = None
    if ctx.oracle is not None:
        worst = Fraction(0)
        for x in pts:
            v, why = ctx.oracle.upper(x)
            if v is None:
                reasons.append(f"region vertex {[float(c) for c in x]}: {why}")
                break
            worst = max(worst, v)
        else:  # every vertex has an exact upper bound
            V_up = worst
    floats = [np.array([float(c) for c in x]) for x in pts]
    as_choice("value_levels", value_levels, VALUE_LEVELS)
    bounds = _bounds(
        ctx,
        V_up,
        floats,
        sets,
        levels=levels,
        polygon=polygon,
        shape=shape,
        value_levels=value_levels,
        exact_starts=pts,
    )
    for name, b in bounds.items():
        if b.get("reason"):
            reasons.append(f"{name}: {b['reason']}")
    certified = [b["tau"] for b in bounds.values() if b["certified"]]
    tau = min(certified) if certified else None
    return RegionCertificate(
        np.array(floats),
        V_up,
        tau,
        {
            k: {kk: v[kk] for kk in ("tau", "certified", "shape") if kk in v}
            for k, v in bounds.items()
        },
        tau is not None,
        tuple(reasons),
        note,
        bounds[LADDER].get("ladder"),
        {k: v["ladder"] for k, v in bounds.items() if v.get("ladder") is not None},
        bounds.get(MULTISTEP, {}).get("block"),
    )


def box_region(
    system: LinearSystem, sets: DesiredSets, N: int, center: ArrayLike, radius: float
) -> tuple[Polytope, str]:
    """The starts within ∞-distance ``radius`` of ``center``, intersected with Θ_N(Ω, U).

    Θ_N is taken for the slightly tightened constraints the witness plans use
    (:class:`_WitnessOracle`), so the region returned may be smaller than the exact
    intersection by that margin (about 1e-6 of E's size per step); the note says whether
    it was clipped.

    Parameters
    ----------
    system : LinearSystem
        The error dynamics with input set U and state set E.
    sets : DesiredSets
        The desired sets (their Ω is the target of Θ_N).
    N : int
        Horizon: the region is clipped to the N-step controllable set Θ_N.
    center : array_like of shape (n,)
        The box's centre (an error).
    radius : float
        The box's half-width in every coordinate (∞-norm radius, units of the error), > 0.

    Returns
    -------
    region : Polytope
        The box, or its intersection with the tightened Θ_N.
    note : str
        How it was formed (for :func:`certify_region`'s ``note``).
    """
    c = as_vector("center", center, system.n)
    if not (isinstance(radius, int | float) and math.isfinite(radius) and radius > 0):
        raise DimensionError(f"radius: expected a finite number > 0, got {radius!r}")
    box = Polytope.cube(system.n, float(radius), center=c)
    TNs, delta = _tight_theta_N(system, sets, N)
    if bool(np.all(TNs.contains(box.vertices, tol=0.0))):
        return box, f"box of ∞-radius {radius:g} (inside Θ_{N})"
    reg = box & TNs
    if reg.is_empty:
        raise InfeasibleError(
            f"region: the box of ∞-radius {radius:g} around {c.tolist()} does not meet Θ_{N}"
        )
    return reg, (
        f"box of ∞-radius {radius:g} clipped to Θ_{N} (of the witness plans' "
        f"constraints, tightened by {delta:.1e})"
    )


def _tight_theta_N(system: LinearSystem, sets: DesiredSets, N: int) -> tuple[Polytope, float]:
    """Θ_N of the slightly tightened constraints the witness plans use, pulled in a little."""
    from segsets.sets import controllable_set

    scale = max(1.0, float(np.abs(system.E.b).max()))
    delta = WITNESS_TIGHTEN * scale  # as in _WitnessOracle
    sys_t = LinearSystem(system.A, system.B, _shrunk(system.U, delta), _shrunk(system.E, delta))
    TN = controllable_set(sys_t, _shrunk(sets.Omega, delta), int(N))
    return _shrunk(TN, WITNESS_TIGHTEN * max(1.0, float(np.abs(TN.b).max()))), delta


@dataclass(frozen=True, eq=False)
class RelocationCertificate:
    """One τ for every relocation a perturbation SPEC allows (:func:`certify_relocations`).

    ``tau_certified``: the error is in Ω at every step ``k >= tau_certified``, for every
    relocation sequence allowed, under :data:`RELOCATION_ASSUMPTIONS`. ``region`` is the
    polytope that holds the error right after the last relocation (step ``last_step``),
    and ``region_cert`` its region certificate (τ counted from ``last_step``).

    Attributes
    ----------
    last_step : int
        The step of the last relocation, k_L.
    region : Polytope or None
        The propagated polytope holding the error right after step ``last_step``; None when
        the propagation failed (see ``reasons``).
    region_cert : RegionCertificate or None
        The region certificate of ``region`` (its τ counts from ``last_step``).
    tau_certified : int or None
        ``last_step`` plus the region's certified τ: the error is in Ω from this step on.
    certified : bool
        True exactly when ``tau_certified`` is not None.
    reasons : tuple of str
        Why ``certified`` is False, if it is.
    """

    last_step: int
    region: Polytope | None
    region_cert: RegionCertificate | None
    tau_certified: int | None
    certified: bool
    reasons: tuple[str, ...]


# PROPAGATION_PAD (segsets.tolerance, imported above and importable from here): the relative
# outward padding of each reachable set of certify_relocations.

#: What :func:`certify_relocations` assumes, stated once (also printed by the CLI).
RELOCATION_ASSUMPTIONS = (
    "nominal error dynamics e[k+1] = A e[k] + B u[k] between relocations (no collision "
    "constraints, no measurement noise), the MPC solved exactly (set reading of (7)); at "
    "each listed step k the error jumps once, before that step's solve, by a vector of the "
    "given jump set (for the paper's relocations x <- x + p: −p for the robot itself, +p_L "
    "for a follower whose leader is relocated, so a box of ∞-radius size, or 2·size when "
    "both move); Remark 3 holds after each jump with the witness plans' margin (the error is "
    "in Θ_N of the constraints tightened by 1e-6 of E's size, about 6e-5 in the paper), "
    "which the closed loop needs to stay feasible; the bound is on the first step from "
    "which the error stays in Ω (the metrics' k_omega). The reachable sets are propagated "
    "in floating point, each padded outwards by 1e-9 of its scale: a rounding safeguard, "
    "not an exact enclosure (the region certificate applied at the end is exact for the "
    "polytope it is given)"
)


def certify_relocations(
    system: LinearSystem,
    sets: DesiredSets,
    Q: ArrayLike,
    R: ArrayLike,
    N: int,
    e0: ArrayLike,
    jumps: dict[int, Polytope],
    *,
    cost: str = "set",
    cache: dict | None = None,
    levels: int = 16,
    polygon: int = 16,
    shape: str = "auto",
) -> RelocationCertificate:
    """A τ valid for every relocation in ``jumps`` (step → jump set), see
    :data:`RELOCATION_ASSUMPTIONS`.

    The reachable errors are propagated by polytopes: ``X_0 = {e0}``; at a relocation step,
    ``X ← (X ⊕ D) ∩ Θ_N`` (Remark 3); between steps ``X ← (A X ⊕ B U) ∩ E ∩ Θ_N`` (any
    admissible input, so the MPC's own inputs are covered). For A = I each step is also cut
    by a polytope containing ``{V* <= ṽ_j}`` (:class:`_ValueCut`), where ``ṽ_j`` is the
    ladder's worst-case descent j steps after the last relocation, started from the exact
    witness bound of V* over the vertices of X right after it (V* convex; F8 holds from any
    start with V* below that bound, and between relocations the loop is nominal). After the
    last relocation, at step ``k_L``, the error lies in ``X_{k_L}``; its region certificate
    τ_R (V* convex: witness plans at the vertices of ``X_{k_L}``) gives ``e[k] ∈ Ω`` for every
    ``k >= k_L + τ_R`` (once in Ω the optimal plan costs 0 and keeps the error there).

    Parameters
    ----------
    system : LinearSystem
        The error dynamics with input set U and state set E.
    sets : DesiredSets
        From :func:`segsets.sets.desired_sets` (certified Ω, Φ, Θ_1, d_m).
    Q, R : array_like
        Weights of (7), shapes (n, n) and (m, m); the bound needs Q ≻ 0.
    N : int
        Horizon.
    e0 : array_like of shape (n,)
        The initial error.
    jumps : dict of int to Polytope
        Per relocation step k >= 0 the set (in R^n) of error jumps applied before that
        step's solve; at least one.
    cost : {"set", "literal"}, keyword-only
        The reading of (7); only "set" can be certified.
    cache : dict or None, keyword-only
        Shared between calls to reuse witness plans; None (the default) shares nothing.
    levels, polygon, shape : keyword-only
        Ladder options, as in :func:`certify` (:func:`build_ladder`).

    Returns
    -------
    RelocationCertificate
        The bound, the final region and its certificate.
    """
    from segsets.polytope import image

    x0 = as_vector("e0", e0, system.n)
    if not jumps:
        raise DimensionError("jumps: expected at least one relocation step")
    for k, D in jumps.items():
        if isinstance(k, bool) or int(k) != k or k < 0:
            raise DimensionError(f"jumps: expected steps >= 0, got {k!r}")
        if not isinstance(D, Polytope) or D.dim != system.n:
            raise DimensionError(f"jumps[{k}]: expected a polytope in R^{system.n}")
    TN, _ = _tight_theta_N(system, sets, N)
    k_last = max(int(k) for k in jumps)
    BU = image(system.B, system.U)
    eps = START_BOX * max(1.0, float(np.abs(x0).max()))
    X = Polytope.cube(system.n, eps, center=x0)  # {e0}, as a (tiny) full-dimensional box
    reasons: list[str] = []
    Qm = as_matrix("Q", Q, (system.n, system.n))
    Rm = as_matrix("R", R, (system.m, system.m))
    ctx = _Context.make(system, sets, Qm, Rm, int(N), cost, cache)
    cut = (
        _ValueCut(system, sets, Qm, int(N)) if np.array_equal(system.A, np.eye(system.n)) else None
    )
    vt: list[Fraction] = []
    k_epoch = 0
    from segsets.sets import controllable_set

    TN_full = controllable_set(system, sets.Omega, int(N))  # the closed loop stays in Θ_N

    def pad(P: Polytope) -> Polytope:  # float rounding of the set operations: pad outwards
        return Polytope._trusted(
            P.A, P.b + PROPAGATION_PAD * max(1.0, float(np.abs(P.b).max())), normalised=True
        )

    for k in range(k_last + 1):
        if k in jumps:
            X = pad(X + jumps[k]) & TN  # Remark 3 (with the witnesses' margin, see above)
        if X.is_empty:
            reasons.append(f"no error can be in Θ_N after the relocation at step {k}")
            return RelocationCertificate(k_last, None, None, None, False, tuple(reasons))
        if (k == 0 or k in jumps) and k < k_last and cut is not None:
            # a new epoch: V* <= ṽ_j, j steps after it, for every start in X (ladder descent)
            vt, k_epoch = _epoch_descent(ctx, sets, X, min(levels, 8), polygon, shape), k
        if k < k_last:
            X = pad((image(system.A, X) + BU) & system.E & TN_full)
            j = k + 1 - k_epoch
            if cut is not None and vt:
                X = X & cut.polytope(vt[j] if j < len(vt) else Fraction(0))
            X = X.minimal()
            if X.is_empty:
                reasons.append(f"the reachable set became empty at step {k + 1} (rounding)")
                return RelocationCertificate(k_last, None, None, None, False, tuple(reasons))
    rc = certify_region(
        system,
        sets,
        Q,
        R,
        N,
        X,
        cost=cost,
        levels=levels,
        polygon=polygon,
        shape=shape,
        cache=cache,
        note=f"reachable errors after the relocation at step {k_last}",
    )
    reasons.extend(rc.reasons)
    tau = None if rc.tau_certified is None else k_last + rc.tau_certified
    return RelocationCertificate(k_last, X, rc, tau, tau is not None, tuple(reasons))


class _ValueCut:
    r"""Polytopes containing the sublevel sets ``{x : V*(x) <= v}`` (A = I only).

    For a direction a, every plan from x has ``a·e_j >= a·x − j h_{BU}(−a)``, so
    ``dist_Q(e_j, Ω) >= (a·x − j h_{BU}(−a) − h_Ω(a))_+ / ‖a‖_{Q⁻¹}`` and
    ``V*(x) >= φ_a(a·x) = Σ_{j=1}^N (a·x − j h_{BU}(−a) − h_Ω(a))_+² / (aᵀQ⁻¹a)``, a
    nondecreasing function. Hence ``V*(x) <= v`` implies ``a·x <= t_a`` for any ``t_a`` with
    ``φ_a(t_a) >= v`` (v > 0), or ``t_a = h_Ω(a) + h_{BU}(−a)`` (v = 0). Every quantity is
    exact; ``t_a`` is rounded up to a float.
    """

    def __init__(self, system: LinearSystem, sets: DesiredSets, Q: FloatArray, N: int) -> None:
        n = system.n
        Qs = 0.5 * (Q + Q.T)
        ang = 2 * np.pi * np.arange(16) / 16
        dirs = [np.eye(n)[i] * sg for i in range(n) for sg in (1.0, -1.0)]
        if n == 2:
            dirs += [np.array([np.cos(a), np.sin(a)]) for a in ang]
        self.rows = np.array(dirs)
        Qf = _frac_matrix(Qs)
        VO = _exact_pts(sets.Omega.minimal())
        VU = _exact_pts(system.U)
        Bf = _frac_matrix(system.B)
        BU = [
            tuple(sum((Bf[i][j] * u[j] for j in range(system.m)), Fraction(0)) for i in range(n))
            for u in VU
        ]
        self.N = N
        self.data = []
        for a in _exact_matrix(self.rows, name="rows"):
            hO = max(sum((ai * vi for ai, vi in zip(a, v)), Fraction(0)) for v in VO)
            hB = max(-sum((ai * bi for ai, bi in zip(a, b)), Fraction(0)) for b in BU)
            self.data.append((hO, hB, _inv_form(Qf, list(a))))

    def _phi(self, t: Fraction, hO: Fraction, hB: Fraction, na: Fraction) -> Fraction:
        tot = Fraction(0)
        for j in range(1, self.N + 1):
            z = t - j * hB - hO
            if z > 0:
                tot += z * z
        return tot / na

    def polytope(self, v: Fraction) -> Polytope:
        b = []
        for hO, hB, na in self.data:
            if v <= 0:
                t = hO + hB
            else:
                lo, hi = float(hO + hB), float(hO + hB) + math.sqrt(float(v * na)) + 1.0
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    if float(self._phi(Fraction(mid), hO, hB, na)) >= float(v):
                        hi = mid
                    else:
                        lo = mid
                t = _ceil_frac(hi)
                while self._phi(t, hO, hB, na) < v:
                    t = t + (abs(t) + 1) / 1024
            b.append(np.nextafter(np.nextafter(float(t), np.inf), np.inf))
        return Polytope.from_halfspaces(self.rows, np.array(b))


def _epoch_descent(
    ctx: _Context, sets: DesiredSets, X: Polytope, levels: int, polygon: int, shape: str
) -> list[Fraction]:
    """Upper bounds ṽ_0, ṽ_1, … of V* along the closed loop from any start in X (or [])."""
    try:
        pts = [tuple(v) for v in exact.exact_vertices(X.A, X.b, X.vertices)]
    except exact.ExactCheckError:
        return []
    V_up = Fraction(0)
    for x in pts:
        v, _ = ctx.oracle.upper(x) if ctx.oracle is not None else (None, "")
        if v is None:
            return []
        V_up = max(V_up, v)
    floats = [np.array([float(c) for c in x]) for x in pts]
    b = _bounds(
        ctx, V_up, floats, sets, levels=levels, polygon=polygon, shape=shape, multistep=False
    )
    lad = b[LADDER].get("ladder")
    if not b[LADDER]["certified"] or lad is None:
        return []
    return descent_values(V_up, lad)


def _no_bounds() -> dict:
    # VALUE_LADDER appears in tau_bounds only where it was built (see certify's value_levels)
    return {name: {"tau": None, "certified": False} for name in (THEOREM1, LADDER)}


@dataclass
class _Context:
    """What the certificates of one robot's data share: checks, λ_min(Q), the witness oracle."""

    system: LinearSystem
    sets: DesiredSets
    Q: FloatArray
    R: FloatArray
    N: int
    cost: str
    q: Fraction
    checks: dict
    reasons: list
    oracle: _WitnessOracle | None
    geom: dict
    opts: dict

    @classmethod
    def make(
        cls,
        system: LinearSystem,
        sets: DesiredSets,
        Q: FloatArray,
        R: FloatArray,
        N: int,
        cost: str,
        cache: dict | None,
        **opts,
    ) -> _Context:
        _cost_reading(cost)  # a misspelt reading is an error, not an uncertified "literal" one
        key = (
            system.A.tobytes(),
            system.B.tobytes(),
            system.U.A.tobytes(),
            system.U.b.tobytes(),
            system.E.A.tobytes(),
            system.E.b.tobytes(),
            sets.Omega.A.tobytes(),
            sets.Omega.b.tobytes(),
            sets.phi.A.tobytes(),
            sets.phi.b.tobytes(),
            Q.tobytes(),
            R.tobytes(),
            N,
            cost,
        )
        if cache is not None and key in cache:
            return cache[key]
        checks = {
            "omega_lambda_cis": bool(sets.omega.certified),
            "theta1_phi": bool(sets.theta1_certified),
            "d_m": bool(sets.d_m.certified),
        }
        reasons = []
        Qs = 0.5 * (Q + Q.T)  # xᵀQx only sees the symmetric part
        q = exact.lambda_min_lower_bound(Qs)
        checks["Q_positive_definite"] = q > 0
        if q <= 0:
            reasons.append("Q is not positive definite: the corrected theorem needs λ_min(Q) > 0")
        if cost != "set":
            reasons.append(
                "the literal reading of (7) is refuted by the verification suite: "
                "no certified bound"
            )
        oracle = None
        if cost == "set":
            try:
                oracle = _WitnessOracle(system, sets.Omega, sets.phi, Q, R, N)
            except Exception as exc:
                reasons.append(f"tightened witness problem failed: {exc}")
        ctx = cls(system, sets, Q, R, N, cost, q, checks, reasons, oracle, {}, opts)
        if cache is not None:
            cache[key] = ctx
        return ctx

    def geometry(self, shape: str, polygon: int, layer: int = 0) -> _LadderGeometry:
        k = (shape, polygon, layer)
        if k not in self.geom:
            clip = P = None
            if shape == "q_clip":
                TN, _ = _tight_theta_N(self.system, self.sets, self.N)
                clip = _exact_pts(TN)
                if layer > 0:  # P shaped like Θ_layer (the minimum-time level sets)
                    from segsets.sets import controllable_set

                    K = controllable_set(self.system, self.sets.Omega, layer)
                    c = self.sets.Omega.vertices.mean(axis=0)
                    P = K.translate(-c)
            self.geom[k] = _LadderGeometry(
                self.sets, 0.5 * (self.Q + self.Q.T), shape=shape, polygon=polygon, clip=clip, P=P
            )
        return self.geom[k]


def _round_up_3(x: float) -> float:
    """``x`` rounded up to 3 significant digits (so that symmetric starts share a ladder)."""
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - 2
    return math.ceil(x / 10.0**e * (1 + ROUNDING_TOL)) * 10.0**e


def _bounds(
    ctx: _Context,
    V_up: Fraction | None,
    starts: list,
    sets: DesiredSets,
    *,
    levels: int = 16,
    polygon: int = 16,
    shape: str = "auto",
    ladder: bool = True,
    value_levels: str = "auto",
    min_steps: int | None = None,
    exact_starts: list | None = None,
    multistep: bool = True,
    plan_costs: list | None = None,
) -> dict:
    """All bounds for every start with ``V* <= V_up`` (starts: to size the ladder).

    ``exact_starts``: the exact points whose convex hull holds every start (the start block
    of :mod:`segsets.multistep` minimises over it); without them, or with
    ``multistep=False``, no start block is built. ``plan_costs``: a float plan's stage costs
    from the single start, to order and prune the block lengths solved
    (:func:`segsets.multistep.start_block`).

    ``value_levels`` as in :func:`certify`; ``"auto"`` without ``min_steps`` (regions,
    relocations) builds no value ladder.
    """
    out: dict = {
        THEOREM1: {"tau": None, "certified": False},
        LADDER: {"tau": None, "certified": False},
    }
    base_ok = ctx.cost == "set" and ctx.q > 0 and all(ctx.checks.values())
    if not base_ok or V_up is None:
        return out
    dsq = sets.d_m.d_m_sq_lower
    if dsq is not None:
        out[THEOREM1] = {"tau": corrected_bound(V_up, dsq, ctx.q), "certified": True}
    if not ladder:  # not asked for: no reason to report
        return out
    oracle = ctx.oracle
    assert oracle is not None  # V_up is not None only when the oracle bounded V*
    n = ctx.system.n
    shapes = AUTO_SHAPES.get(n, AUTO_SHAPES[None]) if shape == "auto" else (shape,)
    best, why = None, []
    for sh in shapes:
        try:
            geom = ctx.geometry(sh, polygon)
        except (InfeasibleError, DimensionError, exact.ExactCheckError) as exc:
            why.append(f"{sh}: no ladder geometry ({exc})")
            continue
        r_top = _round_up_3(max(geom.gauge(x) for x in starts))
        lad = build_ladder(oracle, geom, r_top=r_top, v_top=V_up, levels=levels)
        tau = ladder_descent(V_up, lad)
        if tau is None:
            why.append(f"{sh}: worst-case descent exceeded {LADDER_MAX_STEPS} steps")
        elif best is None or tau < best[0]:
            best = (tau, lad)
    if best is None:
        out[LADDER]["reason"] = "; ".join(why)
    else:
        out[LADDER] = {"tau": best[0], "certified": True, "ladder": best[1], "shape": best[1].shape}
    lt = out[LADDER]["tau"]
    want = value_levels == "always" or (
        value_levels == "auto"
        and min_steps is not None
        and n in VALUE_DIMS
        and (lt is None or lt > VALUE_TRIGGER * max(min_steps, 1))
    )
    if want:
        out[VALUE_LADDER] = _value_bound(ctx, V_up, starts, sets, levels=levels)
    if multistep and exact_starts and V_up > 0:  # V_up = 0: the ladder's τ <= 1 is final
        out[MULTISTEP] = _multistep_bound(ctx, V_up, exact_starts, out, plan_costs)
    return out


def _stage_costs(
    system: LinearSystem,
    x0: FloatArray,
    U: FloatArray | None,
    Y: FloatArray | None,
    Vp: FloatArray | None,
    Q: FloatArray,
    R: FloatArray,
) -> list[float] | None:
    """Float stage costs of the witness plan from ``x0`` (None without one): a hint only."""
    if U is None or Y is None or Vp is None or len(U) == 0:
        return None
    e, out = np.asarray(x0, float), []
    for u, y, v in zip(np.asarray(U), np.asarray(Y), np.asarray(Vp)):
        e = system.A @ e + system.B @ u
        out.append(float((e - y) @ Q @ (e - y) + (u - v) @ R @ (u - v)))
    return out


def _multistep_bound(
    ctx: _Context, V_up: Fraction, starts: list, out: dict, plan_costs: list | None = None
) -> dict:
    """The start-block bound (F11, :mod:`segsets.multistep`) as a ``tau_bounds`` entry."""
    from segsets.multistep import start_block

    ladders = {k: v["ladder"] for k, v in out.items() if v.get("certified") and v.get("ladder")}
    if not ladders:
        return {"tau": None, "certified": False, "reason": "no certified ladder to descend on"}
    blk = start_block(
        ctx.system,
        ctx.sets,
        ctx.Q,
        ctx.R,
        ctx.N,
        starts=starts,
        V_upper=V_up,
        ladders=ladders,
        plan_costs=plan_costs,
    )
    if blk is None:
        return {"tau": None, "certified": False, "reason": "no block length gave a bound"}
    return {"tau": blk.tau, "certified": True, "block": blk, "shape": blk.ladder}


def _value_bound(
    ctx: _Context, V_up: Fraction, starts: list, sets: DesiredSets, *, levels: int
) -> dict:
    """The value-shaped ladder bound (:func:`value_ladder`) as a ``tau_bounds`` entry."""
    try:
        lad = value_ladder(ctx, sets, V_up, starts, levels=levels)
    except (InfeasibleError, DimensionError, exact.ExactCheckError) as exc:
        return {"tau": None, "certified": False, "reason": f"no value ladder ({exc})"}
    if lad is None:
        return {"tau": None, "certified": False, "reason": "no value ladder level certified"}
    tau = ladder_descent(V_up, lad)
    if tau is None:
        return {
            "tau": None,
            "certified": False,
            "reason": f"value ladder: worst-case descent exceeded {LADDER_MAX_STEPS} steps",
        }
    return {"tau": tau, "certified": True, "ladder": lad, "shape": lad.shape}


# =========================================================== the ladder bound (issue #12)


#: Name of the corrected Theorem 1 in ``tau_bounds``.
THEOREM1 = "theorem1_corrected"
#: Name of the ladder (worst-case descent) bound in ``tau_bounds``.
LADDER = "ladder"
#: Name of the value-shaped ladder bound (levels shaped like V*'s sublevel sets).
VALUE_LADDER = "value_ladder"
# MULTISTEP (imported above from segsets.multistep): the start-block bound's name (F11).
#: Ladder shapes: ``T ⊕ rP`` with P a polygon circumscribing ``zᵀQz <= 1`` (2-D), the same
#: clipped to (an inner approximation of) Θ_N with exact per-edge margins (2-D), the
#: scaled ``c + rP`` with that polygon (2-D) or with the parallelotope ``|Q^{1/2} z|∞ <= 1``
#: (any n), and the scaled ``c + (1 + r)(T − c)`` (any n).
SHAPES = ("q_polygon", "q_clip", "q_scaled", "q_box", "theta1")
#: Shapes tried by ``shape="auto"`` (the best certified bound is kept), by dimension. The
#: scaled shapes are valid but lose the additive δ (benchmarks/certify.py: 2–10× looser).
AUTO_SHAPES = {2: ("q_clip",), None: ("theta1",)}
#: Iterations after which the worst-case descent gives up (the bound is then not computed).
LADDER_MAX_STEPS: int = 200_000


def _frac_matrix(M: ArrayLike) -> list[list[Fraction]]:
    return [[Fraction(float(v)) for v in row] for row in np.asarray(M, dtype=float)]


def _exact_vector(x: ArrayLike, *, name: str = "x") -> list[Fraction]:
    """A float vector as exact Fractions (:func:`segsets.exact.to_fractions`, 1-D case)."""
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise DimensionError(f"{name}: expected a vector, got shape {arr.shape}")
    out = exact.to_fractions(arr, name=name)
    assert isinstance(out, list)  # to_fractions maps a 1-D array to a list
    return out


def _exact_matrix(M: ArrayLike, *, name: str = "M") -> list[list[Fraction]]:
    """A float matrix as exact Fractions (:func:`segsets.exact.to_fractions`, 2-D case)."""
    arr = np.asarray(M)
    if arr.ndim != 2:
        raise DimensionError(f"{name}: expected a matrix, got shape {arr.shape}")
    out = exact.to_fractions(arr, name=name)
    assert isinstance(out, list)  # to_fractions maps a 2-D array to a list of lists
    return [list(r) for r in out]


def _solve_exact(M: list[list[Fraction]], rhs: list[Fraction]) -> list[Fraction]:
    """Solve ``M x = rhs`` exactly (Gauss–Jordan with pivoting on non-zeros)."""
    n = len(M)
    a = [[*M[i], rhs[i]] for i in range(n)]
    for c in range(n):
        p = next((r for r in range(c, n) if a[r][c] != 0), None)
        if p is None:
            raise DimensionError("Q: expected a nonsingular matrix")
        a[c], a[p] = a[p], a[c]
        piv = a[c][c]
        a[c] = [v / piv for v in a[c]]
        for r in range(n):
            if r != c and a[r][c] != 0:
                f = a[r][c]
                a[r] = [x - f * y for x, y in zip(a[r], a[c])]
    return [a[i][n] for i in range(n)]


def _inv_form(Qf: list[list[Fraction]], g: list[Fraction]) -> Fraction:
    """Exactly ``gᵀ Q⁻¹ g``."""
    y = _solve_exact(Qf, g)
    return sum((gi * yi for gi, yi in zip(g, y)), Fraction(0))


def _qform(x: list[Fraction], M: list[list[Fraction]]) -> Fraction:
    n = len(x)
    return sum((x[i] * M[i][j] * x[j] for i in range(n) for j in range(n) if M[i][j]), Fraction(0))


def _hull2d(points: list[tuple[Fraction, ...]]) -> list[tuple[Fraction, ...]]:
    """Exact extreme points of a finite planar point set (monotone chain, collinear dropped)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _clip_polygon(V: list, C: list) -> list:
    """Exact intersection of two convex polygons (vertex lists; C counter-clockwise)."""
    poly = _hull2d(V)
    for j in range(len(C)):
        p, q = C[j], C[(j + 1) % len(C)]

        def side(x, p=p, q=q):  # >= 0 inside (left of the directed edge p → q)
            return (q[0] - p[0]) * (x[1] - p[1]) - (q[1] - p[1]) * (x[0] - p[0])

        out = []
        for k in range(len(poly)):
            a, b = poly[k], poly[(k + 1) % len(poly)]
            sa, sb = side(a), side(b)
            if sa >= 0:
                out.append(a)
            if (sa > 0 > sb) or (sa < 0 < sb):
                t = sa / (sa - sb)
                out.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
        poly = out
        if not poly:
            return []
    return poly


def _sqrt_lower(x: Fraction, bits: int = 40) -> Fraction:
    """A rational ``s >= 0`` with ``s² <= x`` (within 2**-bits of √x)."""
    if x <= 0:
        return Fraction(0)
    scale = 1 << (2 * bits)
    return Fraction(math.isqrt(x.numerator * scale // x.denominator), 1 << bits)


def _ceil_frac(x: float, bits: int = 40) -> Fraction:
    """A short rational ``>= x`` (for a float ``x``)."""
    return Fraction(math.ceil(x * (1 << bits)) + 1, 1 << bits)


class _WitnessOracle:
    """Exact upper bounds on V*(x) (set reading of (7)) at exact rational points ``x``.

    For each point: a tightened MPC (constraints shrunk by a small δ so that the exact
    rollout keeps them) is solved at ``float(x)``; its inputs ``U`` and its own projection
    points ``Y`` ∈ Ω, ``Vp`` ∈ Φ — the Q- and R-weighted projections, optimal for the QP —
    are re-checked in exact arithmetic from the *exact* ``x``: ``U`` in U, the states
    e[0..N−1] in E, e[N] in Ω, every ``y_j`` in Ω and ``v_j`` in Φ. The exact cost (7) of
    that plan with those points is then ``>= V*(x)``, because the set-reading cost of a
    feasible plan is at most the cost with any points of Ω and Φ. A point where the solve or
    any check fails gets ``None`` (no bound), never a guess.
    """

    def __init__(
        self,
        system: LinearSystem,
        Omega: Polytope,
        Phi: Polytope,
        Q: FloatArray,
        R: FloatArray,
        N: int,
    ) -> None:
        from segsets.mpc import FiniteTimeMPC

        self.checker = PlanChecker(system, Omega, Phi, Q, R)
        self.system, self.Omega, self.Phi, self.N = system, Omega, Phi, int(N)
        scale = max(1.0, float(np.abs(system.E.b).max()))
        delta = WITNESS_TIGHTEN * scale
        sys_t = LinearSystem(system.A, system.B, _shrunk(system.U, delta), _shrunk(system.E, delta))
        self.mpc = FiniteTimeMPC(
            sys_t, _shrunk(Omega, delta), _shrunk(Phi, delta), Q, R, int(N), cost="set"
        )
        self.calls = 0
        self.memo: dict[tuple, tuple] = {}

    def cost(
        self, x: tuple[Fraction, ...], U: FloatArray, Y: FloatArray, Vp: FloatArray
    ) -> tuple[Fraction | None, str]:
        return self.checker.cost(x, U, Y, Vp)

    def upper(self, x: tuple[Fraction, ...]) -> tuple[Fraction | None, str]:
        """``(V_up, "")`` with ``V_up >= V*(x)`` exactly, or ``(None, why)``."""
        key = tuple(x)
        if key not in self.memo:
            self.calls += 1
            self.memo[key] = self.plan(x)
        w = self.memo[key]
        return w[0], w[1]

    def plan(self, x: tuple[Fraction, ...]) -> tuple:
        """``(V_up | None, why, U, Y, Vp)``: the witness plan at ``x`` and its exact cost."""
        xf = np.array([float(v) for v in x])
        sol = self.mpc.solve(xf)
        if not sol.ok or sol.Y is None:
            return None, f"no witness plan at {xf.tolist()} ({sol.status})", None, None, None
        U, Y = np.asarray(sol.U, float), np.asarray(sol.Y, float)
        Vp = np.asarray(sol.Vp, float) if sol.Vp is not None else U.copy()
        v, why = self.cost(x, U, Y, Vp)
        return v, why, U, Y, Vp


class PlanChecker:
    """Exact, solver-free check of a witness plan and its cost (7) (set reading).

    From the exact start ``x``: ``U`` in U, the states e[0..N−1] in E, e[N] in Ω, every
    ``y_j`` in Ω and ``v_j`` in Φ; then the exact cost with those points, which bounds
    V*(x) from above.

    Parameters
    ----------
    system : LinearSystem
        The error dynamics with input set U and state set E.
    Omega : Polytope
        The target set Ω (final state and the ``y_j``).
    Phi : Polytope
        The input set Φ of (7) (the ``v_j``).
    Q, R : ndarray
        Weights of (7), shapes (n, n) and (m, m), read exactly as their floats.
    """

    def __init__(
        self, system: LinearSystem, Omega: Polytope, Phi: Polytope, Q: FloatArray, R: FloatArray
    ) -> None:
        self.system = system
        self.Am, self.Bm = exact._system(system.A, system.B)
        self.HU = exact._hrep(system.U.A, system.U.b)
        self.HE = exact._hrep(system.E.A, system.E.b)
        self.HO = exact._hrep(Omega.A, Omega.b)
        self.HP = exact._hrep(Phi.A, Phi.b)
        self.Qm = exact._matrix(np.asarray(Q, float), "Q")
        self.Rm = exact._matrix(np.asarray(R, float), "R")

    def cost(
        self, x: tuple[Fraction, ...], U: FloatArray, Y: FloatArray, Vp: FloatArray
    ) -> tuple[Fraction | None, str]:
        """Exact cost (7) of the plan ``U`` from ``x`` with points ``Y``, ``Vp``, if admissible.

        Parameters
        ----------
        x : tuple of Fraction
            The exact start (length n).
        U : ndarray of shape (N, m)
            The plan's inputs.
        Y : ndarray of shape (N, n)
            Witness points in Ω paired with the states e[1..N].
        Vp : ndarray of shape (N, m)
            Witness points in Φ paired with the inputs.

        Returns
        -------
        cost : Fraction or None
            The exact cost, an upper bound on V*(x); None when a check fails.
        why : str
            Which check failed and where (empty when admissible).
        """
        us, ys, vs = _float_points(U), _float_points(Y), _float_points(Vp)
        states = exact._rollout(self.Am, self.Bm, exact._pt(x), us)
        for H, pts, what in (
            (self.HU, us, "inputs in U"),
            (self.HE, states[:-1], "states in E"),
            (self.HO, states[-1:], "final state in Ω"),
            (self.HO, ys, "witness points in Ω"),
            (self.HP, vs, "witness inputs in Φ"),
        ):
            if not _all_in(H, pts):
                c = exact._points_check(H, pts, what, "point")
                return None, f"{what}: {c.detail}"
        # A state already in Ω is its own nearest point (term 0), an input in Φ likewise:
        # any points of Ω and Φ give an upper bound, and these are exact, so a plan that
        # the float solver left 1e-18 short of cost 0 still proves V*(x) = 0.
        ys = [s if _all_in(self.HO, [s]) else y for s, y in zip(states[1:], ys)]
        vs = [u if _all_in(self.HP, [u]) else v for u, v in zip(us, vs)]
        return (_sum_dist(states[1:], ys, self.Qm) + _sum_dist(us, vs, self.Rm)), ""


def _float_points(X: FloatArray) -> list:
    """Rows of a float array as exact ``(numerators, common denominator)`` points."""
    out = []
    for row in np.asarray(X, dtype=float).tolist():
        rat = [v.as_integer_ratio() for v in row]
        den = max(d for _, d in rat)  # powers of two: the largest is a common multiple
        out.append((tuple(nu * (den // d) for nu, d in rat), den))
    return out


def _all_in(H: exact._HRep, pts: list) -> bool:
    """Every exact point satisfies every row of ``H`` (integer arithmetic only)."""
    rows = list(zip(H.A, H.b))
    for num, den in pts:
        for row, bi in rows:
            if bi * den < sum(map(operator.mul, row, num)):
                return False
    return True


def _sum_dist(P: list, Z: list, M: exact._Mat) -> Fraction:
    """Exactly ``Σ_j (p_j − z_j)ᵀ M (p_j − z_j)`` for exact points given as (nums, den)."""
    rows = M.rows
    terms: dict[int, int] = {}
    for (pn, pd), (zn, zd) in zip(P, Z):
        d = [a * zd - b * pd for a, b in zip(pn, zn)]  # over pd·zd
        qf = sum(di * sum(map(operator.mul, r, d)) for di, r in zip(d, rows))
        if qf:
            den = (pd * zd) ** 2
            terms[den] = terms.get(den, 0) + qf
    if not terms:
        return Fraction(0)
    L = math.lcm(*terms)
    return Fraction(sum(q * (L // dd) for dd, q in terms.items()), M.den * L)


@dataclass(frozen=True, eq=False)
class Ladder:
    r"""A ladder of sets ``S(r) = T ⊕ r P`` with exact upper bounds of V* on them.

    Attributes
    ----------
    shape : str
        One of :data:`SHAPES`: ``"q_polygon"`` (``T ⊕ rP``, P a polygon circumscribing the
        ellipse ``zᵀQz <= 1``; n = 2), ``"q_clip"`` (the same clipped to an inner
        approximation of Θ_N, with per-level margins), ``"q_scaled"``/``"q_box"`` (``c + rP``)
        or ``"theta1"`` (``S(r) = c + (1 + r)(T − c)``; any n).
    radii : tuple of Fraction
        ``r_0 < r_1 < … < r_L``; ``S(r_0) ⊆ T`` (``r_0 = 0`` for ``T ⊕ rP``).
    M : tuple of Fraction
        ``M_0 = 0`` and, for ``i >= 1``, an exact upper bound of V* on ``S(r_i)``: the
        running maximum of the witness costs at the vertices of ``S(r_i)``.
    D : Fraction
        ``zᵀ Q z > D r²`` whenever ``z ∉ r P`` (``D = min_k 1/(g_kᵀ Q⁻¹ g_k)`` over the rows
        ``g_kᵀ z <= 1`` of P).
    delta_sq : Fraction
        ``δ²``: the squared Q-distance from Ω to the complement of the interior of T.
    s : Fraction
        A rational with ``s² <= D δ²``.
    n_witnesses : int
        Witness plans solved and checked.
    note : str
        Why the ladder stops where it does.
    witnesses : tuple
        Per level i >= 1: the witness plans ``(vertex, U, Y, Vp)`` at the vertices of
        S(r_i) (exact vertex; float inputs and projection points), for :func:`recheck_ladder`.
    polygon : int
        Number of sides of the polygon P circumscribing the Q-ellipse (2-D shapes).
    facets : tuple
        Scaled families ``S(r) = c + rP``: per facet ``(α_f, β_f, n_f)`` with
        ``dist_Q(x, Ω) >= (α_f + β_f r)/√n_f`` beyond it; empty otherwise.
    margins : tuple of Fraction
        Clipped and value-shaped ladders: per level a rational lower bound d_i of the
        Q-distance from Ω to ∂S_i (level 0: δ); empty otherwise.
    clip : tuple
        ``"q_clip"``: the exact vertices of the clip polygon (inner approximation of Θ_N);
        empty otherwise.
    rows : tuple
        Value-shaped ladders (``"vstar"``): per level i >= 1 the exact H-representation
        ``(A_i, b_i)`` of S_i (rows of Fractions); empty otherwise.
    """

    shape: str
    radii: tuple
    M: tuple
    D: Fraction
    delta_sq: Fraction
    s: Fraction
    n_witnesses: int
    note: str = ""
    #: Per level i >= 1: the witness plans ``(vertex, U, Y, Vp)`` at the vertices of S(r_i).
    witnesses: tuple = field(default=(), repr=False)
    polygon: int = 16
    #: Scaled families ``S(r) = c + rP``: per facet of S(r) ``(α_f, β_f, n_f)`` with
    #: ``dist_Q(x, Ω) >= (α_f + β_f r)/√n_f`` beyond that facet.
    facets: tuple = ()
    #: Clipped 2-D ladders: per level a rational lower bound d_i of the Q-distance from Ω to
    #: ∂S_i; between levels S(r) is the Minkowski combination of its neighbours, which
    #: contains Ω ⊕ d̄(r)·{zᵀQz <= 1} for the interpolated d̄ (then g = max(e_i, d̄)², e_i the
    #: running maximum of the d_j, j <= i).
    margins: tuple = ()
    clip: tuple = ()
    #: Value-shaped ladders (``"vstar"``): per level i >= 1 the exact H-representation
    #: ``(A_i, b_i)`` of S_i (rows of Fractions); its vertices carry the witness plans.
    rows: tuple = field(default=(), repr=False)

    def g(self, r: Fraction) -> Fraction:
        """The certified stage-cost floor outside S(r) (for ``r >= r_0``).

        ``D r² + 2 s r + δ² <= (√D r + δ)²`` (sum families ``T ⊕ rP``), and for scaled
        families also ``min_f (α_f + β_f r)²/n_f`` while every ``α_f + β_f r >= 0``.
        """
        if self.margins:
            R, d = self.radii, self.margins
            e = d[0]
            for i in range(len(R) - 1):
                if r <= R[i + 1]:
                    t = (r - R[i]) / (R[i + 1] - R[i])
                    m = max(e, d[i] + t * (d[i + 1] - d[i]))
                    return m * m
                e = max(e, d[i + 1])
            return e * e
        out = self.D * r * r + 2 * self.s * r + self.delta_sq
        if self.facets:
            lin = [(a + b * r, nf) for a, b, nf in self.facets]
            if all(t >= 0 for t, _ in lin):
                out = max(out, min(t * t / nf for t, nf in lin))
        return out

    def M_bar(self, r: Fraction) -> Fraction:
        """Piecewise-linear interpolation of ``M`` at ``r`` (``0 <= r <= r_L``)."""
        R, M = self.radii, self.M
        for i in range(len(R) - 1):
            if r <= R[i + 1]:
                t = (r - R[i]) / (R[i + 1] - R[i])
                return M[i] + t * (M[i + 1] - M[i])
        return M[-1]


def ladder_descent(
    V0: Fraction, ladder: Ladder, *, max_steps: int = LADDER_MAX_STEPS
) -> int | None:
    r"""The ladder bound on τ from ``V*(e[0]) <= V0``, in exact arithmetic.

    Runs the worst-case descent of :func:`descent_values` and returns ``T + 1`` with T the
    first k where ``ṽ_k = 0``; ``None`` after ``max_steps`` steps.

    Parameters
    ----------
    V0 : Fraction
        An exact upper bound on V*(e[0]) (>= 0).
    ladder : Ladder
        A certified ladder (:func:`build_ladder` or :func:`value_ladder`).
    max_steps : int, keyword-only
        Descent steps before giving up (default :data:`LADDER_MAX_STEPS`).

    Returns
    -------
    int or None
        The bound on τ, or None when the descent did not reach 0.

    Claim (proof in the module docstring, "The ladder bound", and in
    ``notebooks/theorem1_proof_check.py``): under the corrected theorem's assumptions,
    ``V*(e[k]) <= ṽ_k`` for every k, so ``V*(e[T]) = 0``, ``e[T] ∈ Θ_1`` and the closed loop
    is in Ω from step ``T + 1`` on.

    Examples
    --------
    >>> L = Ladder("theta1", (Fraction(0), Fraction(1)), (Fraction(0), Fraction(10)),
    ...            Fraction(1), Fraction(1), Fraction(1), 0)
    >>> ladder_descent(Fraction(0), L), ladder_descent(Fraction(1), L)
    (1, 2)
    """
    vals = descent_values(V0, ladder, max_steps=max_steps)
    if vals[-1] != 0:
        return None
    return len(vals)  # vals = [ṽ_0, …, ṽ_T]: T + 1 values


def descent_values(
    V0: Fraction, ladder: Ladder, *, max_steps: int = LADDER_MAX_STEPS
) -> list[Fraction]:
    r"""The worst-case descent ``ṽ_0 = V0, ṽ_1, …`` down to 0 (or ``max_steps`` values).

    ``ṽ_{k+1} = 0`` if ``ṽ_k <= g(r_0)``; else ``ṽ_k − g(r_L)`` if ``ṽ_k > M_L + g(r_L)``
    (above the ladder); else ``min(M̄(r̂), ṽ_k − g(r_0))`` with ``r̂`` a rational radius such
    that ``M̄(r̂) + g(r̂) >= ṽ_k`` (a float root, rounded up and checked exactly).

    Parameters
    ----------
    V0 : Fraction
        An exact upper bound on V*(e[0]) (>= 0).
    ladder : Ladder
        A certified ladder (:func:`build_ladder` or :func:`value_ladder`).
    max_steps : int, keyword-only
        The most values returned (default :data:`LADDER_MAX_STEPS`).

    Returns
    -------
    list of Fraction
        ``[ṽ_0, ṽ_1, …]``, ending at the first 0 or after ``max_steps`` values.
    """
    if V0 < 0:
        raise DimensionError(f"V0: expected a nonnegative bound, got {V0}")
    R, M = ladder.radii, ladder.M
    gL = ladder.g(R[-1])
    H = [M[i] + ladder.g(R[i]) for i in range(len(R))]
    Df, sf, d2f = float(ladder.D), float(ladder.s), float(ladder.delta_sq)
    fac = [(float(a), float(b), float(nf)) for a, b, nf in ladder.facets]

    Rf = [float(x) for x in R]
    dmf = [float(x) for x in ladder.margins]

    def gf(r: float) -> float:  # float twin of Ladder.g, only to locate the root
        if dmf:
            e = dmf[0]
            for i in range(len(Rf) - 1):
                if r <= Rf[i + 1]:
                    t = (r - Rf[i]) / (Rf[i + 1] - Rf[i])
                    m = max(e, dmf[i] + t * (dmf[i + 1] - dmf[i]))
                    return m * m
                e = max(e, dmf[i + 1])
            return e * e
        out = Df * r * r + 2 * sf * r + d2f
        if fac:
            lin = [(a + b * r, nf) for a, b, nf in fac]
            if all(t >= 0 for t, _ in lin):
                out = max(out, min(t * t / nf for t, nf in lin))
        return out

    v = Fraction(V0)
    out = [v]
    while v > 0 and len(out) <= max_steps:
        if v <= H[0]:  # M_0 = 0: no w > 0 has w + g(ρ(w)) <= v
            v = Fraction(0)
        elif v > H[-1]:
            v = v - gL
        else:
            # smallest segment i with H[i+1] >= v (H increasing since M, g are)
            i = next(j for j in range(len(R) - 1) if H[j + 1] >= v)
            r0, r1 = R[i], R[i + 1]
            lo0, hi0 = float(r0), float(r1)
            lo, hi, vf = float(r0), float(r1), float(v)
            m0, m1 = float(M[i]), float(M[i + 1])
            for _ in range(60):  # float bisection for M̄(r) + g(r) = v, then round up
                mid = 0.5 * (lo + hi)
                mb = m0 + (mid - lo0) / (hi0 - lo0) * (m1 - m0) if hi0 > lo0 else m1
                if mb + gf(mid) >= vf:
                    hi = mid
                else:
                    lo = mid
            rh = min(max(_ceil_frac(hi), r0), r1)
            if ladder.M_bar(rh) + ladder.g(rh) < v:
                rh = r1
            v = min(ladder.M_bar(rh), v - H[0])
        out.append(v)
    return out


def _exact_pts(P: Polytope) -> list[tuple[Fraction, ...]]:
    return [tuple(v) for v in exact.exact_vertices(P.A, P.b, P.vertices)]


def _q_polygon_rows(Qs: FloatArray, m: int) -> FloatArray:
    """Rows ``g_k`` of a polygon ``{g_kᵀ z <= 1}`` circumscribing the ellipse ``zᵀQz <= 1``.

    The facets touch the ellipse at ``Q^{-1/2} d_k`` for ``m`` equally spaced unit ``d_k``
    (the first on the first axis of Q's square-root coordinates); the rows are rounded to
    floats, which is harmless: D is computed exactly from the rows as they are.
    """
    w, V = np.linalg.eigh(Qs)
    Qh = V @ np.diag(np.sqrt(w)) @ V.T
    ang = 2 * np.pi * (np.arange(m) + 0.5) / m
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return d @ Qh  # g_k = Q^{1/2} d_k, so g_kᵀ Q⁻¹ g_k = 1 up to rounding


class _LadderGeometry:
    """T, P, D and δ² of a ladder, and the exact vertices of ``S(r) = T ⊕ r P``."""

    def __init__(
        self,
        sets: DesiredSets,
        Qs: FloatArray,
        *,
        shape: str,
        polygon: int,
        clip: list | None = None,
        P: Polytope | None = None,
    ) -> None:
        T = sets.theta1_cert
        if T is None:
            raise InfeasibleError("Θ_1 is not certified: no ladder")
        n = T.dim
        if shape == "auto":
            shape = "q_polygon" if n == 2 else "theta1"
        if shape == "q_clip" and clip is None:
            raise DimensionError("shape: 'q_clip' needs the clip polygon (Θ_N)")
        self.clip = None if clip is None else _hull2d([tuple(v) for v in clip])
        if shape in ("q_polygon", "q_scaled", "q_clip") and n != 2:
            raise DimensionError(f"shape: {shape!r} needs n = 2, got n = {n}")
        if shape not in SHAPES:
            raise DimensionError(f"shape: expected 'auto' or one of {SHAPES}, got {shape!r}")
        self.shape = shape
        self.Qf = _frac_matrix(Qs)
        self.VT = _exact_pts(T)
        VO = _exact_pts(sets.Omega.minimal())
        self.c = tuple(sum((v[i] for v in VO), Fraction(0)) / len(VO) for i in range(n))
        TA, Tb = _exact_matrix(T.A, name="T.A"), _exact_vector(T.b, name="T.b")
        # δ²: Q-distance² from Ω to {a_fᵀ z >= b_f}, minimised over the rows of T
        dsq = None
        for a, bf in zip(TA, Tb):
            if not any(a):
                continue
            h = max(sum((ai * vi for ai, vi in zip(a, v)), Fraction(0)) for v in VO)
            if bf - h <= 0:
                raise InfeasibleError("Ω is not in the interior of the certified Θ_1")
            val = (bf - h) ** 2 / _inv_form(self.Qf, list(a))
            dsq = val if dsq is None else min(dsq, val)
        if dsq is None:  # only a zero row: T would be the whole space, not a certified Θ_1
            raise InfeasibleError("Θ_1 has no non-zero row: no ladder")
        self.delta_sq: Fraction = dsq
        self.facets: tuple = ()
        self.r0 = Fraction(0)
        self.VO = VO
        if shape in ("q_polygon", "q_scaled", "q_box", "q_clip"):
            if shape == "q_box":  # the parallelotope |g_kᵀ z| <= 1, g_k the rows of Q^{1/2}
                w, V = np.linalg.eigh(Qs)
                Qh = V @ np.diag(np.sqrt(w)) @ V.T
                G = np.vstack([Qh, -Qh])
            else:
                G = _q_polygon_rows(Qs, polygon)
            self.G = _exact_matrix(G, name="G")
            Pp = Polytope.from_halfspaces(G, np.ones(len(G)))
            self.VP = [tuple(v) for v in exact.exact_vertices(G, np.ones(len(G)), Pp.vertices)]
            if P is not None:  # a given shape (e.g. Θ_k − c): only its vertices matter here
                self.VP = [tuple(v) for v in _exact_pts(P)]
        else:  # P = T − c: rows a_f z <= b_f − a_f c
            self.G = []
            for a, bf in zip(TA, Tb):
                if any(a):
                    off = bf - sum((ai * ci for ai, ci in zip(a, self.c)), Fraction(0))
                    self.G.append([ai / off for ai in a])
            self.VP = [tuple(t[i] - self.c[i] for i in range(n)) for t in self.VT]
        self.D = min(1 / _inv_form(self.Qf, g) for g in self.G)
        if shape in ("q_scaled", "q_box"):
            # S(r) = c + rP: beyond its facet g_f(x − c) = r the Q-distance to Ω is at least
            # (r − max_{y∈Ω} g_f(y − c)) / ‖g_f‖_{Q⁻¹}; S(r_0) ⊆ T for the largest such r_0
            fac = []
            for g in self.G:
                h = max(
                    sum((gi * (vi - ci) for gi, vi, ci in zip(g, v, self.c)), Fraction(0))
                    for v in VO
                )
                fac.append((-h, Fraction(1), _inv_form(self.Qf, g)))
            self.facets = tuple(fac)
            r0 = None
            for a, bf in zip(TA, Tb):
                off = bf - sum((ai * ci for ai, ci in zip(a, self.c)), Fraction(0))
                for p in self.VP:
                    ap = sum((ai * pi for ai, pi in zip(a, p)), Fraction(0))
                    if ap > 0:
                        r0 = off / ap if r0 is None else min(r0, off / ap)
            if r0 is None:  # every vertex of P has a·p <= 0 for every row: P is not bounded
                raise InfeasibleError(f"shape {shape!r}: P has no vertex towards a row of Θ_1")
            self.r0 = r0
            self.D = Fraction(0)
        self.pairs: list[tuple[int, int]] = []
        if shape in ("q_polygon", "q_clip"):
            # The vertices of T ⊕ rP are sums t + r p of the same pairs for every r > 0 (the
            # normal fan of rP does not depend on r): find them once, exactly, at r = 1.
            sums = {
                tuple(t[i] + p[i] for i in range(n)): (a, b)
                for a, t in enumerate(self.VT)
                for b, p in enumerate(self.VP)
            }
            self.pairs = [sums[v] for v in _hull2d(list(sums))]
        self.s = _sqrt_lower(self.D * self.delta_sq)
        self.polygon = polygon

    def gauge(self, x: ArrayLike) -> float:
        """A radius r with ``x ∈ c + r P ⊆ T ⊕ r P`` (float, for choosing the ladder's top)."""
        z = np.asarray(x, float) - np.array([float(v) for v in self.c])
        G = np.array([[float(v) for v in g] for g in self.G])
        return float(max(0.0, (G @ z).max()))

    def vertices(self, r: Fraction) -> list[tuple[Fraction, ...]]:
        n = len(self.c)
        if self.shape in ("q_scaled", "q_box"):
            return [tuple(self.c[i] + r * p[i] for i in range(n)) for p in self.VP]
        if self.shape == "theta1":
            return [
                tuple(self.c[i] + (1 + r) * (t[i] - self.c[i]) for i in range(n)) for t in self.VT
            ]
        V = [tuple(self.VT[a][i] + r * self.VP[b][i] for i in range(n)) for a, b in self.pairs]
        if self.shape == "q_clip":
            assert self.clip is not None  # __init__ refuses 'q_clip' without a clip polygon
            V = _hull2d(_clip_polygon(V, self.clip))
        return V

    def margin(self, r: Fraction, V: list) -> Fraction | None:
        """A rational lower bound on the Q-distance from Ω to ∂S (S = conv V, 2-D), or None.

        ``min_e (b_e − h_Ω(a_e)) / ‖a_e‖_{Q⁻¹}`` over the edges ``a_eᵀx <= b_e`` of the
        polygon, squared exactly and rooted downwards; ``None`` unless Ω is inside.
        """
        P = _hull2d(V)
        best = None
        for j in range(len(P)):
            p, q = P[j], P[(j + 1) % len(P)]
            a = [q[1] - p[1], p[0] - q[0]]  # outward normal of a counter-clockwise edge
            b = a[0] * p[0] + a[1] * p[1]
            h = max(a[0] * v[0] + a[1] * v[1] for v in self.VO)
            if b - h <= 0:
                return None
            val = (b - h) ** 2 / _inv_form(self.Qf, a)
            best = val if best is None else min(best, val)
        return None if best is None else _sqrt_lower(best)


def build_ladder(
    oracle: _WitnessOracle,
    geom: _LadderGeometry,
    *,
    r_top: float,
    v_top: Fraction,
    levels: int = 16,
    power: float = 2.0,
) -> Ladder:
    """Exact ladder levels ``r_i = r_top (i/levels)^power`` up to V* >= ``v_top`` or Θ_N's edge.

    Each level's vertices get a witness plan (:class:`_WitnessOracle`); the first level with
    a vertex that has none (outside Θ_N, or a failed check) ends the ladder, after one
    bisection towards the previous level.

    Parameters
    ----------
    oracle : _WitnessOracle
        Exact upper bounds of V* at exact points, with their witness plans.
    geom : _LadderGeometry
        The family ``S(r)`` (T, P, D, δ² and the exact vertices of each level).
    r_top : float, keyword-only
        The largest radius tried (the gauge of the farthest start, rounded up).
    v_top : Fraction, keyword-only
        The ladder stops at the first level whose bound M_i reaches this (the starts' V*).
    levels : int, keyword-only
        Number of levels above r_0 (default 16).
    power : float, keyword-only
        Spacing exponent of the radii (default 2.0: denser near T, where the descent is
        slowest).

    Returns
    -------
    Ladder
        The levels certified, with their witness plans.
    """
    radii, M, note = [geom.r0], [Fraction(0)], ""
    wits: list = []
    clipped = geom.shape == "q_clip"
    margins: list = [_sqrt_lower(geom.delta_sq)] if clipped else []
    r0 = float(geom.r0)
    if r_top <= r0:
        return Ladder(
            geom.shape,
            tuple(radii),
            tuple(M),
            geom.D,
            geom.delta_sq,
            geom.s,
            oracle.calls,
            "start in S(r_0) ⊆ Θ_1",
            (),
            geom.polygon,
            geom.facets,
            tuple(margins[:1]) if geom.shape == "q_clip" else (),
            tuple(geom.clip or ()),
        )
    grid = [_ceil_frac(r0 + (r_top - r0) * (i / levels) ** power, 30) for i in range(1, levels + 1)]

    def level(r: Fraction) -> tuple[Fraction | None, str, tuple]:
        best, plans = Fraction(0), []
        V = geom.vertices(r)
        if clipped:
            d = geom.margin(r, V)
            if d is None:
                return None, "Ω not inside the clipped level", ()
            margins.append(d)
        for x in V:
            v, why = oracle.upper(x)
            if v is None:
                if clipped:
                    margins.pop()
                return None, why, ()
            best = max(best, v)
            w = oracle.memo[tuple(x)]
            plans.append((tuple(x), w[2], w[3], w[4]))
        return best, "", tuple(plans)

    for r in grid:
        if r <= radii[-1]:
            continue
        m, why, plans = level(r)
        if m is None:
            mid = (radii[-1] + r) / 2
            m2, _, plans2 = level(mid) if mid > 0 else (None, "", ())
            if m2 is not None:
                radii.append(mid)
                M.append(max(M[-1], m2))
                wits.append(plans2)
            note = f"stopped at r = {float(r):.4g}: {why}"
            break
        radii.append(r)
        M.append(max(M[-1], m))
        wits.append(plans)
        if M[-1] >= v_top:
            break
    return Ladder(
        geom.shape,
        tuple(radii),
        tuple(M),
        geom.D,
        geom.delta_sq,
        geom.s,
        oracle.calls,
        note,
        tuple(wits),
        geom.polygon,
        geom.facets,
        tuple(margins),
        tuple(geom.clip or ()),
    )


#: Rays of the value-shaped ladder (2-D: equally spaced angles; else fixed directions).
VALUE_RAYS = {2: 32, None: 48}
#: ``value_levels`` choices of :func:`certify`.
VALUE_LEVELS = ("auto", "always", "never")
#: ``value_levels="auto"`` builds the value ladder when the ladder bound exceeds this many
#: times ``min_steps`` (the issue's goal ratio).
VALUE_TRIGGER = Fraction(3, 2)
#: Dimensions the value ladder is built for. In 4-D it is sound but slow (the exact vertex
#: walk of a hull of ~100 points) and no tighter: for the double integrator the sublevel sets
#: of V* come close to Ω (benchmarks/certify.py, notebook), so the one-step floor stays small.
VALUE_DIMS: tuple[int, ...] = (2,)
#: Samples of the float V* along each ray (the levels are read off their interpolant).
VALUE_SAMPLES = 24


def _ray_dirs(n: int, starts: list, c: FloatArray) -> FloatArray:
    """Unit directions from Ω's centre: a fixed spread, plus the directions to the starts."""
    if n == 2:
        k = VALUE_RAYS[2]
        ang = 2 * np.pi * np.arange(k) / k
        D = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    else:
        rng = np.random.default_rng(20261216)  # fixed: the ladder must not vary between runs
        D = np.vstack([np.eye(n), -np.eye(n), rng.normal(size=(VALUE_RAYS[None], n))])
    extra = [np.asarray(x, float) - c for x in starts]
    D = np.vstack([D, *[d[None] for d in extra if np.linalg.norm(d) > 0]])
    return D / np.linalg.norm(D, axis=1, keepdims=True)


def _exit(P: Polytope, c: FloatArray, d: FloatArray) -> float:
    ad = P.A @ d
    pos = ad > ROUNDING_TOL  # rows (unit) not parallel to the unit ray
    return float(((P.b - P.A @ c)[pos] / ad[pos]).min())


def _level_rows(points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Float rows ``A x <= b`` of the convex hull of ``points`` (near-duplicates merged)."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(points).equations  # a·x + off <= 0, ‖a‖ = 1
    A, b = eq[:, :-1], -eq[:, -1]
    keep: list[int] = []
    for i in range(len(A)):
        if all(
            np.abs(A[i] - A[j]).max() > FACET_MERGE_TOL or abs(b[i] - b[j]) > FACET_MERGE_TOL
            for j in keep
        ):
            keep.append(i)
    return A[keep], b[keep]


def _row_margin(A: list, b: list, VO: list, Qf: list) -> Fraction | None:
    """``min_f (b_f − h_Ω(a_f))² / (a_fᵀQ⁻¹a_f)`` over the rows, exactly (None if Ω not inside)."""
    best = None
    for a, bf in zip(A, b):
        h = max(sum((ai * vi for ai, vi in zip(a, v)), Fraction(0)) for v in VO)
        if bf - h <= 0:
            return None
        val = (bf - h) ** 2 / _inv_form(Qf, list(a))
        best = val if best is None else min(best, val)
    return best


def value_ladder(
    ctx: _Context,
    sets: DesiredSets,
    v_top: Fraction,
    starts: list,
    *,
    levels: int = 16,
    power: float = 2.0,
) -> Ladder | None:
    r"""A ladder whose levels are shaped like the sublevel sets ``{V* <= c_i}`` (any n).

    The descent of :func:`ladder_descent` loses where its level sets do not follow V*: on a
    level ``T ⊕ rP`` the largest witness cost M_i sits at one vertex while elsewhere on its
    boundary V* is far smaller, so a state just outside it may cost little although V* is
    above M_i (rotations, double integrators). Here the levels are inner polytopes of V*'s
    own sublevel sets: along fixed rays from Ω's centre (and towards the starts) the float
    V* of the tightened witness problem is sampled; level i takes, on every ray, the point
    where the interpolant of the samples reaches ``c_i = v_top (i/levels)^power`` (or the
    last feasible sample); ``S_i`` is the polytope of the float hull's rows of these points.
    Nothing of this choice needs to be right: the exact part is the same as for the clipped
    ladder (F4', proof in the module docstring and the notebook). The exact vertices of
    ``S_i`` (:func:`segsets.exact.exact_vertices`, proved complete) carry witness plans, so
    ``S_i ⊆ Θ_N`` and ``V* <= M_i`` on it; the margin ``d_i`` is the exact Q-distance from
    Ω to the rows of ``S_i``, rooted downwards; level 0 is the certified Θ_1 with margin δ.

    Parameters
    ----------
    ctx : _Context
        The robot's shared data: system, weights, horizon and the witness oracle.
    sets : DesiredSets
        The desired sets (certified Θ_1 needed).
    v_top : Fraction
        The top level's value: an exact upper bound of V* at the starts.
    starts : list of ndarray of shape (n,)
        The starts; extra rays point towards them.
    levels : int, keyword-only
        Number of levels above Θ_1 (default 16).
    power : float, keyword-only
        Spacing exponent of the level values ``c_i`` (default 2.0).

    Returns
    -------
    Ladder or None
        Shape ``"vstar"``, radii ``0, 1, …``; None when no level could be certified.
    """
    from segsets.sets import controllable_set  # noqa: F401  (Θ_N via _tight_theta_N)

    oracle = ctx.oracle
    T = sets.theta1_cert
    if oracle is None or T is None:
        return None
    n = ctx.system.n
    if n not in VALUE_DIMS:
        raise DimensionError(f"value ladder: implemented for n in {VALUE_DIMS}, got n = {n}")
    geom = ctx.geometry("theta1", 16)  # δ², Ω's exact vertices, Q as Fractions, Ω's centre
    delta_sq, VO = geom.delta_sq, geom.VO
    assert delta_sq is not None and VO is not None  # set by _LadderGeometry
    c = np.array([float(v) for v in geom.c])
    TN, _ = _tight_theta_N(ctx.system, sets, ctx.N)
    dirs = _ray_dirs(n, starts, c)
    profiles = []  # per ray: increasing t with float V (the first sample on ∂T, V = 0)
    for d in dirs:
        t0, t1 = _exit(T, c, d), _exit(TN, c, d)
        if t1 <= t0:
            continue
        ts, vs = [t0], [0.0]
        for j in range(1, VALUE_SAMPLES + 1):
            t = t0 + (t1 - t0) * (j / VALUE_SAMPLES) ** 1.5 * (1 - RAY_SAMPLE_BACKOFF)
            sol = oracle.mpc.solve(c + t * d)
            if not sol.ok:
                break
            ts.append(t)
            vs.append(max(float(sol.V), vs[-1]))
        profiles.append((d, np.array(ts), np.array(vs)))
    if len(profiles) <= n:
        return None
    VT = float(v_top)
    VTf = [np.array([float(v) for v in t]) for t in geom.VT]
    radii, M = [Fraction(0)], [Fraction(0)]
    margins = [_sqrt_lower(delta_sq)]
    wits: list = []
    rows: list = []
    note = ""
    for i in range(1, levels + 1):
        ci = VT * (i / levels) ** power
        pts: list = []
        for d, tsa, vsa in profiles:
            k = int(np.searchsorted(vsa, ci))
            if k >= len(vsa):
                t = tsa[-1]
            elif k == 0:
                t = tsa[0]
            else:
                w = (ci - vsa[k - 1]) / (vsa[k] - vsa[k - 1]) if vsa[k] > vsa[k - 1] else 1.0
                t = tsa[k - 1] + w * (tsa[k] - tsa[k - 1])
            pts.append(c + t * d)
        pts.extend(VTf)  # V* = 0 on T: its vertices keep T (and Ω) inside every level
        try:
            Af, bf = _level_rows(np.array(pts))
            Vx = [tuple(v) for v in exact.exact_vertices(Af, bf, np.array(pts))]
        except (exact.ExactCheckError, ValueError, RuntimeError) as exc:  # QhullError is one
            note = f"level {i}: no exact polytope ({type(exc).__name__})"
            break
        A_ex: list = _exact_matrix(Af, name="A")
        b_ex: list = _exact_vector(bf, name="b")
        dsq = _row_margin(A_ex, b_ex, VO, geom.Qf)
        if dsq is None:
            note = f"level {i}: Ω not inside"
            break
        best, plans, why = Fraction(0), [], ""
        for x in Vx:
            v, why = oracle.upper(x)
            if v is None:
                break
            best = max(best, v)
            w = oracle.memo[tuple(x)]
            plans.append((tuple(x), w[2], w[3], w[4]))
        else:
            radii.append(Fraction(i))
            M.append(max(M[-1], best))
            margins.append(_sqrt_lower(dsq))
            wits.append(tuple(plans))
            rows.append((tuple(tuple(r) for r in A_ex), tuple(b_ex)))
            continue
        note = f"level {i}: {why}"
        break
    if len(radii) < 2:
        return None
    return Ladder(
        "vstar",
        tuple(radii),
        tuple(M),
        Fraction(0),
        delta_sq,
        Fraction(0),
        oracle.calls,
        note,
        tuple(wits),
        16,
        (),
        tuple(margins),
        (),
        tuple(rows),
    )


def recheck_ladder(
    ladder: Ladder, system: LinearSystem, sets: DesiredSets, Q: ArrayLike, R: ArrayLike
) -> dict[str, bool]:
    """Re-check every ingredient of a ladder in exact arithmetic, with no solver.

    Recomputes the geometry (T's exact vertices, P, D, δ², the vertices of every S(r_i))
    from ``sets``; checks that each level's stored witness plans sit exactly at those
    vertices, are admissible (:class:`PlanChecker`) and cost at most ``M_i``; that
    ``M_0 = 0``, ``r_0 = 0`` and both sequences increase; and that ``s² <= D δ²``.

    Parameters
    ----------
    ladder : Ladder
        The ladder to re-check (e.g. ``BoundCertificate.ladders["ladder"]``).
    system : LinearSystem
        The error dynamics the ladder was built for.
    sets : DesiredSets
        The desired sets it was built from (certified Θ_1 needed).
    Q, R : array_like
        Weights of (7), shapes (n, n) and (m, m).

    Returns
    -------
    dict of str to bool
        Each exact check by name; the ladder is sound when all are True.
    """
    Qm = as_matrix("Q", Q, (system.n, system.n))
    Rm = as_matrix("R", R, (system.m, system.m))
    if ladder.shape == "vstar":
        return _recheck_value_ladder(ladder, system, sets, Qm, Rm)
    geom = _LadderGeometry(
        sets,
        0.5 * (Qm + Qm.T),
        shape=ladder.shape,
        polygon=ladder.polygon,
        clip=list(ladder.clip) or None,
    )
    chk = PlanChecker(system, sets.Omega, sets.phi, Qm, Rm)
    T = sets.theta1_cert
    assert T is not None  # _LadderGeometry raised InfeasibleError otherwise
    out = {
        "D": geom.D == ladder.D and (ladder.D > 0 or bool(ladder.facets)),
        "delta_sq": geom.delta_sq == ladder.delta_sq and ladder.delta_sq > 0,
        "s": ladder.s >= 0 and ladder.s * ladder.s <= ladder.D * ladder.delta_sq,
        "start": ladder.radii[0] == geom.r0 and ladder.M[0] == 0,
        "facets": tuple(ladder.facets) == tuple(geom.facets),
        "S(r_0) in T": exact.points_in_halfspaces(
            T.A,
            T.b,
            [list(x) for x in geom.vertices(ladder.radii[0])],
        ).ok
        if geom.shape in ("q_scaled", "q_box")
        else ladder.radii[0] == 0,
        "increasing": all(a < b for a, b in zip(ladder.radii, ladder.radii[1:]))
        and all(a <= b for a, b in zip(ladder.M, ladder.M[1:])),
        "one_witness_set_per_level": len(ladder.witnesses) == len(ladder.radii) - 1,
    }
    vert_ok, plan_ok = True, True
    for i, plans in enumerate(ladder.witnesses, start=1):
        want = set(geom.vertices(ladder.radii[i]))
        vert_ok &= {p[0] for p in plans} == want
        for x, U, Y, Vp in plans:
            v, _ = chk.cost(x, U, Y, Vp)
            plan_ok &= v is not None and v <= ladder.M[i]
    if ladder.shape == "q_clip":
        want_m = [_sqrt_lower(geom.delta_sq)] + [
            geom.margin(r, geom.vertices(r)) for r in ladder.radii[1:]
        ]
        out["margins"] = list(ladder.margins) == want_m and all(m is not None for m in want_m)
    out["vertices"] = bool(vert_ok)
    out["plans_and_costs"] = bool(plan_ok)
    return out


def _recheck_value_ladder(
    ladder: Ladder, system: LinearSystem, sets: DesiredSets, Q: FloatArray, R: FloatArray
) -> dict[str, bool]:
    """:func:`recheck_ladder` for a value-shaped ladder (``"vstar"``), with no solver.

    From the stored exact rows of every level: the exact vertex set (recomputed by the
    solver-free walk of :func:`segsets.exact.exact_vertices`, hinted by the stored vertices)
    equals the vertices carrying the witness plans; every plan is admissible from its vertex
    (:class:`PlanChecker`) and costs at most ``M_i``; the margin ``d_i`` is at most the exact
    Q-distance from Ω to the rows (squared, so no root is trusted); ``d_0 = ⌊δ⌋`` of the
    certified Θ_1; radii increase from 0 and ``M`` is nondecreasing from ``M_0 = 0``.
    """
    geom = _LadderGeometry(sets, 0.5 * (Q + Q.T), shape="theta1", polygon=ladder.polygon)
    VO = geom.VO
    assert VO is not None  # set by _LadderGeometry
    chk = PlanChecker(system, sets.Omega, sets.phi, Q, R)
    L = len(ladder.radii) - 1
    d = ladder.margins
    out = {
        "delta_sq": geom.delta_sq == ladder.delta_sq and ladder.delta_sq > 0,
        "start": ladder.radii[0] == 0 and ladder.M[0] == 0,
        "increasing": all(a < b for a, b in zip(ladder.radii, ladder.radii[1:]))
        and all(a <= b for a, b in zip(ladder.M, ladder.M[1:])),
        "one_witness_set_per_level": len(ladder.witnesses) == L and len(ladder.rows) == L,
        "margin_0": len(d) == L + 1 and d[0] >= 0 and d[0] * d[0] <= geom.delta_sq,
    }
    vert_ok = plan_ok = marg_ok = bool(out["one_witness_set_per_level"] and len(d) == L + 1)
    if vert_ok:
        for i, (plans, (A, b)) in enumerate(zip(ladder.witnesses, ladder.rows), start=1):
            hint = np.array([[float(c) for c in p[0]] for p in plans])
            try:
                want = {tuple(v) for v in exact.exact_vertices(A, b, hint)}
            except exact.ExactCheckError:
                vert_ok = False
                break
            vert_ok &= {tuple(p[0]) for p in plans} == want
            for x, U, Y, Vp in plans:
                v, _ = chk.cost(x, U, Y, Vp)
                plan_ok &= v is not None and v <= ladder.M[i]
            msq = _row_margin([list(r) for r in A], list(b), VO, geom.Qf)
            marg_ok &= msq is not None and d[i] >= 0 and d[i] * d[i] <= msq
    out["vertices"] = bool(vert_ok)
    out["plans_and_costs"] = bool(plan_ok)
    out["margins"] = bool(marg_ok)
    return out


def set_cost_exact(
    system: LinearSystem,
    e0: FloatArray,
    U: FloatArray,
    Y: FloatArray,
    Vp: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    *,
    omega: Polytope | None = None,
    phi: Polytope | None = None,
) -> Fraction:
    """Exact value of the set-reading cost (7) of the sequence ``U`` with witness points.

    ``Σ_{j=1}^N (e_j − y_j)ᵀ Q (e_j − y_j) + (u_{j−1} − v_{j−1})ᵀ R (u_{j−1} − v_{j−1})`` with
    the exact rollout ``e_j``. For ``y_j ∈ Ω`` and ``v_j ∈ Φ`` (checked by the caller) it
    bounds the optimal set-reading cost from above, because the distances are minima.

    Parameters
    ----------
    system : LinearSystem
        The error dynamics (A, B).
    e0 : ndarray of shape (n,)
        The start (its floats read exactly).
    U : ndarray of shape (N, m)
        The inputs.
    Y, Vp : ndarray of shapes (N, n) and (N, m)
        The witness points in Ω and Φ.
    Q, R : ndarray
        Weights of (7).
    omega, phi : Polytope, keyword-only
        When given, a state ``e_j`` exactly in Ω (an input exactly in Φ) is its own witness
        point and its term is 0, as in :class:`PlanChecker` (``certify``'s V0_upper).
    """
    traj = exact.rollout(system.A, system.B, e0, U)
    Yf = _exact_matrix(np.asarray(Y, dtype=float), name="Y")
    Vf = _exact_matrix(np.asarray(Vp, dtype=float), name="Vp")
    Uf = _exact_matrix(np.asarray(U, dtype=float), name="U")
    Qf = _exact_matrix(np.asarray(Q, dtype=float), name="Q")
    Rf = _exact_matrix(np.asarray(R, dtype=float), name="R")

    def qf(x: list, M: list) -> Fraction:
        return sum(
            (x[i] * M[i][j] * x[j] for i in range(len(x)) for j in range(len(x))), Fraction(0)
        )

    def inside(P: Polytope | None, x: list) -> bool:
        return P is not None and exact.halfspace_slack(P.A, P.b, x) >= 0

    total = Fraction(0)
    for j in range(len(Uf)):
        ej = [Fraction(v) for v in traj[j + 1]]
        yj = ej if inside(omega, ej) else Yf[j]
        vj = Uf[j] if inside(phi, Uf[j]) else Vf[j]
        de = [ej[i] - yj[i] for i in range(len(yj))]
        du = [Uf[j][i] - vj[i] for i in range(len(Uf[j]))]
        total += qf(de, Qf) + qf(du, Rf)
    return total


def rc_traj(system: LinearSystem, e0: FloatArray, U: FloatArray) -> list:
    """Exact rollout of ``U`` from ``e0`` (list of exact states, e[0] first)."""
    return exact.rollout(system.A, system.B, e0, U)


def observed_tau(
    system: LinearSystem,
    sets: DesiredSets,
    Q: ArrayLike,
    R: ArrayLike,
    N: int,
    e0: ArrayLike,
    *,
    cost: str = "set",
    min_steps: int | None = None,
) -> int | None:
    """Steps the nominal closed loop (no collisions, no noise) takes from ``e0`` into Ω.

    Parameters
    ----------
    system : LinearSystem
        The error dynamics.
    sets : DesiredSets
        The desired sets (Ω, Φ, Θ_1).
    Q, R : array_like
        Weights of (7), shapes (n, n) and (m, m).
    N : int
        Horizon.
    e0 : array_like of shape (n,)
        The initial error.
    cost : {"set", "literal"}, keyword-only
        The reading of (7) (default "set").
    min_steps : int or None, keyword-only
        A lower bound on τ; the run lasts at least ``4 * min_steps`` steps (and 400).

    Returns
    -------
    int or None
        τ_obs, the first step in Ω; None if not reached.
    """
    from segsets.mpc import FiniteTimeMPC

    mpc = FiniteTimeMPC(system, sets.Omega, sets.phi, Q, R, int(N), cost=_cost_reading(cost))
    run = nominal_run(
        mpc, e0, omega=sets.Omega, theta1=sets.theta1, max_steps=max(400, 4 * (min_steps or 0))
    )
    return run.tau


def certificate_record(cert: BoundCertificate, tau_observed: int | None) -> dict:
    """The JSON-ready fields of ``segsets certify`` (and of a campaign's certify cell)."""

    def frac(x: Fraction | None) -> float | None:
        return None if x is None else float(x)

    return {
        "in_feasible_set": cert.in_feasible_set,
        "min_steps": cert.min_steps,
        "V0": cert.V0,
        "V0_upper": frac(cert.V0_upper),
        "d_m": cert.d_m,
        "lambda_min_Q_lower": frac(cert.q_lower),
        "tau_paper": cert.tau_paper,
        "tau_certified": cert.tau_certified,
        "certified": cert.certified,
        "tau_bounds": {k: dict(v) for k, v in cert.tau_bounds.items()},
        "tau_observed": tau_observed,
        "reasons": list(cert.reasons),
    }
