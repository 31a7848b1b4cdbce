//! Dimension scales and variable attributes: what netCDF clients (xarray with h5netcdf or
//! netCDF4, ncdump) need to see a run file's datasets as variables on named dimensions with
//! coordinates and units, instead of "phony" dimensions (docs/output.md, "Reading with
//! xarray and netCDF").
//!
//! A dimension scale is the HDF5 high-level library's convention (H5DS) that netCDF-4 itself
//! uses: a 1-D dataset marked as the scale of a dimension, and on every dataset that uses it an
//! attribute listing, per axis, the scale it is attached to. The hdf5 crate does not wrap H5DS,
//! so the three calls we need are declared here; the library is built with the `hl` feature
//! of `hdf5-metno-sys` (workspace `Cargo.toml`).
//!
//! A dimension without a coordinate (the slots of `/final`) is netCDF-4's "dimension but not a
//! variable": a scale dataset that is never written (HDF5 allocates chunks at the first write,
//! so it takes no room) whose scale name starts with the sentence netCDF looks for.

use crate::set_str;
use hdf5::{Dataset, Extent, Group};
use hdf5_sys::h5::herr_t;
use hdf5_sys::h5i::hid_t;
use std::ffi::{CString, c_char, c_uint};

unsafe extern "C" {
    fn H5DSset_scale(dsid: hid_t, dimname: *const c_char) -> herr_t;
    fn H5DSattach_scale(did: hid_t, dsid: hid_t, idx: c_uint) -> herr_t;
    fn H5DSdetach_scale(did: hid_t, dsid: hid_t, idx: c_uint) -> herr_t;
    fn H5DSis_attached(did: hid_t, dsid: hid_t, idx: c_uint) -> hdf5_sys::h5::htri_t;
}

/// The name netCDF gives a scale that is a dimension and not a variable (its own files carry
/// the size after it; readers only look at the start).
pub const NOT_A_VARIABLE: &str = "This is a netCDF dimension but not a netCDF variable.";

fn check(code: herr_t, what: &str) -> hdf5::Result<()> {
    if code < 0 { Err(hdf5::Error::from(format!("cannot {what} (H5DS)"))) } else { Ok(()) }
}

/// Marks the 1-D dataset `scale` as the dimension scale called `name`.
pub fn make_scale(scale: &Dataset, name: &str) -> hdf5::Result<()> {
    let c = CString::new(name).map_err(|e| hdf5::Error::from(e.to_string()))?;
    // SAFETY: `scale.id()` is a live dataset identifier (the `Dataset` owns it for the whole
    // call) and `c` a NUL-terminated string that outlives the call; the global HDF5 lock is
    // held, as for every call of the hdf5 crate.
    let code = hdf5::sync::sync(|| unsafe { H5DSset_scale(scale.id(), c.as_ptr()) });
    check(code, &format!("make `{name}` a dimension scale"))
}

/// Attaches the dimension scale `scale` to axis `axis` of `ds`.
pub fn attach(ds: &Dataset, scale: &Dataset, axis: usize) -> hdf5::Result<()> {
    let idx = c_uint::try_from(axis).map_err(|e| hdf5::Error::from(e.to_string()))?;
    // SAFETY: both identifiers are live datasets owned by the caller for the whole call; the
    // global HDF5 lock is held.
    let code = hdf5::sync::sync(|| unsafe { H5DSattach_scale(ds.id(), scale.id(), idx) });
    check(code, "attach a dimension scale")
}

/// Detaches every dimension scale from `ds` (before it is removed: a scale lists the datasets
/// attached to it, and a removed one would stay in that list). sandstir attaches only scales
/// of the group that holds `ds`, so those are the ones tried, axis by axis.
pub fn detach_all(ds: &Dataset) -> hdf5::Result<()> {
    let Some(parent) =
        ds.name().rsplit_once('/').map(|(p, _)| if p.is_empty() { "/".to_owned() } else { p.to_owned() })
    else {
        return Ok(());
    };
    let file = ds.file()?;
    let group = file.group(&parent)?;
    for name in group.member_names()? {
        let Ok(scale) = group.dataset(&name) else { continue };
        if scale.attr("CLASS").is_err() {
            continue;
        }
        for axis in 0..ds.ndim() {
            let idx = c_uint::try_from(axis).map_err(|e| hdf5::Error::from(e.to_string()))?;
            // SAFETY: as in `attach`.
            let attached = hdf5::sync::sync(|| unsafe { H5DSis_attached(ds.id(), scale.id(), idx) });
            if attached > 0 {
                // SAFETY: as in `attach`.
                let code = hdf5::sync::sync(|| unsafe { H5DSdetach_scale(ds.id(), scale.id(), idx) });
                check(code, "detach a dimension scale")?;
            }
        }
    }
    Ok(())
}

