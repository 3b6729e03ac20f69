//! Writing the hex mesh for Medit and VTK users, with the per-hex quality
//! arrays (issue 6, item 3).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use polycube_mesh::io::{Cells, DataArray, Facets, MeshOutput, write_path};
use polycube_mesh::{HexMesh, MeshError, MeshErrorKind};

use crate::hex_boundary::hex_boundary;
use crate::quality_report::{HexQuality, hex_quality};

/// The per-hex arrays: `validity` (1 for a positive scaled Jacobian, 2
/// otherwise; the first integer array, so Medit writes it as each hex's
/// reference and viewers can colour bad hexes), then `scaled_jacobian`,
/// `shape` and `stretch`.
pub fn hex_cell_data(q: &HexQuality) -> Vec<DataArray> {
    vec![
        DataArray::int(
            "validity",
            q.scaled_jacobian
                .iter()
                .map(|&j| if j > 0.0 { 1 } else { 2 })
                .collect(),
        ),
        DataArray::float("scaled_jacobian", q.scaled_jacobian.clone()),
        DataArray::float("shape", q.shape.clone()),
        DataArray::float("stretch", q.stretch.clone()),
    ]
}

/// Writes `hex`, its boundary quads and the per-hex arrays of
/// [`hex_cell_data`] to `path` in the format of its extension (`.mesh`,
/// `.vtk`, `.vtu`). Medit meshes hold no real-valued element data, so for
/// `.mesh` the three measures also go to a Medit solution file beside it
/// (same stem, `.sol`, `SolAtHexahedra` with three scalars per hex).
/// Returns the files written.
pub fn write_hex(hex: &HexMesh, path: &Path) -> Result<Vec<PathBuf>, MeshError> {
    let quality = hex_quality(hex);
    let boundary = hex_boundary(hex);
    let positions: Vec<[f64; 3]> = hex.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
    let mut out = MeshOutput::new(&positions, Cells::Hexes(&hex.hexes));
    out.cell_data = hex_cell_data(&quality);
    out.facets = Facets::Quads(&boundary.quads);
    write_path(&out, path)?;
    let mut written = vec![path.to_path_buf()];
    let is_medit = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mesh"));
    if is_medit {
        let sol = path.with_extension("sol");
        write_sol(&quality, &sol)?;
        written.push(sol);
    }
    Ok(written)
}

/// Writes the Medit solution file of the three measures.
fn write_sol(q: &HexQuality, path: &Path) -> Result<(), MeshError> {
    let name = path.display().to_string();
    let io_err = |e: std::io::Error| MeshError::in_file(&name, MeshErrorKind::Io(e.to_string()));
    let mut w = BufWriter::new(File::create(path).map_err(io_err)?);
    let n = q.scaled_jacobian.len();
    write!(
        w,
        "MeshVersionFormatted 2\n\nDimension 3\n\nSolAtHexahedra\n{n}\n3 1 1 1\n"
    )
    .map_err(io_err)?;
    for h in 0..n {
        writeln!(
            w,
            "{:?} {:?} {:?}",
            q.scaled_jacobian[h], q.shape[h], q.stretch[h]
        )
        .map_err(io_err)?;
    }
    writeln!(w, "\nEnd").map_err(io_err)?;
    w.flush().map_err(io_err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use polycube_mesh::Vec3;

    #[test]
    fn medit_and_vtk_files_read_back_with_their_hexes() {
        let positions = crate::hex_cells::CUBE_CORNERS
            .iter()
            .map(|c| Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
            .collect();
        let hex = HexMesh {
            positions,
            hexes: vec![[0, 1, 2, 3, 4, 5, 6, 7]],
            boundary: Vec::new(),
        };
        let dir = std::env::temp_dir().join(format!("polycube-hexex-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for ext in ["mesh", "vtk", "vtu"] {
            let path = dir.join(format!("cube.{ext}"));
            let written = write_hex(&hex, &path).unwrap();
            assert_eq!(written.len(), if ext == "mesh" { 2 } else { 1 });
            let raw = polycube_mesh::io::read_path(&path).unwrap();
            assert_eq!(raw.hexes, hex.hexes, "{ext}");
            assert_eq!(raw.positions.len(), 8);
            let text = std::fs::read_to_string(&path).unwrap();
            if ext != "mesh" {
                assert!(
                    text.contains("scaled_jacobian") && text.contains("stretch"),
                    "{ext}"
                );
            }
        }
        let sol = std::fs::read_to_string(dir.join("cube.sol")).unwrap();
        assert!(
            sol.contains("SolAtHexahedra\n1\n3 1 1 1\n1.0 1.0 1.0\n"),
            "{sol}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
