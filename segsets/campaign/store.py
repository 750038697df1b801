"""The campaign store: one JSON-lines file per spec hash, one writer, durable appends.

See "Store" in :mod:`segsets.campaign` for the format and why it is JSON lines.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from segsets.campaign.axes import CampaignError
from segsets.campaign.cells import _jsonable
from segsets.campaign.spec import STORE_FORMAT, CampaignSpec
from segsets.errors import SegsetsError

__all__ = [
    "VERSIONED",
    "StoreError",
    "check_store_dir",
    "environment_versions",
    "git_commit",
    "read_store_file",
    "store_file",
    "version_changes",
]

#: The libraries whose versions a store's header records; a resume under other versions of
#: any of them is refused unless forced (:func:`version_changes`).
VERSIONED = ("numpy", "scipy", "cvxpy", "clarabel", "dask")


class StoreError(SegsetsError, RuntimeError):
    """A campaign store is corrupt, belongs to another spec, or is being written by another run."""


StoreError.__module__ = "segsets.campaign"


def environment_versions() -> dict[str, str | None]:
    """The installed versions of :data:`VERSIONED` (None for one not installed), read from
    the package metadata without importing the packages."""
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the git checkout segsets is imported from, or None.

    None when segsets is not imported from the top of a git work tree (an installed copy,
    a tarball), when git is missing, or when it fails; never an error. A checkout with
    uncommitted changes gets the suffix ``+dirty``.
    """
    import subprocess

    root = Path(__file__).resolve().parents[2]  # segsets/campaign/store.py -> the checkout

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(root), *args],
                capture_output=True,
                text=True,
                timeout=5,
                check=False,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != root:
        return None
    head = git("rev-parse", "HEAD")
    if head is None:
        return None
    dirty = git("status", "--porcelain", "--untracked-files=no", "--", "segsets")
    return f"{head}+dirty" if dirty else head


def version_changes(header: Mapping[str, Any] | None) -> tuple[list[str], list[str]]:
    """How this process differs from the one that started a store.

    Returns ``(libraries, code)``: one phrase per library of :data:`VERSIONED` whose
    version differs (``"numpy 2.1.0 -> 2.2.1"``), and one per change of segsets itself
    (its version, its git commit, when both sides record one). A header that records no
    versions (stores written before they were recorded) gives no differences.
    """
    if not header:
        return [], []
    libs: list[str] = []
    then = header.get("versions")
    if isinstance(then, Mapping):
        now = environment_versions()
        libs = [f"{k} {then.get(k)} -> {now[k]}" for k in VERSIONED if then.get(k) != now[k]]
    code: list[str] = []
    import segsets

    old_v = header.get("segsets_version")
    if old_v is not None and old_v != segsets.__version__:
        code.append(f"segsets {old_v} -> {segsets.__version__}")
    old_c, new_c = header.get("git_commit"), git_commit()
    if old_c and new_c and old_c != new_c:
        code.append(f"git commit {old_c[:12]} -> {new_c[:12]}")
    return libs, code


def store_file(store: str | Path, spec: CampaignSpec) -> Path:
    """The JSON-lines file of ``spec`` inside the store directory ``store``."""
    return Path(store) / f"campaign-{spec.spec_hash[:16]}.jsonl"


_STATUSES = ("ok", "error", "lost")


@dataclass(frozen=True, eq=False)
class _StoreContents:
    header: dict[str, Any] | None
    final: dict[int, dict[str, Any]]  # the record that counts, per cell
    n_records: int
    duplicates: int
    good_bytes: int  # file length up to the end of the last good line
    torn: bool
    size: int = 0  # the file's length as read

    @property
    def torn_bytes(self) -> int:
        """Bytes after the last good line (a torn last line), 0 if none."""
        return self.size - self.good_bytes if self.torn else 0


