//! STL reader, ASCII and binary: a triangle soup whose vertices are welded
//! by exact coordinates (STL repeats every vertex in each facet).
//!
//! Binary STL is an 80-byte header, a little-endian `u32` facet count, then
//! 50 bytes per facet: a normal and three vertices as `f32`, and a 2-byte
//! attribute. A file is binary when its size is exactly `84 + 50 n`: many
//! binary files start their header with `solid`, so the first word cannot
//! decide. ASCII STL is `solid NAME`, then `facet normal nx ny nz`,
//! `outer loop`, three `vertex x y z`, `endloop`, `endfacet`, repeated, and
//! `endsolid`; several solids may follow each other, and the triangles of
//! solid k (1-based) get reference k. Normals are ignored: the vertex order
//! gives the orientation, which validation checks.

use std::collections::HashMap;

use super::lexer::{Lexer, Sec, eq_ic, parse_float, show};
use crate::{MeshError, MeshErrorKind, RawMesh};

/// Whether `bytes` are a binary STL: exactly the size its facet count says.
pub(crate) fn is_binary(bytes: &[u8]) -> bool {
    if bytes.len() < 84 {
        return false;
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    84 + 50 * n == bytes.len() as u64
}

/// Whether `bytes` look like an STL file (binary by size, ASCII by `solid`).
pub(crate) fn sniff(bytes: &[u8]) -> bool {
    if is_binary(bytes) {
        return true;
    }
    let mut lx = Lexer::new("", bytes, false);
    lx.next().is_some_and(|t| eq_ic(t.text, b"solid"))
}

/// Reads an STL file, ASCII or binary.
pub(crate) fn read(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    if is_binary(bytes) {
        read_binary(file, bytes)
    } else {
        read_ascii(file, bytes)
    }
}

/// Welds vertices with bit-identical coordinates (`-0.0` counts as `0.0`).
struct Welder {
    index: HashMap<[u64; 3], usize>,
    positions: Vec<[f64; 3]>,
}

impl Welder {
    fn new(capacity: usize) -> Self {
        Welder {
            index: HashMap::with_capacity(capacity),
            positions: Vec::with_capacity(capacity),
        }
    }

    fn add(&mut self, p: [f64; 3]) -> usize {
        let key = p.map(|x| if x == 0.0 { 0 } else { x.to_bits() });
        let next = self.positions.len();
        *self.index.entry(key).or_insert_with(|| {
            self.positions.push(p);
            next
        })
    }
}

fn read_binary(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    if n == 0 {
        return Err(MeshError::in_file(file, MeshErrorKind::Empty));
    }
    let mut welder = Welder::new(n / 2 + 3);
    let mut triangles = Vec::with_capacity(n);
    let f32_at =
        |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    for t in 0..n {
        let base = 84 + 50 * t + 12;
        let mut tri = [0usize; 3];
        for (k, slot) in tri.iter_mut().enumerate() {
            let p = [0, 1, 2].map(|c| f32_at(base + 12 * k + 4 * c) as f64);
            if p.iter().any(|x| !x.is_finite()) {
                let why = format!(
                    "facet {} has a NaN or infinite coordinate at its vertex {}",
                    t + 1,
                    k + 1
                );
                return Err(MeshError::in_file(file, MeshErrorKind::Syntax(why)));
            }
            *slot = welder.add(p);
        }
        triangles.push(tri);
    }
    Ok(RawMesh {
        source: file.to_string(),
        positions: welder.positions,
        triangles,
        ..RawMesh::default()
    })
}

fn expect(lx: &mut Lexer, word: &[u8], sec: &Sec, found: usize) -> Result<(), MeshError> {
    let tok = lx.token(sec, found)?;
    if !eq_ic(tok.text, word) {
        let why = format!(
            "expected {:?}, found {:?}",
            String::from_utf8_lossy(word),
            show(tok.text)
        );
        return Err(lx.err(tok.line, MeshErrorKind::Syntax(why)));
    }
    Ok(())
}

fn read_ascii(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let mut lx = Lexer::new(file, bytes, false);
    let first = lx
        .peek()
        .ok_or_else(|| MeshError::in_file(file, MeshErrorKind::Empty))?;
    if !eq_ic(first.text, b"solid") {
        let why = format!(
            "expected an STL file starting with \"solid\" (or a binary STL of 84 + 50 n bytes), found {:?}",
            show(first.text)
        );
        return Err(lx.err(first.line, MeshErrorKind::NotAMesh(why)));
    }
    // A facet takes at least 21 tokens of two bytes.
    let mut welder = Welder::new(bytes.len() / 200 + 3);
    let mut mesh = RawMesh {
        source: file.to_string(),
        ..RawMesh::default()
    };
    let mut solid = 0i64;
    while let Some(tok) = lx.next() {
        if !eq_ic(tok.text, b"solid") {
            let why = format!("expected \"solid\", found {:?}", show(tok.text));
            return Err(lx.err(tok.line, MeshErrorKind::Syntax(why)));
        }
        solid += 1;
        // The name is the rest of the line, possibly empty.
        lx.line_text();
        let sec = Sec::new("solid", 0);
        loop {
            let found = mesh.triangles.len();
            let tok = lx.token(&sec, found)?;
            if eq_ic(tok.text, b"endsolid") {
                lx.line_text();
                break;
            }
            if !eq_ic(tok.text, b"facet") {
                let why = format!(
                    "expected \"facet\" or \"endsolid\", found {:?}",
                    show(tok.text)
                );
                return Err(lx.err(tok.line, MeshErrorKind::Syntax(why)));
            }
            let facet_line = tok.line;
            expect(&mut lx, b"normal", &sec, found)?;
            for _ in 0..3 {
                number(&mut lx, &sec, found)?;
            }
            expect(&mut lx, b"outer", &sec, found)?;
            expect(&mut lx, b"loop", &sec, found)?;
            let mut tri = [0usize; 3];
            for slot in &mut tri {
                let v = lx.token(&sec, found)?;
                if !eq_ic(v.text, b"vertex") {
                    let why = if eq_ic(v.text, b"endloop") {
                        "a facet has fewer than 3 vertices; STL facets are triangles".to_string()
                    } else {
                        format!("expected \"vertex\", found {:?}", show(v.text))
                    };
                    return Err(lx.err(v.line, MeshErrorKind::Syntax(why)));
                }
                let mut p = [0.0; 3];
                for c in &mut p {
                    let (x, line) = number(&mut lx, &sec, found)?;
                    if !x.is_finite() {
                        let why = format!("facet {} has a NaN or infinite coordinate", found + 1);
                        return Err(lx.err(line, MeshErrorKind::Syntax(why)));
                    }
                    *c = x;
                }
                *slot = welder.add(p);
            }
            let end = lx.token(&sec, found)?;
            if !eq_ic(end.text, b"endloop") {
                let why = if eq_ic(end.text, b"vertex") {
                    "a facet has more than 3 vertices; STL facets are triangles".to_string()
                } else {
                    format!("expected \"endloop\", found {:?}", show(end.text))
                };
                return Err(lx.err(end.line, MeshErrorKind::Syntax(why)));
            }
            expect(&mut lx, b"endfacet", &sec, found)?;
            mesh.triangles.push(tri);
            mesh.triangle_lines.push(facet_line);
            mesh.triangle_refs.push(solid);
        }
    }
    // One solid gives no information beyond "the surface": no references.
    if solid <= 1 {
        mesh.triangle_refs.clear();
    }
    mesh.positions = welder.positions;
    Ok(mesh)
}

fn number(lx: &mut Lexer, sec: &Sec, found: usize) -> Result<(f64, u64), MeshError> {
    let tok = lx.token(sec, found)?;
    match parse_float(tok.text) {
        Some(v) => Ok((v, tok.line)),
        None => {
            let kind = MeshErrorKind::BadNumber {
                token: show(tok.text),
            };
            Err(lx.err(tok.line, kind))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A binary STL of `tris`, each three points.
    pub(crate) fn binary(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![b's'; 80];
        b[..12].copy_from_slice(b"solid binary");
        b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend_from_slice(&[0u8; 12]);
            for p in t {
                for c in p {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    #[test]
    fn ascii_welds_vertices_and_numbers_solids() {
        let text = "solid a\nfacet normal 0 0 -1\n outer loop\n  vertex 0 0 0\n  vertex 0 1 0\n  vertex 1 0 0\n endloop\nendfacet\nendsolid a\n\
                    solid b\n  facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 0 1\nendloop\nendfacet\nendsolid\n";
        let m = read("t.stl", text.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.triangle_refs, vec![1, 2]);
        assert_eq!(m.triangle_lines, vec![2, 11]);
    }

    #[test]
    fn binary_is_recognised_by_size_even_when_it_starts_with_solid() {
        let b = binary(&[
            [[0., 0., 0.], [0., 1., 0.], [1., 0., 0.]],
            [[-0., 0., 0.], [1., 0., 0.], [0., 0., 1.]],
        ]);
        assert!(is_binary(&b) && sniff(&b));
        let m = read("b.stl", &b).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles[1], [0, 2, 3]);
        assert!(m.triangle_lines.is_empty());
    }

    #[test]
    fn errors_name_the_line() {
        let e = read("t.stl", b"solid\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\n")
            .unwrap_err();
        assert_eq!(e.line, Some(6));
        assert!(e.to_string().contains("fewer than 3"), "{e}");
        let e = read(
            "t.stl",
            b"solid\nfacet normal 0 0 1\nouter loop\nvertex 0 x 0\n",
        )
        .unwrap_err();
        assert_eq!(
            (e.kind, e.line),
            (MeshErrorKind::BadNumber { token: "x".into() }, Some(4))
        );
        let e = read("t.stl", b"solid\nfacet normal 0 0 1\nouter loop\n").unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::Truncated { .. }), "{e}");
        let e = read("t.stl", b"hello").unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::NotAMesh(_)));
        let mut b = binary(&[[[0., 0., 0.], [0., 1., 0.], [1., 0., 0.]]]);
        b[84 + 12 + 4..84 + 12 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
        let e = read("b.stl", &b).unwrap_err();
        assert!(e.to_string().contains("facet 1"), "{e}");
    }
}
