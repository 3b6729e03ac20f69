//! A client that starts RunPipeline and then stops reading must not keep
//! the mesh locked: nothing the daemon awaits while holding a mesh's lock
//! depends on the client, so DeleteMesh on that mesh waits only for the
//! stages to finish computing.

use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_api::pb::polycube_service_client::PolycubeServiceClient;
use polycube_e2e::*;

/// A client whose streams accept only 1 KiB before it must read: the
/// daemon's sends back up at once when it does not.
async fn tight_client(url: &str) -> PolycubeServiceClient<tonic::transport::Channel> {
    let channel = tonic::transport::Endpoint::from_shared(url.to_string())
        .unwrap()
        .initial_stream_window_size(Some(1024))
        .initial_connection_window_size(Some(1024))
        .connect()
        .await
        .expect("connects");
    PolycubeServiceClient::new(channel)
}

/// Cut to rounding, one narrow ring of facets per rounding iteration: about
/// a hundred events on the bent tube, more than the daemon buffers for a
/// client (without reading it, the daemon of before this test blocked here).
fn chatty_pipeline(mesh_id: &str) -> pb::RunPipelineRequest {
    let reach = "0.01".to_string();
    pb::RunPipelineRequest {
        mesh_id: mesh_id.into(),
        stop_at_unimplemented: true,
        last: pb::Stage::Rounding as i32,
        choices: vec![pb::StageChoice {
            stage: pb::Stage::Rounding as i32,
            implementation: String::new(),
            params: Some(pb::StageParams {
                values: [("reach".to_string(), reach)].into(),
            }),
        }],
        ..Default::default()
    }
}

#[test]
fn a_client_that_stops_reading_does_not_block_delete_mesh() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let daemon = Daemon::start(&[]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        // How long the pipeline takes, and how much it says, for a reader.
        let id = upload(&mut c, &bent).await.unwrap().mesh_id;
        let started = Instant::now();
        let mut stream = c
            .run_pipeline(chatty_pipeline(&id))
            .await
            .unwrap()
            .into_inner();
        let mut events = 0;
        while stream.message().await.unwrap().is_some() {
            events += 1;
        }
        let computing = started.elapsed();

        // Now a client that reads nothing.
        let id = upload(&mut c, &bent).await.unwrap().mesh_id;
        let mut stalled = tight_client(&daemon.url).await;
        let unread = stalled.run_pipeline(chatty_pipeline(&id)).await.unwrap();
        let started = Instant::now();
        let deleted = tokio::time::timeout(
            computing * 3 + Duration::from_secs(10),
            c.delete_mesh(pb::DeleteMeshRequest {
                mesh_id: id.clone(),
            }),
        )
        .await;
        let waited = started.elapsed();
        eprintln!(
            "the pipeline computes in {:.2} s and sends {events} events; DeleteMesh behind an \
             unread one returned after {:.2} s",
            computing.as_secs_f64(),
            waited.as_secs_f64()
        );
        deleted
            .expect("DeleteMesh waited for a client that does not read")
            .expect("the mesh is deleted");
        assert!(
            events > 64,
            "only {events} events: the test would not stall a client"
        );
        drop(unread);
        // The daemon serves on.
        c.list_meshes(pb::ListMeshesRequest {}).await.unwrap();
    });
}
