"""``segsets campaign SPEC.toml --out STORE``: run or resume a campaign on Dask.

Registered by :func:`segsets.cli._register_more`. A bad spec fails before any task starts
(one line, exit status 2, via the CLI's handling of
:class:`~segsets.errors.SegsetsError`). Unlike the other commands, a campaign writes as it
goes: an interrupted run (Ctrl-C, exit status 130) keeps every finished cell, and the
same command resumes.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``campaign`` sub-command to the CLI's sub-parsers."""
    c = sub.add_parser(
        "campaign", help="certify or simulate one robot over a sweep of parameters, on Dask",
        description="Run the cells of a campaign spec (the Cartesian product of its axes) on a "
                    "Dask cluster, streaming results to STORE; re-running resumes.")
    c.add_argument("spec", help="campaign spec TOML (see segsets.campaign)")
    c.add_argument("--out", required=True, metavar="STORE",
                   help="store directory (created); results go to STORE/campaign-<hash>.jsonl")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="submit to an existing Dask scheduler (tcp://host:port) instead of a "
                        "local cluster")
    c.add_argument("--workers", type=int, default=None, metavar="K",
                   help="worker processes of the local cluster (default: the number of cores)")
    c.add_argument("--max-cells", type=int, default=None, metavar="K",
                   help="run at most K of the remaining cells, then stop")
    c.add_argument("--retry-errors", action="store_true",
                   help="re-run cells recorded with an error (default: they count as finished)")
    c.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    c.add_argument("--no-heatmap", action="store_true", help="do not write heat-map PNGs")
    c.add_argument("--json", action="store_true", help="print the summary as a JSON object")
    c.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from segsets.campaign import CampaignError, load_spec, run_campaign, store_file

    if args.scheduler is not None and args.workers is not None:
        raise CampaignError("--workers: only for the local cluster; drop it with --scheduler")
    spec = load_spec(args.spec)  # fails here, before any cluster, for a bad spec
    try:
        res = run_campaign(spec, args.out, client=args.scheduler, workers=args.workers,
                           progress=not args.no_progress,
                           max_cells=args.max_cells, retry_errors=args.retry_errors,
                           heatmap=not args.no_heatmap)
    except KeyboardInterrupt:
        print(f"segsets: interrupted; finished cells are kept in {store_file(args.out, spec)}; "
              f"run the same command to resume", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps({"name": spec.name, "spec_hash": spec.spec_hash,
                          "store": str(res.store_path), "complete": res.complete,
                          "new_records": res.new_records, "skipped": res.skipped,
                          "elapsed": res.elapsed, "heatmaps": [str(p) for p in res.heatmaps],
                          "summary": asdict(res.summary)}, indent=2))
        return 0
    print(f"{spec.name}: {spec.n_cells} cells of kind '{spec.kind}' (robot {spec.robot}); "
          f"{res.new_records} run now, {res.skipped} already in the store")
    for line in res.summary.lines():
        print(f"  {line}")
    print(f"  store: {res.store_path}")
    for p in res.heatmaps:
        print(f"  heat map: {p}")
    if not res.complete:
        print("  incomplete: run the same command again to resume")
    return 0
