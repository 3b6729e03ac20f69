//! PLY reader (Turk's polygon file format), ASCII and binary of either byte
//! order.
//!
//! The header (`ply`, `format ascii|binary_little_endian|binary_big_endian
//! 1.0`, `comment`/`obj_info` lines, `element NAME COUNT` each followed by
//! its `property TYPE NAME` or `property list COUNT_TYPE TYPE NAME` lines,
//! `end_header`) declares every element. `vertex` gives the positions from
//! its `x`, `y`, `z` properties (any numeric type), `face` the polygons from
//! its `vertex_indices` (or `vertex_index`) list, 0-based; polygons are split
//! into fans from their first corner. Other properties and elements are read
//! past by their declared types. Counts are checked against the file size
//! before anything is allocated.

use super::lexer::{parse_float, parse_int, show};
use crate::{MeshError, MeshErrorKind, RawMesh};

/// Whether the file starts with the PLY magic line.
pub(crate) fn sniff(bytes: &[u8]) -> bool {
    bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n")
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// A scalar type of a property, with its size in bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &[u8]) -> Option<Scalar> {
        Some(match name {
            b"char" | b"int8" => Scalar::I8,
            b"uchar" | b"uint8" => Scalar::U8,
            b"short" | b"int16" => Scalar::I16,
            b"ushort" | b"uint16" => Scalar::U16,
            b"int" | b"int32" => Scalar::I32,
            b"uint" | b"uint32" => Scalar::U32,
            b"float" | b"float32" => Scalar::F32,
            b"double" | b"float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Debug, Clone)]
struct Property {
    name: Vec<u8>,
    /// `Some(count type)` for a list.
    list: Option<Scalar>,
    value: Scalar,
}

#[derive(Debug, Clone)]
struct Element {
    name: Vec<u8>,
    count: usize,
    properties: Vec<Property>,
    line: u64,
}

/// A cursor over the body: ASCII tokens with lines, or binary values.
struct Body<'a> {
    file: &'a str,
    bytes: &'a [u8],
    pos: usize,
    line: u64,
    encoding: Encoding,
}

impl Body<'_> {
    fn err(&self, kind: MeshErrorKind) -> MeshError {
        match self.encoding {
            Encoding::Ascii => MeshError::at(self.file, self.line, kind),
            _ => MeshError::in_file(self.file, kind),
        }
    }

    fn truncated(&self, element: &Element, found: usize) -> MeshError {
        self.err(MeshErrorKind::Truncated {
            section: format!("element {}", String::from_utf8_lossy(&element.name)),
            expected: element.count,
            found,
        })
    }

    /// The next value of type `ty` as f64 (integers up to 2^53 are exact).
    fn value(&mut self, ty: Scalar, element: &Element, found: usize) -> Result<f64, MeshError> {
        match self.encoding {
            Encoding::Ascii => {
                while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
                    if self.bytes[self.pos] == b'\n' {
                        self.line += 1;
                    }
                    self.pos += 1;
                }
                let start = self.pos;
                while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
                    self.pos += 1;
                }
                if start == self.pos {
                    return Err(self.truncated(element, found));
                }
                let tok = &self.bytes[start..self.pos];
                let v = match ty {
                    Scalar::F32 | Scalar::F64 => parse_float(tok),
                    _ => parse_int(tok).map(|v| v as f64),
                };
                v.ok_or_else(|| self.err(MeshErrorKind::BadNumber { token: show(tok) }))
            }
            _ => {
                let n = ty.size();
                let Some(raw) = self.bytes.get(self.pos..self.pos + n) else {
                    return Err(self.truncated(element, found));
                };
                self.pos += n;
                let mut b = [0u8; 8];
                b[..n].copy_from_slice(raw);
                if self.encoding == Encoding::Big {
                    b[..n].reverse();
                }
                Ok(match ty {
                    Scalar::I8 => b[0] as i8 as f64,
                    Scalar::U8 => b[0] as f64,
                    Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F64 => f64::from_le_bytes(b),
                })
            }
        }
    }
}

