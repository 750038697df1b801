"""``segsets ams calibrate`` and the ``--ams`` options of ``segsets simulate``.

::

    segsets ams calibrate SCENARIO.toml --out bounds.json [--gamma 0.01] [--window 3]
                          [--runs K] [--noise STD] [--seed S] [--horizon N|auto]
                          [--steps T] [--spread X] [--workers W] [--no-collision] [--force]
                          [--delta δ]

    segsets simulate SCENARIO.toml --out DIR --ams MODE [--bounds bounds.json]
                     [--ams-rule capped|paper] [--max-predicted K]
                     [--heuristic-threshold X] ...

``ams calibrate`` runs :func:`segsets.calibrate.calibrate` (nominal runs with measurement
noise from varied starts, no relocations) and writes the bounds as JSON, atomically.
``simulate --ams`` chooses what the AMS unit feeds the MPC:

========================  ===================================================  ==========
``--ams``                 trigger                                              needs
========================  ===================================================  ==========
``off`` (default)         :class:`~segsets.ams.AlwaysMeasured` (no AMS)        —
``decentralised``         :class:`~segsets.ams.DecentralisedChernoff` (IV-A)   ``--bounds``
``centralised``           :class:`~segsets.ams.CentralisedChernoff` (IV-B)     ``--bounds``
``hoeffding``             :class:`~segsets.ams.HoeffdingTrigger` (baseline)    ``--bounds``
``heuristic``             :class:`~segsets.ams.HeuristicTrigger`, threshold 3  —
========================  ===================================================  ==========

Feed rule (``--ams-rule``): ``capped`` (default) feeds the measurement whenever the statistic
fires *and* whenever a robot has been fed predictions for ``--max-predicted`` K (default 5)
steps in a row, which keeps every robot's convergence (proof and assumptions in
``verification/test_ams_convergence_rule.py``); ``paper`` feeds it only when the statistic
fires — a small lasting offset can then stay invisible for ever and the robot ends outside
Ω_e.

Threshold (``--threshold``, decentralised and centralised only): ``chernoff`` (default, the
paper's), ``exact`` (the Gaussian quantile of χ, :func:`segsets.ams.exact_threshold`) or
``empirical`` (training-conditional conformal, :func:`segsets.ams.pac_threshold`: false-trigger
rate <= γ with probability >= 1 − δ over the calibration runs, distribution-free); ``ams
calibrate`` prints all three side by side with what each claims. The exact threshold's P <= γ
holds for Gaussian windows; it is claimed for the real deviations only where the calibration
runs verify it (:meth:`segsets.ams.AMSBounds.exact_verified`).

Noise and the horizon: ``simulate`` solves its first MPC problem on the *measured* error.
On the paper's scenario the smallest feasible horizon, 40, leaves no margin (the leaders'
printed starts need exactly 40 steps), so with ``--noise 0.05`` about half of the seeds
are refused ("not in Θ_40 ... smallest feasible horizon is N = 41"); use ``--horizon 41``
as Tables III–IV do. ``ams calibrate`` redraws such starts itself.

Errors (one line on stderr, exit status 2, nothing written): γ outside (0, 1), a window
length < 1, a ``--bounds`` file that is missing or not valid bounds JSON, bounds
calibrated for other robots than the scenario's, ``--bounds`` missing for a mode that
needs it or given to one that does not, ``--heuristic-threshold`` without
``--ams heuristic``, an ``--out`` file that exists (without ``--force``) or cannot be
written, bounds calibrated at another horizon N than the run's. When the bounds record a
noise level other than the run's ``--noise``, a note
says so on stderr (the run goes ahead: the statistic is then calibrated for other data).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from segsets._argtypes import horizon, nonneg_int, number, positive_int, probability
from segsets.errors import ParameterError
from segsets.limits import MAX_RUNS, MAX_STEPS, MAX_WINDOW, MAX_WORKERS

__all__ = ["AMS_MODES", "ams_arguments", "ams_trigger", "load_bounds", "register"]

#: The choices of ``segsets simulate --ams``.
AMS_MODES = ("off", "decentralised", "centralised", "heuristic", "hoeffding")

_NEEDS_BOUNDS = ("decentralised", "centralised", "hoeffding")


# ----------------------------------------------------------------------- bounds files


def load_bounds(path: str | os.PathLike[str], *, robot_ids: list[int] | None = None) -> Any:
    """Read an :class:`~segsets.ams.AMSBounds` file for the CLI, with one-line errors.

    Raises
    ------
    ParameterError
        The file cannot be read, is not valid bounds JSON (the message names the field),
        or was calibrated for other robots than ``robot_ids``.
    """
    from segsets.ams import AMSBounds
    from segsets.calibrate import check_bounds_match
    from segsets.errors import SegsetsError

    try:
        b = AMSBounds.from_json(path)
    except OSError as exc:
        raise ParameterError(f"--bounds: cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"--bounds: {path} is not a text (JSON) file") from None
    except SegsetsError as exc:
        msg = str(exc).splitlines()[0]
        raise ParameterError(f"--bounds {path}: {msg}") from None
    if robot_ids is not None:
        try:
            check_bounds_match(b, robot_ids)
        except ParameterError as exc:
            raise ParameterError(f"--bounds {path}: {exc}") from None
    return b


# ----------------------------------------------------------------------- simulate --ams


def ams_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--ams``, ``--bounds`` and ``--heuristic-threshold`` to ``segsets simulate``."""
    g = p.add_argument_group("asynchronous motion smoothing (Sec. IV)")
    g.add_argument(
        "--ams",
        choices=AMS_MODES,
        default="off",
        help="what the AMS unit feeds the MPC: off = always the measured state "
        "(default); decentralised / centralised = Chernoff triggers; "
        "hoeffding / heuristic = the Table IV baselines",
    )
    g.add_argument(
        "--bounds",
        metavar="FILE",
        default=None,
        help="AMS bounds JSON from 'segsets ams calibrate' (decentralised, centralised, hoeffding)",
    )
    g.add_argument(
        "--ams-rule",
        dest="ams_rule",
        choices=("capped", "paper"),
        default="capped",
        help="feed rule: capped = also feed the measurement after K predictions in "
        "a row (default; keeps convergence, see "
        "verification/test_ams_convergence_rule.py); paper = only when the "
        "statistic fires",
    )
    g.add_argument(
        "--threshold",
        dest="ams_threshold",
        choices=("chernoff", "exact", "empirical"),
        default=None,
        help="threshold of --ams decentralised / centralised: chernoff (the "
        "paper's, default), exact (Gaussian quantile) or empirical (split "
        "conformal)",
    )
    g.add_argument(
        "--max-predicted",
        dest="max_predicted",
        type=nonneg_int("--max-predicted"),
        default=None,
        metavar="K",
        help="K of --ams-rule capped (default 5)",
    )
    g.add_argument(
        "--heuristic-threshold",
        dest="heuristic_threshold",
        type=number("--heuristic-threshold", positive=True),
        default=None,
        metavar="X",
        help="threshold on δ̄ of --ams heuristic (default 3, the paper's)",
    )


