"""Type stubs of the extension module ``sandstir._core`` (checked against it by
``tests/python/test_stubs.py`` with mypy's stubtest)."""

from collections.abc import Callable, Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import Any, TypeAlias, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Dispersion",
    "GriddedFlow",
    "Histogram",
    "ResolvedScene",
    "RunFile",
    "Simulation",
    "Snapshot",
    "_StateKeeper",
    "__version__",
    "_block_average",
    "_box_scales",
    "_correlation_dimension",
    "_pair_correlation",
    "_voronoi_areas",
    "_units",
    "_cli_main",
    "_combine_seeds",
    "_phase_profile",
    "_steady_start",
    "_summarize",
    "_verdict",
    "_window_start",
    "converge",
    "lyapunov",
    "open",
    "resolve",
    "scene_text",
    "scenes",
]
__version__: str

_SceneLike: TypeAlias = str | PathLike[str] | Mapping[str, Any]
_PathLike: TypeAlias = str | PathLike[str]

def scenes() -> list[str]:
    """Names of the bundled scenes (e.g. ``"paper/fig1b"``), usable wherever a scene is
    expected."""

def scene_text(name: str) -> str:
    """The TOML text of a bundled scene."""

def open(path: _PathLike) -> RunFile:
    """Opens an HDF5 run file (the output of ``sandstir run`` or :meth:`Simulation.save`) for
    reading, through the same Rust reader as the CLI (h5py is not needed).

    A missing file raises :class:`sandstir.RunFileNotFoundError` (a ``FileNotFoundError``);
    a file that is not a readable sandstir run file raises :class:`sandstir.RunFileError`,
    naming it.
    """

def _cli_main(argv: Sequence[str]) -> int:
    """Runs the ``sandstir`` command line ``argv`` (program name first) with the GIL released
    and returns its exit code (internal: the console script; it takes over Ctrl-C)."""

def lyapunov(
    scene: _SceneLike,
    overrides: Mapping[str, Any] | None = None,
    *,
    particles: int = 50,
    periods: int = 50,
    discard: int = 10,
    seed: int | None = None,
    dt: float | None = None,
    **kwargs: Any,
) -> tuple[float, float]:
    """Largest Lyapunov exponent of the scene's free flight and its standard error over
    particles, in inverse time units (multiply by the flow period for lambda T).

    Tracers (``drag.tau = 0``) give the largest exponent of the tracer map; inertial particles
    the largest of their four-dimensional spectrum. Collisions are ignored. ``periods`` flow
    periods are measured after ``discard`` periods; ``seed`` defaults to the scene's
    ``run.seed``; ``dt`` defaults to T/2 for tracers in the sine flow (exact) and otherwise to
    the scene's automatic time step without collisions. Overrides as for :class:`Simulation`.
    The GIL is released while it runs.
    """

def converge(
    scene: _SceneLike,
    overrides: Mapping[str, Any] | None = None,
    *,
    seeds: int = 2,
    particles: bool = False,
    cells: bool = False,
    **kwargs: Any,
) -> dict[str, Any]:
    """Runs the scene at its own resolution and at dt/2 (``particles=True``: also 2N;
    ``cells=True``: also half and twice the NTC cells), for seeds 1 to ``seeds`` each, and
    compares every steady-state statistic (phase-uniform and stroboscopic D and E, the collision
    rate) between the reference and each variant in combined standard errors: they agree below
    2 (docs/model.md 6.1 (i)). Every variant keeps the reference's record interval, so records sit
    at the same phases. Errors are the larger of the block error and the seed-to-seed standard
    error.

    Returns a dict: ``converged`` (every comparison agrees), ``false_alarm`` (the chance that a
    converged scene fails at least one comparison by chance), ``period``, ``seeds``,
    ``statistics`` (names), ``variants`` (dicts with ``name``, ``dt``, ``particles``, ``cells``,
    ``steady``, ``periods`` (the whole periods the phase averages used), ``values`` mapping each statistic to ``(mean, se)`` or None, ``seed_means``) and
    ``comparisons`` (dicts with ``variant``, ``statistic``, ``z``, ``agrees``). The command line
    equivalent is ``sandstir converge SCENE``. The GIL is released while it runs.
    """

