//! Abaqus `.inp` writer: nodes, C3D8 elements, and per face set an element
//! set (the hexes with a face in it), a node set (the nodes of its faces)
//! and an element-based surface, the thing a load or contact goes on.
//!
//! Abaqus' face `S(k+1)` of a C3D8 element is local face `k` of
//! `HEX_FACES`, and its node order is the Medit / VTK one. Data lines hold
//! at most 16 entries. Names with characters other than letters, digits and
//! underscores (`patch_3_+x`) are written in double quotes, as Abaqus
//! requires for such labels.

use std::collections::BTreeSet;
use std::io::{self, Write};

use super::solver_mesh::SolverMesh;

/// A label as Abaqus reads it: quoted unless it is a plain identifier.
fn label(name: &str) -> String {
    let plain = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if plain {
        name.to_string()
    } else {
        format!("\"{name}\"")
    }
}

/// Writes `ids` (1-based already) 16 per line.
fn id_lines(w: &mut impl Write, ids: impl Iterator<Item = usize>) -> io::Result<()> {
    let mut n = 0;
    for id in ids {
        if n > 0 {
            w.write_all(if n % 16 == 0 { b",\n" } else { b", " })?;
        }
        write!(w, "{id}")?;
        n += 1;
    }
    if n > 0 {
        w.write_all(b"\n")?;
    }
    Ok(())
}

/// Writes `mesh` as an Abaqus input file (model data only: no material or step).
pub fn write_inp(mesh: &SolverMesh, w: &mut impl Write) -> io::Result<()> {
    mesh.validate()
        .map_err(|why| io::Error::new(io::ErrorKind::InvalidInput, why))?;
    writeln!(w, "*Heading")?;
    writeln!(
        w,
        "polycube hex mesh: {} nodes, {} C3D8 elements, {} boundary face sets",
        mesh.positions.len(),
        mesh.hexes.len(),
        mesh.sets.len()
    )?;
    writeln!(w, "*Node")?;
    for (v, p) in mesh.positions.iter().enumerate() {
        writeln!(w, "{}, {:?}, {:?}, {:?}", v + 1, p[0], p[1], p[2])?;
    }
    writeln!(w, "*Element, type=C3D8, elset={}", label(&mesh.solid))?;
    for (h, cell) in mesh.hexes.iter().enumerate() {
        write!(w, "{}", h + 1)?;
        for &v in cell {
            write!(w, ", {}", v + 1)?;
        }
        writeln!(w)?;
    }
    for set in &mesh.sets {
        let name = label(&set.name);
        let hexes: BTreeSet<usize> = set.faces.iter().map(|&f| mesh.faces[f].0 + 1).collect();
        writeln!(w, "*Elset, elset={name}")?;
        id_lines(w, hexes.into_iter())?;
        let nodes: BTreeSet<usize> = set
            .faces
            .iter()
            .flat_map(|&f| mesh.face_vertices(f))
            .map(|v| v + 1)
            .collect();
        writeln!(w, "*Nset, nset={name}")?;
        id_lines(w, nodes.into_iter())?;
        writeln!(w, "*Surface, type=ELEMENT, name={name}")?;
        for &f in &set.faces {
            let (h, k) = mesh.faces[f];
            writeln!(w, "{}, S{}", h + 1, k + 1)?;
        }
    }
    Ok(())
}