def ams_trigger(args: argparse.Namespace, formation: Any, sets: Any) -> Any:
    """The trigger of ``--ams`` (None for ``off``, i.e. always measured).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``segsets simulate`` options (``ams``, ``bounds``, ``ams_rule``, ...).
    formation : Formation
        The scenario run (its robot ids must match the bounds').
    sets : dict
        Its desired sets (to resolve the run's horizon N).

    Raises
    ------
    ParameterError
        See the module docstring.
    """
    from segsets.ams import DEFAULT_MAX_PREDICTED, HEURISTIC_THRESHOLD, HeuristicTrigger

    mode = getattr(args, "ams", "off") or "off"
    rule = getattr(args, "ams_rule", "capped") or "capped"
    K = getattr(args, "max_predicted", None)
    if K is not None and rule != "capped":
        raise ParameterError(
            f"--max-predicted: only used with --ams-rule capped (got --ams-rule {rule})"
        )
    feed: dict[str, Any] = {
        "rule": rule,
        "max_predicted": DEFAULT_MAX_PREDICTED if K is None else K,
    }
    threshold = getattr(args, "ams_threshold", None)
    if threshold is not None and mode not in ("decentralised", "centralised"):
        raise ParameterError(
            f"--threshold: only used with --ams decentralised|centralised (got --ams {mode})"
        )
    bounds_path = getattr(args, "bounds", None)
    thr = getattr(args, "heuristic_threshold", None)
    if thr is not None and mode != "heuristic":
        raise ParameterError(
            f"--heuristic-threshold: only used with --ams heuristic (got --ams {mode})"
        )
    if mode in _NEEDS_BOUNDS and bounds_path is None:
        raise ParameterError(f"--ams {mode}: needs --bounds FILE (from 'segsets ams calibrate')")
    if mode not in _NEEDS_BOUNDS and bounds_path is not None:
        raise ParameterError(
            f"--bounds: only used with --ams {'|'.join(_NEEDS_BOUNDS)} (got --ams {mode})"
        )
    if mode == "off":
        return None
    if mode == "heuristic":
        return HeuristicTrigger(
            threshold=HEURISTIC_THRESHOLD if thr is None else thr,
            n_robots=len(formation.robots),
            **feed,
        )
    b = load_bounds(
        str(bounds_path), robot_ids=[rb.id for rb in formation.robots]
    )  # not None: checked above
    _check_horizon(b, bounds_path, args, formation, sets)
    if mode != "hoeffding":
        b.thresholds(threshold=threshold or "chernoff")  # refuse a missing threshold first
        if threshold == "exact" and not b.claims_rate("exact", central=mode == "centralised"):
            print(
                f"note: --threshold exact: {b.claim('exact', central=mode == 'centralised')}",
                file=sys.stderr,
            )
    noise = b.provenance.get("noise_std")
    run_noise = getattr(args, "noise", None)
    if noise is not None and run_noise is not None and float(noise) != float(run_noise):
        print(
            f"note: --bounds {bounds_path} was calibrated with measurement noise σ = "
            f"{float(noise):g}; this run uses --noise {float(run_noise):g}",
            file=sys.stderr,
        )
    if mode == "hoeffding":
        return b.trigger(mode, **feed)
    return b.trigger(mode, threshold=threshold or "chernoff", **feed)


