"""The repository's documents cite what is in the repository."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _texts() -> list[Path]:
    keep = []
    for pattern in (
        "segsets/**/*.py",
        "notebooks/*.py",
        "paper_figures/*.py",
        "*.md",
        "docs/*.md",
        "verification/*.py",
        "benchmarks/*.py",
    ):
        keep += ROOT.glob(pattern)
    return keep


def test_paper_notes_are_cited_by_one_path_that_exists():
    """The paper notes (the Sec. IV reconstruction the code implements) live in
    docs/paper_notes.md, and nothing cites the old out-of-repository spellings."""
    assert (ROOT / "docs" / "paper_notes.md").is_file()
    old = re.compile(r"(?<![\w/])(/?paper/README\.md|shared/paper/README\.md)")
    bad = [str(p.relative_to(ROOT)) for p in _texts() if old.search(p.read_text("utf-8"))]
    assert bad == []
    cites = [p for p in _texts() if "docs/paper_notes.md" in p.read_text("utf-8")]
    assert len(cites) >= 3  # README, segsets.mpc, segsets.ams at least
