"""Time segsets' polytope operations against the peers a user would otherwise pick.

Not a test: it prints a table. In one process it times the same operations on the same
input (the same H-representations, built once from fixed random points) in

* segsets (this package);
* ``polytope`` (tulip-control) — ``pip install polytope``;
* ``pytope`` — ``pip install pytope`` (needs ``pycddlib<3``, which builds against the
  system cddlib: ``apt-get install libcdd-dev libgmp-dev``).

Both peers are in the ``bench`` extra of ``pyproject.toml``; a peer that fails to import
is reported and skipped. Each timing is the median over ``--repeats`` runs of
``time.perf_counter`` (libraries take turns run by run; see :func:`time_interleaved`).
Every run starts from the same row arrays and builds its polytopes from them inside the
timed region, so no library reuses vertices cached by an earlier run and none hides work in
its constructor (segsets' ``from_halfspaces`` proves boundedness and, when that takes
qhull, keeps the vertices it found; the peers' constructors store the arrays). The ratio
is segsets / peer: below 1 means segsets is faster. Where a peer has no such operation the
row says how it was composed from that peer's own functions; where a peer's own function
fails on this Python/NumPy/SciPy, the cell says so. Each peer's answer is checked against
segsets' (volume of the result, or the boolean) and a mismatch is flagged with ``!``.

Run from the repository root::

    python benchmarks/sets.py            # full table
    python benchmarks/sets.py --quick    # fewer repeats
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import io
import platform
import statistics
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy
from scipy.spatial import ConvexHull, QhullError

from segsets import Polytope

# ------------------------------------------------------------------------- the inputs

SEED = 20240611


def hull_rows(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H-representation ``A x <= b`` of the hull of ``points`` (qhull, facets merged)."""
    eq = ConvexHull(points).equations
    A, b = eq[:, :-1], -eq[:, -1]
    keys = np.round(np.hstack([A, b[:, None]]), 9)
    _, idx = np.unique(keys, axis=0, return_index=True)
    idx.sort()
    return A[idx], b[idx]


def box_rows(half: np.ndarray | float, n: int) -> tuple[np.ndarray, np.ndarray]:
    h = np.broadcast_to(np.asarray(half, dtype=float), (n,))
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([h, h])


def make_inputs() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Rows of the test polytopes: random hulls (P big, Q small) in 2-D and 3-D."""
    rng = np.random.default_rng(SEED)
    out = {}
    for n in (2, 3):
        out[f"P{n}"] = hull_rows(rng.normal(size=(40, n)))
        out[f"Q{n}"] = hull_rows(0.25 * rng.normal(size=(12, n)))
    A, b = out["P3"]
    out["S3"] = (A, 0.5 * b)  # 0.5 P3 (P3 contains the origin): a subset of P3
    A, b = out["P2"]
    out["S2"] = (A, 0.5 * b)
    # The same 3-D sets moved away from the origin (segsets then takes the least-squares
    # point of A x = b as qhull's interior point), a long thin box away from the origin
    # (the same, at a slack ratio of 1e-4), and a hull squashed 1000× along z and moved,
    # whose least-squares point is outside it: segsets solves the Chebyshev LP (Clarabel).
    t = np.array([3.0, -2.0, 4.0])
    for key in ("P3", "Q3", "S3"):
        A, b = out[key]
        out[key + "o"] = (A, b + A @ t)
    A, b = box_rows(np.array([0.05, 500.0, 0.5]), 3)
    out["K3"] = (A, b + A @ np.array([10.0, 0.0, 0.0]))
    flat = np.random.default_rng(0).normal(size=(40, 3)) * np.array([1.0, 1.0, 1e-3])
    out["F3"] = hull_rows(flat + np.array([5.0, -3.0, 2.0]))
    out["P4"] = hull_rows(rng.normal(size=(12, 4)))  # small: FM pays one LP per row
    out["L6"] = lifted_rows()
    for n in (8, 9, 10):  # cubes, for the dimension where projection switches method
        out[f"C{n}"] = box_rows(1.0, n)
    for n in (2, 3):
        out[f"T{n}"] = tilted_rows(n, seed=3)
    return out


def tilted_rows(n: int, seed: int, eps: float = 2e-7, k: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The cube [-1, 1]^n plus ``k`` copies of its rows tilted and moved by about ``eps``.

    Rows this close to parallel are what the λ-CIS iteration produces (each Pre adds rows
    near the old ones). cddlib's floating-point arithmetic, which pytope uses, treats
    differences under its zero tolerance (about 1e-7 here) as zero and returns a wrong
    vertex set for most seeds: with seed 3, a volume of 2.0 instead of 4.0 in 2-D and 3.84
    instead of 8.0 in 3-D, with no error raised.
    """
    rng = np.random.default_rng(seed)
    A0 = np.vstack([np.eye(n), -np.eye(n)])
    T = A0[rng.integers(0, 2 * n, k)] + eps * rng.normal(size=(k, n))
    return np.vstack([A0, T]), np.concatenate([np.ones(2 * n), 1.0 + eps * rng.normal(size=k)])