def _check_horizon(b: Any, path: Any, args: argparse.Namespace, formation: Any, sets: Any) -> None:
    """Refuse bounds calibrated at another horizon than the run's (χ's scale depends on N)."""
    from segsets.calibrate import resolve_horizon

    if b.horizon is None:
        return
    N, _ = resolve_horizon(formation, horizon=getattr(args, "horizon", None), sets=sets)
    if int(N) != int(b.horizon):
        raise ParameterError(
            f"--bounds {path}: calibrated at horizon N = {b.horizon}, this run "
            f"uses N = {N}; calibrate with --horizon {N} (or run with "
            f"--horizon {b.horizon})"
        )


# ----------------------------------------------------------------------- ams calibrate


def _check_out_file(out: str | Path, force: bool) -> None:
    from segsets._io import check_output_file

    check_output_file(out, force=force, option="--out")


def summary(bounds: Any, out: Path) -> str:
    """What ``segsets ams calibrate`` prints after writing ``out``."""
    pv = bounds.provenance
    ids = pv.get("robot_ids", list(range(1, bounds.n_robots + 1)))
    lines = [
        f"{pv.get('scenario', '?')}: γ = {bounds.gamma:g}, w = {bounds.w}, "
        f"{bounds.n_runs} nominal run(s) × {pv.get('steps', '?')} steps, "
        f"{bounds.n_windows} windows per robot, noise σ = {pv.get('noise_std', '?')}, "
        f"horizon N = {pv.get('horizon', '?')} ({pv.get('horizon_source', '?')}), "
        f"seed {bounds.seed}"
    ]
    emp = bounds.alpha_empirical
    ex = bounds.alpha_exact

    def cell(v: Any) -> str:
        return "—" if v is None else f"{float(v):.6g}"

    lines.append("  robot   α chernoff    α exact   α empirical   Hoeffding (window mean)")
    for i, rid in enumerate(ids):
        e_i = cell(None if ex is None else ex[i])
        m_i = cell(None if emp is None else emp[i])
        lines.append(
            f"  {rid:>5}   {bounds.alpha[i]:>10.6g} {e_i:>10}   {m_i:>11}   "
            f"{bounds.hoeffding[i]:>23.6g}"
        )
    lines.append(
        f"  centralised ({bounds.n_robots}×{bounds.w} window): chernoff "
        f"{bounds.alpha_central:.6g}, exact {cell(bounds.alpha_central_exact)}, "
        f"empirical {cell(bounds.alpha_central_empirical)}"
    )
    lines.append(f"  claims of each threshold on the false-trigger rate P (γ = {bounds.gamma:g}):")
    for m in ("chernoff", "exact", "empirical"):
        lines.append(f"    {m}, decentralised: {bounds.claim(m)}")
        lines.append(f"    {m}, centralised: {bounds.claim(m, central=True)}")
    lines.append(f"  wrote {out}")
    return "\n".join(lines)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from segsets.calibrate import calibrate, resolve_horizon
    from segsets.formation import load_formation
    from segsets.sim import formation_sets

    out = Path(args.out)
    _check_out_file(args.out, args.force)
    fm = load_formation(args.formation)
    sets = formation_sets(fm)
    _, source = resolve_horizon(fm, horizon=args.horizon, sets=sets)
    if source.startswith("auto:"):
        print(f"note: {fm.name}: {source}; nothing else changed", flush=True)
    b = calibrate(
        fm,
        gamma=args.gamma,
        window=args.window,
        runs=args.runs,
        noise_std=args.noise,
        seed=args.seed,
        horizon=args.horizon,
        steps=args.steps,
        spread=args.spread,
        collision=args.collision,
        workers=args.workers,
        progress=True,
        sets=sets,
        notes=f"segsets ams calibrate {args.formation}",
        delta=args.delta,
    )
    b.to_json(out)
    print(summary(b, out))
    return 0