def resolve(scene: _SceneLike, overrides: Mapping[str, Any] | None = None, **kwargs: Any) -> ResolvedScene:
    """Resolves a scene as ``Simulation(scene, overrides, **kwargs)`` would and derives its plan,
    without building the particles: cheap at any N (the plan's initial temperature is computed
    from the initial state's random streams in constant memory), and a scene whose state would
    not fit in memory still resolves (see :attr:`ResolvedScene.memory`). Bad keys, types or
    values raise SceneError or ParameterError, as ``Simulation()`` does."""

@final
class ResolvedScene:
    """A validated scene and the plan a :class:`Simulation` of it would run with (returned by
    :func:`resolve`). Its ``repr`` is the one-line description ``Simulation`` shows."""

    @property
    def source(self) -> str:
        """Where the scene came from: a bundled name, a path, or ``"<dict>"``."""
    @property
    def scene(self) -> dict[str, Any]:
        """The resolved scene with every default written out, in the TOML schema."""
    def to_toml(self) -> str:
        """The resolved scene as TOML text, the same as :meth:`Simulation.to_toml`."""
    @property
    def plan(self) -> dict[str, Any]:
        """The derived run parameters, as :attr:`Simulation.plan`."""
    @property
    def timescales(self) -> dict[str, float | None]:
        """The physical time scales, as :attr:`Simulation.timescales`."""
    @property
    def warnings(self) -> list[str]:
        """Accuracy warnings of the plan (not issued as warnings here)."""
    @property
    def memory(self) -> int:
        """Upper estimate of the bytes the engine's state and buffers take."""

def _block_average(x: NDArray[np.float64], blocks: int) -> tuple[float, float, int]:
    """(mean, se, blocks) of ``x`` (internal: :func:`sandstir.stats.block_average`)."""

def _steady_start(
    t: NDArray[np.float64],
    energy: NDArray[np.float64],
    dispersion: NDArray[np.float64] | None,
    rel: float,
    window: int,
    period: float | None = None,
) -> int | None:
    """First steady record (internal: :func:`sandstir.stats.steady_start`)."""

def _summarize(
    t: NDArray[np.float64],
    energy: NDArray[np.float64],
    dispersion: NDArray[np.float64],
    collisions: NDArray[np.float64],
    n: int,
    blocks: int,
    rel: float,
    window: int,
    period: float | None = None,
) -> tuple[
    bool,
    float,
    tuple[float, float, int],
    tuple[float, float, int],
    float,
    int,
    tuple[float, float, int] | None,
    tuple[float, float, int] | None,
    int,
]:
    """The steady-state summary as a tuple (internal: :func:`sandstir.stats.summarize`)."""

def _window_start(
    t: NDArray[np.float64],
    energy: NDArray[np.float64],
    dispersion: NDArray[np.float64] | None,
    rel: float,
    window: int,
    period: float | None = None,
) -> tuple[int, bool]:
    """First record of the averaging window and whether the run is steady there (internal)."""

def _phase_profile(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    period: float,
    start: float,
    bins: int | None,
    strobe_phase: float,
    blocks: int,
) -> tuple[list[float], list[float], list[float], int, float, tuple[float, float, int], tuple[float, float, int]]:
    """The phase profile as a tuple (internal: :func:`sandstir.stats.phase_profile`)."""

def _box_scales(
    x: NDArray[np.float64], y: NDArray[np.float64], length: float, per_octave: int, histograms: bool
) -> dict[str, Any]: ...
def _pair_correlation(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    length: float,
    r_max: float | None,
    bins: int | None,
    r_min: float | None,
) -> dict[str, Any]: ...
def _correlation_dimension(
    x: NDArray[np.float64], y: NDArray[np.float64], length: float, r_range: tuple[float, float] | None
) -> dict[str, Any]: ...
def _units(name: str) -> tuple[str, str]: ...
def _voronoi_areas(
    x: NDArray[np.float64], y: NDArray[np.float64], length: float, pdf_bins: int, pdf_max: float
) -> dict[str, Any]: ...
def _combine_seeds(
    means: NDArray[np.float64], ses: NDArray[np.float64]
) -> tuple[
    int,
    float,
    float,
    str,
    float,
    float,
    float,
    bool,
    tuple[list[int], list[int], float, float, float, float] | None,
]:
    """Per-seed estimates combined (internal: :func:`sandstir.stats.combine_seeds`)."""

