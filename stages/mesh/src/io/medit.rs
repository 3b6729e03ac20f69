//! Medit `.mesh` (ASCII) reader.
//!
//! The format is a sequence of `Keyword count entries...` sections separated by
//! arbitrary whitespace; `#` starts a comment anywhere. `Vertices`, `Triangles`,
//! `Tetrahedra` and `Hexahedra` are read; sections whose entry size is known
//! (see [`skipped_entry_tokens`]) are skipped by count, so a truncated one is
//! reported; any other keyword is skipped up to the next token that looks like a
//! keyword (a letter that does not start `nan`/`inf`), which also covers
//! solution-style sections and string-valued ones such as `Identifier`.
//! Keywords are case-sensitive, as in Medit. Binary `.meshb` is refused.

use super::lexer::{Lexer, Sec, looks_like_keyword, parse_float, parse_int, show};
use crate::{MeshError, MeshErrorKind, RawMesh};

/// Keywords read (or checked) rather than skipped.
const READ_KEYWORDS: &[&[u8]] = &[
    b"MeshVersionFormatted",
    b"Dimension",
    b"Vertices",
    b"Triangles",
    b"Tetrahedra",
    b"Hexahedra",
];

/// Tokens per entry of the sections that are skipped by count, where libMeshb
/// fixes the entry size (`dim` coordinates for vector sections).
fn skipped_entry_tokens(keyword: &[u8], dim: usize) -> Option<usize> {
    Some(match keyword {
        b"Corners"
        | b"Ridges"
        | b"RequiredVertices"
        | b"RequiredEdges"
        | b"RequiredTriangles"
        | b"RequiredQuadrilaterals"
        | b"RequiredTetrahedra"
        | b"RequiredHexahedra" => 1,
        b"NormalAtVertices" | b"TangentAtVertices" => 2,
        b"Edges"
        | b"NormalAtTriangleVertices"
        | b"NormalAtQuadrilateralVertices"
        | b"TangentAtEdgeVertices" => 3,
        b"EdgesP2" => 4,
        b"Quadrilaterals" => 5,
        b"Pyramids" => 6,
        b"Prisms" | b"TrianglesP2" => 7,
        b"QuadrilateralsQ2" => 10,
        b"TetrahedraP2" => 11,
        b"HexahedraQ2" => 28,
        b"Normals" | b"Tangents" => dim,
        _ => return None,
    })
}

/// A keyword this reader knows: a file starting with anything else is not Medit.
fn is_known_keyword(t: &[u8]) -> bool {
    READ_KEYWORDS.contains(&t) || skipped_entry_tokens(t, 3).is_some()
}

/// libMeshb's binary files start with the integer 1 in either byte order.
pub(crate) fn is_meshb(bytes: &[u8]) -> bool {
    bytes.starts_with(&[1, 0, 0, 0]) || bytes.starts_with(&[0, 0, 0, 1])
}

/// Whether the first token (after comments) is a Medit keyword.
pub(crate) fn sniff(bytes: &[u8]) -> bool {
    let mut lx = Lexer::new("", bytes, true);
    lx.next().is_some_and(|t| is_known_keyword(t.text))
}

