"""The ``segsets`` command line.

Every command turns a :class:`~segsets.errors.SegsetsError` (bad input, impossible
formation, infeasible start, solver failure) into one line on stderr and exit status 2,
with no traceback; nothing is written unless the whole command succeeded.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import numpy as np

from segsets._argtypes import horizon as _horizon_arg
from segsets._argtypes import number
from segsets.errors import SegsetsError
from segsets.limits import MAX_HORIZON, check_horizon

__all__ = ["main"]


class _Formatter(argparse.HelpFormatter):
    """Help text wrapped at spaces only: a SPEC like 'robots=2,4;size=0.6' is never split."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        import textwrap

        text = self._whitespace_matcher.sub(" ", text).strip()
        return textwrap.wrap(text, width, break_long_words=False, break_on_hyphens=False)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, status 2
        # argparse writes "argument --x: " before a converter's message, which names --x
        message = re.sub(r"^argument (\S+): \1: ", r"\1: ", message)
        self.exit(2, f"segsets: error: {message} (see 'segsets --help')\n")


# ---------------------------------------------------------------------------- certify


def certify_formation(
    path: str,
    horizon: str | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    region: float | None = None,
    perturb: str | None = None,
) -> dict[str, Any]:
    """The data of ``segsets certify``: one entry per robot (see the README for fields).

    ``region`` (an ∞-radius R > 0) adds ``tau_certified_region`` per robot: one τ valid for
    every start within R of the robot's initial error, intersected with Θ_N.
    ``perturb`` (the grammar of ``simulate --perturb``) adds ``tau_certified_perturbed``:
    one τ valid for every relocation the SPEC allows (see
    :func:`segsets.bound.certify_relocations` for what is assumed).
    """
    from segsets.bound import (
        RELOCATION_ASSUMPTIONS,
        box_region,
        certificate_record,
        certify,
        certify_region,
        certify_relocations,
        observed_tau,
    )
    from segsets.formation import load_formation
    from segsets.polytope import Polytope
    from segsets.sets import desired_sets, min_steps
    from segsets.sim import parse_perturbation_spec

    spec = parse_perturbation_spec(perturb) if perturb is not None else None
    fm = load_formation(path)
    system = fm.system
    cache: dict[tuple[float, ...], Any] = {}
    witness_cache: dict = {}  # robots with the same data share witness plans

    def sets_for(e_s: np.ndarray) -> Any:
        key = tuple(np.round(e_s, 12))
        if key not in cache:
            cache[key] = desired_sets(system, e_s, fm.rho, fm.lam)
        return cache[key]

    needs: dict[int, int | None] = {}
    for rb in fm.robots:
        ds = sets_for(rb.e_s)
        try:
            needs[rb.id] = min_steps(system, ds.Omega, rb.e0, K=MAX_HORIZON).steps
        except SegsetsError:
            needs[rb.id] = None
    N = fm.horizon
    auto = False
    if horizon not in (None, "", "file"):
        if horizon == "auto":
            if any(v is None for v in needs.values()):
                bad = [k for k, v in needs.items() if v is None]
                raise SegsetsError(
                    f"--horizon auto: robot(s) {bad} cannot reach Ω_e within "
                    f"{MAX_HORIZON} steps (the horizon limit) from their start"
                )
            N = max(1, max(v for v in needs.values() if v is not None))
            auto = True
        else:
            try:
                N = int(horizon)
            except ValueError:
                raise SegsetsError(
                    f"--horizon: expected a positive integer or 'auto', got {horizon!r}"
                ) from None
            N = check_horizon(N, name="--horizon")
    robots = []
    for rb in fm.robots:
        if progress:
            progress(f"robot {rb.id}")
        ds = sets_for(rb.e_s)
        cert = certify(system, ds, rb.Q, rb.R, N, rb.e0, cost=fm.cost, cache=witness_cache)
        tau_obs = None
        if cert.in_feasible_set:
            tau_obs = observed_tau(
                system, ds, rb.Q, rb.R, N, rb.e0, cost=fm.cost, min_steps=needs[rb.id]
            )
        entry = {
            "id": rb.id,
            "role": rb.role,
            "leader": rb.leader,
            "e_s": rb.e_s.tolist(),
            "initial_error": rb.e0.tolist(),
            "horizon": N,
            **certificate_record(cert, tau_obs),
            "min_steps": needs[rb.id],
        }
        if region is not None:
            reg, note = box_region(system, ds, N, rb.e0, float(region))
            rc = certify_region(
                system, ds, rb.Q, rb.R, N, reg, cost=fm.cost, cache=witness_cache, note=note
            )
            entry["tau_certified_region"] = rc.tau_certified
            entry["region"] = {
                "note": note,
                "vertices": rc.vertices.tolist(),
                "V_upper": None if rc.V_upper is None else float(rc.V_upper),
                "tau_bounds": rc.tau_bounds,
                "reasons": list(rc.reasons),
            }
        if spec is not None:
            moved = {r.id for r in fm.robots} if spec.robots is None else set(spec.robots)
            unknown = sorted(moved - {r.id for r in fm.robots})
            if unknown:
                raise SegsetsError(f"--perturb robots: no robot with id {unknown} in the formation")
            # x <- x + p moves e = x_d − x by −p (own) and by +p_L (a follower's leader)
            count = int(rb.id in moved) + int(rb.leader is not None and rb.leader in moved)
            if count == 0:
                entry["tau_certified_perturbed"] = entry["tau_certified"]
                entry["perturbed"] = {"jump_radius": 0.0, "note": "not relocated"}
            else:
                D = Polytope.cube(system.n, count * spec.size)
                pc = certify_relocations(
                    system,
                    ds,
                    rb.Q,
                    rb.R,
                    N,
                    rb.e0,
                    {int(k): D for k in spec.steps},
                    cost=fm.cost,
                    cache=witness_cache,
                )
                entry["tau_certified_perturbed"] = pc.tau_certified
                entry["perturbed"] = {
                    "jump_radius": count * spec.size,
                    "last_step": pc.last_step,
                    "region_vertices": None if pc.region is None else pc.region.vertices.tolist(),
                    "tau_bounds_after_last": None
                    if pc.region_cert is None
                    else pc.region_cert.tau_bounds,
                    "reasons": list(pc.reasons),
                }
        robots.append(entry)
    extra: dict[str, Any] = {}
    if region is not None:
        extra["region_radius"] = float(region)
    if spec is not None:
        extra["perturb"] = spec.describe()
        extra["perturb_assumptions"] = RELOCATION_ASSUMPTIONS
    return {
        **extra,
        "formation": fm.name,
        "source": path,
        "cost": fm.cost,
        "horizon": N,
        "horizon_from": "auto" if auto else ("file" if horizon in (None, "", "file") else "cli"),
        "lambda": fm.lam,
        "rho": fm.rho,
        "theorem": "tau_certified is the smallest certified bound (set reading of (7)): "
        "theorem1_corrected, floor(V*(e0) / (lambda_min(Q) d_m^2)) + 2; "
        "ladder, a worst-case descent of V* through sets Theta_1 + rP with exact "
        "witness bounds of V* on them; and, where built (2-D, ladder above 1.5 min_steps), "
        "value_ladder, the same descent through levels shaped like V*'s sublevel sets; "
        "multistep, m + the ladder's descent from V*(e0) - J_m(e0), J_m the least cost of "
        "any m admissible steps (an exact dual bound); "
        "[min_steps, tau_certified] holds every closed-loop arrival step; "
        "tau_paper is the printed V*/d_m^2 + 1",
        "robots": robots,
    }


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}" if abs(v) < 1e6 else f"{v:.3e}"
    return str(v)