def _verdict(d: float, se: float) -> str:
    """The clustering verdict (internal: :func:`sandstir.stats.regime`)."""

@final
class Dispersion:
    """The index of dispersion D of one snapshot and its null reference (N uniform, independent
    positions in M boxes)."""

    @property
    def d(self) -> float:
        """D = sum (m_k - N/M)^2 / ((M - 1) N/M): 1 on average for uniform positions."""
    @property
    def mean_null(self) -> float:
        """Null mean of D (exactly 1)."""
    @property
    def sd_null(self) -> float:
        """Null standard deviation of D, sqrt(2 (1 - 1/N) / (M - 1))."""
    @property
    def p_value(self) -> float:
        """Upper-tail p-value, Pr(chi2_{M-1} > (M - 1) D)."""
    @property
    def ln_p_value(self) -> float:
        """Natural log of the p-value (finite where the p-value underflows to 0)."""
    @property
    def boxes(self) -> int:
        """Number of boxes M."""
    @property
    def mean_per_box(self) -> float:
        """Mean particles per box N/M."""
    @property
    def z(self) -> float:
        """(D - 1) / sd_null."""

@final
class Histogram:
    """The box occupation histogram P(m), m = 0 .. largest count, with its null references."""

    @property
    def m(self) -> NDArray[np.int64]:
        """Occupation numbers 0, 1, ..., largest count."""
    @property
    def boxes_with(self) -> NDArray[np.uint64]:
        """Number of boxes holding exactly m particles."""
    @property
    def fraction(self) -> NDArray[np.float64]:
        """Empirical P(m)."""
    @property
    def poisson(self) -> NDArray[np.float64]:
        """Poisson(N/M) probabilities at m."""
    @property
    def binomial(self) -> NDArray[np.float64]:
        """Binomial(N, 1/M) probabilities at m (the exact null marginal of one box)."""
    @property
    def kl_poisson(self) -> float:
        """KL(P || Poisson); biased upwards when M is small."""
    @property
    def boxes(self) -> int:
        """Number of boxes M."""
    @property
    def particles(self) -> int:
        """Number of particles N."""
    @property
    def mean_per_box(self) -> float:
        """Mean particles per box N/M."""

