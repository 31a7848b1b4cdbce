"""Mixtures of species from Python (docs/model.md 3.8): scene dicts with a ``species`` list,
the per-species series columns, ``Simulation.species`` and ``RunFile.species``, momentum with
unequal masses, and clear errors."""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np
import pytest

import sandstir


def gas(**collisions: Any) -> dict[str, Any]:
    """Two species without flow or drag (tau = inf): only collisions change velocities."""
    return {
        "particles": {"init": "maxwell"},
        "flow": {"kind": "still"},
        "drag": {"tau": math.inf},
        "collisions": {"model": "maxwell", "tau_c": 0.1, **collisions},
        "run": {"t_end": 0.5, "seed": 2},
        "species": [
            {"name": "light", "count": 3000, "mass": 1.0, "temperature": 2.0},
            {"name": "heavy", "count": 1000, "mass": 5.0, "temperature": 0.5},
        ],
    }


def test_species_are_listed_and_own_their_slots() -> None:
    sim = sandstir.Simulation(gas())
    assert sim.n == 4000, "particles.count is the sum of the species' counts"
    names = [s["name"] for s in sim.species]
    assert names == ["light", "heavy"]
    assert [(s["first"], s["stop"]) for s in sim.species] == [(0, 3000), (3000, 4000)]
    assert sim.species[1]["mass"] == 5.0 and math.isinf(sim.species[1]["tau"])
    sim.run()
    ids = np.asarray(sim.ids)
    assert (ids[:3000] < 3000).all() and (ids[3000:] >= 3000).all(), "slots keep their species"
    assert sandstir.Simulation("paper/fig1a").species == []


def test_series_has_each_species() -> None:
    sim = sandstir.Simulation(gas())
    sim.run()
    s = sim.series
    for name in ["light", "heavy"]:
        for q in ["energy", "temperature", "dispersion"]:
            assert s[f"{q}.{name}"].shape == s["t"].shape, f"{q}.{name}"
    # The initial temperatures are the species' own: a mean of N_s exponential energies of
    # mean T, so within 5 standard errors T/sqrt(N_s) of 2 and 0.5.
    assert abs(s["temperature.light"][0] - 2.0) < 5 * 2.0 / math.sqrt(3000)
    assert abs(s["temperature.heavy"][0] - 0.5) < 5 * 0.5 / math.sqrt(1000)
    # Elastic collisions move energy from the hot light species to the cold heavy one.
    assert s["temperature.light"][-1] < s["temperature.light"][0]
    assert s["temperature.heavy"][-1] > s["temperature.heavy"][0]


def test_momentum_is_conserved_with_the_masses() -> None:
    # sum m v is conserved by every collision; rounding: at most 4 C eps max|m v| after C
    # collisions (docs/model.md T3.7). The sum without the masses is not conserved.
    sim = sandstir.Simulation(gas(restitution=0.7))
    p0 = np.array(sim.momentum)
    v = np.array(sim.velocities)
    unweighted0 = v.sum(axis=0)
    sim.run()
    p1 = np.array(sim.momentum)
    c = sim.collisions
    scale = 5.0 * np.abs(np.array(sim.velocities)).max()
    assert c > 1000
    assert np.abs(p1 - p0).max() <= 4 * c * np.finfo(float).eps * scale
    assert np.abs(np.array(sim.velocities).sum(axis=0) - unweighted0).max() > 1e3 * np.abs(p1 - p0).max()


def test_run_file_keeps_the_species(tmp_path: pathlib.Path) -> None:
    sim = sandstir.Simulation(gas())
    sim.run()
    path = tmp_path / "gas.h5"
    sim.save(path)
    f = sandstir.open(path)
    assert f.species == sim.species
    assert f.attributes["species_names"] == "light,heavy"
    assert f.attributes["species_counts"] == "3000,1000"
    for key, col in sim.series.items():
        np.testing.assert_array_equal(f.series[key], col, err_msg=key)


