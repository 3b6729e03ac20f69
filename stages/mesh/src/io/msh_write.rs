//! Gmsh `.msh` 4.1 writer, ASCII and binary, with physical groups.
//!
//! Layout: `$PhysicalNames` (the volume group `solid` of dimension 3, then
//! one dimension-2 group per face set), `$Entities` (one surface entity per
//! distinct combination of face sets, carrying the physical tags of those
//! sets, so a face in a patch set and a reference set is written once, and
//! one volume entity bounded by every surface entity), `$Nodes` (all in the
//! volume entity, tags 1..n) and `$Elements` (the hexes, type 5, in the
//! volume entity, then the boundary quads, type 3, per surface entity).
//! Hexes keep the Medit / VTK vertex order, which is Gmsh's.
//!
//! In binary files (`4.1 1 8`) the `$MeshFormat` line is followed by the
//! integer 1 so readers detect the byte order; counts are `size_t` (8
//! bytes), entity tags, dimensions and types `int` (4 bytes), coordinates
//! `double`, all little-endian; `$PhysicalNames` stays ASCII, as the format
//! prescribes.

use std::collections::BTreeMap;
use std::io::{self, Write};

use super::solver_mesh::SolverMesh;

/// One surface entity: the sets its faces are in, and its faces.
struct Entity {
    sets: Vec<usize>,
    faces: Vec<usize>,
}

fn entities(mesh: &SolverMesh) -> Vec<Entity> {
    let mut by_sets: BTreeMap<Vec<usize>, Vec<usize>> = BTreeMap::new();
    for (f, sets) in mesh.memberships().into_iter().enumerate() {
        by_sets.entry(sets).or_default().push(f);
    }
    by_sets
        .into_iter()
        .map(|(sets, faces)| Entity { sets, faces })
        .collect()
}

fn bounding_box<'v>(points: impl Iterator<Item = &'v [f64; 3]>) -> [f64; 6] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in points {
        for c in 0..3 {
            b[c] = b[c].min(p[c]);
            b[c + 3] = b[c + 3].max(p[c]);
        }
    }
    if b[0] > b[3] {
        return [0.0; 6];
    }
    b
}

/// Quotes are refused by `SolverMesh::validate`, so names need no escaping.
fn physical_names(mesh: &SolverMesh, w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "$PhysicalNames\n{}", mesh.sets.len() + 1)?;
    writeln!(w, "3 1 \"{}\"", mesh.solid)?;
    for (s, set) in mesh.sets.iter().enumerate() {
        writeln!(w, "2 {} \"{}\"", s + 1, set.name)?;
    }
    writeln!(w, "$EndPhysicalNames")
}

