"""sandstir.plot returns matplotlib figures."""

from __future__ import annotations

from typing import Any

import pytest

import sandstir

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure  # noqa: E402

from sandstir import plot  # noqa: E402


def test_figures(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    sim.run(0.2)
    for fig in (plot.snapshot(sim), plot.pm(sim), plot.pm(sim, log=False, per_box=10), plot.series(sim)):
        assert isinstance(fig, Figure)
        assert fig.axes
    snap = plot.snapshot(sim)
    (ax,) = snap.axes
    assert ax.get_xlim() == (0.0, 1.0)
    assert len(ax.collections[0].get_offsets()) == sim.n


def test_into_existing_axes(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    fig = Figure()
    a, b = fig.subplots(1, 2)
    assert plot.snapshot(sim, ax=a) is fig
    assert plot.pm(sim, ax=b) is fig
