"""The ladder bound on τ (issue #12), claim by claim, on general (A, B) systems.

Claims (``segsets.bound``, proof in ``notebooks/theorem1_proof_check.py``), under the
corrected Theorem 1's assumptions (set reading of (7), Q ≻ 0, R ≻ 0, certified Ω, Φ, Θ_1,
e[0] ∈ Θ_N, exact MPC):

L1. *Distance lemma.* Whenever ``V*(e[k+1]) > M̄(r)`` the Q-distance of ``e[k+1]`` to Ω is
    at least ``√D r + δ``, so the stage cost is at least ``g(r)``.
L2. *Comparison lemma.* The closed loop's V* is dominated by the worst-case descent:
    ``V*(e[k]) <= ṽ_k`` for every k.
L3. *Bound.* ``min_steps(e[0]) <= τ_observed <= τ_ladder`` (0 instances with τ_obs > τ_cert).

Systems: the paper's integrator with non-diagonal Q, a rotation-like A with **one** input,
and a 4-D double integrator. Starts are drawn in an outer layer ``Θ_k ∖ Θ_{k−1}`` (a drawn
target layer k, a drawn direction, a point between the two sets' boundaries on that ray),
so the premise "the start is several steps out" is reached; coverage is recorded with
``hypothesis.event`` and checked by :func:`test_premise_coverage`.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from hypothesis import event, example, given
from hypothesis import strategies as st

from segsets.bound import certify, descent_values, nominal_run
from segsets.mpc import FiniteTimeMPC
from segsets.polytope import Polytope
from segsets.sets import LinearSystem, controllable_sets, desired_sets, min_steps

#: Absolute/relative slack for comparisons with solver values (Clarabel at 1e-9).
SLACK = 1e-6
#: Ladder options for the suite (the claims hold for any; smaller is faster).
OPTS = {"levels": 8, "polygon": 8}
#: Required share of examples whose start is at least two layers out (k >= 2).
MIN_OUTER_SHARE = 0.6
#: Required share of examples where the ladder bound is certified (so L1–L3 are exercised).
MIN_CERTIFIED_SHARE = 0.8

_SEEN: list[dict] = []


@dataclass(frozen=True, eq=False)
class Case:
    family: str
    system: LinearSystem
    e_s: np.ndarray
    rho: float
    lam: float
    Q: np.ndarray
    R: np.ndarray
    N: int
    layer: int
    frac: float
    direction: np.ndarray


def _spd(draw, n: int, scale: float) -> np.ndarray:
    M = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n * n, max_size=n * n)))
    M = M.reshape(n, n)
    return scale * (M @ M.T / n + 0.3 * np.eye(n))


@st.composite
def cases(draw) -> Case:
    family = draw(st.sampled_from(["integrator", "rotation1", "double4"]))
    if family == "integrator":
        h = draw(st.sampled_from([0.2, 0.5]))
        system = LinearSystem.integrator(h, draw(st.floats(0.5, 2.5)), 30.0)
        rho, lam, N = (
            draw(st.floats(0.1, 0.5)),
            draw(st.sampled_from([0.65, 0.9])),
            draw(st.integers(2, 8)),
        )
    elif family == "rotation1":
        th, s = draw(st.floats(0.15, 0.5)), draw(st.floats(0.95, 1.03))
        A = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        B = np.array([[0.0], [draw(st.floats(0.2, 0.5))]])
        system = LinearSystem(A, B, Polytope.cube(1, 1.0), Polytope.cube(2, 30.0))
        rho, lam, N = draw(st.floats(0.2, 0.5)), 0.9, draw(st.integers(2, 7))
    else:
        h = draw(st.sampled_from([0.4, 0.6]))
        A1 = np.array([[1.0, h], [0.0, 1.0]])
        B1 = np.array([[h * h / 2], [h]])
        Z, z = np.zeros((2, 2)), np.zeros((2, 1))
        system = LinearSystem(
            np.block([[A1, Z], [Z, A1]]),
            np.block([[B1, z], [z, B1]]),
            Polytope.cube(2, 1.0),
            Polytope.cube(4, 30.0),
        )
        rho, lam, N = draw(st.floats(0.3, 0.6)), 0.9, draw(st.integers(2, 4))
    n = system.n
    Q = _spd(draw, n, draw(st.sampled_from([1.0, 15.0])))
    R = _spd(draw, system.m, draw(st.sampled_from([0.1, 10.0])))
    layer = N - draw(st.integers(0, N - 1))  # shrinks towards the outermost layer N
    d = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
    if np.linalg.norm(d) < 1e-3:
        d = np.eye(n)[0]
    return Case(
        family,
        system,
        np.zeros(n),
        rho,
        lam,
        Q,
        R,
        N,
        layer,
        draw(st.floats(0.2, 0.95)),
        d / np.linalg.norm(d),
    )


def _ray_exit(P: Polytope, c: np.ndarray, d: np.ndarray) -> float:
    ad = P.A @ d
    t = (P.b - P.A @ c)[ad > 1e-12] / ad[ad > 1e-12]
    return float(t.min())


def _start(case: Case, ds) -> np.ndarray:
    """A point of Θ_k ∖ Θ_{k−1} on the drawn ray from Ω's centre (k = case.layer)."""
    c = ds.Omega.vertices.mean(axis=0)
    layers = [ds.Omega, *controllable_sets(case.system, ds.Omega, case.layer)]
    t0 = _ray_exit(layers[case.layer - 1], c, case.direction)
    t1 = _ray_exit(layers[case.layer], c, case.direction)
    return c + (t0 + case.frac * (t1 - t0)) * case.direction


