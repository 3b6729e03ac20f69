//! Wavefront OBJ reader: `v x y z [w]` vertices and `f` faces; every other
//! statement (`vt`, `vn`, `s`, `usemtl`, `mtllib`, `l`, `p`, ...) is skipped.
//!
//! Face corners are `v`, `v/vt`, `v//vn` or `v/vt/vn`, 1-based, or negative
//! for counting back from the last vertex defined so far. Polygons with more
//! than three corners are split into a fan from their first corner (CAD
//! exports write planar convex quads and polygons). Each distinct `g` or `o`
//! name becomes a reference number (1, 2, ... in order of first use) for the
//! faces that follow it, so named groups reach the solver as facet sets;
//! without any group the faces carry no reference.

use std::collections::HashMap;

use super::lexer::{parse_float, parse_int, show};
use crate::{MeshError, MeshErrorKind, RawMesh};

/// Whether the first statement (after comments) is one only OBJ uses.
pub(crate) fn sniff(bytes: &[u8]) -> bool {
    for line in bytes.split(|&b| b == b'\n') {
        let mut words = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        match words.next() {
            None => continue,
            Some(w) if w.starts_with(b"#") => continue,
            Some(w) => {
                return matches!(
                    w,
                    b"v" | b"vn" | b"vt" | b"o" | b"g" | b"mtllib" | b"usemtl" | b"f"
                ) && (w != b"v" || words.next().is_some_and(|x| parse_float(x).is_some()));
            }
        }
    }
    false
}

/// Reads an OBJ file.
pub(crate) fn read(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let mut mesh = RawMesh {
        source: file.to_string(),
        ..RawMesh::default()
    };
    let mut groups: HashMap<Vec<u8>, i64> = HashMap::new();
    let mut group = 0i64;
    for (i, raw_line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = (i + 1) as u64;
        let text = match raw_line.iter().position(|&b| b == b'#') {
            Some(c) => &raw_line[..c],
            None => raw_line,
        };
        let mut words = text
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            b"v" => {
                let mut p = [0.0; 3];
                for c in &mut p {
                    let w = words.next().ok_or_else(|| {
                        let why = "a vertex needs three coordinates".to_string();
                        MeshError::at(file, line, MeshErrorKind::Syntax(why))
                    })?;
                    let x = parse_float(w).ok_or_else(|| {
                        MeshError::at(file, line, MeshErrorKind::BadNumber { token: show(w) })
                    })?;
                    if !x.is_finite() {
                        let kind = MeshErrorKind::NonFiniteCoordinate {
                            vertex: mesh.positions.len(),
                        };
                        return Err(MeshError::at(file, line, kind));
                    }
                    *c = x;
                }
                mesh.positions.push(p);
            }
            b"f" => {
                let mut corners = Vec::with_capacity(4);
                for w in words {
                    let index = w.split(|&b| b == b'/').next().unwrap_or(w);
                    let v = parse_int(index).ok_or_else(|| {
                        MeshError::at(file, line, MeshErrorKind::BadNumber { token: show(w) })
                    })?;
                    let n = mesh.positions.len() as i64;
                    // Negative indices count back from the latest vertex.
                    let resolved = if v < 0 { n + v } else { v - 1 };
                    if v == 0 || resolved < 0 || resolved >= n {
                        let kind = MeshErrorKind::IndexOutOfRange {
                            element: format!("face {}", mesh.triangles.len() + 1),
                            index: v,
                            vertices: n as usize,
                        };
                        return Err(MeshError::at(file, line, kind));
                    }
                    corners.push(resolved as usize);
                }
                if corners.len() < 3 {
                    let why = format!(
                        "a face needs at least 3 corners, this one has {}",
                        corners.len()
                    );
                    return Err(MeshError::at(file, line, MeshErrorKind::Syntax(why)));
                }
                for k in 1..corners.len() - 1 {
                    mesh.triangles
                        .push([corners[0], corners[k], corners[k + 1]]);
                    mesh.triangle_lines.push(line);
                    mesh.triangle_refs.push(group);
                }
            }
            b"g" | b"o" => {
                let name: Vec<u8> = words.collect::<Vec<_>>().join(&b' ');
                let next = groups.len() as i64 + 1;
                group = *groups.entry(name).or_insert(next);
            }
            _ => {}
        }
    }
    if groups.is_empty() {
        mesh.triangle_refs.clear();
    }
    if mesh.triangles.is_empty() {
        let why = "no face (f) statement: expected a Wavefront OBJ surface".to_string();
        return Err(MeshError::in_file(file, MeshErrorKind::NotAMesh(why)));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_polygons_negative_indices_and_groups() {
        let text = "# cube corner\nmtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0\nvn 0 0 1\n\
                    g bottom\nf 1//1 4//1 3//1 2//1\ng top side\nf -4/1 -3/2 -1/3\ng bottom\nf 1 2 4\n";
        assert!(sniff(text.as_bytes()));
        let m = read("t.obj", text.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(
            m.triangles,
            vec![[0, 3, 2], [0, 2, 1], [0, 1, 3], [0, 1, 3]]
        );
        assert_eq!(m.triangle_refs, vec![1, 1, 2, 1]);
        assert_eq!(m.triangle_lines, vec![9, 9, 11, 13]);
        let plain = read("p.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert!(plain.triangle_refs.is_empty());
    }

    #[test]
    fn errors_name_the_line() {
        let e = read("t.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 5\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        assert!(matches!(
            e.kind,
            MeshErrorKind::IndexOutOfRange {
                index: 5,
                vertices: 3,
                ..
            }
        ));
        let e = read("t.obj", b"v 0 0\n").unwrap_err();
        assert_eq!(e.line, Some(1));
        let e = read("t.obj", b"v 0 0 nan\n").unwrap_err();
        assert_eq!(e.kind, MeshErrorKind::NonFiniteCoordinate { vertex: 0 });
        let e = read("t.obj", b"v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
        assert_eq!(e.line, Some(3));
        let e = read("t.obj", b"v 0 0 0\nf 1 a 2\n").unwrap_err();
        assert_eq!(e.kind, MeshErrorKind::BadNumber { token: "a".into() });
        assert!(!sniff(b"Vertices\n3\n"));
    }
}
