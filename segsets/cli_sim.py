"""``segsets simulate``: the closed loop of a formation file, with logs, metrics and a figure.

::

    segsets simulate SCENARIO.toml --out DIR [--no-collision] [--perturb SPEC] [--steps K]
                     [--noise STD] [--seed S] [--horizon N|auto] [--force]
                     [--robot MODEL|file] [--plant kinematic|irsim] [--realtime]

Writes into ``DIR``: ``log.npz`` and ``summary.csv`` (:meth:`segsets.sim.SimResult.save`),
``metrics.json`` (:mod:`segsets.metrics` plus the settings, the relocations, Remark 3,
fallback events and every change made to the scenario) and ``trajectory.png``.
Everything is written into a temporary directory next to ``DIR`` and renamed into place
at the very end: an error or an interrupt leaves nothing behind. ``DIR`` must not exist,
or be empty, unless ``--force`` (then it is replaced).

The horizon
-----------
Theorem 1 needs every start in Θ_N(Ω_e, U). Without ``--horizon`` the file's N is used
when it satisfies that; when it does not (the paper's scenario as printed: N = 10, the
leaders need 40 steps), the command **says so** and runs the closest faithful variant:
the smallest horizon that makes every robot feasible (``--horizon auto``), naming the
change on stdout and under ``"changes"`` in ``metrics.json``. ``--horizon N`` is taken
as given: a start outside Θ_N is then an error (exit status 2).

``--perturb``
-------------
``paper`` (Sec. V-A, Scenario 1: every robot, k = 8, 10, 12, ‖p‖∞ <= 0.6, seed 0) or
``"robots=2,4;steps=8,10,12;size=0.6;seed=0"`` (keys: robots (ids or ``all``), steps,
size, seed, kind = ``box`` | ``edge``; see :func:`segsets.sim.parse_perturbation_spec`).

Robots (``--robot``)
--------------------
``--robot turtlebot3-waffle-pi`` (or ``file``: the formation's ``[robot]`` table) runs
differential-drive robots (:mod:`segsets.robots`): the formation is folded (``U`` shrunk,
``r_min`` and ``r`` inflated, printed) so that the point-model guarantees hold for the
bodies, the robots start facing their first targets, and the world is ``--plant``:
``kinematic`` (exact unicycles) or ``irsim`` (IR-SIM, :mod:`segsets.irsim_plant`, whose
collision detection counts contacts). On a formation with robots 2 and 4 and no
``--perturb``, Sec. V-B's perturbations are drawn from ``--seed``
(:func:`segsets.experiment.experiment_perturbations`; ``--perturb none`` for none,
``--perturb experiment`` to ask for them). On ``paper_experiment`` the report puts
Table II's experiment rows beside ours, with the ``h`` the printed rows would need.
``--realtime`` paces the loop on the wall clock (:class:`segsets.fleet.RealtimeLoop`).
Extra outputs: ``poses.npy`` (T + 1, n, 3), ``robots.png`` (Fig. 6 style),
``snapshots.png`` (Fig. 5 style), and with ``--animate`` the GIF shows bodies and headings.

Errors
------
As for ``segsets certify``: a :class:`~segsets.errors.SegsetsError` (bad file, bad
option, infeasible start, ...) becomes one line on stderr and exit status 2, no traceback.

Adding options
--------------
Append a function ``f(parser)`` to :data:`ARGUMENTS` to add command-line options, and a
function ``g(args, formation, sets) -> trigger | None`` to :data:`TRIGGERS` to build an
AMS trigger from them (the first non-None wins; none means
:class:`segsets.ams.AlwaysMeasured`). Every option lands in ``metrics.json["settings"]``
automatically.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from segsets._argtypes import horizon, nonneg_int, number, positive_int
from segsets.errors import ParameterError
from segsets.limits import MAX_STEPS
from segsets.tolerance import DURATION_FLOOR

__all__ = ["ARGUMENTS", "TRIGGERS", "SimulateRun", "register", "run_simulate"]


# ----------------------------------------------------------------------- options


def _core_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("formation", help="formation TOML file")
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output directory (must not exist or be empty, unless --force)",
    )
    p.add_argument("--force", action="store_true", help="replace DIR if it exists")
    p.add_argument(
        "--no-collision",
        dest="collision",
        action="store_false",
        help="no collision avoidance (the same as --avoidance off)",
    )
    p.add_argument(
        "--avoidance",
        choices=("paper", "safe", "off"),
        default=None,
        help="collision avoidance: 'paper' (Sec. III-C as printed, sign of (10) "
        "corrected), 'safe' (whole-horizon separating half-spaces with a "
        "closed-loop guarantee; segsets.avoidance) or 'off'; default: the "
        "file's [avoidance] scheme ('safe' unless it says otherwise)",
    )
    p.add_argument(
        "--roundabout",
        metavar="auto|crowded|off|X,Y",
        default=None,
        help="safe scheme: robots whose straight way passes near this centre go round it "
        "anticlockwise ('auto': the centroid of the starts and targets; 'crowded': "
        "that centroid when many ways meet there (segsets.sim.ROUNDABOUT_CROWD); "
        "segsets.avoidance.roundabout_point); default: the file's [avoidance] roundabout "
        "('crowded' unless it says otherwise)",
    )
    p.add_argument(
        "--animate", action="store_true", help="also write trajectory.gif, an animation of the run"
    )
    p.add_argument(
        "--perturb",
        metavar="SPEC",
        default=None,
        help="relocations: 'paper' (every robot, k = 8, 10, 12, |p|inf <= 0.6, "
        "seed 0) or keys separated by ';', e.g. "
        "'robots=2,4;steps=8,10,12;size=0.6;seed=0' (optional kind=box|edge)",
    )
    p.add_argument(
        "--steps",
        type=positive_int("--steps", limit=MAX_STEPS, why="every step logs every robot's plan"),
        default=None,
        metavar="K",
        help=f"number of control steps (default: until settled in Ω_e, at most "
        f"400; limit {MAX_STEPS})",
    )
    p.add_argument(
        "--noise",
        type=number("--noise", positive=False),
        default=0.0,
        metavar="STD",
        help="std of Gaussian noise on measured positions (default 0)",
    )
    p.add_argument(
        "--seed",
        type=nonneg_int("--seed"),
        default=0,
        metavar="S",
        help="seed of the measurement noise (default 0)",
    )
    p.add_argument(
        "--horizon",
        type=horizon,
        default=None,
        metavar="N|auto",
        help="MPC horizon; default: the file's if every start is in Θ_N, "
        "else the smallest feasible one (said in the output)",
    )


def _robot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        metavar="MODEL",
        default=None,
        help="run differential-drive robots (segsets.robots): a model name "
        "('turtlebot3-waffle-pi') or 'file' for the formation's [robot] table; U, r_min "
        "and r are folded so the point-model guarantees hold for the bodies",
    )
    p.add_argument(
        "--plant",
        choices=("kinematic", "irsim"),
        default=None,
        help="the world of a --robot run: 'kinematic' (exact unicycles, default) or "
        "'irsim' (IR-SIM, whose collision detection counts contacts; needs ir-sim)",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="with --robot: pace the loop on the wall clock (segsets.fleet.RealtimeLoop "
        "over a simulated or IR-SIM fleet) and report computation time per step and "
        "deadline misses",
    )


#: Functions ``f(parser)`` adding options to ``segsets simulate`` (the AMS options go here).
ARGUMENTS: list[Callable[[argparse.ArgumentParser], None]] = [_core_arguments, _robot_arguments]

#: Functions ``g(args, formation, sets) -> trigger | None``; the first non-None is used.
TRIGGERS: list[Callable[[argparse.Namespace, Any, Any], Any]] = []

# --ams MODE [--bounds FILE] [--heuristic-threshold X] (segsets.cli_ams)
from segsets.cli_ams import ams_arguments, ams_trigger  # noqa: E402

ARGUMENTS.append(ams_arguments)
TRIGGERS.append(ams_trigger)


def register(sub: Any) -> None:
    """Add ``simulate`` to the ``segsets`` sub-command parsers."""
    p = sub.add_parser(
        "simulate",
        help="closed loop of a formation: logs, metrics, figure",
        description="Run the closed loop of a formation file; write log.npz, "
        "summary.csv, metrics.json and trajectory.png into DIR.",
    )
    for add in ARGUMENTS:
        add(p)
    p.set_defaults(func=_cmd_simulate)


# ----------------------------------------------------------------------- the run


@dataclass(frozen=True)
class SimulateRun:
    """What :func:`run_simulate` did: the result, its metrics, and the report.

    Attributes
    ----------
    result : segsets.sim.SimResult
        The closed-loop run.
    metrics : segsets.metrics.RunMetrics
        :func:`segsets.metrics.evaluate` of ``result``.
    report : dict
        The JSON-safe report ``segsets simulate`` writes (``report.json``): horizon used and
        why, changes made to the scenario, settings, relocations, Remark 3 checks, events,
        metrics, safety and timing.
    notice : str
        The line saying what was changed to make the scenario runnable (empty: nothing).
    plant : segsets.robots.Plant or None
        The plant the run moved (kinematic, IR-SIM or the paced real-time loop); None for
        the point model.
    """

    result: Any
    metrics: Any
    report: dict[str, Any]
    notice: str
    plant: Any = None


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return _json_safe(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Path):
        return str(x)
    return x


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    return {
        k: v
        for k, v in sorted(vars(args).items())
        if k not in ("func", "command") and not callable(v)
    }


def roundabout_arg(text: str, fm: Any) -> str | tuple[float, float] | None:
    """``--roundabout``: "auto", "crowded", "off" (None) or a centre "X,Y" (2-D formations
    only)."""
    t = text.strip()
    if t == "off":
        return None
    if t in ("auto", "crowded") and fm.system.n == 2:
        return t
    parts = t.split(",")
    if fm.system.n == 2 and len(parts) == 2:
        try:
            c = (float(parts[0]), float(parts[1]))
        except ValueError:
            c = (math.nan, math.nan)
        if all(math.isfinite(v) for v in c):
            return c
    raise ParameterError(
        f"--roundabout: expected auto, crowded, off or a centre X,Y"
        f"{'' if fm.system.n == 2 else ' (2-D positions only)'}, got {text!r}"
    )


def run_simulate(
    args: argparse.Namespace,
    *,
    progress: bool = False,
    on_notice: Callable[[str], None] | None = None,
) -> SimulateRun:
    """Everything of ``segsets simulate`` except writing files (for the CLI and tests).

    ``on_notice`` receives, before the run starts, the line saying what was changed to
    make the scenario runnable (if anything).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``segsets simulate`` arguments (``formation``, ``steps``, ``horizon``,
        ``perturb``, ``noise``, ``seed``, ``collision``, and optionally ``avoidance``,
        ``robot``, ``plant``, ``realtime`` and the trigger options).
    progress : bool, keyword-only
        Report the run's progress on stderr (:mod:`segsets._progress`); default False.
    on_notice : callable of str, keyword-only, optional
        Called once with the notice line when the scenario had to be changed (the file's
        horizon infeasible); default None: the notice is only returned.

    Returns
    -------
    SimulateRun

    Raises
    ------
    ParameterError
        Bad arguments (one message naming the option).
    """
    from segsets.formation import load_formation
    from segsets.metrics import evaluate, no_progress, no_progress_summary
    from segsets.sim import (
        DEFAULT_MAX_STEPS,
        auto_horizon,
        check_noise,
        check_relocation_size,
        formation_sets,
        parse_perturbation_spec,
        simulate,
    )

    robot_name = getattr(args, "robot", None)
    plant_kind = getattr(args, "plant", None)
    if plant_kind is not None and robot_name is None:
        robot_name = "file"
    experiment = args.perturb == "experiment" or (args.perturb is None and robot_name is not None)
    spec = (
        parse_perturbation_spec(args.perturb)
        if args.perturb is not None and args.perturb not in ("experiment", "none")
        else None
    )
    if plant_kind == "irsim":
        from segsets.irsim_plant import require_irsim

        require_irsim()  # one clear error before any work
    fm = load_formation(args.formation)
    if getattr(args, "roundabout", None) is not None:
        fm = replace(fm, avoidance_roundabout=roundabout_arg(args.roundabout, fm))
    robot_fold = None
    if robot_name is not None:
        from segsets.robots import fold_formation, resolve_model

        if robot_name == "file":
            if fm.robot_model is None:
                raise ParameterError(
                    "--robot file: the formation has no [robot] table (name a model, e.g. "
                    "--robot turtlebot3-waffle-pi)"
                )
            model = fm.robot_model
        else:
            model = resolve_model(robot_name)
        point_fm = fm
        fm, robot_fold = fold_formation(fm, model=model)
    check_noise("--noise", float(args.noise), fm)
    if spec is not None:
        check_relocation_size("--perturb size", float(spec.size), fm)
    sets = formation_sets(fm)
    ah = auto_horizon(fm, sets=sets)
    changes: list[dict[str, Any]] = []
    notice = ""
    if args.horizon is None:
        N, source = fm.horizon, "file"
        if ah.outside:
            N, source = ah.horizon, "auto (file horizon infeasible)"
            need = ", ".join(f"robot {i}: {ah.needs[i]}" for i in ah.outside)
            why = (
                f"the scenario as given cannot run as the theory requires: with the file's "
                f"horizon N = {fm.horizon}, robot(s) {list(ah.outside)} start outside "
                f"Θ_N(Ω_e, U) (min_steps {need}), so the first MPC problem is infeasible "
                f"(Theorem 1 assumes e[0] ∈ Θ_N). Closest faithful variant: the smallest "
                f"horizon that makes every robot feasible, N = {ah.horizon}; nothing "
                f"else changed"
            )
            changes.append(
                {"what": "mpc.horizon", "from": fm.horizon, "to": ah.horizon, "why": why}
            )
            notice = (
                f"note: {fm.name}: horizon N = {fm.horizon} (file) is infeasible — "
                f"robot(s) {list(ah.outside)} start outside Θ_{fm.horizon} "
                f"(min_steps {need}); running the closest faithful variant with "
                f"N = {ah.horizon} (the smallest feasible horizon); nothing else changed"
            )
    elif args.horizon == "auto":
        N, source = ah.horizon, "auto (--horizon auto)"
        if N != fm.horizon:
            changes.append(
                {
                    "what": "mpc.horizon",
                    "from": fm.horizon,
                    "to": N,
                    "why": "--horizon auto: max over robots of min_steps(e[0])",
                }
            )
    else:
        N, source = int(args.horizon), "--horizon"
        if N != fm.horizon:
            changes.append(
                {
                    "what": "mpc.horizon",
                    "from": fm.horizon,
                    "to": N,
                    "why": "--horizon given on the command line",
                }
            )
    if notice and on_notice is not None:
        on_notice(notice)
    ids = [rb.id for rb in fm.robots]
    perts = spec.draw(ids) if spec is not None else ()
    heading = 0.0
    if experiment and (args.perturb == "experiment" or {2, 4} <= set(ids)):
        from segsets.experiment import experiment_perturbations

        perts, heading = experiment_perturbations(ids, seed=args.seed)
    plant: Any = None
    if robot_fold is not None:
        from segsets.robots import KinematicPlant, start_targets

        T = start_targets(fm)
        kw = {"targets": lambda x: T, "heading_noise": heading, "rng": args.seed}
        if getattr(args, "realtime", False):
            from segsets.fleet import IRSimFleet, RealtimeLoop, SimulatedFleet, WallClock
            from segsets.robots import initial_poses

            m = robot_fold.model
            x0 = np.array([rb.x0 for rb in fm.robots])
            poses0 = initial_poses(x0, T, m.offset)
            clock = WallClock()
            fleet = (
                IRSimFleet(poses0, clock=clock, model=m, dt=float(fm.h or 0.0) / 20)
                if plant_kind == "irsim"
                else SimulatedFleet(poses0, clock=clock, model=m)
            )
            plant = RealtimeLoop(fleet, m, clock=clock)
        elif plant_kind == "irsim":
            from segsets.irsim_plant import IRSimPlant

            plant = IRSimPlant(robot_fold.model, **kw)
        else:
            plant = KinematicPlant(robot_fold.model, **kw)
    cap = args.steps if args.steps is not None else DEFAULT_MAX_STEPS
    late = [p for p in perts if p.step >= cap]
    if late:
        raise ParameterError(
            f"--perturb: step {late[0].step} is not before the end of the run "
            f"({cap} steps; see --steps)"
        )
    trigger = None
    for make in TRIGGERS:
        trigger = make(args, fm, sets)
        if trigger is not None:
            break
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    res = simulate(
        fm,
        steps=args.steps,
        collision=args.collision,
        avoidance=getattr(args, "avoidance", None),
        perturbations=perts,
        noise_std=args.noise,
        rng=rng,
        trigger=trigger,
        progress=progress,
        horizon=N,
        sets=sets,
        plant=plant,
    )
    wall = time.perf_counter() - t0
    met = evaluate(res)
    ev_counts: dict[str, int] = {}
    for e in res.events:
        ev_counts[e.kind] = ev_counts.get(e.kind, 0) + 1
    report = {
        "scenario": fm.name,
        "source": str(args.formation),
        "horizon": {"file": fm.horizon, "used": N, "source": source},
        "changes": changes,
        "min_steps": {str(k): v for k, v in ah.needs.items()},
        "settings": {
            **_settings(args),
            "perturb_resolved": spec.describe() if spec else None,
            "trigger": res.trigger_name,
            "collision_slots": res.collision_slots,
            "steps_cap": cap,
        },
        "steps": res.steps,
        "perturbations": [
            {"step": p.step, "robot": p.robot, "displacement": list(p.displacement)}
            for p in res.perturbations
        ],
        "remark3": [
            {
                "step": c.step,
                "robot": c.robot,
                "min_steps": c.steps,
                "in_theta_N": c.in_theta_N,
                "clear_of_obstacles": c.clear_of_obstacles,
                "obstacle": c.obstacle,
            }
            for c in res.remark3
        ],
        "remark3_all_clear_of_obstacles": all(c.clear_of_obstacles for c in res.remark3),
        "remark3_all_in_theta_N": all(c.in_theta_N for c in res.remark3),
        "events": ev_counts,
        "event_log": [
            {"step": e.step, "robot": e.robot, "kind": e.kind, "detail": e.detail}
            for e in res.events
            if e.kind != "perturbation"
        ],
        "fallback_steps": res.n_fallbacks,
        "held": list(res.held),
        "metrics": met.to_dict(),
        "avoidance": res.avoidance,
        "roundabout": (
            list(fm.avoidance_roundabout)
            if isinstance(fm.avoidance_roundabout, tuple)
            else fm.avoidance_roundabout
        ),
        "roundabout_centre": None if res.roundabout is None else list(res.roundabout),
        "obstacles": [
            {"name": o.name, "kind": o.kind, "clearance": o.clearance, "moving": o.moving}
            for o in res.obstacles
        ],
        **_safety(res),
        "deadlocks": sum(1 for e in res.events if e.kind == "deadlock"),
        "no_progress": no_progress_summary(no_progress(res)),
        "timing": {
            "wall_s": wall,
            "step_ms_mean": 1e3 * float(np.mean(res.step_time)),
            "solve_share": float(res.solve_time.sum() / max(res.step_time.sum(), DURATION_FLOOR)),
        },
    }
    if robot_fold is not None:
        report["robot"] = _robot_report(point_fm, robot_fold, plant, plant_kind, met, heading)
        if hasattr(plant, "report"):
            report["robot"]["realtime"] = plant.report()
    return SimulateRun(res, met, _json_safe(report), notice, plant)


def _robot_report(
    point_fm: Any, fold: Any, plant: Any, kind: str | None, met: Any, heading: float
) -> dict[str, Any]:
    """Sec. V-B on robots: the fold, the plant's record, Table II beside the paper's."""
    from segsets.experiment import (
        PAPER_TABLE2_EXPERIMENT,
        folded_min_steps,
        required_sampling_time,
    )

    rows = {}
    table = PAPER_TABLE2_EXPERIMENT if point_fm.name.startswith("paper_experiment") else {}
    for row, (l1, lo, f1) in table.items():
        need = required_sampling_time(
            point_fm, leaders=lo, followers=f1 + 1, v_max=fold.model.v_max
        )
        rows[row] = {
            "paper": [l1, lo, f1],
            "h_needed_box": need.h_box,
            "h_needed_speed": need.h_speed,
            "binding_robot": need.binding,
        }
    poses = plant.pose_log()
    contacts = plant.contact_steps() if kind == "irsim" else None
    return {
        "plant": kind or "kinematic",
        "fold": fold.to_dict(),
        "fold_lines": fold.lines(),
        "heading_perturbation_max": heading,
        "heading_changes": [[k, i, d] for k, i, d in plant.relocations],
        "limited_commands": plant.limited,
        "min_body_gap": plant.min_body_gap(),
        "irsim_contacts": None if contacts is None else [list(c) for c in contacts],
        "start_poses": poses[0].tolist(),
        "final_poses": poses[-1].tolist(),
        "ours": [met.leaders_theta1, met.leaders_omega, met.followers_theta1],
        "table2_experiment": rows,
        "folded_min_steps_any_h": folded_min_steps(point_fm, fold.model.offset),
    }


def robot_text(run: SimulateRun) -> list[str]:
    """The lines ``segsets simulate --robot`` prints before the summary."""
    rr = run.report.get("robot")
    if rr is None:
        return []
    res = run.result
    fd = rr["fold"]
    lines = list(rr["fold_lines"])
    lines.append(f"  plant: {rr['plant']}; starts (axle x, y, heading) and goals:")
    for i, rid in enumerate(res.ids):
        x, y, th = rr["start_poses"][i]
        lines.append(
            f"    robot {rid} ({res.roles[i]}): look-ahead point "
            f"({res.positions[0][i][0]:.2f}, {res.positions[0][i][1]:.2f}), axle "
            f"({x:.3f}, {y:.3f}), heading {math.degrees(th):.1f}°"
            + (
                f", goal ({res.goals[i][0]:.2f}, {res.goals[i][1]:.2f})"
                if res.roles[i] == "leader"
                else f", follows robot {res.leaders[i]}"
            )
        )
    for p in res.perturbations:
        dth = next(
            (d for k, i, d in rr["heading_changes"] if k == p.step and res.ids[i] == p.robot), 0.0
        )
        lines.append(
            f"  perturbation: robot {p.robot} at step {p.step} by "
            f"({p.displacement[0]:+.3f}, {p.displacement[1]:+.3f}) m, "
            f"heading {math.degrees(dth):+.1f}°"
        )
    lines.append(
        f"  limits bound in {rr['limited_commands']} (step, robot) commands; least body gap "
        f"{rr['min_body_gap']:.4f} m at the samples (guaranteed "
        f"{fd['body_clearance']:.4f} m at all times"
        " unless a relocation breaks it)"
    )
    rt = rr.get("realtime")
    if rt is not None:
        lines.append(
            f"  real time: period {rt['period']:g} s, computation per step mean "
            f"{1e3 * rt['compute_mean']:.0f} ms, max {1e3 * rt['compute_max']:.0f} ms, "
            f"{len(rt['misses'])} deadline miss(es) of {rt['steps']} steps"
        )
    if rr["irsim_contacts"] is not None:
        c = rr["irsim_contacts"]
        pairs = sorted({(int(res.ids[i]), int(res.ids[j])) for _, i, j in c})
        lines.append(
            f"  IR-SIM contacts: {len(c)} (step, pair)" + (f", pairs {pairs}" if c else "")
        )

    def f(v: Any) -> str:
        return "-" if v is None else str(v)

    ours = rr["ours"]
    if not rr["table2_experiment"]:
        return lines
    lines.append("  Table II, experiment (leaders Θ_1, leaders Ω_e, followers Θ_1):")
    lines.append(
        f"    ours ({res.avoidance}, h = {res.h:g} s): {f(ours[0])}, {f(ours[1])}, {f(ours[2])}"
    )
    for row, d in rr["table2_experiment"].items():
        p = d["paper"]
        lines.append(
            f"    paper '{row}': {p[0]}, {p[1]}, {p[2]} — reachable only with h >= "
            f"{d['h_needed_box']:.3f} s (printed ‖u_e‖∞ <= "
            f"{fd['file_u_max']:g}, robot "
            f"{d['binding_robot']}) and h >= {d['h_needed_speed']:.3f} s at v_max"
        )
    fm_steps = rr["folded_min_steps_any_h"]
    lines.append(
        f"    folded for the robot (per-step reach <= d/√2 = "
        f"{fd['model']['offset'] / math.sqrt(2):.4f} m per axis at any h): leaders need >= "
        f"{max(v for k, v in fm_steps.items() if int(k) in _leader_ids(res))} steps whatever h "
        f"is (Table II: 16)"
    )
    return lines


def _leader_ids(res: Any) -> set[int]:
    return {int(i) for i, r in zip(res.ids, res.roles, strict=True) if str(r) == "leader"}


def _safety(res: Any) -> dict[str, Any]:
    """The exact post-run safety certificate (segsets.avoidance.certify_safety)."""
    from segsets.avoidance import between_samples, certify_safety

    cert = certify_safety(res.positions, res.ids, res.r_min, res.obstacles)
    step = np.diff(np.asarray(res.positions), axis=0)
    delta = float(np.linalg.norm(step, axis=-1).max()) if step.size else 0.0
    d = cert.to_dict()
    d["between_samples_lower_bound"] = (
        between_samples(cert.min_pair_distance, delta)
        if math.isfinite(cert.min_pair_distance)
        else None
    )
    d["max_step_length"] = delta
    return d


def summary_text(run: SimulateRun, out: Path) -> str:
    r, m = run.report, run.metrics
    lines = [
        f"{r['scenario']}: {r['steps']} steps, horizon N = {r['horizon']['used']} "
        f"({r['horizon']['source']}), avoidance '{r['avoidance']}', "
        f"{len(r['perturbations'])} relocation(s), noise σ = {r['settings']['noise']:g}"
    ]
    for c in r["changes"]:
        lines.append(f"  changed: {c['what']} {c['from']} -> {c['to']}")

    def f(v: Any) -> str:
        return "-" if v is None else str(v)

    lines.append(
        f"  convergence (first step staying in the set, max per type): leaders Θ_1 "
        f"{f(m.leaders_theta1)}, Ω_e {f(m.leaders_omega)}; followers Θ_1 "
        f"{f(m.followers_theta1)}, Ω_e {f(m.followers_omega)}"
    )
    md = m.min_distance
    lines.append(
        f"  min distance {md.distance:.4g} (robots {md.pair[0]}, {md.pair[1]} at step "
        f"{md.step}); r_min = {m.r_min:g}; N_c actual {m.n_c_actual}, predicted "
        f"{m.n_c_predicted}"
    )
    sc = "yes" if r["safety_certified"] else "NO"
    lines.append(
        f"  safety certified (exact, every pair >= r_min and every obstacle clearance "
        f"kept at every step): {sc} ({r['pair_violations']} pair and "
        f"{r['obstacle_violations']} obstacle violation(s))"
    )
    if r["deadlocks"]:
        lines.append(f"  deadlock detected {r['deadlocks']} time(s) (see event_log)")
    if r["no_progress"]["robots"]:
        from segsets.sim import DEADLOCK_MOVE, DEADLOCK_WINDOW

        npg = r["no_progress"]
        lines.append(
            f"  no progress (outside Ω_e, < {DEADLOCK_MOVE:g}·r_min closer in "
            f"{DEADLOCK_WINDOW} steps): {npg['robots']} "
            f"robot(s), longest {npg['longest']} consecutive steps (robot {npg['longest_robot']})"
        )
    if r["fallback_steps"]:
        lines.append(
            f"  MPC without solution at {r['fallback_steps']} (step, robot): "
            f"{r['events'].get('tail', 0)} tail start(s), held robots {r['held']}"
        )
    if r["remark3"]:
        lines.append(
            f"  Remark 3 after relocations: every relocated error in Θ_N: "
            f"{'yes' if r['remark3_all_in_theta_N'] else 'NO'}; every relocated "
            f"robot clear of obstacles: "
            f"{'yes' if r['remark3_all_clear_of_obstacles'] else 'NO'}"
        )
    if not m.all_converged:
        lines.append("  NOT every robot converged within the run")
    gif = " trajectory.gif" if run.report["settings"].get("animate") else ""
    rob = " poses.npy robots.png snapshots.png" if "robot" in r else ""
    lines.append(f"  wrote {out}/: log.npz summary.csv metrics.json trajectory.png{rob}{gif}")
    return "\n".join(lines)


# ----------------------------------------------------------------------- files


def write_outputs(run: SimulateRun, directory: Path) -> None:
    """``log.npz``, ``summary.csv``, ``metrics.json``, ``trajectory.png`` into ``directory``."""
    from segsets.plot import save_figure, trajectory_figure
    from segsets.sim import atomic_write

    run.result.save(directory)
    text = json.dumps(run.report, indent=2, allow_nan=False).encode("utf-8")
    atomic_write(directory / "metrics.json", lambda fh: fh.write(text))
    save_figure(trajectory_figure(run.result), directory / "trajectory.png")
    robot = run.plant is not None
    if robot:
        from segsets.plot import robot_snapshots_figure, robot_trajectory_figure

        poses = run.plant.pose_log()
        radius = float(run.plant.model.radius)
        atomic_write(directory / "poses.npy", lambda fh: np.save(fh, poses))
        save_figure(robot_trajectory_figure(run.result, poses, radius), directory / "robots.png")
        save_figure(robot_snapshots_figure(run.result, poses, radius), directory / "snapshots.png")
    if run.report["settings"].get("animate"):
        from segsets.plot import write_animation, write_robot_animation

        if robot:
            write_robot_animation(run.result, poses, radius, directory / "trajectory.gif")
        else:
            write_animation(run.result, directory / "trajectory.gif")


def _cmd_simulate(args: argparse.Namespace) -> int:
    import warnings

    from segsets._io import install_dir, one_line_warning, reserve_output_dir
    from segsets.formation import TargetConflictWarning

    out = Path(args.out)
    tmp = reserve_output_dir(args.out, force=args.force)  # checked before any work
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", TargetConflictWarning)
            warnings.showwarning = one_line_warning
            run = run_simulate(args, progress=True, on_notice=lambda s: print(s, flush=True))
        write_outputs(run, tmp)
        install_dir(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    for line in robot_text(run):
        print(line)
    print(summary_text(run, out))
    return 0
