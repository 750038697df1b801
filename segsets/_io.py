"""Writing output files: atomically, with the user's umask, and checked before any work.

Every file segsets writes goes through :func:`atomic_write` (a unique temporary file next to
the target, fsync'd, then :func:`os.replace`), so an error or an interrupt never leaves a
half-written file. :func:`tempfile.mkstemp` and :func:`tempfile.mkdtemp` create 0600 files and
0700 folders whatever the umask; here they are given the modes an ordinary ``open`` or
``mkdir`` would have (0666 and 0777 less the umask).

An output path is checked before the work that fills it (:func:`check_output_file`,
:func:`reserve_output_dir`): a path under a regular file, an empty path, a folder where a
file is wanted, or a place where nothing can be created fails at once with one line naming
the option, instead of after minutes of computation. The check creates and removes a real
temporary entry, because permission bits alone cannot tell (root may "write" in ``/proc``).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from segsets.errors import ParameterError

__all__ = [
    "atomic_write",
    "check_output_file",
    "check_output_folder",
    "install_dir",
    "reserve_output_dir",
    "umask",
]


def one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """Print a warning as one line, ``segsets: warning: ...`` (no source line); the CLI's
    ``warnings.showwarning``."""
    print(f"segsets: warning: {message}", file=sys.stderr if file is None else file)


def umask() -> int:
    """The process's current umask (read without changing it for longer than one call)."""
    m = os.umask(0o022)
    os.umask(m)
    return m


def _file_mode() -> int:
    return 0o666 & ~umask()


def _dir_mode() -> int:
    return 0o777 & ~umask()


def atomic_write(path: str | os.PathLike[str], writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``writer(binary_file)`` on a temporary file next to ``path``, then rename it.

    The file gets mode ``0666 & ~umask``. On any exception (or ``KeyboardInterrupt``) the
    temporary file is removed and ``path`` is untouched.
    """
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def _non_empty(
    option: str, out: str | os.PathLike[str], error: type[Exception] = ParameterError
) -> Path:
    if not str(out).strip():
        raise error(f"{option}: expected a path, got an empty string")
    return Path(out)


def _existing_ancestor(option: str, p: Path, error: type[Exception] = ParameterError) -> Path:
    q = p.absolute().parent
    while not q.exists():
        q = q.parent
    if not q.is_dir():
        raise error(f"{option}: {p} cannot be created: {q} is a file, not a folder")
    return q


def _probe(option: str, folder: Path, p: Path, error: type[Exception] = ParameterError) -> None:
    """Create and remove a temporary entry in ``folder``: can ``p`` be made there?"""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".segsets-probe-")
    except OSError as exc:
        raise error(f"{option}: cannot write {p} under {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)


def check_output_folder(
    out: str | os.PathLike[str], *, option: str = "--out", error: type[Exception] = ParameterError
) -> Path:
    """Check, before any work and writing nothing, that the folder ``out`` can be used.

    It may exist (as a folder) or not; its nearest existing ancestor must be a folder in
    which an entry can really be created. Raises ``error`` with one line naming ``option``.
    """
    p = _non_empty(option, out, error)
    if p.exists() and not p.is_dir():
        raise error(f"{option}: {p} exists and is not a folder")
    folder = p if p.is_dir() else _existing_ancestor(option, p, error)
    _probe(option, folder, p, error)
    return p


def check_output_file(out: str | os.PathLike[str], *, force: bool, option: str = "--out") -> Path:
    """Check, before any work, that the file ``out`` can be written (replaced with ``force``).

    Raises
    ------
    ParameterError
        One line naming ``option``: empty path, a folder, an existing file without
        ``force``, a parent that is a file or missing, or a place where nothing can be
        created.
    """
    p = _non_empty(option, out)
    if p.is_dir():
        raise ParameterError(f"{option}: {p} is a folder; expected a file name")
    if p.exists() and not force:
        raise ParameterError(f"{option}: {p} exists (use --force to replace it)")
    parent = p.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise ParameterError(f"{option}: {p} cannot be created: {parent} is a file, not a folder")
    if not parent.is_dir():
        raise ParameterError(f"{option}: the folder {parent} does not exist")
    _probe(option, parent, p)
    return p


def reserve_output_dir(out: str | os.PathLike[str], *, force: bool, option: str = "--out") -> Path:
    """Check the output folder ``out`` and create the temporary folder that will become it.

    ``out`` must not exist, or be an empty folder, unless ``force`` (then it is replaced at
    :func:`install_dir`). Returns a new empty folder (mode ``0777 & ~umask``) next to ``out``
    on the same file system; fill it, then call :func:`install_dir`, or remove it on failure.

    Raises
    ------
    ParameterError
        One line naming ``option`` (see :func:`check_output_file`).
    """
    p = _non_empty(option, out)
    if p.exists():
        if not p.is_dir():
            raise ParameterError(f"{option}: {p} exists and is not a folder")
        if any(p.iterdir()) and not force:
            raise ParameterError(
                f"{option}: {p} exists and is not empty (use --force to replace it)"
            )
    anc = _existing_ancestor(option, p)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{p.absolute().name}.tmp-", dir=anc))
    except OSError as exc:
        raise ParameterError(
            f"{option}: cannot create {p} under {anc} ({exc.strerror or exc})"
        ) from None
    os.chmod(tmp, _dir_mode())
    return tmp


def install_dir(tmp: Path, out: str | os.PathLike[str]) -> Path:
    """Move the finished folder ``tmp`` to ``out``, replacing an old ``out`` last."""
    out = Path(out)
    if not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    old = None
    if out.exists():
        old = out.with_name(f".{out.absolute().name}.old-{os.getpid()}")
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return out
