use super::*;
use std::path::PathBuf;

const MODELS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/models");

/// The files in `dir` with extension `ext`, or `None` (with a note) when the
/// shared folder is missing, as on a user's machine.
fn files(dir: &str, ext: Option<&str>) -> Option<Vec<PathBuf>> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        eprintln!("note: {dir} is missing; skipping");
        return None;
    };
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && ext.is_none_or(|x| p.extension().is_some_and(|e| e == x)))
        .collect();
    out.sort();
    Some(out)
}

fn check_indices(m: &RawMesh) {
    let nv = m.positions.len();
    assert!(m.tets.iter().flatten().all(|&v| v < nv), "{}", m.source);
    assert!(
        m.triangles.iter().flatten().all(|&v| v < nv),
        "{}",
        m.source
    );
    assert!(m.hexes.iter().flatten().all(|&v| v < nv), "{}", m.source);
    assert!(m.tet_lines.is_empty() || m.tet_lines.len() == m.tets.len());
}

#[test]
fn messy_files_never_panic_and_fail_precisely() {
    let dir = format!("{MODELS}/messy");
    let Some(paths) = files(&dir, None) else {
        return;
    };
    for path in &paths {
        let result = std::panic::catch_unwind(|| read_path(path));
        let result = result.unwrap_or_else(|_| panic!("reading {} panicked", path.display()));
        let name = path.file_stem().unwrap().to_str().unwrap();
        let kind = result.as_ref().err().map(|e| (e.kind.clone(), e.line));
        match name {
            "empty" => assert_eq!(kind, Some((MeshErrorKind::Empty, None))),
            "not_a_mesh" => assert!(
                matches!(kind, Some((MeshErrorKind::NotAMesh(_), _))),
                "{kind:?}"
            ),
            "truncated" => {
                let Some((
                    MeshErrorKind::Truncated {
                        section,
                        expected,
                        found,
                    },
                    Some(_),
                )) = kind
                else {
                    panic!("{kind:?}")
                };
                assert_eq!(section, "Tetrahedra");
                assert!(found < expected);
            }
            "nan_coordinate" => {
                assert_eq!(
                    kind,
                    Some((MeshErrorKind::NonFiniteCoordinate { vertex: 3 }, Some(8)))
                )
            }
            "index_out_of_range" => {
                let Some((
                    MeshErrorKind::IndexOutOfRange {
                        index, vertices, ..
                    },
                    line,
                )) = kind
                else {
                    panic!("{kind:?}")
                };
                assert_eq!((index, vertices, line), (913, 905, Some(917)));
            }
            _ => {
                let m = result.unwrap_or_else(|e| panic!("{name}: {e}"));
                assert!(!m.tets.is_empty(), "{name}");
                check_indices(&m);
            }
        }
        if let Err(e) = read_path(path) {
            eprintln!("{e}");
        }
    }
}

#[test]
fn every_shared_model_reads() {
    let mut count = 0;
    for dir in [MODELS.to_string(), format!("{MODELS}/bench")] {
        let Some(paths) = files(&dir, Some("mesh")) else {
            return;
        };
        for path in paths {
            let m = read_path(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!m.tets.is_empty(), "{}", path.display());
            assert_eq!(m.tet_lines.len(), m.tets.len());
            check_indices(&m);
            count += 1;
        }
    }
    assert!(count > 0);
}

#[test]
fn format_from_content_then_name() {
    let medit = b"MeshVersionFormatted 2\nDimension 3\nVertices 0\nEnd\n";
    assert_eq!(Format::sniff(medit), Some(Format::Medit));
    assert_eq!(
        Format::sniff(b"# vtk DataFile Version 2.0\n"),
        Some(Format::Vtk)
    );
    assert_eq!(
        Format::sniff(b"<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\">"),
        Some(Format::Vtu)
    );
    assert_eq!(
        Format::sniff(b"\n$MeshFormat\n4.1 0 8\n"),
        Some(Format::Gmsh)
    );
    assert_eq!(Format::sniff(b"hello"), None);
    assert_eq!(Format::from_name("a/B.MSH"), Some(Format::Gmsh));
    assert_eq!(Format::from_name("x.obj"), Some(Format::Obj));
    assert_eq!(Format::from_name("x.step"), None);
    assert_eq!(Format::sniff(b"ply\nformat ascii 1.0\n"), Some(Format::Ply));
    assert_eq!(Format::sniff(b"OFF\n3 1 0\n"), Some(Format::Off));
    assert_eq!(
        Format::sniff(b"solid part\nfacet normal 0 0 1\n"),
        Some(Format::Stl)
    );
    assert_eq!(Format::sniff(b"# exported\nv 0 0 0\n"), Some(Format::Obj));
    assert!(Format::Stl.is_surface() && !Format::Medit.is_surface());
    // Content wins over a wrong extension.
    assert!(read_bytes("upload.vtk", medit).is_ok());
    let with_bom = [&b"\xef\xbb\xbf"[..], medit].concat();
    assert_eq!(read_bytes("bom", &with_bom).unwrap().source, "bom");
    assert_eq!(
        read_bytes("x.vtk", b" \n\t").unwrap_err().kind,
        MeshErrorKind::Empty
    );
    assert!(matches!(
        read_bytes("x.step", b"v 0 0 0").unwrap_err().kind,
        MeshErrorKind::NotAMesh(_)
    ));
    assert!(matches!(
        read_bytes("x.vtk", b"v 0 0 0").unwrap_err().kind,
        MeshErrorKind::NotAMesh(_)
    ));
    let meshb = read_bytes("x.meshb", &[1, 0, 0, 0, 3, 0, 0, 0]).unwrap_err();
    assert!(
        matches!(meshb.kind, MeshErrorKind::Unsupported(_)),
        "{meshb}"
    );
    let missing = read_path(Path::new("/nonexistent/dir/file.mesh")).unwrap_err();
    assert!(matches!(missing.kind, MeshErrorKind::Io(_)));
    assert_eq!(missing.file, "/nonexistent/dir/file.mesh");
}

