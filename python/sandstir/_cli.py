"""The ``sandstir`` console script: the Rust command line (``sandstir --help``), the same
commands, output and exit codes as the binary built from ``crates/sandstir-cli``, plus the
commands that live in Python: ``sandstir sweep SWEEP.toml`` (parameter sweeps on Dask) and
``sandstir plot DIR`` for a sweep directory (its phase diagram)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import NoReturn, Sequence

from sandstir import _core

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)


def _fail(message: str, code: int = 2) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


def _sweep(argv: Sequence[str]) -> int:
    p = _Parser(
        prog="sandstir sweep",
        description="Runs a parameter sweep (docs/sweeps.md): one run file per run in DIR/runs, "
        "and DIR/summary.csv. Complete runs already in DIR are kept, so a stopped sweep resumes.",
    )
    p.add_argument("sweep", metavar="SWEEP.toml", help="the sweep file: base scene, [axes], seeds")
    p.add_argument("--out", metavar="DIR", help="output directory (default: the sweep file's name)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster (tcp://host:8786)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--force", action="store_true", help="redo every run, even complete ones")
    p.add_argument("--retries", type=int, default=2, metavar="N", help="retries of a run whose task fails (default 2)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    a = p.parse_args(argv)
    if a.workers is not None and a.workers < 1:
        return _fail(f"--workers = {a.workers} is invalid: must be at least 1")
    if a.scheduler is not None and a.workers is not None:
        return _fail("--workers applies to the local cluster; it cannot be used with --scheduler")
    from sandstir import sweeps
    from sandstir.exceptions import SandstirError

    out = Path(a.out) if a.out else Path(Path(a.sweep).stem)
    try:
        spec = sweeps.load_spec(a.sweep)
        result = sweeps.run_spec(
            spec, out, scheduler=a.scheduler, workers=a.workers, force=a.force,
            progress=not a.quiet, retries=a.retries,
        )
    except ImportError as e:
        return _fail(str(e))
    except (SandstirError, OSError) as e:
        return _fail(str(e))
    except KeyboardInterrupt:
        print("interrupted: complete runs are kept; run the same command again to resume", file=sys.stderr)
        return 130
    bad = len(result.failed)
    done = len(result.table) - bad
    print(f"{out}: {done} of {result.meta['runs']} runs done, {bad} failed; table: {out / 'summary.csv'}")
    if bad:
        for _, row in result.failed.iterrows():
            params = ", ".join(f"{ax.key} = {row[ax.key]}" for ax in result.axes)
            print(f"failed: {params}, seed = {row['seed']}: {row['error']}", file=sys.stderr)
        return 1
    return 0


def _plot_sweep(argv: Sequence[str]) -> int:
    p = _Parser(prog="sandstir plot", description="Draws the phase diagram of a sweep directory: "
                "D over two axes, with the null level D = 1 marked.")
    p.add_argument("dir", metavar="DIR", help="a sweep directory (holds summary.csv)")
    p.add_argument("--out", metavar="FILE.png", help="the picture (default: DIR/phase.png)")
    p.add_argument("--x", metavar="KEY", help="axis on x (default: the first axis with several values)")
    p.add_argument("--y", metavar="KEY", help="axis on y (default: the next one)")
    a = p.parse_args(argv)
    from sandstir.exceptions import SandstirError

    try:
        from sandstir import plot

        fig = plot.phase(a.dir, x=a.x, y=a.y)
        out = Path(a.out) if a.out else Path(a.dir) / "phase.png"
        fig.savefig(out, dpi=120)
    except ImportError as e:
        return _fail(str(e))
    except (SandstirError, ValueError, OSError) as e:
        return _fail(str(e))
    print(out)
    return 0


def _is_sweep_dir(arg: str) -> bool:
    d = Path(arg)
    return d.is_dir() and ((d / "summary.csv").is_file() or (d / "sweep.json").is_file())


def main() -> NoReturn:
    """Runs ``sandstir`` with ``sys.argv`` and exits with its exit code."""
    argv = sys.argv
    if len(argv) >= 2 and argv[1] == "sweep":
        sys.exit(_sweep(argv[2:]))
    if len(argv) >= 3 and argv[1] == "plot" and _is_sweep_dir(argv[2]):
        sys.exit(_plot_sweep(argv[2:]))
    # Ctrl-C behaves as for the binary: outside `run` (which installs its own handler) it ends
    # the process at once, instead of waiting for the command to finish to raise
    # KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.stdout.flush()
    sys.exit(_core._cli_main(argv))
