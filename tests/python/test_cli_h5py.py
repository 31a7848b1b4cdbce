"""A file written by `sandstir run` reads back with h5py, with the layout of docs/output.md.

The binary is taken from $SANDSTIR_BIN (scripts/test.sh sets it after the Rust tests built it),
else from target/debug/sandstir.
"""

import subprocess
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import h5py
from conftest import sandstir_binary



def binary() -> Path:
    return sandstir_binary()


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("h5py")
    out = d / "fig1d.h5"
    subprocess.run(
        [binary(), "run", "paper/fig1d", "--out", out, "--quiet",
         "--set", "run.t_end=0.5", "--set", "output.velocities=true"],
        check=True, capture_output=True,
    )
    return out


def test_layout_and_shapes(run_file):
    with h5py.File(run_file, "r") as f:
        assert f.attrs["sandstir_format"] == 2
        assert f.attrs["complete"] == 1
        n = int(f.attrs["particles"])
        assert n == 200
        lengths = {k: f["series"][k].shape for k in
                   ["t", "energy", "temperature", "dispersion", "collisions", "dissipated"]}
        assert len(set(lengths.values())) == 1, lengths
        t = f["series/t"][:]
        assert t[0] == 0.0 and np.all(np.diff(t) > 0)
        assert np.isclose(t[-1], f.attrs["t_reached"])
        snaps = sorted(k for k in f["snapshots"] if k.isdigit())
        assert snaps[0] == "0000" and len(snaps) >= 2
        stacked = f["snapshots/positions"]
        assert stacked.shape == (len(snaps), n, 2) and stacked.is_virtual
        for i, name in enumerate(snaps):
            g = f["snapshots"][name]
            pos = g["positions"][:]
            assert pos.shape == (n, 2) and g["velocities"].shape == (n, 2)
            assert np.all((pos >= 0) & (pos < f.attrs["box_length"]))
            assert g["positions"].chunks is not None and g["positions"].compression == "gzip"
            # The stacked arrays are the groups' arrays, row by row.
            assert np.array_equal(stacked[i], pos)
            assert np.array_equal(f["snapshots/velocities"][i], g["velocities"][:])
            assert f["snapshots/t"][i] == g.attrs["t"] and f["snapshots/step"][i] == g.attrs["step"]
            xyz = g["velocity_xyz"][:]
            assert xyz.shape == (n, 3) and np.array_equal(xyz[:, :2], g["velocities"][:]) and not xyz[:, 2].any()
        assert np.array_equal(f["snapshots/particle"][:], np.arange(n))
        fin = f["final"]
        assert sorted(fin["ids"][:].tolist()) == list(range(n))
        assert fin.attrs["step"] == f.attrs["steps"]


def test_pm_and_references(run_file):
    with h5py.File(run_file, "r") as f:
        pm = f["pm"]
        frac = pm["fraction"][:]
        assert np.isclose(frac.sum(), 1.0)
        assert np.array_equal(pm["m"][:], np.arange(len(frac)))
        assert pm["boxes_with"][:].sum() == pm.attrs["boxes"] == pm.attrs["kx"] * pm.attrs["ky"]
        # The references are pmfs of mean N/M; over 0..max m they hold most of their mass.
        m = pm["m"][:]
        assert 0.5 < pm["poisson"][:].sum() <= 1.0 + 1e-12
        assert np.isclose((frac * m).sum(), pm.attrs["mean_per_box"])


def test_scene_text_and_typed_attributes_agree(run_file):
    with h5py.File(run_file, "r") as f:
        scene = tomllib.loads(f.attrs["scene_toml"])
        typed = f["scene"].attrs
        assert typed["collisions.restitution"] == scene["collisions"]["restitution"] == 0.1
        assert typed["particles.count"] == scene["particles"]["count"] == 200
        assert typed["flow.kind"] == "sine"
        # Booleans as u8 (netCDF keeps those; it drops the enum type h5py gives bool).
        assert typed["output.velocities"].dtype == np.uint8 and typed["output.velocities"] == 1
        assert scene["run"]["t_end"] == 0.5
        assert f.attrs["amplitude"] == "paper"


def test_xdmf_sidecar_points_into_the_file(run_file):
    xmf = run_file.with_suffix(".xmf").read_text()
    grids = ET.fromstring(xmf).findall("./Domain/Grid/Grid")
    with h5py.File(run_file, "r") as f:
        names = sorted(k for k in f["snapshots"] if k.isdigit())
        assert len(grids) == len(names)
        for grid, name in zip(grids, names):
            item = grid.find("./Geometry/DataItem")
            assert item.text.strip() == f"{run_file.name}:/snapshots/{name}/positions"
            assert float(grid.find("Time").get("Value")) == f["snapshots"][name].attrs["t"]
            # Connectivity (without it ParaView's Xdmf3 readers load no cells) and a
            # 3-component velocity.
            conn = grid.find("./Topology/DataItem")
            assert conn.text.strip() == f"{run_file.name}:/snapshots/particle"
            vel = grid.find("./Attribute[@Name='velocity']/DataItem")
            assert vel.get("Dimensions") == f"{f.attrs['particles']} 3"
            assert vel.text.strip() == f"{run_file.name}:/snapshots/{name}/velocity_xyz"


@pytest.fixture(scope="module")
def clustering_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("h5py-clustering") / "c.h5"
    subprocess.run(
        [binary(), "run", "paper/fig1d", "--out", out, "--quiet", "--set", "run.t_end=0.2",
         "--set", 'analysis.snapshots=["scales", "pair_correlation", "correlation_dimension", "voronoi"]',
         "--set", 'analysis.record=["voronoi_sd", "d2"]'],
        check=True, capture_output=True,
    )
    return out


@pytest.mark.parametrize("which", ["run_file", "clustering_file"])
def test_every_dataset_has_units_and_a_long_name(which, request):
    path = request.getfixturevalue(which)
    missing = []
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and not ({"units", "long_name"} <= set(obj.attrs)):
                # netCDF's "dimension but not a variable" scales are not variables.
                scale = obj.attrs.get("NAME", b"")
                scale = scale.decode() if isinstance(scale, bytes) else str(scale)
                if not scale.startswith("This is a netCDF dimension but not a netCDF variable"):
                    missing.append(name)
        f.visititems(visit)
    assert missing == []
