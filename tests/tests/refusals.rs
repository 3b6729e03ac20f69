//! What the daemon refuses, with which code and message: malformed uploads,
//! oversized messages, resource limits, missing tokens, stages out of order,
//! and a plugin that panics (after which the daemon keeps serving).

use std::time::Duration;

use polycube_api::pb;
use polycube_e2e::*;
use tonic::Code;

/// Each malformed file of shared/models/messy and a phrase its refusal must contain.
const MESSY: [(&str, &str); 12] = [
    ("empty.mesh", "the file is empty"),
    ("not_a_mesh.mesh", "not a mesh file"),
    ("truncated.mesh", "ends early"),
    (
        "index_out_of_range.mesh",
        "refers to vertex 913, but the mesh has 905 vertices",
    ),
    ("nan_coordinate.mesh", "NaN or infinite"),
    ("degenerate_tet.mesh", "zero volume"),
    ("duplicate_tet.mesh", "same four vertices"),
    ("mixed_orientation.mesh", "mixed orientation"),
    ("bowtie_vertex.mesh", "non-manifold boundary vertex"),
    ("bowtie_edge.mesh", "non-manifold boundary edge"),
    ("airplane.mesh", "non-manifold"),
    ("two_components.mesh", "disconnected solids"),
];

#[test]
fn malformed_uploads_are_refused_naming_file_and_problem() {
    let Some(dir) = model("messy/empty.mesh").and_then(|p| p.parent().map(|d| d.to_path_buf()))
    else {
        return;
    };
    let daemon = Daemon::start(&[]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        for (file, phrase) in MESSY {
            let result = upload(&mut c, &dir.join(file)).await;
            let err = match (file, result) {
                // Two solids load (info shows them) but cannot be cut.
                ("two_components.mesh", Ok(info)) => {
                    assert_eq!(info.topology.unwrap().components, 2);
                    let e = c
                        .cut(stage_request(&info.mesh_id, "", &[]))
                        .await
                        .unwrap_err();
                    assert_eq!(e.code(), Code::FailedPrecondition, "{file}: {e:?}");
                    e
                }
                (_, Ok(info)) => panic!("{file} was accepted as {}", info.mesh_id),
                (_, Err(e)) => {
                    assert_eq!(e.code(), Code::InvalidArgument, "{file}: {e:?}");
                    e
                }
            };
            assert!(
                err.message().contains(file),
                "{file}: the message does not name the file: {}",
                err.message()
            );
            assert!(
                err.message().contains(phrase),
                "{file}: expected {phrase:?} in {:?}",
                err.message()
            );
        }
        // A flipped mesh is repaired with a warning.
        let info = upload(&mut c, &dir.join("all_flipped.mesh"))
            .await
            .expect("all_flipped loads");
        assert!(
            info.warnings.iter().any(|w| w.contains("flipped")),
            "{:?}",
            info.warnings
        );
        // Only the two meshes that loaded are resident; the daemon serves on.
        let n = c
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap()
            .into_inner()
            .meshes
            .len();
        assert_eq!(n, 2);
    });
}

#[test]
fn oversized_messages_and_uploads_are_resource_exhausted() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    assert!(std::fs::metadata(&torus).unwrap().len() > 100 << 10);
    let daemon = Daemon::start(&[
        "--max-message-mb",
        "1",
        "--max-upload-mb",
        "1",
        "--max-meshes",
        "2",
    ]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        // One message over the message limit.
        let big = vec![b' '; 2 << 20];
        let msgs = vec![
            pb::UploadMeshRequest {
                part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
                    name: "big.mesh".into(),
                    ..Default::default()
                })),
            },
            pb::UploadMeshRequest {
                part: Some(pb::upload_mesh_request::Part::Chunk(big.clone())),
            },
        ];
        let e = c.upload_mesh(tokio_stream::iter(msgs)).await.unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
        assert!(e.message().contains("--max-message-mb"), "{e:?}");
        // A unary request over the message limit.
        let e = c
            .load_mesh(pb::LoadMeshRequest {
                path: "x".repeat(2 << 20),
                ..Default::default()
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
        // Small messages adding up past the upload limit.
        let mut msgs = vec![pb::UploadMeshRequest {
            part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
                name: "big.mesh".into(),
                ..Default::default()
            })),
        }];
        msgs.extend((0..20).map(|_| pb::UploadMeshRequest {
            part: Some(pb::upload_mesh_request::Part::Chunk(vec![b' '; 100 << 10])),
        }));
        let e = c.upload_mesh(tokio_stream::iter(msgs)).await.unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
        assert!(e.message().contains("--max-upload-mb"), "{e:?}");
        // A declared size over the limit is refused up front.
        let msgs = vec![pb::UploadMeshRequest {
            part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
                name: "x.mesh".into(),
                format: 0,
                total_bytes: 5 << 20,
            })),
        }];
        assert_eq!(
            c.upload_mesh(tokio_stream::iter(msgs))
                .await
                .unwrap_err()
                .code(),
            Code::ResourceExhausted
        );
        // The mesh limit.
        upload(&mut c, &torus).await.unwrap();
        upload(&mut c, &torus).await.unwrap();
        let e = upload(&mut c, &torus).await.unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted);
        assert!(e.message().contains("--max-meshes"), "{e:?}");
    });
}

