"""Tests of segsets.sets: closed forms, bad input, properties, non-trivial systems.

Closed forms (the paper's model ``A = I``, ``B = hI``, ``U = {‖u‖∞ <= u_max}``, boxes), for
``Ω = e_s ⊕ {‖x‖∞ <= ρ}`` and ``φ = min(u_max, (1 + λ)ρ/h)``:

* Φ(Ω) is the box of half-width φ about ``u_s = 0`` (``e + hu ∈ e_s + λ(Ω − e_s)`` for some
  ``e ∈ Ω`` iff ``hu ∈ λΩ̃ ⊕ (−Ω̃)``, a box of half-width ``(1 + λ)ρ``);
* Θ_1(Ω, Φ) = Ω ⊕ (−hΦ), the box of half-width ``ρ + hφ`` about ``e_s``, and ``d_m = hφ``;
* Θ_k(Ω, U) = (box of half-width ``ρ + k h u_max`` about ``e_s``) ∩ E (interval by interval,
  ``[max(l − d, −M), min(r + d, M)]`` is what clipping at every step gives);
* min steps = ``⌈(‖e0 − e_s‖∞ − ρ)/(h u_max)⌉`` for ``e0 ∉ Ω``;
* the box Ω is λ-contractive iff ``(1 − λ)ρ <= h u_max`` (its worst vertex ``e_s + ρ·1`` needs
  ``ρ − h u_max <= λρ``). Otherwise the maximal λ-CIS inside it is the box of half-width
  ``r* = h u_max/(1 − λ)``: that box is λ-contractive (equality), and any λ-CIS Ω' ⊆ box ρ
  with ``r = max ‖e − e_s‖∞`` over Ω' needs ``r − h u_max <= λ r``. The iteration reaches
  ``r*`` only in the limit (``r_{k+1} − r* = λ(r_k − r*)``), so it stops within the fixpoint
  tolerance of ``r*``, slightly outside, and the exact check certifies it for a λ enlarged
  by about that tolerance (``lam_certified``).

Random systems and polytopes are built by construction, never by filtering: polygons are
star-shaped around a centre with bounded angular gaps; invariant sets come from
``A = T (s R(2πk/N)) T⁻¹``, which maps the polygon ``T·(regular N-gon)`` into ``s`` times
itself, so that ``e_s + T·N-gon`` is ``s``-contractive about any equilibrium ``e_s`` with
``u_s ∈ U``. Independent references: scipy LPs for Pre membership, shapely for
polygon-to-segment distances, ``Polytope.distance`` on sampled boundary points, and the
exact rational checkers of :mod:`segsets.exact` called here directly.
"""

from __future__ import annotations

import math
from fractions import Fraction
from itertools import pairwise

import numpy as np
import pytest
import shapely
import shapely.ops
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from segsets import Polytope, exact
from segsets.errors import (
    DimensionError,
    EmptySetError,
    InfeasibleError,
    ParameterError,
    SegsetsError,
)
from segsets.sets import (
    LinearSystem,
    boundary_distance,
    controllable_set,
    controllable_sets,
    desired_sets,
    input_set,
    lambda_contractive_set,
    min_steps,
    pre,
    reach_inputs,
    small_lambda_cis,
)

TOL = 1e-7  # chains of float operations (qhull, LPs)

#: The most a λ-CIS certificate may enlarge λ (relative) to absorb rounding or the fixpoint
#: tolerance; the library's retries stay below it, and say so in ``note``.
LAM_SLACK = Fraction(1, 10**3)

