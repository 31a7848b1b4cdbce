"""sandstir: heavy inelastic grains stirred by a chaotic flow (DSMC), from Python.

>>> import sandstir
>>> sim = sandstir.Simulation("paper/fig1b", run__t_end=5.0)
>>> sim.run()
>>> sim.dispersion().d  # index of dispersion of the positions
>>> sim.save("fig1b.h5")  # an HDF5 run file, as `sandstir run` writes
>>> sandstir.Simulation.load("fig1b.h5", run__t_end=10.0).run()  # continues it bit for bit

The engine is written in Rust (the extension module ``sandstir._core``); this package adds
the exception classes (:mod:`sandstir.exceptions`), plotting of simulations and run files
(:mod:`sandstir.plot`, needs matplotlib: ``pip install sandstir[plot]``), parameter sweeps on
Dask (:func:`sweep` and :mod:`sandstir.sweeps`, ``pip install sandstir[sweep]``) and the
``sandstir`` command (the Rust CLI, installed as a console script, plus ``sandstir sweep``).
"""

from __future__ import annotations

from sandstir.exceptions import (
    CollapseError,
    FieldError,
    InconsistentError,
    ParameterError,
    RunFileError,
    RunFileExistsError,
    RunFileNotFoundError,
    SandstirError,
    SandstirWarning,
    SceneError,
    SceneNotFoundError,
    StateError,
    SweepError,
    TimeStepError,
)
from sandstir._core import (
    Dispersion,
    GriddedFlow,
    Histogram,
    ResolvedScene,
    RunFile,
    Simulation,
    Snapshot,
    __version__,
    converge,
    lyapunov,
    open,
    resolve,
    scene_text,
    scenes,
)
from sandstir import clustering
from sandstir.sweeps import sweep

__all__ = [
    "Simulation",
    "Dispersion",
    "Histogram",
    "GriddedFlow",
    "RunFile",
    "Snapshot",
    "ResolvedScene",
    "open",
    "resolve",
    "lyapunov",
    "converge",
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
    "FieldError",
    "RunFileError",
    "RunFileNotFoundError",
    "RunFileExistsError",
    "SweepError",
    "SandstirWarning",
    "sweep",
    "clustering",
    "__version__",
]
