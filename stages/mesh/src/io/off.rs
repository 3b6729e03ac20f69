//! OFF reader (Geomview's object file format): `OFF` (or `COFF`, `NOFF`,
//! `CNOFF`, whose extra per-vertex colour and normal columns are skipped),
//! then `vertices faces edges`, one vertex per line (`x y z ...`), one face
//! per line (`n i1 ... in`, 0-based, then an optional colour). `#` starts a
//! comment. Polygons are split into fans from their first corner.

use super::lexer::{Lexer, Sec, parse_float, parse_int, show};
use crate::{MeshError, MeshErrorKind, RawMesh};

const KEYWORDS: [&[u8]; 4] = [b"OFF", b"COFF", b"NOFF", b"CNOFF"];

/// Whether the first token is an OFF keyword.
pub(crate) fn sniff(bytes: &[u8]) -> bool {
    let mut lx = Lexer::new("", bytes, true);
    lx.next().is_some_and(|t| KEYWORDS.contains(&t.text))
}

/// The numbers of one line (comments dropped), with the line's number.
fn line_numbers<'a>(lx: &mut Lexer<'a>) -> Option<(Vec<&'a [u8]>, u64)> {
    loop {
        lx.skip_space();
        if lx.pos >= lx.bytes.len() {
            return None;
        }
        let line = lx.line;
        let text = lx.line_text();
        let text = match text.iter().position(|&b| b == b'#') {
            Some(c) => &text[..c],
            None => text,
        };
        let words: Vec<&[u8]> = text
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty())
            .collect();
        if !words.is_empty() {
            return Some((words, line));
        }
    }
}

/// Reads an OFF file.
pub(crate) fn read(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let mut lx = Lexer::new(file, bytes, true);
    let first = lx
        .next()
        .ok_or_else(|| MeshError::in_file(file, MeshErrorKind::Empty))?;
    if !KEYWORDS.contains(&first.text) {
        let why = format!(
            "expected an OFF file starting with OFF, found {:?}",
            show(first.text)
        );
        return Err(lx.err(first.line, MeshErrorKind::NotAMesh(why)));
    }
    let (nv, nf) = {
        let (v, l) = lx.int(&Sec::new("OFF counts", 3), 0)?;
        let nv = lx.check_count(l, "OFF vertices", v, 6)?;
        let (f, l) = lx.int(&Sec::new("OFF counts", 3), 1)?;
        let nf = lx.check_count(l, "OFF faces", f, 8)?;
        lx.int(&Sec::new("OFF counts", 3), 2)?;
        (nv, nf)
    };
    let mut mesh = RawMesh {
        source: file.to_string(),
        ..RawMesh::default()
    };
    mesh.positions.reserve(nv);
    let truncated = |lx: &Lexer, section: &str, expected, found| {
        let kind = MeshErrorKind::Truncated {
            section: section.into(),
            expected,
            found,
        };
        lx.err(lx.last_line, kind)
    };
    for i in 0..nv {
        let (words, line) =
            line_numbers(&mut lx).ok_or_else(|| truncated(&lx, "vertices", nv, i))?;
        if words.len() < 3 {
            let why = format!("vertex {} needs three coordinates", i + 1);
            return Err(MeshError::at(file, line, MeshErrorKind::Syntax(why)));
        }
        let mut p = [0.0; 3];
        for (c, w) in p.iter_mut().zip(&words) {
            let x = parse_float(w).ok_or_else(|| {
                MeshError::at(file, line, MeshErrorKind::BadNumber { token: show(w) })
            })?;
            if !x.is_finite() {
                return Err(MeshError::at(
                    file,
                    line,
                    MeshErrorKind::NonFiniteCoordinate { vertex: i },
                ));
            }
            *c = x;
        }
        mesh.positions.push(p);
    }
    for i in 0..nf {
        let (words, line) = line_numbers(&mut lx).ok_or_else(|| truncated(&lx, "faces", nf, i))?;
        let int = |w: &[u8]| {
            parse_int(w).ok_or_else(|| {
                MeshError::at(file, line, MeshErrorKind::BadNumber { token: show(w) })
            })
        };
        let n = int(words[0])?;
        if n < 3 || words.len() < 1 + n as usize {
            let why = format!(
                "face {} declares {n} corners and lists {}; a face needs at least 3",
                i + 1,
                words.len() - 1
            );
            return Err(MeshError::at(file, line, MeshErrorKind::Syntax(why)));
        }
        let mut corners = Vec::with_capacity(n as usize);
        for w in &words[1..=n as usize] {
            let v = int(w)?;
            if v < 0 || v >= nv as i64 {
                let kind = MeshErrorKind::IndexOutOfRange {
                    element: format!("face {}", i + 1),
                    index: v,
                    vertices: nv,
                };
                return Err(MeshError::at(file, line, kind));
            }
            corners.push(v as usize);
        }
        for c in 1..corners.len() - 1 {
            mesh.triangles
                .push([corners[0], corners[c], corners[c + 1]]);
            mesh.triangle_lines.push(line);
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertices_faces_comments_and_colours() {
        let text = "OFF # a square\n4 2 0\n0 0 0\n1 0 0 # corner\n\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n3 0 2 1\n";
        assert!(sniff(text.as_bytes()));
        let m = read("t.off", text.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 1]]);
        assert_eq!(m.triangle_lines, vec![8, 8, 9]);
    }

    #[test]
    fn errors_name_the_line() {
        let e = read("t.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n").unwrap_err();
        assert_eq!(e.line, Some(6));
        assert!(matches!(
            e.kind,
            MeshErrorKind::IndexOutOfRange { index: 3, .. }
        ));
        let e = read("t.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n").unwrap_err();
        assert_eq!(e.line, Some(5));
        let e = read("t.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n").unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::Truncated { .. }), "{e}");
        let e = read("t.off", b"OFF\n999999 1 0\n0 0 0\n").unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::CountTooLarge { .. }));
        assert!(!sniff(b"ply\n"));
    }
}
