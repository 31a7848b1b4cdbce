"""The type stubs and the public namespace agree with the extension module."""

from __future__ import annotations

import inspect
import pathlib
import subprocess
import sys

import pytest

import sandstir
from sandstir import _core


def test_stubtest_finds_no_drift() -> None:
    pytest.importorskip("mypy")
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "sandstir._core"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_package_exports_exist() -> None:
    for name in sandstir.__all__:
        assert hasattr(sandstir, name), name
    public = {n for n in dir(_core) if not n.startswith("_")}
    assert public <= set(sandstir.__all__)


def test_methods_have_signatures_and_docs() -> None:
    for name, member in inspect.getmembers(_core.Simulation):
        if name.startswith("_"):
            continue
        assert member.__doc__, f"Simulation.{name} has no docstring"
    assert str(inspect.signature(_core.Simulation.run)) == "(self, /, t_end=None, *, progress=False, callback=None, every=None)"
    assert "per_box=None" in str(inspect.signature(_core.Simulation.box_counts))


def test_py_typed_is_shipped() -> None:
    from importlib import resources

    assert resources.files("sandstir").joinpath("py.typed").is_file()
    assert resources.files("sandstir").joinpath("_core.pyi").is_file()


def test_plot_and_examples_type_check_against_the_stubs() -> None:
    pytest.importorskip("mypy")
    # The sources, not the installed copy: mypy refuses files inside site-packages. Either
    # way it reads the same _core.pyi (python/sandstir/ holds it beside plot.py).
    root = pathlib.Path(__file__).resolve().parents[2]
    pkg = root / "python" / "sandstir"
    files = [str(pkg / name) for name in ("plot.py", "sweeps", "_progress.py", "_cli.py", "stats.py")]
    result = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(root / "examples"), *files],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
