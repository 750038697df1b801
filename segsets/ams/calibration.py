"""Calibration of every AMS threshold from nominal deviation runs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from segsets.ams._checks import FloatArray, _as_float_array, _check_gamma, _check_window_length
from segsets.ams.bounds_file import AMSBounds
from segsets.ams.chernoff import chernoff_threshold, exact_threshold, hoeffding_threshold
from segsets.ams.empirical import (
    DEFAULT_DELTA,
    _check_delta,
    block_windows,
    pac_rank,
    pac_threshold,
)
from segsets.ams.windows import estimate_window_stats, windows
from segsets.errors import DimensionError

__all__ = ["calibrate_from_deviations"]


def _as_runs(per_robot_series_list: Sequence[ArrayLike]) -> list[FloatArray]:
    if isinstance(per_robot_series_list, np.ndarray):
        raise DimensionError(
            "per_robot_series_list must be a list of runs (each steps x robots); "
            "wrap a single run as [run]"
        )
    runs = []
    for r, run in enumerate(per_robot_series_list):
        x = _as_float_array(run, f"run {r}")
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2:
            raise DimensionError(f"run {r} must be 2-D (steps, robots); got shape {x.shape}")
        runs.append(x)
    if not runs:
        raise DimensionError("per_robot_series_list must hold at least one run")
    n = {x.shape[1] for x in runs}
    if len(n) != 1:
        raise DimensionError(f"every run must have the same number of robots; got {sorted(n)}")
    return runs


def calibrate_from_deviations(
    per_robot_series_list: Sequence[ArrayLike],
    gamma: float,
    w: int,
    *,
    seed: int | None = None,
    notes: str = "",
    provenance: Mapping[str, Any] | None = None,
    horizon: int | None = None,
    delta: float = DEFAULT_DELTA,
) -> AMSBounds:
    """Calibrate every AMS trigger from nominal deviation runs.

    Windows are built within each run, never across two runs, then pooled. Per
    robot: window mean μ̂_i, covariance Σ_i and ``α_i = chernoff_threshold(Σ_i,
    γ)``; centralised: the same over the robot-major stacked windows; Hoeffding:
    the mean deviation and the observed range ``[min, max]`` of each robot.

    Parameters
    ----------
    per_robot_series_list : sequence of array_like, each shape (T_r, n)
        Nominal runs: deviations δ̄ of *n* robots over ``T_r`` steps (a 1-D run
        counts as one robot). Every run needs ``T_r ≥ w``.
    gamma : float
        Tail probability γ in (0, 1).
    w : int
        Window length.
    seed : int, optional, keyword-only
        Seed that generated the runs, recorded in the result for provenance.
    notes : str, keyword-only
        Free text stored with the bounds.
    provenance : mapping, optional, keyword-only
        JSON object describing how the runs were produced (stored as
        :attr:`AMSBounds.provenance`).
    horizon : int, optional, keyword-only
        MPC horizon N of the runs (default ``provenance["horizon"]``); a simulation refuses
        bounds calibrated at another N.
    delta : float, keyword-only
        δ of the empirical threshold and of the check of the exact one
        (:data:`~segsets.ams.empirical.DEFAULT_DELTA`).

    Thresholds
    ----------
    Three per robot and for the stacked window (:meth:`AMSBounds.thresholds`):
    ``chernoff`` (:func:`chernoff_threshold`, the paper's), ``exact`` (the Gaussian
    (1 − γ)-quantile of the same Σ, :func:`exact_threshold`), and ``empirical``
    (:func:`pac_threshold`, training-conditional: μ̂ from the *fitting* runs 0, 4, 8, …,
    scores χ of the :func:`block_windows` of the other, *scoring* runs; ``None`` with fewer
    than two runs or fewer blocks than :func:`pac_min_scores` needs at γ, δ).

    Guarantee of ``empirical``: with probability at least 1 − δ over the calibration
    runs, the false-trigger rate of a new nominal run is at most γ. Assumptions: the runs
    are independent (they are: each draws its own start and noise), the blocks of one run
    are independent of each other (one step apart, a deviation only shares noise with its
    neighbour; the closed-loop state couples them weakly), and a new run's windows are
    spread over the same steps as the blocks. No Gaussian assumption.

    Check of ``exact``: the same scoring blocks, centred at ``mu`` (the exact trigger's
    own μ̂, which also saw these runs: one mean of all windows), give the number of blocks
    reaching α_exact (:func:`check_threshold`); :meth:`AMSBounds.exact_verified` is true
    when that is within the PAC allowance, i.e. the Gaussian quantile holds up in the tail
    of the real deviations at γ. Only then does anything claim P ≤ γ on the real
    deviations for it (:meth:`AMSBounds.claims_rate`).

    Returns
    -------
    AMSBounds

    Raises
    ------
    DimensionError
        No run, runs with different robot counts, a run shorter than ``w``, fewer
        than two windows in all, non-finite data, or a robot whose windows have
        zero covariance (then no Chernoff threshold exists).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> runs = [np.abs(rng.normal(0.0, 0.2, (40, 3))) for _ in range(5)]
    >>> b = calibrate_from_deviations(runs, 0.01, 3, seed=1)
    >>> b.alpha.shape, b.mu.shape, b.Sigma_central.shape, b.n_windows
    ((3,), (3, 3), (9, 9), 190)
    """
    g = _check_gamma(gamma)
    w = _check_window_length(w)
    runs = _as_runs(per_robot_series_list)
    for r, x in enumerate(runs):
        if x.shape[0] < w:
            raise DimensionError(f"run {r} has {x.shape[0]} steps, fewer than w = {w}")
    W = np.concatenate([windows(x, w) for x in runs], axis=0)  # (N, n, w)
    N, n, _ = W.shape
    if N < 2:
        raise DimensionError(f"need at least 2 windows in all; got {N}")
    per_robot = []
    for i in range(n):
        st = estimate_window_stats(W[:, i, :])
        try:
            thr = chernoff_threshold(st.cov, g)
        except DimensionError as exc:
            raise DimensionError(f"robot {i}: {exc}") from exc
        per_robot.append((st, thr))
    central = estimate_window_stats(W)
    try:
        thr_c = chernoff_threshold(central.cov, g)
    except DimensionError as exc:
        raise DimensionError(f"centralised window: {exc}") from exc
    allx = np.concatenate(runs, axis=0)
    lo, hi, mean = allx.min(axis=0), allx.max(axis=0), allx.mean(axis=0)
    ex = [exact_threshold(st.cov, g).alpha for st, _ in per_robot]
    ex_c = exact_threshold(central.cov, g).alpha
    emp = _pac_empirical(runs, g, w, delta)
    emp.update(
        _exact_check(
            emp.pop("_blocks"),
            np.stack([s.mean for s, _ in per_robot]),
            central.mean,
            np.array(ex),
            ex_c,
            g,
            emp["delta"],
        )
    )
    pv = {} if provenance is None else provenance
    hz = horizon if horizon is not None or not isinstance(pv, Mapping) else pv.get("horizon")
    return AMSBounds(
        gamma=g,
        w=w,
        alpha=np.array([t.alpha for _, t in per_robot]),
        mu=np.stack([s.mean for s, _ in per_robot]),
        Sigma=np.stack([s.cov for s, _ in per_robot]),
        alpha_central=thr_c.alpha,
        mu_central=central.mean,
        Sigma_central=central.cov,
        hoeffding=hoeffding_threshold(mean, lo, hi, g, w),
        hoeffding_range=np.stack([lo, hi], axis=1),
        mean_deviation=mean,
        n_windows=N,
        n_runs=len(runs),
        seed=seed,
        notes=notes,
        provenance=pv,
        alpha_exact=np.array(ex),
        alpha_central_exact=ex_c,
        horizon=int(hz) if isinstance(hz, int | np.integer) and not isinstance(hz, bool) else None,
        **emp,
    )


def _pac_empirical(runs: list[FloatArray], gamma: float, w: int, delta: float) -> dict[str, Any]:
    """Training-conditional thresholds: μ̂ from the fitting runs (0, 4, 8, …), scores from the
    :func:`block_windows` of the others. Returns the AMSBounds keyword arguments (the
    empirical ones None when there are no scoring runs or too few blocks for γ at δ), with
    ``n_conformal``, ``delta`` and, under ``"_blocks"``, the scoring blocks."""
    d = _check_delta(delta)
    none: dict[str, Any] = {
        "mu_empirical": None,
        "alpha_empirical": None,
        "mu_central_empirical": None,
        "alpha_central_empirical": None,
        "delta": d,
    }
    fit = [x for r, x in enumerate(runs) if r % 4 == 0]
    cal = [x for r, x in enumerate(runs) if r % 4 != 0]
    if not cal:
        return {**none, "n_conformal": 0, "_blocks": None}
    Wf = np.concatenate([windows(x, w) for x in fit], axis=0)  # (Nf, n, w)
    Wb = np.concatenate([block_windows(x, w) for x in cal], axis=0)  # (Nb, n, w)
    Nb = int(Wb.shape[0])
    if pac_rank(Nb, gamma, delta=d) is None:
        return {**none, "n_conformal": Nb, "_blocks": Wb}
    m = Wf.mean(axis=0)  # (n, w)
    scores = np.einsum("kij,kij->ki", Wb - m, Wb - m)  # (Nb, n)
    alpha = np.array([pac_threshold(scores[:, i], gamma, delta=d) for i in range(m.shape[0])])
    m_c = m.reshape(-1)
    Xc = Wb.reshape(Nb, -1) - m_c
    return {
        "mu_empirical": m,
        "alpha_empirical": alpha,
        "mu_central_empirical": m_c,
        "alpha_central_empirical": pac_threshold(np.einsum("ki,ki->k", Xc, Xc), gamma, delta=d),
        "delta": d,
        "n_conformal": Nb,
        "_blocks": Wb,
    }


def _exact_check(
    Wb: FloatArray | None,
    mu: FloatArray,
    mu_c: FloatArray,
    alpha_exact: FloatArray,
    alpha_c_exact: float,
    gamma: float,
    delta: float,
) -> dict[str, Any]:
    """Calibration blocks whose χ (centred at the exact trigger's μ̂) reaches α_exact."""
    if Wb is None:
        return {"exact_exceedances": None, "exact_central_exceedances": None}
    sc = np.einsum("kij,kij->ki", Wb - mu, Wb - mu)
    Xc = Wb.reshape(Wb.shape[0], -1) - mu_c
    scc = np.einsum("ki,ki->k", Xc, Xc)
    return {
        "exact_exceedances": np.sum(sc >= alpha_exact[None, :], axis=0).astype(np.int64),
        "exact_central_exceedances": int(np.sum(scc >= alpha_c_exact)),
    }
