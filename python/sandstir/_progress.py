"""Progress of a sweep: runs done, running and failed, and an ETA, as one line on stderr in a
terminal and as an updating display in a Jupyter notebook (only if IPython is present)."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["Progress"]


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _notebook_handle() -> Any:
    """A display handle when running in a Jupyter kernel, else None."""
    ipython_mod = sys.modules.get("IPython")
    if ipython_mod is None:
        return None
    try:
        from IPython import get_ipython  # type: ignore[import-not-found, unused-ignore]
        from IPython.display import display  # type: ignore[import-not-found, unused-ignore]
    except ImportError:  # pragma: no cover - IPython half-installed
        return None
    shell = get_ipython()
    if shell is None or "IPKernelApp" not in getattr(shell, "config", {}):
        return None
    return display(  # type: ignore[no-untyped-call, unused-ignore]
        {"text/plain": "sweep: starting"}, raw=True, display_id=True
    )


class Progress:
    """Counts of a sweep's runs and their rendering.

    ``enabled=None`` shows progress when stderr is a terminal or in a notebook. In a terminal
    the line is redrawn in place; elsewhere (a log file) one line is printed per finished run.
    """

    def __init__(self, total: int, *, enabled: bool | None = None, stream: TextIO | None = None) -> None:
        self.total = total
        self.done = 0
        self.failed = 0
        self.skipped = 0
        self.running = 0
        self.stream = stream if stream is not None else sys.stderr
        self._start = time.monotonic()
        self._finished_here = 0
        self._handle = _notebook_handle() if enabled is not False else None
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        if enabled is None:
            enabled = tty or self._handle is not None
        self.enabled = enabled
        self._tty = tty and self._handle is None
        self._last_len = 0

    def eta(self) -> float | None:
        """Seconds left, from the rate of the runs finished in this session (None before the
        first one)."""
        left = self.total - self.done - self.failed
        if left <= 0:
            return 0.0
        if self._finished_here == 0:
            return None
        rate = self._finished_here / max(time.monotonic() - self._start, 1e-9)
        return left / rate

    def line(self) -> str:
        eta = self.eta()
        parts = [
            f"sweep: {self.done}/{self.total} done",
            f"{self.running} running",
            f"{self.failed} failed",
        ]
        if self.skipped:
            parts.append(f"{self.skipped} already complete")
        parts.append(f"elapsed {_clock(time.monotonic() - self._start)}")
        parts.append("ETA ?" if eta is None else f"ETA {_clock(eta)}")
        return ", ".join(parts)

    def finished(self, ok: bool, note: str = "") -> None:
        """One run finished in this session (``ok``: done, else failed)."""
        self._finished_here += 1
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if self.enabled and not self._tty and self._handle is None:
            print(f"{self.line()}{'  ' + note if note else ''}", file=self.stream, flush=True)
        else:
            self.show()

    def show(self) -> None:
        if not self.enabled:
            return
        text = self.line()
        if self._handle is not None:
            self._handle.update({"text/plain": text}, raw=True)
        elif self._tty:
            pad = " " * max(self._last_len - len(text), 0)
            self.stream.write(f"\r{text}{pad}")
            self.stream.flush()
            self._last_len = len(text)

    def close(self) -> None:
        if not self.enabled:
            return
        if self._handle is not None:
            self._handle.update({"text/plain": self.line()}, raw=True)
        elif self._tty:
            self.show()
            self.stream.write("\n")
            self.stream.flush()
        else:
            print(self.line(), file=self.stream, flush=True)
