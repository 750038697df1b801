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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
from numpy.typing import ArrayLike, NDArray

from segsets import exact
from segsets._validate import as_matrix, as_vector
from segsets.errors import DimensionError, InfeasibleError
from segsets.polytope import Polytope
from segsets.sets import DesiredSets, LinearSystem, min_steps
from segsets.tolerance import CERT_MARGIN

__all__ = [
    "BoundCertificate",
    "NominalRun",
    "certificate_record",
    "certify",
    "corrected_bound",
    "nominal_run",
    "observed_tau",
    "paper_bound",
]

FloatArray = NDArray[np.float64]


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

    ``errors[k]`` is e[k]; ``values[k]`` the optimal cost V*(e[k]); ``plans[k]`` the
    optimal solution at step k; ``tau`` the first k with e[k] ∈ Ω (None if never);
    ``t_theta1`` the first k with e[k] ∈ Θ_1.
    """

    errors: FloatArray
    inputs: FloatArray
    values: FloatArray
    plans: tuple = field(repr=False)
    statuses: tuple[str, ...]
    tau: int | None
    t_theta1: int | None


def nominal_run(mpc, e0: ArrayLike, *, omega: Polytope, theta1: Polytope | None = None,
                max_steps: int = 300, extra: int = 2, tol: float = 1e-7) -> NominalRun:
    """Run the MPC on the nominal dynamics from ``e0`` until ``extra`` steps after arrival.

    ``mpc`` is a :class:`segsets.mpc.FiniteTimeMPC`. Arrival uses ``omega.contains`` with
    ``tol`` (permissive, matching the solver's accuracy).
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
    return NominalRun(np.array(errs), np.array(ins).reshape(-1, system.m), np.array(vals),
                      tuple(plans), tuple(stats), tau, t1)


# ------------------------------------------------------------------------- certify


@dataclass(frozen=True, eq=False)
class BoundCertificate:
    """The certified convergence bound for one robot, with everything needed to re-check it.

    Attributes
    ----------
    tau_certified : int | None
        The corrected Theorem 1 evaluated on exactly re-checked quantities; ``None`` when
        any check failed or the theorem does not apply (literal cost, singular Q, start
        outside Θ_N).
    certified : bool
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
        Why ``certified`` is False, if it is.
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


def _toward(points: FloatArray, center: FloatArray, t: float) -> FloatArray:
    return (1.0 - t) * points + t * center


def _witness_in(P: Polytope, pts: FloatArray) -> tuple[FloatArray, bool]:
    """Move points (each within rounding of P) toward P's Chebyshev centre until exactly in P."""
    c = P.chebyshev_ball().center
    Y = np.array(pts, dtype=float)
    for t in (0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4):
        Z = _toward(Y, c, t)
        if exact.points_in_halfspaces(P.A, P.b, Z).ok:
            return Z, True
    return Y, False


def _shrunk(P: Polytope, delta: float) -> Polytope:
    return Polytope._trusted(P.A, P.b - delta, normalised=True)


def certify(system: LinearSystem, sets: DesiredSets, Q: ArrayLike, R: ArrayLike, N: int,
            e0: ArrayLike, *, cost: str = "set", K: int = 400) -> BoundCertificate:
    """Certified upper bound on the closed-loop steps from ``e0`` into Ω (corrected Thm 1).

    Parameters
    ----------
    system : LinearSystem
    sets : DesiredSets
        From :func:`segsets.sets.desired_sets` (certified Ω, Φ, Θ_1, d_m).
    Q, R : array_like
        Weights of (7); the bound needs Q ≻ 0.
    N : int
        Horizon.
    e0 : array_like
        Initial error.
    cost : {"set", "literal"}
        The reading of (7). Only "set" can be certified (the suite refutes the literal one).

    Returns
    -------
    BoundCertificate
        ``certified`` only when every exact check passed and the corrected theorem applies.
        A start outside Θ_N gives ``in_feasible_set=False`` and no bound (no exception).
    """
    from segsets.mpc import FiniteTimeMPC

    x0 = as_vector("e0", e0, system.n)
    Qm = as_matrix("Q", Q, (system.n, system.n))
    Rm = as_matrix("R", R, (system.m, system.m))
    Omega, Phi = sets.Omega, sets.phi
    reasons: list[str] = []
    checks: dict[str, bool] = {
        "omega_lambda_cis": bool(sets.omega.certified),
        "theta1_phi": bool(sets.theta1_certified),
        "d_m": bool(sets.d_m.certified),
    }
    try:
        ms = min_steps(system, Omega, x0, K)
        steps: int | None = ms.steps
    except InfeasibleError:
        steps = None
    feasible = steps is not None and steps <= N
    empty = np.zeros((0, system.m))
    if not feasible:
        reasons.append(f"e0 is outside Θ_N(Ω, U) for N = {N} (needs "
                       f"{'more than ' + str(K) if steps is None else steps} steps)")
        return BoundCertificate(x0, int(N), cost, False, steps, None, None, sets.d_m.d_m,
                                sets.d_m.d_m_sq_lower, None, None, None, False, empty,
                                np.zeros((0, system.n)), empty, checks, tuple(reasons))
    mpc = FiniteTimeMPC(system, Omega, Phi, Qm, Rm, int(N), cost=cost)
    sol = mpc.solve(x0)
    V0 = float(sol.V) if sol.ok else None
    tau_paper = paper_bound(V0, sets.d_m.d_m) if V0 is not None else None

    Qs = 0.5 * (Qm + Qm.T)  # xᵀQx only sees the symmetric part
    q = exact.lambda_min_lower_bound(Qs)
    checks["Q_positive_definite"] = q > 0
    if q <= 0:
        reasons.append("Q is not positive definite: the corrected theorem needs λ_min(Q) > 0")
    if cost != "set":
        reasons.append("the literal reading of (7) is refuted by the verification suite: no "
                       "certified bound")

    # witness sequence: solve with constraints tightened by δ so the exact rollout keeps them
    scale = max(1.0, float(np.abs(system.E.b).max()))
    delta = 1e3 * CERT_MARGIN * scale
    sys_t = LinearSystem(system.A, system.B, _shrunk(system.U, delta), _shrunk(system.E, delta))
    U_w = y_w = v_w = None
    V_up: Fraction | None = None
    try:
        mpc_t = FiniteTimeMPC(sys_t, _shrunk(Omega, delta), Phi, Qm, Rm, int(N), cost="set")
        st = mpc_t.solve(x0)
        if st.ok:
            U_w = np.asarray(st.U)
    except Exception as exc:
        reasons.append(f"tightened witness problem failed: {exc}")
    if U_w is None and sol.ok:
        U_w = np.asarray(sol.U)
    if U_w is not None:
        rc = exact.reach_check(system.A, system.B, x0, U_w, system.U.A, system.U.b, system.E.A,
                               system.E.b, Omega.A, Omega.b)
        checks["witness_sequence_admissible"] = rc.ok
        if not rc.ok:
            reasons.append(f"witness sequence not admissible exactly: {rc.detail}")
        traj = np.array([[float(v) for v in s] for s in rc_traj(system, x0, U_w)])
        Y = np.array([Omega.project_point(e) for e in traj[1:]])
        Vp = np.array([Phi.project_point(u) for u in U_w])
        y_w, ok_y = _witness_in(Omega, Y)
        v_w, ok_v = _witness_in(Phi, Vp)
        checks["projection_witnesses"] = ok_y and ok_v
        if ok_y and ok_v:
            V_up = set_cost_exact(system, x0, U_w, y_w, v_w, Qm, Rm)
    else:
        reasons.append("no optimal solution at e0")
    dsq = sets.d_m.d_m_sq_lower
    tau_c = None
    ok = (cost == "set" and q > 0 and V_up is not None and dsq is not None
          and all(checks.values()))
    if ok:
        tau_c = corrected_bound(V_up, dsq, q)
    elif not reasons:
        reasons.append("an exact check failed: " + ", ".join(k for k, v in checks.items() if not v))
    return BoundCertificate(
        x0, int(N), cost, True, steps, V0, V_up, sets.d_m.d_m, dsq, q if q > 0 else None,
        tau_paper, tau_c, ok, U_w if U_w is not None else empty,
        y_w if y_w is not None else np.zeros((0, system.n)),
        v_w if v_w is not None else empty, checks, tuple(reasons))


def set_cost_exact(system: LinearSystem, e0: FloatArray, U: FloatArray, Y: FloatArray,
                   Vp: FloatArray, Q: FloatArray, R: FloatArray) -> Fraction:
    """Exact value of the set-reading cost (7) of the sequence ``U`` with witness points.

    ``Σ_{j=1}^N (e_j − y_j)ᵀ Q (e_j − y_j) + (u_{j−1} − v_{j−1})ᵀ R (u_{j−1} − v_{j−1})`` with
    the exact rollout ``e_j``. For ``y_j ∈ Ω`` and ``v_j ∈ Φ`` (checked by the caller) it
    bounds the optimal set-reading cost from above, because the distances are minima.
    """
    traj = exact.rollout(system.A, system.B, e0, U)
    Yf = exact.to_fractions(np.asarray(Y, dtype=float))
    Vf = exact.to_fractions(np.asarray(Vp, dtype=float))
    Uf = exact.to_fractions(np.asarray(U, dtype=float))
    Qf = exact.to_fractions(np.asarray(Q, dtype=float))
    Rf = exact.to_fractions(np.asarray(R, dtype=float))

    def qf(x: list, M: list) -> Fraction:
        return sum((x[i] * M[i][j] * x[j] for i in range(len(x)) for j in range(len(x))),
                   Fraction(0))

    total = Fraction(0)
    for j in range(len(Uf)):
        de = [Fraction(traj[j + 1][i]) - Yf[j][i] for i in range(len(Yf[j]))]
        du = [Uf[j][i] - Vf[j][i] for i in range(len(Uf[j]))]
        total += qf(de, Qf) + qf(du, Rf)
    return total


def rc_traj(system: LinearSystem, e0: FloatArray, U: FloatArray) -> list:
    """Exact rollout of ``U`` from ``e0`` (list of exact states, e[0] first)."""
    return exact.rollout(system.A, system.B, e0, U)


def observed_tau(system: LinearSystem, sets: DesiredSets, Q: ArrayLike, R: ArrayLike, N: int,
                 e0: ArrayLike, *, cost: str = "set", min_steps: int | None = None
                 ) -> int | None:
    """Steps the nominal closed loop (no collisions, no noise) takes from ``e0`` into Ω."""
    from segsets.mpc import FiniteTimeMPC

    mpc = FiniteTimeMPC(system, sets.Omega, sets.phi, Q, R, int(N), cost=cost)
    run = nominal_run(mpc, e0, omega=sets.Omega, theta1=sets.theta1,
                      max_steps=max(400, 4 * (min_steps or 0)))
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
        "tau_observed": tau_observed,
        "reasons": list(cert.reasons),
    }