#[test]
fn the_memory_limit_refuses_a_mesh_that_does_not_fit() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let daemon = Daemon::start(&["--max-memory-mb", "1"]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let e = upload(&mut c, &torus).await.unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
        assert!(e.message().contains("--max-memory-mb"), "{e:?}");
    });
}

#[test]
fn calls_without_the_right_token_are_refused() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let dir = TempDir::new("token");
    let token_file = dir.join("token");
    std::fs::write(&token_file, "s3cret-token\n").unwrap();
    let tf = token_file.display().to_string();
    let daemon = Daemon::start(&["--token-file", &tf]);
    runtime().block_on(async {
        for token in [None, Some("wrong")] {
            let mut c = connect(&daemon.url, token).await;
            let e = c.list_meshes(pb::ListMeshesRequest {}).await.unwrap_err();
            assert_eq!(e.code(), Code::Unauthenticated, "token {token:?}: {e:?}");
            assert_eq!(
                upload(&mut c, &torus).await.unwrap_err().code(),
                Code::Unauthenticated
            );
        }
        let mut c = connect(&daemon.url, Some("s3cret-token")).await;
        upload(&mut c, &torus)
            .await
            .expect("the right token passes");
    });
    // The CLI: token from a file or from POLYCUBE_TOKEN; none is a connection failure (exit 3).
    let no = cli(&["--server", &daemon.url, "list"], &[]);
    assert_eq!(
        no.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&no.stderr)
    );
    let with_file = cli(&["--server", &daemon.url, "--token-file", &tf, "list"], &[]);
    assert!(
        with_file.status.success(),
        "{}",
        String::from_utf8_lossy(&with_file.stderr)
    );
    let with_env = cli(
        &["--server", &daemon.url, "list"],
        &[("POLYCUBE_TOKEN", "s3cret-token")],
    );
    assert!(with_env.status.success());
    assert!(String::from_utf8_lossy(&with_env.stdout).contains("torus"));
}

#[test]
fn listening_beyond_loopback_needs_a_token() {
    // Refused before binding, so nothing listens on the network.
    let e = Daemon::try_start_on("0.0.0.0:0", &[])
        .err()
        .expect("refused");
    assert!(e.contains("requires --token-file"), "{e}");
}

