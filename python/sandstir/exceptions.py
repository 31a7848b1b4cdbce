"""Exceptions raised by sandstir.

Every error the engine reports is a :class:`SandstirError`. Errors caused by a bad argument
(a parameter out of range, an unknown scene key, an unusable state) are also
:class:`ValueError`, so generic ``except ValueError`` handlers catch them; a scene file that
does not exist is also a :class:`FileNotFoundError`.

Run files (the HDF5 output of ``sandstir run`` and :meth:`Simulation.save`) that cannot be read
or written raise :class:`RunFileError`, an :class:`OSError`; a missing one is also a
:class:`FileNotFoundError`, and one that ``save`` would replace also a :class:`FileExistsError`.

The extension module raises these classes by name, so they must stay importable from here.
"""

from __future__ import annotations

__all__ = [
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
]


class SandstirError(Exception):
    """Base class of every error raised by sandstir."""


class SceneError(SandstirError, ValueError):
    """The scene could not be read: TOML syntax, a wrong type, an unknown key or section,
    an override that does not fit the schema, or an unknown bundled scene name."""


class SceneNotFoundError(SandstirError, FileNotFoundError):
    """A scene path that does not exist (and is not the name of a bundled scene)."""


class ParameterError(SandstirError, ValueError):
    """A scene or analysis parameter is outside its valid range; the message names the dotted
    key, the value and the valid range."""


class InconsistentError(ParameterError):
    """Parameters that are valid one by one but cannot be used together."""


class TimeStepError(ParameterError):
    """The time step breaks a hard limit of the numerical scheme."""


class StateError(SandstirError, ValueError):
    """A particle state that the engine cannot use (wrong length, NaN, outside the box)."""


class FieldError(SandstirError, ValueError):
    """A gridded flow's data that sandstir cannot use: a field file that cannot be read or does
    not have the expected layout, wrong shapes, a NaN, non-uniform coordinates, frames out of
    order, a grid that does not fit the box, or a checksum that does not match. The message
    names the file or arrays and what is wrong where."""


class CollapseError(SandstirError, RuntimeError):
    """The run stopped on an inelastic-collapse diagnostic (``collisions.on_collapse = "stop"``).
    The simulation is left at the step where the diagnostic fired and may be inspected."""


class RunFileError(SandstirError, OSError):
    """A run file that cannot be read or written: not an HDF5 file, not written by sandstir,
    another layout version, damaged, or a path that cannot be written. The message names the
    file."""


class RunFileNotFoundError(RunFileError, FileNotFoundError):
    """A run file (or the folder to write one into) that does not exist."""


class RunFileExistsError(RunFileError, FileExistsError):
    """:meth:`Simulation.save` would replace an existing file; pass ``force=True`` to allow it."""


class SweepError(SandstirError, ValueError):
    """A sweep that cannot run as given: a bad sweep file or axis (the message names the field,
    the value and what is allowed), or a scene key that no run can use."""


class SandstirWarning(UserWarning):
    """Accuracy warnings of the run plan (e.g. a collision probability per step above 0.05)."""