def register(sub: Any) -> None:
    """Add ``ams`` (with ``calibrate``) to the ``segsets`` sub-command parsers."""
    from segsets.calibrate import DEFAULT_NOISE_STD, DEFAULT_START_SPREAD

    p = sub.add_parser(
        "ams",
        help="asynchronous motion smoothing: calibrate the Chernoff, Hoeffding bounds",
        description="Asynchronous motion smoothing (Sec. IV).",
    )
    ams_sub = p.add_subparsers(dest="ams_command", required=True, parser_class=type(p))
    c = ams_sub.add_parser(
        "calibrate",
        help="bounds from nominal simulations with measurement noise",
        description="Calibrate the AMS bounds (decentralised and "
        "centralised Chernoff α, Hoeffding) from nominal "
        "closed-loop runs with measurement noise, varied "
        "starts and no relocations; write them as JSON.",
    )
    c.add_argument("formation", help="formation TOML file")
    c.add_argument("--out", required=True, metavar="FILE", help="bounds JSON to write")
    c.add_argument("--force", action="store_true", help="replace FILE if it exists")
    c.add_argument(
        "--gamma",
        type=probability("--gamma"),
        default=0.01,
        metavar="γ",
        help="tail probability γ in (0, 1) (default 0.01)",
    )
    c.add_argument(
        "--delta",
        type=probability("--delta"),
        default=None,
        metavar="δ",
        help="confidence of the empirical threshold: its false-trigger rate is <= γ with "
        "probability >= 1 − δ over the calibration runs (default 0.05)",
    )
    c.add_argument(
        "--window",
        type=positive_int("--window", limit=MAX_WINDOW, why="a window spans steps of one run"),
        default=3,
        metavar="W",
        help="window length w (default 3)",
    )
    c.add_argument(
        "--runs",
        type=positive_int("--runs", limit=MAX_RUNS, why="each run is a whole closed loop"),
        default=None,
        metavar="K",
        help="nominal runs (default 24; 4 with SEGSETS_FAST=1)",
    )
    c.add_argument(
        "--steps",
        type=positive_int("--steps", limit=MAX_STEPS, why="every step logs every robot's plan"),
        default=None,
        metavar="T",
        help="control steps per run (default 60; 25 with SEGSETS_FAST=1)",
    )
    c.add_argument(
        "--noise",
        type=number("--noise", positive=True),
        default=DEFAULT_NOISE_STD,
        metavar="STD",
        help=f"std of the noise on measured positions (default {DEFAULT_NOISE_STD:g})",
    )
    c.add_argument(
        "--seed",
        type=nonneg_int("--seed"),
        default=0,
        metavar="S",
        help="base seed of the starts and the noise (default 0)",
    )
    c.add_argument(
        "--horizon",
        type=horizon,
        default=None,
        metavar="N|auto",
        help="MPC horizon; default: the file's if every start is in Θ_N, else "
        "the smallest feasible one (said in the output)",
    )
    c.add_argument(
        "--spread",
        type=number("--spread", positive=False),
        default=DEFAULT_START_SPREAD,
        metavar="X",
        help=f"half-width of the box of start displacements (default {DEFAULT_START_SPREAD:g})",
    )
    c.add_argument(
        "--workers",
        type=positive_int("--workers", limit=MAX_WORKERS, why="processes on this machine"),
        default=None,
        metavar="W",
        help="worker processes (default min(2, cores))",
    )
    c.add_argument(
        "--no-collision",
        dest="collision",
        action="store_false",
        help="calibrate without on-demand collision avoidance",
    )
    c.set_defaults(func=_cmd_calibrate)
