//! Many clients at once: 8 `polycube run` processes on 3 models against one
//! daemon, and 8 gRPC clients sharing 3 resident meshes (calls on one mesh
//! queue behind its lock, different meshes run in parallel).

use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_e2e::*;

const MODELS: [&str; 3] = ["torus.mesh", "bent_tube.mesh", "cube.mesh"];

#[test]
fn eight_cli_clients_on_three_models_all_succeed() {
    let Some(models) = MODELS.iter().map(|m| model(m)).collect::<Option<Vec<_>>>() else {
        return;
    };
    const EXTRINSIC: &str = "polycube-plugin-extrinsic";
    let plugins = plugin_dir(&[EXTRINSIC]);
    let daemon = Daemon::start(&[
        "--plugin-dir",
        &plugins.0.display().to_string(),
        "--allow-plugin-rpc",
    ]);
    let out = TempDir::new("eight");
    let extrinsic = plugin_file_name(EXTRINSIC);
    let start = Instant::now();
    let children: Vec<_> = (0..8)
        .map(|i| {
            let dir = out.join(&format!("run{i}"));
            let mut cmd = std::process::Command::new(&binaries().polycube);
            cmd.args(["--server", &daemon.url, "run"])
                .arg(&models[i % 3])
                .arg("--out")
                .arg(&dir);
            // Two clients run the intrinsic stage I (seconds each); the others the
            // extrinsic plugin, all loading it concurrently from the daemon's
            // plugin directory, so 2 cores suffice.
            if i >= 2 {
                cmd.arg("--plugin").arg(&extrinsic);
                cmd.args([
                    "--use",
                    "quaternion_field=extrinsic",
                    "--use",
                    "rounding=extrinsic",
                ]);
            }
            let child = cmd
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("client starts");
            (i, dir, child)
        })
        .collect();
    for (i, dir, child) in children {
        let output = child.wait_with_output().expect("client finishes");
        assert!(
            output.status.success(),
            "client {i} failed: {}\n{}",
            String::from_utf8_lossy(&output.stderr),
            daemon.log_text()
        );
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("report.json")).expect("report.json"),
        )
        .unwrap();
        let expected_name = MODELS[i % 3];
        assert_eq!(report["model"]["name"], expected_name, "client {i}");
        assert!(
            report["cut"]["cut_patches"].is_u64(),
            "client {i}: {report}"
        );
        let labeling = if i >= 2 { "extrinsic" } else { "successive" };
        assert_eq!(
            report["labeling"]["implementation"], labeling,
            "client {i}: {report}"
        );
        assert!(
            dir.join("labels.mesh").exists() && dir.join("domain.vtk").exists(),
            "client {i}"
        );
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            stdout.lines().any(|l| l.ends_with("report.json")),
            "client {i} printed {stdout}"
        );
    }
    eprintln!(
        "8 concurrent `polycube run` clients: {:.2} s",
        start.elapsed().as_secs_f64()
    );
    // Every client deleted its mesh afterwards.
    let rt = runtime();
    let left = rt.block_on(async {
        connect(&daemon.url, None)
            .await
            .list_meshes(pb::ListMeshesRequest {})
            .await
    });
    assert_eq!(left.unwrap().into_inner().meshes.len(), 0);
}

#[test]
fn eight_grpc_clients_share_three_resident_meshes() {
    let Some(models) = MODELS.iter().map(|m| model(m)).collect::<Option<Vec<_>>>() else {
        return;
    };
    let daemon = Daemon::start(&[]);
    let rt = runtime();
    rt.block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let mut ids = Vec::new();
        for m in &models {
            ids.push(upload(&mut c, m).await.expect("loads").mesh_id);
        }
        let mut tasks = Vec::new();
        for i in 0..8 {
            let (url, id) = (daemon.url.clone(), ids[i % 3].clone());
            tasks.push(tokio::spawn(async move {
                let mut c = connect(&url, None).await;
                for _ in 0..5 {
                    let r = c.cut(stage_request(&id, "", &[])).await?.into_inner();
                    assert_eq!(r.mesh_id, id);
                    let info = c
                        .get_mesh_info(pb::GetMeshInfoRequest {
                            mesh_id: id.clone(),
                        })
                        .await?
                        .into_inner();
                    assert_eq!(history(&info), ["cut"]);
                }
                Ok::<_, tonic::Status>(())
            }));
        }
        for t in tasks {
            tokio::time::timeout(Duration::from_secs(120), t)
                .await
                .expect("in time")
                .unwrap()
                .expect("all calls succeed");
        }
        // A re-run cut on the same mesh gives the same cut: no call saw a half-written state.
        for id in &ids {
            let info = c
                .get_mesh_info(pb::GetMeshInfoRequest {
                    mesh_id: id.clone(),
                })
                .await
                .unwrap()
                .into_inner();
            let report: serde_json::Value = serde_json::from_str(&info.report_json).unwrap();
            let again = c
                .cut(stage_request(id, "", &[]))
                .await
                .unwrap()
                .into_inner();
            let again: serde_json::Value = serde_json::from_str(&again.report_json).unwrap();
            assert_eq!(report["cut"], again["cut"]);
        }
    });
}