def _read_store(path: Path, spec: CampaignSpec) -> _StoreContents:
    """The store of ``spec`` at ``path``: its header must be this spec's, every record one
    of its cells with that cell's parameters."""
    cells = spec.cells()

    def header_ok(rec: Mapping[str, Any]) -> int:
        if rec.get("type") != "header" or rec.get("spec_hash") != spec.spec_hash:
            raise StoreError(
                f"{path}: not the store of this spec (header spec_hash "
                f"{str(rec.get('spec_hash'))[:16]}, spec {spec.spec_hash[:16]})"
            )
        return len(cells)

    def record_ok(line: int, rec: Mapping[str, Any]) -> None:
        c = rec["cell"]
        if rec.get("params") != _jsonable(cells[c].params):
            raise StoreError(
                f"{path}: line {line}: cell {c} has parameters "
                f"{rec.get('params')}, the spec gives {_jsonable(cells[c].params)}"
            )

    return _scan(path, header_ok, record_ok)


def read_store_file(path: str | Path) -> _StoreContents:
    """Read a store file without its spec (for export): the header and the final records.

    The header must be a campaign store's (``format`` :data:`STORE_FORMAT`); each record
    must be a cell record with an index below the header's ``n_cells``. A torn last line
    is skipped (and reported in ``torn``); nothing is written.

    Raises
    ------
    StoreError
        The file is missing, unreadable, not a campaign store, or corrupt.
    """
    p = Path(path)
    if not p.is_file():
        raise StoreError(f"{p}: no campaign store file there")

    def header_ok(rec: Mapping[str, Any]) -> int:
        n = rec.get("n_cells")
        if rec.get("type") != "header" or rec.get("format") != STORE_FORMAT:
            raise StoreError(f"{p}: not a campaign store (no {STORE_FORMAT} header)")
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise StoreError(f"{p}: the header has no cell count (n_cells = {n!r})")
        return n

    contents = _scan(p, header_ok, lambda line, rec: None)
    if contents.header is None:
        raise StoreError(f"{p}: empty store (no header)")
    return contents


def _scan(
    path: Path,
    header_ok: Callable[[Mapping[str, Any]], int],
    record_ok: Callable[[int, Mapping[str, Any]], None],
) -> _StoreContents:
    """Read a store file line by line; ``header_ok`` checks the header and returns the
    number of cells, ``record_ok(line, rec)`` checks a well-formed cell record further."""
    if not path.exists():
        return _StoreContents(None, {}, 0, 0, 0, False)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the store ({exc.strerror or exc})") from None
    lines = data.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    header = None
    final: dict[int, dict[str, Any]] = {}
    n_cells = n = dups = 0
    pos = 0
    torn = bool(tail)
    for i, raw in enumerate(lines):
        try:
            rec = json.loads(raw.decode("utf-8"))
            if not isinstance(rec, dict):
                raise ValueError("not an object")
        except (ValueError, UnicodeDecodeError):
            if i == len(lines) - 1 and not tail:
                torn = True  # a last line cut short by a crash (its newline written)
                break
            raise StoreError(
                f"{path}: line {i + 1} is corrupt (not a JSON object); only a "
                f"torn last line can be recovered"
            ) from None
        pos += len(raw) + 1
        if i == 0:
            n_cells = header_ok(rec)
            header = rec
            continue
        c = rec.get("cell")
        if (
            rec.get("type") != "cell"
            or not isinstance(c, int)
            or not 0 <= c < n_cells
            or rec.get("status") not in _STATUSES
        ):
            raise StoreError(f"{path}: line {i + 1} is not a cell record of this campaign")
        record_ok(i + 1, rec)
        n += 1
        old = final.get(c)
        if old is not None and old["status"] == "ok":
            dups += 1  # an ok cell is never re-run: two runs raced
        if old is None or rec["status"] != "lost" or old["status"] == "lost":
            final[c] = rec  # a later record wins, except a lost one over a finished one
    return _StoreContents(header, final, n, dups, pos, torn, len(data))


