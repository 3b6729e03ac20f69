//! Gmsh `.msh` reader: ASCII 4.1 (entity blocks) and ASCII 2.x (which costs
//! little to support). Binary files and 4.0 are refused.
//!
//! Node tags may be sparse; they are mapped to 0-based indices in file order.
//! Triangles keep their physical surface as their reference (2.x: the first
//! element tag; 4.1: the first physical tag of their entity in `$Entities`).
//! Element types 4 (tet), 5 (hex) and 2 (triangle) are kept, others skipped
//! line by line; every other section is skipped up to its `$End...` line.
//! Element numbers in errors are Gmsh element tags, node numbers node tags.

use std::collections::HashMap;

use super::lexer::{Lexer, Sec, Tok, show};
use crate::{MeshError, MeshErrorKind, RawMesh};

/// Whether the bytes start like a Gmsh file.
pub(crate) fn sniff(bytes: &[u8]) -> bool {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    bytes[start..].starts_with(b"$MeshFormat")
}

#[derive(Clone, Copy, PartialEq)]
enum Version {
    V2,
    V41,
}

/// Node tag to 0-based index.
enum TagMap {
    Dense(Vec<usize>),
    Sparse(HashMap<u64, usize>),
}

impl TagMap {
    fn build(lx: &Lexer, tags: &[(u64, u64)]) -> Result<TagMap, MeshError> {
        let max = tags.iter().map(|t| t.0).max().unwrap_or(0);
        let duplicate = |&(tag, line): &(u64, u64)| {
            let why = format!("node tag {tag} appears twice in $Nodes");
            lx.err(line, MeshErrorKind::Syntax(why))
        };
        // A dense table costs at most a few times the node count; beyond that, hash.
        if max <= 2 * tags.len() as u64 + 1024 {
            let mut map = vec![usize::MAX; max as usize + 1];
            for (i, t) in tags.iter().enumerate() {
                if map[t.0 as usize] != usize::MAX {
                    return Err(duplicate(t));
                }
                map[t.0 as usize] = i;
            }
            Ok(TagMap::Dense(map))
        } else {
            let mut map = HashMap::with_capacity(tags.len());
            for (i, t) in tags.iter().enumerate() {
                if map.insert(t.0, i).is_some() {
                    return Err(duplicate(t));
                }
            }
            Ok(TagMap::Sparse(map))
        }
    }

    fn get(&self, tag: i64) -> Option<usize> {
        let tag = u64::try_from(tag).ok()?;
        match self {
            TagMap::Dense(m) => m
                .get(usize::try_from(tag).ok()?)
                .copied()
                .filter(|&i| i != usize::MAX),
            TagMap::Sparse(m) => m.get(&tag).copied(),
        }
    }
}

struct Reader<'a> {
    lx: Lexer<'a>,
    version: Version,
    mesh: RawMesh,
    map: Option<TagMap>,
    /// Version 4.1: the first physical tag of each surface entity, from
    /// `$Entities`, so triangles carry their physical surface.
    surface_physical: HashMap<i64, i64>,
}

/// Reads a Gmsh ASCII mesh.
pub(crate) fn read(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let mut lx = Lexer::new(file, bytes, false);
    let first = lx
        .next()
        .ok_or_else(|| MeshError::in_file(file, MeshErrorKind::Empty))?;
    if first.text != b"$MeshFormat" {
        let why = format!(
            "expected a Gmsh file starting with $MeshFormat, found {:?}",
            show(first.text)
        );
        return Err(lx.err(first.line, MeshErrorKind::NotAMesh(why)));
    }
    let sec = Sec::new("$MeshFormat", 3);
    let ver = lx.token(&sec, 0)?;
    let (file_type, line) = lx.int(&sec, 1)?;
    lx.int(&sec, 2)?;
    if file_type != 0 {
        let what = "binary Gmsh .msh files; save as ASCII (Gmsh: File > Export, format version 4.1, uncheck Binary)";
        return Err(lx.err(line, MeshErrorKind::Unsupported(what.into())));
    }
    let version = match ver.text {
        b"4.1" => Version::V41,
        v if v.starts_with(b"2.") || v == b"2" => Version::V2,
        v => {
            let what = format!(
                "Gmsh format version {}; save as version 4.1 or 2.2",
                show(v)
            );
            return Err(lx.err(ver.line, MeshErrorKind::Unsupported(what)));
        }
    };
    expect_end(&mut lx, "$MeshFormat")?;
    let mesh = RawMesh {
        source: file.to_string(),
        ..RawMesh::default()
    };
    let mut r = Reader {
        lx,
        version,
        mesh,
        map: None,
        surface_physical: HashMap::new(),
    };
    while let Some(tok) = r.lx.next() {
        match tok.text {
            b"$Entities" if r.version == Version::V41 => r.entities()?,
            b"$Nodes" => r.nodes(tok)?,
            b"$Elements" => r.elements(tok)?,
            t if t.first() == Some(&b'$') => skip_section(&mut r.lx, tok)?,
            t => {
                let why = format!("expected a $Section, found {:?}", show(t));
                return Err(r.lx.err(tok.line, MeshErrorKind::Syntax(why)));
            }
        }
    }
    Ok(r.mesh)
}