def _table(out: dict[str, Any]) -> str:
    cols = [
        ("id", "id"),
        ("role", "role"),
        ("initial_error", "e0"),
        ("min_steps", "min_steps"),
        ("in_feasible_set", "in Θ_N"),
        ("V0", "V0"),
        ("d_m", "d_m"),
        ("tau_paper", "τ paper"),
        ("theorem1_corrected", "τ thm 1"),
        ("ladder", "τ ladder"),
    ]
    if any("value_ladder" in r.get("tau_bounds", {}) for r in out["robots"]):
        cols.append(("value_ladder", "τ value ladder"))
    if any("multistep" in r.get("tau_bounds", {}) for r in out["robots"]):
        cols.append(("multistep", "τ multistep"))
    cols += [
        ("tau_certified", "τ certified"),
        ("tau_observed", "τ observed"),
    ]
    region = any("tau_certified_region" in r for r in out["robots"])
    if region:
        cols.append(("tau_certified_region", f"τ region (R = {out.get('region_radius')})"))
    if "perturb" in out:
        cols.append(("tau_certified_perturbed", "τ relocated"))
    rows = []
    for r in out["robots"]:
        cells = []
        for key, _ in cols:
            if key in ("theorem1_corrected", "ladder", "value_ladder", "multistep"):
                b = r.get("tau_bounds", {}).get(key, {})
                v = b.get("tau") if b.get("certified") else None
            else:
                v = r.get(key)
            if key == "initial_error" and v is not None:
                v = "(" + ", ".join(f"{x:g}" for x in v) + ")"
            elif key == "tau_certified" and v is not None:
                v = f"[{r['min_steps']}, {v}]"
            cells.append(_fmt(v))
        rows.append(cells)
    head = [h for _, h in cols]
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = [
        f"{out['formation']}: horizon N = {out['horizon']} ({out['horizon_from']}), "
        f"cost reading '{out['cost']}', λ = {out['lambda']}, ρ = {out['rho']}",
        "  ".join(h.rjust(w[i]) for i, h in enumerate(head)),
        "  ".join("-" * x for x in w),
    ]
    lines += ["  ".join(c.rjust(w[i]) for i, c in enumerate(r)) for r in rows]
    notes = [f"  robot {r['id']}: {'; '.join(r['reasons'])}" for r in out["robots"] if r["reasons"]]
    notes += [
        f"  robot {r['id']} (region): {'; '.join(r['region']['reasons'])}"
        for r in out["robots"]
        if r.get("region", {}).get("reasons")
    ]
    notes += [
        f"  robot {r['id']} (relocated): {'; '.join(r['perturbed']['reasons'])}"
        for r in out["robots"]
        if r.get("perturbed", {}).get("reasons")
    ]
    if notes:
        lines += ["", "not certified (a robot, or one of its bounds), and why:", *notes]
    lines += ["", out["theorem"]]
    if "perturb" in out:
        lines += [
            "",
            f"τ relocated ({out['perturb']}): the error is in Ω_e from that step on, "
            f"for every relocation the SPEC allows, assuming "
            f"{out['perturb_assumptions']}",
        ]
    return "\n".join(lines)


