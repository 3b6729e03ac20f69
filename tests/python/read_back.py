#!/usr/bin/env python3
"""Reads the hex mesh a run wrote in every solver format with meshio (an
independent reader) and, where it is installed, Gmsh's own reader, and
checks they agree: node and hex counts, the mesh volume, and the boundary
face sets (one per polycube patch, named patch_P_LABEL).

    python3 read_back.py DIR

DIR holds hex.msh, hex.binary.msh, hex.inp and hex.vtu. Prints a JSON
summary on stdout; exits 1 with the reason on the first disagreement.
"""

import json
import pathlib
import sys

import meshio
import numpy as np

# Hex corners as five tets (corner 0 and 6 diagonal): the volume of a
# hex with planar faces, the same number whichever file it came from.
HEX_TETS = [(0, 1, 3, 4), (1, 2, 3, 6), (1, 4, 5, 6), (3, 4, 6, 7), (1, 3, 4, 6)]


def hex_volume(points, hexes):
    total = 0.0
    for a, b, c, d in HEX_TETS:
        p = [points[hexes[:, k]] for k in (a, b, c, d)]
        total += np.einsum("ij,ij->i", p[1] - p[0], np.cross(p[2] - p[0], p[3] - p[0])).sum() / 6.0
    return total


def fail(why):
    print(why, file=sys.stderr)
    sys.exit(1)


def cells(mesh, kind):
    blocks = [c.data for c in mesh.cells if c.type == kind]
    return np.concatenate(blocks) if blocks else np.zeros((0, 8 if kind == "hexahedron" else 4), int)


def msh_sets(mesh):
    """Face count per named dimension-2 physical group of a Gmsh file."""
    quads_before = 0
    sizes = {}
    for name, per_block in mesh.cell_sets.items():
        if name.startswith("gmsh:"):
            continue
        n = 0
        for block, ids in zip(mesh.cells, per_block):
            if block.type == "quad" and ids is not None:
                n += len(ids)
        if n:
            sizes[name] = n
    return sizes


def main():
    out = pathlib.Path(sys.argv[1])
    summary = {}
    ref = meshio.read(out / "hex.vtu")
    points, hexes = ref.points, cells(ref, "hexahedron")
    volume = hex_volume(points, hexes)
    # The VTU carries each boundary quad's patch and label as cell data.
    quad_block = [i for i, c in enumerate(ref.cells) if c.type == "quad"]
    patches = np.concatenate([ref.cell_data["patch"][i] for i in quad_block])
    labels = np.concatenate([ref.cell_data["label"][i] for i in quad_block])
    names = ["+x", "-x", "+y", "-y", "+z", "-z"]
    vtu_sets = {}
    for p, l in zip(patches, labels):
        key = f"patch_{p}_{names[l]}" if p >= 0 else "untagged"
        vtu_sets[key] = vtu_sets.get(key, 0) + 1
    summary["vtu"] = {"points": len(points), "hexes": len(hexes), "quads": int(len(patches)), "volume": volume}

    for name in ["hex.msh", "hex.binary.msh"]:
        m = meshio.read(out / name)
        h = cells(m, "hexahedron")
        if len(m.points) != len(points) or len(h) != len(hexes):
            fail(f"{name}: {len(m.points)} points, {len(h)} hexes; the vtu has {len(points)}, {len(hexes)}")
        v = hex_volume(m.points, h)
        if abs(v - volume) > 1e-9 * abs(volume):
            fail(f"{name}: volume {v}, the vtu's {volume}")
        sets = msh_sets(m)
        patch_sets = {k: n for k, n in sets.items() if k.startswith("patch_") or k == "untagged"}
        if patch_sets != vtu_sets:
            fail(f"{name}: patch groups {patch_sets}, the vtu's {vtu_sets}")
        if sum(len(c.data) for c in m.cells if c.type == "quad") != len(patches):
            fail(f"{name}: quad count differs from the vtu's {len(patches)}")
        summary[name] = {"volume": v, "groups": sets}

    inp = meshio.read(out / "hex.inp")
    h = cells(inp, "hexahedron")
    if len(inp.points) != len(points) or len(h) != len(hexes):
        fail(f"hex.inp: {len(inp.points)} nodes, {len(h)} elements")
    v = hex_volume(inp.points, h)
    if abs(v - volume) > 1e-9 * abs(volume):
        fail(f"hex.inp: volume {v}, the vtu's {volume}")
    # Node sets per patch: the nodes of the vtu's quads of that patch.
    quads = np.concatenate([ref.cells[i].data for i in quad_block])
    for key in vtu_sets:
        want = set()
        for q, p, l in zip(quads, patches, labels):
            if (f"patch_{p}_{names[l]}" if p >= 0 else "untagged") == key:
                want.update(int(x) for x in q)
        got = inp.point_sets.get(f'"{key}"', inp.point_sets.get(key))
        if got is None or set(int(x) for x in got) != want:
            fail(f"hex.inp: node set {key} has {None if got is None else len(got)} nodes, expected {len(want)}")
    if "solid" not in inp.cell_sets:
        fail("hex.inp: no element set solid")
    summary["inp"] = {"volume": v, "node_sets": sorted(k.strip('"') for k in inp.point_sets)}

    try:
        import gmsh  # Gmsh's own reader, where installed
    except ImportError:
        summary["gmsh"] = "not installed"
    else:
        gmsh.initialize()
        for name in ["hex.msh", "hex.binary.msh"]:
            gmsh.open(str(out / name))
            groups = {gmsh.model.getPhysicalName(d, t): (d, t) for d, t in gmsh.model.getPhysicalGroups()}
            for key, n in vtu_sets.items():
                d, t = groups[key]
                faces = sum(len(gmsh.model.mesh.getElements(d, e)[1][0]) for e in gmsh.model.getEntitiesForPhysicalGroup(d, t))
                if faces != n:
                    fail(f"gmsh {name}: group {key} has {faces} faces, the vtu {n}")
        gmsh.finalize()
        summary["gmsh"] = "agrees"
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
