"""Shared machinery of the Theorem 1 verification suite (no test lives here).

Instances are built *by construction* so that every draw satisfies the theorem's hypothesis
``e[0] ∈ Θ_N(Ω_e, U)`` **and** starts where the claims have something to say: a target layer
``k`` (``1 <= k <= N``, mostly ``N − 2 … N``) is drawn first, and ``e[0]`` is put in
``Θ_k(Ω, U) ∖ Θ_{k−1}(Ω, U)`` — the *layer* ``k``, so ``min_steps(e[0]) = k`` — by walking
from the centre ``e_s`` of Ω along a drawn ray to a drawn point between the ray's exits from
Θ_{k−1} and Θ_k (:func:`start_in_layer`). No draw is filtered with ``assume``.

(The previous strategies ran the dynamics backwards from Ω with averaged random inputs: they
rarely left Θ_1, so most examples of the Θ_1-premised claims asserted nothing.)

Families of plants (:data:`FAMILIES`), each any ``(A, B)``:

* ``integrator`` — the paper's model ``A = I``, ``B = hI`` (leaders and followers);
* ``rotation2`` — ``A = s·Rot(θ)`` (mildly (un)stable), ``B`` a well-conditioned 2×2;
* ``rotation1`` — ``A = s·Rot(θ)`` with **one** input, ``B = h·(cos β, sin β)ᵀ``;
* ``double_integrator`` — the 4-D planar double integrator ``p⁺ = p + hv + h²/2 u``,
  ``v⁺ = v + hu`` with ``‖u‖∞ <= u_max``. Its sets take about 0.5 s to build, so its
  parameters come from a small grid and each plant is built once per process.

Every Theorem 1 property runs on the integrator and, parametrised by family, on each of
:data:`GENERAL_FAMILIES` with :data:`PER_FAMILY` examples (a third of the profile's count).

Coverage: every property test calls :func:`note_instance` and :func:`premise` in every
example (each also emits a ``hypothesis.event``, shown by ``--hypothesis-show-statistics``),
and is wrapped by :func:`covered`, which fails the test when a premise held in fewer than the
stated share of the examples. See :func:`covered` for why the share is counted that way.
"""

from __future__ import annotations

import functools
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from hypothesis import event as _event
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from segsets.bound import NominalRun, nominal_run
from segsets.mpc import FiniteTimeMPC
from segsets.polytope import Polytope
from segsets.sets import DesiredSets, LinearSystem, controllable_sets, desired_sets, min_steps

E_HALF = 60.0  # E: a large box, as in the paper's "closed set containing the origin"

#: Every family of plants; :data:`GENERAL_FAMILIES` are those with A ≠ I.
FAMILIES = ("integrator", "rotation2", "rotation1", "double_integrator")
GENERAL_FAMILIES = FAMILIES[1:]