#[test]
fn a_stage_out_of_order_says_what_to_run_first() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let path = plugin("polycube-plugin-panicking-test")
        .display()
        .to_string();
    let daemon = Daemon::start(&["--plugin", &path]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let id = upload(&mut c, &torus).await.unwrap().mesh_id;
        let e = c
            .solve_quaternion_field(stage_request(&id, "counter", &[]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::FailedPrecondition);
        assert!(e.message().contains("run Cut"), "{e:?}");
        let e = c
            .cut(stage_request("no-such-mesh", "", &[]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::NotFound);
        let e = c
            .cut(stage_request(&id, "no-such-impl", &[]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::NotFound);
        assert!(
            e.message().contains("spanning-tree"),
            "lists the available ones: {e:?}"
        );
        // Out of order among built-ins: the message names the RPC to run first.
        let e = c
            .extract_hex(stage_request(&id, "", &[]))
            .await
            .unwrap_err();
        assert!(
            matches!(e.code(), Code::FailedPrecondition | Code::Unimplemented),
            "{e:?}"
        );
        if e.code() == Code::FailedPrecondition {
            assert!(e.message().contains("run Quantize"), "{e:?}");
        }
        // A stage nobody implements answers UNIMPLEMENTED, never fake data.
        let missing = c
            .list_implementations(pb::ListImplementationsRequest { stage: 0 })
            .await
            .unwrap()
            .into_inner()
            .unimplemented;
        match missing.first() {
            None => {
                eprintln!("note: every stage has an implementation; UNIMPLEMENTED is not exercised")
            }
            Some(&stage) => {
                let kind = pb::Stage::try_from(stage).unwrap();
                let mut req = pb::RunPipelineRequest {
                    mesh_id: id.clone(),
                    first: stage,
                    last: stage,
                    ..Default::default()
                };
                let mut stream = c.run_pipeline(req.clone()).await.unwrap().into_inner();
                let e = loop {
                    match stream.message().await {
                        Err(e) => break e,
                        Ok(Some(_)) => continue,
                        Ok(None) => panic!("stage {} ran without an implementation", kind.name()),
                    }
                };
                assert_eq!(e.code(), Code::Unimplemented, "{e:?}");
                req.stop_at_unimplemented = true;
                let mut stream = c.run_pipeline(req).await.unwrap().into_inner();
                let mut done = None;
                while let Some(ev) = stream.message().await.unwrap() {
                    if let Some(pb::pipeline_event::Event::Done(d)) = ev.event {
                        done = Some(d);
                    }
                }
                assert_eq!(done.unwrap().not_implemented, [stage]);
            }
        }
        let e = c
            .export_artifact(pb::ExportArtifactRequest {
                mesh_id: id.clone(),
                artifact: pb::Artifact::Hex as i32,
                format: 0,
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::FailedPrecondition);
        let e = c.cut(stage_request(&id, "", &[])).await;
        assert!(e.is_ok());
    });
}

#[test]
fn a_panicking_plugin_leaves_the_daemon_serving() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    const PANICKING: &str = "polycube-plugin-panicking-test";
    let plugins = plugin_dir(&[PANICKING]);
    let daemon = Daemon::start(&[
        "--plugin-dir",
        &plugins.0.display().to_string(),
        "--allow-plugin-rpc",
    ]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let file_name = plugin_file_name(PANICKING);
        let loaded = c
            .load_plugin(pb::LoadPluginRequest {
                file_name: file_name.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(loaded.implementations.len(), 3);
        let id = upload(&mut c, &torus).await.unwrap().mesh_id;
        c.cut(stage_request(&id, "", &[])).await.unwrap();
        c.solve_quaternion_field(stage_request(&id, "counter", &[]))
            .await
            .unwrap();
        let before = c
            .get_mesh_info(pb::GetMeshInfoRequest {
                mesh_id: id.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        for _ in 0..3 {
            let e = c
                .rounding_step(stage_request(&id, "panic", &[]))
                .await
                .unwrap_err();
            assert_eq!(e.code(), Code::Internal, "{e:?}");
            assert!(e.message().contains("deliberate panic"), "{e:?}");
        }
        let e = c
            .rounding_step(stage_request(&id, "wrong-length", &[]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::Internal, "{e:?}");
        let after = c
            .get_mesh_info(pb::GetMeshInfoRequest {
                mesh_id: id.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(after.history, before.history);
        assert_eq!(after.report_json, before.report_json);
        // Health says serving, other calls work, and the plugin unloads.
        let channel = tonic::transport::Channel::from_shared(daemon.url.clone())
            .unwrap()
            .connect()
            .await
            .unwrap();
        let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
        let status = health
            .check(tonic_health::pb::HealthCheckRequest {
                service: "polycube.v1.PolycubeService".into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        assert_eq!(
            status,
            tonic_health::pb::health_check_response::ServingStatus::Serving as i32
        );
        c.cut(stage_request(&id, "", &[])).await.unwrap();
        let removed = c
            .unload_plugin(pb::UnloadPluginRequest { file_name })
            .await
            .unwrap()
            .into_inner()
            .removed;
        assert_eq!(removed.len(), 3);
        let e = c
            .rounding_step(stage_request(&id, "panic", &[]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::NotFound);
        tokio::time::sleep(Duration::from_millis(10)).await;
    });
}