@final
class Simulation:
    """A running simulation of one scene.

    ``scene`` is the name of a bundled scene (see :func:`scenes`), a path to a TOML scene file,
    or a dict with the same schema. ``overrides`` maps dotted keys to values
    (``{"collisions.restitution": 0.8}``); keyword arguments do the same with ``__`` for the
    dot (``collisions__restitution=0.8``). Unknown keys, wrong types and out-of-range values
    raise :class:`sandstir.SceneError` or :class:`sandstir.ParameterError` (both
    ``ValueError``). Accuracy warnings of the plan are issued as
    :class:`sandstir.SandstirWarning`.

    State arrays are in *slot order*: scenes with collisions reorder particles by cell every
    few steps, and ``ids[k]`` is the particle in slot k. ``x``, ``y``, ``vx``, ``vy``, ``ids``
    and the (N, 2) ``positions`` and ``velocities`` are read-only views of the engine's
    memory, without a copy (the (N, 2) views stride from the x column to the y column). Arrays read
    before a ``step``/``run``/``set_state`` keep the values they had (the engine then continues
    on a copy of itself), so read them again for the new state.

    A simulation must not be used from two threads at the same time (the second call raises
    ``RuntimeError: Already borrowed``).
    """

    def __new__(
        cls, scene: _SceneLike, overrides: Mapping[str, Any] | None = None, **kwargs: Any
    ) -> Simulation: ...
    @property
    def source(self) -> str:
        """Where the scene came from: a bundled name, a path, or ``"<dict>"``."""
    @property
    def scene(self) -> dict[str, Any]:
        """The resolved scene with every default written out, in the TOML schema."""
    @property
    def species(self) -> list[dict[str, Any]]:
        """A mixture's species (``[[species]]``, docs/model.md 3.8), one dict each: ``name``,
        ``count``, the ids ``first`` to ``stop - 1`` (particles are numbered species by
        species, so ``ids`` tells a slot's species), ``tau``, ``beta``, ``mass``, ``diameter``
        and ``restitution`` (None where the scene leaves them to the model); empty for a
        scene of one kind. The series has ``energy.NAME``, ``temperature.NAME`` and
        ``dispersion.NAME`` per species."""
    def to_toml(self) -> str:
        """The resolved scene as TOML text."""
    @property
    def t(self) -> float:
        """Simulated time."""
    @property
    def dt(self) -> float:
        """Time step."""
    @property
    def t_end(self) -> float:
        """The scene's end time ``run.t_end`` (the default target of :meth:`run`)."""
    @property
    def steps(self) -> int:
        """Steps done so far."""
    @property
    def n(self) -> int:
        """Number of particles N."""
    @property
    def energy(self) -> float:
        """E = <|v|^2> (for tracers, of the fluid velocity at the particles)."""
    @property
    def temperature(self) -> float:
        """Granular temperature <|v - <v>|^2> / 2 (0 for tracers)."""
    @property
    def momentum(self) -> tuple[float, float] | None:
        """Total momentum sum m v (unit masses, or the species' masses in a mixture); None
        for tracers."""
    @property
    def collisions(self) -> int:
        """Collisions performed so far."""
    @property
    def totals(self) -> dict[str, float]:
        """All collision counters: collisions, initiations, lonely, still, tc_elastic,
        dissipated (kinetic energy lost, summed over particles)."""
    @property
    def x(self) -> NDArray[np.float64]:
        """x coordinates in [0, L), slot order; read-only view, no copy."""
    @property
    def y(self) -> NDArray[np.float64]:
        """y coordinates in [0, L), slot order; read-only view, no copy."""
    @property
    def vx(self) -> NDArray[np.float64] | None:
        """x velocities, slot order; read-only view; None for tracers."""
    @property
    def vy(self) -> NDArray[np.float64] | None:
        """y velocities, slot order; read-only view; None for tracers."""
    @property
    def ids(self) -> NDArray[np.uint32]:
        """Particle held in each slot; read-only view."""
    @property
    def positions(self) -> NDArray[np.float64]:
        """(N, 2) positions, slot order; read-only view of the x and y columns."""
    @property
    def velocities(self) -> NDArray[np.float64] | None:
        """(N, 2) velocities, slot order; read-only view of vx and vy; None for tracers."""
    def set_state(
        self, positions: NDArray[np.float64], velocities: NDArray[np.float64] | None = None
    ) -> None:
        """Replaces the state at the current time. ``positions`` is a float64 (N, 2) array in
        [0, L); ``velocities`` likewise (None for tracers). Particle ids restart at 0..N-1 in
        the given order. Wrong dtype or type raises TypeError; wrong shape, NaN or infinity,
        or a position outside the box raise :class:`sandstir.StateError`."""
    def step(self, n: int = 1) -> None:
        """Advances ``n`` time steps with the GIL released (the time series is recorded on the
        scene's grid). Ctrl-C raises KeyboardInterrupt at a step boundary."""
    def run(
        self,
        t_end: float | None = None,
        *,
        progress: bool = False,
        callback: Callable[[Simulation], object] | None = None,
        every: float | None = None,
    ) -> None:
        """Runs until time ``t_end`` (default: the scene's ``run.t_end``) with the GIL
        released, recording the time series on the scene's grid and at the end.

        ``progress`` shows a tqdm bar if tqdm is installed (a line on stderr otherwise).
        ``callback(sim)`` is called every ``every`` time units (default: at each record of the
        time series); returning ``False`` stops the run. Ctrl-C raises KeyboardInterrupt at the
        next step boundary, leaving a consistent state from which ``run`` can resume.
        """
    def box_counts(self, per_box: float | None = None) -> NDArray[np.uint32]:
        """Particles per box on a grid of about N/per_box boxes (default per_box: the scene's
        ``analysis.per_box``), as a (ky, kx) array; entry [iy, ix] counts the box
        [ix L/kx, (ix + 1) L/kx) x [iy L/ky, (iy + 1) L/ky)."""
    def dispersion(self, per_box: float | None = None) -> Dispersion:
        """Index of dispersion of the current positions, with its null sd and p-value."""
    def box_scales(self, per_octave: int = 4, histograms: bool = False) -> dict[str, Any]:
        """Box counting at every scale of the current positions (sandstir.clustering.box_scales)."""
    def pair_correlation(
        self, r_max: float | None = None, bins: int | None = None, r_min: float | None = None
    ) -> dict[str, Any]:
        """g(r) of the current positions (sandstir.clustering.pair_correlation)."""
    def correlation_dimension(self, r_range: tuple[float, float] | None = None) -> dict[str, Any]:
        """D2 of the current positions, or a refusal (sandstir.clustering.correlation_dimension)."""
    def voronoi_areas(self, pdf_bins: int = 50, pdf_max: float = 4.0) -> dict[str, Any]:
        """Periodic Voronoi areas of the current positions (sandstir.clustering.voronoi_areas)."""
    def pm(self, per_box: float | None = None) -> Histogram:
        """Box occupation histogram P(m) with the Poisson and binomial references."""
    @property
    def series(self) -> dict[str, NDArray[Any]]:
        """The recorded time series (copies): t, energy, temperature, dispersion (float64),
        collisions (uint64, cumulative), dissipated (float64, cumulative)."""
    @property
    def diagnostics(self) -> list[dict[str, Any]]:
        """Collapse and crowding diagnostics so far: dicts with t, step, kind, detail."""
    @property
    def warnings(self) -> list[str]:
        """Accuracy warnings of the plan."""
    @property
    def plan(self) -> dict[str, Any]:
        """Derived run parameters: dt and the rule that chose it, steps, record_every and
        snapshot_every (time), steps_per_period and record_phases (for a periodic flow whose
        outputs sit at fixed phases, else None; docs/model.md Decision 9), collision constants
        (radius, cells, repeat_index of the NTC cells (docs/model.md 3.5), diameter,
        collision_probability, ...)."""
    @property
    def timescales(self) -> dict[str, float | None]:
        """Physical time scales: tau, tau_c, period, lyapunov (the paper's fit), tau_f,
        stokes (tau/tau_f), tau_over_tau_c, max_speed, max_gradient, initial_temperature."""
    def save(self, path: _PathLike, *, force: bool = False) -> None:
        """Writes an HDF5 run file through the same writer as ``sandstir run``: scene, plan,
        series, a snapshot of the current state, final state and P(m).

        :meth:`load` and ``sandstir run --resume path`` continue it bit for bit. An existing
        file is not replaced unless ``force`` (:class:`sandstir.RunFileExistsError`, a
        ``FileExistsError``); the file is written under a temporary name and renamed into
        place, so ``path`` never holds a half-written file. The GIL is released while writing.
        """
    @staticmethod
    def load(path: _PathLike, overrides: Mapping[str, Any] | None = None, **kwargs: Any) -> Simulation:
        """Continues the run stored in a run file (written by ``sandstir run`` or :meth:`save`)
        from its final state, bit for bit as if it had never stopped: same time step,
        collision counters and record grid, and the file's series up to that state.

        ``overrides`` and keyword arguments change the scene as for :class:`Simulation`
        (typically ``run__t_end``). A missing file raises
        :class:`sandstir.RunFileNotFoundError`; a file that is not a readable sandstir run
        file raises :class:`sandstir.RunFileError`; bad overrides raise
        :class:`sandstir.SceneError` or :class:`sandstir.ParameterError`.
        """
    def copy(self) -> Simulation:
        """An independent deep copy that continues exactly as the original would."""
    def __copy__(self) -> Simulation: ...
    def __deepcopy__(self, memo: Any, /) -> Simulation: ...

