"""The ``sandstir`` console script: the Rust command line (``sandstir --help``), the same
commands, output and exit codes as the binary built from ``crates/sandstir-cli``."""

from __future__ import annotations

import signal
import sys
from typing import NoReturn

from sandstir import _core

__all__ = ["main"]


def main() -> NoReturn:
    """Runs ``sandstir`` with ``sys.argv`` and exits with its exit code."""
    # Ctrl-C behaves as for the binary: outside `run` (which installs its own handler) it ends
    # the process at once, instead of waiting for the command to finish to raise
    # KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.stdout.flush()
    sys.exit(_core._cli_main(sys.argv))
