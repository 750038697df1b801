"""The progress convention: a tqdm bar on a terminal, plain periodic lines, or nothing."""

from __future__ import annotations

import io

from segsets._progress import progress


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_plain_lines_are_periodic_and_final() -> None:
    """Off a terminal, one line per interval and one at close, with the count and fields."""
    buf, clock = io.StringIO(), _Clock()
    p = progress(total=10, desc="run", unit="step", file=buf, interval=5.0, clock=clock)
    for k in range(10):
        clock.t = float(k)
        p.update(1, converged=k // 3)
    p.close()
    lines = buf.getvalue().splitlines()
    # updates at t = 0 and t = 5 print (interval 5 s), then the closing line
    assert [ln.split(" [")[0] for ln in lines] == [
        "run: 1/10 steps, converged 0",
        "run: 6/10 steps, converged 1",
        "run: 10/10 steps, converged 3",
    ]
    assert "\r" not in buf.getvalue()


def test_disabled_prints_nothing() -> None:
    """enabled=False writes nothing, whatever is reported."""
    buf = io.StringIO()
    with progress(total=3, desc="x", file=buf, enabled=False) as p:
        p.update(3)
        p.write("message")
    assert buf.getvalue() == ""


def test_terminal_draws_a_bar() -> None:
    """A terminal gets a tqdm bar (carriage returns), not plain lines."""
    buf = io.StringIO()
    with progress(total=4, desc="bar", unit="cell", file=buf, tty=True) as p:
        p.update(4)
    assert "\r" in buf.getvalue()


def test_unknown_total() -> None:
    """Without a total, the plain line gives the count alone."""
    buf = io.StringIO()
    with progress(total=None, desc="sim", unit="step", file=buf, interval=0.0) as p:
        p.update(7)
    assert buf.getvalue().splitlines()[-1].startswith("sim: 7 steps")