#: Each general family's part of the profile's examples. The general tests are parametrised
#: by family, so that every family is exercised (a mixed ``one_of`` over the families drew
#: one of them in 0 of 30 examples), and together they draw about one profile count.
PER_FAMILY = settings(max_examples=max(10, settings.default.max_examples // 3))

#: (h, u_max, λ, ρ) of the double integrator: a grid, as each plant takes 0.3–0.7 s to build.
DOUBLE_INTEGRATOR_GRID = (
    (0.5, 1.0, 0.65, 0.2),
    (0.5, 2.0, 0.65, 0.5),
    (0.5, 1.0, 0.9, 0.5),
    (0.2, 2.0, 0.9, 0.2),
    (0.2, 2.0, 0.65, 0.2),
)

#: Largest horizon drawn per family (the 4-D sets grow fastest).
N_MAX = {"integrator": 10, "rotation2": 8, "rotation1": 10, "double_integrator": 6}

#: A start is put at least this fraction of the ray's gap between Θ_{k−1} and Θ_k away
#: from either boundary, so its layer survives the permissive membership tests of min_steps.
GAP_MARGIN = 0.05

#: Absolute slack granted to solver-accuracy comparisons (Clarabel at 1e-9 tolerances).
SOLVER_SLACK = 1e-6


# ------------------------------------------------------------------------- plants


@dataclass(frozen=True, eq=False)
class Plant:
    """A system with its desired sets and the ladder ``layers = [Ω, Θ_1(Ω,U), …, Θ_K(Ω,U)]``."""

    family: str
    params: tuple
    system: LinearSystem
    sets: DesiredSets
    layers: tuple[Polytope, ...] = field(repr=False)

    @property
    def center(self) -> np.ndarray:
        return self.sets.omega.e_s


@functools.lru_cache(maxsize=1024)
def plant(family: str, params: tuple) -> Plant:
    """Build (once per process) the plant of ``family`` with hashable ``params``."""
    if family == "integrator":
        h, u_max, lam, rho, e_s = params
        system = LinearSystem.integrator(h, u_max, E_HALF)
        es = np.array(e_s)
    elif family in ("rotation2", "rotation1"):
        if family == "rotation2":
            th, s, b0, b1, lam, rho = params
            B = 0.2 * np.array([[1.0, b0], [b1, 1.0]])
            U = Polytope.cube(2, 2.0)
        else:
            th, s, beta, h, lam, rho = params
            B = h * np.array([[np.cos(beta)], [np.sin(beta)]])
            U = Polytope.cube(1, 1.0)
        A = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        system = LinearSystem(A, B, U, Polytope.cube(2, E_HALF))
        es = np.zeros(2)
    elif family == "double_integrator":
        h, u_max, lam, rho = params
        I2 = np.eye(2)
        A = np.block([[I2, h * I2], [np.zeros((2, 2)), I2]])
        B = np.vstack([0.5 * h * h * I2, h * I2])
        system = LinearSystem(A, B, Polytope.cube(2, u_max), Polytope.cube(4, E_HALF))
        es = np.zeros(4)
    else:
        raise ValueError(f"family: expected one of {FAMILIES}, got {family!r}")
    ds = desired_sets(system, es, rho, lam)
    layers = (ds.Omega, *controllable_sets(system, ds.Omega, N_MAX[family]))
    return Plant(family, params, system, ds, layers)


def _plant_params(draw, family: str) -> tuple:
    if family == "integrator":
        h = draw(st.sampled_from([0.1, 0.2, 0.5]))
        u_max = draw(st.floats(0.5, 3.0))
        lam = draw(st.sampled_from([0.3, 0.65, 0.9, 1.0]))
        rho = draw(st.floats(0.05, 0.5))
        e_s = (0.0, 0.0)
        if draw(st.booleans()):  # a follower: Ω around a slot e_s ≠ 0
            ang = draw(st.floats(0.0, 2 * np.pi))
            r = draw(st.floats(0.2, 1.0))
            e_s = (r * np.cos(ang), r * np.sin(ang))
        return (h, u_max, lam, rho, e_s)
    if family == "rotation2":
        return (
            draw(st.floats(-0.5, 0.5)),
            draw(st.floats(0.9, 1.05)),
            draw(st.floats(-0.3, 0.3)),
            draw(st.floats(-0.3, 0.3)),
            draw(st.sampled_from([0.65, 0.9, 1.0])),
            draw(st.floats(0.1, 0.5)),
        )
    if family == "rotation1":
        # θ away from 0 and π keeps (A, B) controllable with one input; λ < 1 keeps Ω in
        # the interior of Θ_1(Ω, Φ) (at λ = 1, d_m is ~1e-8 for these plants).
        th = draw(st.floats(0.2, 0.8)) * draw(st.sampled_from([1.0, -1.0]))
        return (
            th,
            draw(st.floats(0.95, 1.03)),
            draw(st.floats(0.0, np.pi)),
            draw(st.floats(0.2, 0.5)),
            draw(st.sampled_from([0.65, 0.9])),
            draw(st.floats(0.15, 0.5)),
        )
    if family == "double_integrator":
        return draw(st.sampled_from(DOUBLE_INTEGRATOR_GRID))
    raise ValueError(f"family: expected one of {FAMILIES}, got {family!r}")


# -------------------------------------------------------------------- instances


@dataclass(frozen=True, eq=False)
class Instance:
    system: LinearSystem
    sets: DesiredSets
    Q: np.ndarray
    R: np.ndarray
    N: int
    e0: np.ndarray
    label: str = ""
    #: min_steps(e0) to Ω under U, when the instance was built in a layer (else computed)
    layer: int | None = None

    def mpc(self, cost: str) -> FiniteTimeMPC:
        return FiniteTimeMPC(
            self.system, self.sets.Omega, self.sets.phi, self.Q, self.R, self.N, cost=cost
        )

    def run(self, cost: str, max_steps: int = 200) -> tuple[FiniteTimeMPC, NominalRun]:
        m = self.mpc(cost)
        return m, nominal_run(
            m, self.e0, omega=self.sets.Omega, theta1=self.sets.theta1, max_steps=max_steps
        )

    def start_layer(self) -> int:
        """min_steps(e0) to Ω under U: the layer the start lies in."""
        if self.layer is not None:
            return self.layer
        return min_steps(self.system, self.sets.Omega, self.e0).steps

    def __repr__(self) -> str:  # enough to rebuild a counterexample
        return (
            f"Instance({self.label!r}, A={self.system.A.tolist()}, "
            f"B={self.system.B.tolist()}, Q={self.Q.tolist()}, R={self.R.tolist()}, "
            f"N={self.N}, e0={self.e0.tolist()}, layer={self.layer})"
        )


def paper_leader(
    e0,
    *,
    rho: float = 0.1,
    lam: float = 0.65,
    Q: float = 15.0,
    R: float = 10.0,
    N: int = 10,
    e_s=(0.0, 0.0),
) -> Instance:
    """The paper's Sec. V-A robot model (h = 0.2, ‖u‖∞ <= 2.5) with its weights."""
    system = LinearSystem.integrator(0.2, 2.5, E_HALF)
    ds = desired_sets(system, np.asarray(e_s, float), rho, lam)
    return Instance(
        system,
        ds,
        Q * np.eye(2),
        R * np.eye(2),
        N,
        np.asarray(e0, float),
        "paper leader" if not any(e_s) else "paper follower",
    )


def _spd(draw, n: int, scale: float) -> np.ndarray:
    """scale · V diag(ev) Vᵀ with V orthogonal (from a drawn matrix) and ev in [0.2, 3]."""
    ev = np.array(draw(st.lists(st.floats(0.2, 3.0), min_size=n, max_size=n)))
    if n == 1:
        return scale * ev.reshape(1, 1)
    M = np.eye(n) + np.array(
        draw(st.lists(st.floats(-1.0, 1.0), min_size=n * n, max_size=n * n))
    ).reshape(n, n)
    V, _ = np.linalg.qr(M)
    W = scale * (V @ np.diag(ev) @ V.T)
    return 0.5 * (W + W.T)


def _ray_exit(P: Polytope, c: np.ndarray, d: np.ndarray) -> float:
    """The largest t with c + t·d ∈ P, for c in the interior of the bounded P."""
    ad = P.A @ d
    pos = ad > 1e-12 * np.abs(ad).max()
    return float(np.min((P.b[pos] - P.A[pos] @ c) / ad[pos]))


def start_between(draw, inner: Polytope, outer: Polytope, c: np.ndarray) -> np.ndarray:
    """A drawn point of ``outer ∖ inner`` (inner ⊆ outer, both containing c in the interior).

    Along a drawn direction d from c: the ray leaves ``inner`` at t_in and ``outer`` at
    t_out; the point is c + t·d with t drawn in the middle (1 − 2·GAP_MARGIN) of
    (t_in, t_out). When that gap is thin in the drawn direction (outer clipped by E, or a
    face shared by both), the direction is instead towards a drawn vertex of ``outer`` that
    lies outside ``inner`` — one exists whenever outer ⊄ inner, so every draw succeeds.
    """
    n = outer.dim
    d = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
    # Every choice is drawn whether used or not, so the choice sequence never depends on
    # floating-point results (which would make hypothesis' generation, and so the
    # coverage shares, depend on the state of the process).
    pick = draw(st.integers(0, 2**16))
    frac = draw(st.floats(GAP_MARGIN, 1.0 - GAP_MARGIN))
    if np.linalg.norm(d) < 1e-3:
        d = np.eye(n)[0]
    t_in, t_out = _ray_exit(inner, c, d), _ray_exit(outer, c, d)
    if t_out - t_in < 1e-2 * t_out:
        V = outer.vertices
        excess = (V @ inner.A.T - inner.b).max(axis=1)
        far = np.flatnonzero(excess > 1e-3 * excess.max())
        if excess.max() <= 0 or far.size == 0:
            raise ValueError("start_between: expected outer ⊄ inner")
        d = V[far[pick % far.size]] - c
        t_in, t_out = _ray_exit(inner, c, d), _ray_exit(outer, c, d)
    return c + (t_in + frac * (t_out - t_in)) * d


def start_in_layer(draw, p: Plant, k: int) -> np.ndarray:
    """e0 in layer k: Θ_k(Ω, U) ∖ Θ_{k−1}(Ω, U), so min_steps(e0) = k (Θ_0 = Ω)."""
    return start_between(draw, p.layers[k - 1], p.layers[k], p.center)


@st.composite
def instances(draw, family: str) -> Instance:
    """A plant of ``family``, weights Q, R, a horizon N and e0 in a drawn layer k <= N.

    N is k, k + 1 or k + 2 (at most :data:`N_MAX`), so starts reach layers near N, every
    layer up to N_MAX is drawn, and about two thirds of the starts are three or more out.
    """
    # Two branches, so that hypothesis' lean towards simple and boundary choices cannot
    # pile the draws onto one layer: "far" (two draws in three, and the simplest) gives a
    # layer 3 … K (K = N_MAX, counted down from K), "near" one of 3, 2, 1 (counted down:
    # early examples often take the simplest value of every later choice, which would
    # otherwise put them all in layer 1). The branch is a sampled_from, not an
    # integers(0, 2): hypothesis' mutator copies values between draws of one strategy,
    # and the offsets below are small integers too.
    K = N_MAX[family]
    if draw(st.sampled_from(("far", "near", "far"))) == "far":
        k = K - draw(st.integers(0, K - 3))
    else:
        k = 3 - draw(st.integers(0, 2))
    p = plant(family, _plant_params(draw, family))
    n, m = p.system.n, p.system.m
    N = k + draw(st.integers(0, min(2, K - k)))
    if family == "integrator":
        q = draw(st.sampled_from([0.05, 1.0, 15.0, 100.0]))
        r = draw(st.sampled_from([0.05, 1.0, 10.0, 100.0]))
    else:
        q = draw(st.sampled_from([1.0, 15.0]))
        r = draw(st.sampled_from([1.0, 10.0]))
    Q, R = _spd(draw, n, q), _spd(draw, m, r)
    e0 = start_in_layer(draw, p, k)
    return Instance(p.system, p.sets, Q, R, N, e0, family, k)


def integrator_instances() -> st.SearchStrategy[Instance]:
    """The paper's model with drawn h, u_max, λ, ρ, e_s, Q, R, N and a start in layer k <= N."""
    return instances("integrator")


@st.composite
def theta1_points(draw, family: str) -> tuple[Instance, np.ndarray]:
    """An instance and a point e of Θ_1(Ω, Φ) ∖ Ω (built between the two, as above)."""
    inst = draw(instances(family))
    e = start_between(draw, inst.sets.Omega, inst.sets.theta1, inst.sets.omega.e_s)
    return inst, e


# ------------------------------------------------------------------------ coverage


class Coverage:
    """Examples and premise hits of one property test (see :func:`covered`)."""

    def __init__(self) -> None:
        self.examples = 0
        self.hits: Counter[str] = Counter()
        self.seen: Counter[str] = Counter()
        self.families: Counter[str] = Counter()
        self.layers: Counter[int] = Counter()

    def summary(self) -> str:
        share = {k: f"{self.hits[k]}/{self.seen[k]}" for k in sorted(self.seen)}
        return (
            f"{self.examples} examples; premises {share}; layers "
            f"{dict(sorted(self.layers.items()))}; families {dict(self.families)}"
        )


_ACTIVE: list[Coverage] = []


def event(value: str) -> None:
    """``hypothesis.event`` inside a property test; nothing in a plain test."""
    if currently_in_test_context():
        _event(value)


def note_instance(inst: Instance) -> int:
    """Record the example's family and start layer (events and the active count)."""
    k = inst.start_layer()
    event(f"family {inst.label}")
    event(f"start layer {k}")
    if _ACTIVE:
        cov = _ACTIVE[-1]
        cov.examples += 1
        cov.families[inst.label] += 1
        cov.layers[k] += 1
    return k


def premise(name: str, met: bool) -> bool:
    """Record whether this example met the premise ``name`` (an event and the active count).

    Call it in every example, before any early return, so the share is over all examples.
    """
    met = bool(met)
    event(f"{name}: {'met' if met else 'not met'}")
    if _ACTIVE:
        _ACTIVE[-1].seen[name] += 1
        _ACTIVE[-1].hits[name] += met
    return met


def covered(*, top_layer: int = 1, **shares: float):
    """Fail the test unless each premise ``name`` held in at least ``shares[name]`` of its examples.

    Put it **above** ``@given`` (outermost, under any ``pytest.mark``). Each call of the
    wrapped test is one full hypothesis run; the counts are collected in a
    :class:`Coverage` that exists for that run only, and checked after hypothesis has run
    every example (explicit ``@example`` ones included) without a failure.

    Why this way. The share is measured on exactly the examples the property test ran —
    not on a separate re-draw of the strategy that could differ from them — and checked
    in the same pytest test, so it needs no module-level state shared between tests and
    does not depend on which tests run or in what order (``-k``, ``--lf``, a single
    node id all work). The ``dev`` and ``ci`` profiles are derandomised (and then
    hypothesis uses no example database), so the share is the same on every run of one
    invocation (see the caveat below); under
    ``stress`` it is random, but over 400 examples it stays close to its mean. A failing
    property raises before the check, so shrinking never skews it. ``functools.wraps``
    copies hypothesis' attributes, so the pytest plugin still treats the test as a
    hypothesis test (statistics, seeds).

    ``top_layer``: some example must start in this layer or beyond. The counts are
    printed (``pytest -rP`` shows them).

    Caveat, found while calibrating: hypothesis (>= 6.131) sometimes draws "local
    constants" collected from every non-library module in ``sys.modules``, so the
    derandomised examples of a test depended on which modules had been imported before it:
    a single file run alone drew other examples than the whole suite, and a share moved by
    up to ~30 points between the two. The root ``conftest.py`` now imports every project
    module before the first test (and fails a test that imports another), so a test draws
    the same examples however it is run. The thresholds were set below the lowest share seen
    in solo, ``verification/`` and whole-suite runs under ``ci`` and ``dev``: they are lower
    bounds, not the typical coverage (the printed counts are).
    """

    def deco(test):
        @functools.wraps(test)
        def wrapper(*args, **kwargs):
            cov = Coverage()
            _ACTIVE.append(cov)
            try:
                test(*args, **kwargs)
            finally:
                _ACTIVE.pop()
            print(f"coverage of {test.__name__}{kwargs or ''}: {cov.summary()}")
            assert cov.examples > 0, "no example called note_instance"
            assert max(cov.layers) >= top_layer, (
                f"no start in layer {top_layer} or beyond: {cov.summary()}"
            )
            for name, need in shares.items():
                assert cov.seen[name] == cov.examples, (
                    f"premise {name!r} recorded in {cov.seen[name]} of {cov.examples} examples"
                )
                got = cov.hits[name] / cov.examples
                assert got >= need, (
                    f"premise {name!r} met in {got:.0%} of the examples, "
                    f"below the required {need:.0%}: {cov.summary()}"
                )

        wrapper.coverage_shares = dict(shares)
        return wrapper

    return deco


# ----------------------------------------------------------------------- helpers


def stage_term(mpc: FiniteTimeMPC, sol) -> float:
    """The printed decrement term (e_kd[1] − e*[1|k])ᵀ Q (e_kd[1] − e*[1|k]).

    Set reading: e_kd[1] is the projection witness y_1 ∈ Ω of the optimal plan; literal
    reading: the fixed desired point e_kd of (5).
    """
    target = sol.Y[0] if mpc.cost == "set" else sol.e_kd
    d = target - sol.E[1]
    return float(d @ mpc.Q @ d)


def lambda_min(M: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(M).min())