/// Reads a Medit ASCII mesh.
pub(crate) fn read(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    if is_meshb(bytes) {
        return Err(MeshError::in_file(
            file,
            MeshErrorKind::Unsupported(
                "binary Medit (.meshb) files; convert to ASCII .mesh (e.g. with Gmsh or meshio)"
                    .into(),
            ),
        ));
    }
    let mut lx = Lexer::new(file, bytes, true);
    let first = lx
        .peek()
        .ok_or_else(|| MeshError::in_file(file, MeshErrorKind::Empty))?;
    if !is_known_keyword(first.text) {
        let found = if first.text.iter().all(|b| b.is_ascii_graphic()) {
            format!("{:?}", show(first.text))
        } else {
            "binary data".to_string()
        };
        let why =
            format!("expected a Medit .mesh keyword such as MeshVersionFormatted, found {found}");
        return Err(lx.err(first.line, MeshErrorKind::NotAMesh(why)));
    }
    let mut mesh = RawMesh {
        source: file.to_string(),
        ..RawMesh::default()
    };
    let mut dim = 3usize;
    let mut vertices_seen = false;
    let mut deferred = false;
    while let Some(tok) = lx.next() {
        let line = tok.line;
        match tok.text {
            b"End" => break,
            b"MeshVersionFormatted" => {
                let (v, l) = lx.int(&Sec::new("MeshVersionFormatted", 1), 0)?;
                if !(1..=4).contains(&v) {
                    let what = format!("Medit MeshVersionFormatted {v} (known: 1 to 4)");
                    return Err(lx.err(l, MeshErrorKind::Unsupported(what)));
                }
            }
            b"Dimension" => {
                let (d, l) = lx.int(&Sec::new("Dimension", 1), 0)?;
                dim = match d {
                    2 | 3 => d as usize,
                    _ => {
                        let what = format!("Medit Dimension {d} (only 2 and 3 exist)");
                        return Err(lx.err(l, MeshErrorKind::Unsupported(what)));
                    }
                };
            }
            b"Vertices" => {
                read_vertices(&mut lx, dim, &mut mesh.positions)?;
                vertices_seen = true;
            }
            b"Triangles" | b"Tetrahedra" | b"Hexahedra" => {
                let nv = vertices_seen.then_some(mesh.positions.len());
                deferred |= nv.is_none();
                match tok.text {
                    b"Triangles" => read_cells(
                        &mut lx,
                        "Triangles",
                        "triangle",
                        nv,
                        &mut mesh.triangles,
                        Some(&mut mesh.triangle_lines),
                        Some(&mut mesh.triangle_refs),
                    )?,
                    b"Tetrahedra" => read_cells(
                        &mut lx,
                        "Tetrahedra",
                        "tetrahedron",
                        nv,
                        &mut mesh.tets,
                        Some(&mut mesh.tet_lines),
                        None,
                    )?,
                    _ => read_cells(
                        &mut lx,
                        "Hexahedra",
                        "hexahedron",
                        nv,
                        &mut mesh.hexes,
                        None,
                        None,
                    )?,
                }
            }
            kw if looks_like_keyword(kw) => match skipped_entry_tokens(kw, dim) {
                Some(per) => skip_section(&mut lx, kw, per)?,
                None => {
                    while lx.peek().is_some_and(|t| !looks_like_keyword(t.text)) {
                        lx.next();
                    }
                }
            },
            other => {
                let why = format!("expected a Medit keyword, found {:?}", show(other));
                return Err(lx.err(line, MeshErrorKind::Syntax(why)));
            }
        }
    }
    if deferred {
        check_deferred(&mesh)?;
    }
    Ok(mesh)
}

fn read_vertices(lx: &mut Lexer, dim: usize, out: &mut Vec<[f64; 3]>) -> Result<(), MeshError> {
    let n = lx.count("Vertices", dim + 1)?;
    let sec = Sec::new("Vertices", n);
    out.reserve(n);
    for i in 0..n {
        let mut p = [0.0; 3];
        for c in p.iter_mut().take(dim) {
            let (v, line) = lx.float(&sec, i)?;
            if !v.is_finite() {
                let kind = MeshErrorKind::NonFiniteCoordinate { vertex: out.len() };
                return Err(lx.err(line, kind));
            }
            *c = v;
        }
        reference(lx, &sec, i)?;
        out.push(p);
    }
    Ok(())
}

/// The reference column: it must be there and be a number, or the columns
/// are misaligned and later errors would be baffling. Returns it as an
/// integer (0 when written as a non-integral number, which some writers do
/// for vertices).
#[inline]
fn reference(lx: &mut Lexer, sec: &Sec, found: usize) -> Result<i64, MeshError> {
    let tok = lx.token(sec, found)?;
    if let Some(v) = parse_int(tok.text) {
        return Ok(v);
    }
    match tok.text[0] {
        b'0'..=b'9' | b'-' | b'+' | b'.' => Ok(0),
        _ if parse_float(tok.text).is_some() => Ok(0),
        _ => Err(lx.not_a_number(tok, sec, found)),
    }
}

