"""The Chernoff threshold of the paper, the exact Gaussian quantile, and Hoeffding's baseline."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq, minimize_scalar

from segsets.ams._checks import (
    COV_TOL,
    FloatArray,
    _ArrayRecord,
    _as_float_array,
    _check_gamma,
    _check_tol,
    _check_window_length,
    _finite_alpha,
    _readonly,
    _spectrum,
)
from segsets.errors import DimensionError, ParameterError
from segsets.tolerance import (
    CHERNOFF_XATOL,
    EXACT_FP_MARGIN,
    EXACT_MASS_RTOL,
    EXACT_RTOL,
    IDENTITY_RTOL,
    REFINE_ACCEPT_RTOL,
    ROOT_XTOL,
)

__all__ = [
    "IDENTITY_RTOL",
    "ChernoffThreshold",
    "ExactThreshold",
    "chernoff_tail_bound",
    "chernoff_threshold",
    "exact_threshold",
    "hoeffding_threshold",
]


# --------------------------------------------------------------------------- Chernoff threshold


@dataclass(frozen=True, eq=False)
class ChernoffThreshold(_ArrayRecord):
    """Result of :func:`chernoff_threshold`.

    Attributes
    ----------
    alpha : float
        Threshold α: ``exp(−ζα)/√det(I − 2ζMΣ) = γ`` at ``ζ = zeta``, so
        ``P[χ ≥ alpha] ≤ gamma`` for Gaussian windows.
    zeta : float
        Minimiser ζ* in ``(0, 1/(2 λ_max))``.
    gamma : float
        Tail probability γ.
    eigenvalues : numpy.ndarray
        Eigenvalues of ``MΣ`` (those of ``M^{1/2} Σ M^{1/2}``), descending, clipped at 0.
    t : float
        ``ζ* · 2 λ_max`` in ``(0, 1)``: how close ζ* sits to the pole.
    identity_residual : float
        ``|α − tr(MΣ(I − 2ζ*MΣ)⁻¹)| / α`` at the returned ζ*.
    refined : bool
        Whether the bounded minimisation missed :data:`IDENTITY_RTOL` and ζ* was
        refined by root finding on the optimality condition.
    """

    alpha: float
    zeta: float
    gamma: float
    eigenvalues: FloatArray
    t: float
    identity_residual: float
    refined: bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "eigenvalues", _readonly(self.eigenvalues))

    @property
    def lambda_max(self) -> float:
        """Largest eigenvalue of ``MΣ``."""
        return float(self.eigenvalues[0])

    @property
    def trace(self) -> float:
        """``tr(MΣ) = E[χ]``."""
        return float(self.eigenvalues.sum())


def _alpha_of_t(t: float, nu: FloatArray, two_L: float, lam_max: float) -> float:
    """Chernoff objective ``α(ζ)`` with ``ζ = t/(2λ_max)`` and ``ν = λ/λ_max``."""
    if not 0.0 < t < 1.0:
        return math.inf
    return lam_max * (two_L - float(np.sum(np.log1p(-t * nu)))) / t


def _trace_identity(t: float, nu: FloatArray, lam_max: float) -> float:
    """``tr(MΣ(I − 2ζMΣ)⁻¹) = λ_max Σ ν/(1 − tν)``."""
    return lam_max * float(np.sum(nu / (1.0 - t * nu)))


def chernoff_threshold(
    Sigma: ArrayLike, gamma: float, *, M: ArrayLike | None = None, tol: float = COV_TOL
) -> ChernoffThreshold:
    """Chernoff threshold α for the Gaussian quadratic form ``χ = dᵀ M d``, ``d ~ N(0, Σ)``.

    For ``0 < ζ < 1/(2 λ_max(MΣ))`` the moment generating function gives
    ``P[χ ≥ α] ≤ exp(−ζα) / √det(I − 2ζMΣ)``. Setting the bound to γ and
    minimising over ζ,

        α = min_ζ −(1/ζ) ln(γ √det(I − 2ζMΣ)),

    a smooth, unimodal problem whose minimiser satisfies
    ``α = tr(MΣ(I − 2ζ*MΣ)⁻¹)``. The log-determinant is evaluated as
    ``Σ_i log1p(−2ζλ_i)`` over the eigenvalues λ_i of ``M^{1/2} Σ M^{1/2}``; ζ is
    searched as ``ζ = t/(2λ_max)``, ``t ∈ (0, 1)``, by
    ``scipy.optimize.minimize_scalar(method="bounded")``, then the identity is
    checked and, if it misses :data:`IDENTITY_RTOL`, ζ* is refined by a root
    search on it. The returned α is the objective at the returned ζ, so it is a
    valid threshold even if ζ were slightly suboptimal (it errs conservative).

    Parameters
    ----------
    Sigma : array_like, shape (d, d)
        Covariance Σ of the centred window; symmetric PSD within ``tol``.
    gamma : float
        Tail probability γ in (0, 1).
    M : array_like, shape (d, d), optional, keyword-only
        Symmetric PSD weight; the identity when omitted.
    tol : float, keyword-only
        Relative tolerance of the symmetry/PSD checks (:data:`COV_TOL`).

    Returns
    -------
    ChernoffThreshold

    Raises
    ------
    DimensionError
        Σ not square, not symmetric, not PSD or not finite; M of another shape or
        not PSD; or ``MΣ`` has no positive eigenvalue (χ ≡ 0: every α > 0 is valid
        but none is minimal, so no threshold is returned).
    ParameterError
        γ not a number in (0, 1); ``tol`` not in [0, 1); an eigenvalue or α beyond
        double precision.

    Examples
    --------
    >>> thr = chernoff_threshold([[1.0]], 0.01)   # χ = z², z ~ N(0, 1)
    >>> round(thr.alpha, 4)
    12.7564
    >>> round(chernoff_threshold([[4.0]], 0.01).alpha / thr.alpha, 12)  # α is 1-homogeneous in Σ
    4.0
    """
    g = _check_gamma(gamma)
    lam = _spectrum(Sigma, M, tol)
    lam_max = float(lam[0])
    if not lam_max > 0.0:
        raise DimensionError(
            "M Σ has no positive eigenvalue (Σ = 0 or M annihilates it): χ ≡ 0, "
            "every α > 0 satisfies the bound and no minimal threshold exists"
        )
    nu = lam / lam_max
    nu[0] = 1.0
    two_L = -2.0 * math.log(g)

    # solved for MΣ/λ_max (α is 1-homogeneous in Σ), scaled back at the end, so that
    # no intermediate overflows for Σ near the double range
    def objective(t: float) -> float:
        return _alpha_of_t(t, nu, two_L, 1.0)

    res = minimize_scalar(
        objective,
        bounds=(0.0, 1.0),
        method="bounded",
        options={"xatol": CHERNOFF_XATOL, "maxiter": 1000},
    )
    t = float(res.x)
    alpha = objective(t)
    resid = abs(alpha - _trace_identity(t, nu, 1.0)) / alpha
    refined = False
    if not resid <= IDENTITY_RTOL:
        t_ref = _refine_t(nu, two_L, 1.0, t)
        a_ref = objective(t_ref)
        if a_ref <= alpha * (1.0 + REFINE_ACCEPT_RTOL):
            t, alpha = t_ref, a_ref
            resid = abs(alpha - _trace_identity(t, nu, 1.0)) / alpha
        refined = True
    with np.errstate(over="ignore"):
        alpha = float(alpha) * lam_max
    return ChernoffThreshold(
        alpha=_finite_alpha(alpha),
        zeta=t / (2.0 * lam_max),
        gamma=g,
        eigenvalues=lam,
        t=t,
        identity_residual=float(resid),
        refined=refined,
    )


def _refine_t(nu: FloatArray, two_L: float, lam_max: float, t0: float) -> float:
    """Root of ``tr(MΣ(I−2ζMΣ)⁻¹) − α(ζ)`` in t, which changes sign once on (0, 1)."""

    def F(t: float) -> float:
        return _trace_identity(t, nu, lam_max) - _alpha_of_t(t, nu, two_L, lam_max)

    lo, hi = min(t0, 0.5), max(t0, 0.5)
    while F(lo) > 0.0:
        lo *= 0.5
    while F(hi) < 0.0:
        hi = 0.5 * (1.0 + hi)
        if hi >= 1.0:  # pragma: no cover - the trace term diverges first
            return t0
    return float(brentq(F, lo, hi, xtol=ROOT_XTOL, rtol=4 * np.finfo(float).eps, maxiter=500))


def chernoff_tail_bound(
    Sigma: ArrayLike, alpha: float, *, M: ArrayLike | None = None, tol: float = COV_TOL
) -> float:
    """Tightest Chernoff bound ``min_ζ exp(−ζα)/√det(I − 2ζMΣ)`` on ``P[χ ≥ α]``.

    The inverse of :func:`chernoff_threshold`: ``chernoff_tail_bound(Σ,
    chernoff_threshold(Σ, γ).alpha) == γ`` up to rounding. For ``α ≤ tr(MΣ)`` the
    best ζ is 0 and the bound is 1. For ``MΣ = 0`` (χ ≡ 0) it is 0 for α > 0.

    Parameters
    ----------
    Sigma : array_like, shape (d, d)
        Covariance Σ, symmetric PSD.
    alpha : float
        Threshold α.
    M : array_like, shape (d, d), optional, keyword-only
        PSD weight (identity when omitted).
    tol : float, keyword-only
        Relative tolerance of the symmetry/PSD checks.

    Returns
    -------
    float
        A bound in ``[0, 1]``.

    Raises
    ------
    DimensionError
        As :func:`chernoff_threshold`, or α not finite.

    Examples
    --------
    >>> a = chernoff_threshold([[2.0, 0.5], [0.5, 1.0]], 0.05).alpha
    >>> round(chernoff_tail_bound([[2.0, 0.5], [0.5, 1.0]], a), 10)
    0.05
    >>> chernoff_tail_bound([[1.0]], 0.5)
    1.0
    """
    a = float(_as_float_array(alpha, "alpha"))
    lam = _spectrum(Sigma, M, tol)
    lam_max = float(lam[0])
    if not lam_max > 0.0:
        return 0.0 if a > 0.0 else 1.0
    with np.errstate(over="ignore"):
        trace = float(lam.sum())
    if a <= trace:
        return 1.0
    nu = lam / lam_max
    nu[0] = 1.0

    def F(t: float) -> float:  # d/dζ of the log bound, times −1: tr(...) − α
        return _trace_identity(t, nu, lam_max) - a

    hi = 0.5
    while F(hi) < 0.0:
        nxt = 0.5 * (1.0 + hi)
        if nxt >= 1.0:  # α beyond ~1e16 λ_max: any t gives a valid bound, take the last one
            break
        hi = nxt
    if F(hi) < 0.0:
        t = hi
    else:
        t = float(brentq(F, 0.0, hi, xtol=ROOT_XTOL, rtol=4 * np.finfo(float).eps, maxiter=500))
    zeta = t / (2.0 * lam_max)
    log_bound = -zeta * a - 0.5 * float(np.sum(np.log1p(-t * nu)))
    return float(min(1.0, math.exp(log_bound)))


# --------------------------------------------------------------------------- exact quantile

#: Eigenvalue floor ratio of :func:`exact_threshold`: eigenvalues below ``λ_max / EXACT_KAPPA``
#: are raised to it for the upper bound (χ only grows) and dropped for the lower bound (χ
#: only shrinks), so both series converge with ratio at most ``1 − 1/EXACT_KAPPA``.
EXACT_KAPPA: float = 1e2


#: Largest number of Ruben terms :func:`exact_threshold` computes.
EXACT_MAX_TERMS: int = 200_000


@dataclass(frozen=True, eq=False)
class ExactThreshold(_ArrayRecord):
    """Result of :func:`exact_threshold`.

    Attributes
    ----------
    alpha : float
        Threshold with ``P[χ ≥ alpha] <= tail_upper <= gamma`` for ``χ = Σ λ_i z_i²``.
    alpha_lower : float
        The true (1 − γ)-quantile ``q`` satisfies ``alpha_lower <= q <= alpha``.
    gamma : float
    tail_upper : float
        The rigorous upper bound on ``P[χ ≥ alpha]`` (series, floor and rounding allowance).
    eigenvalues : numpy.ndarray
        Eigenvalues of ``MΣ``, descending, clipped at 0.
    terms : int
        Ruben terms used for the upper bound.
    """

    alpha: float
    alpha_lower: float
    gamma: float
    tail_upper: float
    eigenvalues: FloatArray
    terms: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "eigenvalues", _readonly(self.eigenvalues))

    @property
    def rel_gap(self) -> float:
        """``(alpha − alpha_lower) / alpha``: how far above the true quantile α may lie."""
        return (self.alpha - self.alpha_lower) / self.alpha


class _Ruben:
    """Ruben's (1962) mixture ``P[Σ λ_j z_j² <= x] = Σ_k a_k F_{d+2k}(x/β)``, ``β = min λ``.

    With ``g_j = 1 − β/λ_j ∈ [0, 1)``: ``a_0 = Π (β/λ_j)^{1/2}``,
    ``a_k = (1/(2k)) Σ_{m=1}^{k} b_m a_{k−m}``, ``b_m = Σ_j g_j^m`` — the power-series
    coefficients of ``a_0 Π (1 − g_j s)^{−1/2}``, all >= 0 and summing to 1. Since
    ``S_{d+2k}`` (the χ² survival function) grows with k, for K terms and neglected mass
    ``R = 1 − Σ_{k<K} a_k``:
    ``Σ_{k<K} a_k S_{d+2k}(y) + R S_{d+2K}(y) <= P[χ >= x] <= Σ_{k<K} a_k S_{d+2k}(y) + R``.
    """

    def __init__(self, lam: FloatArray, mass_tol: float) -> None:
        from scipy.special import chdtrc

        self._chdtrc = chdtrc
        lam = np.asarray(lam, dtype=float)
        self.beta = float(lam.min())
        self.d = lam.size
        g = 1.0 - self.beta / lam
        g[g < 0.0] = 0.0
        cap = 1024
        a = np.zeros(cap)
        brev = np.zeros(cap)  # b_m stored at index cap − m (reversed), see below
        a[0] = math.exp(0.5 * float(np.sum(np.log(self.beta / lam))))
        gm = np.ones_like(g)
        total = float(a[0])
        k = 0
        while 1.0 - total > mass_tol:
            k += 1
            if k >= EXACT_MAX_TERMS:
                raise ParameterError(
                    f"exact threshold: the Ruben series needs more than {EXACT_MAX_TERMS} "
                    f"terms (eigenvalue spread too large); use threshold='chernoff'"
                )
            if k >= cap:
                a = np.concatenate([a, np.zeros(cap)])
                brev = np.concatenate([np.zeros(cap), brev])
                cap *= 2
            gm = gm * g
            brev[cap - k] = float(gm.sum())
            # a_k = (1/2k) Σ_{m=1}^{k} b_m a_{k−m}: b_k..b_1 sit at brev[cap−k : cap]
            a[k] = float(np.dot(brev[cap - k : cap], a[:k])) / (2 * k)
            total += a[k]
        self.a = a[: k + 1].copy()
        self.rest = max(0.0, 1.0 - math.fsum(self.a))
        self.nu = self.d + 2.0 * np.arange(self.a.size)

    def tail_bounds(self, x: float) -> tuple[float, float]:
        y = x / self.beta
        head = float(np.dot(self.a, self._chdtrc(self.nu, y)))
        nxt = float(self._chdtrc(self.d + 2.0 * self.a.size, y))
        return head + self.rest * nxt, head + self.rest


def exact_threshold(
    Sigma: ArrayLike,
    gamma: float,
    *,
    M: ArrayLike | None = None,
    tol: float = COV_TOL,
    rtol: float = EXACT_RTOL,
) -> ExactThreshold:
    """The (1 − γ)-quantile of ``χ = dᵀ M d``, ``d ~ N(0, Σ)``, bracketed with rigorous bounds.

    ``χ = Σ λ_i z_i²`` with λ the eigenvalues of ``MΣ`` and z i.i.d. N(0, 1). Its tail is
    evaluated by **Ruben's chi-square mixture** (Ruben 1962; see :class:`_Ruben`), whose
    partial sums give *two-sided* bounds with an explicit remainder — no quadrature error
    to estimate. Eigenvalues below ``λ_max/EXACT_KAPPA`` are raised to that floor for the
    upper bound (χ grows stochastically, so the tail only grows) and dropped for the lower
    bound. The returned ``alpha`` is the root of the upper bound at
    γ (Brent's method to ``rtol``, then stepped up until the bound is verified at the
    returned point); ``alpha_lower`` likewise for the lower bound, stepped down.

    Guarantee: ``P[χ ≥ alpha] <= tail_upper <= γ`` (up to double-precision evaluation of
    the χ² survival functions, covered by :data:`EXACT_FP_MARGIN`), and the true quantile
    lies in ``[alpha_lower, alpha]``.

    Parameters
    ----------
    Sigma, gamma, M, tol
        As :func:`chernoff_threshold`.
    rtol : float, keyword-only
        Relative accuracy of the two root searches (the series' own gap comes on top;
        :attr:`ExactThreshold.rel_gap` reports the total).

    Returns
    -------
    ExactThreshold

    Raises
    ------
    DimensionError, ParameterError
        As :func:`chernoff_threshold`; ParameterError if the series needs more than
        :data:`EXACT_MAX_TERMS` terms.

    Examples
    --------
    >>> from scipy.stats import chi2
    >>> t = exact_threshold([[1.0]], 0.01)      # z² ~ χ²_1: q = 6.6349
    >>> bool(t.alpha_lower <= chi2.isf(0.01, 1) <= t.alpha), round(t.alpha, 4)
    (True, 6.6349)
    >>> round(chernoff_threshold([[1.0]], 0.01).alpha / t.alpha, 3)   # Chernoff's excess
    1.923
    """
    g = _check_gamma(gamma)
    lam = _spectrum(Sigma, M, _check_tol(tol))
    lam_max = float(lam[0])
    if not lam_max > 0.0:
        raise DimensionError(
            "M Σ has no positive eigenvalue (Σ = 0 or M annihilates it): χ ≡ 0, "
            "every α > 0 satisfies P[χ ≥ α] <= γ and no minimal threshold exists"
        )
    lam_n = lam / lam_max  # solved for MΣ/λ_max, scaled back at the end
    lam_n[0] = 1.0
    floor = 1.0 / EXACT_KAPPA
    up = _Ruben(np.maximum(lam_n, floor), EXACT_MASS_RTOL * g)
    lo = _Ruben(lam_n[lam_n >= floor], EXACT_MASS_RTOL * g)

    def upper(x: float) -> float:
        return up.tail_bounds(x)[1] + EXACT_FP_MARGIN

    def lower(x: float) -> float:
        return lo.tail_bounds(x)[0]

    # bracket: the Chernoff α is an upper bound of the quantile of the floored form
    hi = chernoff_threshold(np.diag(np.maximum(lam_n, floor)), g).alpha
    while upper(hi) > g:
        hi *= 1.5
    # alpha: a point with upper(alpha) <= γ within rtol of the root of upper(x) = γ
    # (upper is decreasing); Brent's method, then stepped up until the bound is verified
    xt = 0.25 * rtol * hi
    if upper(0.0) <= g:  # pragma: no cover - upper(0) = 1 > γ
        alpha = 0.0
    else:
        alpha = float(brentq(lambda x: upper(x) - g, 0.0, hi, xtol=xt, maxiter=200)) + xt
        while upper(alpha) > g:
            alpha += xt
    tail_up = upper(alpha)
    # alpha_lower: a point with lower(alpha_lower) >= γ, so the quantile is >= it
    if lower(alpha) >= g:
        a_lo = alpha
    else:
        a_lo = float(brentq(lambda x: lower(x) - g, 0.0, alpha, xtol=xt, maxiter=200)) - xt
        while a_lo > 0.0 and lower(a_lo) < g:
            a_lo -= xt
        a_lo = max(a_lo, 0.0)
    with np.errstate(over="ignore"):
        alpha, a_lo = float(alpha) * lam_max, float(a_lo) * lam_max
    return ExactThreshold(
        alpha=_finite_alpha(alpha),
        alpha_lower=a_lo,
        gamma=g,
        tail_upper=float(tail_up),
        eigenvalues=lam,
        terms=int(up.a.size),
    )


# --------------------------------------------------------------------------- Hoeffding baseline


def hoeffding_threshold(
    mu: ArrayLike, a: ArrayLike, b: ArrayLike, gamma: float, w: int
) -> FloatArray:
    """Mean-based Hoeffding threshold ``μ̂ + (b − a) √(ln(1/γ)/(2w))``.

    Hoeffding's inequality for the mean of *w* independent samples in ``[a, b]``
    gives ``P[mean − μ ≥ t] ≤ exp(−2wt²/(b − a)²)``; the threshold sets that to γ.
    Consecutive deviations are correlated, so for them this is a heuristic
    baseline (Table IV), not a guarantee.

    Parameters
    ----------
    mu : array_like
        Mean deviation μ̂ (per robot, or a scalar).
    a, b : array_like
        Range ``[a, b]`` of the observed deviations, ``a ≤ b``; broadcast with ``mu``.
    gamma : float
        Tail probability in (0, 1).
    w : int
        Window length (number of samples averaged).

    Returns
    -------
    numpy.ndarray
        Threshold(s) on the window mean, broadcast shape of ``mu, a, b``.

    Raises
    ------
    DimensionError
        ``a > b`` somewhere, non-finite entries, or shapes that do not broadcast.
    ParameterError
        γ outside (0, 1), or ``w`` not an integer >= 1.

    Examples
    --------
    >>> round(float(hoeffding_threshold(1.0, 0.0, 2.0, 0.01, 3)), 4)  # 1 + 2 sqrt(ln 100 / 6)
    2.7522
    """
    g = _check_gamma(gamma)
    w = _check_window_length(w)
    m = _as_float_array(mu, "mu")
    lo = _as_float_array(a, "a")
    hi = _as_float_array(b, "b")
    try:
        m, lo, hi = np.broadcast_arrays(m, lo, hi)
    except ValueError as exc:
        raise DimensionError(
            f"mu, a, b must broadcast; got shapes {m.shape}, {lo.shape}, {hi.shape}"
        ) from exc
    if np.any(lo > hi):
        raise DimensionError("the deviation range must satisfy a <= b")
    return np.asarray(m + (hi - lo) * math.sqrt(-math.log(g) / (2.0 * w)))
