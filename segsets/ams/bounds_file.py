"""`AMSBounds`: the calibrated thresholds of every trigger, and their JSON file format."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from segsets._io import atomic_write
from segsets.ams._checks import (
    COV_TOL,
    FloatArray,
    _ArrayRecord,
    _as_float_array,
    _check_gamma,
    _check_window_length,
    _readonly,
    _symmetric_psd,
)
from segsets.ams.chernoff import exact_threshold
from segsets.ams.empirical import pac_min_scores, pac_rank, pac_smallest_gamma
from segsets.ams.triggers import (
    DEFAULT_AMS_RULE,
    DEFAULT_MAX_PREDICTED,
    CentralisedChernoff,
    DecentralisedChernoff,
    HoeffdingTrigger,
)
from segsets.errors import DimensionError, ParameterError

__all__ = ["THRESHOLD_METHODS", "AMSBounds"]

#: Threshold methods of the Chernoff-statistic triggers (:meth:`AMSBounds.thresholds`).
THRESHOLD_METHODS: tuple[str, ...] = ("chernoff", "exact", "empirical")

_FORMAT = "segsets.AMSBounds"
_FORMAT_VERSION = 3
_READ_VERSIONS = (1, 2, 3)
#: Fields added by version 2 (optional when reading).
_V2_FIELDS = (
    "alpha_exact",
    "alpha_central_exact",
    "mu_empirical",
    "alpha_empirical",
    "mu_central_empirical",
    "alpha_central_empirical",
    "n_conformal",
    "horizon",
)
#: Fields added by version 3 (the training-conditional empirical threshold and the check of
#: the exact one; optional when reading).
_V3_FIELDS = ("delta", "exact_exceedances", "exact_central_exceedances")
#: What each threshold method claims (:meth:`AMSBounds.claim`).
_CLAIMS = {
    "chernoff": "P ≤ γ for Gaussian windows (the paper's Chernoff bound)",
    "exact": "P ≤ γ for Gaussian windows (the Gaussian quantile itself)",
    "empirical": "P(false-trigger rate ≤ γ) ≥ 1 − δ over the calibration runs, distribution-free",
}


# --------------------------------------------------------------------------- calibration


@dataclass(frozen=True, eq=False)
class AMSBounds(_ArrayRecord):
    """Offline calibration of every AMS trigger from nominal deviation runs.

    Attributes
    ----------
    gamma : float
        Tail probability γ.
    w : int
        Window length.
    alpha : numpy.ndarray, shape (n,)
        Decentralised Chernoff thresholds α_i.
    mu : numpy.ndarray, shape (n, w)
        Per-robot window means μ̂_i.
    Sigma : numpy.ndarray, shape (n, w, w)
        Per-robot window covariances Σ_i.
    alpha_central : float
        Centralised Chernoff threshold α.
    mu_central : numpy.ndarray, shape (n·w,)
        Stacked (robot-major) window mean.
    Sigma_central : numpy.ndarray, shape (n·w, n·w)
        Stacked window covariance.
    hoeffding : numpy.ndarray, shape (n,)
        Hoeffding thresholds on the window mean.
    hoeffding_range : numpy.ndarray, shape (n, 2)
        Observed deviation range ``[a_i, b_i]`` per robot.
    mean_deviation : numpy.ndarray, shape (n,)
        Mean deviation per robot (the μ̂ of the Hoeffding threshold).
    n_windows : int
        Windows per robot used (summed over runs).
    n_runs : int
        Number of nominal runs.
    seed : int or None
        Seed of the generator that produced the nominal runs, recorded for
        provenance only (calibration itself is deterministic).
    notes : str
        Free text.
    provenance : mapping, optional
        How the nominal data set was produced (scenario, robot ids, noise level,
        horizon, number of runs and steps, seeds, …), as written by
        :func:`segsets.calibrate.calibrate`. Any JSON object; stored read-only as
        its JSON round trip, so equality survives :meth:`to_json` /
        :meth:`from_json`. Empty when the bounds come straight from
        :func:`calibrate_from_deviations`.
    alpha_exact : numpy.ndarray, shape (n,), optional
        Per-robot Gaussian (1 − γ)-quantiles of χ_i (:func:`exact_threshold`).
    alpha_central_exact : float, optional
        The same for the stacked window.
    mu_empirical, alpha_empirical : numpy.ndarray, shapes (n, w) and (n,), optional
        Training-conditional per-robot μ̂ and threshold (:func:`pac_threshold` of the
        :func:`block_windows` of the scoring runs, μ̂ from the fitting runs); None when
        the calibration had too few blocks for γ at δ.
    mu_central_empirical, alpha_central_empirical : optional
        The same for the stacked window.
    n_conformal : int, optional
        Calibration scores (independent blocks) per robot in the scoring runs.
    horizon : int, optional
        MPC horizon N of the calibration runs (None if unknown).
    delta : float, optional
        δ of the empirical threshold and of the check of the exact one.
    exact_exceedances : numpy.ndarray of int, shape (n,), optional
        Per robot, calibration blocks whose χ (centred at ``mu``) reaches ``alpha_exact``
        (:func:`check_threshold`; :meth:`exact_verified`).
    exact_central_exceedances : int, optional
        The same for the stacked window.

    Files of format version 1 (before the exact and empirical thresholds) are still read:
    the exact thresholds are then computed from Σ on reading, the empirical ones stay
    None, and ``horizon`` comes from ``provenance["horizon"]``. Files of version 2 are read
    without their empirical thresholds: those were split-conformal on overlapping windows,
    whose marginal guarantee did not hold on held-out runs (1.1–3.7 γ, issue #14);
    recalibrate to get the training-conditional ones. Neither carries the check of the
    exact threshold, which then counts as not verified.
    """

    gamma: float
    w: int
    alpha: FloatArray
    mu: FloatArray
    Sigma: FloatArray
    alpha_central: float
    mu_central: FloatArray
    Sigma_central: FloatArray
    hoeffding: FloatArray
    hoeffding_range: FloatArray
    mean_deviation: FloatArray
    n_windows: int
    n_runs: int
    seed: int | None = None
    notes: str = field(default="")
    provenance: Mapping[str, Any] = field(default_factory=dict)
    alpha_exact: FloatArray | None = None
    alpha_central_exact: float | None = None
    mu_empirical: FloatArray | None = None
    alpha_empirical: FloatArray | None = None
    mu_central_empirical: FloatArray | None = None
    alpha_central_empirical: float | None = None
    n_conformal: int | None = None
    horizon: int | None = None
    delta: float | None = None
    exact_exceedances: Any = None
    exact_central_exceedances: int | None = None

    def __post_init__(self) -> None:
        _check_gamma(self.gamma)
        object.__setattr__(self, "gamma", float(self.gamma))
        w = _check_window_length(self.w, "w")
        arrays = {}
        for name in (
            "alpha",
            "mu",
            "Sigma",
            "mu_central",
            "Sigma_central",
            "hoeffding",
            "hoeffding_range",
            "mean_deviation",
        ):
            arrays[name] = _as_float_array(getattr(self, name), name)
        n = arrays["alpha"].shape[0] if arrays["alpha"].ndim == 1 else -1
        if n < 1:
            raise DimensionError(f"alpha must have shape (n_robots,); got {arrays['alpha'].shape}")
        expected = {
            "mu": (n, w),
            "Sigma": (n, w, w),
            "mu_central": (n * w,),
            "Sigma_central": (n * w, n * w),
            "hoeffding": (n,),
            "hoeffding_range": (n, 2),
            "mean_deviation": (n,),
        }
        for name, shape in expected.items():
            if arrays[name].shape != shape:
                raise DimensionError(
                    f"{name} must have shape {shape} (n_robots={n}, w={w}); "
                    f"got {arrays[name].shape}"
                )
        if np.any(arrays["alpha"] <= 0.0):
            raise DimensionError("alpha must be positive for every robot")
        ac = float(_as_float_array(self.alpha_central, "alpha_central"))
        if not ac > 0.0:
            raise DimensionError(f"alpha_central must be positive; got {ac}")
        for i in range(n):
            _symmetric_psd(arrays["Sigma"][i], f"Sigma[{i}]", w, COV_TOL)
        _symmetric_psd(arrays["Sigma_central"], "Sigma_central", n * w, COV_TOL)
        if np.any(arrays["hoeffding_range"][:, 0] > arrays["hoeffding_range"][:, 1]):
            raise DimensionError("hoeffding_range rows must be [a, b] with a <= b")
        for key in ("n_windows", "n_runs"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ParameterError(f"{key} must be a positive integer; got {v!r}")
            object.__setattr__(self, key, int(v))
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer)
        ):
            raise ParameterError(f"seed must be an integer or None; got {self.seed!r}")
        if not isinstance(self.notes, str):
            raise DimensionError(f"notes must be a string; got {type(self.notes).__name__}")
        object.__setattr__(self, "provenance", _json_mapping(self.provenance, "provenance"))
        optional = {
            "alpha_exact": (n,),
            "mu_empirical": (n, w),
            "alpha_empirical": (n,),
            "mu_central_empirical": (n * w,),
        }
        for name, shape in optional.items():
            v = getattr(self, name)
            if v is None:
                continue
            a = _as_float_array(v, name)
            if a.shape != shape:
                raise DimensionError(
                    f"{name} must have shape {shape} (n_robots={n}, w={w}); got {a.shape}"
                )
            if name.startswith("alpha") and np.any(a <= 0.0):
                raise DimensionError(f"{name} must be positive for every robot")
            object.__setattr__(self, name, _readonly(a))
        for name in ("alpha_central_exact", "alpha_central_empirical"):
            v = getattr(self, name)
            if v is not None:
                af = float(_as_float_array(v, name))
                if not af > 0.0:
                    raise DimensionError(f"{name} must be positive; got {af}")
                object.__setattr__(self, name, af)
        emp = [
            self.mu_empirical,
            self.alpha_empirical,
            self.mu_central_empirical,
            self.alpha_central_empirical,
        ]
        if any(v is None for v in emp) and any(v is not None for v in emp):
            raise DimensionError(
                "mu_empirical, alpha_empirical, mu_central_empirical and "
                "alpha_central_empirical must be given together or not at all"
            )
        if (self.alpha_exact is None) != (self.alpha_central_exact is None):
            raise DimensionError("alpha_exact and alpha_central_exact must be given together")
        if self.delta is not None:
            dl = self.delta
            if isinstance(dl, bool) or not isinstance(dl, int | float) or not 0.0 < dl < 1.0:
                raise ParameterError(f"delta must be a number in (0, 1) or None; got {dl!r}")
            object.__setattr__(self, "delta", float(dl))
        if self.exact_exceedances is not None:
            ee = np.asarray(self.exact_exceedances)
            if ee.shape != (n,) or ee.dtype.kind not in "iu" or np.any(ee < 0):
                raise DimensionError(
                    f"exact_exceedances must be {n} non-negative integers; got {ee!r:.80}"
                )
            ee = np.array(ee, dtype=np.int64)
            ee.setflags(write=False)
            object.__setattr__(self, "exact_exceedances", ee)
        ece = self.exact_central_exceedances
        if ece is not None and (
            isinstance(ece, bool) or not isinstance(ece, int | np.integer) or ece < 0
        ):
            raise ParameterError(
                f"exact_central_exceedances must be a non-negative integer or None; got {ece!r}"
            )
        for key in ("n_conformal", "horizon", "exact_central_exceedances"):
            v = getattr(self, key)
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                    raise ParameterError(f"{key} must be a non-negative integer or None; got {v!r}")
                object.__setattr__(self, key, int(v))
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "alpha_central", ac)
        for name, arr in arrays.items():
            object.__setattr__(self, name, _readonly(arr))

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return int(self.alpha.shape[0])

    def decentralised_trigger(
        self,
        *,
        threshold: str = "chernoff",
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> DecentralisedChernoff:
        """A fresh :class:`DecentralisedChernoff` with these α_i (of ``threshold``), μ̂_i, w.

        Parameters
        ----------
        threshold : {"chernoff", "exact", "empirical"}, keyword-only
            Threshold method (:meth:`thresholds`).
        rule : {"capped", "paper"}, keyword-only
            Feed rule (:data:`~segsets.ams.AMS_RULES`).
        max_predicted : int, keyword-only
            K of the capped rule.
        """
        alpha, mu = self.thresholds(threshold=threshold, central=False)
        return DecentralisedChernoff(alpha, mu, self.w, rule=rule, max_predicted=max_predicted)

    def centralised_trigger(
        self,
        *,
        threshold: str = "chernoff",
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> CentralisedChernoff:
        """A fresh :class:`CentralisedChernoff` with this α (of ``threshold``), stacked μ̂, w.

        Parameters
        ----------
        threshold : {"chernoff", "exact", "empirical"}, keyword-only
            Threshold method (:meth:`thresholds`).
        rule : {"capped", "paper"}, keyword-only
            Feed rule (:data:`~segsets.ams.AMS_RULES`).
        max_predicted : int, keyword-only
            K of the capped rule.
        """
        alpha, mu = self.thresholds(threshold=threshold, central=True)
        return CentralisedChernoff(alpha, mu, self.w, rule=rule, max_predicted=max_predicted)

    def hoeffding_trigger(
        self, *, rule: str = DEFAULT_AMS_RULE, max_predicted: int = DEFAULT_MAX_PREDICTED
    ) -> HoeffdingTrigger:
        """A fresh :class:`HoeffdingTrigger` with these thresholds and w."""
        return HoeffdingTrigger(self.hoeffding, self.w, rule=rule, max_predicted=max_predicted)

    def trigger(
        self,
        kind: str,
        *,
        threshold: str = "chernoff",
        rule: str = DEFAULT_AMS_RULE,
        max_predicted: int = DEFAULT_MAX_PREDICTED,
    ) -> Any:
        """A fresh trigger of ``kind`` ("decentralised", "centralised" or "hoeffding").

        Parameters
        ----------
        kind : {"decentralised", "centralised", "hoeffding"}
            Which trigger.
        threshold : {"chernoff", "exact", "empirical"}, keyword-only
            Threshold method (:meth:`thresholds`; not for "hoeffding").
        rule : {"capped", "paper"}, keyword-only
            Feed rule (:data:`~segsets.ams.AMS_RULES`).
        max_predicted : int, keyword-only
            K of the capped rule.
        """
        if kind == "decentralised":
            return self.decentralised_trigger(
                threshold=threshold, rule=rule, max_predicted=max_predicted
            )
        if kind == "centralised":
            return self.centralised_trigger(
                threshold=threshold, rule=rule, max_predicted=max_predicted
            )
        if kind == "hoeffding":
            return self.hoeffding_trigger(rule=rule, max_predicted=max_predicted)
        raise ParameterError(
            f"kind must be 'decentralised', 'centralised' or 'hoeffding'; got {kind!r}"
        )

    def thresholds(self, *, threshold: str = "chernoff", central: bool = False) -> tuple[Any, Any]:
        """``(α, μ̂)`` of one threshold method, per robot or (``central``) stacked.

        Raises
        ------
        ParameterError
            ``threshold`` is not one of :data:`THRESHOLD_METHODS`.
        """
        if threshold == "chernoff":
            return (self.alpha_central, self.mu_central) if central else (self.alpha, self.mu)
        if threshold == "exact":
            if self.alpha_exact is None:
                raise ParameterError("threshold 'exact': these bounds carry no exact quantile")
            return (
                (self.alpha_central_exact, self.mu_central)
                if central
                else (self.alpha_exact, self.mu)
            )
        if threshold == "empirical":
            if self.alpha_empirical is None:
                raise ParameterError(f"threshold 'empirical': {self.empirical_refusal()}")
            return (
                (self.alpha_central_empirical, self.mu_central_empirical)
                if central
                else (self.alpha_empirical, self.mu_empirical)
            )
        raise ParameterError(
            f"threshold must be one of {', '.join(map(repr, THRESHOLD_METHODS))}; got {threshold!r}"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dictionary (arrays as nested lists)."""
        out: dict[str, Any] = {"format": _FORMAT, "version": _FORMAT_VERSION}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, Mapping):
                v = json.loads(json.dumps(dict(v)))
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AMSBounds:
        """Inverse of :meth:`to_dict`, validating every field."""
        if not isinstance(data, dict):
            raise DimensionError(f"AMS bounds must be a JSON object; got {type(data).__name__}")
        if data.get("format") != _FORMAT:
            raise DimensionError(f"format must be {_FORMAT!r}; got {data.get('format')!r}")
        if data.get("version") not in _READ_VERSIONS:
            raise DimensionError(
                f"version must be one of {list(_READ_VERSIONS)}; got {data.get('version')!r}"
            )
        names = [f.name for f in fields(cls)]
        optional = ("seed", "notes", "provenance", *_V2_FIELDS, *_V3_FIELDS)
        required = [f.name for f in fields(cls) if f.name not in optional]
        missing = [k for k in required if k not in data]
        if missing:
            raise DimensionError(f"AMS bounds are missing field(s): {', '.join(missing)}")
        unknown = sorted(set(data) - set(names) - {"format", "version"})
        if unknown:
            raise DimensionError(f"AMS bounds have unknown field(s): {', '.join(unknown)}")
        kwargs = {k: data[k] for k in names if k in data}
        if data["version"] < 3 and any(k in data for k in _V3_FIELDS):
            raise DimensionError(f"version {data['version']} bounds cannot carry {_V3_FIELDS}")
        for key in ("w", "n_windows", "n_runs", "n_conformal", "horizon"):
            v = kwargs.get(key)
            if isinstance(v, float) and v.is_integer():
                raise ParameterError(f"{key} must be an integer; got {v!r}")
        if data["version"] == 1:
            # version 1 (before #14): no exact or empirical thresholds, horizon in provenance
            out = cls(**kwargs)
            g = out.gamma
            ex = [exact_threshold(S, g).alpha for S in out.Sigma]
            hz = out.provenance.get("horizon")
            return replace(
                out,
                alpha_exact=np.array(ex),
                alpha_central_exact=exact_threshold(out.Sigma_central, g).alpha,
                horizon=hz if isinstance(hz, int) else None,
            )
        if data["version"] == 2:
            # version 2: split-conformal empirical thresholds on overlapping windows (marginal
            # guarantee, not met on held-out runs) are dropped; recalibrate for the PAC ones
            for k in ("mu_empirical", "alpha_empirical", "mu_central_empirical"):
                kwargs[k] = None
            kwargs["alpha_central_empirical"] = None
            kwargs["n_conformal"] = None
        return cls(**kwargs)

    # ----------------------------------------------------------------------- claims

    def empirical_refusal(self) -> str:
        """Why there is no empirical threshold, and the smallest γ the calibration supports."""
        if self.delta is None:
            return (
                "these bounds carry no training-conditional threshold (file version < 3); "
                "recalibrate"
            )
        n = self.n_conformal or 0
        need = pac_min_scores(self.gamma, delta=self.delta)
        support = (
            f"; they support γ >= {pac_smallest_gamma(n, delta=self.delta):.3g}" if n >= 1 else ""
        )
        return (
            f"at γ = {self.gamma:g}, δ = {self.delta:g} it needs at least {need} independent "
            f"calibration blocks per robot; these bounds had {n}{support} (calibrate with "
            f"more runs or steps)"
        )

    def exact_verified(self, *, central: bool = False) -> Any:
        """Whether the calibration blocks verify the exact (Gaussian) α on the real deviations.

        Per robot (bool array) or, with ``central``, for the stacked window (bool): True when
        at most ``n − k`` (:func:`pac_rank`) of the ``n_conformal`` calibration blocks reach
        α — then α is at least the training-conditional threshold and its false-trigger rate
        is <= γ with probability >= 1 − δ (:func:`check_threshold`). False when more blocks
        reach it (the Gaussian model is rejected in the tail) or when there are too few blocks
        to tell at γ, and for files without the check (version < 3).
        """
        n = self.n_conformal or 0
        ex = self.exact_central_exceedances if central else self.exact_exceedances
        k = None if (self.delta is None or n < 1) else pac_rank(n, self.gamma, delta=self.delta)
        if ex is None or k is None:
            return False if central else np.zeros(self.n_robots, dtype=bool)
        if central:
            return bool(ex <= n - k)
        return np.asarray(ex) <= n - k

    def claim(self, threshold: str, *, central: bool = False) -> str:
        """What ``threshold`` claims about the false-trigger rate P on these bounds, in words.

        ``"chernoff"``: the paper's bound, for Gaussian windows. ``"exact"``: P ≤ γ for
        Gaussian windows; on the real deviations only where :meth:`exact_verified` holds
        (the sentence says which). ``"empirical"``: the training-conditional guarantee, or
        why it is refused.
        """
        if threshold == "chernoff":
            return _CLAIMS["chernoff"]
        if threshold == "exact":
            ok = self.exact_verified(central=central)
            if self.delta is None:
                tail = "not checked on the calibration runs (file version < 3)"
            elif np.all(ok):
                tail = (
                    f"verified on the calibration blocks, so also on the real deviations "
                    f"w.p. >= {1 - self.delta:g}"
                )
            else:
                bad = (
                    "the stacked window"
                    if central
                    else (
                        "robot(s) " + ", ".join(str(i + 1) for i in np.flatnonzero(~np.asarray(ok)))
                    )
                )
                tail = (
                    f"NOT verified on the real deviations for {bad} (too many calibration "
                    f"blocks reach α, or too few blocks to tell at γ = {self.gamma:g})"
                )
            return f"{_CLAIMS['exact']}; {tail}"
        if threshold == "empirical":
            if self.alpha_empirical is None:
                return f"refused: {self.empirical_refusal()}"
            return f"{_CLAIMS['empirical']} (δ = {self.delta:g})"
        raise ParameterError(
            f"threshold must be one of {', '.join(map(repr, THRESHOLD_METHODS))}; got {threshold!r}"
        )

    def claims_rate(self, threshold: str, *, central: bool = False) -> bool:
        """True when these bounds claim ``false-trigger rate ≤ γ`` on the real deviations.

        ``"chernoff"``: always (the paper's claim, kept so that it is tested). ``"exact"``:
        only where :meth:`exact_verified` holds for every robot (or the stacked window).
        ``"empirical"``: whenever it exists (with probability >= 1 − δ).
        """
        if threshold == "chernoff":
            return True
        if threshold == "exact":
            return bool(np.all(self.exact_verified(central=central)))
        if threshold == "empirical":
            return self.alpha_empirical is not None
        raise ParameterError(
            f"threshold must be one of {', '.join(map(repr, THRESHOLD_METHODS))}; got {threshold!r}"
        )

    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Write the bounds as JSON, atomically (temporary file in the same folder, then replace).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> from segsets.ams import calibrate_from_deviations
        >>> rng = np.random.default_rng(0)
        >>> b = calibrate_from_deviations([rng.normal(1.0, 0.1, (50, 2))], 0.01, 3)
        >>> with tempfile.TemporaryDirectory() as d:
        ...     p = pathlib.Path(d) / "ams.json"
        ...     b.to_json(p)
        ...     AMSBounds.from_json(p) == b
        True
        """
        p = Path(path)
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        atomic_write(p, lambda fh: fh.write((text + "\n").encode("utf-8")))

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> AMSBounds:
        """Read bounds written by :meth:`to_json`, validating every field.

        Raises
        ------
        DimensionError
            The file is not valid JSON, or a field is missing, unknown or of the
            wrong shape (the message names the field).
        ParameterError
            A scalar field out of range or of the wrong type (γ, w, counts, seed).
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DimensionError(f"{path}: not valid JSON ({exc})") from exc
        return cls.from_dict(data)


class _FrozenDict(dict):
    """A dict that refuses changes after construction (and pickles as one)."""

    def _refuse(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError("AMSBounds.provenance is read-only")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self) -> tuple[Any, ...]:
        return (_FrozenDict, (dict(self),))


def _json_mapping(value: Any, name: str) -> Mapping[str, Any]:
    """A read-only copy of a JSON object (its ``json`` round trip), refusing anything else."""
    if not isinstance(value, Mapping):
        raise DimensionError(f"{name} must be a JSON object (mapping); got {type(value).__name__}")
    try:
        data = json.loads(json.dumps(dict(value), allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must hold only finite JSON values ({exc})") from exc
    return _FrozenDict(data)
