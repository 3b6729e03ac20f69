use super::*;
use crate::Vec3;
use crate::hex_mesh::{BoundaryFace, HexMesh};

/// Two unit cubes along x, every boundary face tagged: patch = the face's
/// outward axis (0..6), reference 10 on the x = 0 end, 20 elsewhere.
fn block() -> HexMesh {
    let positions = (0..12)
        .map(|i| Vec3::new((i % 3) as f64, ((i / 3) % 2) as f64, (i / 6) as f64))
        .collect();
    let mut m = HexMesh::new(
        positions,
        vec![[0, 1, 4, 3, 6, 7, 10, 9], [1, 2, 5, 4, 7, 8, 11, 10]],
    );
    // Local face k of HEX_FACES points along: -z, +z, -y, +x, +y, -x.
    let label = [5u8, 4, 3, 0, 2, 1];
    m.boundary = m
        .boundary_faces()
        .into_iter()
        .map(|(hex, face)| BoundaryFace {
            hex,
            face,
            patch: label[face as usize] as u32,
            label: label[face as usize],
            reference: if label[face as usize] == 1 { 10 } else { 20 },
        })
        .collect();
    m
}

fn arrays(m: &HexMesh) -> Vec<[f64; 3]> {
    m.positions.iter().map(|p| [p.x, p.y, p.z]).collect()
}

#[test]
fn sets_are_patches_then_references() {
    let m = block();
    let p = arrays(&m);
    let s = SolverMesh::of(&m, &p);
    let names: Vec<&str> = s.sets.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "patch_0_+x",
            "patch_1_-x",
            "patch_2_+y",
            "patch_3_-y",
            "patch_4_+z",
            "patch_5_-z",
            "ref_10",
            "ref_20"
        ]
    );
    assert_eq!(s.faces.len(), 10);
    assert_eq!(s.sets[6].faces.len(), 1);
    assert_eq!(s.sets[2].faces.len(), 2);
}

#[test]
fn ascii_msh_reads_back_with_groups() {
    let m = block();
    let p = arrays(&m);
    let mut bytes = Vec::new();
    write_msh(&SolverMesh::of(&m, &p), false, &mut bytes).unwrap();
    let text = String::from_utf8(bytes.clone()).unwrap();
    assert!(
        text.contains("$PhysicalNames\n9\n3 1 \"solid\"\n2 1 \"patch_0_+x\"\n"),
        "{text}"
    );
    // 6 distinct (patch, reference) combinations: 6 surface entities.
    assert!(text.contains("$Entities\n0 0 6 1 \n"), "{text}");
    let back = read_bytes("b.msh", &bytes).unwrap();
    assert_eq!(back.positions, p);
    assert_eq!(back.hexes, m.hexes);
    assert!(text.contains("$Elements\n7 12 1 12 \n"), "{text}");
}

#[test]
fn binary_msh_holds_the_same_nodes_and_elements() {
    let m = block();
    let p = arrays(&m);
    let mut bytes = Vec::new();
    write_msh(&SolverMesh::of(&m, &p), true, &mut bytes).unwrap();
    assert!(bytes.starts_with(b"$MeshFormat\n4.1 1 8\n\x01\x00\x00\x00\n$EndMeshFormat\n"));
    let find = |tag: &[u8]| bytes.windows(tag.len()).position(|w| w == tag).unwrap() + tag.len();
    let size = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().unwrap());
    let int = |o: usize| i32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let mut o = find(b"$Nodes\n");
    assert_eq!(
        [size(o), size(o + 8), size(o + 16), size(o + 24)],
        [1, 12, 1, 12]
    );
    o += 32;
    assert_eq!([int(o), int(o + 4), int(o + 8)], [3, 1, 0]);
    assert_eq!(size(o + 12), 12);
    o += 20 + 12 * 8;
    for q in &p {
        for c in q {
            assert_eq!(f64::from_le_bytes(bytes[o..o + 8].try_into().unwrap()), *c);
            o += 8;
        }
    }
    assert_eq!(&bytes[o..o + 10], b"\n$EndNodes");
    let mut o = find(b"$Elements\n");
    assert_eq!([size(o), size(o + 8)], [7, 12]);
    o += 32;
    assert_eq!([int(o), int(o + 4), int(o + 8)], [3, 1, 5]);
    o += 20;
    assert_eq!(size(o), 1);
    let second_node = size(o + 16);
    assert_eq!(second_node, m.hexes[0][1] as u64 + 1);
}

#[test]
fn abaqus_has_an_elset_nset_and_surface_per_set() {
    let m = block();
    let p = arrays(&m);
    let mut bytes = Vec::new();
    write_inp(&SolverMesh::of(&m, &p), &mut bytes).unwrap();
    let text = String::from_utf8(bytes).unwrap();
    assert!(
        text.contains("*Element, type=C3D8, elset=solid\n1, 1, 2, 5, 4, 7, 8, 11, 10\n"),
        "{text}"
    );
    // The x = 0 end: face 5 (S6) of hex 1, nodes 1 4 7 10.
    assert!(text.contains("*Elset, elset=\"patch_1_-x\"\n1\n*Nset, nset=\"patch_1_-x\"\n1, 4, 7, 10\n*Surface, type=ELEMENT, name=\"patch_1_-x\"\n1, S6\n"), "{text}");
    assert!(
        text.contains("*Surface, type=ELEMENT, name=ref_20\n"),
        "{text}"
    );
    assert_eq!(text.matches("*Surface").count(), 8);
    let mut bad = SolverMesh::of(&m, &p);
    bad.sets[0].name = "a,b".into();
    assert!(write_inp(&bad, &mut Vec::new()).is_err());
}
