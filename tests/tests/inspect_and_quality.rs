//! Inspect and the quality histograms, both made by the daemon: `polycube
//! info FILE` asks a private daemon (or `--server`) and prints what the
//! pipeline sees, the RPC keeps nothing and refuses a bad file as
//! INVALID_ARGUMENT, and the `quality-svg` / `quality-raw-svg` artifacts
//! are the pictures `run` writes.

use polycube_api::pb;
use polycube_e2e::*;
use tonic::Code;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The upload messages of the file at `path`.
fn messages(path: &std::path::Path) -> Vec<pb::UploadMeshRequest> {
    upload_messages(path, 64 << 10)
}

#[test]
fn inspect_reports_a_file_without_keeping_it_and_refuses_a_bad_one() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let daemon = Daemon::start(&[]);
    let rt = runtime();
    rt.block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let r = c
            .inspect(tokio_stream::iter(messages(&torus)))
            .await
            .expect("Inspect answers")
            .into_inner();
        let report: serde_json::Value = serde_json::from_str(&r.report_json).unwrap();
        assert_eq!(report["model"]["genus"], 1, "{report}");
        assert!(report["cut"]["cut_facets"].is_u64(), "{report}");
        assert!(report["boundary_surfaces"].is_array(), "{report}");
        // Nothing stays resident.
        let list = c.list_meshes(pb::ListMeshesRequest {}).await.unwrap();
        assert!(list.into_inner().meshes.is_empty());
        // A header alone is an empty file: invalid input, not a panic.
        let header = messages(&torus).remove(0);
        let e = c
            .inspect(tokio_stream::iter(vec![header]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
        // No header at all.
        let e = c
            .inspect(tokio_stream::iter(Vec::<pb::UploadMeshRequest>::new()))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    });

    // The CLI: a private daemon by default, the shared one with --server;
    // both give the same report (but for the time spent reading).
    let private = cli(&["info", &torus.display().to_string(), "--json"], &[]);
    assert!(private.status.success(), "{}", text(&private.stderr));
    let mut private: serde_json::Value = serde_json::from_slice(&private.stdout).unwrap();
    let shared = cli(
        &[
            "--server",
            &daemon.url,
            "info",
            &torus.display().to_string(),
            "--json",
        ],
        &[],
    );
    assert!(shared.status.success(), "{}", text(&shared.stderr));
    let mut shared: serde_json::Value = serde_json::from_slice(&shared.stdout).unwrap();
    private["read_s"] = serde_json::Value::Null;
    shared["read_s"] = serde_json::Value::Null;
    assert_eq!(private, shared);
    let lines = cli(&["info", &torus.display().to_string()], &[]);
    assert!(lines.status.success(), "{}", text(&lines.stderr));
    let lines = text(&lines.stdout);
    assert!(lines.contains("genus                1"), "{lines}");
    assert!(lines.contains("cut                  "), "{lines}");

    // A surface: what its validation finds.
    if let Some(stl) = model("bent_tube.stl") {
        let o = cli(&["info", &stl.display().to_string(), "--json"], &[]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(report["model"]["input"], "surface", "{report}");
    }
}

#[test]
fn the_quality_artifacts_are_the_pictures_run_writes() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let out = TempDir::new("quality-artifacts");
    let o = cli(
        &[
            "run",
            &torus.display().to_string(),
            "--out",
            &out.0.display().to_string(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let written = std::fs::read_to_string(out.join("quality.svg")).unwrap();
    let written_raw = std::fs::read_to_string(out.join("quality_raw.svg")).unwrap();

    let daemon = Daemon::start(&[]);
    let server = ["--server", daemon.url.as_str()];
    let load = cli(
        &[&server[..], &["load", &torus.display().to_string()]].concat(),
        &[],
    );
    assert!(load.status.success(), "{}", text(&load.stderr));
    let id = text(&load.stdout).trim().to_string();
    // Before extraction there is no hex mesh to measure: invalid input.
    let early = cli(
        &[
            &server[..],
            &[
                "export",
                &id,
                "quality-svg",
                "-o",
                &out.0.display().to_string(),
            ],
        ]
        .concat(),
        &[],
    );
    assert_eq!(early.status.code(), Some(4), "{}", text(&early.stderr));
    assert!(
        text(&early.stderr).contains("ExtractHex"),
        "{}",
        text(&early.stderr)
    );
    let pipeline = cli(&[&server[..], &["pipeline", &id]].concat(), &[]);
    assert!(pipeline.status.success(), "{}", text(&pipeline.stderr));
    let report_path = out.join("exported.report.json");
    let e = cli(
        &[
            &server[..],
            &[
                "export",
                &id,
                "report",
                "-o",
                &report_path.display().to_string(),
            ],
        ]
        .concat(),
        &[],
    );
    assert!(e.status.success(), "{}", text(&e.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    for (artifact, file, section) in [
        ("quality-svg", "exported.svg", "hex"),
        ("quality-raw-svg", "exported_raw.svg", "extraction"),
    ] {
        let path = out.join(file);
        let e = cli(
            &[
                &server[..],
                &["export", &id, artifact, "-o", &path.display().to_string()],
            ]
            .concat(),
            &[],
        );
        assert!(e.status.success(), "{}", text(&e.stderr));
        assert!(text(&e.stdout).contains(file), "{}", text(&e.stdout));
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // The picture is of that mesh: its hex count and its negative hexes.
        let figures = &report[section];
        let negative = (figures["negative_scaled_jacobian"].as_f64().unwrap()
            * figures["hexes"].as_f64().unwrap())
        .round();
        let title = format!(
            "{} hexes; scaled Jacobian &lt; 0: {negative} (",
            figures["hexes"]
        );
        assert!(
            svg.contains(&title),
            "{artifact}: {title} not in the picture"
        );
    }
    // What run wrote is the same kind of picture, of its own mesh.
    for svg in [written, written_raw] {
        assert!(svg.starts_with("<svg") && svg.contains(" hexes; scaled Jacobian &lt; 0: "));
    }
}
