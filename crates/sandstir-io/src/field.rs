//! Field files for gridded flows (docs/gridded.md): the reader the front ends install in the
//! core ([`install`]), and a writer of the same layout ([`write()`]).
//!
//! **Layout** (netCDF-4's, so a NetCDF-4 file from xarray, netCDF4 or a model's output is read
//! as it is): at the root, either a streamfunction `psi` or the velocity components `u` and
//! `v`, each of dimensions (time, y, x) or, for a steady field, (y, x); the coordinate
//! variables `x` and `y` (uniform, each node once: a periodic grid without its repeated end
//! point) and, for a (time, y, x) variable, `time` (strictly increasing). Values may be
//! single or double precision. CF packing (`scale_factor`, `add_offset`) is applied; a value
//! equal to the variable's `_FillValue` or `missing_value` is refused, naming the node, as
//! is a NaN. When the file holds both `psi` and `u`, `v`, the streamfunction is used.

use crate::dims;
use crate::{set_str, swap};
use hdf5::{Dataset, File};
use sandstir::flow::gridded::{Components, FieldData, field_bytes};
use sandstir::sim::memory::available_memory;
use std::path::Path;

/// Makes the core read field files with [`read`] (idempotent).
pub fn install() {
    sandstir::flow::gridded::set_file_reader(read);
}

fn fail(path: &Path, msg: impl std::fmt::Display) -> sandstir::Error {
    sandstir::Error::Field(format!("file `{}`: {msg}", path.display()))
}

/// A variable's values as f64, unpacked (CF `scale_factor`, `add_offset`), with fill values
/// refused.
fn values(path: &Path, ds: &Dataset, name: &str) -> sandstir::Result<Vec<f64>> {
    let mut v =
        ds.read_raw::<f64>().map_err(|e| fail(path, format!("cannot read `{name}` as numbers: {e}")))?;
    let attr =
        |a: &str| ds.attr(a).ok().and_then(|a| a.read_raw::<f64>().ok()).and_then(|x| x.first().copied());
    for marker in ["_FillValue", "missing_value"] {
        if let Some(fill) = attr(marker)
            && let Some(p) = v.iter().position(|&x| x == fill)
        {
            let shape = ds.shape();
            return Err(fail(
                path,
                format!(
                    "{name}{} equals its {marker} ({fill}): the field has gaps; fill them (or cut \
                     the region) before handing it to sandstir",
                    index_text(p, &shape)
                ),
            ));
        }
    }
    let (scale, offset) = (attr("scale_factor"), attr("add_offset"));
    if scale.is_some() || offset.is_some() {
        let (s, o) = (scale.unwrap_or(1.0), offset.unwrap_or(0.0));
        v.iter_mut().for_each(|x| *x = *x * s + o);
    }
    Ok(v)
}

/// "[k, j, i]" of flat index `p` in an array of `shape`.
fn index_text(p: usize, shape: &[usize]) -> String {
    let mut idx = vec![0; shape.len()];
    let mut r = p;
    for (a, n) in shape.iter().enumerate().rev() {
        idx[a] = r % n.max(&1);
        r /= n.max(&1);
    }
    format!("[{}]", idx.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", "))
}

/// Whether `path` is a field file rather than a run file: an HDF5 file with `psi`, or `u` and
/// `v`, at its root and no run (`final`, `series`). False for anything unreadable.
pub fn is_field_file(path: &Path) -> bool {
    let Ok(file) = File::with_options().with_fapl(|p| p.file_locking(false)).open(path) else {
        return false;
    };
    let names = file.member_names().unwrap_or_default();
    let has = |n: &str| names.iter().any(|m| m == n);
    (has("psi") || (has("u") && has("v"))) && !has("final") && !has("series")
}

