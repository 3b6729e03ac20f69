//! The file name a daemon suggests for an export is the daemon's word: the
//! client keeps only its last component and refuses `..`, so a hostile or
//! broken daemon writes nothing outside the directory the user chose. The
//! real daemon never sends such names, so a tiny fake one does here.

use std::pin::Pin;

use polycube_api::pb;
use polycube_api::pb::polycube_service_server::{PolycubeService, PolycubeServiceServer};
use polycube_e2e::*;
use tokio_stream::Stream;
use tonic::transport::Server;
use tonic::transport::server::TcpIncoming;
use tonic::{Request, Response, Status, Streaming};

/// A daemon whose only working call is ExportArtifact, naming its file `name`.
struct Fake {
    name: String,
}

type Events<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send>>;

fn nope<T>() -> Result<T, Status> {
    Err(Status::unimplemented("the fake daemon only exports"))
}

#[tonic::async_trait]
impl PolycubeService for Fake {
    type ExportArtifactStream = Events<pb::ExportChunk>;
    type RunRoundingStream = Events<pb::StageEvent>;
    type RunPipelineStream = Events<pb::PipelineEvent>;

    async fn export_artifact(
        &self,
        _: Request<pb::ExportArtifactRequest>,
    ) -> Result<Response<Self::ExportArtifactStream>, Status> {
        let chunks = vec![
            Ok(pb::ExportChunk {
                file_name: self.name.clone(),
                data: b"planted ".to_vec(),
            }),
            Ok(pb::ExportChunk {
                file_name: String::new(),
                data: b"bytes\n".to_vec(),
            }),
        ];
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }

    async fn upload_mesh(
        &self,
        _: Request<Streaming<pb::UploadMeshRequest>>,
    ) -> Result<Response<pb::MeshInfo>, Status> {
        nope()
    }
    async fn inspect(
        &self,
        _: Request<Streaming<pb::UploadMeshRequest>>,
    ) -> Result<Response<pb::InspectResponse>, Status> {
        nope()
    }
    async fn load_mesh(
        &self,
        _: Request<pb::LoadMeshRequest>,
    ) -> Result<Response<pb::MeshInfo>, Status> {
        nope()
    }
    async fn get_mesh_info(
        &self,
        _: Request<pb::GetMeshInfoRequest>,
    ) -> Result<Response<pb::MeshInfo>, Status> {
        nope()
    }
    async fn list_meshes(
        &self,
        _: Request<pb::ListMeshesRequest>,
    ) -> Result<Response<pb::ListMeshesResponse>, Status> {
        nope()
    }
    async fn delete_mesh(
        &self,
        _: Request<pb::DeleteMeshRequest>,
    ) -> Result<Response<pb::DeleteMeshResponse>, Status> {
        nope()
    }
    async fn tetrahedralize(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn cut(&self, _: Request<pb::StageRequest>) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn solve_quaternion_field(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn rounding_step(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn run_rounding(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<Self::RunRoundingStream>, Status> {
        nope()
    }
    async fn hard_align(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn quantize(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn repair_injectivity(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn extract_hex(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn improve_hex(
        &self,
        _: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        nope()
    }
    async fn run_pipeline(
        &self,
        _: Request<pb::RunPipelineRequest>,
    ) -> Result<Response<Self::RunPipelineStream>, Status> {
        nope()
    }
    async fn list_implementations(
        &self,
        _: Request<pb::ListImplementationsRequest>,
    ) -> Result<Response<pb::ListImplementationsResponse>, Status> {
        nope()
    }
    async fn load_plugin(
        &self,
        _: Request<pb::LoadPluginRequest>,
    ) -> Result<Response<pb::LoadPluginResponse>, Status> {
        nope()
    }
    async fn unload_plugin(
        &self,
        _: Request<pb::UnloadPluginRequest>,
    ) -> Result<Response<pb::UnloadPluginResponse>, Status> {
        nope()
    }
}

/// Runs `polycube export m hex -o OUT` against a fake daemon that names the
/// file `name`; returns the client's exit code and stderr.
fn export_named(name: &str, out: &TempDir) -> (Option<i32>, String) {
    let rt = runtime();
    let incoming = rt.block_on(async { TcpIncoming::bind("127.0.0.1:0".parse().unwrap()) });
    let incoming = incoming.expect("a free port");
    let url = format!("http://{}", incoming.local_addr().unwrap());
    let fake = Fake { name: name.into() };
    rt.spawn(
        Server::builder()
            .add_service(PolycubeServiceServer::new(fake))
            .serve_with_incoming(incoming),
    );
    let o = cli(
        &[
            "--server",
            &url,
            "export",
            "m",
            "hex",
            "-o",
            &out.0.display().to_string(),
        ],
        &[],
    );
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn files_in(dir: &TempDir) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn a_name_with_dot_dot_is_refused_and_nothing_is_written() {
    let root = TempDir::new("export-root");
    let out = TempDir(root.join("out"));
    std::fs::create_dir_all(&out.0).unwrap();
    for name in ["../x", "../../etc/cron.d/x", "a/../../x", ".."] {
        let (code, stderr) = export_named(name, &out);
        assert_eq!(code, Some(5), "{name}: {stderr}");
        assert!(stderr.contains("nothing was written"), "{name}: {stderr}");
    }
    assert!(files_in(&out).is_empty(), "{:?}", files_in(&out));
    assert_eq!(
        files_in(&root),
        ["out"],
        "something was written beside the output dir"
    );
}

#[test]
fn an_absolute_or_nested_name_lands_in_the_output_directory() {
    let elsewhere = TempDir::new("export-elsewhere");
    let target = elsewhere.join("abs.mesh");
    let out = TempDir::new("export-out");
    let (code, stderr) = export_named(&target.display().to_string(), &out);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!target.exists(), "the daemon chose where to write");
    assert_eq!(
        std::fs::read_to_string(out.join("abs.mesh")).unwrap(),
        "planted bytes\n"
    );
    let (code, stderr) = export_named("sub/dir/nested.vtk", &out);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(files_in(&out), ["abs.mesh", "nested.vtk"]);
}
