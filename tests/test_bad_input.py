"""Bad input, as a new user meets it (issue #11): one line naming the argument, exit status 2,
nothing written — and never an attempt to allocate what the machine does not have.

Every case here was once accepted, or failed late with a traceback, an unnamed message or a
memory error; the limits are documented in :mod:`segsets.limits`.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest
from _formations import SMALL

from segsets.cli import build_parser, main
from segsets.errors import ParameterError, SegsetsError
from segsets.formation import FormationError, load_formation, parse_formation
from segsets.limits import MAX_FILE_BYTES, MAX_HORIZON, MAX_STEPS

PAPER = "scenarios/paper_simulation.toml"


@pytest.fixture
def small(tmp_path: Path) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SMALL, encoding="utf-8")
    return p


def _one_line_error(capsys: pytest.CaptureFixture[str], status: int, name: str) -> str:
    cap = capsys.readouterr()
    err = cap.err
    assert status == 2, err
    assert err.count("\n") == 1 and err.startswith("segsets: error: "), err
    assert name in err, err
    assert "Traceback" not in err
    return err


def _tree(p: Path) -> list[str]:
    return sorted(str(q.relative_to(p)) for q in p.rglob("*"))


# ------------------------------------------------------------------ sizes (limits)


@pytest.mark.parametrize("value", ["100000", "99999999999999999999", "", "0", "-3", "9" * 5000])
@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_certify_horizon_refused(capsys, value, json_flag):
    """--horizon beyond MAX_HORIZON (or empty, zero, negative, absurdly long) is refused
    before any set is computed, naming --horizon and, when too large, the limit."""
    err = _one_line_error(
        capsys, main(["certify", PAPER, "--horizon", value, *json_flag]), "--horizon"
    )
    if value not in ("", "0", "-3") and len(value) < 30:
        assert str(MAX_HORIZON) in err


@pytest.mark.parametrize(
    "extra, name",
    [
        (["--horizon", "100000"], "--horizon"),
        (["--horizon", "99999999999999999999"], "--horizon"),
        (["--horizon", ""], "--horizon"),
        (["--steps", "1000000000"], "--steps"),
        (["--noise", "1e300"], "--noise"),
        (["--noise", "100"], "--noise"),  # more than e_max = 20
        (["--perturb", "robots=1;steps=2;size=1e300"], "--perturb size"),
        (["--perturb", "robots=1;steps=2;size=100"], "--perturb size"),
    ],
)
def test_simulate_refuses_sizes(small, tmp_path, capsys, extra, name):
    """simulate: sizes the machine or the tolerances cannot serve are refused up front."""
    out = tmp_path / "o"
    _one_line_error(capsys, main(["simulate", str(small), "--out", str(out), *extra]), name)
    assert not out.exists()
    assert _tree(tmp_path) == ["small.toml"]


@pytest.mark.parametrize(
    "extra, name",
    [
        (["--runs", "100000"], "--runs"),
        (["--steps", "1000000000"], "--steps"),
        (["--horizon", "100000"], "--horizon"),
        (["--window", "100000"], "--window"),
    ],
)
def test_calibrate_refuses_sizes(small, tmp_path, capsys, extra, name):
    """ams calibrate: run counts, steps, horizons and windows beyond the limits."""
    out = tmp_path / "b.json"
    _one_line_error(capsys, main(["ams", "calibrate", str(small), "--out", str(out), *extra]), name)
    assert _tree(tmp_path) == ["small.toml"]


def test_library_refuses_huge_horizon_before_allocating():
    """The library refuses N > MAX_HORIZON itself (not only the CLI), before building Ψ."""
    from segsets.mpc import stacked_prediction

    with pytest.raises(ParameterError, match=r"N: 100000 exceeds the limit .*GiB"):
        stacked_prediction(np.eye(2), 0.2 * np.eye(2), 100_000)
    assert stacked_prediction(np.eye(2), 0.2 * np.eye(2), MAX_HORIZON)[1].shape == (
        2 * MAX_HORIZON,
        2 * MAX_HORIZON,
    )


def test_library_refuses_huge_runs(small):
    """simulate(max_steps=...) and calibrate(runs=...) beyond the limits, by name."""
    from segsets.calibrate import nominal_deviations
    from segsets.sim import simulate

    fm = load_formation(small)
    with pytest.raises(ParameterError, match=f"max_steps: .* exceeds the limit {MAX_STEPS}"):
        simulate(fm, max_steps=10**9)
    with pytest.raises(ParameterError, match="runs: 100000 exceeds the limit"):
        nominal_deviations(fm, runs=100_000)


# ------------------------------------------------------------------ formation files


def _edit(text: str, key: str, value: str) -> str:
    new, k = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
    assert k == 1, key
    return new


@pytest.mark.parametrize(
    "key, value, name",
    [
        ("h", "1e300", "dynamics.h"),
        ("h", "1e-300", "dynamics.h"),
        ("rho", "1e300", "sets.rho"),
        ("rho", "1e-12", "sets.rho"),
        ("e_max", "1e300", "constraints.e_max"),
        ("u_max", "1e300", "constraints.u_max"),
        ("horizon", "100000", "mpc.horizon"),
        ("horizon", "99999999999999999999", "mpc.horizon"),
        ("Q", "1e300", "robots[0].Q"),
        ("position", "[1e300, 0.0]", "robots[0].position"),
        ("name", '"' + "x" * 10_000 + '"', "scenario.name"),
    ],
)
def test_formation_magnitudes_name_the_key(small, capsys, key, value, name):
    """Magnitudes at which the computation cannot be meaningful are refused, naming the key
    (h = 1e300 once printed RuntimeWarnings and then blamed Ω; ρ = 1e300 a raw qhull
    error)."""
    small.write_text(_edit(SMALL, key, value), encoding="utf-8")
    err = _one_line_error(capsys, main(["certify", str(small)]), name)
    assert str(small) in err


def test_ten_megabyte_name_is_refused_before_any_work(small, tmp_path, capsys):
    """A 10 MB scenario.name (once: 226 s at 5.3 GB, then a failure in matplotlib)."""
    small.write_text(_edit(SMALL, "name", '"' + "n" * 10_000_000 + '"'), encoding="utf-8")
    out = tmp_path / "o"
    _one_line_error(capsys, main(["simulate", str(small), "--out", str(out)]), "scenario.name")
    assert not out.exists()


@pytest.mark.parametrize(
    "content",
    [
        pytest.param(b'[scenario]\nname = "\x80\x81"\n', id="latin-1 byte"),
        pytest.param(np.random.default_rng(0).bytes(1 << 20), id="1 MiB random bytes"),
        pytest.param(b"\xff" * (MAX_FILE_BYTES + 1), id="larger than the limit"),
    ],
)
def test_unreadable_formation_names_the_file(tmp_path, capsys, content):
    """Not UTF-8, random bytes or an oversized file: one line that names the file."""
    p = tmp_path / "bad.toml"
    p.write_bytes(content)
    err = _one_line_error(capsys, main(["certify", str(p)]), str(p))
    assert "codec" not in err  # the raw UnicodeDecodeError text is not shown


def test_formation_errors_are_formation_errors():
    """parse_formation raises FormationError (a SegsetsError) for a too-large horizon."""
    import tomllib

    data = tomllib.loads(_edit(SMALL, "horizon", "100000"))
    with pytest.raises(FormationError, match=r"mpc\.horizon: 100000 exceeds the limit"):
        parse_formation(data)
    assert issubclass(FormationError, SegsetsError)


# ------------------------------------------------------------------ output paths


def _out_cases(tmp_path: Path) -> list[tuple[str, str]]:
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [(str(afile / "sub"), "is a file"), ("", "empty")]
    if Path("/proc/self").exists():  # Linux: nothing can be created in /proc, even as root
        cases.append(("/proc/x", "/proc"))
    return cases


def test_simulate_out_checked_before_work(small, tmp_path, capsys, monkeypatch):
    """simulate --out under a file, in /proc or empty fails before the run starts."""
    import segsets.cli_sim as cs

    def never(*a, **k):
        raise AssertionError("the run started before --out was checked")

    monkeypatch.setattr(cs, "run_simulate", never)
    for out, what in _out_cases(tmp_path):
        err = _one_line_error(capsys, main(["simulate", str(small), "--out", out]), "--out")
        assert what in err
    assert _tree(tmp_path) == ["afile", "small.toml"]


def test_calibrate_out_checked_before_work(small, tmp_path, capsys, monkeypatch):
    """ams calibrate --out: the same paths, and a folder, fail before calibration starts."""
    import segsets.calibrate as cal

    def never(*a, **k):
        raise AssertionError("calibration started before --out was checked")

    monkeypatch.setattr(cal, "calibrate", never)
    for out, what in [*_out_cases(tmp_path), (str(tmp_path), "is a folder")]:
        err = _one_line_error(capsys, main(["ams", "calibrate", str(small), "--out", out]), "--out")
        assert what in err
    assert _tree(tmp_path) == ["afile", "small.toml"]


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_outputs_respect_the_umask(small, tmp_path, capsys, mask):
    """simulate's folder and files get 0777/0666 less the umask (mkdtemp/mkstemp gave
    0700/0600 whatever the umask)."""
    old = os.umask(mask)
    try:
        out = tmp_path / "run"
        assert main(["simulate", str(small), "--out", str(out), "--steps", "3"]) == 0
    finally:
        os.umask(old)
    capsys.readouterr()
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~mask
    files = list(out.iterdir())
    assert files
    for f in files:
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~mask, f


def test_atomic_write_respects_umask(tmp_path):
    """The one atomic-write helper: mode 0666 & ~umask, and nothing left on failure."""
    from segsets._io import atomic_write

    old = os.umask(0o027)
    try:
        p = atomic_write(tmp_path / "f.bin", lambda fh: fh.write(b"ok"))
        with pytest.raises(RuntimeError):
            atomic_write(tmp_path / "g.bin", lambda fh: (_ for _ in ()).throw(RuntimeError()))
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == 0o640 and p.read_bytes() == b"ok"
    assert _tree(tmp_path) == ["f.bin"]


# ------------------------------------------------------------------ what the CLI says


def test_version(capsys):
    """segsets --version prints the package version and exits 0."""
    from segsets import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"segsets {__version__}"


def test_certify_help_has_a_description(capsys):
    """certify --help says what the command does, not only its usage."""
    assert main(["certify", "--help"]) == 0
    assert "exact rational arithmetic" in " ".join(capsys.readouterr().out.split())


def test_help_never_splits_a_word(monkeypatch):
    """Narrow terminals wrap help at spaces only ('si ze' once appeared in --perturb)."""
    monkeypatch.setenv("COLUMNS", "60")
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    text = sub.choices["simulate"].format_help()
    assert "'robots=2,4;steps=8,10,12;size=0.6;seed=0'" in text
