//! Checkpoints: `kill -9` loses no finished stage, a restart with the same
//! `--state-dir` restores every mesh; SIGTERM shuts down gracefully.

use std::time::Duration;

use polycube_api::pb;
use polycube_e2e::*;

#[test]
fn kill_9_then_restart_restores_the_meshes() {
    let (Some(torus), Some(bent)) = (model("torus.mesh"), model("bent_tube.mesh")) else {
        return;
    };
    let state = TempDir::new("state");
    let dir = state.0.display().to_string();
    let mut daemon = Daemon::start(&["--state-dir", &dir]);
    let rt = runtime();
    let (cut_id, fresh_id, before) = rt.block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let a = upload(&mut c, &torus).await.unwrap().mesh_id;
        let b = upload(&mut c, &bent).await.unwrap().mesh_id;
        c.cut(stage_request(&a, "", &[])).await.unwrap();
        (
            a,
            b,
            c.list_meshes(pb::ListMeshesRequest {})
                .await
                .unwrap()
                .into_inner()
                .meshes,
        )
    });
    assert_eq!(before.len(), 2);
    let status = daemon
        .signal("KILL", Duration::from_secs(5))
        .expect("killed");
    assert!(!status.success());
    drop(daemon);

    let daemon = Daemon::start(&["--state-dir", &dir]);
    rt.block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let after = c
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap()
            .into_inner()
            .meshes;
        assert_eq!(after.len(), 2);
        for (b, a) in before.iter().zip(&after) {
            assert_eq!(a.mesh_id, b.mesh_id);
            assert_eq!(a.tets, b.tets);
            assert_eq!(a.history, b.history);
            assert_eq!(
                a.report_json, b.report_json,
                "the report survives bit for bit"
            );
        }
        let by_id = |id: &str| after.iter().find(|m| m.mesh_id == id).expect("restored");
        assert_eq!(history(by_id(&cut_id)), ["cut"]);
        assert!(history(by_id(&fresh_id)).is_empty());
        // The restored mesh takes the next stage, and a new mesh gets a fresh id.
        c.cut(stage_request(&fresh_id, "", &[]))
            .await
            .expect("restored mesh is usable");
        let new = upload(&mut c, &torus).await.unwrap().mesh_id;
        assert!(after.iter().all(|m| m.mesh_id != new), "id {new} reused");
        // Deleting removes the checkpoint too.
        c.delete_mesh(pb::DeleteMeshRequest {
            mesh_id: new.clone(),
        })
        .await
        .unwrap();
    });
    let files: Vec<_> = std::fs::read_dir(&state.0)
        .unwrap()
        .filter_map(|e| e.ok())
        .collect();
    assert_eq!(
        files.len(),
        2,
        "one checkpoint per resident mesh: {files:?}"
    );
}

#[test]
fn a_corrupt_checkpoint_is_skipped_with_a_warning() {
    let state = TempDir::new("corrupt");
    std::fs::write(
        state.join("broken-1.state.pb"),
        b"polycube-state-v1\n\xff\xff\xff",
    )
    .unwrap();
    let daemon = Daemon::start(&["--state-dir", &state.0.display().to_string()]);
    let n = runtime().block_on(async {
        connect(&daemon.url, None)
            .await
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap()
            .into_inner()
            .meshes
            .len()
    });
    assert_eq!(n, 0);
    assert!(
        daemon.log_text().contains("broken-1.state.pb"),
        "{}",
        daemon.log_text()
    );
}

#[test]
fn sigterm_shuts_down_gracefully() {
    let mut daemon = Daemon::start(&[]);
    runtime().block_on(async {
        connect(&daemon.url, None)
            .await
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap();
    });
    let status = daemon
        .signal("TERM", Duration::from_secs(10))
        .expect("exits after SIGTERM");
    assert!(status.success(), "{status}");
    assert!(
        daemon.log_text().contains("stopped"),
        "{}",
        daemon.log_text()
    );
}

#[test]
fn kill_9_right_after_a_delete_does_not_bring_the_mesh_back() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let state = TempDir::new("state-delete");
    let dir = state.0.display().to_string();
    let mut daemon = Daemon::start(&["--state-dir", &dir]);
    let rt = runtime();
    let (kept, deleted) = rt.block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let kept = upload(&mut c, &bent).await.unwrap().mesh_id;
        let deleted = upload(&mut c, &bent).await.unwrap().mesh_id;
        // A stage rewrote its checkpoint just before.
        c.cut(stage_request(&deleted, "", &[])).await.unwrap();
        c.delete_mesh(pb::DeleteMeshRequest {
            mesh_id: deleted.clone(),
        })
        .await
        .unwrap();
        (kept, deleted)
    });
    daemon
        .signal("KILL", Duration::from_secs(5))
        .expect("killed");
    drop(daemon);
    let daemon = Daemon::start(&["--state-dir", &dir]);
    let ids: Vec<String> = rt.block_on(async {
        connect(&daemon.url, None)
            .await
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap()
            .into_inner()
            .meshes
            .into_iter()
            .map(|m| m.mesh_id)
            .collect()
    });
    assert_eq!(ids, [kept], "{deleted} came back");
}

#[cfg(unix)]
#[test]
fn checkpoints_are_private_stale_temporaries_go_and_restore_keeps_the_limits() {
    use std::os::unix::fs::PermissionsExt;
    let torus = model("torus.mesh").expect("torus is in the repository");
    let state = TempDir::new("state-limits");
    let dir = state.0.display().to_string();
    let mut daemon = Daemon::start(&["--state-dir", &dir]);
    let rt = runtime();
    rt.block_on(async {
        let mut c = connect(&daemon.url, None).await;
        for _ in 0..3 {
            upload(&mut c, &torus).await.unwrap();
        }
    });
    daemon
        .signal("KILL", Duration::from_secs(5))
        .expect("killed");
    drop(daemon);
    let files: Vec<_> = std::fs::read_dir(&state.0)
        .unwrap()
        .filter_map(|e| e.ok())
        .collect();
    assert_eq!(files.len(), 3);
    for f in &files {
        let mode = f.metadata().unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{:?}", f.path());
    }
    // A write a crash interrupted.
    let torn = state.join(".torus-9.state.pb.tmp");
    std::fs::write(&torn, b"polycube-state-v1\n\x01").unwrap();
    let daemon = Daemon::start(&["--state-dir", &dir, "--max-meshes", "2"]);
    let n = rt.block_on(async {
        connect(&daemon.url, None)
            .await
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap()
            .into_inner()
            .meshes
            .len()
    });
    assert_eq!(n, 2, "restore went past --max-meshes");
    assert!(!torn.exists(), "the stale temporary file is still there");
    let log = daemon.log_text();
    assert!(
        log.contains("left on disk") && log.contains("--max-meshes"),
        "{log}"
    );
    // The mesh not restored is still on disk for a later start.
    assert_eq!(std::fs::read_dir(&state.0).unwrap().count(), 3);
}
