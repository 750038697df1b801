"""``python -m paper_figures [--fast] [--out DIR] [--only NAME ...]``: regenerate everything.

stdout: one line per script with the files it wrote. stderr: which script starts, and the
progress inside the long ones (plain lines when stderr is not a terminal).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from paper_figures import REGISTRY, ROOT, fast_mode, progress_enabled, reporter, set_progress


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m paper_figures", description="Regenerate the paper's tables and figures."
    )
    ap.add_argument(
        "--fast", action="store_true", help="short runs for CI (also: environment SEGSETS_FAST=1)"
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=ROOT / "paper_figures" / "out",
        help="output directory (default: paper_figures/out)",
    )
    ap.add_argument(
        "--only",
        action="append",
        choices=sorted(REGISTRY),
        default=None,
        help="run only this script (repeatable)",
    )
    a = ap.parse_args(argv)
    fast = fast_mode(a.fast)
    a.out.mkdir(parents=True, exist_ok=True)
    names = a.only or list(REGISTRY)
    was = progress_enabled()
    set_progress(True)
    try:
        with reporter(total=len(names), desc="paper_figures", unit="script") as bar:
            for name in names:
                t0 = time.perf_counter()
                bar.write(f"paper_figures: {name} ...")
                mod = importlib.import_module(REGISTRY[name])
                files = mod.main(a.out, fast=fast)
                bar.update(1, last=name)
                print(
                    f"{name}: {', '.join(str(f) for f in files)} "
                    f"({time.perf_counter() - t0:.1f} s{', fast' if fast else ''})",
                    flush=True,
                )
    finally:
        set_progress(was)
    return 0


if __name__ == "__main__":
    sys.exit(main())
