"""Chernoff-bound Asynchronous Motion Smoothing (AMS): the statistics of Sec. IV.

The letter's Sec. IV was mostly lost in extraction; this module implements the
reconstruction described in ``docs/paper_notes.md``:

* the **deviation** of robot *i* at step *k*,
  ``δ̄_i[k] = ‖ē_i[k] − e_i[1|k−1]‖`` (measured error minus the one-step
  prediction made at *k − 1*) — :func:`deviation`;
* **windows** ``d = [δ̄[k−w+1], …, δ̄[k]]`` (oldest first) of the last *w*
  deviations — :func:`windows`, :func:`stack_windows`;
* their sample **mean and covariance**, estimated offline from nominal runs —
  :func:`estimate_window_stats`;
* the **statistic** ``χ = (d − μ̂)ᵀ M (d − μ̂)`` — :func:`chi_statistic`;
* the **Chernoff threshold**: for ``d − μ̂ ~ N(0, Σ)`` and
  ``0 < ζ < 1/(2 λ_max(MΣ))``,
  ``P[χ ≥ α] ≤ exp(−ζα) / √det(I − 2ζMΣ)``; the threshold
  ``α = min_ζ −(1/ζ) ln(γ √det(I − 2ζMΣ))`` makes that bound equal to γ —
  :func:`chernoff_threshold`;
* two further thresholds of the same statistic, selectable as ``threshold=``
  (:data:`THRESHOLD_METHODS`): the **exact** Gaussian (1 − γ)-quantile
  (:func:`exact_threshold`) — its P ≤ γ is a statement about Gaussian windows, claimed for
  the real deviations only where the calibration runs verify it
  (:meth:`AMSBounds.exact_verified`, :func:`check_threshold`) — and the **empirical**
  training-conditional threshold (:func:`pac_threshold`): false-trigger rate ≤ γ with
  probability ≥ 1 − δ over the calibration runs, no distributional assumption, refused
  (with the smallest γ supported) when the calibration is too small;
  :meth:`AMSBounds.claim` says in words what each one claims;
* the baselines of Table IV: a fixed heuristic threshold on δ̄
  (:data:`HEURISTIC_THRESHOLD`) and a mean-based Hoeffding threshold
  (:func:`hoeffding_threshold`);
* step-by-step **triggers** a simulator can call once per control step
  (:class:`DecentralisedChernoff`, :class:`CentralisedChernoff`,
  :class:`HeuristicTrigger`, :class:`HoeffdingTrigger`, :class:`AlwaysMeasured`);
  ``True`` for robot *i* means "feed the MPC the measured state of robot *i*
  this step", ``False`` means "feed it the prediction ``e_i[1|k−1]``";
* the **feed rule** of every trigger (``rule=``, :data:`AMS_RULES`): ``"paper"`` feeds the
  measurement only when the statistic fires; ``"capped"`` (the default) also feeds it
  whenever a robot has been fed ``max_predicted`` predictions in a row — the paper's rule
  can keep a small offset invisible for ever, the capped one provably cannot
  (``verification/test_ams_convergence_rule.py``);
* the offline **calibration** :func:`calibrate_from_deviations` and its result
  :class:`AMSBounds`, stored as JSON (:mod:`segsets.calibrate` makes the nominal runs);
* the **detection delay** D_t of Table IV, :func:`detection_delay`.

Conventions
-----------
* A window is ordered oldest first. A stacked (centralised) window is
  robot-major: ``[d_1, d_2, …, d_n]`` with each ``d_i`` of length *w*, so a
  block-diagonal weight ``diag(P, …, P)`` lines up with the robots.
* Every trigger fires on ``statistic ≥ threshold`` (the paper: "χ ≥ α generates
  triggers").
* Window-based triggers (Chernoff, Hoeffding) never fire until their window is
  full, i.e. during the first ``w − 1`` updates; their ``last_statistic`` is NaN
  then. A trigger does not clear its window when it fires, so one large
  perturbation keeps the statistic high for up to *w* steps (the persistence the
  paper describes for Fig. 4(c)).
* A covariance with no positive eigenvalue (Σ = 0, or ``MΣ = 0``) is refused by
  :func:`chernoff_threshold` with :class:`~segsets.errors.DimensionError`:
  χ ≡ 0 then, every α > 0 satisfies ``P[χ ≥ α] = 0 ≤ γ`` but α = 0 does not
  (``P[χ ≥ 0] = 1``), so the minimal threshold does not exist.
* Randomness enters only through an ``rng: numpy.random.Generator`` argument;
  nothing in this module draws random numbers itself.

Examples
--------
>>> import numpy as np
>>> thr = chernoff_threshold(np.eye(3), 0.01)
>>> round(thr.alpha, 4)
17.5013
>>> bool(abs(thr.alpha - np.trace(np.linalg.inv(np.eye(3) - 2 * thr.zeta * np.eye(3)))) < 1e-8)
True

Layout
------
The package splits along the ideas above; every name is re-exported here, so
``from segsets.ams import X`` works for each of them:

=========================  ===============================================================
module                     holds
=========================  ===============================================================
``ams.windows``            δ̄, windows d, μ̂ and Σ (:class:`WindowStats`), the statistic χ
``ams.chernoff``           the Chernoff threshold (the paper's), the exact Gaussian
                           quantile, Hoeffding's baseline
``ams.empirical``          the distribution-free (conformal, PAC) threshold and the
                           check of any threshold on the calibration runs
``ams.triggers``           the step-by-step triggers, feed rules, detection delay D_t
``ams.bounds_file``        :class:`AMSBounds` and its JSON file format
``ams.calibration``        :func:`calibrate_from_deviations`
``ams._checks``            argument checks shared by the above (private)
=========================  ===============================================================
"""