def lifted_rows() -> tuple[np.ndarray, np.ndarray]:
    """The lifted ``(e, u)`` rows of ``sets.pre`` for a singular A (4-D e, 2-D u).

    A = I ⊗ [[1, 0.5], [0, 0]], B = I ⊗ [0.125, 0.5]ᵀ, X = E = cube 1, U = cube 0.5.
    """
    A = np.kron(np.eye(2), np.array([[1.0, 0.5], [0.0, 0.0]]))
    B = np.kron(np.eye(2), np.array([[0.125], [0.5]]))
    XA, Xb = box_rows(1.0, 4)
    UA, Ub = box_rows(0.5, 2)
    Al = np.vstack(
        [
            np.hstack([XA @ A, XA @ B]),
            np.hstack([np.zeros((4, 4)), UA]),
            np.hstack([XA, np.zeros((8, 2))]),
        ]
    )
    n = np.linalg.norm(Al, axis=1)
    bl = np.concatenate([Xb, Ub, Xb])
    return Al / n[:, None], bl / n


INPUTS = make_inputs()

#: Vertices from rows (H → V), the step inside every operation above: (label, input).
VERTEX_ROWS = (
    ("vertices 2-D, 6 rows", "Q2"),
    ("vertices 2-D, 12 rows", "P2"),
    ("vertices 3-D box, 6 rows", "K3"),
    ("vertices 3-D, 14 rows", "Q3"),
    ("vertices 3-D moved, 14 rows", "Q3o"),
    ("vertices 3-D flat, 30 rows", "F3"),
    ("vertices 3-D, 38 rows", "P3"),
    ("vertices 2-D, tilted rows", "T2"),
    ("vertices 3-D, tilted rows", "T3"),
)

#: Rows beyond the random sets about the origin: the same sets moved, and a thin box.
EXTRA_SUMS = (
    ("Minkowski sum 3-D moved", "P3o", "Q3o"),
    ("Minkowski sum 3-D thin box", "K3", "Q3o"),
    ("Minkowski sum 3-D flat hull", "F3", "Q3o"),
)
EXTRA_SUBSET = "subset test 3-D moved"

# The paper's leader: A = I, B = 0.2 I, U = box 2.5, E = box 50, Ω = box 0.5 around 0.
LEADER = {"h": 0.2, "u": 2.5, "e": 50.0, "omega": 0.5, "K": 40}

# ------------------------------------------------------------------------ the runners


@dataclass
class Op:
    """One timed operation of one library: ``setup()`` builds inputs, ``run(*inputs)``."""

    setup: Callable[[], tuple[Any, ...]]
    run: Callable[..., Any]
    answer: Callable[[Any], float | bool]  # volume of the result, or the boolean
    note: str = ""


@dataclass
class Library:
    name: str
    ops: dict[str, Op] = field(default_factory=dict)
    error: str = ""


def with_rows(R: Any) -> Any:
    """``R`` after its H-representation has been asked for (``R.A``): pytope's Minkowski
    sum and linear map return vertices only and compute rows on first access; segsets'
    results carry their rows already."""
    R.A  # noqa: B018 - the access is the point
    return R


def vol(V: np.ndarray) -> float:
    """Volume of conv(V); 0 for points with a flat hull (qhull then refuses them)."""
    V = np.asarray(V, dtype=float)
    if len(V) <= V.shape[1]:
        return 0.0
    try:
        return float(ConvexHull(V).volume)
    except QhullError:
        return 0.0