class _Writer:
    """The one writer of a store file: exclusive lock, header, durable appends.

    Opened only once the cluster is connected, so a run that cannot start leaves nothing.
    It creates the directory and the file if missing (modes from the umask), takes an
    exclusive ``flock``, re-reads the file under the lock (a torn last line is cut off, a
    foreign file refused) and writes the header of a new file. :meth:`discard` removes
    what this writer created if no cell record was appended.
    """

    def __init__(self, path: Path, spec: CampaignSpec) -> None:
        import fcntl

        self.path = path
        self.appended = 0
        self.created_dirs = _make_dirs(path.parent, "store")
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
            self.created = True
        except FileExistsError:
            fd = os.open(path, os.O_RDWR)
            self.created = False
        self._fh = os.fdopen(fd, "rb+")  # closed by close()
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            raise StoreError(f"{path}: another campaign run is writing this store") from None
        try:
            contents = _read_store(path, spec)  # under the lock: what counts for this run
        except BaseException:
            self.close()
            raise
        self.contents = contents
        #: bytes of a torn last line cut off here (reported by the run, never silent)
        self.torn_bytes = contents.torn_bytes if contents.header is not None else 0
        if contents.header is None:
            self._fh.truncate(0)
        elif contents.torn:
            self._fh.truncate(contents.good_bytes)
        self._fh.seek(0, os.SEEK_END)
        if contents.header is None:
            import segsets

            self._write(
                {
                    "type": "header",
                    "format": STORE_FORMAT,
                    "spec_hash": spec.spec_hash,
                    "name": spec.name,
                    "spec": spec.normalised,
                    "source": spec.source,
                    "formation_source": str(spec.formation_path),
                    "segsets_version": segsets.__version__,
                    "versions": environment_versions(),
                    "git_commit": git_commit(),
                    "n_cells": spec.n_cells,
                    "created": time.time(),
                }
            )
        if self.created:
            _fsync_dir(path.parent)

    def append(self, rec: Mapping[str, Any]) -> None:
        self._write(rec)
        self.appended += 1

    def _write(self, rec: Mapping[str, Any]) -> None:
        line = json.dumps(rec, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
        self._fh.write((line + "\n").encode("utf-8"))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def discard(self) -> bool:
        """Remove the file and directories this writer created, if it appended no record."""
        if self.appended or not self.created or self._fh.closed:
            return False
        with contextlib.suppress(OSError):
            os.unlink(self.path)  # still under the lock: no other run can have used it
        self.close()
        for d in reversed(self.created_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()
        return True

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _make_dirs(d: Path, name: str) -> list[Path]:
    """``mkdir -p d`` (modes from the umask); return the directories it created, outermost first."""
    missing = []
    p = d
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    made: list[Path] = []
    for m in reversed(missing):
        try:
            m.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            for x in reversed(made):
                with contextlib.suppress(OSError):
                    x.rmdir()
            raise CampaignError(
                f"{name}: cannot create directory {str(m)!r} ({exc.strerror or exc})"
            ) from None
        made.append(m)
    return made


def check_store_dir(store: str | Path, *, name: str = "store") -> Path:
    """Check that ``store`` can be a store directory, writing nothing; return it as a Path.

    Refused (:class:`CampaignError` naming ``name``): an empty path; a path that exists and
    is not a directory; a path under a regular file; a directory that cannot be created or
    written (probed by creating and removing a temporary entry in it or its nearest
    existing ancestor, which catches ``/proc``, read-only file systems and missing
    permissions alike, even for root). The check is :func:`segsets._io.check_output_folder`,
    the one every output folder of segsets goes through.

    Examples
    --------
    >>> check_store_dir("")
    Traceback (most recent call last):
    ...
    segsets.campaign.CampaignError: store: expected a path, got an empty string
    """
    from segsets._io import check_output_folder

    return check_output_folder(store, option=name, error=CampaignError)
