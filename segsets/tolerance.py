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

import sys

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

# ----------------------------------------------------------------- runs and their metrics

#: Membership tolerance of "in Ω_e" / "in Θ_1" for logged closed-loop errors (permissive:
#: the QP solver meets the terminal constraint to ~1e-9). Used by :mod:`segsets.metrics`
#: (convergence steps), the simulator and the nominal runs of :mod:`segsets.bound`.
MEMBER_TOL: float = 1e-7

#: Tolerance of the collision counts N_c: a pair counts when closer than ``r_min − NC_TOL``,
#: so that a pair held at exactly r_min by an active constraint (to solver accuracy) is not.
NC_TOL: float = 1e-6

# ------------------------------------------------------------------------- the sets

#: For λ = 1 the λ-CIS iteration runs with λ = 1 − LAMBDA_ONE_MARGIN: the result is then
#: (1 − margin)-contractive, hence control invariant (see ``lambda_contractive_set``).
LAMBDA_ONE_MARGIN: float = 1e-7

#: Relative shrinks (times the size of Θ_1) tried, in order, when Θ_1's exact certificate
#: misses by rounding: its vertices need inputs on ∂Φ landing exactly on ∂Ω.
THETA1_SHRINKS: tuple[float, ...] = (1e-9, 1e-7, 1e-6, 1e-5)

#: Absolute size of ``e_s − A e_s`` below which ``u_s = 0`` is taken as the equilibrium
#: input (when 0 ∈ U) without solving for one.
EQUILIBRIUM_TOL: float = 1e-14

#: Default ``tol_hint`` of :func:`segsets.exact.exact_vertices`: the relative slack below
#: which a row counts as active at a float vertex hint. It only guides the search; no
#: verdict depends on it.
HINT_TOL: float = 1e-7

# ------------------------------------------------------------------------- the solvers

#: HiGHS's primal and dual feasibility tolerances for ``tight=True`` LPs (witnesses that an
#: exact checker re-verifies; HiGHS's defaults are 1e-7).
LP_TIGHT_TOL: float = 1e-10

#: Clarabel's gap (absolute and relative) and feasibility tolerances for the nearest-point
#: QP of :meth:`Polytope.project_point <segsets.polytope.Polytope.project_point>` in 3-D and up.
QP_TOL: float = 1e-12

# ------------------------------------------------- rounding inside the polytope algebra
# These decide what counts as rounding noise in quantities computed from unit rows; they
# are relative to the size of the data unless the docstring of the call says otherwise.

#: A row whose Euclidean norm is at most this is a zero row (``0 <= b``).
ZERO_ROW_TOL: float = 1e-14

#: Relative size below which a quantity computed from unit rows or vertices is rounding:
#: a zero coefficient or a duplicate direction (Fourier–Motzkin), parallel edges (2-D
#: Minkowski sums), coincident dual points and right turns (2-D vertex enumeration), and the
#: radius enlargement of the close-pair search in :mod:`segsets.metrics`.
ROUNDING_TOL: float = 1e-12

#: 64 units in the last place (relative): points this close to collinear, or distances this
#: close to equal, are one up to rounding (2-D dual hulls, nearest points on polygons).
ROUNDING_ULPS: float = 64 * sys.float_info.epsilon

#: Singular values (relative to the data's size where scaled) below this count as zero when
#: a rank is taken: the affine hull of a flat set, the vertices spanning a facet.
RANK_TOL: float = 1e-9

#: Relative margin by which a float test that *proves* something must pass: the rows'
#: angular gap below π and the least-squares certificate of boundedness, the origin inside
#: the dual hull. Closer calls are handed to an LP. The MPC drops a state row as implied
#: only when its support falls short of ``b_i`` by this times ``max(1, max|b|)``.
PROOF_MARGIN: float = 1e-9

#: A square matrix whose 2-norm condition number is at least this is treated as singular:
#: images and preimages then go through vertices or projections instead of its inverse.
COND_MAX: float = 1e10

#: The least-squares boundedness certificate is not attempted when ``‖(AᵀA)⁻¹‖_F ·
#: trace(AᵀA)`` (a bound on the Gram matrix's condition number) exceeds this: the LP decides.
GRAM_COND_MAX: float = 1e12

#: A point found without an LP is used as qhull's interior point when its least slack
#: exceeds FLAT_TOL and is at least this fraction of its largest. A long thin box about its
#: centre has a ratio of (width / length) and qhull's vertices from there are exact to
#: ~1e-13 (measured down to 2e-8); whatever the ratio, the vertices qhull returns are
#: accepted only after every row is checked, and the LPs are used otherwise.
CHEAP_INTERIOR_RATIO: float = 1e-8

# ------------------------------------------------------ the convergence bounds (bound.py)