def leader_theta_segsets(
    Omega: Polytope,
    U: Polytope,
    E: Polytope,
    B: np.ndarray,
    K: int,
    controllable_sets: Callable[..., list[Polytope]] | None,
    system: Any,
) -> list[Polytope]:
    if controllable_sets is not None:
        return controllable_sets(system, Omega, K)
    BU = (-B) @ U
    out, T = [], Omega
    for _ in range(K):
        T = ((T + BU) & E).minimal()
        out.append(T)
    return out


def segsets_library() -> Library:
    lib = Library("segsets")
    P = Polytope.from_halfspaces

    def two(p: str, q: str) -> Callable[[], tuple[Polytope, Polytope]]:
        return lambda: (P(*INPUTS[p]), P(*INPUTS[q]))

    for n in (2, 3):
        lib.ops[f"Minkowski sum {n}-D"] = Op(
            two(f"P{n}", f"Q{n}"), lambda a, b: a + b, lambda R: R.volume()
        )
        lib.ops[f"Pontryagin difference {n}-D"] = Op(
            two(f"P{n}", f"Q{n}"), lambda a, b: a - b, lambda R: R.volume()
        )
        lib.ops[f"subset test {n}-D"] = Op(
            two(f"S{n}", f"P{n}"), lambda a, b: a <= b, lambda r: bool(r)
        )
    for label, p, q in EXTRA_SUMS:
        lib.ops[label] = Op(two(p, q), lambda a, b: a + b, lambda R: R.volume())
    lib.ops[EXTRA_SUBSET] = Op(two("S3o", "P3o"), lambda a, b: a <= b, lambda r: bool(r))
    lib.ops["projection 3-D → 2-D"] = Op(
        lambda: (P(*INPUTS["P3"]),), lambda a: a.project([0, 1]), lambda R: R.volume()
    )
    # "+ rows": the result's H-representation in hand (segsets' results always carry it)
    for n in (2, 3):
        lib.ops[f"Minkowski sum {n}-D + rows"] = Op(
            two(f"P{n}", f"Q{n}"), lambda a, b: with_rows(a + b), lambda R: R.volume()
        )
    lib.ops["projection 3-D → 2-D + rows"] = Op(
        lambda: (P(*INPUTS["P3"]),), lambda a: with_rows(a.project([0, 1])), lambda R: R.volume()
    )
    for label, key in VERTEX_ROWS:
        lib.ops[label] = Op(
            lambda key=key: (P(*INPUTS[key]),),
            lambda a: a.vertices,
            vol,
            "Polytope.from_halfspaces(A, b).vertices",
        )
    for key, label in (("P3", "3-D"), ("P4", "4-D"), ("L6", "6-D lifted")):
        for method, short in (("vertices", "vx"), ("fourier-motzkin", "FM")):
            lib.ops[f"proj {label} → 2-D {short}"] = Op(
                lambda key=key: (P(*INPUTS[key]),),
                lambda a, method=method: a.project([0, 1], method=method),
                lambda R: R.volume(),
                f"Polytope.project(method={method!r})",
            )
    for n in (8, 9, 10):
        for method, short in (("vertices", "vx"), ("fourier-motzkin", "FM")):
            lib.ops[f"proj cube {n}-D → {n - 2}-D {short}"] = Op(
                lambda n=n: (P(*INPUTS[f"C{n}"]),),
                lambda a, n=n, method=method: a.project(range(n - 2), method=method),
                lambda R: float(R.n_halfspaces),
                f"Polytope.project(method={method!r})",
            )

    try:
        from segsets.sets import LinearSystem, controllable_sets

        how = "segsets.sets.controllable_sets"
    except ImportError:
        LinearSystem, controllable_sets = None, None
        how = "recurrence with Polytope ops (segsets.sets not importable)"
    L = LEADER

    def theta_setup() -> tuple[Any, ...]:
        Omega = P(*box_rows(L["omega"], 2))
        U = P(*box_rows(L["u"], 2))
        E = P(*box_rows(L["e"], 2))
        B = L["h"] * np.eye(2)
        system = LinearSystem(np.eye(2), B, U, E) if LinearSystem is not None else None
        return Omega, U, E, B, L["K"], controllable_sets, system

    lib.ops["Θ_1…Θ_40 leader 2-D"] = Op(
        theta_setup, leader_theta_segsets, lambda Ts: Ts[-1].volume(), how
    )
    return lib