/// Valid small files of every read format.
fn samples() -> Vec<(&'static str, Vec<u8>)> {
    let pos = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
    ];
    let tets = [[0, 1, 2, 3], [1, 2, 3, 4]];
    let tris = [[0, 1, 2], [1, 2, 4]];
    let mut out = MeshOutput::new(&pos, Cells::Tets(&tets));
    out.facets = Facets::Triangles(&tris);
    out.cell_data = vec![DataArray::int("label", vec![1, 2])];
    let mut medit = b"# comment\nEdges 1 1 2 0\nCorners 1 3\n".to_vec();
    write_medit(&out, &mut medit).unwrap();
    let mut vtk = Vec::new();
    write_vtk(&out, &mut vtk).unwrap();
    let mut vtu = Vec::new();
    write_vtu(&out, &mut vtu).unwrap();
    let gmsh = b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 5 1 9\n3 1 0 5\n1\n3\n5\n7\n9\n\
        0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1\n$EndNodes\n$Elements\n2 3 1 3\n2 1 2 1\n1 1 3 5\n\
        3 1 4 2\n2 1 3 5 7\n3 3 5 7 9\n$EndElements\n"
        .to_vec();
    let mut vtk_bin =
        b"# vtk DataFile Version 3.0\nb\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 5 double\n"
            .to_vec();
    vtk_bin.extend(pos.iter().flatten().flat_map(|x| x.to_be_bytes()));
    vtk_bin.extend_from_slice(b"\nCELLS 2 10\n");
    vtk_bin.extend(
        [4, 0, 1, 2, 3, 4, 1, 2, 3, 4i32]
            .iter()
            .flat_map(|x| x.to_be_bytes()),
    );
    vtk_bin.extend_from_slice(b"\nCELL_TYPES 2\n");
    vtk_bin.extend([10, 10i32].iter().flat_map(|x| x.to_be_bytes()));
    vec![
        ("s.mesh", medit),
        ("s.vtk", vtk),
        ("b.vtk", vtk_bin),
        ("s.vtu", vtu),
        ("s.msh", gmsh),
    ]
}

#[test]
fn samples_read() {
    for (name, bytes) in samples() {
        let m = read_bytes(name, &bytes).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.tets.len(), 2, "{name}");
        assert_eq!(m.positions.len(), 5, "{name}");
        assert_eq!(m.positions[4], [1.0, 1.0, 1.0], "{name}");
    }
}

/// Truncations at every offset and byte flips at many positions: errors are
/// fine, panics and runaway allocations are not.
#[test]
fn fuzz_truncations_and_flips() {
    const FLIPS: [u8; 8] = [0x00, 0xff, b'9', b'-', b'\n', b' ', b'$', b'<'];
    // POLYCUBE_FUZZ_ITERS raises the number of flip cases for a longer local run.
    let iters = std::env::var("POLYCUBE_FUZZ_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000);
    for (name, bytes) in samples() {
        let mut rng = 0x2545f4914f6cdd1du64;
        for cut in 0..bytes.len() {
            let r = std::panic::catch_unwind(|| read_bytes(name, &bytes[..cut]));
            assert!(r.is_ok(), "{name} truncated at {cut} panicked");
        }
        for i in 0..iters {
            let mut b = bytes.clone();
            for _ in 0..1 + i % 3 {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                let at = (rng >> 8) as usize % b.len();
                b[at] = if i % 2 == 0 {
                    FLIPS[(rng >> 40) as usize % FLIPS.len()]
                } else {
                    b[at] ^ (rng >> 48) as u8
                };
            }
            let r = std::panic::catch_unwind(|| read_bytes(name, &b));
            assert!(r.is_ok(), "{name} with flips (case {i}) panicked");
            if let Ok(Ok(m)) = r {
                check_indices(&m);
            }
        }
    }
}
