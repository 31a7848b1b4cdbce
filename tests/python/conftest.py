"""Shared scenes for the Python tests: small, so that each test runs in well under a second."""

from __future__ import annotations

import _thread
import os
import signal
import threading
from pathlib import Path
from typing import Any, Callable

import pytest
from hypothesis import HealthCheck, settings

# Seconds a test waits for a subprocess or a state that normally arrives within seconds before it
# calls the wait a hang. It guards against hangs only: no verdict depends on how fast the machine
# is, so it sits far above any normal duration, even with every core busy with another load.
HANG_GUARD = 600.0

ROOT = Path(__file__).resolve().parents[2]


def sandstir_binary() -> Path:
    """The `sandstir` binary the tests run: $SANDSTIR_BIN (scripts/test.sh sets it after the
    Rust tests built it), else target/debug/sandstir."""
    p = Path(os.environ.get("SANDSTIR_BIN", ROOT / "target" / "debug" / "sandstir"))
    if not p.exists():
        pytest.fail(f"no sandstir binary at {p}; build it with `cargo build -p sandstir-cli`")
    return p

# Hypothesis judges no test by the clock: no per-example deadline, and no health check that fails
# a test because generating its data was slow (as it is on a loaded machine). Every test's own
# @settings inherits this profile.
settings.register_profile("sandstir", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("sandstir")


class Interrupts:
    """Interrupts the main thread (as Ctrl-C does) from a thread of its own, once `ready` has
    returned, and again every 0.2 s until the block ends; the block's KeyboardInterrupt is
    swallowed and recorded in `caught`.

    The block runs with Python's own SIGINT handler in place. A process started in the background
    by a non-interactive shell (`nohup ./scripts/test.sh &`, a CI runner) inherits SIGINT as
    ignored, Python then keeps it ignored, and `_thread.interrupt_main()` does nothing: the run
    the test meant to stop went on to its end (seen: the suite hung for 17 minutes). The repeats
    make the verdict independent of when the first interrupt lands.
    """

    def __init__(self, ready: Callable[[threading.Event], object] = lambda ending: None) -> None:
        self._ready = ready
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._send, daemon=True)
        self.caught = False

    def _send(self) -> None:
        # `ready` gets the event that is set when the block ends, so that a wait for something
        # that never comes ends with the block.
        self._ready(self._done)
        while not self._done.is_set():
            _thread.interrupt_main()
            self._done.wait(0.2)

    def __enter__(self) -> "Interrupts":
        self._previous = signal.signal(signal.SIGINT, signal.default_int_handler)
        self._thread.start()
        return self

    def __exit__(self, typ: Any, exc: Any, tb: Any) -> bool:
        # Stop the sender, then absorb an interrupt it sent after the block had already ended.
        while True:
            try:
                self._done.set()
                self._thread.join()
                _checkpoint()
                break
            except KeyboardInterrupt:
                pass
        signal.signal(signal.SIGINT, self._previous)
        self.caught = typ is not None and issubclass(typ, KeyboardInterrupt)
        return self.caught


def _checkpoint() -> None:
    """A Python call: pending signals are handled when it starts."""


def small_scene(**sections: Any) -> dict[str, Any]:
    """200 inertial particles in the sine flow with the paper's collisions, to t = 1."""
    scene: dict[str, Any] = {
        "particles": {"count": 200},
        "flow": {"kind": "sine", "alpha": 1.0, "period": 1.0},
        "drag": {"tau": 0.1},
        "collisions": {"model": "paper", "tau_c": 0.05, "restitution": 0.8},
        "run": {"t_end": 1.0, "seed": 3},
    }
    scene.update(sections)
    return scene


@pytest.fixture
def scene() -> dict[str, Any]:
    return small_scene()


@pytest.fixture
def tracer_scene() -> dict[str, Any]:
    return small_scene(drag={"tau": 0.0}, collisions={"model": "none"})