def tulip_library() -> Library:
    lib = Library("polytope")
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            import polytope as pc
    except Exception as exc:  # any import failure: report and skip
        lib.error = f"import failed: {type(exc).__name__}: {exc}"
        return lib

    def mk(key: str) -> Any:
        A, b = INPUTS[key]
        return pc.Polytope(A.copy(), b.copy())

    def two(p: str, q: str) -> Callable[[], tuple[Any, Any]]:
        return lambda: (mk(p), mk(q))

    def msum(a: Any, b: Any) -> Any:
        Va, Vb = pc.extreme(a), pc.extreme(b)
        return pc.qhull((Va[:, None, :] + Vb[None, :, :]).reshape(-1, Va.shape[1]))

    def pdiff(a: Any, b: Any) -> Any:
        Vb = pc.extreme(b)
        return pc.Polytope(a.A, a.b - (a.A @ Vb.T).max(axis=1))

    def pvol(R: Any) -> float:
        V = pc.extreme(R)
        return 0.0 if V is None else vol(V)

    composed_sum = "composed: qhull(extreme(P) ⊕ extreme(Q))"
    composed_diff = "composed: rows b − h_Q(a) from extreme(Q)"
    for n in (2, 3):
        lib.ops[f"Minkowski sum {n}-D"] = Op(two(f"P{n}", f"Q{n}"), msum, pvol, composed_sum)
        lib.ops[f"Pontryagin difference {n}-D"] = Op(
            two(f"P{n}", f"Q{n}"), pdiff, pvol, composed_diff
        )
        lib.ops[f"subset test {n}-D"] = Op(
            two(f"S{n}", f"P{n}"), lambda a, b: a <= b, lambda r: bool(r), "P <= Q (pc.is_subset)"
        )
    for label, p, q in EXTRA_SUMS:
        lib.ops[label] = Op(two(p, q), msum, pvol, composed_sum)
    lib.ops[EXTRA_SUBSET] = Op(
        two("S3o", "P3o"), lambda a, b: a <= b, lambda r: bool(r), "P <= Q (pc.is_subset)"
    )
    lib.ops["projection 3-D → 2-D"] = Op(
        lambda: (mk("P3"),),
        lambda a: pc.projection(a, [1, 2]),
        pvol,
        "pc.projection (Fourier–Motzkin)",
    )
    for n in (2, 3):
        lib.ops[f"Minkowski sum {n}-D + rows"] = Op(
            two(f"P{n}", f"Q{n}"), msum, pvol, composed_sum + " (rows come with it)"
        )
    lib.ops["projection 3-D → 2-D + rows"] = Op(
        lambda: (mk("P3"),),
        lambda a: pc.projection(a, [1, 2]),
        pvol,
        "pc.projection (rows come with it)",
    )
    for label, key in VERTEX_ROWS:
        lib.ops[label] = Op(
            lambda key=key: (mk(key),),
            pc.extreme,
            lambda V: 0.0 if V is None else vol(V),
            "pc.extreme(P)",
        )
    L = LEADER

    def theta_setup() -> tuple[Any, ...]:
        Omega = pc.Polytope(*box_rows(L["omega"], 2))
        U = pc.Polytope(*box_rows(L["u"], 2))
        E = pc.Polytope(*box_rows(L["e"], 2))
        return Omega, U, E

    def theta(Omega: Any, U: Any, E: Any) -> list[Any]:
        BU = pc.Polytope(U.A, U.b * L["h"])  # −B U = −0.2 U = 0.2 U (U symmetric)
        out, T = [], Omega
        for _ in range(L["K"]):
            T = msum(T, BU).intersect(E)
            out.append(T)
        return out

    lib.ops["Θ_1…Θ_40 leader 2-D"] = Op(
        theta_setup,
        theta,
        lambda Ts: pvol(Ts[-1]),
        "composed: qhull of vertex sums, then .intersect(E)",
    )
    return lib


