"""Calibration of every AMS threshold from nominal deviation runs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from segsets.ams._checks import FloatArray, _as_float_array, _check_gamma, _check_window_length
from segsets.ams.bounds_file import AMSBounds
from segsets.ams.chernoff import chernoff_threshold, exact_threshold, hoeffding_threshold
from segsets.ams.empirical import conformal_rank, empirical_threshold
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

    Thresholds
    ----------
    Three per robot and for the stacked window (:meth:`AMSBounds.thresholds`):
    ``chernoff`` (:func:`chernoff_threshold`, the paper's), ``exact`` (the Gaussian
    (1 − γ)-quantile of the same Σ, :func:`exact_threshold`), and ``empirical``
    (:func:`empirical_threshold`: split conformal, μ̂ from runs 0, 2, 4, … and the scores
    from runs 1, 3, 5, …; ``None`` with fewer than two runs or fewer conformal windows
    than :func:`conformal_min_windows` needs).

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
    emp = _split_conformal(runs, g, w)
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


def _split_conformal(runs: list[FloatArray], gamma: float, w: int) -> dict[str, Any]:
    """Empirical thresholds: μ̂ from the even-numbered runs, conformal scores from the odd.

    Returns the AMSBounds keyword arguments (the empirical ones ``None`` when there are
    fewer than two runs, or too few conformal windows for γ), always with ``n_conformal``.
    """
    none = {
        "mu_empirical": None,
        "alpha_empirical": None,
        "mu_central_empirical": None,
        "alpha_central_empirical": None,
    }
    fit = [x for r, x in enumerate(runs) if r % 2 == 0]
    cal = [x for r, x in enumerate(runs) if r % 2 == 1]
    if not cal:
        return {**none, "n_conformal": 0}
    Wf = np.concatenate([windows(x, w) for x in fit], axis=0)  # (Nf, n, w)
    Wc = np.concatenate([windows(x, w) for x in cal], axis=0)
    Nc, n, _ = Wc.shape
    if conformal_rank(Nc, gamma) > Nc:
        return {**none, "n_conformal": int(Nc)}
    mu = Wf.mean(axis=0)  # (n, w)
    scores = np.einsum("kij,kij->ki", Wc - mu, Wc - mu)  # (Nc, n)
    alpha = np.array([empirical_threshold(scores[:, i], gamma) for i in range(n)])
    mu_c = mu.reshape(-1)
    sc = np.einsum("ki,ki->k", Wc.reshape(Nc, -1) - mu_c, Wc.reshape(Nc, -1) - mu_c)
    return {
        "mu_empirical": mu,
        "alpha_empirical": alpha,
        "mu_central_empirical": mu_c,
        "alpha_central_empirical": empirical_threshold(sc, gamma),
        "n_conformal": int(Nc),
    }
