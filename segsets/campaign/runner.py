"""Running a campaign on Dask: connect, stream cells through a bounded window, record.

See "Failure semantics" in :mod:`segsets.campaign`.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import time
from collections.abc import Callable, Generator, Iterator, Mapping
from pathlib import Path
from typing import Any

from segsets._validate import as_int
from segsets.campaign.axes import CampaignError
from segsets.campaign.cells import _KINDS, Cell, _execute, _jsonable
from segsets.campaign.results import CampaignResult, _as_spec, _result, write_heatmaps
from segsets.campaign.spec import MAX_CELLS, CampaignSpec
from segsets.campaign.store import StoreError, _read_store, _Writer, check_store_dir, store_file
from segsets.errors import SegsetsError

__all__ = ["CONNECT_TIMEOUT", "ClusterError", "run_campaign"]

#: Seconds to wait for a scheduler given by address before giving up.
CONNECT_TIMEOUT = 10.0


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
    """A ``distributed.Client``: the caller's, one to an address, or a new local cluster."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - a dependency
        raise CampaignError(
            "campaigns need dask.distributed: pip install 'dask[distributed]'"
        ) from exc
    if client is not None and not isinstance(client, str):
        yield client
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
        try:
            yield cl
        finally:
            with contextlib.suppress(Exception):
                cl.close()
        return
    try:
        cluster = _local_cluster(workers)
    except (OSError, TimeoutError, RuntimeError) as exc:
        raise ClusterError(f"cannot start a local cluster ({type(exc).__name__}: {exc})") from None
    try:
        cl = Client(cluster)
        try:
            yield cl
        finally:
            with contextlib.suppress(Exception):
                cl.close()
    finally:
        with contextlib.suppress(Exception):
            cluster.close()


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

    Returns
    -------
    CampaignResult
        Everything in the store for this spec after the run.

    Raises
    ------
    CampaignError
        A bad spec or argument, an unusable store directory (before any task starts), or
        an unreachable scheduler (:class:`ClusterError`). Nothing is written.
    StoreError
        The store is corrupt, or another run is writing it.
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
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, (int, float))
        or not math.isfinite(timeout)
        or timeout <= 0
    ):
        raise CampaignError(f"connect_timeout: expected seconds > 0, got {connect_timeout!r}")
    check_store_dir(store)
    path = store_file(store, spec)
    contents = _read_store(path, spec)
    _check_not_locked(path)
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
    writer: _Writer | None = None
    rep = None
    failed = True
    try:
        if n_todo:
            with _connect(client, workers, float(timeout)) as cl:
                writer = _Writer(path, spec)
                rep = _progress(total=spec.n_cells, desc=spec.name, unit="cell", enabled=progress)
                rep.set(len(finished), failed=counts["error"], left=n_left)
                with contextlib.closing(_stream(cl, spec, todo)) as records:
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
        skipped=len(finished),
        elapsed=time.perf_counter() - t0,
    )
    if heatmap and spec.e0_grid is not None and spec.heatmap is not None and res.records:
        from dataclasses import replace

        res = replace(res, heatmaps=write_heatmaps(res))
    return res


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
    client: Any, spec: CampaignSpec, todo: Iterator[Cell]
) -> Generator[dict[str, Any], None, None]:
    """Submit ``todo`` with a bounded window and yield each record as its task finishes.

    A task that ends in error (its worker died beyond ``allowed-failures``) gives a
    ``lost`` record; a task *cancelled* (the client lost its scheduler) stops the stream
    with :class:`_ClusterLostError`: its cell is not lost, the cluster is.
    """
    from distributed import as_completed

    run, ctx = _KINDS[spec.kind].run, spec.context
    threads = sum(client.nthreads().values()) or 2
    window = max(4, 4 * threads)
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

    first = [f for f in (submit() for _ in range(window)) if f is not None]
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
            nxt = submit()
            if nxt is not None:
                ac.add(nxt)
            yield rec
    finally:
        if cell_of:
            with contextlib.suppress(Exception):
                client.cancel(list(cell_of))