from __future__ import annotations

from segsets.ams._checks import (
    COV_TOL,
    BoolArray,
    FloatArray,
    _ArrayRecord,
    _as_float_array,
    _check_gamma,
    _check_tol,
    _check_window_length,
    _readonly,
    _spectrum,
    _symmetric_psd,
)
from segsets.ams.bounds_file import THRESHOLD_METHODS, AMSBounds
from segsets.ams.calibration import calibrate_from_deviations
from segsets.ams.chernoff import (
    EXACT_FP_MARGIN,
    EXACT_KAPPA,
    EXACT_MASS_RTOL,
    EXACT_MAX_TERMS,
    IDENTITY_RTOL,
    ChernoffThreshold,
    ExactThreshold,
    chernoff_tail_bound,
    chernoff_threshold,
    exact_threshold,
    hoeffding_threshold,
)
from segsets.ams.empirical import (
    DEFAULT_DELTA,
    ThresholdCheck,
    block_windows,
    check_threshold,
    conformal_min_windows,
    conformal_rank,
    empirical_threshold,
    pac_min_scores,
    pac_rank,
    pac_smallest_gamma,
    pac_threshold,
)
from segsets.ams.triggers import (
    AMS_RULES,
    DEFAULT_AMS_RULE,
    DEFAULT_MAX_PREDICTED,
    HEURISTIC_THRESHOLD,
    AlwaysMeasured,
    CentralisedChernoff,
    DecentralisedChernoff,
    HeuristicTrigger,
    HoeffdingTrigger,
    Trigger,
    detection_delay,
)
from segsets.ams.windows import (
    WindowStats,
    chi_statistic,
    deviation,
    estimate_window_stats,
    stack_windows,
    windows,
)

__all__ = [
    "AMS_RULES",
    "COV_TOL",
    "DEFAULT_AMS_RULE",
    "DEFAULT_DELTA",
    "DEFAULT_MAX_PREDICTED",
    "HEURISTIC_THRESHOLD",
    "IDENTITY_RTOL",
    "THRESHOLD_METHODS",
    "AMSBounds",
    "AlwaysMeasured",
    "CentralisedChernoff",
    "ChernoffThreshold",
    "DecentralisedChernoff",
    "ExactThreshold",
    "HeuristicTrigger",
    "HoeffdingTrigger",
    "ThresholdCheck",
    "Trigger",
    "WindowStats",
    "block_windows",
    "calibrate_from_deviations",
    "check_threshold",
    "chernoff_tail_bound",
    "chernoff_threshold",
    "chi_statistic",
    "conformal_min_windows",
    "conformal_rank",
    "detection_delay",
    "deviation",
    "empirical_threshold",
    "estimate_window_stats",
    "exact_threshold",
    "hoeffding_threshold",
    "pac_min_scores",
    "pac_rank",
    "pac_smallest_gamma",
    "pac_threshold",
    "stack_windows",
    "windows",
]

# private names other modules import from the old path (segsets.calibrate, tests)
_PRIVATE_REEXPORTS = (
    _ArrayRecord,
    _as_float_array,
    _check_gamma,
    _check_tol,
    _check_window_length,
    _readonly,
    _spectrum,
    _symmetric_psd,
    BoolArray,
    FloatArray,
    EXACT_FP_MARGIN,
    EXACT_KAPPA,
    EXACT_MASS_RTOL,
    EXACT_MAX_TERMS,
)
