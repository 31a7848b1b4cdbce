//! The XDMF sidecar (`FILE.xmf` beside `FILE.h5`): a temporal collection of point clouds that
//! points into the HDF5 file, so that ParaView (and VisIt) open the snapshots directly.
//!
//! What ParaView 5.11's readers need, found by trying them (tests/paraview/check_run.py):
//! - a `Polyvertex` topology with its connectivity (the ids `/snapshots/particle`), else the
//!   Xdmf3 readers that ParaView picks by default load the points and no cells, and nothing is
//!   drawn;
//! - plain datasets only: the Xdmf3 readers ignore `Function` items and crash on `HyperSlab`
//!   items, so each snapshot's own (N, 2) arrays are referenced, not rows of the stacked
//!   (snapshot, particle, component) array;
//! - 3-component vectors for Glyph: the velocity is `velocity_xyz`, an (N, 3) virtual dataset
//!   over the stored (N, 2) velocities with z = 0.

use std::fmt::Write as _;
use std::path::Path;

/// What the sidecar needs to know about one snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Snap {
    /// Group name under `/snapshots`.
    pub name: String,
    /// Time.
    pub t: f64,
    /// Whether positions were stored.
    pub positions: bool,
    /// Whether velocities were stored.
    pub velocities: bool,
}

/// The sidecar's path for a run file: the same name with `.xmf`.
pub fn sidecar(h5: &Path) -> std::path::PathBuf {
    h5.with_extension("xmf")
}

/// The XDMF text for `snaps` of `n` particles stored in the file named `h5_name`.
pub fn text(h5_name: &str, snaps: &[Snap], n: usize) -> String {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n <Domain>\n");
    s.push_str("  <Grid Name=\"snapshots\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    let item = |path: &str, components: usize| {
        format!(
            "<DataItem Dimensions=\"{n} {components}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{}:{path}</DataItem>",
            xml_escape(h5_name)
        )
    };
    for snap in snaps.iter().filter(|s| s.positions) {
        let base = format!("/snapshots/{}", snap.name);
        let _ = writeln!(s, "   <Grid Name=\"{}\" GridType=\"Uniform\">", snap.name);
        let _ = writeln!(s, "    <Time Value=\"{:e}\"/>", snap.t);
        let _ = writeln!(
            s,
            "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\">\n     \
             <DataItem Dimensions=\"{n}\" NumberType=\"UInt\" Precision=\"4\" Format=\"HDF\">{}:/snapshots/particle</DataItem>\n    \
             </Topology>",
            xml_escape(h5_name)
        );
        let _ = writeln!(
            s,
            "    <Geometry GeometryType=\"XY\">\n     {}\n    </Geometry>",
            item(&format!("{base}/positions"), 2)
        );
        if snap.velocities {
            let _ = writeln!(
                s,
                "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n     {}\n    </Attribute>",
                item(&format!("{base}/velocity_xyz"), 3)
            );
        }
        s.push_str("   </Grid>\n");
    }
    s.push_str("  </Grid>\n </Domain>\n</Xdmf>\n");
    s
}

/// Writes the sidecar of `h5` (replacing an older one).
pub fn write(h5: &Path, snaps: &[Snap], n: usize) -> std::io::Result<()> {
    let name = h5.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = sidecar(h5).with_extension("xmf.tmp");
    std::fs::write(&tmp, text(&name, snaps, n))?;
    std::fs::rename(&tmp, sidecar(h5))
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sidecar_points_into_the_file() {
        let snaps = vec![
            Snap { name: "0000".into(), t: 0.0, positions: true, velocities: false },
            Snap { name: "0001".into(), t: 0.5, positions: true, velocities: true },
        ];
        let t = text("run.h5", &snaps, 3);
        assert!(t.contains("run.h5:/snapshots/0001/velocity_xyz"));
        assert_eq!(t.matches("run.h5:/snapshots/particle</DataItem>").count(), 2, "{t}");
        assert!(t.contains("<Time Value=\"5e-1\"/>"));
        assert_eq!(t.matches("<Grid Name=\"00").count(), 2);
        assert_eq!(sidecar(Path::new("a/b.h5")), Path::new("a/b.xmf"));
    }
}