def _cmd_certify(args: argparse.Namespace) -> int:
    out = certify_formation(
        args.formation,
        args.horizon,
        progress=(lambda s: print(f"certifying {s} ...", file=sys.stderr))
        if not args.json and sys.stderr.isatty()
        else None,
        region=args.region,
        perturb=args.perturb,
    )
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(_table(out))
    return 0


# ------------------------------------------------------------------------------ main


def build_parser() -> argparse.ArgumentParser:
    from segsets import __version__

    p = _Parser(prog="segsets", description="Finite-time MPC segregation with certified bounds.")
    p.add_argument("--version", action="version", version=f"segsets {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    c = sub.add_parser(
        "certify",
        help="certified convergence bounds τ for every robot of a formation",
        description="Certify, for every robot of a formation, an upper bound τ "
        "on the steps its closed loop needs to reach Ω_e (the "
        "corrected Theorem 1), re-checked in exact rational "
        "arithmetic, next to the printed bound and the observed "
        "steps. Robots whose start is outside Θ_N are reported, "
        "not certified.",
    )
    c.add_argument("formation", help="formation TOML file")
    c.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    c.add_argument(
        "--horizon",
        type=_horizon_arg,
        default=None,
        metavar="N|auto",
        help="horizon N (an integer) or 'auto' (smallest N that makes every robot "
        "feasible); default: the file's",
    )
    c.add_argument(
        "--region",
        metavar="R",
        type=number("--region", positive=True),
        default=None,
        help="also certify one τ for every start within ∞-distance R of each "
        "robot's initial error (intersected with Θ_N)",
    )
    c.add_argument(
        "--perturb",
        metavar="SPEC",
        default=None,
        help="also certify one τ valid for every relocation SPEC allows (the "
        "grammar of 'simulate --perturb'; sizes up to the bound, at the "
        "listed steps), as long as Remark 3 holds after each",
    )
    c.set_defaults(func=_cmd_certify)
    _register_more(sub)
    return p


def _register_more(sub: Any) -> None:
    """The campaign, simulate and ams commands, registered by their own modules.

    No import here is optional: a broken module must fail loudly, not drop its command.
    """
    from segsets import cli_campaign  # segsets campaign (imports dask only when run)

    cli_campaign.register(sub)
    from segsets import cli_sim  # segsets simulate (an import error here must fail loudly)

    cli_sim.register(sub)
    from segsets import cli_ams  # segsets ams calibrate, and simulate --ams

    cli_ams.register(sub)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) and usage errors (2), as a status
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args.func(args))
    except SegsetsError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"segsets: error: {msg}", file=sys.stderr)
        return int(getattr(exc, "exit_status", 2))
    except KeyboardInterrupt:
        print("segsets: interrupted; nothing written", file=sys.stderr)
        return 130
    except (OSError, ValueError) as exc:
        print(f"segsets: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