@pytest.mark.parametrize(
    ("species", "match"),
    [
        ([{"name": "a", "count": 10}], "single"),
        ([{"name": "a", "count": 10}, {"name": "a", "count": 5}], r"species\[1\]\.name"),
        ([{"name": "a", "count": 10, "mass": 0.0}, {"name": "b", "count": 5}], r"species\[0\]\.mass"),
        ([{"name": "a", "count": 10, "tau": 0.0}, {"name": "b", "count": 5}], r"species\[0\]\.tau"),
    ],
)
def test_bad_species_name_the_field(species: list[dict[str, Any]], match: str) -> None:
    scene = gas()
    scene["species"] = species
    with pytest.raises((sandstir.ParameterError, sandstir.InconsistentError), match=match):
        sandstir.Simulation(scene)


def test_plots_colour_the_species(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("matplotlib")
    from sandstir import plot

    sim = sandstir.Simulation(gas())
    sim.run()
    fig = plot.snapshot(sim)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["light (3000)", "heavy (1000)"]
    fig = plot.series(sim)
    assert {line.get_label() for line in fig.axes[1].get_lines()} >= {"light", "heavy"}
    film = plot.animate(sim, frames=3)
    assert film.species is not None and film.species[0] == ["light", "heavy"]
    assert all(k.shape == (4000,) for k in film.species[1])


def test_recorded_clustering_columns_are_per_species_too(tmp_path: pathlib.Path) -> None:
    # analysis.record = ["voronoi_sd"] adds voronoi_sd.NAME per species: at the last record it
    # is the Voronoi sd of that species' own positions, computed here independently through
    # sandstir.clustering on the slots whose ids belong to the species (the same geometry, so
    # equal to rounding of the area sums: 1e-12).
    scene = gas()
    scene["analysis"] = {"record": ["voronoi_sd"]}
    sim = sandstir.Simulation(scene)
    sim.run()
    s = sim.series
    ids = np.asarray(sim.ids)
    x, y = np.asarray(sim.x), np.asarray(sim.y)
    for sp in sim.species:
        sel = (ids >= sp["first"]) & (ids < sp["stop"])
        want = sandstir.clustering.voronoi_areas(x[sel], y[sel], 1.0)["sd"]
        got = s[f"voronoi_sd.{sp['name']}"][-1]
        assert abs(got - want) < 1e-12, (sp["name"], got, want)
    path = tmp_path / "v.h5"
    sim.save(path)
    np.testing.assert_array_equal(sandstir.open(path).series["voronoi_sd.heavy"], s["voronoi_sd.heavy"])


def test_overrides_reach_a_species_by_name_or_index() -> None:
    sim = sandstir.Simulation("mixture/bidisperse", species__coarse__tau=0.5, species__0__mass=2.0)
    assert sim.species[1]["tau"] == 0.5 and sim.species[0]["mass"] == 2.0
    with pytest.raises(sandstir.SceneError, match="no entry `sand`"):
        sandstir.Simulation("mixture/bidisperse", species__sand__tau=0.5)


def test_snapshot_measures_are_stored_per_species(tmp_path: pathlib.Path) -> None:
    # analysis.snapshots = ["voronoi"] in a mixture stores voronoi.NAME per species beside the
    # measure of all particles: the areas of one species' own cells, which tile the box, so
    # they sum to L^2 = 1 (to the rounding of 3000 additions, 1e-12).
    scene = gas()
    scene["analysis"] = {"snapshots": ["voronoi"]}
    sim = sandstir.Simulation(scene)
    sim.run()
    path = tmp_path / "s.h5"
    sim.save(path)
    f = sandstir.open(path)
    c = f.snapshot(len(f.snapshot_times) - 1).clustering
    assert {"voronoi", "voronoi.light", "voronoi.heavy"} <= set(c)
    assert len(c["voronoi.light"]["areas"]) == 3000 and len(c["voronoi.heavy"]["areas"]) == 1000
    for name in ["voronoi", "voronoi.light", "voronoi.heavy"]:
        assert abs(c[name]["areas"].sum() - 1.0) < 1e-12, name