def _rho(lad, w: float) -> float:
    """sup{r : M̄(r) < w} in floats."""
    R = [float(r) for r in lad.radii]
    M = [float(m) for m in lad.M]
    if w > M[-1]:
        return R[-1]
    return float(np.interp(w, M, R)) if len(R) > 1 else 0.0


def certified_start(case: Case) -> tuple:
    """``(ds, e0, k0, cert)``: the case's sets, its start, the start's layer (an event) and
    its certificate."""
    ds = desired_sets(case.system, case.e_s, case.rho, case.lam)
    e0 = _start(case, ds)
    k0 = min_steps(case.system, ds.Omega, e0, K=200).steps
    event(f"{case.family}: start layer {min(k0, 5)}{'+' if k0 >= 5 else ''}")
    return ds, e0, k0, certify(case.system, ds, case.Q, case.R, case.N, e0, **OPTS)


def _check(case: Case) -> None:
    ds, e0, k0, cert = certified_start(case)
    rec = {"family": case.family, "layer": k0, "certified": cert.tau_ladder is not None}
    _SEEN.append(rec)
    event(f"ladder certified: {rec['certified']}")
    if cert.tau_ladder is None:
        return
    mpc = FiniteTimeMPC(case.system, ds.Omega, ds.phi, case.Q, case.R, case.N)
    run = nominal_run(mpc, e0, omega=ds.Omega, max_steps=3 * cert.tau_ladder + 10)
    # L3: the bound
    assert run.tau is not None
    assert k0 <= run.tau <= cert.tau_ladder, (run.tau, cert.tau_ladder)
    lad = cert.ladder
    # L2: V*(e[k]) <= ṽ_k along the closed loop
    vt = descent_values(Fraction(cert.V0_upper), lad)
    for k, v in enumerate(run.values):
        bound = float(vt[k]) if k < len(vt) else 0.0
        assert v <= bound + SLACK * max(1.0, bound), (k, v, bound)
    # L1: the stage cost outside the ladder's level sets
    D, d2, s = float(lad.D), float(lad.delta_sq), float(lad.s)
    for k in range(len(run.values) - 1):
        v1 = run.values[k + 1]
        if v1 <= SLACK * max(1.0, run.values[0]):
            continue
        y1 = run.plans[k].Y[0]
        dd = run.errors[k + 1] - y1
        dist_sq = float(dd @ (0.5 * (case.Q + case.Q.T)) @ dd)
        r = _rho(lad, v1 - SLACK * max(1.0, v1))
        assert dist_sq >= D * r * r + 2 * s * r + d2 - SLACK * max(1.0, dist_sq), (k, dist_sq, r)
    event("claims L1-L3 checked")


#: The kept one-input rotation (``benchmarks/certify_limit.py``): no one-step descent
#: certificate gets below 26 steps there, against τ_obs = 7.
KEPT_ROTATION = Case(
    "rotation1",
    LinearSystem(
        1.02 * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]]),
        np.array([[0.0], [0.3]]),
        Polytope.cube(1, 1.0),
        Polytope.cube(2, 30.0),
    ),
    np.zeros(2),
    0.3,
    0.9,
    np.array([[2.0, 0.5], [0.5, 1.0]]),
    np.eye(1),
    7,
    6,
    0.9,
    np.array([1.0, 0.0]),
)


@given(cases())
@example(KEPT_ROTATION)
def test_ladder_claims_general(case):
    _check(case)


def test_premise_coverage():
    """The property test must reach its premise: starts two or more layers out, in every
    family, and a certified ladder in most examples (else L1–L3 assert nothing)."""
    if not _SEEN:  # run alone: exercise the property test first
        test_ladder_claims_general()
    n = len(_SEEN)
    outer = sum(r["layer"] >= 2 for r in _SEEN) / n
    certified = sum(r["certified"] for r in _SEEN) / n
    families = {r["family"] for r in _SEEN if r["layer"] >= 2 and r["certified"]}
    assert outer >= MIN_OUTER_SHARE, (outer, _SEEN)
    assert certified >= MIN_CERTIFIED_SHARE, (certified, _SEEN)
    assert families == {"integrator", "rotation1", "double4"}, families
