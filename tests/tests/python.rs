//! The Python client generated from proto/ drives the daemon: the proof
//! that other languages can. Needs python3 with python/requirements.txt
//! installed; outside CI the test is skipped with a note when they are
//! missing, in CI (CI set) their absence fails it.

use std::path::Path;
use std::process::Command;

use polycube_e2e::*;

const PYTHON_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../python");

fn python_ready() -> bool {
    let ok = Command::new("python3")
        .args([
            "-c",
            "import grpc, grpc_tools, grpc_reflection, google.protobuf",
        ])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install python/requirements.txt"
        );
        eprintln!(
            "skipping: python3 with grpcio, grpcio-tools, grpcio-reflection is not installed (pip install -r python/requirements.txt)"
        );
    }
    ok
}

fn python(args: &[&str]) -> std::process::Output {
    Command::new("python3")
        .args(args)
        .output()
        .expect("python3 runs")
}

#[test]
fn the_committed_python_client_is_what_grpcio_tools_generates_from_proto() {
    if !python_ready() {
        return;
    }
    let out = TempDir::new("pygen");
    let o = python(&[
        &format!("{PYTHON_DIR}/generate.py"),
        "--out",
        &out.0.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "polycube_pb2.py",
        "polycube_pb2_grpc.py",
        "state_pb2.py",
        "polycube_pb2.pyi",
        "state_pb2.pyi",
    ] {
        let fresh = std::fs::read_to_string(out.0.join("polycube/v1").join(f)).unwrap();
        let committed =
            std::fs::read_to_string(Path::new(PYTHON_DIR).join("polycube/v1").join(f)).unwrap();
        assert!(
            fresh == committed,
            "python/polycube/v1/{f} is stale: run python3 python/generate.py"
        );
    }
}

#[test]
fn python_drives_a_pipeline_and_lists_the_services_through_reflection() {
    if !python_ready() {
        return;
    }
    let torus = model("torus.mesh").expect("torus is in the repository");
    let dir = TempDir::new("pytoken");
    std::fs::write(dir.join("token"), "py-token").unwrap();
    let daemon = Daemon::start(&["--token-file", &dir.join("token").display().to_string()]);
    let driver = format!("{PYTHON_DIR}/drive_pipeline.py");

    let o = python(&[&driver, "--server", &daemon.url, "--list-services"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let services = String::from_utf8_lossy(&o.stdout).into_owned();
    for s in ["polycube.v1.PolycubeService", "grpc.health.v1.Health"] {
        assert!(
            services.lines().any(|l| l == s),
            "{s} not listed: {services}"
        );
    }

    let o = python(&[
        &driver,
        "--server",
        &daemon.url,
        &torus.display().to_string(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "without the token the driver fails"
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("UNAUTHENTICATED"));

    let o = python(&[
        &driver,
        "--server",
        &daemon.url,
        "--token",
        "py-token",
        &torus.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["stages"][0]["stage"], "STAGE_CUT");
    assert_eq!(summary["report"]["model"]["genus"], 1);
    assert_eq!(summary["report"]["cut"], summary["pipeline_report"]["cut"]);
    assert!(
        summary["report"]["cut"]["cut_patches"].as_u64().unwrap() >= 1,
        "a torus needs a cut: {summary}"
    );
    // The verdict comes with RunPipeline's last message and in the report.
    assert_eq!(summary["verdict"]["valid"], true, "{}", summary["verdict"]);
    assert_eq!(summary["verdict"]["labels"], "intrinsic");
    assert_eq!(summary["report"]["verdict"]["valid"], true);
}
