"""Figures of a simulation or a run file with matplotlib (``pip install sandstir[plot]``).

Each function takes a :class:`~sandstir.Simulation`, an open :class:`~sandstir.RunFile`, or
the path of an HDF5 run file (the output of ``sandstir run`` or :meth:`Simulation.save`, read
by the Rust reader: h5py is not needed). A file is drawn at its final state, like the CLI's
``sandstir plot``; :func:`snapshot` can also pick the stored snapshot nearest a time.

Each function returns a :class:`matplotlib.figure.Figure` built without pyplot, so it works
headless and in notebooks alike (a returned figure displays itself in Jupyter); save it with
``fig.savefig(path)``. Pass ``ax`` to draw into an existing axes instead (the figure of that
axes is returned).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from sandstir._core import RunFile, Simulation, open as open_run

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sandstir.sweeps import SweepResult

__all__ = ["snapshot", "pm", "series", "phase_profile", "phase", "clustering", "animate", "Animation", "Source"]

#: What the functions draw: a simulation, an open run file, or a run file's path.
Source: TypeAlias = Simulation | RunFile | str | os.PathLike[str]


def _resolve(source: Source) -> Simulation | RunFile:
    if isinstance(source, (Simulation, RunFile)):
        return source
    if isinstance(source, (str, os.PathLike)):
        return open_run(source)
    raise TypeError(
        f"expected a Simulation, a RunFile or the path of a run file, not {type(source).__name__}"
    )


def _figure(ax: Axes | None, **kwargs: Any) -> tuple[Figure, Axes]:
    if ax is not None:
        fig = ax.get_figure()
        if fig is None:
            raise ValueError("ax does not belong to a figure")
        return fig, ax  # type: ignore[return-value]
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
    fig = Figure(layout="constrained", **kwargs)
    _show_in_notebooks()
    return fig, fig.add_subplot()


_registered = False


def _show_in_notebooks() -> None:
    """Makes IPython draw returned figures as PNG images. IPython does that by itself only once
    pyplot's inline backend is active, and these figures are built without pyplot, so in a
    fresh kernel they would show as ``<Figure size ...>``."""
    global _registered
    if _registered:
        return
    _registered = True
    try:
        from IPython import get_ipython  # type: ignore[import-not-found, unused-ignore]
    except ImportError:
        return
    shell: Any = get_ipython()  # type: ignore[no-untyped-call, unused-ignore]
    if shell is None:
        return
    import io

    from matplotlib.figure import Figure

    def png(fig: Figure) -> bytes:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
        return buf.getvalue()

    shell.display_formatter.formatters["image/png"].for_type(Figure, png)


def _length(sim: Simulation | RunFile) -> float:
    return float(sim.scene["box"]["length"])


def _species(sim: Simulation | RunFile) -> list[tuple[str, int, int]]:
    """(name, first id, last id + 1) of each species of a mixture, in the scene's order
    (particles are numbered species by species); empty for a scene of one kind."""
    out: list[tuple[str, int, int]] = []
    first = 0
    for s in sim.scene.get("species", []):
        out.append((str(s["name"]), first, first + int(s["count"])))
        first += int(s["count"])
    return out


def _kinds(species: list[tuple[str, int, int]], ids: np.ndarray) -> np.ndarray:
    """The species index of each particle id."""
    stops = np.array([b for _, _, b in species])
    return np.searchsorted(stops, np.asarray(ids), side="right")


def snapshot(
    source: Source, *, t: float | None = None, ax: Axes | None = None, size: float = 2.0
) -> Figure:
    """The particle positions in the periodic box: a simulation's at the current time; a run
    file's at its final state, or, given ``t``, those of its stored snapshot nearest ``t``
    (as ``sandstir plot --times``)."""
    sim = _resolve(source)
    fig, ax = _figure(ax, figsize=(5, 5))
    length = _length(sim)
    if t is None:
        x, y, time = sim.x, sim.y, sim.t
    elif isinstance(sim, RunFile):
        times = sim.snapshot_times
        if times.size == 0:
            raise ValueError(f"{sim.path} holds no snapshot of the positions")
        snap = sim.snapshot(int(np.argmin(np.abs(times - t))))
        x, y, time = snap.positions[:, 0], snap.positions[:, 1], snap.t
    else:
        raise ValueError("t picks a snapshot of a run file; a Simulation is drawn at its current time")
    species = _species(sim)
    if species:
        # A mixture: one colour per species (the rows of a snapshot are in id order, the final
        # state's slots carry their ids).
        kinds = _kinds(species, np.arange(len(x)) if t is not None else sim.ids)
        for k, (name, _, _) in enumerate(species):
            sel = kinds == k
            ax.scatter(x[sel], y[sel], s=size, color=f"C{k}", linewidths=0, label=f"{name} ({int(sel.sum())})")
        ax.legend(loc="upper right", markerscale=4, fontsize="small")
    else:
        ax.scatter(x, y, s=size, c="k", linewidths=0)
    ax.set_xlim(0, length)
    ax.set_ylim(0, length)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{sim.source}: t = {time:.4g}, N = {sim.n}")
    return fig


def pm(source: Source, *, ax: Axes | None = None, per_box: float | None = None, log: bool = True) -> Figure:
    """The box occupation histogram P(m) of the current (or final) positions, with the
    Poisson law of uniformly scattered particles for reference."""
    sim = _resolve(source)
    fig, ax = _figure(ax, figsize=(5, 4))
    h = sim.pm(per_box)
    occupied = h.fraction > 0
    ax.plot(h.m[occupied], h.fraction[occupied], "o", label="simulation")
    ax.plot(h.m, h.poisson, "-", label=f"Poisson({h.mean_per_box:.3g})")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("m (particles in a box)")
    ax.set_ylabel("P(m)")
    d = sim.dispersion(per_box)
    ax.set_title(f"{sim.source}: t = {sim.t:.4g}, D = {d.d:.3g}, M = {h.boxes}")
    ax.legend()
    return fig


def series(source: Source) -> Figure:
    """The recorded time series: the energy E = <|v|^2> (log scale) and the index of
    dispersion D, with the band 1 +- 2 sd of uniformly scattered particles; for a mixture,
    each species' E and D as well, in the colours of :func:`snapshot`."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
    sim = _resolve(source)
    s = sim.series
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax_e, ax_d = fig.subplots(2, 1, sharex=True)
    energy = s["energy"]
    species = _species(sim)
    ax_e.plot(s["t"], energy, color="k" if species else None, label="all")
    ax_d.plot(s["t"], s["dispersion"], color="k" if species else None, label="all")
    for k, (name, _, _) in enumerate(species):
        ax_e.plot(s["t"], s[f"energy.{name}"], color=f"C{k}", label=name)
        ax_d.plot(s["t"], s[f"dispersion.{name}"], color=f"C{k}", label=name)
    if species:
        ax_e.legend(fontsize="small")
    if np.all(energy > 0):
        ax_e.set_yscale("log")
    ax_e.set_ylabel("E = <|v|²>")
    ax_e.set_title(sim.source)
    boxes = sim.box_counts().size
    if boxes > 1 and sim.n > 0:
        sd = math.sqrt(2.0 * (1.0 - 1.0 / sim.n) / (boxes - 1))
        ax_d.axhspan(1 - 2 * sd, 1 + 2 * sd, color="0.85", label="uniform, ±2 sd")
        ax_d.legend()
    ax_d.set_xlabel("t")
    ax_d.set_ylabel("D")
    return fig