def pytope_library() -> Library:
    lib = Library("pytope")
    try:
        import pytope

        pytope.Polytope(lb=(0.0, 0.0), ub=(1.0, 1.0)).V  # noqa: B018 - needs a working cdd
    except Exception as exc:  # any import failure: report and skip
        lib.error = f"import failed: {type(exc).__name__}: {exc}"
        return lib

    def mk(key: str) -> Any:
        A, b = INPUTS[key]
        return pytope.Polytope(A.copy(), b.copy())

    def two(p: str, q: str) -> Callable[[], tuple[Any, Any]]:
        return lambda: (mk(p), mk(q))

    def subset(a: Any, b: Any) -> bool:
        return bool(np.all(a.V @ b.A.T - b.b.ravel() <= 1e-9))

    def pvol(R: Any) -> float:
        return vol(R.V)

    for n in (2, 3):
        lib.ops[f"Minkowski sum {n}-D"] = Op(two(f"P{n}", f"Q{n}"), lambda a, b: a + b, pvol)
        lib.ops[f"Pontryagin difference {n}-D"] = Op(
            two(f"P{n}", f"Q{n}"), lambda a, b: a - b, pvol
        )
        lib.ops[f"subset test {n}-D"] = Op(
            two(f"S{n}", f"P{n}"),
            subset,
            lambda r: bool(r),
            "hand-written: vertices of P against rows of Q",
        )
    for label, p, q in EXTRA_SUMS:
        lib.ops[label] = Op(two(p, q), lambda a, b: a + b, pvol)
    lib.ops[EXTRA_SUBSET] = Op(
        two("S3o", "P3o"),
        subset,
        lambda r: bool(r),
        "hand-written: vertices of P against rows of Q",
    )
    proj = np.hstack([np.eye(2), np.zeros((2, 1))])
    lib.ops["projection 3-D → 2-D"] = Op(
        lambda: (mk("P3"),), lambda a: proj * a, pvol, "linear map [I 0] · P (vertex based)"
    )
    for n in (2, 3):
        lib.ops[f"Minkowski sum {n}-D + rows"] = Op(
            two(f"P{n}", f"Q{n}"),
            lambda a, b: with_rows(a + b),
            pvol,
            "P + Q returns vertices only (extreme points); .A then asks cddlib for the rows",
        )
    lib.ops["projection 3-D → 2-D + rows"] = Op(
        lambda: (mk("P3"),),
        lambda a: with_rows(proj * a),
        pvol,
        "[I 0] · P returns the mapped vertices only (not reduced); .A asks cddlib for rows",
    )
    for label, key in VERTEX_ROWS:
        lib.ops[label] = Op(
            lambda key=key: (mk(key),), lambda a: a.V, vol, "P.V (cddlib, floating point)"
        )
    L = LEADER

    def theta_setup() -> tuple[Any, ...]:
        return tuple(pytope.Polytope(*box_rows(L[k], 2)) for k in ("omega", "u", "e"))

    def theta(Omega: Any, U: Any, E: Any) -> list[Any]:
        BU = (-L["h"] * np.eye(2)) * U
        out, T = [], Omega
        for _ in range(L["K"]):
            T = (T + BU) & E
            out.append(T)
        return out

    lib.ops["Θ_1…Θ_40 leader 2-D"] = Op(
        theta_setup, theta, lambda Ts: pvol(Ts[-1]), "P + (−B)*U, then & E"
    )
    return lib


# ------------------------------------------------------------------------- timing


#: Operations faster than this get extra interleaved runs, up to FAST_RUNS in all.
FAST = 5e-3
FAST_RUNS = 101


def time_interleaved(ops: dict[str, Op], repeats: int) -> dict[str, Any]:
    """Median seconds and last result per library, or the exception its run raised.

    The libraries take turns, run by run, so that a change of machine load between them
    moves every column alike instead of one ratio. Each run builds its inputs from rows
    (timed). After ``repeats`` rounds, libraries whose median is under :data:`FAST` go on
    taking turns until each has :data:`FAST_RUNS` runs: a median of 15 sub-millisecond
    runs still moves by ±30 % on a shared host.
    """
    samples: dict[str, list[float]] = {k: [] for k in ops}
    results: dict[str, Any] = {}
    failed: dict[str, Exception] = {}

    def once(key: str) -> None:
        op = ops[key]
        t0 = time.perf_counter()
        results[key] = quiet(lambda: op.run(*op.setup()))
        samples[key].append(time.perf_counter() - t0)

    for _ in range(repeats):
        for key in ops:
            if key in failed:
                continue
            try:
                once(key)
            except Exception as exc:  # a peer's own function failed
                failed[key] = exc
    fast = [k for k in ops if k not in failed and statistics.median(samples[k]) < FAST]
    if fast:
        for _ in range(max(0, FAST_RUNS - repeats)):
            for key in fast:
                once(key)
    return {
        k: failed[k] if k in failed else (statistics.median(samples[k]), results[k]) for k in ops
    }


