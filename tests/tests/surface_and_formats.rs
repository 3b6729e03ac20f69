//! From a surface to solver formats against the real daemon and client:
//! `polycube run part.stl` finds the tetgen plugin next to the binaries,
//! writes the hex mesh as Gmsh (ASCII, binary), Abaqus and VTU, which an
//! independent reader (meshio; Gmsh's own where installed) reads back with
//! the same counts, volume and patch sets; the packaged Python client does
//! the same through the API; a surface with a hole is refused naming it.

use std::process::Command;

use polycube_e2e::*;

const PYTHON: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/python");
const PACKAGE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../python");

/// Python with meshio and the client's dependencies; in CI their absence fails.
fn python_ready() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import meshio, numpy, grpc"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install python/requirements.txt"
        );
        eprintln!("skipping: python3 with meshio and grpcio is not installed");
    }
    ok
}

fn python(args: &[&str]) -> std::process::Output {
    Command::new("python3")
        .args(args)
        .env("PYTHONPATH", PACKAGE)
        .output()
        .expect("python3 runs")
}

#[test]
fn an_stl_runs_end_to_end_and_every_solver_format_reads_back() {
    if !python_ready() {
        return;
    }
    let stl = model("bent_tube.stl").expect("the demo STL is in the repository");
    // The plugin is built next to the binaries; run finds it there.
    plugin("polycube-plugin-tetgen");
    let out = TempDir::new("stl-run");
    let dir = out.0.display().to_string();
    let model = stl.display().to_string();
    let o = cli(
        &[
            "run",
            &model,
            "--out",
            &dir,
            "--param",
            "quantize.hexes=300",
            "--format",
            "msh",
            "--format",
            "msh-binary",
            "--format",
            "inp",
            "--format",
            "vtu",
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("a surface of 1886 triangles"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let t = &report["tetrahedralize"];
    assert_eq!(t["implementation"], "tetgen", "{report:#}");
    assert_eq!(
        t["size_from"], "hexes",
        "the hex size reaches the tetrahedralizer"
    );
    let relative = (t["volume"].as_f64().unwrap() - t["surface_volume"].as_f64().unwrap()).abs()
        / t["surface_volume"].as_f64().unwrap();
    // Steiner points TetGen puts on the surface sit on it up to rounding.
    assert!(relative < 1e-6, "{t}");
    assert!(report["hex"]["scaled_jacobian"]["min"].as_f64().unwrap() > 0.0);
    assert_eq!(
        report["hex"]["boundary_patches"]["untagged_faces"], 0,
        "{report:#}"
    );
    for f in [
        "hex.msh",
        "hex.binary.msh",
        "hex.inp",
        "hex.vtu",
        "input.png",
        "domain.png",
        "hex.png",
        "report.html",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let png = std::fs::read(out.join("hex.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("data:image/png;base64,") && html.contains("<svg"),
        "report.html lacks pictures"
    );

    let o = python(&[&format!("{PYTHON}/read_back.py"), &dir]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let patches = report["hex"]["boundary_patches"]["patches"]
        .as_u64()
        .unwrap() as usize;
    let groups = summary["hex.msh"]["groups"].as_object().unwrap();
    assert_eq!(
        groups.keys().filter(|k| k.starts_with("patch_")).count(),
        patches,
        "{summary}"
    );
    let volume = summary["vtu"]["volume"].as_f64().unwrap();
    let input = report["model"]["volume"].as_f64().unwrap();
    assert!(
        (volume / input - 1.0).abs() < 0.1,
        "hex volume {volume} vs input {input}"
    );
    eprintln!("{summary}");
}

#[test]
fn the_python_package_runs_a_surface_through_the_api() {
    if !python_ready() {
        return;
    }
    let stl = model("bent_tube.stl").expect("the demo STL is in the repository");
    let tetgen = plugin("polycube-plugin-tetgen").display().to_string();
    let dir = TempDir::new("py-package");
    std::fs::write(dir.join("token"), "pkg-token").unwrap();
    let daemon = Daemon::start(&[
        "--token-file",
        &dir.join("token").display().to_string(),
        "--plugin",
        &tetgen,
    ]);
    let o = python(&[
        &format!("{PYTHON}/client_package.py"),
        &daemon.url,
        "pkg-token",
        &stl.display().to_string(),
        &dir.0.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["surface"], true);
    assert_eq!(summary["inspected"]["input"], "surface", "{summary}");
    assert_eq!(summary["tetrahedralize"]["implementation"], "tetgen");
    assert!(summary["hexes"].as_u64().unwrap() > 50, "{summary}");
    assert_eq!(summary["inp_upload"], "INVALID_ARGUMENT", "{summary}");
    let msh = std::fs::read_to_string(dir.join("hex.msh")).unwrap();
    assert!(
        msh.starts_with("$MeshFormat\n4.1 0 8\n") && msh.contains("\"patch_0_"),
        "{}",
        &msh[..200]
    );
}

#[test]
fn a_surface_with_a_hole_is_refused_naming_the_triangle_and_line() {
    let dir = TempDir::new("open-stl");
    // A tetrahedron's surface without its last facet.
    let facet = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
        let v = |p: [f64; 3]| format!("    vertex {} {} {}\n", p[0], p[1], p[2]);
        format!(
            "  facet normal 0 0 0\n   outer loop\n{}{}{}   endloop\n  endfacet\n",
            v(a),
            v(b),
            v(c)
        )
    };
    let (o, x, y, z) = (
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    );
    let text = format!(
        "solid open\n{}{}{}endsolid open\n",
        facet(o, y, x),
        facet(o, x, z),
        facet(o, z, y)
    );
    let path = dir.join("open.stl");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out").display().to_string();
    let o = cli(&["run", &path.display().to_string(), "--out", &out], &[]);
    assert_eq!(o.status.code(), Some(4), "invalid input");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("open.stl:")
            && stderr.contains("not closed")
            && stderr.contains("triangle"),
        "{stderr}"
    );
    assert!(
        stderr.contains(":2:") || stderr.contains(":8:") || stderr.contains(":14:"),
        "names the facet's line: {stderr}"
    );
}
