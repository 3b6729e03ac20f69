//! The `polycube` client: `run` with a private daemon, local `info`, the
//! step-wise commands, exports, and the documented exit codes.

use std::process::Output;

use polycube_e2e::*;
use polycube_mesh::Vec3;
use polycube_mesh::quality::hex_scaled_jacobian;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `polycube run MODEL --out DIR EXTRA...` without a server; asserts it
/// succeeds and returns its output with the report it wrote.
fn run_model(
    model: &std::path::Path,
    out: &TempDir,
    extra: &[&str],
) -> (Output, serde_json::Value) {
    let (model, dir) = (model.display().to_string(), out.0.display().to_string());
    let mut args = vec!["run", model.as_str(), "--out", dir.as_str()];
    args.extend_from_slice(extra);
    let o = cli(&args, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.json")).expect("report.json is written");
    let report = serde_json::from_str(&report).expect("report.json is JSON");
    (o, report)
}

#[test]
fn run_without_a_server_uses_a_private_daemon_and_writes_the_outputs() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let out = TempDir::new("run");
    let (o, report) = run_model(&bent, &out, &[]);
    for key in [
        "vertices",
        "tets",
        "boundary_facets",
        "genus",
        "components",
        "boundary_components",
        "split_tets",
    ] {
        assert!(
            report["model"][key].is_number(),
            "model.{key} missing: {report}"
        );
    }
    for key in ["cut_facets", "cut_patches", "complex_cut_edges"] {
        assert!(report["cut"][key].is_u64(), "cut.{key} missing: {report}");
    }
    assert!(
        report["timings_s"]["cut"].is_f64() && report["timings_s"]["total"].is_f64(),
        "{report}"
    );
    // Each mesh output exists exactly when its stage ran.
    let stdout = text(&o.stdout);
    for (name, section) in [
        ("labels", "labeling"),
        ("domain", "labeling"),
        ("hex", "hex"),
    ] {
        let ran = report.get(section).is_some();
        for ext in ["mesh", "vtk"] {
            let path = out.join(&format!("{name}.{ext}"));
            assert_eq!(
                path.exists(),
                ran,
                "{} vs section {section}: {report}",
                path.display()
            );
            assert_eq!(stdout.contains(&path.display().to_string()), ran);
        }
    }
    // Fetched a few at a time, the files are still listed in one fixed
    // order, each once and each whole by the time it is listed.
    if report.get("hex").is_some() {
        let listed: Vec<&str> = stdout
            .lines()
            .filter(|l| !l.starts_with("verdict"))
            .collect();
        let expected: Vec<String> = [
            "report.json",
            "labels.mesh",
            "labels.vtk",
            "domain.mesh",
            "domain.vtk",
            "hex.mesh",
            "hex.vtk",
            "quality.svg",
            "quality_raw.svg",
            "input.png",
            "domain.png",
            "hex.png",
            "report.html",
        ]
        .iter()
        .map(|f| out.join(f).display().to_string())
        .collect();
        assert_eq!(listed, expected, "{stdout}");
        let html = std::fs::read_to_string(out.join("report.html")).expect("report.html reads");
        assert!(
            html.trim_end().ends_with("</html>"),
            "report.html is cut short"
        );
    }
    // The hex mesh carries its per-hex quality, one value per hex.
    if report.get("hex").is_some() {
        let vtk = std::fs::read_to_string(out.join("hex.vtk")).expect("hex.vtk reads");
        for array in ["scaled_jacobian", "shape", "stretch"] {
            assert!(
                vtk.contains(&format!("SCALARS {array} double 1")),
                "hex.vtk lacks {array}"
            );
        }
    }
    // The private daemon is gone: nothing else is listening for us, and the
    // command reports what did not run.
    if report.get("hex").is_none() {
        assert!(
            text(&o.stderr).contains("not run (no implementation yet)"),
            "{}",
            text(&o.stderr)
        );
    }
}