def quiet(fn: Callable[[], Any]) -> Any:
    """Run ``fn`` with the peers' prints and deprecation warnings swallowed."""
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        return fn()


def same_answer(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    return abs(a - b) <= 1e-6 * max(1.0, abs(a))


def _double_integrator(h: float, u_max: float) -> tuple[Any, Polytope]:
    """The 4-D double integrator (two axes), U = box u_max, X = {|p|, |v| <= 1}.

    h = 0.5, u_max = 0.5: the maximal 0.9-CIS needs 6 iterations (the goal row). h = 0.1,
    u_max = 1: h·u_max = 0.1 makes the contraction at the velocity bound marginal; the
    iteration adds 2 facets per axis per step and does not settle (shown for 10 iterations).
    """
    from segsets.sets import LinearSystem

    A = np.kron(np.eye(2), np.array([[1.0, h], [0.0, 1.0]]))
    B = np.kron(np.eye(2), np.array([[h * h / 2], [h]]))
    X = Polytope.cube(4, 1.0)
    return LinearSystem(A, B, Polytope.cube(2, u_max), X), X


def _lambda_cis_child(max_iter: int, h: float, u_max: float, out: Any) -> None:
    """Run the λ-CIS iteration in a child process; send back (seconds, summary or error)."""
    from segsets.sets import lambda_contractive_set

    system, X = _double_integrator(h, u_max)
    t0 = time.perf_counter()
    try:
        res = lambda_contractive_set(system, X=X, lam=0.9, max_iter=max_iter)
    except Exception as exc:  # report whatever stops it
        out.put(
            (
                time.perf_counter() - t0,
                f"raised {type(exc).__name__}: {str(exc).splitlines()[0][:100]}",
            )
        )
        return
    t = time.perf_counter() - t0
    out.put(
        (
            t,
            f"{res.iterations} iterations, converged={res.converged}, "
            f"certified={res.certified}, {res.set.n_halfspaces} facets, "
            f"{len(res.set.vertices)} vertices",
        )
    )


def lambda_cis_rows(budget: float) -> list[tuple[str, str, str]]:
    """The 4-D double integrator's maximal λ-CIS (λ = 0.9) with segsets, if sets.py has it.

    Each run goes to a child process that is stopped after ``budget`` seconds. Besides the
    full run (at most 200 iterations) a 10-iteration run shows the cost per iteration.
    """
    try:
        from segsets.sets import lambda_contractive_set  # noqa: F401
    except ImportError as exc:
        return [
            (
                "λ-CIS 4-D double integrator",
                "not run",
                f"segsets.sets.lambda_contractive_set not importable ({exc})",
            )
        ]
    import multiprocessing as mp

    rows = []
    ctx = mp.get_context("fork")
    for label, max_iter, h, u_max in (
        ("λ-CIS 4-D h=0.1, 10 iterations", 10, 0.1, 1.0),
        ("λ-CIS 4-D double integrator", 200, 0.5, 0.5),
    ):
        q = ctx.Queue()
        proc = ctx.Process(target=_lambda_cis_child, args=(max_iter, h, u_max, q))
        proc.start()
        proc.join(budget)
        if proc.is_alive():
            proc.terminate()
            proc.join()
            rows.append(
                (
                    label,
                    f">{1e3 * budget:.0f}",
                    f"not finished after {budget:.0f} s (max_iter={max_iter})",
                )
            )
            continue
        t, detail = q.get() if not q.empty() else (float("nan"), "child died")
        rows.append((label, f"{1e3 * t:.1f}", detail))
    return rows


#: Inputs of the breakdown below: the small sets where pytope's cddlib call is fastest.
STAGE_INPUTS = ("Q2", "P2", "K3", "Q3", "Q3o", "F3", "P3")


def cdd_generators(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """pycddlib 2's floating-point H → V of ``{x : A x <= b}``, as pytope calls it: rows
    ``[t, x]`` with ``t = 1`` for a vertex ``x`` and ``t = 0`` for a ray."""
    import cdd

    M = cdd.Matrix(np.hstack([b[:, None], -A]), number_type="float")
    M.rep_type = cdd.RepType.INEQUALITY
    return np.array(cdd.Polyhedron(M).get_generators())


def stage_ops(key: str) -> dict[str, Op] | None:
    """Vertices of ``INPUTS[key]`` taken apart: segsets whole, the engines alone, the checks.

    * ``segsets``: ``from_halfspaces(A, b).vertices``, as in the table above;
    * ``pytope``: ``Polytope(A, b).V`` (cddlib in floating point, unchecked);
    * ``qhull``: the engine segsets uses, alone: its interior point (the origin, the
      least-squares point or Clarabel's, found as segsets finds it) and the one hull call on
      the dual points (GEOS in 2-D), with the merging of qhull's triangulated copies;
    * ``cddlib``: pycddlib's H → V on the same rows, alone (what pytope calls);
    * ``checks``: what segsets does that neither engine does: input validation, unit rows,
      the boundedness proof at construction, and the test of every returned vertex
      (feasible, on n rows). The vertices tested are segsets' own.

    ``None`` when pytope or pycddlib 2 does not import.
    """
    from segsets._validate import as_matrix, as_vector
    from segsets.polytope import _bounded, _vertices

    try:
        import cdd
        import pytope

        cdd.Matrix  # noqa: B018 - the pycddlib 2 API, which pytope needs too
    except Exception:
        return None
    A, b = INPUTS[key]
    F = Polytope.from_halfspaces(A, b)
    An, bn, V = F.A, F.b, F.vertices

    def engine() -> Any:
        fresh = Polytope._trusted(An, bn, normalised=True)
        x0, s = _vertices._interior(fresh, solve=True)
        return _vertices._dual_hull_vertices(An, x0, s)

    def cddlib() -> np.ndarray:
        return cdd_generators(A, b)[:, 1:]

    def checks() -> Any:
        Am = as_matrix("A", A)
        Ar, br = _vertices._normalise(Am, as_vector("b", b, Am.shape[0]))
        return _bounded._bounded_certificate(Ar), _vertices._checked_vertices(V, Ar, br)

    none: Callable[[], tuple[Any, ...]] = tuple
    return {
        "segsets": Op(lambda: (Polytope.from_halfspaces(A, b),), lambda P: P.vertices, vol),
        "pytope": Op(lambda: (pytope.Polytope(A.copy(), b.copy()),), lambda P: P.V, vol),
        "qhull": Op(none, engine, vol),
        "cddlib": Op(none, cddlib, vol),
        "checks": Op(none, checks, lambda r: 0.0),
    }


def time_warm(op: Op, number: int = 200, repeat: int = 7) -> float:
    """Seconds per run of ``op`` in a tight loop: the least mean over ``repeat`` batches.

    Warm caches for every part alike, so that parts timed apart add up (interleaved runs,
    as in the table above, give each part a cold start of its own).
    """

    def batch() -> float:
        t0 = time.perf_counter()
        for _ in range(number):
            op.run(*op.setup())
        return (time.perf_counter() - t0) / number

    batch()
    return min(batch() for _ in range(repeat))


def stage_table() -> None:
    """Print where segsets' time goes on small sets, and the least time its checks allow.

    ``floor`` = checks + the faster engine: what segsets would take with no other work at
    all. Where ``floor / pytope`` exceeds 1, no implementation that keeps the checks can be
    as fast as pytope's unchecked call to cddlib on that input.
    """
    print(
        "\nWhere the time goes: vertices from rows, µs per run in a warm loop "
        "(least of 7 batches of 200)"
    )
    head = (
        f"{'input':<22} {'segsets':>8} {'pytope':>8} {'ratio':>6} "
        f"{'qhull':>8} {'cddlib':>8} {'checks':>8} {'floor':>8} {'floor/pytope':>12}"
    )
    print(head)
    print("-" * len(head))
    labels = {key: label for label, key in VERTEX_ROWS}
    for key in STAGE_INPUTS:
        ops = stage_ops(key)
        if ops is None:
            print("  (needs pytope and pycddlib 2: skipped)")
            return
        t = {k: 1e6 * quiet(lambda op=op: time_warm(op)) for k, op in ops.items()}
        floor = t["checks"] + min(t["qhull"], t["cddlib"])
        label = labels[key].removeprefix("vertices ")
        print(
            f"{label:<22} {t['segsets']:>8.0f} {t['pytope']:>8.0f} "
            f"{t['segsets'] / t['pytope']:>6.2f} {t['qhull']:>8.0f} {t['cddlib']:>8.0f} "
            f"{t['checks']:>8.0f} {floor:>8.0f} {floor / t['pytope']:>12.2f}"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=15, help="runs per timing (median)")
    ap.add_argument("--quick", action="store_true", help="3 repeats")
    ap.add_argument("--only", default="", help="run only rows whose name contains this")
    ap.add_argument(
        "--budget",
        type=float,
        default=60.0,
        help="seconds allowed to each λ-CIS run (a child process)",
    )
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else args.repeats

    libs = [segsets_library(), quiet(tulip_library), quiet(pytope_library)]
    ours, peers = libs[0], libs[1:]
    print(
        f"Python {platform.python_version()}, NumPy {np.__version__}, SciPy {scipy.__version__}"
        f"; median of {repeats} interleaved runs ({FAST_RUNS} where a library's median is "
        f"under {1e3 * FAST:.0f} ms); ratio = segsets / peer (< 1: segsets faster)"
    )
    for lib in peers:
        if lib.error:
            print(f"  {lib.name}: SKIPPED — {lib.error}")
        else:
            try:
                version = importlib.metadata.version(lib.name)
            except importlib.metadata.PackageNotFoundError:
                version = "?"
            print(f"  {lib.name} {version}")
    print()

    head = f"{'operation':<28} {'segsets ms':>10}"
    for lib in peers:
        head += f" {lib.name + ' ms':>12} {'ratio':>6}"
    head += "  goal: ≤ fastest peer"
    print(head)
    print("-" * len(head))
    notes: list[str] = []
    for name, op in ours.ops.items():
        if args.only and args.only not in name:
            continue
        runnable = {"segsets": op}
        runnable.update(
            {lib.name: lib.ops[name] for lib in peers if not lib.error and name in lib.ops}
        )
        timed = time_interleaved(runnable, repeats)
        if isinstance(timed["segsets"], Exception):
            raise timed["segsets"]
        t_ours, r_ours = timed["segsets"]
        a_ours = op.answer(r_ours)
        line = f"{name:<28} {1e3 * t_ours:>10.2f}"
        peer_times = []
        for lib in peers:
            pop = lib.ops.get(name)
            if lib.error or pop is None:
                line += f" {'—':>12} {'':>6}"
                continue
            try:
                got = timed[lib.name]
                if isinstance(got, Exception):
                    raise got
                t_peer, r_peer = got
                a_peer = quiet(lambda pop=pop, r_peer=r_peer: pop.answer(r_peer))
            except Exception as exc:  # the peer's own function failed
                line += f" {'failed':>12} {'':>6}"
                notes.append(
                    f"{lib.name} / {name}: failed — {type(exc).__name__}: "
                    f"{str(exc).splitlines()[0][:90]}"
                )
                continue
            flag = "" if same_answer(a_ours, a_peer) else "!"
            if flag:
                notes.append(
                    f"{lib.name} / {name}: answer {a_peer!r} differs from segsets' {a_ours!r}"
                )
            peer_times.append(t_peer)
            line += f" {1e3 * t_peer:>11.2f}{flag or ' '} {t_ours / t_peer:>6.2f}"
            if pop.note:
                notes.append(f"{lib.name} / {name}: {pop.note}")
        if name.startswith("Θ"):
            goal = "met" if t_ours < 0.020 else "NOT met"
            line += f"  < 20 ms: {goal}"
            if op.note:
                notes.append(f"segsets / {name}: {op.note}")
        if peer_times:
            ok = t_ours <= min(peer_times)
            line += f"  {'met' if ok else 'NOT met'} ({t_ours / min(peer_times):.2f}× fastest)"
        print(line)

    if not args.only or "λ" in args.only:
        for label, ms, detail in lambda_cis_rows(args.budget):
            goal = ""
            if label.endswith("integrator") and ms != "not run":
                ok = not ms.startswith(">") and float(ms) < 2000 and "converged=True" in detail
                goal = f"  < 2000 ms, converged: {'met' if ok else 'NOT met'}"
            print(f"{label:<28} {ms:>10}{goal}")
            notes.append(f"segsets / {label} (λ = 0.9): {detail}")
    if not args.only or "stages" in args.only:
        stage_table()
    if notes:
        print("\nnotes:")
        for n in notes:
            print(f"  {n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
