"""One progress convention for every long command: a tqdm bar on a terminal, plain lines otherwise.

A bar redrawn with carriage returns is unreadable in a log file or a CI transcript, and
printing nothing for minutes looks like a hang. So :func:`progress` returns a reporter that

* draws a tqdm bar when ``file`` is a terminal;
* otherwise writes one plain line (``desc: 12/400 steps, converged 3/5 [8 s]``) at most
  every ``interval`` seconds, plus a last line when it is closed (unless it would repeat
  the line before, or the ``with`` block raised: the error is then the last word);
* does nothing at all when ``enabled`` is false.

All three have the same small interface: ``update(n=1, **fields)``, ``set(done, **fields)``,
``write(line)`` and ``close()``; the reporter is also a context manager.

Examples
--------
>>> import io
>>> buf = io.StringIO()
>>> with progress(total=3, desc="demo", unit="step", file=buf, interval=0.0) as p:
...     p.update(2, converged=1)
>>> print(buf.getvalue().strip().splitlines()[-1].split(" [")[0])
demo: 2/3 steps, converged 1
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import IO, Any

__all__ = ["Progress", "progress"]

#: seconds between two plain lines when stderr is not a terminal
PLAIN_INTERVAL = 10.0


class Progress:
    """A reporter; see the module docstring. Build it with :func:`progress`."""

    def __init__(
        self,
        *,
        total: int | None,
        desc: str,
        unit: str,
        file: IO[str],
        mode: str,
        interval: float,
        clock: Callable[[], float],
    ) -> None:
        self.total = total
        self.desc = desc
        self.unit = unit
        self.file = file
        self.mode = mode  # "bar", "lines" or "off"
        self.interval = float(interval)
        self._clock = clock
        self._t0 = clock()
        self._last = -float("inf")
        self._last_text: str | None = None
        self.done = 0
        self.fields: dict[str, Any] = {}
        self._bar: Any = None
        self._closed = False
        if mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(
                total=total, desc=desc, unit=unit, file=file, leave=False, dynamic_ncols=True
            )

    # -- reporting
    def update(self, n: int = 1, **fields: Any) -> None:
        """Count ``n`` more units done; ``fields`` are shown beside the count."""
        self.set(self.done + int(n), **fields)

    def set(self, done: int, **fields: Any) -> None:
        """Set the count of units done to ``done``."""
        step = int(done) - self.done
        self.done = int(done)
        self.fields.update(fields)
        if self.mode == "bar":
            if fields:
                self._bar.set_postfix(self.fields, refresh=False)
            self._bar.update(step)
        elif self.mode == "lines":
            now = self._clock()
            if now - self._last >= self.interval:
                self._line(now)

    def write(self, line: str) -> None:
        """A message that does not break the bar (printed in every mode but ``off``)."""
        if self.mode == "bar":
            self._bar.write(line, file=self.file)
        elif self.mode == "lines":
            print(line, file=self.file, flush=True)

    def close(self, *, final: bool = True) -> None:
        """End the report: the bar is removed, and plain mode prints its final count.

        ``final=False`` (what the context manager does when the block raised) skips the
        final line, so that an error stays the only line a failed command prints.
        """
        if self._closed:
            return
        self._closed = True
        if self.mode == "bar":
            self._bar.close()
        elif self.mode == "lines" and final and self.text() != self._last_text:
            self._line(self._clock())

    def text(self) -> str:
        """The plain line for the current state (without the elapsed time)."""
        count = f"{self.done}/{self.total}" if self.total is not None else f"{self.done}"
        extra = "".join(f", {k} {v}" for k, v in self.fields.items())
        return f"{self.desc}: {count} {self.unit}s{extra}"

    def _line(self, now: float) -> None:
        self._last = now
        self._last_text = self.text()
        print(f"{self.text()} [{now - self._t0:.0f} s]", file=self.file, flush=True)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.close(final=exc_type is None)


def progress(
    *,
    total: int | None,
    desc: str,
    unit: str = "item",
    enabled: bool = True,
    file: IO[str] | None = None,
    interval: float = PLAIN_INTERVAL,
    clock: Callable[[], float] = time.monotonic,
    tty: bool | None = None,
) -> Progress:
    """A progress reporter following the project's convention (see the module docstring).

    Parameters
    ----------
    total : int or None
        Units expected in all, or ``None`` when not known (a run that stops on convergence).
    desc, unit : str
        What is counted: ``desc`` heads each line, ``unit`` is pluralised with an ``s``.
    enabled : bool
        False gives a reporter that prints nothing.
    file : text stream, optional
        Where to report; standard error by default.
    interval : float
        Seconds between two plain lines (plain mode only).
    clock : callable
        The time source of plain mode (injected by tests).
    tty : bool, optional
        Force bar (True) or plain (False) mode; by default ``file.isatty()`` decides.
    """
    f = sys.stderr if file is None else file
    if not enabled:
        mode = "off"
    else:
        is_tty = bool(getattr(f, "isatty", lambda: False)()) if tty is None else bool(tty)
        mode = "bar" if is_tty else "lines"
    return Progress(
        total=total, desc=desc, unit=unit, file=f, mode=mode, interval=interval, clock=clock
    )
