"""``segsets campaign SPEC.toml --out STORE``: run or resume a campaign on Dask.

Registered by :func:`segsets.cli._register_more`. Bad input fails before any task starts
and before anything is written (one line, exit status 2, via the CLI's handling of
:class:`~segsets.errors.SegsetsError`), in this order: the options (``--out`` must be a
directory that can be created and written), the spec (including its number of cells
against ``--cell-limit``), then the cluster (``--scheduler`` must be reachable). Unlike
the other commands, a campaign writes as it goes: an interrupted run (Ctrl-C, exit status
130) keeps every finished cell, and a run that fails after it started (a lost scheduler:
:class:`~segsets.errors.RunFailedError`, exit status 1) says so and names the command that
resumes it — the same command.

``segsets campaign export STORE --format parquet|netcdf --out FILE`` writes a store's
results for analysis (:mod:`segsets.campaign.export`: a tidy Parquet table, or an xarray
Dataset with one dimension per axis in netCDF). ``export`` is a word, not a spec: a spec
file named ``export`` is given as ``./export``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import warnings
from typing import Any

from segsets._argtypes import nonneg_int, number, positive_int
from segsets._io import one_line_warning

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``campaign`` sub-command to the CLI's sub-parsers."""
    from segsets.campaign import MAX_CELLS

    c = sub.add_parser(
        "campaign",
        help="certify or simulate one robot over a sweep of parameters, on Dask",
        description="Run the cells of a campaign spec (the Cartesian product of its axes) on a "
        "Dask cluster, streaming results to STORE; re-running resumes.",
    )
    c.add_argument(
        "spec",
        help="campaign spec TOML (see segsets.campaign); or the word 'export' "
        "(then STORE --format F --out FILE)",
    )
    c.add_argument(
        "store",
        nargs="?",
        default=None,
        metavar="STORE",
        help="with 'export': the store folder (of one campaign) or store file to export",
    )
    c.add_argument(
        "--out",
        required=True,
        metavar="STORE|FILE",
        help="store directory (created); results go to STORE/campaign-<hash>.jsonl. With "
        "'export': the file to write",
    )
    c.add_argument(
        "--format",
        default=None,
        choices=("parquet", "netcdf"),
        help="with 'export': a tidy Parquet table (pyarrow) or an xarray Dataset in netCDF-3 "
        "(one dimension per axis); needs segsets[analysis]",
    )
    c.add_argument(
        "--force",
        action="store_true",
        help="resume a store started with other versions of numpy, scipy, cvxpy, clarabel "
        "or dask (refused by default: results could differ); with 'export': replace an "
        "existing --out file",
    )
    c.add_argument(
        "--worker-timeout",
        type=number("--worker-timeout", positive=True),
        default=None,
        metavar="S",
        help="with --scheduler: seconds to wait for a first worker when the cluster has none "
        "(default 60)",
    )
    c.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="submit to an existing Dask scheduler (tcp://host:port) instead of a local cluster",
    )
    c.add_argument(
        "--workers",
        type=positive_int("--workers"),
        default=None,
        metavar="K",
        help="worker processes of the local cluster (default: the number of cores)",
    )
    c.add_argument(
        "--max-cells",
        type=nonneg_int("--max-cells"),
        default=None,
        metavar="K",
        help="run at most K of the remaining cells, then stop",
    )
    c.add_argument(
        "--cell-limit",
        type=positive_int("--cell-limit"),
        default=MAX_CELLS,
        metavar="N",
        help=f"refuse a spec of more than N cells (default {MAX_CELLS:,}: about an "
        f"hour of certify cells on 2 cores, a 50 MB store and 0.4 GB of "
        f"results in memory; see segsets.campaign)",
    )
    c.add_argument(
        "--retry-errors",
        action="store_true",
        help="re-run cells recorded with an error (default: they count as finished)",
    )
    c.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress report on stderr (a bar on a terminal, else plain lines)",
    )
    c.add_argument("--no-heatmap", action="store_true", help="do not write heat-map PNGs")
    c.add_argument("--json", action="store_true", help="print the summary as a JSON object")
    c.set_defaults(func=_cmd_campaign)


def _resume_command(args: argparse.Namespace) -> str:
    """The command line that resumes this run (the same options)."""
    words = ["segsets", "campaign", args.spec, "--out", args.out]
    if args.scheduler is not None:
        words += ["--scheduler", args.scheduler]
    if args.workers is not None:
        words += ["--workers", str(args.workers)]
    if args.max_cells is not None:
        words += ["--max-cells", str(args.max_cells)]
    if args.worker_timeout is not None:
        words += ["--worker-timeout", f"{args.worker_timeout:g}"]
    if args.cell_limit != _default_limit():
        words += ["--cell-limit", str(args.cell_limit)]
    words += [
        f"--{k.replace('_', '-')}"
        for k in ("retry_errors", "no_progress", "no_heatmap", "json", "force")
        if getattr(args, k)
    ]
    return " ".join(shlex.quote(w) for w in words)


def _default_limit() -> int:
    from segsets.campaign import MAX_CELLS

    return MAX_CELLS