@final
class Snapshot:
    """One snapshot of a run file, in particle-id order (row i is particle i)."""

    @property
    def index(self) -> int:
        """Position in the file's list of snapshots (0 = the first)."""
    @property
    def t(self) -> float:
        """Time."""
    @property
    def step(self) -> int:
        """Step."""
    @property
    def positions(self) -> NDArray[np.float64]:
        """(N, 2) positions."""
    @property
    def velocities(self) -> NDArray[np.float64] | None:
        """(N, 2) velocities, or None if the run did not store them (``output.velocities``)."""
    @property
    def dispersion(self) -> float:
        """Index of dispersion D of the positions on the file's box grid."""
    @property
    def clustering(self) -> dict[str, dict[str, Any]]:
        """The clustering measures stored with the snapshot (``analysis.snapshots``): by name
        (``scales``, ``pair_correlation``, ``correlation_dimension``, ``voronoi``), a dict of
        arrays and numbers; ``note`` holds a refusal or an error, else None."""

@final
class GriddedFlow:
    """A velocity field on a regular grid of the periodic box, steady or in frames
    (docs/gridded.md).

    Give a streamfunction ``psi`` (recommended for incompressible 2D flows: the interpolated
    flow is then exactly divergence-free) or both velocity components ``u`` and ``v``, each of
    shape (frames, ny, nx), or (ny, nx) for a steady field, on uniform coordinates ``x`` (nx
    values) and ``y`` (ny), which list each node once (a periodic grid without its repeated end
    point), and for several frames their strictly increasing ``times``. ``period`` makes the
    frames repeat (the scene key ``flow.period``). Bad arrays raise
    :class:`sandstir.FieldError` naming what is wrong and where.

    Pass it as the flow of a scene: ``Simulation("paper/fig1c", flow=field)`` (or
    ``{"flow": field, ...}``) stirs that scene's grains with it; the scene then refers to the
    field by its checksum, and the object must stay alive while simulations use it.
    """

    def __new__(
        cls,
        *,
        x: NDArray[np.float64] | Sequence[float],
        y: NDArray[np.float64] | Sequence[float],
        psi: NDArray[np.float64] | None = None,
        u: NDArray[np.float64] | None = None,
        v: NDArray[np.float64] | None = None,
        times: NDArray[np.float64] | Sequence[float] | None = None,
        period: float | None = None,
    ) -> GriddedFlow: ...
    @staticmethod
    def read(path: _PathLike, *, period: float | None = None) -> GriddedFlow:
        """A field file (HDF5 or NetCDF-4 in the layout of docs/gridded.md) read into memory."""
    @staticmethod
    def from_xarray(ds: Any, *, period: float | None = None) -> GriddedFlow:
        """The field of an ``xarray.Dataset`` laid out like a field file: ``psi`` or ``u`` and
        ``v`` with dimensions ``x``, ``y`` (and ``time``) in any order, numeric coordinates."""
    def save(self, path: _PathLike, *, units: tuple[str, str] | None = None) -> None:
        """Writes the field as a file that scenes can name in ``flow.file``, atomically (a
        temporary file renamed into place). ``units`` = (length, time) fills the coordinates'
        ``units`` attributes."""
    @property
    def checksum(self) -> str:
        """The 16 hex digits that identify the field's values (the scene key ``flow.checksum``)."""
    @property
    def shape(self) -> tuple[int, int, int]:
        """(frames, ny, nx)."""
    @property
    def input(self) -> str:
        """``"psi"`` or ``"velocity"``."""
    @property
    def times(self) -> NDArray[np.float64]:
        """The frame times."""
    @property
    def period(self) -> float | None:
        """The period of the frames, or None."""
    @property
    def scene(self) -> dict[str, Any]:
        """The scene's ``[flow]`` table that stands for this field."""