/// Reads a field file (module docs for the layout).
pub fn read(path: &Path) -> sandstir::Result<FieldData> {
    if !path.is_file() {
        return Err(fail(
            path,
            "no such file (flow.file; a relative path is relative to the scene file's folder)",
        ));
    }
    // Without HDF5's lock: the field is only read, and another program (or a process that
    // inherited a descriptor) holding the file must not make it unreadable.
    let file = File::with_options()
        .with_fapl(|p| p.file_locking(false))
        .open(path)
        .map_err(|e| fail(path, format!("not an HDF5 or NetCDF-4 file: {e}")))?;
    let names = file.member_names().unwrap_or_default();
    let has = |n: &str| names.iter().any(|m| m == n);
    let vars: Vec<&str> = if has("psi") {
        vec!["psi"]
    } else if has("u") && has("v") {
        vec!["u", "v"]
    } else {
        return Err(fail(
            path,
            format!(
                "holds neither a streamfunction `psi` nor velocity components `u` and `v` at its \
                 root (it has: {})",
                if names.is_empty() { "nothing".to_owned() } else { names.join(", ") }
            ),
        ));
    };
    let mut shape: Option<Vec<usize>> = None;
    let mut datasets = Vec::new();
    for name in &vars {
        let ds = file.dataset(name).map_err(|e| fail(path, format!("`{name}` is not a dataset: {e}")))?;
        let s = ds.shape();
        if !(s.len() == 2 || s.len() == 3) {
            return Err(fail(
                path,
                format!("`{name}` has {} dimensions {s:?}; it must be (time, y, x) or (y, x)", s.len()),
            ));
        }
        if let Some(first) = &shape
            && *first != s
        {
            return Err(fail(
                path,
                format!("`u` has shape {first:?} but `{name}` has {s:?}; they must match"),
            ));
        }
        shape = Some(s);
        datasets.push(ds);
    }
    let shape = shape.unwrap_or_default();
    let (frames, ny, nx) =
        if shape.len() == 3 { (shape[0], shape[1], shape[2]) } else { (1, shape[0], shape[1]) };
    // Refuse a field that cannot fit before reading any of it: an allocation beyond the
    // machine's memory would end in the OOM killer or an abort, not in an error.
    let need = field_bytes(nx, ny, frames, vars.len());
    if let Some(avail) = available_memory()
        && need > avail as u128
    {
        let gib = |b: u128| format!("{:.1} GiB", b as f64 / (1u64 << 30) as f64);
        return Err(fail(
            path,
            format!(
                "its field ({} on {nx} x {ny} nodes, {frames} frames) needs about {} once read \
                 and prepared, but only {} of memory are available; cut the region, the \
                 resolution or the frames",
                vars.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(" and "),
                gib(need),
                gib(avail as u128)
            ),
        ));
    }
    let mut arrays = Vec::new();
    for (ds, name) in datasets.iter().zip(&vars) {
        arrays.push(values(path, ds, name)?);
    }
    let coord = |name: &str, want: usize| -> sandstir::Result<Vec<f64>> {
        let ds = file.dataset(name).map_err(|_| {
            fail(
                path,
                format!("has no coordinate variable `{name}` ({want} values, the {name} of each node)"),
            )
        })?;
        let c = ds.read_raw::<f64>().map_err(|e| fail(path, format!("cannot read `{name}`: {e}")))?;
        if c.len() != want {
            return Err(fail(
                path,
                format!(
                    "coordinate `{name}` has {} values, but `{}` has {want} along {name}",
                    c.len(),
                    vars[0]
                ),
            ));
        }
        Ok(c)
    };
    let x = coord("x", nx)?;
    let y = coord("y", ny)?;
    let times = if shape.len() == 3 {
        if has("time") {
            coord("time", frames)?
        } else if frames == 1 {
            vec![0.0]
        } else {
            return Err(fail(path, format!("has {frames} frames but no coordinate variable `time`")));
        }
    } else {
        vec![0.0]
    };
    let values = match arrays.len() {
        1 => Components::Psi(arrays.remove(0)),
        _ => {
            let v = arrays.remove(1);
            Components::Velocity { u: arrays.remove(0), v }
        }
    };
    let source = format!("file `{}`", path.display());
    FieldData::from_axes(source, &x, &y, times, values)
}

/// Writes `data` in the layout [`read`] reads, atomically (a temporary file renamed into
/// place): coordinates `x`, `y`, `time` as dimension scales, and `psi` or `u`, `v` on
/// (time, y, x). `units` names the length and time units written to the coordinates'
/// attributes (e.g. ("m", "s")); empty strings leave them out.
pub fn write(path: &Path, data: &FieldData, units: (&str, &str)) -> crate::Result<()> {
    let tmp = swap::beside(path, "field");
    let result = write_to(&tmp, data, units);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(crate::Error::Runtime(format!("cannot write field file `{}`: {e}", path.display())));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        crate::Error::Runtime(format!("cannot write field file `{}`: {e}", path.display()))
    })
}

