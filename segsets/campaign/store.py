"""The campaign store: one JSON-lines file per spec hash, one writer, durable appends.

See "Store" in :mod:`segsets.campaign` for the format and why it is JSON lines.
"""

from __future__ import annotations

import contextlib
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

__all__ = ["StoreError", "check_store_dir", "read_store_file", "store_file"]


class StoreError(SegsetsError, RuntimeError):
    """A campaign store is corrupt, belongs to another spec, or is being written by another run."""


StoreError.__module__ = "segsets.campaign"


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
    return _StoreContents(header, final, n, dups, pos, torn)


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
            contents = _read_store(path, spec)
        except BaseException:
            self.close()
            raise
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
