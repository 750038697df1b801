"""Running a campaign on Dask: connect, stream cells through a bounded window, record.

See "Failure semantics" in :mod:`segsets.campaign`.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Generator, Iterator, Mapping
from pathlib import Path
from typing import Any

from segsets._validate import as_int
from segsets.campaign.axes import CampaignError
from segsets.campaign.cells import _KINDS, Cell, _execute, _jsonable
from segsets.campaign.results import CampaignResult, _as_spec, _result, write_heatmaps
from segsets.campaign.spec import MAX_CELLS, CampaignSpec
from segsets.campaign.store import (
    StoreError,
    _read_store,
    _StoreContents,
    _Writer,
    check_store_dir,
    store_file,
    version_changes,
)
from segsets.errors import SegsetsError

__all__ = [
    "CONNECT_TIMEOUT",
    "WINDOW_REFRESH",
    "WORKER_TIMEOUT",
    "ClusterError",
    "StoreVersionWarning",
    "run_campaign",
]

#: Seconds to wait for a scheduler given by address before giving up.
CONNECT_TIMEOUT = 10.0

#: Seconds to wait for a first worker on a cluster that has none (``wait_for_workers``).
WORKER_TIMEOUT = 60.0

#: Seconds between two readings of the cluster's thread count (the submission window).
WINDOW_REFRESH = 2.0


class StoreVersionWarning(UserWarning):
    """A store is resumed by other code or library versions than those that started it."""


StoreVersionWarning.__module__ = "segsets.campaign"


class ClusterError(CampaignError):
    """The cluster cannot be used: a malformed scheduler address, or none reachable there.

    Bad input (exit status 2): nothing has run and nothing is written. ``detail`` is the
    message without the argument's name, for the CLI to name its own option.
    """

    def __init__(self, detail: str, *, name: str = "client") -> None:
        super().__init__(f"{name}: {detail}")
        self.detail = detail


ClusterError.__module__ = "segsets.campaign"


class _ClusterLostError(Exception):
    """Raised inside :func:`_stream` when the cluster went away mid-run."""


@contextlib.contextmanager
def _connect(client: Any, workers: int | None, timeout: float) -> Iterator[Any]:
    """A ``distributed.Client``: the caller's, one to an address, or a new local cluster.

    On Ctrl-C inside the block, distributed's loggers are silenced while the client and
    the cluster are torn down (:class:`_Quiet`), then restored.
    """
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a dependency
        raise CampaignError(
            "campaigns need dask.distributed: pip install 'dask[distributed]'"
        ) from exc
    quiet = _Quiet()
    if client is not None and not isinstance(client, str):
        with quiet:
            yield from quiet.around(client)
        return
    if isinstance(client, str):
        _check_address(client)
        try:
            cl = Client(client, timeout=f"{timeout}s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"cannot connect to the scheduler {client!r} ({exc})") from None
        except (ValueError, TypeError) as exc:
            raise ClusterError(
                f"not a scheduler address: {client!r} ({exc}); expected tcp://HOST:PORT"
            ) from None
        with quiet:
            try:
                yield from quiet.around(cl)
            finally:
                with contextlib.suppress(Exception):
                    cl.close()
        return
    try:
        cluster = _local_cluster(workers)
    except (OSError, TimeoutError, RuntimeError) as exc:
        raise ClusterError(f"cannot start a local cluster ({type(exc).__name__}: {exc})") from None
    with quiet:
        try:
            cl = Client(cluster)
            try:
                yield from quiet.around(cl)
            finally:
                with contextlib.suppress(Exception):
                    cl.close()
        finally:
            with contextlib.suppress(Exception):
                cluster.close()


class _Quiet:
    """A context: if a KeyboardInterrupt passes through it, distributed's loggers are
    silenced from then until the context exits (the teardown inside it included).

    Closing a client and a cluster with tasks in flight makes distributed log warnings and
    tracebacks (cancelled tasks, workers killed); after a Ctrl-C the user asked for none of
    that: the CLI prints one line.
    """

    NAMES = ("distributed", "tornado", "asyncio")

    def __init__(self) -> None:
        self.old: dict[str, int] | None = None

    def __enter__(self) -> _Quiet:
        return self

    def around(self, value: Any) -> Generator[Any, None, None]:
        """Yield ``value``; a KeyboardInterrupt thrown in silences the loggers, then passes."""
        try:
            yield value
        except KeyboardInterrupt:
            self.silence()
            raise

    def silence(self) -> None:
        if self.old is None:
            self.old = {n: logging.getLogger(n).level for n in self.NAMES}
            for n in self.NAMES:
                logging.getLogger(n).setLevel(logging.CRITICAL + 1)

    def __exit__(self, tp: Any, exc: Any, tb: Any) -> None:
        if self.old is not None:
            for n, level in self.old.items():
                logging.getLogger(n).setLevel(level)
            self.old = None


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT while worker processes are started, so that they inherit SIG_IGN.

    A Ctrl-C at a terminal goes to the whole foreground process group: without this, every
    worker process would print its own KeyboardInterrupt traceback. The client alone gets
    it, cancels the tasks in flight and closes the cluster (which ends the workers). Off
    the main thread (where signals cannot be set) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _ensure_workers(client: Any, *, timeout: float, where: str, progress: bool) -> None:
    """Wait (``wait_for_workers``) until the cluster has a worker, at most ``timeout`` s.

    A scheduler given by address, or a client given as is, may have no worker yet (a
    cluster being scaled up) or none at all (a scheduler started alone): tasks submitted
    there would wait forever. Raises :class:`ClusterError` when none joins in time.
    """
    try:
        threads = sum(client.nthreads().values())
    except Exception:  # the run itself will report a broken cluster
        return
    if threads:
        return
    if progress:
        print(
            f"segsets: no worker on the cluster at {where} yet; waiting up to {timeout:g} s",
            file=sys.stderr,
        )
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError) as exc:
        raise ClusterError(
            f"no worker joined the scheduler at {where} within {timeout:g} s "
            f"({type(exc).__name__}); start one with: dask worker {where}"
        ) from None


class _Window:
    """How many tasks to keep in flight: 4 per thread of the cluster, at least 4.

    The thread count is read from the scheduler (``client.nthreads()``) at most every
    ``every`` seconds of ``clock``, so the window grows as workers join and shrinks as
    they leave, without a round trip per task.
    """

    __slots__ = ("_client", "_clock", "_every", "_last", "_size")

    _clock: Callable[[], float]
    _client: Any
    _every: float
    _last: float
    _size: int

    def __init__(
        self,
        client: Any,
        *,
        every: float = WINDOW_REFRESH,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._client, self._every, self._clock = client, every, clock
        self._last, self._size = -math.inf, 4

    def size(self) -> int:
        """The window now (re-reading the thread count if ``every`` seconds have passed)."""
        now = self._clock()
        if now - self._last >= self._every:
            self._last = now
            try:
                threads = sum(self._client.nthreads().values())
            except Exception:  # keep the last size; the stream reports a lost cluster
                return self._size
            self._size = max(4, 4 * int(threads))
        return self._size


def _check_versions(
    path: Path, header: Mapping[str, Any] | None, *, force: bool, warn: bool
) -> list[str]:
    """Refuse (without ``force``) to resume a store under other library versions.

    Other versions of numpy, scipy, cvxpy, clarabel or dask can change a cell's answer (a
    solver's tolerance, an LP's vertex), so a store that mixed them would hold results no
    single run would give: refused with :class:`StoreError` unless ``force``, and then a
    :class:`StoreVersionWarning`. Another segsets version or git commit only warns (the
    code changes with every commit while it is developed). Returns the differences;
    warns only with ``warn`` (the check under the lock; the early one only refuses).
    """
    libs, code = version_changes(header)
    if libs and not force:
        raise StoreError(
            f"{path}: the store was started with other library versions "
            f"({'; '.join(libs)}); resume with --force (force=True) to mix them, or "
            f"write to a new store"
        )
    if warn and (libs or code):
        warnings.warn(
            StoreVersionWarning(
                f"{path}: resuming a store started with other versions: {'; '.join(libs + code)}"
            ),
            stacklevel=3,
        )
    return libs + code


def _check_address(address: str) -> None:
    """Refuse a malformed scheduler address without making a ``Client``.

    (A ``Client`` that fails in its constructor can leave distributed's shared event loop
    unusable for the next one in the same process, so a typo is caught here.)
    """
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, loc = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise ClusterError(
            f"not a scheduler address: {address!r} ({exc}); expected tcp://HOST:PORT"
        ) from None


def _local_cluster(workers: int | None) -> Any:
    """``LocalCluster(n_workers=cores, threads_per_worker=1, processes=True)`` on loopback."""
    import logging

    from distributed import LocalCluster

    n = workers if workers is not None else (os.cpu_count() or 1)
    with _sigint_ignored():  # the worker processes inherit SIG_IGN: Ctrl-C reaches the client
        return LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )


def _lost_record(cell: Cell, exc: BaseException) -> dict[str, Any]:
    return {
        "type": "cell",
        "cell": cell.index,
        "status": "lost",
        "params": _jsonable(cell.params),
        "result": None,
        "error": {
            "type": type(exc).__name__,
            "message": str(exc).splitlines()[0] if str(exc) else "",
        },
        "duration": None,
        "worker": None,
        "host": None,
        "pid": None,
        "finished": time.time(),
    }


def _check_not_locked(path: Path) -> None:
    """Refuse early, before any cluster, when another run holds the store's lock."""
    import fcntl

    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        return
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the store ({exc.strerror or exc})") from None
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise StoreError(f"{path}: another campaign run is writing this store") from None
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def run_campaign(
    spec_or_path: CampaignSpec | str | Path | Mapping[str, Any],
    store: str | Path,
    *,
    client: Any = None,
    workers: int | None = None,
    progress: bool = True,
    max_cells: int | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    retry_errors: bool = False,
    heatmap: bool = True,
    cell_limit: int | None = MAX_CELLS,
    connect_timeout: float | None = None,
    worker_timeout: float | None = None,
    force: bool = False,
) -> CampaignResult:
    """Run (or resume) a campaign on Dask, streaming each finished cell to ``store``.

    Parameters
    ----------
    spec_or_path : CampaignSpec, path or dict
        The spec; a path is read with :func:`load_spec` (the spec is fully validated before
        anything starts).
    store : path
        The store directory (checked first, created when the cluster is up); the spec's
        file is :func:`store_file`.
    client : distributed.Client, str or None, keyword-only
        A client to use as is, a scheduler address (``"tcp://host:8786"``), or None for a
        new local cluster (``workers`` processes, one thread each, on 127.0.0.1), closed at
        the end.
    workers : int, keyword-only
        Workers of the local cluster (default: the number of cores); only with
        ``client=None``.
    progress : bool, keyword-only
        Report progress on stderr (:func:`segsets._progress.progress`: a bar on a terminal,
        plain periodic lines otherwise): cells done, failed, left.
    max_cells : int, keyword-only
        Run at most this many of the remaining cells, then return (``complete=False``).
    on_record : callable, keyword-only
        Called with each record after it is durably written; an exception from it (e.g.
        KeyboardInterrupt) stops the campaign, cancelling the tasks in flight.
    retry_errors : bool, keyword-only
        Re-run cells recorded as ``error`` (by default they count as finished).
    heatmap : bool, keyword-only
        Write heat maps for an e0 grid (:func:`write_heatmaps`) next to the store file.
    cell_limit : int or None, keyword-only
        For a spec given as a path or dict: refuse more cells than this (default
        :data:`MAX_CELLS`; ``None``: no limit). A :class:`CampaignSpec` was checked when made.
    connect_timeout : float, keyword-only
        Seconds to wait for a scheduler given by address (default :data:`CONNECT_TIMEOUT`).
    worker_timeout : float, keyword-only
        On a cluster given by address or client that has no worker yet: seconds to wait
        for one (``wait_for_workers``; default :data:`WORKER_TIMEOUT`), then
        :class:`ClusterError`.
    force : bool, keyword-only
        Resume a store started with other versions of numpy, scipy, cvxpy, clarabel or
        dask (refused by default: their results could differ); a
        :class:`StoreVersionWarning` says which.

    Returns
    -------
    CampaignResult
        Everything in the store for this spec after the run.

    Raises
    ------
    CampaignError
        A bad spec or argument, an unusable store directory (before any task starts), or
        an unreachable scheduler or one without workers (:class:`ClusterError`). Nothing
        is written.
    StoreError
        The store is corrupt, another run is writing it, or (without ``force``) it was
        started with other library versions.
    segsets.errors.RunFailedError
        The run started and then failed (the scheduler was lost, the store could not be
        written). Every record written so far is kept; running again resumes.

    Notes
    -----
    The local cluster starts worker *processes* (spawned), so a script that calls this at
    import time needs the usual ``if __name__ == "__main__":`` guard. Workers of a cluster
    given by address must have the same segsets installed. Cells run in a worker-local
    cache of formations and desired sets, keyed on their inputs (a cache never changes an
    answer). A cell kind defined in a notebook is shipped to the workers by value.

    The store directory and file are created only once the cluster is connected; a run
    that appends no record (it could not connect, it was interrupted at once) removes the
    file and the directories it created.

    The store is read before connecting only to learn whether there is work (and to refuse
    a foreign or corrupt store, or other versions, early); which cells run is decided from
    the store as read *after* its lock is taken, so cells another run finished in between
    are not run again. A torn last line cut off on the way is reported
    (:attr:`CampaignResult.torn_repaired`), never silent.
    """
    from segsets._progress import progress as _progress

    t0 = time.perf_counter()
    spec = _as_spec(spec_or_path, cell_limit=cell_limit)
    if workers is not None:
        as_int("workers", workers, low=1, error=CampaignError)
        if client is not None:
            raise CampaignError(
                "workers: only for the local cluster; the given client or "
                "scheduler has its own workers"
            )
    if max_cells is not None:
        as_int("max_cells", max_cells, low=0, error=CampaignError)
    timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    wait = WORKER_TIMEOUT if worker_timeout is None else worker_timeout
    for name, given, v in (
        ("connect_timeout", connect_timeout, timeout),
        ("worker_timeout", worker_timeout, wait),
    ):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise CampaignError(f"{name}: expected seconds > 0, got {given!r}")
    check_store_dir(store)
    path = store_file(store, spec)
    # a first look, before any cluster: is there work; is the store foreign, corrupt, or
    # of other versions? Which cells run is decided under the lock (below).
    ahead = _read_store(path, spec)
    _check_versions(path, ahead.header, force=force, warn=False)
    _check_not_locked(path)
    plan = _plan(spec, ahead, retry_errors=retry_errors, max_cells=max_cells)
    writer: _Writer | None = None
    rep = None
    failed = True
    changes: list[str] = []
    try:
        if plan.n_todo:
            with _connect(client, workers, float(timeout)) as cl:
                if client is not None:  # a cluster of someone else's: it may have no worker
                    where = client if isinstance(client, str) else "the given client"
                    _ensure_workers(cl, timeout=float(wait), where=where, progress=progress)
                writer = _Writer(path, spec)  # takes the lock, then reads the store
                changes = _check_versions(path, writer.contents.header, force=force, warn=True)
                plan = _plan(spec, writer.contents, retry_errors=retry_errors, max_cells=max_cells)
                counts = dict(plan.counts)
                rep = _progress(total=spec.n_cells, desc=spec.name, unit="cell", enabled=progress)
                rep.set(len(plan.finished), failed=counts["error"], left=plan.n_left)
                with contextlib.closing(_stream(cl, spec, plan.todo)) as records:
                    while True:
                        try:
                            rec = next(records)
                        except StopIteration:
                            break
                        except SegsetsError:
                            raise
                        except Exception as exc:  # the cluster broke: the input was fine
                            raise _run_failed(
                                spec, path, writer.appended, exc, "lost the cluster"
                            ) from exc
                        try:
                            writer.append(rec)
                        except OSError as exc:
                            raise _run_failed(
                                spec, path, writer.appended, exc, "cannot write the store"
                            ) from exc
                        if rec["status"] in counts:
                            counts[rec["status"]] += 1
                        rep.set(
                            counts["ok"] + counts["error"],
                            failed=counts["error"],
                            left=spec.n_cells - counts["ok"] - counts["error"],
                        )
                        if on_record is not None:
                            on_record(rec)
        failed = False
    finally:
        if rep is not None:
            rep.close()
        if writer is not None:
            if failed:
                writer.discard()
            writer.close()
    res = _result(
        spec,
        path,
        _read_store(path, spec),
        new_records=writer.appended if writer else 0,
        skipped=len(plan.finished),
        elapsed=time.perf_counter() - t0,
        torn_repaired=writer.torn_bytes if writer else 0,
        version_changes=tuple(changes),
    )
    if heatmap and spec.e0_grid is not None and spec.heatmap is not None and res.records:
        from dataclasses import replace

        res = replace(res, heatmaps=write_heatmaps(res))
    return res