/// The next token must close `section`.
fn expect_end(lx: &mut Lexer, section: &str) -> Result<(), MeshError> {
    let end = format!("$End{}", &section[1..]);
    match lx.next() {
        Some(t) if t.text == end.as_bytes() => Ok(()),
        Some(t) => {
            let why = format!("expected {end}, found {:?}", show(t.text));
            Err(lx.err(t.line, MeshErrorKind::Syntax(why)))
        }
        None => Err(lx.truncated(&Sec::new(section, 1), 0)),
    }
}

fn skip_section(lx: &mut Lexer, start: Tok) -> Result<(), MeshError> {
    let name = String::from_utf8_lossy(start.text).into_owned();
    let mut end = b"$End".to_vec();
    end.extend_from_slice(&start.text[1..]);
    while let Some(t) = lx.next() {
        if t.text == end {
            return Ok(());
        }
    }
    Err(lx.truncated(&Sec::new(&name, 1), 0))
}

impl Reader<'_> {
    /// `$Entities` (4.1): points, curves, surfaces and volumes with their
    /// physical tags; only the surfaces' first physical tag is kept.
    fn entities(&mut self) -> Result<(), MeshError> {
        let lx = &mut self.lx;
        let mut counts = [0usize; 4];
        for c in counts.iter_mut() {
            *c = lx.count("$Entities", 4)?;
        }
        let total: usize = counts.iter().sum();
        let sec = Sec::new("$Entities", total);
        let mut found = 0;
        for (dim, &n) in counts.iter().enumerate() {
            for _ in 0..n {
                let (tag, _) = lx.int(&sec, found)?;
                // A point has x y z, the others a bounding box.
                let coordinates = if dim == 0 { 3 } else { 6 };
                for _ in 0..coordinates {
                    lx.float(&sec, found)?;
                }
                let (physicals, line) = lx.int(&sec, found)?;
                let physicals = lx.check_count(line, "$Entities", physicals, 2)?;
                for k in 0..physicals {
                    let (p, _) = lx.int(&sec, found)?;
                    if dim == 2 && k == 0 {
                        self.surface_physical.insert(tag, p);
                    }
                }
                if dim > 0 {
                    let (bounding, line) = lx.int(&sec, found)?;
                    let bounding = lx.check_count(line, "$Entities", bounding, 2)?;
                    for _ in 0..bounding {
                        lx.int(&sec, found)?;
                    }
                }
                found += 1;
            }
        }
        expect_end(lx, "$Entities")
    }

    fn nodes(&mut self, start: Tok) -> Result<(), MeshError> {
        if self.map.is_some() {
            let why = "several $Nodes sections".to_string();
            return Err(self.lx.err(start.line, MeshErrorKind::Unsupported(why)));
        }
        let head = Sec::new("$Nodes", 4);
        let lx = &mut self.lx;
        let (nblocks, count_line) = match self.version {
            Version::V41 => lx.int(&head, 0)?,
            Version::V2 => (1, 0),
        };
        let (n, line) = lx.int(&head, 1)?;
        if self.version == Version::V41 {
            lx.int(&head, 2)?;
            lx.int(&head, 3)?;
        }
        let n = lx.check_count(line, "$Nodes", n, 8)?;
        if self.version == Version::V41 {
            lx.check_count(count_line, "$Nodes", nblocks, 8)?;
        }
        let sec = Sec::new("$Nodes", n);
        let mut tags = Vec::with_capacity(n);
        self.mesh.positions.reserve(n);
        for _ in 0..nblocks {
            let found = self.mesh.positions.len();
            let (nin, params) = match self.version {
                Version::V2 => (n as i64, 0),
                Version::V41 => {
                    let (dim, _) = lx.int(&sec, found)?;
                    lx.int(&sec, found)?;
                    let (param, _) = lx.int(&sec, found)?;
                    let (nin, line) = lx.int(&sec, found)?;
                    if nin < 0 || nin as u64 > (n - found) as u64 {
                        let why =
                            format!("a node block holds {nin} nodes, more than $Nodes declares");
                        return Err(lx.err(line, MeshErrorKind::Syntax(why)));
                    }
                    // Parametric nodes carry one extra coordinate per entity dimension.
                    let params = if param != 0 {
                        dim.clamp(0, 3) as usize
                    } else {
                        0
                    };
                    (nin, params)
                }
            };
            let nin = nin as usize;
            for k in 0..nin {
                if self.version == Version::V2 {
                    tags.push(node_tag(lx, &sec, found + k)?);
                    let p = point(lx, &sec, found + k, found + k, 0)?;
                    self.mesh.positions.push(p);
                } else {
                    tags.push(node_tag(lx, &sec, found)?);
                }
            }
            if self.version == Version::V41 {
                for k in 0..nin {
                    let p = point(lx, &sec, found + k, found + k, params)?;
                    self.mesh.positions.push(p);
                }
            }
        }
        if self.mesh.positions.len() != n {
            let why = format!(
                "$Nodes declares {n} nodes but its blocks hold {}",
                self.mesh.positions.len()
            );
            return Err(lx.err(line, MeshErrorKind::Syntax(why)));
        }
        expect_end(lx, "$Nodes")?;
        self.map = Some(TagMap::build(lx, &tags)?);
        Ok(())
    }

    fn elements(&mut self, start: Tok) -> Result<(), MeshError> {
        let Some(map) = self.map.as_ref() else {
            let why = "$Elements before $Nodes".to_string();
            return Err(self.lx.err(start.line, MeshErrorKind::Syntax(why)));
        };
        let nv = self.mesh.positions.len();
        let lx = &mut self.lx;
        let head = Sec::new("$Elements", 4);
        let (nblocks, count_line) = match self.version {
            Version::V41 => lx.int(&head, 0)?,
            Version::V2 => (1, 0),
        };
        let (n, line) = lx.int(&head, 1)?;
        if self.version == Version::V41 {
            lx.int(&head, 2)?;
            lx.int(&head, 3)?;
        }
        let n = lx.check_count(line, "$Elements", n, 4)?;
        if self.version == Version::V41 {
            lx.check_count(count_line, "$Elements", nblocks, 8)?;
        }
        let sec = Sec::new("$Elements", n);
        let mut seen = 0usize;
        for _ in 0..nblocks {
            let (nin, block_type) = match self.version {
                Version::V2 => (n, None),
                Version::V41 => {
                    lx.int(&sec, seen)?;
                    let (entity, _) = lx.int(&sec, seen)?;
                    let (ty, _) = lx.int(&sec, seen)?;
                    let (nin, line) = lx.int(&sec, seen)?;
                    if nin < 0 || nin as u64 > (n - seen) as u64 {
                        let why = format!(
                            "an element block holds {nin} elements, more than $Elements declares"
                        );
                        return Err(lx.err(line, MeshErrorKind::Syntax(why)));
                    }
                    (nin as usize, Some((ty, entity)))
                }
            };
            for _ in 0..nin {
                let (tag, line) = lx.int(&sec, seen)?;
                let (ty, physical) = match block_type {
                    Some((ty, entity)) => (ty, self.surface_physical.get(&entity).copied()),
                    None => {
                        let (ty, _) = lx.int(&sec, seen)?;
                        let (ntags, _) = lx.int(&sec, seen)?;
                        // Version 2: the first tag is the physical entity.
                        let mut physical = None;
                        for k in 0..ntags.max(0) {
                            let (t, _) = lx.int(&sec, seen)?;
                            if k == 0 {
                                physical = Some(t);
                            }
                        }
                        (ty, physical)
                    }
                };
                let (name, want) = match ty {
                    4 => ("tetrahedron", 4),
                    5 => ("hexahedron", 8),
                    2 => ("triangle", 3),
                    _ => {
                        lx.line_text();
                        seen += 1;
                        continue;
                    }
                };
                let mut v = [0usize; 8];
                for slot in v.iter_mut().take(want) {
                    let (node, nline) = lx.int(&sec, seen)?;
                    *slot = map.get(node).ok_or_else(|| {
                        let element = format!("{name} {tag}");
                        lx.err(
                            nline,
                            MeshErrorKind::IndexOutOfRange {
                                element,
                                index: node,
                                vertices: nv,
                            },
                        )
                    })?;
                }
                match want {
                    4 => {
                        self.mesh.tets.push([v[0], v[1], v[2], v[3]]);
                        self.mesh.tet_lines.push(line);
                    }
                    8 => self
                        .mesh
                        .hexes
                        .push([v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]]),
                    _ => {
                        self.mesh.triangles.push([v[0], v[1], v[2]]);
                        self.mesh.triangle_refs.push(physical.unwrap_or(0));
                        self.mesh.triangle_lines.push(line);
                    }
                }
                seen += 1;
            }
        }
        if seen != n {
            let why = format!("$Elements declares {n} elements but its blocks hold {seen}");
            return Err(lx.err(line, MeshErrorKind::Syntax(why)));
        }
        expect_end(lx, "$Elements")
    }
}

fn node_tag(lx: &mut Lexer, sec: &Sec, found: usize) -> Result<(u64, u64), MeshError> {
    let (tag, line) = lx.int(sec, found)?;
    if tag < 1 {
        let why = format!("node tag {tag}; Gmsh node tags start at 1");
        return Err(lx.err(line, MeshErrorKind::Syntax(why)));
    }
    Ok((tag as u64, line))
}

/// `x y z` plus `params` parametric coordinates, which are dropped.
fn point(
    lx: &mut Lexer,
    sec: &Sec,
    found: usize,
    vertex: usize,
    params: usize,
) -> Result<[f64; 3], MeshError> {
    let mut p = [0.0; 3];
    for c in &mut p {
        let (x, line) = lx.float(sec, found)?;
        if !x.is_finite() {
            return Err(lx.err(line, MeshErrorKind::NonFiniteCoordinate { vertex }));
        }
        *c = x;
    }
    for _ in 0..params {
        lx.float(sec, found)?;
    }
    Ok(p)
}

#[cfg(test)]
#[path = "gmsh_tests.rs"]
mod tests;
