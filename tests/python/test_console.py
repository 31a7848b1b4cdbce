"""The `sandstir` console script that `pip install .` installs: the Rust CLI, with the same
commands, output and exit codes as the binary."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

import sandstir

from conftest import HANG_GUARD

ROOT = pathlib.Path(__file__).resolve().parents[2]


def console() -> pathlib.Path:
    p = pathlib.Path(sys.executable).parent / "sandstir"
    if not p.exists():
        pytest.fail(f"no console script at {p}: `pip install .` should have installed it")
    return p


def sandstir_cmd(*args: object, cwd: pathlib.Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [console(), *map(str, args)], capture_output=True, text=True, cwd=cwd,
        env={**os.environ, "COLUMNS": "100"},
    )


def test_scenes() -> None:
    out = sandstir_cmd("scenes")
    assert out.returncode == 0, out.stderr
    for name in sandstir.scenes():
        assert name in out.stdout


def test_check() -> None:
    out = sandstir_cmd("check", "paper/fig1b")
    assert out.returncode == 0, out.stderr
    assert "paper/fig1b" in out.stdout and "dt" in out.stdout


def test_short_run(tmp_path: pathlib.Path) -> None:
    out = sandstir_cmd("run", "paper/fig1b", "--set", "run.t_end=0.2", "--set", "particles.count=2000",
                       "--out", "f.h5", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    f = sandstir.open(tmp_path / "f.h5")
    assert f.complete and f.n == 2000 and f.t == pytest.approx(0.2, rel=1e-9)
    assert (tmp_path / "f.xmf").exists()
    # The command line is recorded as the file's provenance.
    info = sandstir_cmd("info", "f.h5", cwd=tmp_path)
    assert info.returncode == 0 and "2000" in info.stdout


def test_exit_codes_of_bad_input(tmp_path: pathlib.Path) -> None:
    bad = sandstir_cmd("check", "paper/fig1b", "--set", "collisions.restitution=1.3")
    assert bad.returncode == 2
    assert bad.stderr.startswith("error: ") and len(bad.stderr.splitlines()) == 1
    assert "collisions.restitution" in bad.stderr and "1.3" in bad.stderr
    assert sandstir_cmd("frobnicate").returncode == 2
    missing = sandstir_cmd("info", tmp_path / "absent.h5")
    assert missing.returncode == 2 and "absent.h5" in missing.stderr
    # A file that exists is never overwritten without --force.
    (tmp_path / "f.h5").write_text("keep me")
    refused = sandstir_cmd("run", "paper/fig1b", "--set", "run.t_end=0.1", "--out", "f.h5", cwd=tmp_path)
    assert refused.returncode == 2 and "--force" in refused.stderr
    assert (tmp_path / "f.h5").read_text() == "keep me"


def test_help_and_version_exit_zero() -> None:
    out = sandstir_cmd("--help")
    assert out.returncode == 0 and "Usage: sandstir" in out.stdout
    version = sandstir_cmd("--version")
    assert version.returncode == 0 and sandstir.__version__ in version.stdout


def test_same_output_as_the_binary() -> None:
    binary = pathlib.Path(os.environ.get("SANDSTIR_BIN", ROOT / "target" / "debug" / "sandstir"))
    if not binary.exists():
        pytest.fail(f"no sandstir binary at {binary}; build it with `cargo build -p sandstir-cli`")
    for args in (["scenes"], ["check", "paper/fig1c"], ["run", "--help"], ["check", "nope"]):
        ours = sandstir_cmd(*args)
        theirs = subprocess.run([binary, *args], capture_output=True, text=True,
                                env={**os.environ, "COLUMNS": "100"})
        assert (ours.returncode, ours.stdout, ours.stderr) == (theirs.returncode, theirs.stdout, theirs.stderr)


def test_python_dash_m() -> None:
    out = subprocess.run([sys.executable, "-m", "sandstir", "scenes"], capture_output=True, text=True)
    assert out.returncode == 0 and "paper/fig1b" in out.stdout


def test_the_gil_is_released_while_the_command_runs(tmp_path: pathlib.Path) -> None:
    # In a process of its own: `run` installs a Ctrl-C handler for the rest of the process.
    # The command's run would last hours (t_end = 1e6), so it ends only when this thread stops
    # it: the thread waits for the run's first checkpoint to appear (Python code, which needs the
    # GIL while the command is running), then sends SIGINT, which the command's Ctrl-C handler
    # turns into a clean stop with exit code 130 at the next
    # record (every 0.01 here, not t_end/500). A command holding the GIL would keep this thread
    # from ever running: the run would not stop, and the guard below would end the test as a
    # hang. No verdict depends on how fast the machine is.
    code = textwrap.dedent(
        """
        import os, pathlib, signal, threading, time
        from sandstir import _core
        done = []
        def work():
            done.append(_core._cli_main(["sandstir", "run", "paper/fig1b", "--quiet", "--out", "f.h5",
                                         "--set", "run.t_end=1e6", "--set", "output.every=0.01",
                                         "--set", "particles.count=50000"]))
        t = threading.Thread(target=work)
        t.start()
        while not pathlib.Path(".f.h5.a.tmp").exists():
            assert t.is_alive(), done
            time.sleep(0.001)
        assert t.is_alive(), done
        os.kill(os.getpid(), signal.SIGINT)
        t.join()
        assert done == [130], done
        print("stopped by this thread while running")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=HANG_GUARD)
    assert out.returncode == 0, out.stdout + out.stderr
