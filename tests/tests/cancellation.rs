//! A cancelled or timed-out stage stops within a second and leaves the
//! mesh exactly as before the call; the daemon keeps serving.

use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_e2e::*;
use tonic::Code;

const TEST_PLUGIN: &str = "polycube-plugin-panicking-test";

/// A daemon with the test plugin loaded at start.
fn daemon() -> Daemon {
    Daemon::start(&["--plugin", &plugin(TEST_PLUGIN).display().to_string()])
}

async fn setup(daemon: &Daemon) -> (Client, String, String) {
    let mut c = connect(&daemon.url, None).await;
    let torus = model("torus.mesh").expect("torus is in the repository");
    let id = upload(&mut c, &torus).await.unwrap().mesh_id;
    c.cut(stage_request(&id, "", &[])).await.unwrap();
    let report = c
        .get_mesh_info(pb::GetMeshInfoRequest {
            mesh_id: id.clone(),
        })
        .await
        .unwrap()
        .into_inner()
        .report_json;
    (c, id, report)
}

/// After a cancelled call the next call on the mesh gets the lock within a
/// second, the state is as before, and the stage runs normally.
async fn assert_unchanged_and_usable(
    c: &mut Client,
    id: &str,
    report: &str,
    cancelled_at: Instant,
) {
    let info = c
        .get_mesh_info(pb::GetMeshInfoRequest { mesh_id: id.into() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(history(&info), ["cut"]);
    assert_eq!(info.report_json, report);
    let r = c
        .solve_quaternion_field(stage_request(id, "counter", &[]))
        .await
        .expect("the mesh is usable");
    let waited = cancelled_at.elapsed();
    assert!(
        waited < Duration::from_secs(2),
        "the next call waited {waited:?} for the cancelled one"
    );
    eprintln!(
        "next call done {:.3} s after the cancellation",
        waited.as_secs_f64()
    );
    assert_eq!(r.into_inner().implementation, "counter");
}

#[test]
fn a_deadline_stops_a_running_stage_and_leaves_the_state() {
    let daemon = daemon();
    runtime().block_on(async {
        let (mut c, id, report) = setup(&daemon).await;
        let mut req = tonic::Request::new(stage_request(
            &id,
            "counter",
            &[("wait_for_cancel", "true")],
        ));
        req.set_timeout(Duration::from_millis(500));
        let err = c
            .solve_quaternion_field(req)
            .await
            .expect_err("the stage waits until cancelled");
        assert!(
            matches!(err.code(), Code::DeadlineExceeded | Code::Cancelled),
            "{err:?}"
        );
        assert_unchanged_and_usable(&mut c, &id, &report, Instant::now()).await;
    });
    assert!(
        daemon
            .log_text()
            .contains("refused or failed; state unchanged"),
        "{}",
        daemon.log_text()
    );
}

#[test]
fn a_client_that_goes_away_cancels_its_stage() {
    let daemon = daemon();
    runtime().block_on(async {
        let (mut c, id, report) = setup(&daemon).await;
        let mut other = c.clone();
        let req = stage_request(&id, "counter", &[("wait_for_cancel", "true")]);
        let call = tokio::spawn(async move { other.solve_quaternion_field(req).await });
        tokio::time::sleep(Duration::from_millis(300)).await;
        call.abort();
        let cancelled_at = Instant::now();
        assert!(call.await.unwrap_err().is_cancelled());
        assert_unchanged_and_usable(&mut c, &id, &report, cancelled_at).await;
    });
}

#[test]
fn dropping_a_pipeline_stream_cancels_the_running_stage() {
    let daemon = daemon();
    runtime().block_on(async {
        let (mut c, id, report) = setup(&daemon).await;
        let req = pb::RunPipelineRequest {
            mesh_id: id.clone(),
            choices: vec![pb::StageChoice {
                stage: pb::Stage::QuaternionField as i32,
                implementation: "counter".into(),
                params: Some(pb::StageParams {
                    values: [("wait_for_cancel".to_string(), "true".to_string())].into(),
                }),
            }],
            first: pb::Stage::QuaternionField as i32,
            last: 0,
            stop_at_unimplemented: true,
        };
        let mut stream = c.run_pipeline(req).await.unwrap().into_inner();
        let first = stream.message().await.unwrap().unwrap();
        assert!(matches!(
            first.event,
            Some(pb::pipeline_event::Event::Started(_))
        ));
        drop(stream);
        assert_unchanged_and_usable(&mut c, &id, &report, Instant::now()).await;
    });
}
