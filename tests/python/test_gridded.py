"""Gridded flows from NumPy arrays, field files and xarray (docs/gridded.md)."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

import sandstir

# Two cells per side of the unit box, U = 1 (docs/model.md 1.6 with b = 0): psi = (U/k)
# sin(k x) sin(k y), k = 2 pi.
K = 2.0 * math.pi


def cellular_psi(n: int, frames: int = 1) -> dict:
    x = np.arange(n) / n
    psi = np.sin(K * x)[None, :] * np.sin(K * x)[:, None] / K
    if frames == 1:
        return {"x": x, "y": x, "psi": psi}
    # Frames of the same cells with a strength that varies in time, one period of 1.
    t = np.arange(frames) / frames
    stack = (1.0 + 0.5 * np.sin(2.0 * math.pi * t))[:, None, None] * psi[None]
    return {"x": x, "y": x, "psi": stack, "times": t}


def scene(flow: object, **run: float) -> dict:
    return {
        "particles": {"count": 400},
        "flow": flow,
        "drag": {"tau": 0.1},
        "collisions": {"model": "paper", "tau_c": 0.1, "restitution": 0.6},
        "run": {"t_end": 1.0, **run},
    }


def test_arrays_describe_the_field() -> None:
    field = sandstir.GriddedFlow(**cellular_psi(32, frames=8), period=1.0)
    assert field.shape == (8, 32, 32)
    assert field.input == "psi"
    assert field.period == 1.0
    np.testing.assert_array_equal(field.times, np.arange(8) / 8)
    assert len(field.checksum) == 16 and int(field.checksum, 16) >= 0
    assert field.scene == {"kind": "gridded", "checksum": field.checksum, "period": 1.0}
    assert "psi on 32 x 32 nodes, 8 frames, period 1" in repr(field)


def test_arrays_and_the_file_they_save_run_the_same_bits(tmp_path: pathlib.Path) -> None:
    field = sandstir.GriddedFlow(**cellular_psi(32, frames=8), period=1.0)
    path = tmp_path / "cells.h5"
    field.save(path, units=("m", "s"))
    again = sandstir.GriddedFlow.read(path, period=1.0)
    # The file holds the same values, so the same checksum.
    assert again.checksum == field.checksum and again.shape == field.shape
    from_arrays = sandstir.Simulation(scene(field))
    from_file = sandstir.Simulation(scene({"kind": "gridded", "file": str(path), "period": 1.0}))
    from_arrays.run()
    from_file.run()
    assert from_arrays.collisions > 0
    np.testing.assert_array_equal(from_arrays.positions, from_file.positions)
    np.testing.assert_array_equal(from_arrays.velocities, from_file.velocities)


def test_a_scene_file_finds_its_field_beside_it(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sandstir.GriddedFlow(**cellular_psi(16)).save(tmp_path / "steady.h5")
    (tmp_path / "scene.toml").write_text(
        '[particles]\ncount = 50\n[flow]\nkind = "gridded"\nfile = "steady.h5"\n[drag]\ntau = inf\n[run]\nt_end = 0.5\n'
    )
    # From another working directory: the relative path is the scene file's.
    monkeypatch.chdir(pathlib.Path(tmp_path).parent)
    sim = sandstir.Simulation(tmp_path / "scene.toml")
    sim.run()
    assert sim.t == pytest.approx(0.5)
    assert sim.timescales["max_speed"] == pytest.approx(1.0, rel=1e-2)


def test_the_field_replaces_a_bundled_scenes_flow() -> None:
    field = sandstir.GriddedFlow(**cellular_psi(32))
    # tau_c from 0.01 to 0.05 keeps the paper's R below the mean free path in this slower flow.
    sim = sandstir.Simulation("paper/fig1c", flow=field, run__t_end=0.2, collisions__tau_c=0.05)
    # The whole [flow] table is replaced (the sine flow's alpha and period are gone), with the
    # gridded defaults filled in.
    assert sim.scene["flow"] == {
        "kind": "gridded",
        "checksum": field.checksum,
        "file": "",
        "interpolation": "spline",
        "time_interpolation": "linear",
    }
    sim.run()
    assert sim.t == pytest.approx(0.2)


def test_a_saved_run_resumes_bit_for_bit_with_the_field_in_memory(tmp_path: pathlib.Path) -> None:
    field = sandstir.GriddedFlow(**cellular_psi(32, frames=8), period=1.0)
    whole = sandstir.Simulation(scene(field, t_end=1.0))
    whole.run()
    half = sandstir.Simulation(scene(field, t_end=0.5))
    half.run()
    half.save(tmp_path / "half.h5")
    run = sandstir.open(tmp_path / "half.h5")
    assert run.attributes["flow_checksum"] == field.checksum
    rest = sandstir.Simulation.load(tmp_path / "half.h5", run__t_end=1.0)
    rest.run()
    assert rest.steps == whole.steps
    order = np.argsort(rest.ids)
    np.testing.assert_array_equal(rest.positions[order], whole.positions[np.argsort(whole.ids)])


@pytest.mark.parametrize(
    ("frames", "change", "words"),
    [
        (1, lambda a: a["psi"].__setitem__((3, 5), np.nan), ["NaN", "psi[0, 3, 5]"]),
        (1, lambda a: a.__setitem__("x", a["x"] ** 1.2), ["x", "uniform"]),
        (4, lambda a: a.__setitem__("times", a["times"][::-1].copy()), ["time[1]", "increase strictly"]),
    ],
)
def test_bad_arrays_raise_field_errors_naming_them(frames: int, change, words: list[str]) -> None:
    arrays = cellular_psi(16, frames=frames)
    change(arrays)
    with pytest.raises(sandstir.FieldError) as e:
        sandstir.GriddedFlow(**arrays)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_mismatched_shapes_raise_value_errors() -> None:
    arrays = cellular_psi(16)
    with pytest.raises(ValueError, match="x has 15"):
        sandstir.GriddedFlow(**{**arrays, "x": arrays["x"][:-1]})
    with pytest.raises(ValueError, match="u has shape"):
        sandstir.GriddedFlow(x=arrays["x"], y=arrays["y"], u=arrays["psi"], v=arrays["psi"][:, :8])
    with pytest.raises(TypeError, match="either psi"):
        sandstir.GriddedFlow(x=arrays["x"], y=arrays["y"], u=arrays["psi"])
    with pytest.raises(ValueError, match="need their times"):
        sandstir.GriddedFlow(x=arrays["x"], y=arrays["y"], psi=np.stack([arrays["psi"]] * 2))


def test_a_period_the_frames_cannot_repeat_with_is_refused() -> None:
    # Frames at 0, 1/4, 1/2, 3/4: the period must exceed 3/4.
    arrays = cellular_psi(16, frames=4)
    for bad in (0.5, 0.75, -1.0, math.inf):
        with pytest.raises(sandstir.ParameterError, match="period"):
            sandstir.GriddedFlow(**arrays, period=bad)
    with pytest.raises(sandstir.ParameterError, match="one frame"):
        sandstir.GriddedFlow(**cellular_psi(16), period=1.0)
    assert sandstir.GriddedFlow(**arrays, period=0.8).period == 0.8


def test_a_field_that_does_not_fit_the_box_is_refused() -> None:
    # 16 nodes 1/16 apart span the unit box; a box of side 2 does not hold them.
    field = sandstir.GriddedFlow(**cellular_psi(16))
    with pytest.raises(sandstir.SandstirError, match="box") as e:
        sandstir.Simulation(scene(field), box__length=2.0)
    assert isinstance(e.value, ValueError)


def test_a_missing_file_is_named(tmp_path: pathlib.Path) -> None:
    with pytest.raises(sandstir.FieldError, match="no-such.h5"):
        sandstir.GriddedFlow.read(tmp_path / "no-such.h5")
    with pytest.raises(sandstir.SandstirError, match="no-such.h5"):
        sandstir.Simulation(scene({"kind": "gridded", "file": str(tmp_path / "no-such.h5")}))


def test_an_xarray_dataset_in_any_dimension_order() -> None:
    xr = pytest.importorskip("xarray")
    arrays = cellular_psi(16, frames=4)
    ds = xr.Dataset(
        {"psi": (("time", "y", "x"), arrays["psi"])},
        coords={"time": arrays["times"], "y": arrays["y"], "x": arrays["x"]},
    )
    direct = sandstir.GriddedFlow(**arrays)
    assert sandstir.GriddedFlow.from_xarray(ds).checksum == direct.checksum
    # The same values stored (x, time, y) are transposed back.
    swapped = ds.transpose("x", "time", "y")
    assert sandstir.GriddedFlow.from_xarray(swapped, period=1.0).checksum == direct.checksum
    dated = ds.assign_coords(time=np.array(["2026-01-01T00", "2026-01-01T01", "2026-01-01T02", "2026-01-01T03"], dtype="datetime64[ns]"))
    with pytest.raises(sandstir.FieldError, match="datetime64"):
        sandstir.GriddedFlow.from_xarray(dated)
    with pytest.raises(sandstir.FieldError, match="neither"):
        sandstir.GriddedFlow.from_xarray(ds.rename({"psi": "w"}))


@pytest.mark.parametrize("engine", ["h5netcdf", "netcdf4"])
def test_a_netcdf_file_written_by_xarray_is_read_as_it_is(tmp_path: pathlib.Path, engine: str) -> None:
    xr = pytest.importorskip("xarray")
    pytest.importorskip({"h5netcdf": "h5netcdf", "netcdf4": "netCDF4"}[engine])
    arrays = cellular_psi(16, frames=4)
    ds = xr.Dataset(
        {"psi": (("time", "y", "x"), arrays["psi"])},
        coords={"time": arrays["times"], "y": arrays["y"], "x": arrays["x"]},
    )
    # xarray writes a NaN _FillValue for floats, which no value equals: nothing is refused.
    ds.to_netcdf(tmp_path / "field.nc", engine=engine)
    field = sandstir.GriddedFlow.read(tmp_path / "field.nc", period=1.0)
    assert field.checksum == sandstir.GriddedFlow(**arrays).checksum
    sim = sandstir.Simulation(scene({"kind": "gridded", "file": str(tmp_path / "field.nc"), "period": 1.0}))
    sim.run()
    assert sim.collisions > 0