#[test]
fn a_valid_mesh_ends_with_its_verdict_and_an_invalid_result_exits_6_with_the_files_written() {
    let Some(torus) = model("torus.mesh") else {
        return;
    };
    let out = TempDir::new("verdict-valid");
    let (o, report) = run_model(&torus, &out, &[]);
    let stdout = text(&o.stdout);
    assert_eq!(stdout.lines().last(), Some("verdict: valid"), "{stdout}");
    assert_eq!(report["verdict"]["valid"], true, "{}", report["verdict"]);

    // A repair allowed no iterations cannot untangle the double torus's
    // inverted tets: the repair stage refuses to hand the map on, refinement
    // cannot help, and the run says so, writes what it has and exits 6.
    let Some(double_torus) = model("double_torus.mesh") else {
        return;
    };
    let out = TempDir::new("verdict-invalid");
    let (model, dir) = (
        double_torus.display().to_string(),
        out.0.display().to_string(),
    );
    let o = cli(
        &[
            "run",
            &model,
            "--out",
            &dir,
            "--param",
            "hard_align.trial_repair=false",
            "--param",
            "repair.max_iterations=0",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(6), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    let last = stdout.lines().last().unwrap_or("");
    assert!(
        last.starts_with("verdict: invalid: stage repair: ") && last.contains("tets stay inverted"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["verdict"]["valid"], false, "{}", report["verdict"]);
    assert_eq!(report["verdict"]["refinements"], 2, "{}", report["verdict"]);
    // Each refinement says what the attempt before it got wrong.
    let reasons = report["verdict"]["refinement_reasons"]
        .as_array()
        .expect("refinement_reasons is a list");
    assert_eq!(reasons.len(), 2, "{}", report["verdict"]);
    for r in reasons {
        let r = r.as_str().unwrap_or("");
        assert!(
            r.starts_with("stage repair: ") && r.contains("tets stay inverted"),
            "{r}"
        );
    }
    assert!(out.join("labels.mesh").exists() && out.join("domain.mesh").exists());
    assert!(!out.join("hex.mesh").exists());
}

#[test]
fn the_extrinsic_plugin_goes_through_the_same_checks_and_gives_a_valid_twisted_bar() {
    let Some(bar) = model("twisted_bar.mesh") else {
        return;
    };
    let plugin = plugin("polycube-plugin-extrinsic").display().to_string();
    let out = TempDir::new("extrinsic");
    let (o, report) = run_model(
        &bar,
        &out,
        &[
            "--plugin",
            &plugin,
            "--use",
            "quaternion_field=extrinsic",
            "--use",
            "rounding=extrinsic",
        ],
    );
    assert_eq!(
        report["labeling"]["implementation"], "extrinsic",
        "{}",
        report["labeling"]
    );
    assert_eq!(
        report["verdict"]["labels"], "extrinsic",
        "{}",
        report["verdict"]
    );
    assert_eq!(
        text(&o.stdout).lines().last(),
        Some("verdict: valid (labels: extrinsic)")
    );
    assert!(
        report["improve_hex"]["final"]["min_scaled_jacobian"]
            .as_f64()
            .unwrap()
            > 0.0
    );
}

#[test]
fn run_writes_the_quality_picture_of_the_improved_mesh_and_improve_hex_can_be_switched_off() {
    let (Some(sphere), Some(cube)) = (model("sphere.mesh"), model("cube.mesh")) else {
        return;
    };
    let out = TempDir::new("run-quality");
    let (o, report) = run_model(&sphere, &out, &[]);
    let improved = &report["improve_hex"]["final"];
    assert!(
        improved["min_scaled_jacobian"].as_f64().unwrap() > 0.0,
        "{report}"
    );
    // `hex` describes hex.mesh as written: its worst hex, recomputed from
    // the file read back; `extraction` the extracted mesh, which was worse.
    let bytes = std::fs::read(out.join("hex.mesh")).expect("hex.mesh reads");
    let written = polycube_mesh::io::read_bytes("hex.mesh", &bytes).expect("hex.mesh parses");
    let min = written
        .hexes
        .iter()
        .map(|h| hex_scaled_jacobian(&h.map(|v| Vec3::from(written.positions[v]))))
        .fold(f64::INFINITY, f64::min);
    let reported = report["hex"]["scaled_jacobian"]["min"].as_f64().unwrap();
    assert!(
        (reported - min).abs() < 1e-12,
        "report {reported}, file {min}"
    );
    assert_eq!(report["hex"]["hexes"], written.hexes.len(), "{report}");
    assert_eq!(
        report["hex"]["min_scaled_jacobian"],
        improved["min_scaled_jacobian"]
    );
    let extracted = &report["extraction"];
    assert!(
        extracted["scaled_jacobian"]["min"].as_f64().unwrap() < 0.0,
        "{report}"
    );
    assert_eq!(
        report["improve_hex"]["raw"]["min_scaled_jacobian"],
        extracted["min_scaled_jacobian"]
    );
    let svg = std::fs::read_to_string(out.join("quality.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // The picture is of the final mesh: its hex count, none negative.
    let title = format!("{} hexes; scaled Jacobian &lt; 0: 0 (", improved["hexes"]);
    assert!(svg.contains(&title), "{title} not in the picture");
    assert!(text(&o.stdout).contains(&out.join("quality.svg").display().to_string()));
    // The raw mesh's picture, drawn from the report's counts: the sphere's
    // raw mesh has hexes with negative scaled Jacobian, and it says how many.
    let raw_svg = std::fs::read_to_string(out.join("quality_raw.svg")).unwrap();
    let raw = &report["improve_hex"]["raw"];
    let negative = (raw["negative_scaled_jacobian"].as_f64().unwrap()
        * raw["hexes"].as_f64().unwrap())
    .round();
    let title = format!(
        "{} hexes; scaled Jacobian &lt; 0: {negative} (",
        report["extraction"]["hexes"]
    );
    assert!(raw_svg.contains(&title), "{title} not in the raw picture");

    let off = TempDir::new("run-improve-off");
    let (_, report) = run_model(&cube, &off, &["--param", "improve_hex.enabled=false"]);
    let section = &report["improve_hex"];
    assert_eq!(section["enabled"], false, "{report}");
    assert_eq!(section["final"], section["raw"]);
    assert_eq!(section["final"]["hexes"], report["hex"]["hexes"]);
    assert_eq!(
        report["hex"], report["extraction"],
        "nothing improved: one mesh"
    );
}

#[test]
fn info_on_a_file_runs_locally_and_on_an_id_asks_the_daemon() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let local = cli(&["info", &torus.display().to_string(), "--json"], &[]);
    assert!(local.status.success(), "{}", text(&local.stderr));
    let local: serde_json::Value = serde_json::from_slice(&local.stdout).unwrap();
    assert_eq!(local["model"]["genus"], 1);

    let daemon = Daemon::start(&[]);
    let server = ["--server", daemon.url.as_str()];
    let load = cli(
        &[&server[..], &["load", &torus.display().to_string()]].concat(),
        &[],
    );
    assert!(load.status.success(), "{}", text(&load.stderr));
    let id = text(&load.stdout).trim().to_string();
    let info = cli(&[&server[..], &["info", &id, "--json"]].concat(), &[]);
    assert!(info.status.success(), "{}", text(&info.stderr));
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["genus"], 1);
    assert_eq!(info["tets"], local["model"]["tets_after_split"]);
    // A tet input may run its no-op tetrahedralize, or the cut.
    assert_eq!(
        info["runnable"],
        serde_json::json!(["tetrahedralize", "cut"])
    );

    // Step-wise: cut, export, list, delete.
    let cut = cli(&[&server[..], &["cut", &id]].concat(), &[]);
    assert!(cut.status.success(), "{}", text(&cut.stderr));
    let cut: serde_json::Value = serde_json::from_slice(&cut.stdout).unwrap();
    assert_eq!(cut["report"]["cut"], local["cut"]);
    let dir = TempDir::new("export");
    let out = dir.join("input.vtk");
    let e = cli(
        &[
            &server[..],
            &[
                "export",
                &id,
                "input",
                "--format",
                "vtk",
                "-o",
                &out.display().to_string(),
            ],
        ]
        .concat(),
        &[],
    );
    assert!(e.status.success(), "{}", text(&e.stderr));
    assert!(
        std::fs::read_to_string(&out)
            .unwrap()
            .starts_with("# vtk DataFile")
    );
    let list = cli(&[&server[..], &["list"]].concat(), &[]);
    assert!(text(&list.stdout).starts_with(&id));
    assert!(
        cli(&[&server[..], &["delete", &id]].concat(), &[])
            .status
            .success()
    );
    let gone = cli(&[&server[..], &["info", &id]].concat(), &[]);
    assert_eq!(gone.status.code(), Some(4), "unknown id is invalid input");
}

#[test]
fn exit_codes_distinguish_usage_connection_input_and_internal_errors() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    // Usage.
    assert_eq!(cli(&["frobnicate"], &[]).status.code(), Some(2));
    assert_eq!(cli(&["list"], &[]).status.code(), Some(2), "needs --server");
    // Connection: a port nobody listens on (bound and released by us).
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}");
    let o = cli(&["--server", &url, "list"], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    // Invalid input: a malformed file, locally and through the daemon.
    if let Some(bad) = model("messy/bowtie_edge.mesh") {
        let o = cli(&["info", &bad.display().to_string()], &[]);
        assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
        const PANICKING: &str = "polycube-plugin-panicking-test";
        let plugins = plugin_dir(&[PANICKING]);
        let daemon = Daemon::start(&[
            "--plugin-dir",
            &plugins.0.display().to_string(),
            "--allow-plugin-rpc",
        ]);
        let o = cli(
            &["--server", &daemon.url, "load", &bad.display().to_string()],
            &[],
        );
        assert_eq!(o.status.code(), Some(4));
        assert!(
            text(&o.stderr).contains("non-manifold boundary edge"),
            "{}",
            text(&o.stderr)
        );
        let id = text(
            &cli(
                &[
                    "--server",
                    &daemon.url,
                    "load",
                    &torus.display().to_string(),
                ],
                &[],
            )
            .stdout,
        )
        .trim()
        .to_string();
        let name = plugin_file_name(PANICKING);
        assert!(
            cli(&["--server", &daemon.url, "plugins", "load", &name], &[])
                .status
                .success()
        );
        // Out of order is invalid input.
        let o = cli(
            &[
                "--server",
                &daemon.url,
                "quaternion-field",
                &id,
                "--impl",
                "counter",
            ],
            &[],
        );
        assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
        assert!(text(&o.stderr).contains("run Cut"), "{}", text(&o.stderr));
        // Internal: a stage that fails (here by panicking inside a plugin).
        assert!(
            cli(&["--server", &daemon.url, "cut", &id], &[])
                .status
                .success()
        );
        assert!(
            cli(
                &[
                    "--server",
                    &daemon.url,
                    "quaternion-field",
                    &id,
                    "--impl",
                    "counter"
                ],
                &[]
            )
            .status
            .success()
        );
        let o = cli(
            &[
                "--server",
                &daemon.url,
                "rounding-step",
                &id,
                "--impl",
                "panic",
            ],
            &[],
        );
        assert_eq!(o.status.code(), Some(5), "{}", text(&o.stderr));
        let list = cli(&["--server", &daemon.url, "plugins", "list"], &[]);
        assert!(
            text(&list.stdout).contains("counter"),
            "{}",
            text(&list.stdout)
        );
    }
}

#[test]
fn run_takes_the_hex_size_as_a_count_or_an_edge_length_and_reports_the_edges() {
    let bent = model("bent_tube.mesh").expect("bent_tube is in the repository");
    let coarse = TempDir::new("run-hexes");
    let (_, few) = run_model(&bent, &coarse, &["--hexes", "500"]);
    // `hex` is the mesh as written, as the README says.
    let written = &few["hex"];
    let hexes = written["hexes"].as_f64().unwrap();
    // The count is a target through the polycube's volume, met within a
    // factor the rounding of each side to whole units allows.
    assert!((250.0..=1000.0).contains(&hexes), "500 asked, {hexes} made");
    assert_eq!(few["quantization"]["scale_from"], "hexes", "{few}");
    let edges = &written["edge_length"];
    let (min, mean) = (
        edges["min"].as_f64().unwrap(),
        edges["mean"].as_f64().unwrap(),
    );
    assert!(0.0 < min && min <= mean, "{edges}");

    // An edge length half the coarse one's gives about eight times the hexes.
    let fine = TempDir::new("run-size");
    let half = format!("{}", mean / 2.0);
    let (_, many) = run_model(&bent, &fine, &["--size", &half]);
    assert_eq!(many["quantization"]["scale_from"], "edge_length", "{many}");
    let ratio = many["hex"]["hexes"].as_f64().unwrap() / hexes;
    assert!(
        (4.0..=16.0).contains(&ratio),
        "half the edge gave {ratio} times the hexes"
    );

    let dir = coarse.0.display().to_string();
    let model = bent.display().to_string();
    for bad in [
        vec!["--hexes", "0"],
        vec!["--size", "-1"],
        vec!["--size", "nan"],
        vec!["--hexes", "100", "--size", "0.1"],
        vec!["--hexes", "100", "--param", "quantize.scale=0.1"],
    ] {
        let mut args = vec!["run", model.as_str(), "--out", dir.as_str()];
        args.extend_from_slice(&bad);
        let o = cli(&args, &[]);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", text(&o.stderr));
    }
}