#: Relative tightening (times the size of E, or of Θ_N's offsets) of the constraints of the
#: witness plans of :mod:`segsets.bound`: U, E, Ω and Φ are shrunk by it so that a plan met
#: to the solver's accuracy still passes the exact re-check (about 1e-6).
WITNESS_TIGHTEN: float = 1e3 * CERT_MARGIN

#: Relative outward padding of each reachable set of :func:`segsets.bound.certify_relocations`
#: (the sets are propagated in floating point; see ``RELOCATION_ASSUMPTIONS``).
PROPAGATION_PAD: float = 1e-9

#: Relative half-width (times ``max(1, ‖e0‖_∞)``) of the tiny box that stands for the start
#: {e0} in :func:`segsets.bound.certify_relocations` (a full-dimensional set to propagate).
START_BOX: float = 1e-9

#: Two rows ``(a, b)`` of a float hull (unit normals) count as one facet of a value-ladder
#: level when neither ``a`` nor ``b`` differ by more than this (absolute).
FACET_MERGE_TOL: float = 1e-9

#: The last sample of V* along a ray of the value ladder stays this fraction (relative) of
#: the ray's length inside the tightened Θ_N, where the witness problem is still feasible.
RAY_SAMPLE_BACKOFF: float = 1e-6

# -------------------------------------------------------------- pairs and formations

#: Relative enlargement of the k-d tree search radius of :mod:`segsets.collision`, so that
#: no pair strictly closer than ``r`` by :func:`math.dist` is missed because the tree
#: rounds differently.
SEARCH_SLACK: float = 1e-9

#: Smallest search radius of that k-d tree: below it squared distances underflow.
SEARCH_FLOOR: float = 1e-150

#: Weight matrices Q, R count as symmetric when ``|M − Mᵀ| <= MATRIX_TOL`` (absolute), and
#: as positive semi-definite when no eigenvalue is below ``−MATRIX_TOL``. The MPC's weights
#: use it relative to ``max(1, max|M|)``: asymmetry and the definiteness floor of R scale
#: with the matrix.
MATRIX_TOL: float = 1e-12

#: Lengths of formation files (slot spacing ``2 r sin(π/n_f)`` and ``r`` against r_min)
#: that fall short of r_min by at most this (absolute) are rounding, not a violation.
LENGTH_TOL: float = 1e-12

#: Slot coordinates below ``SLOT_ZERO · r`` are set to 0 (``cos(π/2)`` is 6e-17, not 0).
SLOT_ZERO: float = 1e-15

#: Added to a float quotient before :func:`math.floor` when it should be an integer
#: (the number of followers that fit around a leader; the IR-SIM substeps in a time span).
FLOOR_SLACK: float = 1e-9

# ---- the closed loop (segsets.sim)

#: A leader's goal is an equilibrium of x⁺ = A x + B u when the least-squares input leaves a
#: residual below this times max(1, |goal|) (it is an exact solve of a small system).
EQUILIBRIUM_RESIDUAL: float = 1e-9

#: |det B| below this means B is not invertible, so the safe scheme (which needs a robot to
#: be able to follow its committed path) is refused.
INVERTIBLE_DET_TOL: float = 1e-12

#: A safe-scheme row counts as violated by a plan when it misses by more than this (the rows
#: carry SAFETY_MARGIN already, so the exact certificate still holds).
ROW_TOL: float = 1e-9

#: Relative and absolute padding of the reach bound that prunes safe-scheme rows a new plan
#: cannot violate (the bound is exact; the pad absorbs the rounding of its float product).
REACH_PAD: float = 1e-9

# ------------------------------------------------------------------ the MPC (segsets.mpc)

#: Agreement of the fast path's applied input with ``problem.solve()`` required at build
#: (absolute, input units): the Clarabel fast path is checked against cvxpy once per
#: controller; both meet the constraints to ~1e-9, so 1e-6 leaves room for their tie-breaks.
FAST_PATH_CHECK_TOL: float = 1e-6

#: Agreement of the affine data map (parameters → conic data) with cvxpy's
#: ``get_problem_data`` required at build: the map is linear algebra on the same numbers,
#: so only rounding separates them.
DATA_MAP_TOL: float = 1e-12

#: Clarabel's ``tol_gap_abs``, ``tol_gap_rel`` and ``tol_feas`` (the MPC's ``solver_tol``
#: default): tight enough that the applied inputs of both paths agree to FAST_PATH_CHECK_TOL.
SOLVER_TOL: float = 1e-9

#: The error dynamics' ``A`` with a 2-norm condition number above this is not inverted when
#: the MPC prunes implied state rows (``A^{-k}`` would be inaccurate): every row is kept,
#: which is always correct, only larger.
PRUNE_COND_MAX: float = 1e8

