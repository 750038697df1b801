"""Execute every jupytext notebook in ``notebooks/`` and fail with the failing cell's error.

Each ``notebooks/*.py`` percent script is converted with jupytext to an in-memory notebook
and run with nbclient, from the repository root, with ``SEGSETS_FAST=1`` and
``MPLBACKEND=Agg``. The kernel is the interpreter running pytest: a kernel spec pointing at
``sys.executable`` is written into a temporary directory (nothing is installed in the user's
Jupyter paths), so the test works on a fresh machine where only ``pip install -e ".[dev]"``
ran, and never picks up a ``python3`` kernel of some other environment without segsets.

Notebooks added later are picked up automatically (the test is parametrised over the files).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.py"))

#: Seconds any one cell may take (the whole gallery runs in a few seconds).
CELL_TIMEOUT = 300

KERNEL_NAME = "segsets-test-python"

_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.fixture(scope="session")
def kernel_spec_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A kernels/ directory holding one spec that launches ipykernel on ``sys.executable``."""
    from ipykernel.kernelspec import write_kernel_spec

    kernels = tmp_path_factory.mktemp("jupyter") / "kernels"
    write_kernel_spec(kernels / KERNEL_NAME, overrides={"display_name": "segsets tests"})
    return kernels


def _is_jupytext_percent(path: Path) -> bool:
    head = path.read_text(encoding="utf-8")[:2000]
    return "# %%" in head or "jupytext" in head


def _execute(path: Path, kernel_spec_dir: Path) -> None:
    """Run the jupytext script ``path`` as a notebook; raise the failing cell's error as text."""
    import jupytext
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import AsyncKernelManager
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError

    nb = jupytext.read(path)
    ksm = KernelSpecManager(kernel_dirs=[str(kernel_spec_dir)])
    km = AsyncKernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=ksm)
    client = NotebookClient(
        nb,
        km=km,
        kernel_name=KERNEL_NAME,
        timeout=CELL_TIMEOUT,
        allow_errors=False,
        resources={"metadata": {"path": str(ROOT)}},
    )
    env = {
        **os.environ,
        "SEGSETS_FAST": "1",
        "MPLBACKEND": "Agg",
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    try:
        client.execute(env=env, cwd=str(ROOT))
    except (CellExecutionError, CellTimeoutError, DeadKernelError) as exc:
        raise NotebookError(f"{path.name} failed:\n{_ANSI.sub('', str(exc))}") from None


class NotebookError(AssertionError):
    """A notebook cell raised (or timed out, or killed the kernel); the message shows it."""


@pytest.mark.notebook
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path: Path, kernel_spec_dir: Path) -> None:
    """The notebook runs top to bottom without an error (its own asserts included)."""
    assert _is_jupytext_percent(path), f"{path.name}: expected a jupytext percent script"
    try:
        _execute(path, kernel_spec_dir)
    except NotebookError as exc:
        pytest.fail(str(exc), pytrace=False)


@pytest.mark.notebook
def test_failing_cell_is_reported(tmp_path: Path, kernel_spec_dir: Path) -> None:
    """A failing cell surfaces with its source and its error, and the run stops there.

    The first cell also checks the run's setting (cwd = repo root, MPLBACKEND=Agg): had it
    failed, the message would not name the second cell's assertion.
    """
    script = tmp_path / "broken.py"
    script.write_text(
        "# %%\nimport os\nx = os.environ['SEGSETS_FAST']\n"
        f"assert os.getcwd() == {str(ROOT)!r}, os.getcwd()\n"
        "assert os.environ['MPLBACKEND'] == 'Agg'\n\n"
        "# %%\nassert x == '0', f'boom: SEGSETS_FAST={x}'\n\n"
        "# %%\nraise SystemExit('never reached')\n",
        encoding="utf-8",
    )
    with pytest.raises(NotebookError) as info:
        _execute(script, kernel_spec_dir)
    msg = str(info.value)
    assert "AssertionError" in msg and "boom: SEGSETS_FAST=1" in msg
    assert "assert x == '0'" in msg  # the cell's source is shown
    assert "never reached" not in msg


def test_notebook_kernel_is_this_interpreter(kernel_spec_dir: Path) -> None:
    """The kernel spec used above launches the interpreter that runs the tests."""
    import json

    spec = json.loads((kernel_spec_dir / KERNEL_NAME / "kernel.json").read_text())
    assert spec["argv"][0] == sys.executable