/// Reads `count` cells of `N` 1-based indices plus a reference. With `nv` known
/// indices are checked here, otherwise later by [`check_deferred`].
fn read_cells<const N: usize>(
    lx: &mut Lexer,
    section: &'static str,
    element: &str,
    nv: Option<usize>,
    out: &mut Vec<[usize; N]>,
    mut lines: Option<&mut Vec<u64>>,
    mut refs: Option<&mut Vec<i64>>,
) -> Result<(), MeshError> {
    let n = lx.count(section, N + 1)?;
    let sec = Sec::new(section, n);
    out.reserve(n);
    if let Some(l) = lines.as_deref_mut() {
        l.reserve(n);
    }
    let limit = nv.map_or(i64::MAX, |nv| nv as i64);
    for i in 0..n {
        let mut cell = [0usize; N];
        let mut first_line = 0;
        for (k, c) in cell.iter_mut().enumerate() {
            let (v, line) = lx.int(&sec, i)?;
            if k == 0 {
                first_line = line;
            }
            if v < 1 || v > limit {
                let kind = MeshErrorKind::IndexOutOfRange {
                    element: format!("{element} {}", out.len() + 1),
                    index: v,
                    vertices: nv.unwrap_or(0),
                };
                return Err(lx.err(line, kind));
            }
            *c = (v - 1) as usize;
        }
        let r = reference(lx, &sec, i)?;
        if let Some(refs) = refs.as_deref_mut() {
            refs.push(r);
        }
        out.push(cell);
        if let Some(l) = lines.as_deref_mut() {
            l.push(first_line);
        }
    }
    Ok(())
}

fn skip_section(lx: &mut Lexer, keyword: &[u8], per: usize) -> Result<(), MeshError> {
    let name = String::from_utf8_lossy(keyword).into_owned();
    let n = lx.count(&name, per)?;
    let sec = Sec::new(&name, n);
    for i in 0..n {
        for _ in 0..per {
            let tok = lx.token(&sec, i)?;
            if looks_like_keyword(tok.text) {
                return Err(lx.not_a_number(tok, &sec, i));
            }
        }
    }
    Ok(())
}

