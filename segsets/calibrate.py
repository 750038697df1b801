r"""Offline calibration of the AMS triggers from nominal closed-loop simulations (Sec. V-A).

The paper: "a deviation δ dataset was generated during simulations of nominal multi-robot
operation under random measurement noise, starting from varied initial positions without
perturbations, and with γ = 0.01 and window length w = 3". This module makes that data
set with :func:`segsets.sim.simulate` and turns it into :class:`~segsets.ams.AMSBounds`
with :func:`segsets.ams.calibrate_from_deviations`.

The data set (decided here, recorded in ``AMSBounds.provenance``)
----------------------------------------------------------------
* ``runs`` closed-loop runs of ``steps`` control steps each, every robot fed its
  **measured** state at every step (:class:`~segsets.ams.AlwaysMeasured`), on-demand
  collision avoidance on (``collision=True``, as in Scenario 2 where the bounds are used),
  **no relocations**, Gaussian measurement noise of standard deviation ``noise_std`` on
  every measured position.
* **Varied starts.** Run ``r`` moves every robot's printed start position by a
  displacement drawn uniformly from the box ``‖Δx‖∞ <= spread`` (a leader's error
  changes by ``−Δx_L``, a follower's by ``Δx_L − Δx_f``). A draw is kept only if every
  robot's new initial error is in Θ_N(Ω_e, U) at the run's horizon N (``min_steps <= N``,
  Theorem 1's hypothesis); otherwise it is redrawn. A run whose *noisy* first measurement
  falls outside Θ_N (its first solve raises :class:`~segsets.errors.InfeasibleError`) is
  redrawn too. Redraws are counted in the provenance.
* **Seeds.** Run ``r`` draws its start and its noise from
  ``numpy.random.default_rng(numpy.random.SeedSequence(seed, spawn_key=(r,)))``: the data
  set is a function of ``(seed, runs)`` only, whatever the number of worker processes, and
  a different ``seed`` gives an independent (held-out) data set.
* **Deviations.** ``δ̄_i[k] = ‖ē_i[k] − e_i[1|k−1]‖`` for ``k = 1 … steps − 1``
  (:attr:`SimResult.deviation`; there is no prediction at ``k = 0``); windows are built
  within a run, never across two.
* **Horizon.** ``horizon=None``: the formation's N if every start is in Θ_N, else the
  smallest horizon that makes every start feasible (:func:`segsets.sim.auto_horizon`) —
  the paper's scenario as printed (N = 10) is infeasible for every robot, so its
  calibration runs at the closest faithful variant, which is said in the provenance.

What the data set is, for the paper's model
-------------------------------------------
For ``A = I, B = hI`` and a robot fed its measurement, ``e[1|k−1] = ē[k−1] + h u_e[k−1]``
while ``e[k] = e[k−1] + h u_e[k−1]`` exactly, so ``δ̄[k] = ‖ν_e[k] − ν_e[k−1]‖`` with
``ν_e`` the noise of the measured *error*: ``−ν_x`` for a leader (per axis variance σ²),
``ν_L − ν_f`` for a follower (2σ²). The deviations are therefore Rayleigh-distributed
norms, independent of the trajectory, with lag-one correlation only; α scales exactly
with σ² (α is 1-homogeneous in Σ). The closed loop still matters: fallbacks ("tail",
"hold") and the follower's use of its leader's applied input are what the simulator
does, and the calibration uses it rather than the formula.

Parallelism
-----------
Runs are spread over ``workers`` processes (:class:`concurrent.futures.ProcessPoolExecutor`,
default 2 or the number of cores if fewer); ``workers=1`` runs them in this process
(sharing its compiled controllers). Results are put back in run order, so the bounds do
not depend on ``workers``. Finished runs are reported on stderr when ``progress``
(:mod:`segsets._progress`).

Fast mode
---------
With the environment variable ``SEGSETS_FAST`` set (anything but ``""``/``"0"``), the
defaults shrink to :data:`FAST_RUNS` runs of :data:`FAST_STEPS` steps (CI, notebooks).
Explicit ``runs=`` / ``steps=`` always win.

Examples
--------
>>> from segsets.formation import parse_formation
>>> fm = parse_formation({
...     "dynamics": {"h": 0.2}, "constraints": {"u_max": 2.5, "e_max": 20.0},
...     "sets": {"lam": 0.65, "rho": 0.1}, "mpc": {"horizon": 8},
...     "formation": {"r": 0.4, "r_min": 0.4},
...     "groups": [{"leader": 1, "goal": [0.0, 0.0], "followers": [2]}],
...     "robots": [{"id": 1, "position": [2.0, 1.0], "Q": 15.0, "R": 10.0},
...                {"id": 2, "position": [3.0, 2.0], "Q": 25.0, "R": 10.0}]})
>>> b = calibrate(fm, runs=2, steps=12, spread=0.5, workers=1, progress=False)
>>> b.n_robots, b.w, b.n_runs, b.n_windows, b.provenance["robot_ids"]
(2, 3, 2, 18, [1, 2])
>>> b.provenance["horizon"], b.provenance["noise_std"]
(8, 0.05)
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from segsets._validate import as_int
from segsets.ams import DEFAULT_DELTA, AlwaysMeasured, AMSBounds, calibrate_from_deviations
from segsets.errors import InfeasibleError, ParameterError
from segsets.formation import Formation
from segsets.limits import MAX_RUNS, check_count, check_horizon
from segsets.sets import DesiredSets, min_steps

__all__ = [
    "DEFAULT_NOISE_STD",
    "DEFAULT_RUNS",
    "DEFAULT_START_SPREAD",
    "DEFAULT_STEPS",
    "FAST_RUNS",
    "FAST_STEPS",
    "MAX_REDRAWS",
    "DeviationData",
    "calibrate",
    "check_bounds_match",
    "fast_mode",
    "nominal_deviations",
    "resolve_horizon",
    "varied_start",
]

FloatArray = NDArray[np.float64]

#: Standard deviation of the measurement noise on positions. The paper does not print its
#: noise level. 0.05 keeps a follower's error noise (σ√2 per axis) below ρ = 0.1, so that
#: convergence into Ω_e stays observable, and 4σ√2 below one step of motion h·u_max = 0.5,
#: so one step of horizon margin keeps a noisy first measurement feasible. α scales
#: exactly with σ², so Table III's *ratios* do not depend on this choice.
DEFAULT_NOISE_STD: float = 0.05

#: Number of nominal runs (full mode).
DEFAULT_RUNS: int = 24

#: Control steps per run (full mode): the paper's formation converges in 40–50 steps at
#: the smallest feasible horizon; 60 steps cover the approach and the settled phase.
DEFAULT_STEPS: int = 60

#: Half-width of the box from which start displacements are drawn (positions).
DEFAULT_START_SPREAD: float = 2.0

#: Runs and steps per run in fast mode (``SEGSETS_FAST=1``).
FAST_RUNS: int = 4
FAST_STEPS: int = 25

#: A run gives up after this many redraws of its start (then raises InfeasibleError).
MAX_REDRAWS: int = 200


def fast_mode() -> bool:
    """``True`` when the environment variable ``SEGSETS_FAST`` is set to anything but 0/empty."""
    return os.environ.get("SEGSETS_FAST", "") not in ("", "0")


# ----------------------------------------------------------------------- validation


def _nonneg_float(name: str, v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number >= 0, got {v!r}") from None
    if not math.isfinite(x) or x < 0:
        raise ParameterError(f"{name}: expected a finite number >= 0, got {v!r}")
    return x


def resolve_horizon(
    formation: Formation,
    *,
    horizon: int | str | None = None,
    sets: dict[int, DesiredSets] | None = None,
) -> tuple[int, str]:
    """The horizon a calibration (or AMS run) uses, and where it comes from.

    Parameters
    ----------
    formation : Formation
        The formation calibrated: its horizon ``N`` and its robots' starts decide the
        ``None`` case.
    horizon : int, ``"auto"`` or None, keyword-only
        ``None``: the formation's N if every start is in Θ_N, else the smallest feasible
        horizon (said in the returned source); ``"auto"``: the smallest feasible horizon;
        an integer: taken as given.
    sets : dict, optional
        Precomputed :func:`segsets.sim.formation_sets`.

    Returns
    -------
    (int, str)
        The horizon and a one-line account of its origin.

    Raises
    ------
    ParameterError
        ``horizon`` is neither None, ``"auto"`` nor a positive integer.
    """
    from segsets.sim import auto_horizon

    if horizon is not None and horizon != "auto":
        return check_horizon(as_int("horizon", horizon, low=1), name="horizon"), "given"
    ah = auto_horizon(formation, sets=sets)
    if horizon == "auto":
        return ah.horizon, "auto (smallest horizon with every start in Θ_N)"
    if ah.outside:
        return ah.horizon, (
            f"auto: the file's N = {formation.horizon} leaves robot(s) "
            f"{list(ah.outside)} outside Θ_N (infeasible as printed); the "
            f"closest faithful variant is the smallest feasible N = "
            f"{ah.horizon}"
        )
    return formation.horizon, "file"


# ----------------------------------------------------------------------- varied starts


def varied_start(formation: Formation, displacement: FloatArray) -> Formation:
    """The formation with every robot's start position moved by ``displacement[i]``.

    Parameters
    ----------
    formation : Formation
    displacement : array_like, shape (n_robots, dim)
        Position displacements, in the formation's robot order (ascending id).

    Returns
    -------
    Formation
        Same groups, slots, weights and sets; ``x0 ← x0 + Δx`` and the errors recomputed:
        ``e0 = x_s − x0`` for a leader, ``e0 = x0_L − x0`` for a follower.

    Raises
    ------
    ParameterError
        ``displacement`` has the wrong shape or non-finite entries.
    """
    D = np.asarray(displacement, dtype=float)
    n, dim = len(formation.robots), formation.system.n
    if D.shape != (n, dim) or not np.all(np.isfinite(D)):
        raise ParameterError(
            f"displacement: expected finite values of shape ({n}, {dim}), got shape {D.shape}"
        )
    x0 = {rb.id: rb.x0 + D[i] for i, rb in enumerate(formation.robots)}
    goals = {g: np.asarray(gr.goal, dtype=float) for g, gr in enumerate(formation.groups)}
    robots = []
    for rb in formation.robots:
        xd = goals[rb.group] if rb.role == "leader" else x0[rb.leader]
        robots.append(replace(rb, x0=x0[rb.id], e0=xd - x0[rb.id]))
    return replace(formation, robots=tuple(robots))


def _draw_start(
    formation: Formation,
    rng: np.random.Generator,
    spread: float,
    N: int,
    sets: dict[int, DesiredSets],
) -> tuple[Formation, int]:
    """A varied start with every robot in Θ_N (rejection sampling); also the draws rejected."""
    n, dim = len(formation.robots), formation.system.n
    E = formation.system.E
    for tries in range(MAX_REDRAWS):
        D = rng.uniform(-spread, spread, size=(n, dim)) if spread > 0 else np.zeros((n, dim))
        fm = varied_start(formation, D)
        ok = True
        for rb in fm.robots:
            if not E.contains(rb.e0):
                ok = False
                break
            try:
                min_steps(formation.system, sets[rb.id].Omega, rb.e0, K=N)
            except InfeasibleError:
                ok = False
                break
        if ok:
            return fm, tries
    raise InfeasibleError(
        f"no varied start with every robot in Θ_{N} after {MAX_REDRAWS} "
        f"draws (spread {spread:g}); use a smaller spread or a larger "
        f"horizon"
    )


# ----------------------------------------------------------------------- the runs


@dataclass(frozen=True)
class _RunSpec:
    formation: Formation
    sets: dict[int, DesiredSets]
    index: int
    seed: int
    noise_std: float
    horizon: int
    spread: float
    steps: int
    collision: bool


@dataclass(frozen=True)
class _RunOut:
    index: int
    deviations: FloatArray  # (steps − 1, n)
    start: FloatArray  # (n, dim) positions
    redraws: int
    fallbacks: int


def _one_run(spec: _RunSpec) -> _RunOut:
    """One nominal run (top level so that worker processes can unpickle it)."""
    from segsets.sim import simulate

    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(spec.index,)))
    redraws = 0
    for _ in range(MAX_REDRAWS):
        fm, rejected = _draw_start(spec.formation, rng, spec.spread, spec.horizon, spec.sets)
        redraws += rejected
        try:
            res = simulate(
                fm,
                steps=spec.steps,
                collision=spec.collision,
                noise_std=spec.noise_std,
                rng=rng,
                trigger=AlwaysMeasured(),
                horizon=spec.horizon,
                sets=spec.sets,
            )
        except InfeasibleError:  # the noisy first measurement left Θ_N: redraw the start
            redraws += 1
            continue
        dev = np.asarray(res.deviation[1:], dtype=float)
        return _RunOut(
            spec.index, dev, np.array([rb.x0 for rb in fm.robots]), redraws, res.n_fallbacks
        )
    raise InfeasibleError(
        f"run {spec.index}: every noisy first measurement left Θ_N after "
        f"{MAX_REDRAWS} redraws; lower noise_std or raise the horizon"
    )


def _warm_up(formation: Formation, N: int, sets: dict[int, DesiredSets], collision: bool) -> None:
    """Compile the controllers in this process before forking workers (they inherit them).

    Building a controller with collision slots costs seconds (segsets.sim's cache); with
    the ``fork`` start method the workers receive this process's cache instead of each
    building its own. Harmless elsewhere (the printed starts may be infeasible: ignored).
    """
    from segsets.errors import SegsetsError
    from segsets.sim import simulate

    try:
        simulate(formation, steps=1, collision=collision, horizon=N, sets=sets)
    except SegsetsError:
        pass


@dataclass(frozen=True, eq=False)
class DeviationData:
    """A nominal deviation data set (see the module docstring for how it is made).

    Attributes
    ----------
    series : tuple of numpy.ndarray, each shape (steps − 1, n)
        ``δ̄`` of every robot, steps ``1 … steps − 1`` of each run (read-only).
    starts : numpy.ndarray, shape (runs, n, dim)
        The varied start positions.
    robot_ids : tuple of int
    scenario, source : str
        Formation name and file.
    noise_std, spread : float
    horizon : int
    horizon_source : str
    steps : int
    collision : bool
    seed : int
    redraws : int
        Start draws rejected in all (outside Θ_N, or noisy first measurement outside).
    fallbacks : int
        (step, robot) pairs without an MPC solution, summed over runs.
    """

    series: tuple[FloatArray, ...]
    starts: FloatArray
    robot_ids: tuple[int, ...]
    scenario: str
    source: str
    noise_std: float
    spread: float
    horizon: int
    horizon_source: str
    steps: int
    collision: bool
    seed: int
    redraws: int
    fallbacks: int

    def __post_init__(self) -> None:
        ser = []
        for s in self.series:
            a = np.array(s, dtype=float)
            a.setflags(write=False)
            ser.append(a)
        object.__setattr__(self, "series", tuple(ser))
        st = np.array(self.starts, dtype=float)
        st.setflags(write=False)
        object.__setattr__(self, "starts", st)

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self.series)

    @property
    def n_samples(self) -> int:
        """Deviations per robot, summed over runs."""
        return int(sum(s.shape[0] for s in self.series))

    def provenance(self) -> dict[str, Any]:
        """JSON object describing the data set (stored in ``AMSBounds.provenance``)."""
        return {
            "generator": "segsets.calibrate.nominal_deviations",
            "scenario": self.scenario,
            "source": self.source,
            "robot_ids": list(self.robot_ids),
            "noise_std": self.noise_std,
            "horizon": self.horizon,
            "horizon_source": self.horizon_source,
            "runs": self.n_runs,
            "steps": self.steps,
            "deviations_per_robot": self.n_samples,
            "start_spread": self.spread,
            "collision": self.collision,
            "perturbations": "none",
            "trigger": "AlwaysMeasured",
            "seed": self.seed,
            "run_seeds": f"SeedSequence({self.seed}, spawn_key=(r,)) for r = 0..{self.n_runs - 1}",
            "start_redraws": self.redraws,
            "fallback_steps": self.fallbacks,
        }

    def bounds(
        self, gamma: float, window: int, *, notes: str = "", delta: float | None = None
    ) -> AMSBounds:
        """:func:`~segsets.ams.calibrate_from_deviations` on this data set, with provenance.

        Parameters
        ----------
        gamma : float
            The false-trigger probability γ in (0, 1).
        window : int
            The window length w (steps averaged in δ̄).
        notes : str
            Free text stored with the bounds.
        delta : float, optional
            The δ of the empirical threshold and of the check of the exact one (default
            :data:`segsets.ams.DEFAULT_DELTA`).

        Raises
        ------
        DimensionError, ParameterError
            Runs shorter than ``window`` (DimensionError), bad γ or w (ParameterError),
            as the ams function.
        """
        return calibrate_from_deviations(
            list(self.series),
            gamma,
            window,
            seed=self.seed,
            notes=notes,
            provenance=self.provenance(),
            delta=DEFAULT_DELTA if delta is None else delta,
        )


def _default(value: Any, full: int, fast: int) -> int:
    return (fast if fast_mode() else full) if value is None else value


def nominal_deviations(
    formation: Formation,
    *,
    runs: int | None = None,
    noise_std: float = DEFAULT_NOISE_STD,
    seed: int = 0,
    horizon: int | str | None = None,
    steps: int | None = None,
    spread: float = DEFAULT_START_SPREAD,
    collision: bool = True,
    progress: bool = False,
    workers: int | None = None,
    sets: dict[int, DesiredSets] | None = None,
) -> DeviationData:
    """Generate the nominal deviation data set (see the module docstring).

    Parameters
    ----------
    formation : Formation
    runs : int, optional
        Number of runs (default :data:`DEFAULT_RUNS`, :data:`FAST_RUNS` in fast mode).
    noise_std : float
        Standard deviation of the noise on measured positions; must be > 0 (with no noise
        every deviation is 0 and no Chernoff threshold exists).
    seed : int
        Base seed (run ``r`` uses ``SeedSequence(seed, spawn_key=(r,))``).
    horizon : int, ``"auto"`` or None
        See :func:`resolve_horizon`.
    steps : int, optional
        Control steps per run (default :data:`DEFAULT_STEPS`, :data:`FAST_STEPS` fast).
    spread : float
        Half-width of the start displacement box (0: the printed starts every run).
    collision : bool
        On-demand collision avoidance in the runs.
    progress : bool
        Report finished runs on stderr (:mod:`segsets._progress`: a bar on a terminal,
        plain lines otherwise). Off by default in library calls.
    workers : int, optional
        Worker processes (default ``min(2, cores, runs)``; 1 = in this process).
    sets : dict, optional
        Precomputed :func:`segsets.sim.formation_sets`.

    Returns
    -------
    DeviationData

    Raises
    ------
    ParameterError
        A bad argument (named).
    InfeasibleError
        No feasible varied start could be drawn.
    """
    from segsets.sim import formation_sets

    if not isinstance(formation, Formation):
        raise ParameterError(f"formation: expected a Formation, got {type(formation).__name__}")
    n_runs = check_count(
        "runs",
        as_int("runs", _default(runs, DEFAULT_RUNS, FAST_RUNS), low=1),
        MAX_RUNS,
        "each run is a whole closed loop; see segsets.limits",
    )
    T = as_int("steps", _default(steps, DEFAULT_STEPS, FAST_STEPS), low=1)
    if T < 2:
        raise ParameterError(f"steps: expected at least 2 (deviations start at k = 1), got {T}")
    sigma = _nonneg_float("noise_std", noise_std)
    if sigma == 0:
        raise ParameterError(
            "noise_std: expected > 0; without measurement noise every nominal "
            "deviation is 0 and no Chernoff threshold exists"
        )
    sp = _nonneg_float("spread", spread)
    s0 = as_int("seed", seed, low=0)
    S = formation_sets(formation) if sets is None else sets
    N, source = resolve_horizon(formation, horizon=horizon, sets=S)
    if workers is None:
        nw = max(1, min(2, os.cpu_count() or 1, n_runs))
    else:
        nw = as_int("workers", workers, low=1)
    specs = [_RunSpec(formation, S, r, s0, sigma, N, sp, T, bool(collision)) for r in range(n_runs)]
    outs: list[_RunOut | None] = [None] * n_runs
    from segsets._progress import progress as _progress

    bar = _progress(
        total=n_runs, desc=f"calibrate {formation.name}", unit="run", enabled=bool(progress)
    )
    with bar:
        if nw == 1:
            for sp_ in specs:
                outs[sp_.index] = _one_run(sp_)
                bar.update(1)
        else:
            _warm_up(formation, N, S, bool(collision))
            with ProcessPoolExecutor(max_workers=nw) as pool:
                futs = [pool.submit(_one_run, sp_) for sp_ in specs]
                try:
                    for f in as_completed(futs):
                        o = f.result()
                        outs[o.index] = o
                        bar.update(1)
                except BaseException:
                    for f in futs:
                        f.cancel()
                    raise
    done = [o for o in outs if o is not None]
    return DeviationData(
        series=tuple(o.deviations for o in done),
        starts=np.stack([o.start for o in done]),
        robot_ids=tuple(rb.id for rb in formation.robots),
        scenario=formation.name,
        source=formation.source,
        noise_std=sigma,
        spread=sp,
        horizon=N,
        horizon_source=source,
        steps=T,
        collision=bool(collision),
        seed=s0,
        redraws=sum(o.redraws for o in done),
        fallbacks=sum(o.fallbacks for o in done),
    )


def calibrate(
    formation: Formation,
    *,
    gamma: float = 0.01,
    window: int = 3,
    runs: int | None = None,
    noise_std: float = DEFAULT_NOISE_STD,
    seed: int = 0,
    horizon: int | str | None = None,
    progress: bool = False,
    workers: int | None = None,
    steps: int | None = None,
    spread: float = DEFAULT_START_SPREAD,
    collision: bool = True,
    sets: dict[int, DesiredSets] | None = None,
    notes: str = "",
    delta: float | None = None,
) -> AMSBounds:
    """Calibrate every AMS trigger of ``formation`` from nominal simulations.

    :func:`nominal_deviations` then :meth:`DeviationData.bounds`; the returned bounds carry
    γ, w, the data-set size (``n_runs``, ``n_windows``, ``provenance["deviations_per_robot"]``),
    the seed, the noise level, the horizon and its origin, and the robot ids in
    :attr:`~segsets.ams.AMSBounds.provenance`. Write them with
    :meth:`~segsets.ams.AMSBounds.to_json` (atomic).

    Parameters
    ----------
    formation : Formation
    gamma : float
        Tail probability γ in (0, 1).
    window : int
        Window length w (every run needs ``steps − 1 >= w``).
    runs, noise_std, seed, horizon, progress, workers, steps, spread, collision, sets
        As :func:`nominal_deviations`.
    notes : str
        Free text stored with the bounds.
    delta : float, optional
        δ of the empirical threshold and of the check of the exact one (default
        :data:`segsets.ams.DEFAULT_DELTA`).

    Returns
    -------
    AMSBounds

    Raises
    ------
    DimensionError
        Too little data (from :func:`~segsets.ams.calibrate_from_deviations`).
    ParameterError, InfeasibleError
        γ or δ outside (0, 1) or a window length < 1; otherwise as :func:`nominal_deviations`.
    """
    from segsets.ams import _check_gamma, _check_window_length
    from segsets.ams.empirical import _check_delta

    _check_gamma(gamma)  # refuse before spending minutes on simulations
    _check_window_length(window)
    if delta is not None:
        _check_delta(delta)
    data = nominal_deviations(
        formation,
        runs=runs,
        noise_std=noise_std,
        seed=seed,
        horizon=horizon,
        steps=steps,
        spread=spread,
        collision=collision,
        progress=progress,
        workers=workers,
        sets=sets,
    )
    return data.bounds(gamma, window, notes=notes, delta=delta)


def check_bounds_match(bounds: AMSBounds, robot_ids: Sequence[int]) -> None:
    """Refuse bounds calibrated for other robots than ``robot_ids``.

    Raises
    ------
    ParameterError
        The robot count differs, or the bounds record robot ids that differ.

    Examples
    --------
    >>> import numpy as np
    >>> from segsets.ams import calibrate_from_deviations
    >>> b = calibrate_from_deviations([np.random.default_rng(0).normal(1, .1, (20, 2))], .01, 3,
    ...                               provenance={"robot_ids": [1, 2]})
    >>> check_bounds_match(b, [1, 2])
    >>> check_bounds_match(b, [1, 2, 3])
    Traceback (most recent call last):
        ...
    segsets.errors.ParameterError: bounds: calibrated for 2 robot(s), the scenario has 3 ...
    """
    ids = [int(i) for i in robot_ids]
    if bounds.n_robots != len(ids):
        raise ParameterError(
            f"bounds: calibrated for {bounds.n_robots} robot(s), the scenario "
            f"has {len(ids)} (ids {ids})"
        )
    rec = bounds.provenance.get("robot_ids")
    if rec is not None and [int(i) for i in rec] != ids:
        raise ParameterError(
            f"bounds: calibrated for robots {list(rec)}, the scenario has robots {ids}"
        )
