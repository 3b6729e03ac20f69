use super::*;

/// Gmsh 4.1 with sparse node tags, a parametric block, skipped sections and
/// skipped element types.
const V41: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$PhysicalNames\n1\n3 1 \"the solid\"\n$EndPhysicalNames\n\
$Entities\n1 0 0 1\n1 0 0 0 0\n1 0 0 0 1 1 1 0 0\n$EndEntities\n\
$Nodes\n2 6 10 1000\n\
0 1 0 1\n1000\n0 0 0\n\
2 1 1 5\n10\n11\n12\n13\n14\n1 0 0 0.5 0.5\n0 1 0 0 0\n0 0 1 0 0\n1 1 1 0 0\n2.5E-1 0 0 0 0\n\
$EndNodes\n\
$Elements\n4 5 1 40\n\
0 1 15 1\n1 1000\n\
1 1 1 1\n2 10 11\n\
2 1 2 1\n3 1000 10 11\n\
3 1 4 2\n20 1000 10 11 12\n40 10 11 12 13\n\
$EndElements\n\
$NodeData\n1\n\"T\"\n1\n0.0\n3\n0\n1\n6\n1000 1\n10 1\n11 1\n12 1\n13 1\n14 1\n$EndNodeData\n";

#[test]
fn v41_sparse_tags_and_skipped_sections() {
    let m = read("t.msh", V41.as_bytes()).unwrap();
    assert_eq!(m.positions.len(), 6);
    assert_eq!(m.positions[0], [0.0, 0.0, 0.0]);
    assert_eq!(m.positions[1], [1.0, 0.0, 0.0]);
    assert_eq!(m.positions[5], [0.25, 0.0, 0.0]);
    assert_eq!(m.tets, vec![[0, 1, 2, 3], [1, 2, 3, 4]]);
    assert_eq!(m.tet_lines, vec![39, 40]);
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    assert_eq!(m.triangle_refs, vec![0]);
    // A surface entity with physical tag 7 gives its triangles reference 7.
    let with_surface = V41.replace(
        "$Entities\n1 0 0 1\n1 0 0 0 0\n",
        "$Entities\n1 0 1 1\n1 0 0 0 0\n1 0 0 0 1 1 1 1 7 0\n",
    );
    let m = read("t.msh", with_surface.as_bytes()).unwrap();
    assert_eq!(m.triangle_refs, vec![7]);
    assert_eq!(m.triangle_lines, vec![38]);
}

#[test]
fn v41_hexahedra() {
    let mut t = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 8 1 8\n3 1 0 8\n");
    for i in 1..=8 {
        t += &format!("{i}\n");
    }
    for i in 0..8 {
        t += &format!("{} {} {}\n", i & 1, (i >> 1) & 1, i >> 2);
    }
    t += "$EndNodes\n$Elements\n1 1 1 1\n3 1 5 1\n1 1 2 4 3 5 6 8 7\n$EndElements\n";
    let m = read("h.msh", t.as_bytes()).unwrap();
    assert_eq!(m.hexes, vec![[0, 1, 3, 2, 4, 5, 7, 6]]);
}

#[test]
fn v22() {
    let t = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n7 0 0 1\n$EndNodes\n\
             $Elements\n3\n1 15 2 0 1 1\n2 2 2 0 1 1 2 3\n3 4 2 0 1 1 2 3 7\n$EndElements\n";
    let m = read("t.msh", t.as_bytes()).unwrap();
    assert_eq!(m.tets, vec![[0, 1, 2, 3]]);
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    assert_eq!(m.tet_lines, vec![15]);
}

#[test]
fn errors() {
    let kind = |t: &str| {
        let e = read("t.msh", t.as_bytes()).unwrap_err();
        (e.kind, e.line)
    };
    assert!(matches!(kind("$Nodes\n").0, MeshErrorKind::NotAMesh(_)));
    assert!(matches!(
        kind("$MeshFormat\n4.1 1 8\n").0,
        MeshErrorKind::Unsupported(_)
    ));
    assert!(matches!(
        kind("$MeshFormat\n4 0 8\n$EndMeshFormat\n").0,
        MeshErrorKind::Unsupported(_)
    ));

    let bad_node = V41.replace("40 10 11 12 13", "40 10 11 12 99");
    let (k, l) = kind(&bad_node);
    let expect = MeshErrorKind::IndexOutOfRange {
        element: "tetrahedron 40".into(),
        index: 99,
        vertices: 6,
    };
    assert_eq!((k, l), (expect, Some(40)));
    let (k, l) = kind(&V41.replace("2.5E-1", "nan"));
    assert_eq!(
        (k, l),
        (MeshErrorKind::NonFiniteCoordinate { vertex: 5 }, Some(28))
    );
    let (k, l) = kind(&V41.replace("\n12\n13", "\n12\n12"));
    assert!(matches!(k, MeshErrorKind::Syntax(_)), "{k:?}");
    assert_eq!(l, Some(22));
    let (k, l) = kind(&V41.replace("\n1 1 1 0 0\n2.5E-1", "\n1 1 1x 0 0\n2.5E-1"));
    assert_eq!(
        (k, l),
        (MeshErrorKind::BadNumber { token: "1x".into() }, Some(27))
    );
    let cut = &V41[..V41.find("40 10").unwrap()];
    let (k, _) = kind(cut);
    assert_eq!(
        k,
        MeshErrorKind::Truncated {
            section: "$Elements".into(),
            expected: 5,
            found: 4
        }
    );
    let cut = &V41[..V41.find("$EndPhysicalNames").unwrap()];
    assert!(matches!(kind(cut).0, MeshErrorKind::Truncated { .. }));
    let (k, l) = kind("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 99999999 1 99999999\n");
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
    assert_eq!(l, Some(5));
    let (k, _) = kind("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Elements\n0 0 0 0\n$EndElements\n");
    assert!(matches!(k, MeshErrorKind::Syntax(_)));
}
