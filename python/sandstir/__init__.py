"""sandstir: heavy inelastic grains stirred by a chaotic flow (DSMC), from Python.

>>> import sandstir
>>> sim = sandstir.Simulation("paper/fig1b", run__t_end=5.0)
>>> sim.run()
>>> sim.dispersion().d  # index of dispersion of the positions

The engine is written in Rust (the extension module ``sandstir._core``); this package adds
the exception classes (:mod:`sandstir.exceptions`) and plotting (:mod:`sandstir.plot`,
needs matplotlib: ``pip install sandstir[plot]``).
"""

from __future__ import annotations

from sandstir.exceptions import (
    CollapseError,
    InconsistentError,
    ParameterError,
    SandstirError,
    SandstirWarning,
    SceneError,
    SceneNotFoundError,
    StateError,
    TimeStepError,
)
from sandstir._core import (
    Dispersion,
    Histogram,
    Simulation,
    __version__,
    lyapunov,
    scene_text,
    scenes,
)

__all__ = [
    "Simulation",
    "Dispersion",
    "Histogram",
    "lyapunov",
    "scenes",
    "scene_text",
    "SandstirError",
    "SceneError",
    "SceneNotFoundError",
    "ParameterError",
    "InconsistentError",
    "TimeStepError",
    "StateError",
    "CollapseError",
    "SandstirWarning",
    "__version__",
]