class _Plan:
    """What a run will do, from a reading of the store."""

    __slots__ = ("counts", "finished", "n_left", "n_todo", "todo")

    counts: dict[str, int]
    finished: set[int]
    n_left: int
    n_todo: int
    todo: Iterator[Cell]

    def __init__(
        self,
        finished: set[int],
        n_left: int,
        n_todo: int,
        todo: Iterator[Cell],
        counts: dict[str, int],
    ) -> None:
        self.finished, self.n_left, self.n_todo = finished, n_left, n_todo
        self.todo, self.counts = todo, counts


def _plan(
    spec: CampaignSpec, contents: _StoreContents, *, retry_errors: bool, max_cells: int | None
) -> _Plan:
    finished = {
        c
        for c, r in contents.final.items()
        if r["status"] == "ok" or (r["status"] == "error" and not retry_errors)
    }
    n_left = spec.n_cells - len(finished)
    n_todo = n_left if max_cells is None else min(n_left, max_cells)
    todo = itertools.islice((c for c in spec.cells() if c.index not in finished), n_todo)
    counts = {
        "ok": sum(r["status"] == "ok" for r in contents.final.values()),
        "error": sum(r["status"] == "error" and c in finished for c, r in contents.final.items()),
    }
    return _Plan(finished, n_left, n_todo, todo, counts)


