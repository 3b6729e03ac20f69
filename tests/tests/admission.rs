//! Admission control: at most `--stage-workers` stages run at once over all
//! meshes, queued calls say they wait, memory is reserved before it is used
//! (so the daemon stays under `--max-memory-mb`), and `--max-stage-s` stops
//! a stage that runs too long.

use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_e2e::*;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Code;

const WORKERS: usize = 2;
const LIMIT_MB: u64 = 128;

/// RunPipeline of the cut alone; returns how often it was told to wait.
async fn cut_pipeline(url: String, mesh_id: String) -> Result<usize, tonic::Status> {
    let mut c = connect(&url, None).await;
    let req = pb::RunPipelineRequest {
        mesh_id,
        first: pb::Stage::Cut as i32,
        last: pb::Stage::Cut as i32,
        ..Default::default()
    };
    let mut stream = c.run_pipeline(req).await?.into_inner();
    let (mut waited, mut done) = (0, false);
    while let Some(e) = stream.message().await? {
        match e.event {
            Some(pb::pipeline_event::Event::Progress(p))
                if p.message.contains("waiting for a worker") =>
            {
                waited += 1
            }
            Some(pb::pipeline_event::Event::Done(_)) => done = true,
            _ => {}
        }
    }
    assert!(done, "the pipeline ended without its final event");
    Ok(waited)
}

#[test]
fn fifty_pipelines_on_twenty_meshes_run_at_most_n_stages_at_once_within_the_memory_limit() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let daemon = Daemon::start(&[
        "--stage-workers",
        &WORKERS.to_string(),
        "--max-memory-mb",
        &LIMIT_MB.to_string(),
    ]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let mut ids = Vec::new();
        for _ in 0..20 {
            ids.push(upload(&mut c, &bent).await.expect("20 meshes fit").mesh_id);
        }
        let started = Instant::now();
        let calls: Vec<_> = (0..50)
            .map(|i| tokio::spawn(cut_pipeline(daemon.url.clone(), ids[i % 20].clone())))
            .collect();
        let mut waited = 0;
        for call in calls {
            waited += tokio::time::timeout(Duration::from_secs(120), call)
                .await
                .expect("in time")
                .unwrap()
                .expect("every pipeline succeeds");
        }
        let peak = daemon.peak_busy_stages();
        let rss = daemon.peak_rss_bytes();
        eprintln!(
            "50 RunPipeline (cut) on 20 meshes: {:.2} s, peak {peak} stages at once \
             (--stage-workers {WORKERS}), {waited} waits reported, daemon peak RSS {} MiB \
             (limit {LIMIT_MB} MiB)",
            started.elapsed().as_secs_f64(),
            rss.map_or(0, |b| b >> 20)
        );
        assert!(peak <= WORKERS, "{peak} stages ran at once");
        assert_eq!(peak, WORKERS, "50 calls at once should fill every worker");
        assert!(
            waited > 0,
            "no queued call said it was waiting for a worker"
        );
        if let Some(rss) = rss {
            assert!(rss < LIMIT_MB << 20, "peak RSS {} MiB", rss >> 20);
        }

        // The limit binds: more meshes are refused before memory runs over.
        let mut more = 0;
        let refusal = loop {
            match upload(&mut c, &bent).await {
                Ok(_) => more += 1,
                Err(e) => break e,
            }
            assert!(more < 100, "the memory limit never refused a mesh");
        };
        assert_eq!(refusal.code(), Code::ResourceExhausted, "{refusal:?}");
        assert!(refusal.message().contains("--max-memory-mb"), "{refusal:?}");
        let rss = daemon.peak_rss_bytes();
        eprintln!(
            "{more} more meshes fitted, then: {}; daemon peak RSS {} MiB (limit {LIMIT_MB} MiB)",
            refusal.message(),
            rss.map_or(0, |b| b >> 20)
        );
        if let Some(rss) = rss {
            assert!(rss < LIMIT_MB << 20, "peak RSS {} MiB", rss >> 20);
        }
    });
}

#[test]
fn uploads_reserve_memory_before_they_are_buffered() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let daemon = Daemon::start(&["--max-memory-mb", "64"]);
    let header = |total_bytes: u64| pb::UploadMeshRequest {
        part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
            name: "big.mesh".into(),
            format: 0,
            total_bytes,
        })),
    };
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        // An upload that declares 40 MiB and then sends nothing holds its
        // reservation while it is open.
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        tx.send(header(40 << 20)).await.unwrap();
        let mut held = c.clone();
        let open = tokio::spawn(async move { held.upload_mesh(ReceiverStream::new(rx)).await });
        tokio::time::sleep(Duration::from_millis(300)).await;
        // A second one of 40 MiB is refused at its header, before any byte is sent.
        let started = Instant::now();
        let e = c
            .upload_mesh(tokio_stream::iter(vec![header(40 << 20)]))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
        assert!(e.message().contains("--max-memory-mb"), "{e:?}");
        assert!(started.elapsed() < Duration::from_secs(1));
        // Ending the first gives its reservation back.
        drop(tx);
        let first = open.await.unwrap().unwrap_err();
        assert_eq!(
            first.code(),
            Code::InvalidArgument,
            "an empty file: {first:?}"
        );
        upload(&mut c, &torus)
            .await
            .expect("the memory is free again");
    });
}

#[test]
fn a_stage_past_max_stage_s_is_stopped_and_the_mesh_kept() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let plugin = plugin("polycube-plugin-panicking-test")
        .display()
        .to_string();
    let daemon = Daemon::start(&["--plugin", &plugin, "--max-stage-s", "1"]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let id = upload(&mut c, &torus).await.unwrap().mesh_id;
        c.cut(stage_request(&id, "", &[])).await.unwrap();
        let started = Instant::now();
        let e = c
            .solve_quaternion_field(stage_request(
                &id,
                "counter",
                &[("wait_for_cancel", "true")],
            ))
            .await
            .unwrap_err();
        let took = started.elapsed();
        eprintln!(
            "a stage past --max-stage-s 1 stopped after {:.2} s",
            took.as_secs_f64()
        );
        assert_eq!(e.code(), Code::DeadlineExceeded, "{e:?}");
        assert!(e.message().contains("--max-stage-s"), "{e:?}");
        assert!(
            took >= Duration::from_secs(1) && took < Duration::from_secs(3),
            "{took:?}"
        );
        let info = c
            .get_mesh_info(pb::GetMeshInfoRequest {
                mesh_id: id.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(history(&info), ["cut"]);
        c.solve_quaternion_field(stage_request(&id, "counter", &[]))
            .await
            .expect("the mesh is usable");
    });
}