fn header_error(file: &str, line: u64, why: String) -> MeshError {
    MeshError::at(file, line, MeshErrorKind::Syntax(why))
}

/// Parses the header; returns the encoding, the elements and the body offset.
fn header(file: &str, bytes: &[u8]) -> Result<(Encoding, Vec<Element>, usize, u64), MeshError> {
    let mut pos = 0;
    let mut line = 0u64;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            let kind = MeshErrorKind::Truncated {
                section: "header".into(),
                expected: 1,
                found: 0,
            };
            return Err(MeshError::at(file, line.max(1), kind));
        };
        let text = &bytes[pos..pos + len];
        pos += len + 1;
        line += 1;
        let text = text.strip_suffix(b"\r").unwrap_or(text);
        let words: Vec<&[u8]> = text
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty())
            .collect();
        match words.first().copied() {
            _ if line == 1 => {
                if text != b"ply" {
                    let why = "expected a PLY file starting with the line \"ply\"".to_string();
                    return Err(MeshError::at(file, 1, MeshErrorKind::NotAMesh(why)));
                }
            }
            None | Some(b"comment") | Some(b"obj_info") => {}
            Some(b"format") => {
                encoding = Some(match words.get(1).copied() {
                    Some(b"ascii") => Encoding::Ascii,
                    Some(b"binary_little_endian") => Encoding::Little,
                    Some(b"binary_big_endian") => Encoding::Big,
                    other => {
                        let what = format!("PLY format {:?}", other.map(show).unwrap_or_default());
                        return Err(MeshError::at(file, line, MeshErrorKind::Unsupported(what)));
                    }
                });
            }
            Some(b"element") => {
                let (Some(name), Some(count)) =
                    (words.get(1), words.get(2).and_then(|c| parse_int(c)))
                else {
                    return Err(header_error(
                        file,
                        line,
                        "expected \"element NAME COUNT\"".into(),
                    ));
                };
                if count < 0 {
                    return Err(header_error(
                        file,
                        line,
                        format!("element count {count} is negative"),
                    ));
                }
                elements.push(Element {
                    name: name.to_vec(),
                    count: count as usize,
                    properties: Vec::new(),
                    line,
                });
            }
            Some(b"property") => {
                let Some(element) = elements.last_mut() else {
                    return Err(header_error(
                        file,
                        line,
                        "a property before any element".into(),
                    ));
                };
                let property = if words.get(1).copied() == Some(b"list") {
                    match (
                        words.get(2).and_then(|t| Scalar::parse(t)),
                        words.get(3).and_then(|t| Scalar::parse(t)),
                        words.get(4),
                    ) {
                        (Some(count), Some(value), Some(name)) => Property {
                            name: name.to_vec(),
                            list: Some(count),
                            value,
                        },
                        _ => {
                            let why = "expected \"property list COUNT_TYPE TYPE NAME\" with numeric types".into();
                            return Err(header_error(file, line, why));
                        }
                    }
                } else {
                    match (words.get(1).and_then(|t| Scalar::parse(t)), words.get(2)) {
                        (Some(value), Some(name)) => Property {
                            name: name.to_vec(),
                            list: None,
                            value,
                        },
                        _ => {
                            let why = "expected \"property TYPE NAME\" with a numeric type".into();
                            return Err(header_error(file, line, why));
                        }
                    }
                };
                element.properties.push(property);
            }
            Some(b"end_header") => break,
            Some(other) => {
                let why = format!("unknown PLY header line starting with {:?}", show(other));
                return Err(header_error(file, line, why));
            }
        }
    }
    let encoding = encoding
        .ok_or_else(|| header_error(file, line, "the header has no \"format\" line".into()))?;
    Ok((encoding, elements, pos, line + 1))
}