/// Elements that came before `Vertices` are checked once the vertex count is known.
fn check_deferred(mesh: &RawMesh) -> Result<(), MeshError> {
    let nv = mesh.positions.len();
    let bad = |element: String, index: usize, line: Option<u64>| {
        let kind = MeshErrorKind::IndexOutOfRange {
            element,
            index: index as i64 + 1,
            vertices: nv,
        };
        match line {
            Some(l) => MeshError::at(&mesh.source, l, kind),
            None => MeshError::in_file(&mesh.source, kind),
        }
    };
    for (t, tet) in mesh.tets.iter().enumerate() {
        if let Some(&v) = tet.iter().find(|&&v| v >= nv) {
            return Err(bad(format!("tetrahedron {}", t + 1), v, mesh.tet_line(t)));
        }
    }
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if let Some(&v) = tri.iter().find(|&&v| v >= nv) {
            return Err(bad(format!("triangle {}", t + 1), v, None));
        }
    }
    for (h, hex) in mesh.hexes.iter().enumerate() {
        if let Some(&v) = hex.iter().find(|&&v| v >= nv) {
            return Err(bad(format!("hexahedron {}", h + 1), v, None));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kind(text: &str) -> (MeshErrorKind, Option<u64>) {
        let e = read("t.mesh", text.as_bytes()).unwrap_err();
        (e.kind, e.line)
    }

    #[test]
    fn dialects_comments_exponents_and_skipped_sections() {
        let text = "# a comment line\n  MeshVersionFormatted\n1\nDimension\n3\n\
            Vertices # trailing comment\n4\n\
            0 0 0 1\n1.0E+00 0 0 1\n0 1e0 0 2\n0 0 2.5e-1 0\n\
            Edges 2\n1 2 0\n2 3 0\n\
            Corners\n2\n1\n2\n\
            RequiredVertices 1 4\n\
            Normals 1 0 0 1\nNormalAtVertices 1 1 1\n\
            SomethingNew 3 1 2\n\"a string\" 7\n\
            Triangles\n1\n1 2 3 5\n\
            Tetrahedra 1\n1 2 3 4 # c\n 0\n\
            Hexahedra 0\n\
            End\nignored after End";
        let m = read("t.mesh", text.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.positions[1], [1.0, 0.0, 0.0]);
        assert_eq!(m.positions[3], [0.0, 0.0, 0.25]);
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        assert_eq!(m.triangle_refs, vec![5]);
        assert_eq!(m.triangle_lines, vec![26]);
        assert_eq!(m.tets, vec![[0, 1, 2, 3]]);
        assert_eq!(m.tet_lines, vec![28]);
        assert_eq!(m.source, "t.mesh");
    }

    #[test]
    fn hexahedra_and_dimension_two() {
        let mut text = String::from("MeshVersionFormatted 2\nDimension 3\nVertices 8\n");
        for i in 0..8 {
            text += &format!("{} {} {} 0\n", i & 1, (i >> 1) & 1, i >> 2);
        }
        text += "Hexahedra 1\n1 2 4 3 5 6 8 7 3\n";
        let m = read("h.mesh", text.as_bytes()).unwrap();
        assert_eq!(m.hexes, vec![[0, 1, 3, 2, 4, 5, 7, 6]]);
        assert!(m.tets.is_empty());
        let m = read(
            "d.mesh",
            b"Dimension 2 Vertices 3 0 0 0 1 0 0 0 1 0 Triangles 1 1 2 3 0",
        )
        .unwrap();
        assert_eq!(m.positions[1], [1.0, 0.0, 0.0]);
        assert_eq!(m.triangles.len(), 1);
    }

    #[test]
    fn elements_before_vertices_are_checked_at_the_end() {
        let ok = "Dimension 3 Tetrahedra 1 1 2 3 4 0 Vertices 4 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 0";
        assert_eq!(read("t.mesh", ok.as_bytes()).unwrap().tets.len(), 1);
        let bad =
            "Dimension 3\nTetrahedra 1\n1 2 3 5 0\nVertices 4 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 0";
        let (k, line) = kind(bad);
        assert_eq!(line, Some(3));
        assert!(matches!(
            k,
            MeshErrorKind::IndexOutOfRange {
                index: 5,
                vertices: 4,
                ..
            }
        ));
    }

    #[test]
    fn errors() {
        assert_eq!(kind("  \n# only a comment\n"), (MeshErrorKind::Empty, None));
        assert!(matches!(kind("hello world").0, MeshErrorKind::NotAMesh(_)));
        let e = read("b.meshb", &[1, 0, 0, 0, 2, 0, 0, 0]).unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::Unsupported(_)));
        assert!(matches!(
            kind("MeshVersionFormatted 9").0,
            MeshErrorKind::Unsupported(_)
        ));
        assert!(matches!(
            kind("Dimension 4").0,
            MeshErrorKind::Unsupported(_)
        ));

        let head = "MeshVersionFormatted 2\nDimension 3\nVertices\n4\n0 0 0 0\n1 0 0 0\n0 1 0 0\n";
        let (k, line) = kind(&format!("{head}0 0 1x 0\n"));
        assert_eq!(k, MeshErrorKind::BadNumber { token: "1x".into() });
        assert_eq!(line, Some(8));
        let (k, line) = kind(&format!("{head}0 0 inf 0\n"));
        assert_eq!(
            (k, line),
            (MeshErrorKind::NonFiniteCoordinate { vertex: 3 }, Some(8))
        );
        // Realistic widths, so the count check passes and the reader meets the end.
        let wide = "Vertices\n4\n0.0 0.0 0.0 0\n1.0 0.0 0.0 0\n0.0 1.0 0.0 0\n0.0 0.0";
        let (k, line) = kind(wide);
        let expect = MeshErrorKind::Truncated {
            section: "Vertices".into(),
            expected: 4,
            found: 3,
        };
        assert_eq!((k, line), (expect, Some(6)));
        let (k, line) = kind(&format!("{head}0 0"));
        let expect = MeshErrorKind::CountTooLarge {
            section: "Vertices".into(),
            count: 4,
            limit: 3,
        };
        assert_eq!((k, line), (expect, Some(4)));
        let (k, line) = kind(&format!("{head}Tetrahedra 0\n"));
        assert!(matches!(k, MeshErrorKind::Syntax(_)), "{k:?}");
        assert_eq!(line, Some(8));

        let full = format!("{head}0 0 1 0\nTetrahedra\n2\n1 2 3 4 0\n1 2 3 0 0\n");
        let (k, line) = kind(&full);
        let expect = MeshErrorKind::IndexOutOfRange {
            element: "tetrahedron 2".into(),
            index: 0,
            vertices: 4,
        };
        assert_eq!((k, line), (expect, Some(12)));
        let (k, line) = kind(&format!("{head}0 0 1 0\nTetrahedra\n99999999\n1 2 3 4 0\n"));
        assert!(
            matches!(
                k,
                MeshErrorKind::CountTooLarge {
                    count: 99999999,
                    ..
                }
            ),
            "{k:?}"
        );
        assert_eq!(line, Some(10));
        let (k, _) = kind(&format!("{head}0 0 1 0\nEdges 2\n100 200 0\n"));
        assert!(
            matches!(
                k,
                MeshErrorKind::Truncated {
                    expected: 2,
                    found: 1,
                    ..
                }
            ),
            "{k:?}"
        );
        let (k, line) = kind(&format!("{head}0 0 1 0\n17\n"));
        assert!(matches!(k, MeshErrorKind::Syntax(_)));
        assert_eq!(line, Some(9));
    }
}