#: A nonzero entry of a set's row counts as ±1 when it is within this of 1 (absolute), when
#: the MPC reads the set as an axis-aligned box (projection by clipping, DAQP's simple
#: bounds); rows are unit-normalised, so a unit row's entry is 1 to rounding.
UNIT_ENTRY_TOL: float = 1e-15

#: Primal feasibility tolerance given to DAQP (its default is 1e-6; the Clarabel path meets
#: constraints to ~1e-9, and the applied inputs must agree to 1e-6).
DAQP_PRIMAL_TOL: float = 1e-9

#: Relative weight of the tie-break ``ε‖U‖²`` that makes the set cost's Hessian definite for
#: DAQP (ε = this × max diag H; see :class:`segsets.mpc._DaqpPath`). 1e-9 and 1e-8 left
#: DAQP short of its optimality test on some instances of the paper's leader; 1e-7 moved the
#: applied input by < 1e-7 and the value by < 1e-7 relative on 300 of them.
DAQP_TIKHONOV: float = 1e-7

#: The condensed Hessian counts as singular (and gets the DAQP_TIKHONOV tie-break) when its
#: smallest eigenvalue is at most this times ``max(1, largest)``.
DAQP_SINGULAR_RTOL: float = 1e-10

#: After the tie-break, a smallest eigenvalue at most this times the largest means the cost
#: is flat beyond U too (Q singular): that controller is left to Clarabel.
DAQP_FLAT_RTOL: float = 1e-12

#: A constraint counts as active at the warm-start point when its slack is below this
#: (relative to max(1, |bound|)); only used to pick DAQP's initial working set.
WARM_ACTIVE_TOL: float = 1e-7

#: Entries of a unit row below this count as zero when a set is read as a box for DAQP's
#: simple bounds (sets built by segsets.sets carry rounding like 4e-17 in their zeros; the
#: bound then moves by at most this times the set's extent, far below DAQP_PRIMAL_TOL).
BOX_ROW_TOL: float = 1e-14

#: Bound that DAQP treats as infinite (its ``DAQP_INF``): not a tolerance but a solver
#: constant, kept here so that the MPC holds no bare threshold.
DAQP_INF: float = 1e30

# ------------------------------------------------------- the AMS trigger (segsets.ams)

#: Relative tolerance of the symmetry and PSD checks on Σ and M: an entry of
#: ``Σ − Σᵀ`` or a negative eigenvalue up to ``COV_TOL · max|·|`` is accepted as
#: rounding (permissive; the matrix is then symmetrised and clipped to PSD).
COV_TOL: float = 1e-9

#: Relative tolerance of the optimality identity ``α = tr(MΣ(I − 2ζ*MΣ)⁻¹)``
#: checked after the bounded minimisation; beyond it ζ* is refined by root finding.
IDENTITY_RTOL: float = 1e-9

#: Absolute tolerance (in ``t = 2ζλ_max ∈ (0, 1)``) of the bounded minimisation of the
#: Chernoff bound over ζ: far below what moves α at double precision.
CHERNOFF_XATOL: float = 1e-13

#: Absolute tolerance (in the same ``t``) of the root finding that refines ζ* or solves for
#: it; ``rtol`` is set to 4 machine epsilons alongside.
ROOT_XTOL: float = 1e-15

#: The refined ζ* replaces the minimiser's when its α is no larger than the minimiser's by
#: more than this (relative): one ulp-scale allowance, so a tie goes to the refined point.
REFINE_ACCEPT_RTOL: float = 1e-15

#: Ruben series: stop once the neglected mixture mass is below ``EXACT_MASS_RTOL · γ``.
EXACT_MASS_RTOL: float = 1e-4

#: Absolute allowance for floating-point rounding added to every upper tail bound of
#: :func:`segsets.ams.exact_threshold` (the χ² survival functions and the series sum are
#: evaluated in double precision with relative error far below this at the γ used here,
#: γ >= 1e-8).
EXACT_FP_MARGIN: float = 1e-12

#: Default relative accuracy of the two root searches of :func:`segsets.ams.exact_threshold`
#: (its ``rtol``; the series' own gap comes on top, reported as ``rel_gap``).
EXACT_RTOL: float = 1e-6

# ---- robots, fleets and reports

#: How far (m) a fleet's look-ahead points may be from the formation's starts at reset.
START_TOL: float = 1e-6

#: A command whose scale factor is below ``1 − LIMIT_SLACK`` counts as "a limit bound"
#: (the budget is met to rounding, so a factor of 1 − 1e-16 is not a binding limit).
LIMIT_SLACK: float = 1e-9

#: Floor of a denominator that is a duration in seconds (a share of time spent in solves),
#: so that an empty run divides by a tiny positive number instead of zero.
DURATION_FLOOR: float = 1e-12