/// Reads a PLY file.
pub(crate) fn read(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let (encoding, elements, start, line) = header(file, bytes)?;
    let rest = bytes.len() - start;
    for e in &elements {
        // Each entry takes at least one byte per scalar property (binary) or
        // two per value (ASCII), so a count beyond that is a lie.
        let per: usize = e
            .properties
            .iter()
            .map(|p| if p.list.is_some() { 1 } else { p.value.size() })
            .sum::<usize>()
            .max(1);
        let per = if encoding == Encoding::Ascii {
            2 * e.properties.len().max(1)
        } else {
            per
        };
        let limit = (rest as u64 + 1) / per as u64;
        if e.count as u64 > limit {
            let kind = MeshErrorKind::CountTooLarge {
                section: format!("element {}", String::from_utf8_lossy(&e.name)),
                count: e.count as u64,
                limit,
            };
            return Err(MeshError::at(file, e.line, kind));
        }
    }
    let mut body = Body {
        file,
        bytes,
        pos: start,
        line,
        encoding,
    };
    let mut mesh = RawMesh {
        source: file.to_string(),
        ..RawMesh::default()
    };
    let mut seen_vertices = false;
    for e in &elements {
        match e.name.as_slice() {
            b"vertex" => {
                let coordinate = |c: &[u8]| {
                    e.properties
                        .iter()
                        .position(|p| p.name == c && p.list.is_none())
                };
                let (Some(x), Some(y), Some(z)) =
                    (coordinate(b"x"), coordinate(b"y"), coordinate(b"z"))
                else {
                    let why = "element vertex needs properties x, y and z".to_string();
                    return Err(header_error(file, e.line, why));
                };
                mesh.positions.reserve(e.count);
                for i in 0..e.count {
                    let mut p = [0.0; 3];
                    for (k, prop) in e.properties.iter().enumerate() {
                        let v = read_property(&mut body, prop, e, i)?;
                        let slot = [x, y, z].iter().position(|&c| c == k);
                        if let (Some(c), Some(v)) = (slot, v) {
                            if !v.is_finite() {
                                let kind = MeshErrorKind::NonFiniteCoordinate { vertex: i };
                                return Err(body.err(kind));
                            }
                            p[c] = v;
                        }
                    }
                    mesh.positions.push(p);
                }
                seen_vertices = true;
            }
            b"face" => {
                let Some(list) = e.properties.iter().position(|p| {
                    p.list.is_some() && (p.name == b"vertex_indices" || p.name == b"vertex_index")
                }) else {
                    let why = "element face needs a list property vertex_indices".to_string();
                    return Err(header_error(file, e.line, why));
                };
                if !seen_vertices {
                    let why = "element face comes before element vertex".to_string();
                    return Err(header_error(file, e.line, why));
                }
                let nv = mesh.positions.len();
                for i in 0..e.count {
                    for (k, prop) in e.properties.iter().enumerate() {
                        if k != list {
                            read_property(&mut body, prop, e, i)?;
                            continue;
                        }
                        let line = body.line;
                        let n = body.value(prop.list.unwrap_or(Scalar::U8), e, i)?;
                        if !(3.0..=1e6).contains(&n) {
                            let why =
                                format!("face {} has {n} corners; a face needs at least 3", i + 1);
                            return Err(body.err(MeshErrorKind::Syntax(why)));
                        }
                        let mut corners = Vec::with_capacity(n as usize);
                        for _ in 0..n as usize {
                            let v = body.value(prop.value, e, i)?;
                            if !(v >= 0.0 && v < nv as f64 && v.fract() == 0.0) {
                                let kind = MeshErrorKind::IndexOutOfRange {
                                    element: format!("face {}", i + 1),
                                    index: v as i64,
                                    vertices: nv,
                                };
                                return Err(body.err(kind));
                            }
                            corners.push(v as usize);
                        }
                        for c in 1..corners.len() - 1 {
                            mesh.triangles
                                .push([corners[0], corners[c], corners[c + 1]]);
                            if encoding == Encoding::Ascii {
                                mesh.triangle_lines.push(line.max(body.line));
                            }
                        }
                    }
                }
            }
            _ => {
                for i in 0..e.count {
                    for prop in &e.properties {
                        read_property(&mut body, prop, e, i)?;
                    }
                }
            }
        }
    }
    Ok(mesh)
}

