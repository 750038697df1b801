"""Sec. II's sets as values: bounded convex polytopes in any dimension and their algebra.

A :class:`Polytope` is an immutable, hashable value ``{x : A x <= b}`` whose rows are
normalised to unit Euclidean norm, so that a slack ``b_i - a_i x`` is a distance.
Vertices, the Chebyshev ball and emptiness are computed on first use and cached;
caches never change an answer. ``repr`` never solves an LP or enumerates vertices.

The H-representation is primary. Hulls come from :class:`scipy.spatial.ConvexHull`
(the 2-D dual hull of vertex enumeration: GEOS through shapely) and LPs from HiGHS
(:func:`scipy.optimize.linprog`).
qhull's convention ``[A, -b]`` (``A x - b <= 0``) is converted in exactly one place,
:func:`segsets.polytope._vertices._qhull_equations_to_hrep`.

Vertices of ``{x : A x <= b}`` come from one hull of the dual points ``a_i / s_i``, the rows
scaled by their slacks at an interior point. That point is found without an LP when it can
be: the origin, or the least-squares point of ``A x = b``
(:func:`~segsets.polytope._vertices._cheap_interior`); otherwise Clarabel solves the
Chebyshev LP for it, and HiGHS when that fails. Whatever the point, qhull's vertices are
accepted only when every row holds and every vertex lies on ``n`` rows
(:func:`~segsets.polytope._vertices._checked_vertices`); else the Chebyshev centre from
HiGHS and :class:`scipy.spatial.HalfspaceIntersection` are used. ``from_halfspaces`` proves
boundedness by a least-squares certificate
(:func:`~segsets.polytope._bounded._bounded_certificate`) before it falls back on qhull or
the Stiemke LP. Measured in ``benchmarks/sets.py``.

Operators are thin sugar over the named functions:

======================  ===========================================================
``P + Q``               :func:`minkowski_sum` (``P + v`` translates by a vector)
``P - Q``               :func:`pontryagin_difference`, ``{x : x + Q ⊆ P}`` — **not**
                        ``P + (-Q)``; ``P - v`` translates by ``-v``
``M @ P``               :func:`image` ``{M x : x ∈ P}``
``P.preimage(M)``       ``{x : M x ∈ P}``
``a * P``               scaling about the origin
``P & Q``               :func:`intersection`
``x in P``              membership (permissive by :data:`~segsets.tolerance.GEOM_TOL`)
``P <= Q``              :func:`is_subset` (permissive by the same tolerance)
======================  ===========================================================

``P | Q`` (a union is not convex), ``P < Q`` and ``bool(P)`` raise :class:`TypeError`.
A vector or factor of the wrong shape (``P + [1, 2, 3]`` on a 2-D set, ``P * [1, 2]``)
raises :class:`~segsets.errors.DimensionError` naming the dimensions.
``P == Q`` compares the stored representations exactly (cheap, hashable);
:meth:`Polytope.equals` compares the sets, within a tolerance.

Examples
--------
>>> from segsets import Polytope
>>> P = Polytope.box([-1, -1], [1, 1])
>>> P
Polytope(dim=2, halfspaces=4, vertices=4)
>>> P.vertices.shape
(4, 2)
>>> [0.5, 0.5] in P, [2, 0] in P
(True, False)
>>> Q = P + Polytope.box([-0.5, -0.5], [0.5, 0.5])
>>> float(Q.support([1, 0]))
1.5
>>> R = P - Polytope.box([-0.5, -0.5], [0.5, 0.5])
>>> round(R.volume(), 12)
1.0

The package's modules, one idea each: :mod:`~segsets.polytope._value` (the value and the
named functions), :mod:`~segsets.polytope._vertices` (vertex enumeration and hulls),
:mod:`~segsets.polytope._project` (projection), :mod:`~segsets.polytope._bounded`
(boundedness proofs) and :mod:`~segsets.polytope._solvers` (HiGHS and Clarabel).
"""

from __future__ import annotations

from segsets.polytope._solvers import _lp  # noqa: F401  (old path of segsets.sets' and tests' LP helper)
from segsets.polytope._value import (
    Ball,
    Polytope,
    _rebuild,  # noqa: F401  (old pickles name segsets.polytope._rebuild)
    cartesian_product,
    image,
    intersection,
    is_subset,
    minkowski_sum,
    pontryagin_difference,
)

__all__ = [
    "Ball",
    "Polytope",
    "cartesian_product",
    "image",
    "intersection",
    "is_subset",
    "minkowski_sum",
    "pontryagin_difference",
]