def _run_failed(
    spec: CampaignSpec, path: Path, appended: int, exc: BaseException, what: str
) -> Exception:
    """The :class:`~segsets.errors.RunFailedError` of a run that broke after it started."""
    from segsets.errors import RunFailedError

    cause = exc.__cause__ if isinstance(exc, _ClusterLostError) and exc.__cause__ else exc
    msg = str(cause).splitlines()[0] if str(cause) else ""
    kept = (
        f"the {appended} cell(s) finished by this run are kept in {path}"
        if appended
        else f"no cell finished in this run; the store {path} is as it was"
    )
    return RunFailedError(
        f"campaign {spec.name!r} failed after it started: {what} "
        f"({type(cause).__name__}: {msg}); {kept}; run it again to resume"
    )


def _stream(
    client: Any,
    spec: CampaignSpec,
    todo: Iterator[Cell],
    *,
    window: _Window | None = None,
    as_completed: Callable[[list[Any]], Any] | None = None,
) -> Generator[dict[str, Any], None, None]:
    """Submit ``todo`` with a bounded window and yield each record as its task finishes.

    A task that ends in error (its worker died beyond ``allowed-failures``) gives a
    ``lost`` record; a task *cancelled* (the client lost its scheduler) stops the stream
    with :class:`_ClusterLostError`: its cell is not lost, the cluster is.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks go.
    spec : CampaignSpec
        The campaign.
    todo : iterator of Cell
        The cells to run, in order.
    window : _Window, keyword-only
        Tasks kept in flight (default: 4 per thread of the cluster, followed as workers
        come and go); after each finished task the flight is topped up to its size.
    as_completed : callable, keyword-only
        ``distributed.as_completed`` by default (tests inject their own).
    """
    if as_completed is None:
        from distributed import as_completed as ac_default

        as_completed = ac_default

    run, ctx = _KINDS[spec.kind].run, spec.context
    win = _Window(client) if window is None else window
    pending = iter(todo)
    cell_of: dict[Any, Cell] = {}
    # keys unique to this run: a key cancelled by an interrupted run may still be known to
    # the scheduler, and a resubmitted future with that key would inherit the cancellation
    run_id = os.urandom(4).hex()

    def submit() -> Any:
        c = next(pending, None)
        if c is None:
            return None
        f = client.submit(
            _execute,
            run,
            ctx,
            c.index,
            dict(c.params),
            retries=2,
            pure=True,
            key=f"segsets-cell-{spec.spec_hash[:12]}-{c.index}-{run_id}",
        )
        cell_of[f] = c
        return f

    first = [f for f in (submit() for _ in range(win.size())) if f is not None]
    ac = as_completed(first)
    try:
        for fut in ac:
            c = cell_of.pop(fut)
            if fut.status == "finished":
                rec = fut.result()
            elif fut.status == "cancelled":
                try:
                    fut.result()
                    raise _ClusterLostError(f"the task of cell {c.index} was cancelled")
                except _ClusterLostError:
                    raise
                except BaseException as exc:
                    raise _ClusterLostError(str(exc)) from exc
            else:  # the task could not finish (worker deaths beyond allowed-failures, ...)
                why: BaseException
                try:
                    why = fut.exception()
                except BaseException as e:
                    why = e
                rec = _lost_record(c, why)
            fut.release()
            while len(cell_of) < win.size():  # top up to the window (it follows the cluster)
                nxt = submit()
                if nxt is None:
                    break
                ac.add(nxt)
            yield rec
    finally:
        if cell_of:
            with contextlib.suppress(Exception):
                client.cancel(list(cell_of))
