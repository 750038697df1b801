"""The one tolerance policy of segsets.

Every numeric predicate takes ``tol=`` keyword-only and defaults to one of the
values here. Each predicate's docstring says which way its tolerance errs:

* membership and containment *queries* (``x in P``, ``P <= Q``) are
  **permissive**: they answer ``True`` when the violation is at most ``tol``;
* *safety claims* (certificates, ``certified=True``) never rely on a tolerance:
  they are re-checked in exact rational arithmetic by :mod:`segsets.exact`, and
  when a float result misses by rounding it is shrunk by :data:`CERT_MARGIN` and
  checked again.

Rows of every H-representation are normalised to unit Euclidean norm, so a
slack ``b_i - a_i x`` is a distance and one absolute tolerance fits all rows.
"""

from __future__ import annotations

#: Default absolute tolerance of geometric predicates (distances, in the units of the set).
GEOM_TOL: float = 1e-9

#: Tolerance below which a Chebyshev radius counts as zero (the set is flat or a point).
FLAT_TOL: float = 1e-9

#: Relative margin by which a float result is shrunk before an exact re-check.
CERT_MARGIN: float = 1e-9

#: Tolerance used to detect that a set iteration (``Ω ← Ω ∩ Pre(Ω)``) has converged.
FIXPOINT_TOL: float = 1e-9

#: Margin (relative and absolute) added to r_min and to obstacle clearances in the
#: constraints of the safe avoidance scheme, so that a plan met to the solver's accuracy
#: still passes the exact safety certificate at the bare r_min (1 µm for metres).
SAFETY_MARGIN: float = 1e-6