/// Reads one property of one entry; a scalar's value, `None` for a list.
fn read_property(
    body: &mut Body,
    prop: &Property,
    element: &Element,
    found: usize,
) -> Result<Option<f64>, MeshError> {
    match prop.list {
        None => body.value(prop.value, element, found).map(Some),
        Some(count_type) => {
            let n = body.value(count_type, element, found)?;
            if !(0.0..=1e6).contains(&n) {
                let why = format!("a list of {n} entries");
                return Err(body.err(MeshErrorKind::Syntax(why)));
            }
            for _ in 0..n as usize {
                body.value(prop.value, element, found)?;
            }
            Ok(None)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 2\nproperty list uchar int vertex_indices\nproperty int flags\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";

    #[test]
    fn ascii_with_extra_properties_and_elements() {
        let text =
            format!("{HEAD}0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0 0\n4 0 1 2 3 7\n3 0 2 1 0\n0 1\n");
        assert!(sniff(text.as_bytes()));
        let m = read("t.ply", text.as_bytes()).unwrap();
        assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 1]]);
        assert_eq!(m.triangle_lines, vec![20, 20, 21]);
    }

    #[test]
    fn binary_both_byte_orders() {
        for (format, big) in [("binary_little_endian", false), ("binary_big_endian", true)] {
            let mut b = format!("ply\nformat {format} 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n").into_bytes();
            for p in [[0.0f64, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.5]] {
                for c in p {
                    b.extend_from_slice(&if big {
                        c.to_be_bytes()
                    } else {
                        c.to_le_bytes()
                    });
                }
            }
            b.push(3);
            for v in [0u32, 1, 2] {
                b.extend_from_slice(&if big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            let m = read("b.ply", &b).unwrap();
            assert_eq!(m.positions[2], [0.0, 3.0, 0.5]);
            assert_eq!(m.triangles, vec![[0, 1, 2]]);
        }
    }

    #[test]
    fn errors() {
        let e = read(
            "t.ply",
            format!("{HEAD}0 0 0 0\n1 0 0 0\n1 1 0 0\n0 1 0 0\n3 0 1 9 0\n").as_bytes(),
        )
        .unwrap_err();
        assert!(
            matches!(e.kind, MeshErrorKind::IndexOutOfRange { index: 9, .. }),
            "{e}"
        );
        assert_eq!(e.line, Some(20));
        let e = read("t.ply", format!("{HEAD}0 0 0 0\n1 0 0 0\n").as_bytes()).unwrap_err();
        assert!(
            matches!(
                e.kind,
                MeshErrorKind::CountTooLarge { .. } | MeshErrorKind::Truncated { .. }
            ),
            "{e}"
        );
        let e = read(
            "t.ply",
            b"ply\nformat ascii 1.0\nelement vertex 99999999\nproperty float x\nend_header\n0\n",
        )
        .unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::CountTooLarge { .. }), "{e}");
        assert_eq!(e.line, Some(3));
        let e = read("t.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n").unwrap_err();
        assert!(e.to_string().contains("x, y and z"), "{e}");
        let e = read(
            "t.ply",
            b"ply\nformat binary_middle_endian 1.0\nend_header\n",
        )
        .unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::Unsupported(_)));
        let e = read(
            "t.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
        )
        .unwrap_err();
        assert!(matches!(e.kind, MeshErrorKind::Truncated { .. }));
    }
}