#: Fewer examples for the properties that run a set iteration per example.
HEAVY = settings(deadline=None, max_examples=max(10, settings.default.max_examples // 2))
LIGHT = settings(deadline=None)


# ----------------------------------------------------------------------------- helpers


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def rotation(t: float) -> np.ndarray:
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


def cube(n: int, r: float, c=None) -> Polytope:
    return Polytope.cube(n, r, center=np.zeros(n) if c is None else c)


def to_floats(points) -> np.ndarray:
    return np.array([[float(c) for c in p] for p in points], dtype=float)


def recheck_cis(system: LinearSystem, res) -> exact.ExactCheck:
    """Re-check a λ-CIS certificate exactly, from the returned set's own rows.

    The exact vertices are recomputed from ``res.set`` (the float ``res.vertices`` only
    guide the search and pair each exact vertex with its witness).
    """
    Vx = exact.exact_vertices(res.set.A, res.set.b, res.vertices)
    assert len(Vx) == len(res.vertices) == len(res.witnesses)
    Vf = to_floats(Vx)
    idx = [int(np.argmin(np.abs(res.vertices - v).sum(axis=1))) for v in Vf]
    assert sorted(idx) == list(range(len(Vx)))
    return exact.lambda_cis_check(
        system.A,
        system.B,
        system.U.A,
        system.U.b,
        res.set.A,
        res.set.b,
        res.lam_certified,
        res.e_s,
        Vx,
        res.witnesses[idx],
    )


def assert_certificate_sound(system: LinearSystem, res) -> None:
    """``certified`` means exactly what it claims; an unconverged run claims nothing."""
    if not res.converged:
        assert not res.certified and res.lam_certified is None
        return
    if res.certified:
        assert res.lam_certified is not None
        assert Fraction(res.lam) <= res.lam_certified <= Fraction(res.lam) * (1 + LAM_SLACK)
        if res.lam_certified != Fraction(res.lam):
            assert "λ enlarged" in res.note, res.note
        chk = recheck_cis(system, res)
        assert chk.ok, chk.detail


def polygon_edges(P: Polytope) -> list[tuple[np.ndarray, np.ndarray]]:
    V = np.asarray(P.vertices)
    return [(V[i], V[(i + 1) % len(V)]) for i in range(len(V))]


def shapely_polygon(P: Polytope) -> shapely.Polygon:
    return shapely.Polygon(np.asarray(P.vertices))


def pre_member_lp(system: LinearSystem, X: Polytope, V: Polytope, e: np.ndarray) -> bool:
    """Independent membership in Pre(X; V) ∩ E: one feasibility LP in u (scipy)."""
    if np.any(system.E.A @ e > system.E.b + 1e-12):
        return False
    A_ub = np.vstack([V.A, X.A @ system.B])
    b_ub = np.concatenate([V.b, X.b - X.A @ (system.A @ e)])
    res = linprog(
        np.zeros(system.m), A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * system.m, method="highs"
    )
    return res.status == 0


def paper_system(e_max: float = 50.0) -> LinearSystem:
    return LinearSystem.integrator(h=0.2, u_max=2.5, e_max=e_max)


def rotation_system() -> LinearSystem:
    """A = rotation by 0.3 rad, a single input on the second coordinate, E = box 5."""
    return LinearSystem(rotation(0.3), np.array([[0.0], [1.0]]), cube(1, 1.0), cube(2, 5.0))


def double_integrator_2d() -> LinearSystem:
    return LinearSystem(
        np.array([[1.0, 0.5], [0.0, 1.0]]), np.array([[0.125], [0.5]]), cube(1, 0.5), cube(2, 1.0)
    )


def double_integrator_4d(h: float = 0.5) -> LinearSystem:
    Ad = np.array([[1.0, h], [0.0, 1.0]])
    Bd = np.array([[h * h / 2], [h]])
    return LinearSystem(np.kron(np.eye(2), Ad), np.kron(np.eye(2), Bd), cube(2, 0.5), cube(4, 1.0))


# -------------------------------------------------------------------------- strategies


@st.composite
def star_polygons(
    draw,
    *,
    r_lo: float = 0.3,
    r_hi: float = 1.5,
    center: float = 1.0,
    k_min: int = 4,
    k_max: int = 8,
) -> Polytope:
    """A convex polygon around a centre: hull of k points at angles 2π(i + j_i)/k, |j_i| <= 0.2.

    Consecutive angular gaps are at most 0.7π (k >= 4), so the hull holds the disc of radius
    ``r_lo·cos(0.35π)`` around the centre: full-dimensional by construction.
    """
    k = draw(st.integers(k_min, k_max))
    jit = np.array(draw(st.lists(finite(-0.2, 0.2), min_size=k, max_size=k)))
    rad = np.array(draw(st.lists(finite(r_lo, r_hi), min_size=k, max_size=k)))
    c = np.array(draw(st.lists(finite(-center, center), min_size=2, max_size=2)))
    t = 2 * math.pi * (np.arange(k) + jit) / k
    return Polytope.from_vertices(c + rad[:, None] * np.column_stack([np.cos(t), np.sin(t)]))


@st.composite
def any_systems(draw) -> LinearSystem:
    """A 2-D system with an arbitrary A (sometimes singular), one or two inputs, E = box 4."""
    kind = draw(st.sampled_from(["generic", "rank1", "diag-singular"]))
    M = np.array(draw(st.lists(finite(-1.5, 1.5), min_size=4, max_size=4))).reshape(2, 2)
    if kind == "rank1":
        M[:, 1] = 0.0
    elif kind == "diag-singular":
        M = np.diag([draw(finite(-1.5, 1.5)), 0.0])
    m = draw(st.integers(1, 2))
    B = np.array(draw(st.lists(finite(-1.0, 1.0), min_size=2 * m, max_size=2 * m))).reshape(2, m)
    lo = np.array(draw(st.lists(finite(-1.0, -0.05), min_size=m, max_size=m)))
    hi = np.array(draw(st.lists(finite(0.05, 1.0), min_size=m, max_size=m)))
    return LinearSystem(M, B, Polytope.box(lo, hi), cube(2, 4.0))


@st.composite
def invariant_setups(draw) -> dict:
    """A 2-D system, an equilibrium (e_s, u_s) and a polygon Ω that is s-contractive about e_s.

    ``A = T (s R(2πk/N)) T⁻¹`` maps ``Ω̃ = T·(regular N-gon)`` into ``s Ω̃``, so with
    ``u = u_s`` every ``e_s + x`` goes to ``e_s + A x ∈ e_s + sΩ̃``. ``u_s ∈ U`` strictly and
    ``e_s = −(A − I)⁻¹ B u_s`` (``A − I`` is invertible since ``s < 1``).
    """
    N = draw(st.integers(3, 7))
    k = draw(st.integers(0, N - 1))
    s = draw(finite(0.3, 0.95))
    T = rotation(draw(finite(0.0, math.pi))) @ np.diag(
        [draw(finite(0.5, 2.0)), draw(finite(0.5, 2.0))]
    )
    A = T @ (s * rotation(2 * math.pi * k / N)) @ np.linalg.inv(T)
    m = draw(st.integers(1, 2))
    B = np.array(draw(st.lists(finite(-1.0, 1.0), min_size=2 * m, max_size=2 * m))).reshape(2, m)
    lo = np.array(draw(st.lists(finite(-0.3, -0.02), min_size=m, max_size=m)))
    hi = np.array(draw(st.lists(finite(0.02, 0.3), min_size=m, max_size=m)))
    if draw(st.booleans()):
        u_s = np.zeros(m)
    else:
        f = np.array(draw(st.lists(finite(0.1, 0.9), min_size=m, max_size=m)))
        u_s = lo + f * (hi - lo)
    e_s = -np.linalg.solve(A - np.eye(2), B @ u_s)
    t = 2 * math.pi * np.arange(N) / N
    Vt = np.column_stack([np.cos(t), np.sin(t)]) @ T.T
    R = float(np.abs(Vt).max())
    return dict(
        A=A,
        B=B,
        U=Polytope.box(lo, hi),
        u_s=u_s,
        e_s=e_s,
        s=s,
        R=R,
        omega=Polytope.from_vertices(e_s + Vt),
    )


def setup_system(setup: dict, half_width: float) -> LinearSystem:
    return LinearSystem(setup["A"], setup["B"], setup["U"], cube(2, half_width, setup["e_s"]))


# ======================================================================= closed forms


integrator_params = st.fixed_dictionaries(
    {
        "n": st.integers(1, 3),
        "h": finite(0.05, 0.5),
        "u_max": finite(0.5, 5.0),
        "rho": finite(0.05, 1.0),
        "lam": finite(0.1, 1.0),
        "e_s": st.lists(finite(-2.0, 2.0), min_size=3, max_size=3),
    }
)


def _integrator(p: dict, e_max: float = 50.0) -> tuple[LinearSystem, np.ndarray, Polytope]:
    n = p["n"]
    system = LinearSystem.integrator(h=p["h"], u_max=p["u_max"], e_max=e_max, n=n)
    e_s = np.array(p["e_s"][:n])
    return system, e_s, cube(n, p["rho"], e_s)


@LIGHT
@given(integrator_params)
def test_phi_closed_form(p):
    """Φ(Ω) is the box of half-width min(u_max, (1 + λ)ρ/h) about u_s = 0, for any e_s."""
    system, e_s, Omega = _integrator(p)
    phi = min(p["u_max"], (1 + p["lam"]) * p["rho"] / p["h"])
    Phi = input_set(system, Omega, p["lam"], e_s=e_s)
    assert Phi.equals(cube(p["n"], phi), tol=1e-9 * max(1.0, phi))


@LIGHT
@given(integrator_params)
def test_theta1_closed_form(p):
    """Θ_1(Ω, Φ) is the box of half-width ρ + h·min(u_max, (1 + λ)ρ/h) about e_s."""
    system, e_s, Omega = _integrator(p)
    phi = min(p["u_max"], (1 + p["lam"]) * p["rho"] / p["h"])
    Phi = input_set(system, Omega, p["lam"], e_s=e_s)
    theta1 = controllable_set(system, Omega, 1, inputs=Phi)
    assert theta1.equals(cube(p["n"], p["rho"] + p["h"] * phi, e_s), tol=1e-9)


@LIGHT
@given(integrator_params, st.integers(1, 8), finite(0.01, 3.0))
def test_thetak_closed_form_clipped_by_E(p, k, gap):
    """Θ_k(Ω, U) = (box of half-width ρ + k h u_max about e_s) ∩ E, with E clipping it."""
    e_max = float(np.abs(p["e_s"][: p["n"]]).max()) + p["rho"] + gap
    system, e_s, Omega = _integrator(p, e_max=e_max)
    thetas = controllable_sets(system, Omega, k)
    assert len(thetas) == k
    for j, T in enumerate(thetas, start=1):
        w = p["rho"] + j * p["h"] * p["u_max"]
        expect = Polytope.box(np.maximum(e_s - w, -e_max), np.minimum(e_s + w, e_max))
        assert T.equals(expect, tol=1e-9 * max(1.0, e_max)), j
    assert controllable_set(system, Omega, k).equals(thetas[-1])


@HEAVY
@given(integrator_params.map(lambda p: {**p, "n": 2}))
def test_dm_closed_form(p):
    """d_m = h·min(u_max, (1 + λ)ρ/h), and its exact lower bound is below d_m² and close."""
    system, e_s, _ = _integrator(p)
    ds = desired_sets(system, e_s, p["rho"], p["lam"])
    d = p["h"] * min(p["u_max"], (1 + p["lam"]) * p["rho"] / p["h"])
    assert ds.d_m.d_m == pytest.approx(d, rel=1e-9, abs=1e-12)
    assert ds.omega.certified and ds.theta1_certified and ds.d_m.certified
    q = ds.d_m.d_m_sq_lower
    assert 0 < q <= Fraction(ds.d_m.d_m) ** 2 * (1 + Fraction(1, 10**12))
    assert math.sqrt(q) == pytest.approx(d, rel=1e-6)


@LIGHT
@given(integrator_params, st.integers(1, 12), finite(0.05, 0.95), st.data())
def test_min_steps_closed_form(p, k, frac, data):
    """min steps = ⌈(‖e0 − e_s‖∞ − ρ)/(h u_max)⌉, with a witness that re-checks exactly.

    ``e0`` is built at ∞-distance ``ρ + (k − 1 + frac)·h u_max`` from ``e_s`` along a random
    face of the box, so the answer is ``k`` and never on a rounding boundary.
    """
    n = p["n"]
    dist = p["rho"] + (k - 1 + frac) * p["h"] * p["u_max"]
    system, e_s, Omega = _integrator(p, e_max=2.0 + dist + 1.0)
    axis = data.draw(st.integers(0, n - 1))
    sign = data.draw(st.sampled_from([-1.0, 1.0]))
    other = np.array(data.draw(st.lists(finite(-1.0, 1.0), min_size=n, max_size=n)))
    e0 = e_s + dist * other
    e0[axis] = e_s[axis] + sign * dist
    ms = min_steps(system, Omega, e0)
    assert ms.steps == k == math.ceil((np.abs(e0 - e_s).max() - p["rho"]) / (p["h"] * p["u_max"]))
    assert ms.inputs_sequence.shape == (k, n)
    chk = exact.reach_check(
        system.A,
        system.B,
        e0,
        ms.inputs_sequence,
        system.U.A,
        system.U.b,
        system.E.A,
        system.E.b,
        Omega.A,
        Omega.b,
    )
    assert ms.certified and chk.ok, chk.detail


def test_min_steps_zero_inside_target():
    """A start inside the target needs no step, and an empty, certified sequence."""
    ms = min_steps(paper_system(), cube(2, 0.1, [0.4, 0.0]), [0.45, -0.05])
    assert ms.steps == 0 and ms.inputs_sequence.shape == (0, 2) and ms.certified


@LIGHT
@given(
    finite(0.05, 0.5),
    finite(0.5, 5.0),
    finite(0.1, 1.0),
    finite(0.05, 0.95),
    st.lists(finite(-2.0, 2.0), min_size=2, max_size=2),
)
def test_box_is_lambda_contractive_when_slack_allows(h, u_max, lam, q, e_s):
    """(1 − λ)ρ <= h u_max ⇒ the box of half-width ρ about e_s is its own maximal λ-CIS."""
    rho = min(5.0, q * h * u_max / (1 - lam)) if lam < 1 else 5.0 * q
    system = LinearSystem.integrator(h=h, u_max=u_max, e_max=50.0)
    res = small_lambda_cis(system, e_s, rho, lam)
    assert res.converged and res.iterations == 0
    assert res.set.equals(cube(2, rho, e_s), tol=1e-12)
    assert res.certified and res.lam_certified == Fraction(lam)
    assert recheck_cis(system, res).ok


@pytest.mark.parametrize(
    ("h", "u_max", "lam", "rho"),
    [
        (0.2, 0.5, 0.65, 1.0),  # r* = 0.2857…
        (0.1, 1.0, 0.5, 0.9),  # r* = 0.2
        (0.5, 0.2, 0.7, 1.0),  # r* = 0.333…
    ],
)
def test_box_too_large_shrinks_to_r_star(h, u_max, lam, rho):
    """(1 − λ)ρ > h u_max ⇒ the box is not λ-contractive; the maximal λ-CIS inside it is the
    box of half-width r* = h u_max/(1 − λ), reached within the fixpoint tolerance."""
    assert (1 - lam) * rho > h * u_max
    system = LinearSystem.integrator(h=h, u_max=u_max, e_max=50.0)
    e_s = np.array([0.3, -0.2])
    box = cube(2, rho, e_s)
    # not λ-contractive: even the best input at the worst vertex (full braking) misses
    Vx = exact.exact_vertices(box.A, box.b, box.vertices)
    W = -u_max * np.sign(to_floats(Vx) - e_s)
    assert not exact.lambda_cis_check(
        system.A, system.B, system.U.A, system.U.b, box.A, box.b, lam, e_s, Vx, W
    ).ok
    res = small_lambda_cis(system, e_s, rho, lam)
    r_star = h * u_max / (1 - lam)
    assert res.converged and res.iterations >= 3
    assert res.set.is_subset(box)
    assert cube(2, r_star, e_s).is_subset(res.set, tol=1e-12)  # maximal: contains r*'s box
    assert res.set.is_subset(cube(2, r_star + 1e-6, e_s))  # and not much more
    assert_certificate_sound(system, res)
    assert res.certified  # for λ(1 + O(1e-9)): the iterate is r* + O(tol/(1 − λ))


def test_box_is_a_cis_for_lambda_one():
    """λ = 1: any box about an equilibrium is control invariant (u = 0), at iteration 0."""
    system = LinearSystem.integrator(h=0.2, u_max=0.1, e_max=50.0)
    res = small_lambda_cis(system, [1.0, 2.0], 3.0, 1.0)
    assert res.converged and res.iterations == 0 and res.certified
    assert res.lam_certified <= 1  # λ = 1 is iterated as 1 − LAMBDA_ONE_MARGIN (documented)
    assert recheck_cis(system, res).ok


# ========================================================================== bad input


A2I, B01 = 2 * np.eye(2), 0.1 * np.eye(2)
EMPTY2 = Polytope.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [-1, -1, 1, 1])


def _unstable() -> LinearSystem:
    """A = 2I, B = 0.1I, U = box 0.1: (1, 0) would need u = (−10, 0), far outside U."""
    return LinearSystem(A2I, B01, cube(2, 0.1), cube(2, 5.0))


BAD_INPUT = [
    (
        "A not square",
        lambda: LinearSystem(np.ones((2, 3)), np.eye(2), cube(2, 1), cube(2, 1)),
        DimensionError,
        "A",
    ),
    (
        "B rows",
        lambda: LinearSystem(np.eye(2), np.eye(3), cube(3, 1), cube(2, 1)),
        DimensionError,
        "B",
    ),
    (
        "U dim",
        lambda: LinearSystem(np.eye(2), np.eye(2), cube(3, 1), cube(2, 1)),
        DimensionError,
        "U",
    ),
    (
        "E dim",
        lambda: LinearSystem(np.eye(2), np.eye(2), cube(2, 1), cube(3, 1)),
        DimensionError,
        "E",
    ),
    (
        "A NaN",
        lambda: LinearSystem(np.array([[1, np.nan], [0, 1]]), np.eye(2), cube(2, 1), cube(2, 1)),
        DimensionError,
        "A",
    ),
    (
        "B inf",
        lambda: LinearSystem(np.eye(2), np.array([[np.inf], [0]]), cube(1, 1), cube(2, 1)),
        DimensionError,
        "B",
    ),
    ("U empty", lambda: LinearSystem(np.eye(2), np.eye(2), EMPTY2, cube(2, 1)), EmptySetError, "U"),
    ("E empty", lambda: LinearSystem(np.eye(2), np.eye(2), cube(2, 1), EMPTY2), EmptySetError, "E"),
    ("h <= 0", lambda: LinearSystem.integrator(h=0.0, u_max=1.0, e_max=1.0), ParameterError, "h"),
    (
        "u_max NaN",
        lambda: LinearSystem.integrator(h=0.1, u_max=np.nan, e_max=1.0),
        DimensionError,
        "u_max",
    ),
    (
        "e_max <= 0",
        lambda: LinearSystem.integrator(h=0.1, u_max=1.0, e_max=[1.0, -1.0]),
        ParameterError,
        "e_max",
    ),
    ("lam = 0", lambda: lambda_contractive_set(paper_system(), lam=0.0), ParameterError, "lam"),
    ("lam > 1", lambda: small_lambda_cis(paper_system(), [0, 0], 0.1, 1.5), ParameterError, "lam"),
    ("lam < 0", lambda: input_set(paper_system(), cube(2, 0.1), -0.5), ParameterError, "lam"),
    ("lam NaN", lambda: desired_sets(paper_system(), [0, 0], 0.1, np.nan), DimensionError, "lam"),
    (
        "e_s no equilibrium",
        lambda: _unstable().equilibrium_input([1.0, 0.0]),
        InfeasibleError,
        "e_s",
    ),
    (
        "e_s no equilibrium (CIS)",
        lambda: lambda_contractive_set(_unstable(), lam=0.9, e_s=[1.0, 0.0]),
        InfeasibleError,
        "e_s",
    ),
    (
        "e_s no equilibrium (small CIS)",
        lambda: small_lambda_cis(_unstable(), [1.0, 0.0], 0.1, 0.5),
        InfeasibleError,
        "e_s",
    ),
    (
        "e_s no equilibrium (desired)",
        lambda: desired_sets(_unstable(), [1.0, 0.0], 0.1, 0.5),
        InfeasibleError,
        "e_s",
    ),
    (
        "e_s outside E",
        lambda: small_lambda_cis(paper_system(), [60.0, 0.0], 0.1, 0.5),
        InfeasibleError,
        "e_s",
    ),
    (
        "e_s outside X",
        lambda: lambda_contractive_set(paper_system(), X=cube(2, 1, [5, 5]), lam=0.5),
        InfeasibleError,
        "e_s",
    ),
    (
        "e_s length",
        lambda: small_lambda_cis(paper_system(), [0, 0, 0], 0.1, 0.5),
        DimensionError,
        "e_s",
    ),
    (
        "e_s NaN",
        lambda: input_set(paper_system(), cube(2, 0.1), 0.5, e_s=[np.nan, 0]),
        DimensionError,
        "e_s",
    ),
    ("rho <= 0", lambda: small_lambda_cis(paper_system(), [0, 0], 0.0, 0.5), ParameterError, "rho"),
    (
        "X dim",
        lambda: lambda_contractive_set(paper_system(), X=cube(3, 1), lam=0.5),
        DimensionError,
        "X",
    ),
    (
        "target outside E",
        lambda: controllable_sets(paper_system(), cube(2, 1, [50, 0]), 2),
        InfeasibleError,
        "target",
    ),
    ("target empty", lambda: controllable_sets(paper_system(), EMPTY2, 2), EmptySetError, "target"),
    (
        "target dim",
        lambda: controllable_set(paper_system(), cube(3, 1), 1),
        DimensionError,
        "target",
    ),
    ("K = 0", lambda: controllable_sets(paper_system(), cube(2, 1), 0), ParameterError, "K"),
    (
        "K fractional",
        lambda: controllable_sets(paper_system(), cube(2, 1), 1.5),
        ParameterError,
        "K",
    ),
    (
        "inputs dim",
        lambda: controllable_sets(paper_system(), cube(2, 1), 1, inputs=cube(3, 1)),
        DimensionError,
        "inputs",
    ),
    ("Pre X dim", lambda: pre(paper_system(), cube(3, 1)), DimensionError, "X"),
    (
        "e0 outside E",
        lambda: min_steps(paper_system(), cube(2, 0.1), [60.0, 0.0]),
        InfeasibleError,
        "e0",
    ),
    (
        "e0 unreachable in K",
        lambda: min_steps(paper_system(), cube(2, 0.1), [40.0, 0.0], K=3),
        InfeasibleError,
        "e0",
    ),
    (
        "e0 length",
        lambda: min_steps(paper_system(), cube(2, 0.1), [1.0, 0.0, 0.0]),
        DimensionError,
        "e0",
    ),
    (
        "e0 NaN",
        lambda: min_steps(paper_system(), cube(2, 0.1), [np.nan, 0.0]),
        DimensionError,
        "e0",
    ),
    ("Omega empty", lambda: input_set(paper_system(), EMPTY2, 0.5), EmptySetError, "Omega"),
    ("Omega dim", lambda: input_set(paper_system(), cube(3, 0.1), 0.5), DimensionError, "Omega"),
    (
        "Omega touches Θ_1",
        lambda: boundary_distance(cube(2, 0.1), cube(2, 0.1)),
        InfeasibleError,
        "omega",
    ),
    (
        "Omega leaves Θ_1",
        lambda: boundary_distance(cube(2, 0.1), cube(2, 0.1, [5, 5])),
        InfeasibleError,
        "omega",
    ),
    (
        "Omega dim (d_m)",
        lambda: boundary_distance(cube(3, 1), cube(2, 0.1)),
        DimensionError,
        "omega",
    ),
    ("empty (d_m)", lambda: boundary_distance(cube(2, 1), EMPTY2), EmptySetError, "omega"),
]


@pytest.mark.parametrize(
    ("call", "exc", "name"), [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT]
)
def test_bad_input_raises_named_error(call, exc, name):
    """Bad input raises a named segsets error (a ValueError) whose message names the argument."""
    with pytest.raises(exc) as info:
        call()
    err = info.value
    assert isinstance(err, SegsetsError) and isinstance(err, ValueError)
    named = [part.strip() for part in str(err).split(":")[0].split(",")]
    assert name in named, str(err)


def test_lambda_out_of_range_is_a_parameter_error():
    """λ = 1.5 is a parameter out of range, not a dimension problem."""
    with pytest.raises(SegsetsError, match="lam") as info:
        lambda_contractive_set(paper_system(), lam=1.5)
    assert isinstance(info.value, ParameterError), type(info.value).__name__


def test_empty_input_set_raises_for_square_B():
    """Φ(Ω) = ∅ is refused alike whatever the shape of B (here Ω is far from e_s = 0)."""
    Omega = cube(2, 0.1, [10.0, 10.0])
    one_input = LinearSystem(np.eye(2), np.array([[0.2], [0.2]]), cube(1, 2.5), cube(2, 50.0))
    with pytest.raises(EmptySetError, match="Phi"):
        input_set(one_input, Omega, 0.5)  # non-square B: refused
    try:
        Phi = input_set(paper_system(), Omega, 0.5)  # square B: returns ∅
    except EmptySetError:
        return
    raise AssertionError(f"input_set returned an empty Φ ({Phi.is_empty=}) instead of raising")


# ========================================================================== properties


@LIGHT
@given(
    any_systems(),
    star_polygons(),
    finite(0.0, 0.8),
    finite(0.0, 0.8),
    finite(0.0, 0.8),
    finite(0.0, 0.8),
)
def test_pre_is_monotone(system, X, a1, a2, b1, b2):
    """X ⊆ Y ⇒ Pre(X) ⊆ Pre(Y), with Y = X ⊕ [−a, b] (0 ∈ [−a, b], so X ⊆ Y)."""
    Y = X + Polytope.box([-a1, -a2], [b1, b2])
    assert X.is_subset(Y)
    PX, PY = pre(system, X), pre(system, Y)
    assert PX.is_subset(PY, tol=TOL)


@settings(deadline=None, max_examples=max(10, settings.default.max_examples // 3))
@given(
    any_systems(),
    star_polygons(),
    st.lists(st.lists(finite(-4.5, 4.5), min_size=2, max_size=2), min_size=8, max_size=8),
)
def test_pre_agrees_with_an_lp_membership_test(system, X, points):
    """e ∈ Pre(X) ∩ E iff some u ∈ U has A e + B u ∈ X (one scipy LP per point)."""
    P = pre(system, X)
    V = P.vertices
    for e in [np.array(p) for p in points] + ([V.mean(axis=0)] if len(V) else []):
        member = pre_member_lp(system, X, system.U, e)
        if member:
            assert P.contains(e, tol=TOL), e
        else:
            assert not P.contains(e, tol=-TOL), e


@HEAVY
@given(invariant_setups(), st.integers(1, 3))
def test_controllable_sets_nested_for_an_invariant_target(setup, K):
    """Ω control invariant (here u = u_s keeps it) ⇒ Ω ⊆ Θ_1 ⊆ Θ_2 ⊆ … ⊆ Θ_K."""
    system = setup_system(setup, 3 * setup["R"])
    Omega = setup["omega"]
    thetas = controllable_sets(system, Omega, K)
    chain = [Omega, *thetas]
    for inner, outer in pairwise(chain):
        assert inner.is_subset(outer, tol=TOL * max(1.0, setup["R"]))


@HEAVY
@given(invariant_setups(), finite(1.2, 2.5), finite(0.0, 1.0))
def test_lambda_cis_certificate_rechecks_exactly(setup, c, f):
    """Every certified λ-CIS re-checks exactly (exact vertices + the returned witnesses), and
    contains Ω, a λ-CIS inside X: the result is the maximal one."""
    lam = setup["s"] + f * (0.99 - setup["s"])
    e_s = setup["e_s"]
    system = setup_system(setup, 3 * setup["R"])
    X = setup["omega"].scale(c, about=e_s).bounding_box()
    res = lambda_contractive_set(system, X=X, lam=lam, e_s=e_s, max_iter=40)
    assert_certificate_sound(system, res)
    if res.converged:
        assert res.certified, res.note
        assert res.set.is_subset(X, tol=TOL) and res.set.is_subset(system.E, tol=TOL)
        assert setup["omega"].is_subset(res.set, tol=TOL * max(1.0, setup["R"]))
        assert system.U.contains(res.u_s)  # an equilibrium input (B may have a null space)
        np.testing.assert_allclose(system.step(e_s, res.u_s), e_s, atol=1e-9)


@LIGHT
@given(star_polygons(), star_polygons(r_lo=0.05, r_hi=0.8, center=0.0))
@example(  # found with 400 examples: Θ's rows 5 and 6 are 1.6e-8 from parallel; taking
    #         d_m over .minimal() (which dropped row 6 within GEOM_TOL) made it 3.4e-9 large
    Polytope.from_vertices(
        [
            [1.0, 0.0],
            [0.7071067811865476, 0.7071067811865475],
            [2.296212748401287e-17, 0.375],
            [-0.22097086912079608, 0.2209708691207961],
            [-0.5, 6.123233995736766e-17],
            [-0.7071067811865477, -0.7071067811865475],
            [-1.8369701987210297e-16, -1.0],
            [0.7071067811865474, -0.7071067811865477],
        ]
    ),
    Polytope.from_vertices(
        [
            [-0.5, 6.123233995736766e-17],
            [-0.35355339059327384, -0.35355339059327373],
            [-9.184850993605148e-17, -0.5],
            [0.3535533905932737, -0.35355339059327384],
            [0.5, 0.0],
            [0.3535533905932738, 0.35355339059327373],
            [2.296212748401287e-17, 0.375],
            [-0.22097088647580693, 0.22097085176578393],
        ]
    ),
)
def test_dm_equals_the_distance_from_sampled_boundary(Omega, P):
    """d_m ≤ dist(p, Ω) for sampled p ∈ ∂Θ, with equality at the closest point of the
    closest edge (found by shapely, independently); the exact bound is below d_m²."""
    theta = Omega + P  # P holds a disc around 0, so Ω lies in Θ's interior
    bd = boundary_distance(theta, Omega)
    om = shapely_polygon(Omega)
    s = np.linspace(0.0, 1.0, 41)
    samples, nearest = [], []
    for p, q in polygon_edges(theta):
        samples.append(p + s[:, None] * (q - p))
        edge = shapely.LineString([p, q])
        nearest.append(np.array(shapely.ops.nearest_points(edge, om)[0].coords[0]))
    samples = np.vstack(samples)
    dists = np.array([Omega.distance(x) for x in samples])
    assert bd.d_m <= dists.min() + 1e-12
    d_near = np.array([Omega.distance(x) for x in nearest])
    assert bd.d_m == pytest.approx(d_near.min(), abs=1e-9)
    assert bd.d_m == pytest.approx(
        shapely.LinearRing(np.asarray(theta.vertices)).distance(om), abs=1e-9
    )
    assert bd.certified and 0 < bd.d_m_sq_lower <= Fraction(bd.d_m) ** 2 * (1 + Fraction(1, 10**12))
    Vx = exact.exact_vertices(Omega.A, Omega.b, Omega.vertices)
    margin = exact.facet_margin_sq(theta.A, theta.b, Vx)
    assert margin.ok and margin.worst >= bd.d_m_sq_lower * (1 - Fraction(1, 10**12))


@HEAVY
@given(invariant_setups(), st.integers(1, 4), st.data())
def test_min_steps_witness_rechecks(setup, k, data):
    """An e0 built k steps backward from inside Ω (inputs inside U) needs at most k steps;
    the witness sequence re-checks exactly, and e0 is outside Θ_{steps−1}."""
    A, B, U, Omega = setup["A"], setup["B"], setup["U"], setup["omega"]
    m = B.shape[1]
    V = np.asarray(Omega.vertices)
    w = np.array(data.draw(st.lists(finite(0.1, 1.0), min_size=len(V), max_size=len(V))))
    e = (w / w.sum()) @ V
    lo, hi = U.vertices.min(axis=0), U.vertices.max(axis=0)
    states = [e]
    for _ in range(k):
        f = np.array(data.draw(st.lists(finite(0.05, 0.95), min_size=m, max_size=m)))
        e = np.linalg.solve(A, e - B @ (lo + f * (hi - lo)))
        states.append(e)
    e0 = states[-1]
    half = 2 * float(np.abs(np.array(states) - setup["e_s"]).max()) + 3 * setup["R"]
    system = setup_system(setup, half)
    ms = min_steps(system, Omega, e0, K=k)
    assert 0 <= ms.steps <= k
    chk = exact.reach_check(
        A,
        B,
        e0,
        ms.inputs_sequence.reshape(ms.steps, m),
        U.A,
        U.b,
        system.E.A,
        system.E.b,
        Omega.A,
        Omega.b,
    )
    assert chk.ok and ms.certified, chk.detail
    if ms.steps >= 2:
        before = controllable_set(system, Omega, ms.steps - 1)
        assert not before.contains(e0)
    elif ms.steps == 1:
        assert not Omega.contains(e0)


# ================================================================ non-trivial systems


def test_double_integrator_2d_cis_with_history():
    """The 2-D double integrator's maximal 0.9-CIS in the unit box: a few iterations, every
    iterate kept (Ω_0 = X ∩ E first, each inside the one before), certified exactly."""
    system = double_integrator_2d()
    res = lambda_contractive_set(system, lam=0.9, keep_history=True)
    assert res.converged and res.certified and res.iterations >= 3
    assert len(res.history) == res.iterations + 1
    assert res.history[0].equals(system.E)
    for earlier, later in pairwise(res.history):
        assert later.is_subset(earlier) and not earlier.is_subset(later)
    assert res.history[-1].equals(res.set)
    assert_certificate_sound(system, res)
    # the fixed point: Ω ⊆ Pre(λΩ), i.e. another step changes nothing
    assert res.set.is_subset(pre(system, res.set.scale(0.9)), tol=1e-9)


def test_rotation_system_cis():
    """Rotation by 0.3 rad with one input: maximal 0.9-CIS in E, several iterations, certified,
    witnesses in U; its controllable sets are nested."""
    system = rotation_system()
    res = lambda_contractive_set(system, lam=0.9)
    assert res.converged and res.certified and res.iterations >= 3
    assert_certificate_sound(system, res)
    assert res.set.is_subset(system.E)
    assert not system.E.is_subset(res.set)  # the input cannot hold the corners of E
    thetas = controllable_sets(system, res.set, 3)
    for inner, outer in pairwise([res.set, *thetas]):
        assert inner.is_subset(outer, tol=TOL)


def test_double_integrator_4d_cis_needs_several_iterations():
    """Two decoupled double integrators (h = 0.5, U = box 0.5, X = E = box 1, λ = 0.9): the
    maximal λ-CIS takes >= 3 iterations and its certificate re-checks exactly in 4-D."""
    system = double_integrator_4d()
    res = lambda_contractive_set(system, lam=0.9)
    assert res.converged and res.iterations >= 3 and res.certified
    assert_certificate_sound(system, res)
    assert res.vertices.shape[1] == 4 and res.witnesses.shape == (len(res.vertices), 2)


def test_unconverged_iteration_claims_nothing():
    """max_iter reached: converged=False, certified=False, no witnesses, a note saying so."""
    system = double_integrator_2d()
    res = lambda_contractive_set(system, lam=0.9, max_iter=1)
    assert not res.converged and not res.certified and res.lam_certified is None
    assert res.witnesses.shape == (0, 1) and "converge" in res.note
    assert res.iterations == 1


def test_lambda_one_is_certified_as_control_invariant():
    """λ = 1 (a plain CIS, the default λ): the maximal CIS's vertices need exactly extreme
    inputs, so an exact check of the maximal set itself could miss by 1e-16 with no room to
    enlarge λ. segsets iterates with λ = 1 − LAMBDA_ONE_MARGIN instead, so the returned set is
    control invariant *and certified*, a hair inside the maximal CIS, and its note says so."""
    for system in (double_integrator_2d(), rotation_system()):
        res = lambda_contractive_set(system)
        assert res.lam == 1.0 and res.converged and res.certified, res.note
        assert res.lam_certified <= 1 and recheck_cis(system, res).ok
        assert "λ = 1" in res.note


def test_cis_about_a_non_zero_equilibrium():
    """Rotation system about e_s = −(A − I)⁻¹ B u_s with u_s = 0.5: the certificate is about
    e_s (witnesses near u_s, not 0) and re-checks exactly."""
    system = rotation_system()
    u_s = np.array([0.5])
    e_s = -np.linalg.solve(system.A - np.eye(2), system.B @ u_s)
    res = small_lambda_cis(system, e_s, 0.5, 0.9)
    np.testing.assert_allclose(res.u_s, u_s, atol=1e-9)
    assert res.converged and res.certified
    assert res.set.contains(e_s) and res.set.is_subset(cube(2, 0.5, e_s))
    assert_certificate_sound(system, res)


DESIRED_CASES = {
    "paper leader": (paper_system, [0.0, 0.0], 0.1, 0.65),
    "paper follower": (paper_system, [0.4, 0.0], 0.1, 0.65),
    "rotation": (rotation_system, [0.0, 0.0], 0.3, 0.9),
    "double integrator": (double_integrator_2d, [0.0, 0.0], 0.3, 0.9),
}


@pytest.mark.parametrize("case", list(DESIRED_CASES))
def test_desired_sets_recheck_exactly(case):
    """desired_sets: Ω's λ-CIS certificate, Θ_1's one-step witnesses in Φ (for Θ_1 shrunk by
    1e-9, as the library does), Φ ⊆ U and d_m all re-check, d_m against shapely too."""
    make, e_s, rho, lam = DESIRED_CASES[case]
    system = make()
    ds = desired_sets(system, e_s, rho, lam)
    assert ds.omega.certified and ds.theta1_certified and ds.d_m.certified
    assert_certificate_sound(system, ds.omega)
    Om, Phi, T = ds.Omega, ds.phi, ds.theta1
    Vp = exact.exact_vertices(Phi.A, Phi.b, Phi.vertices)
    assert exact.subset_check(Vp, system.U.A, system.U.b).ok
    scale = max(1.0, float(np.abs(T.b).max()))
    T_in = Polytope.from_halfspaces(T.A, T.b - 1e-9 * scale)
    sys_phi = LinearSystem(system.A, system.B, Phi, system.E)
    for v in exact.exact_vertices(T_in.A, T_in.b, T_in.vertices):
        w = reach_inputs(sys_phi, Om, np.array([float(c) for c in v]), 1)
        chk = exact.reach_check(
            system.A, system.B, v, w, Phi.A, Phi.b, system.E.A, system.E.b, Om.A, Om.b
        )
        assert chk.ok, chk.detail
    d = shapely.LinearRing(np.asarray(T.vertices)).distance(shapely_polygon(Om))
    assert ds.d_m.d_m == pytest.approx(d, abs=1e-9)
    assert math.sqrt(ds.d_m.d_m_sq_lower) == pytest.approx(ds.d_m.d_m, rel=1e-6)
    assert Fraction(ds.d_m.d_m) ** 2 * (1 + Fraction(1, 10**12)) >= ds.d_m.d_m_sq_lower


def test_desired_sets_certified_when_phi_touches_U():
    """Rotation system, ρ = 1, λ = 0.95: Φ = U = [−1, 1] (the input saturates) and Θ_1 holds Ω
    in its interior (d_m = 0.05), so everything should certify."""
    system = rotation_system()
    ds = desired_sets(system, [0.0, 0.0], 1.0, 0.95)
    Vp = exact.exact_vertices(ds.phi.A, ds.phi.b, ds.phi.vertices)
    assert exact.subset_check(Vp, system.U.A, system.U.b).ok, "Φ ⊄ U exactly"
    assert ds.theta1_certified, ds.note