fn write_to(tmp: &Path, data: &FieldData, (lu, tu): (&str, &str)) -> hdf5::Result<()> {
    let f = File::with_options().with_fapl(|p| p.file_locking(false)).create(tmp)?;
    set_str(&f, "Conventions", "CF-1.8")?;
    set_str(&f, "source", "sandstir field file")?;
    let axis = |name: &str, n: usize, o: f64, d: f64| -> hdf5::Result<Dataset> {
        let v: Vec<f64> = (0..n).map(|i| o + i as f64 * d).collect();
        let ds = f.new_dataset::<f64>().shape(n).create(name)?;
        ds.write_raw(&v)?;
        dims::make_scale(&ds, name)?;
        if !lu.is_empty() {
            set_str(&ds, "units", lu)?;
        }
        Ok(ds)
    };
    let x = axis("x", data.nx, data.origin[0], data.spacing[0])?;
    let y = axis("y", data.ny, data.origin[1], data.spacing[1])?;
    let t = f.new_dataset::<f64>().shape(data.frames()).create("time")?;
    t.write_raw(&data.times)?;
    dims::make_scale(&t, "time")?;
    if !tu.is_empty() {
        set_str(&t, "units", tu)?;
    }
    for (name, a) in data.values.arrays() {
        let chunk = (1, data.ny.min(256), data.nx.min(256));
        let ds = f
            .new_dataset::<f64>()
            .chunk(chunk)
            .deflate(1)
            .shape((data.frames(), data.ny, data.nx))
            .create(name)?;
        ds.write_raw(a)?;
        dims::attach_all(&ds, &[&t, &y, &x])?;
        let long = match name {
            "psi" => "streamfunction (u = dpsi/dy, v = -dpsi/dx)",
            "u" => "velocity along x",
            _ => "velocity along y",
        };
        set_str(&ds, "long_name", long)?;
    }
    // Closed before the rename, so that no handle keeps HDF5's lock on the file.
    f.close()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field() -> FieldData {
        let (nx, ny) = (8, 6);
        let psi: Vec<f64> = (0..2 * nx * ny).map(|i| (i as f64 * 0.37).sin()).collect();
        FieldData::new(
            "arrays",
            (nx, ny),
            [0.0, 0.5],
            [0.125, 1.0 / 6.0],
            vec![0.0, 0.3],
            Components::Psi(psi),
        )
        .unwrap()
    }

    /// A written field reads back with the same values, grid and times, so the same checksum.
    #[test]
    fn written_fields_read_back() {
        let dir = std::env::temp_dir().join(format!("sandstir-field-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.h5");
        let data = field();
        write(&path, &data, ("m", "s")).unwrap();
        let back = read(&path).unwrap();
        assert_eq!(back.values, data.values);
        assert_eq!((back.nx, back.ny, back.times.clone()), (8, 6, vec![0.0, 0.3]));
        assert!((back.spacing[1] - 1.0 / 6.0).abs() < 1e-15 && back.origin == [0.0, 0.5]);
        assert_eq!(back.checksum(), data.checksum());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// What a file lacks is named: no variable, no coordinate, a fill value, a missing file.
    #[test]
    fn bad_files_are_named() {
        let dir = std::env::temp_dir().join(format!("sandstir-badfield-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = |p: &Path| read(p).unwrap_err().to_string();
        let m = err(&dir.join("missing.h5"));
        assert!(m.contains("no such file"), "{m}");
        let p = dir.join("empty.h5");
        File::create(&p).unwrap().new_dataset::<f64>().shape(3).create("w").unwrap();
        let m = err(&p);
        assert!(m.contains("neither a streamfunction") && m.contains("it has: w"), "{m}");
        let p = dir.join("nocoord.h5");
        {
            let f = File::create(&p).unwrap();
            f.new_dataset::<f32>().shape((4, 5)).create("psi").unwrap().write_raw(&[0.5f32; 20]).unwrap();
        }
        let m = err(&p);
        assert!(m.contains("no coordinate variable `x`"), "{m}");
        let p = dir.join("fill.h5");
        {
            let f = File::create(&p).unwrap();
            let mut v = vec![0.5f32; 20];
            v[7] = -999.0;
            let ds = f.new_dataset::<f32>().shape((4, 5)).create("psi").unwrap();
            ds.write_raw(&v).unwrap();
            ds.new_attr::<f32>().create("_FillValue").unwrap().write_scalar(&-999.0f32).unwrap();
            f.new_dataset::<f64>()
                .shape(5)
                .create("x")
                .unwrap()
                .write_raw(&[0.0, 0.2, 0.4, 0.6, 0.8])
                .unwrap();
            f.new_dataset::<f64>().shape(4).create("y").unwrap().write_raw(&[0.0, 0.25, 0.5, 0.75]).unwrap();
        }
        let m = err(&p);
        assert!(m.contains("psi[1, 2] equals its _FillValue"), "{m}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A field too big for the machine is refused before any of it is read. The file declares
    /// 400 frames of 100000^2 nodes (32 TB of f64) in chunks it never writes, so it is small
    /// on disk; without the check the reader would ask the allocator for 32 TB.
    #[test]
    fn a_field_beyond_memory_is_refused_before_reading() {
        let need = field_bytes(100_000, 100_000, 400, 1);
        match available_memory() {
            None => return eprintln!("no /proc/meminfo here: the allocator refuses instead"),
            Some(a) if a as u128 >= need => return eprintln!("this machine has {a} bytes free"),
            Some(_) => {}
        }
        let dir = std::env::temp_dir().join(format!("sandstir-hugefield-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("huge.h5");
        {
            let f = File::create(&p).unwrap();
            f.new_dataset::<f64>().chunk((1, 256, 256)).shape((400, 100_000, 100_000)).create("psi").unwrap();
        }
        assert!(std::fs::metadata(&p).unwrap().len() < 1 << 20, "the test file stays small");
        let m = read(&p).unwrap_err().to_string();
        assert!(m.contains("huge.h5") && m.contains("GiB") && m.contains("memory are available"), "{m}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