def clustering(source: Source) -> Figure:
    """The clustering suite of docs/model.md 7.2 in three panels: D(l) and the deviation from
    Poisson against box side (with the uniform band), g(r) with its jackknife error and D2 (or
    the refusal), and the PDF of the normalised Voronoi areas beside the random-point law."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
    sim = _resolve(source)
    scales = sim.box_scales()
    g = sim.pair_correlation()
    d2 = sim.correlation_dimension()
    vor = sim.voronoi_areas()
    fig = Figure(figsize=(13, 4), layout="constrained")
    ax_d, ax_g, ax_v = fig.subplots(1, 3)
    side = scales["side"]
    ax_d.fill_between(side, 1 - 2 * scales["d_null_sd"], 1 + 2 * scales["d_null_sd"], color="0.85", label="uniform, ±2 sd")
    ax_d.plot(side, scales["d"], "o-", ms=3, label="D(l)")
    ax_d.set_xscale("log")
    ax_d.set_yscale("log")
    ax_d.set_xlabel("box side l")
    ax_d.set_ylabel("index of dispersion D")
    ax_x = ax_d.twinx()
    ax_x.plot(side, scales["excess"], "s--", ms=3, color="C1", label="(σ - √λ)/λ")
    ax_x.set_ylabel("deviation from Poisson (σ - √λ)/λ", color="C1")
    ax_d.legend(loc="upper left")
    ax_d.set_title(f"{sim.source}: box counting, t = {sim.t:g}")
    ax_g.errorbar(g["r"], g["g"], yerr=g["error"], fmt=".", ms=3, label="g(r)")
    ax_g.axhline(1.0, color="0.5", lw=0.8)
    ax_g.set_xlabel("r")
    ax_g.set_ylabel("pair correlation g(r)")
    if d2["d2"] is not None:
        ax_g.set_title(f"D2 = {d2['d2']:.3f} ± {d2['d2_error']:.3f} (r < {d2['fit_r_max']:.3g})")
    else:
        ax_g.set_title("D2: no power law at small r", fontsize="medium")
    if np.all(g["g"] > 0):
        ax_g.set_yscale("log")
    ax_v.stairs(vor["pdf"], vor["pdf_edges"], label=f"measured, sd {vor['sd']:.3f} ± {vor['sd_error']:.3f}")
    ax_v.plot(vor["pdf_centres"], vor["random_pdf"], color="0.4", ls="--", label=f"random points, sd {vor['sd_random']:.3f}")
    ax_v.set_xlabel("Voronoi area / mean")
    ax_v.set_ylabel("PDF")
    ax_v.legend()
    ax_v.set_title("Voronoi cells")
    return fig


def _period(sim: Simulation | RunFile) -> float | None:
    """The flow period when the flow is periodic in time (docs/model.md 7.1), else None."""
    from sandstir import stats

    return stats.flow_period(sim.scene)


def phase_profile(source: Source) -> Figure:
    """E and D (and the clustering columns the scene records, ``analysis.record``) over the
    phase of a periodic flow in the steady state (docs/model.md 7.1): the
    bin means with one-standard-error bars over whole periods, the phase-uniform average (grey
    line) and the stroboscopic value at phase 0 (orange point), as
    :func:`sandstir.stats.phase_profile` computes them. Raises ValueError for a steady flow or
    a series without a whole steady period."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("sandstir.plot needs matplotlib: pip install 'sandstir[plot]'") from e
    from sandstir import stats

    sim = _resolve(source)
    period = _period(sim)
    if period is None:
        raise ValueError(f"{sim.source}: the flow is not periodic in time, so there is no phase to plot")
    s = sim.series
    # The clustering columns the scene records (analysis.record) get a panel each.
    panels = [("energy", "E = <|v|²>"), ("dispersion", "D")]
    panels += [(k, label) for k, label in (("voronoi_sd", "Voronoi sd"), ("d2", "D2")) if k in s]
    fig = Figure(figsize=(6, 3 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True)
    for ax, (key, label) in zip(axes, panels):
        p = stats.phase_profile(s, period, key=key)
        ax.errorbar(p.phase, p.mean, yerr=np.nan_to_num(p.se), lw=1.5, capsize=0, label=f"{len(p.phase)} phase bins")
        ax.axhline(p.uniform.mean, color="0.5", lw=1, label=f"phase-uniform average {p.uniform}")
        ax.plot([0.0], [p.stroboscopic.mean], "o", color="tab:orange", label=f"stroboscopic (phase 0) {p.stroboscopic}")
        ax.set_ylabel(label)
        ax.legend(fontsize="small")
    axes[0].set_title(f"{sim.source}: T = {period:g}, {p.periods} periods from t = {p.start:g}")
    axes[-1].set_xlabel("phase t/T mod 1 (0: a switch of the sine flow)")
    return fig


def _edges(values: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around sorted centres: midpoints (geometric ones on a log axis)."""
    v = np.log(values) if log else values.astype(float)
    mid = (v[1:] + v[:-1]) / 2
    e = np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))
    return np.exp(e) if log else e


def phase(
    source: SweepResult | str | os.PathLike[str],
    x: str | None = None,
    y: str | None = None,
    *,
    ax: Axes | None = None,
) -> Figure:
    """The phase diagram of a 2D sweep: the index of dispersion D (steady-state mean, averaged
    over seeds) as a colour map over two axes.

    ``source`` is a :class:`sandstir.sweeps.SweepResult` or a sweep directory. ``x`` and ``y``
    name the axes (default: the first two with more than one value; any other axis must hold a
    single value). The colour scale is logarithmic and centred on the null level D = 1 (white:
    as uniform as independent grains; red: clustered; blue: more regular than random); the
    black line is D = 1 + 3 sd, the clustering threshold of one snapshot of N uniform grains.
    A log-range axis (or a list of positive values spanning a factor of 20 or more) is drawn on
    a log scale. Cells where a run failed are hatched (blank if
    every seed failed); cells not yet run are blank.
    """
    from matplotlib import colors
    from matplotlib.patches import Rectangle

    from sandstir import sweeps

    result = source if isinstance(source, sweeps.SweepResult) else sweeps.load(source)
    ds = result.to_xarray()
    axes = {a.key: a for a in result.axes}
    several = [k for k, a in axes.items() if len(a.values) > 1]
    for name, key in (("x", x), ("y", y)):
        if key is not None and key not in axes:
            raise ValueError(f"{name} = {key!r} is not an axis of the sweep ({', '.join(axes) or 'none'})")
    if x is None:
        x = next((k for k in several if k != y), None)
    if y is None:
        y = next((k for k in several if k != x), None)
    if x is None or y is None or x == y:
        raise ValueError(
            f"a phase diagram needs two axes with several values; this sweep has {len(several)} "
            f"({', '.join(several) or 'none'})"
        )
    others = [k for k in several if k not in (x, y)]
    if others:
        raise ValueError(f"the sweep has more than two axes with several values ({', '.join(several)}): "
                         "pick x and y and sweep the others one value at a time")
    ds = ds.squeeze([k for k in axes if k not in (x, y)], drop=True).transpose(y, x, "seed")
    done = (ds["status"] == "done").to_numpy()
    failed = (ds["status"] == "failed").to_numpy().any(axis=-1)
    d_all = np.where(done, ds["dispersion"].to_numpy().astype(float), np.nan)
    counts = done.sum(axis=-1)
    with np.errstate(invalid="ignore"):
        d = np.where(counts > 0, np.nansum(np.nan_to_num(d_all), axis=-1) / np.maximum(counts, 1), np.nan)

    fig, ax = _figure(ax, figsize=(6, 5))
    centres: dict[str, np.ndarray] = {}
    for key, set_ticks, set_scale in ((x, ax.set_xticks, ax.set_xscale), (y, ax.set_yticks, ax.set_yscale)):
        vals = np.asarray(axes[key].values)
        numeric = vals.dtype.kind in "iuf" and vals.size > 1
        if numeric and np.all(np.diff(vals.astype(float)) > 0):
            fv = vals.astype(float)
            # A log-range axis, or a list spanning more than a decade and a quarter of positive
            # values (a linear axis would squeeze all but the last cells into a sliver).
            log = axes[key].log or bool(fv[0] > 0 and fv[-1] / fv[0] >= 20)
            centres[key] = fv
            if log:
                set_scale("log")
        else:
            centres[key] = np.arange(vals.size, dtype=float)
            log = False
            set_ticks(centres[key], [str(v) for v in vals])
        centres[key + "/edges"] = _edges(centres[key], log)
    xe, ye = centres[x + "/edges"], centres[y + "/edges"]
    finite = d[np.isfinite(d) & (d > 0)]
    span = float(np.max(np.abs(np.log10(finite)))) if finite.size else 1.0
    span = max(span, 0.05)
    norm = colors.LogNorm(vmin=10**-span, vmax=10**span)
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(d), cmap="RdBu_r", norm=norm)
    cbar = fig.colorbar(mesh, ax=ax)
    cbar.set_label("D (1: uniform, > 1: clustered)")
    cbar.ax.axhline(1.0, color="k", linewidth=1)
    sd = ds["dispersion_sd_null"].to_numpy().astype(float)
    sd = sd[np.isfinite(sd)]
    if sd.size and finite.size and d.shape[0] > 1 and d.shape[1] > 1:
        level = 1.0 + 3.0 * float(np.median(sd))
        if np.nanmin(d) < level < np.nanmax(d):
            xx, yy = np.meshgrid(centres[x], centres[y])
            ax.contour(xx, yy, np.ma.masked_invalid(d), levels=[level], colors="k", linewidths=1.5)
            cbar.ax.axhline(level, color="k", linestyle="--", linewidth=1)
    for iy, ix in zip(*np.nonzero(failed)):
        ax.add_patch(Rectangle((xe[ix], ye[iy]), xe[ix + 1] - xe[ix], ye[iy + 1] - ye[iy],
                               fill=False, hatch="xx", edgecolor="0.3", linewidth=0))
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    base = result.meta.get("base")
    label = base if isinstance(base, str) else "sweep"
    seeds = len(result.seeds)
    ax.set_title(f"{label}: D, mean over {seeds} seed{'s' if seeds != 1 else ''}"
                 + (" (hatched: failed)" if failed.any() else ""))
    return fig


class Animation:
    """A film of particle positions, made by :func:`animate`. In a notebook it shows itself
    as an inline HTML player (matplotlib's JavaScript animation: no ffmpeg needed);
    :meth:`save` writes a GIF (Pillow, which matplotlib depends on) or an MP4 (ffmpeg)."""

    def __init__(
        self,
        frames: list[tuple[float, float, np.ndarray, np.ndarray | None]],
        length: float,
        title: str,
        fps: int,
        species: tuple[list[str], list[np.ndarray]] | None = None,
    ) -> None:
        self.frames = frames
        self.length = length
        self.title = title
        self.fps = fps
        # For a mixture: the species' names and, per frame, each particle's species index;
        # the particles are then coloured by species instead of speed.
        self.species = species

    def __len__(self) -> int:
        return len(self.frames)

    def _animation(self) -> Any:
        from matplotlib.animation import FuncAnimation

        fig, ax = _figure(None, figsize=(5, 5.4))
        ax.set_xlim(0, self.length)
        ax.set_ylim(0, self.length)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        speeds = [f[3] for f in self.frames if f[3] is not None]
        top = max((float(s.max()) for s in speeds if s.size), default=0.0)
        _, _, xy0, s0 = self.frames[0]
        if self.species:
            from matplotlib.colors import ListedColormap
            from matplotlib.lines import Line2D

            names, kinds = self.species
            palette = ListedColormap([f"C{k}" for k in range(len(names))])
            s0 = kinds[0]
            dots = ax.scatter(
                xy0[:, 0], xy0[:, 1], s=2.0, linewidths=0, c=s0, cmap=palette, vmin=-0.5, vmax=len(names) - 0.5
            )
            handles = [Line2D([], [], ls="", marker="o", color=f"C{k}", label=n) for k, n in enumerate(names)]
            ax.legend(handles=handles, loc="upper right", fontsize="small")
            colour = False
        else:
            colour = top > 0 and s0 is not None
            dots = ax.scatter(
                xy0[:, 0], xy0[:, 1], s=2.0, linewidths=0,
                c=s0 if colour else "k", cmap="viridis" if colour else None, vmin=0, vmax=top if colour else None,
            )
        if colour:
            fig.colorbar(dots, ax=ax, label="speed", shrink=0.8)
        title = ax.set_title("")

        def draw(i: int) -> Any:
            t, d, xy, sp = self.frames[i]
            dots.set_offsets(xy)
            if self.species:
                dots.set_array(self.species[1][i])
            elif colour and sp is not None:
                dots.set_array(sp)
            title.set_text(f"{self.title}\nt = {t:.4g}   D = {d:.3g}")
            return (dots, title)

        draw(0)
        return FuncAnimation(fig, draw, frames=len(self.frames), interval=1000 / self.fps, blit=False)

    def to_html(self) -> str:
        """The film as a self-contained HTML player."""
        return str(self._animation().to_jshtml(fps=self.fps, default_mode="loop"))

    def _repr_html_(self) -> str:
        return self.to_html()

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the film to ``path``: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg on the PATH)."""
        p = os.fspath(path)
        ext = os.path.splitext(p)[1].lower()
        if ext == ".gif":
            writer = "pillow"
        elif ext == ".mp4":
            import shutil

            if shutil.which("ffmpeg") is None:
                raise ValueError(f"{p}: MP4 needs ffmpeg on the PATH; save a .gif instead")
            writer = "ffmpeg"
        else:
            raise ValueError(f"{p}: the film must end in .gif or .mp4")
        self._animation().save(p, writer=writer, fps=self.fps)


def animate(
    source: Source,
    *,
    frames: int = 50,
    every: float | None = None,
    fps: int = 10,
) -> Animation:
    """A film of the particle positions, coloured by species in a mixture or else by speed
    when velocities exist, with t and the index of dispersion D on each frame.

    A run file (or its path) gives one frame per stored snapshot (store more with a smaller
    ``output.snapshot_every``). A :class:`~sandstir.Simulation` is advanced: ``frames``
    frames, ``every`` time units apart (default: the rest of the run up to ``run.t_end``,
    split evenly; at least one step each), starting with its current state.
    """
    if not 1 <= fps <= 60:
        raise ValueError(f"fps = {fps} is out of range (1 to 60 frames per second)")
    sim = _resolve(source)
    out: list[tuple[float, float, np.ndarray, np.ndarray | None]] = []
    species = _species(sim)
    kinds: list[np.ndarray] = []

    def speed(v: np.ndarray | None) -> np.ndarray | None:
        return None if v is None else np.hypot(v[:, 0], v[:, 1])

    def current(s: Simulation) -> tuple[float, float, np.ndarray, np.ndarray | None]:
        # Copies: the simulation's arrays are views that the next step overwrites.
        if species:
            kinds.append(_kinds(species, np.array(s.ids)))
        return (s.t, s.dispersion().d, np.array(s.positions), speed(s.velocities))

    if isinstance(sim, RunFile):
        for i in range(len(sim.snapshot_times)):
            snap = sim.snapshot(i)
            out.append((snap.t, snap.dispersion, snap.positions, speed(snap.velocities)))
            if species:
                kinds.append(_kinds(species, np.arange(len(snap.positions))))
        if not out:
            raise ValueError(f"{sim.path} holds no stored snapshots to animate")
    else:
        if frames < 1:
            raise ValueError(f"frames = {frames} is out of range (1 or more)")
        gap = every if every is not None else max(float(sim.scene["run"]["t_end"]) - sim.t, 0.0) / max(frames - 1, 1)
        if gap < 0 or not math.isfinite(gap):
            raise ValueError(f"every = {every} is out of range (a time > 0)")
        out.append(current(sim))
        for _ in range(frames - 1):
            if gap > 0:
                sim.run(sim.t + gap)
            else:
                sim.step()
            out.append(current(sim))
    names = [name for name, _, _ in species]
    return Animation(out, _length(sim), str(sim.source), fps, (names, kinds) if species else None)