/// Attaches `scales[k]` to axis k of `ds`, for every k.
pub fn attach_all(ds: &Dataset, scales: &[&Dataset]) -> hdf5::Result<()> {
    scales.iter().enumerate().try_for_each(|(k, s)| attach(ds, s, k))
}

/// A dimension of `len` entries without coordinate values, named `name` in `group`.
pub fn dimension_only(group: &Group, name: &str, len: usize) -> hdf5::Result<Dataset> {
    // Chunked, so that the never-written dataset holds no storage at all.
    let ds = group.new_dataset::<f32>().chunk(len.clamp(1, 1 << 16)).shape(len).create(name)?;
    make_scale(&ds, &format!("{NOT_A_VARIABLE} {len:>10}"))?;
    Ok(ds)
}

/// A resizable 1-D coordinate variable of type `T`, empty, that is the dimension scale `name`.
pub fn growing_scale<T: hdf5::H5Type>(group: &Group, name: &str) -> hdf5::Result<Dataset> {
    let ds = group.new_dataset::<T>().chunk(1024).shape(Extent::resizable(0)).create(name)?;
    make_scale(&ds, name)?;
    Ok(ds)
}

/// The `units` and `long_name` attributes netCDF clients show (CF conventions).
pub fn describe(ds: &Dataset, units: &str, long_name: &str) -> hdf5::Result<()> {
    set_str(ds, "units", units)?;
    set_str(ds, "long_name", long_name)
}

/// Units and long name of every dataset sandstir writes, by its name (the last part of its
/// path); the one table, so that the writer and `docs/output.md` say the same.
///
/// Units: lengths in the box side L, times in the flow's time unit T, particle mass 1
/// (docs/model.md). "1" is dimensionless (CF).
pub fn units_of(name: &str) -> (&'static str, &'static str) {
    // A mixture's per-species columns (energy.NAME, ...): the units of the quantity, with
    // the species' mass M in the temperature.
    match name.split_once('.').map(|(q, _)| q) {
        Some("energy") => return ("L^2/T^2", "mean squared speed <|v|^2> of one species"),
        Some("temperature") => return ("M L^2/T^2", "granular temperature m <|v - <v>|^2>/2 of one species"),
        Some("dispersion") => return ("1", "index of dispersion D of one species' box counts"),
        _ => {}
    }
    match name {
        "t" => ("T", "time"),
        "step" => ("1", "time step index"),
        "particle" => ("1", "particle id"),
        "component" => ("1", "vector component"),
        "slot" => ("1", "storage slot"),
        "positions" => ("L", "particle position"),
        "velocities" => ("L/T", "particle velocity"),
        "ids" => ("1", "particle id in each slot"),
        "last_collision" => ("T", "time of the particle's last collision"),
        "energy" => ("L^2/T^2", "mean squared speed E = <|v|^2>"),
        "temperature" => ("L^2/T^2", "granular temperature <|v - <v>|^2>/2"),
        "dispersion" => ("1", "index of dispersion D of box counts"),
        "collisions" => ("1", "collisions since t = 0"),
        "dissipated" => ("L^2/T^2", "kinetic energy dissipated by collisions since t = 0"),
        "voronoi_sd" => ("1", "sd of Voronoi cell areas over their mean"),
        "d2" => ("1", "correlation dimension D2"),
        "m" => ("1", "particles in a box"),
        "boxes_with" => ("1", "boxes holding exactly m particles"),
        "fraction" => ("1", "occupation probability P(m)"),
        "poisson" => ("1", "Poisson(N/M) probability of m"),
        "binomial" => ("1", "Binomial(N, 1/M) probability of m"),
        "side" => ("L", "box side"),
        "d" => ("1", "index of dispersion D at this box side"),
        "d_null_sd" => ("1", "sd of D for uniform points"),
        "excess" => ("1", "excess of D over its uniform mean"),
        "excess_null_sd" => ("1", "sd of the excess for uniform points"),
        "r" => ("L", "pair separation (bin centre)"),
        "g" => ("1", "pair correlation g(r)"),
        "error" => ("1", "jackknife error of g(r)"),
        "null_sd" => ("1", "sd of g(r) for uniform points"),
        "areas" => ("L^2", "Voronoi cell area"),
        _ => ("1", ""),
    }
}

/// [`describe`] with the entry of [`units_of`] for the dataset's own name.
pub fn describe_named(ds: &Dataset, name: &str) -> hdf5::Result<()> {
    let (units, long_name) = units_of(name);
    describe(ds, units, if long_name.is_empty() { name } else { long_name })
}