@final
class RunFile:
    """An HDF5 run file opened with :func:`open`: its final state, time series and list of
    snapshots are read at once, the snapshots' arrays on demand.

    The final state reads like a :class:`Simulation` at that state (``x``, ``positions``,
    ``box_counts``, ``pm``, ...; arrays are copies, in slot order), so :mod:`sandstir.plot`
    draws either. :meth:`Simulation.load` continues the run.
    """

    @property
    def path(self) -> Path:
        """The file's path."""
    @property
    def source(self) -> str:
        """The scene's name as the run recorded it (a bundled name, a path or ``"<dict>"``)."""
    @property
    def scene(self) -> dict[str, Any]:
        """The run's scene with every default written out, in the TOML schema."""
    @property
    def species(self) -> list[dict[str, Any]]:
        """A mixture's species, as :attr:`Simulation.species`; empty for one kind. Snapshots
        are in id order, so species k is rows ``first`` to ``stop - 1``."""
    def to_toml(self) -> str:
        """The run's scene as TOML text."""
    @property
    def t(self) -> float:
        """Time of the final state."""
    @property
    def steps(self) -> int:
        """Steps done at the final state."""
    @property
    def dt(self) -> float:
        """Time step."""
    @property
    def t_end(self) -> float:
        """The scene's end time ``run.t_end``."""
    @property
    def complete(self) -> bool:
        """Whether the run reached ``t_end``."""
    @property
    def running(self) -> bool:
        """Whether a ``sandstir run`` is writing the file now (asked at each call)."""
    @property
    def format(self) -> int:
        """The file's layout version (``sandstir_format``: 2, or 1 for older files)."""
    @property
    def attributes(self) -> dict[str, str | float | int]:
        """The file's root attributes: provenance, the scene's text, the resolved plan."""
    def to_xarray(self) -> Any:
        """The whole run as an ``xarray.Dataset`` (needs xarray); reads every snapshot."""
    @property
    def n(self) -> int:
        """Number of particles N."""
    @property
    def totals(self) -> dict[str, float]:
        """Collision counters at the final state (as :attr:`Simulation.totals`)."""
    @property
    def x(self) -> NDArray[np.float64]:
        """Final x coordinates, slot order (a copy)."""
    @property
    def y(self) -> NDArray[np.float64]:
        """Final y coordinates, slot order (a copy)."""
    @property
    def vx(self) -> NDArray[np.float64] | None:
        """Final x velocities, slot order (a copy); None for tracers."""
    @property
    def vy(self) -> NDArray[np.float64] | None:
        """Final y velocities, slot order (a copy); None for tracers."""
    @property
    def ids(self) -> NDArray[np.uint32]:
        """Particle held in each slot of the final state (a copy)."""
    @property
    def positions(self) -> NDArray[np.float64]:
        """Final (N, 2) positions, slot order (a copy)."""
    @property
    def velocities(self) -> NDArray[np.float64] | None:
        """Final (N, 2) velocities, slot order (a copy); None for tracers."""
    @property
    def series(self) -> dict[str, NDArray[Any]]:
        """The recorded time series (as :attr:`Simulation.series`)."""
    @property
    def snapshot_times(self) -> NDArray[np.float64]:
        """Times of the stored snapshots, in order."""
    def snapshot(self, index: int) -> Snapshot:
        """Snapshot number ``index`` (negative counts from the end), read from the file;
        IndexError if there is no such snapshot."""
    def box_counts(self, per_box: float | None = None) -> NDArray[np.uint32]:
        """Box counts of the final positions (as :meth:`Simulation.box_counts`)."""
    def dispersion(self, per_box: float | None = None) -> Dispersion:
        """Index of dispersion of the final positions."""
    def box_scales(self, per_octave: int = 4, histograms: bool = False) -> dict[str, Any]:
        """Box counting at every scale of the final positions (sandstir.clustering.box_scales)."""
    def pair_correlation(
        self, r_max: float | None = None, bins: int | None = None, r_min: float | None = None
    ) -> dict[str, Any]:
        """g(r) of the final positions (sandstir.clustering.pair_correlation)."""
    def correlation_dimension(self, r_range: tuple[float, float] | None = None) -> dict[str, Any]:
        """D2 of the final positions, or a refusal (sandstir.clustering.correlation_dimension)."""
    def voronoi_areas(self, pdf_bins: int = 50, pdf_max: float = 4.0) -> dict[str, Any]:
        """Periodic Voronoi areas of the final positions (sandstir.clustering.voronoi_areas)."""
    def pm(self, per_box: float | None = None) -> Histogram:
        """Box occupation histogram P(m) of the final positions."""

@final
class _StateKeeper:
    """NumPy base object of state views: keeps the memory they point into alive (internal)."""