/// Writes `mesh` as Gmsh 4.1, binary when `binary`.
pub fn write_msh(mesh: &SolverMesh, binary: bool, w: &mut impl Write) -> io::Result<()> {
    mesh.validate()
        .map_err(|why| io::Error::new(io::ErrorKind::InvalidInput, why))?;
    let ents = entities(mesh);
    let (nv, nh, nf) = (mesh.positions.len(), mesh.hexes.len(), mesh.faces.len());
    let mut out = Out { w, binary };
    out.text(&format!("$MeshFormat\n4.1 {} 8\n", u8::from(binary)))?;
    if binary {
        out.w.write_all(&1i32.to_le_bytes())?;
        out.text("\n")?;
    }
    out.text("$EndMeshFormat\n")?;
    physical_names(mesh, out.w)?;

    out.text("$Entities\n")?;
    out.sizes(&[0, 0, ents.len() as u64, 1])?;
    out.end_line()?;
    for (e, ent) in ents.iter().enumerate() {
        let points = ent
            .faces
            .iter()
            .flat_map(|&f| mesh.face_vertices(f))
            .map(|v| &mesh.positions[v]);
        out.int(e as i32 + 1)?;
        out.doubles(&bounding_box(points))?;
        out.size(ent.sets.len() as u64)?;
        for &s in &ent.sets {
            out.int(s as i32 + 1)?;
        }
        out.size(0)?;
        out.end_line()?;
    }
    out.int(1)?;
    out.doubles(&bounding_box(mesh.positions.iter()))?;
    out.size(1)?;
    out.int(1)?;
    out.size(ents.len() as u64)?;
    for e in 0..ents.len() {
        out.int(e as i32 + 1)?;
    }
    out.end_line()?;
    out.text_after_data("$EndEntities\n")?;

    out.text("$Nodes\n")?;
    out.sizes(&[1, nv as u64, 1.min(nv as u64), nv as u64])?;
    out.end_line()?;
    out.int(3)?;
    out.int(1)?;
    out.int(0)?;
    out.size(nv as u64)?;
    out.end_line()?;
    for v in 0..nv {
        out.size(v as u64 + 1)?;
        out.end_line()?;
    }
    for p in mesh.positions {
        out.doubles(p)?;
        out.end_line()?;
    }
    out.text_after_data("$EndNodes\n")?;

    out.text("$Elements\n")?;
    let total = (nh + nf) as u64;
    out.sizes(&[1 + ents.len() as u64, total, 1.min(total), total])?;
    out.end_line()?;
    out.int(3)?;
    out.int(1)?;
    out.int(5)?;
    out.size(nh as u64)?;
    out.end_line()?;
    for (h, cell) in mesh.hexes.iter().enumerate() {
        out.size(h as u64 + 1)?;
        for &v in cell {
            out.size(v as u64 + 1)?;
        }
        out.end_line()?;
    }
    let mut tag = nh as u64;
    for (e, ent) in ents.iter().enumerate() {
        out.int(2)?;
        out.int(e as i32 + 1)?;
        out.int(3)?;
        out.size(ent.faces.len() as u64)?;
        out.end_line()?;
        for &f in &ent.faces {
            tag += 1;
            out.size(tag)?;
            for v in mesh.face_vertices(f) {
                out.size(v as u64 + 1)?;
            }
            out.end_line()?;
        }
    }
    out.text_after_data("$EndElements\n")
}

/// Writes numbers as ASCII words or as binary values.
struct Out<'w, W: Write> {
    w: &'w mut W,
    binary: bool,
}

impl<W: Write> Out<'_, W> {
    fn text(&mut self, s: &str) -> io::Result<()> {
        self.w.write_all(s.as_bytes())
    }

    /// A section end: binary data is followed by a newline before it.
    fn text_after_data(&mut self, s: &str) -> io::Result<()> {
        if self.binary {
            self.w.write_all(b"\n")?;
        }
        self.text(s)
    }

    fn word(&mut self, s: std::fmt::Arguments) -> io::Result<()> {
        self.w.write_fmt(s)?;
        self.w.write_all(b" ")
    }

    fn int(&mut self, v: i32) -> io::Result<()> {
        if self.binary {
            self.w.write_all(&v.to_le_bytes())
        } else {
            self.word(format_args!("{v}"))
        }
    }

    fn size(&mut self, v: u64) -> io::Result<()> {
        if self.binary {
            self.w.write_all(&v.to_le_bytes())
        } else {
            self.word(format_args!("{v}"))
        }
    }

    fn sizes(&mut self, v: &[u64]) -> io::Result<()> {
        for &x in v {
            self.size(x)?;
        }
        Ok(())
    }

    fn doubles(&mut self, v: &[f64]) -> io::Result<()> {
        for &x in v {
            if self.binary {
                self.w.write_all(&x.to_le_bytes())?;
            } else {
                self.word(format_args!("{x:?}"))?;
            }
        }
        Ok(())
    }

    /// Ends an ASCII line; nothing in binary.
    fn end_line(&mut self) -> io::Result<()> {
        if self.binary {
            Ok(())
        } else {
            self.w.write_all(b"\n")
        }
    }
}