_RUN_ONLY = {
    "scheduler": None,
    "worker_timeout": None,
    "workers": None,
    "max_cells": None,
    "retry_errors": False,
    "no_progress": False,
    "no_heatmap": False,
}


def _cmd_export(args: argparse.Namespace) -> int:
    """``segsets campaign export STORE --format F --out FILE``."""
    from segsets.campaign import CampaignError
    from segsets.campaign.export import export_store, find_store_file
    from segsets.campaign.store import read_store_file

    if args.store is None:
        raise CampaignError("export: expected STORE (a store folder or file) after 'export'")
    if args.format is None:
        raise CampaignError("--format: expected parquet or netcdf with 'export'")
    for k, default in {**_RUN_ONLY, "cell_limit": _default_limit()}.items():
        if getattr(args, k) != default:
            raise CampaignError(f"--{k.replace('_', '-')}: not an option of 'export'")
    out = export_store(args.store, format=args.format, out=args.out, force=args.force)
    path = find_store_file(args.store)
    contents = read_store_file(path)
    n_cells = (contents.header or {}).get("n_cells")
    facts = {
        "store": str(path),
        "format": args.format,
        "out": str(out),
        "finished": len(contents.final),
        "n_cells": n_cells,
        "torn_last_line": contents.torn,
    }
    if args.json:
        print(json.dumps(facts, indent=2))
        return 0
    print(f"{path}: {len(contents.final)} of {n_cells} cells exported as {args.format} to {out}")
    if contents.torn:
        print("  a torn last line (a crash mid-write) was skipped; resuming the run repairs it")
    return 0


def _cmd_campaign(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from segsets.campaign import (
        CampaignError,
        ClusterError,
        StoreVersionWarning,
        check_store_dir,
        load_spec,
        run_campaign,
        store_file,
    )
    from segsets.errors import RunFailedError

    if args.spec == "export":
        return _cmd_export(args)
    for k in ("store", "format"):
        if getattr(args, k) is not None:
            what = f"--{k}" if k == "format" else f"unexpected argument {args.store!r}"
            raise CampaignError(f"{what}: only with 'segsets campaign export'")
    if args.worker_timeout is not None and args.scheduler is None:
        raise CampaignError(
            "--worker-timeout: only with --scheduler (a local cluster has its workers)"
        )
    if args.scheduler is not None and args.workers is not None:
        raise CampaignError("--workers: only for the local cluster; drop it with --scheduler")
    if args.scheduler is not None and not args.scheduler.strip():
        raise CampaignError(
            f"--scheduler: expected an address tcp://HOST:PORT, got {args.scheduler!r}"
        )
    check_store_dir(args.out, name="--out")  # before the spec, the cluster, any write
    spec = load_spec(args.spec, cell_limit=args.cell_limit)  # before any cluster
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", StoreVersionWarning)
            warnings.showwarning = one_line_warning
            res = run_campaign(
                spec,
                args.out,
                client=args.scheduler,
                workers=args.workers,
                progress=not args.no_progress,
                max_cells=args.max_cells,
                retry_errors=args.retry_errors,
                heatmap=not args.no_heatmap,
                worker_timeout=args.worker_timeout,
                force=args.force,
            )
    except ClusterError as exc:
        name = "--scheduler" if args.scheduler is not None else "local cluster"
        raise CampaignError(f"{name}: {exc.detail}") from None
    except RunFailedError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RunFailedError(
            f"{first.removesuffix('; run it again to resume')}; to resume, "
            f"run the same command: {_resume_command(args)}"
        ) from exc
    except KeyboardInterrupt:
        print(
            f"segsets: interrupted; finished cells are kept in {store_file(args.out, spec)}; "
            f"run the same command to resume",
            file=sys.stderr,
        )
        return 130
    if args.json:
        print(
            json.dumps(
                {
                    "name": spec.name,
                    "spec_hash": spec.spec_hash,
                    "store": str(res.store_path),
                    "complete": res.complete,
                    "new_records": res.new_records,
                    "skipped": res.skipped,
                    "elapsed": res.elapsed,
                    "heatmaps": [str(p) for p in res.heatmaps],
                    "torn_repaired_bytes": res.torn_repaired,
                    "version_changes": list(res.version_changes),
                    "summary": asdict(res.summary),
                },
                indent=2,
            )
        )
        return 0
    print(
        f"{spec.name}: {spec.n_cells} cells of kind '{spec.kind}' (robot {spec.robot}); "
        f"{res.new_records} run now, {res.skipped} already in the store"
    )
    for line in res.summary.lines():
        print(f"  {line}")
    print(f"  store: {res.store_path}")
    if res.torn_repaired:
        print(
            f"  repaired: a torn last line ({res.torn_repaired} bytes, from a crash mid-write) "
            f"was cut off; its cell was run again"
        )
    if res.version_changes:
        print(f"  resumed under other versions: {'; '.join(res.version_changes)}")
    for p in res.heatmaps:
        print(f"  heat map: {p}")
    if spec.e0_grid is not None and spec.n_slices > len(res.heatmaps) and res.heatmaps:
        print(f"  heat maps drawn for the first {len(res.heatmaps)} of {spec.n_slices} slices")
    if not res.complete:
        print("  incomplete: run the same command again to resume")
    return 0
