//! LoadMesh reads the daemon's files only inside `--import-dir`, only
//! regular files, through the size limit, and never quotes a file back:
//! `/dev/zero`, a FIFO, links out of the directory and paths outside are
//! refused at once with a status naming the problem.

use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_e2e::*;
use tonic::Code;

/// LoadMesh of `path`, and how long the answer took.
async fn load(c: &mut Client, path: &str) -> (Result<pb::MeshInfo, tonic::Status>, Duration) {
    let started = Instant::now();
    let r = c
        .load_mesh(pb::LoadMeshRequest {
            path: path.into(),
            ..Default::default()
        })
        .await
        .map(|r| r.into_inner());
    (r, started.elapsed())
}

#[test]
fn without_an_import_dir_load_mesh_is_refused_naming_the_flag() {
    let daemon = Daemon::start(&[]);
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let (r, took) = load(&mut c, "/dev/zero").await;
        let e = r.unwrap_err();
        assert_eq!(e.code(), Code::PermissionDenied, "{e:?}");
        assert!(e.message().contains("--import-dir"), "{e:?}");
        assert!(took < Duration::from_secs(1), "{took:?}");
        eprintln!(
            "LoadMesh /dev/zero without --import-dir refused in {:.1} ms",
            took.as_secs_f64() * 1e3
        );
    });
    let o = cli(
        &[
            "--server",
            &daemon.url,
            "load",
            "--server-path",
            "/etc/passwd",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--import-dir"));
}

#[cfg(unix)]
#[test]
fn inside_the_import_dir_only_regular_files_load_and_nothing_is_quoted() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let import = TempDir::new("import");
    std::fs::copy(&bent, import.join("bent_tube.mesh")).unwrap();
    let fifo = import.join("fifo.mesh");
    let c_path = std::ffi::CString::new(fifo.display().to_string()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0, "mkfifo");
    std::os::unix::fs::symlink("/dev/zero", import.join("zero.mesh")).unwrap();
    std::os::unix::fs::symlink("/etc", import.join("etc")).unwrap();
    // Not a mesh, and its first line is something the caller must not learn.
    std::fs::write(import.join("secret.mesh"), "TOP-SECRET-3141 more\n").unwrap();
    std::fs::write(
        import.join("secret2.mesh"),
        "MeshVersionFormatted 1\nDimension 3\nVertices\n2\n0 0 0 1\nTOP-SECRET 0 0 1\n",
    )
    .unwrap();
    let daemon = Daemon::start(&["--import-dir", &import.0.display().to_string()]);
    let dir = import.0.display().to_string();
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        let cases = [
            ("/dev/zero", Code::PermissionDenied, "outside"),
            ("fifo.mesh", Code::InvalidArgument, "not a regular file"),
            ("zero.mesh", Code::PermissionDenied, "outside"),
            ("etc/passwd", Code::PermissionDenied, "outside"),
            ("../x.mesh", Code::PermissionDenied, "outside"),
            ("/etc/passwd", Code::PermissionDenied, "outside"),
            (".", Code::PermissionDenied, "outside"),
            ("missing.mesh", Code::NotFound, "missing.mesh"),
        ];
        for (path, code, phrase) in cases {
            let (r, took) = load(&mut c, path).await;
            let e = r.expect_err(path);
            assert_eq!(e.code(), code, "{path}: {e:?}");
            assert!(e.message().contains(phrase), "{path}: {e:?}");
            assert!(
                took < Duration::from_secs(1),
                "{path}: refused after {took:?}"
            );
            eprintln!(
                "LoadMesh {path}: {:?} in {:.1} ms",
                e.code(),
                took.as_secs_f64() * 1e3
            );
        }
        for (name, line) in [("secret.mesh", ":1:"), ("secret2.mesh", ":6:")] {
            let (r, _) = load(&mut c, name).await;
            let e = r.unwrap_err();
            assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
            assert!(e.message().contains(&format!("{name}{line}")), "{e:?}");
            assert!(
                !e.message().contains("TOP-SECRET"),
                "the file leaked: {e:?}"
            );
        }
        // An upload of the same bytes may be quoted: the caller sent them.
        let up = pb::UploadMeshRequest {
            part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
                name: "secret.mesh".into(),
                ..Default::default()
            })),
        };
        let chunk = pb::UploadMeshRequest {
            part: Some(pb::upload_mesh_request::Part::Chunk(
                b"TOP-SECRET-3141 more\n".to_vec(),
            )),
        };
        let e = c
            .upload_mesh(tokio_stream::iter(vec![up, chunk]))
            .await
            .unwrap_err();
        assert!(e.message().contains("TOP-SECRET"), "{e:?}");
        // The real mesh loads, relative or absolute, named by its file name.
        let (r, _) = load(&mut c, "bent_tube.mesh").await;
        assert_eq!(r.unwrap().name, "bent_tube.mesh");
        let (r, _) = load(&mut c, &format!("{dir}/bent_tube.mesh")).await;
        assert!(r.is_ok());
        let n = c
            .list_meshes(pb::ListMeshesRequest {})
            .await
            .unwrap()
            .into_inner()
            .meshes
            .len();
        assert_eq!(n, 2, "only the two good loads are resident");
    });
}

#[test]
fn mesh_names_are_short_and_printable() {
    let torus = model("torus.mesh").expect("torus is in the repository");
    let daemon = Daemon::start(&[]);
    let bytes = std::fs::read(&torus).unwrap();
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        for name in [
            "x".repeat(257),
            "tor\nus.mesh".to_string(),
            "\u{1b}[2J.mesh".into(),
        ] {
            let msgs = vec![
                pb::UploadMeshRequest {
                    part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
                        name: name.clone(),
                        ..Default::default()
                    })),
                },
                pb::UploadMeshRequest {
                    part: Some(pb::upload_mesh_request::Part::Chunk(bytes.clone())),
                },
            ];
            let e = c.upload_mesh(tokio_stream::iter(msgs)).await.unwrap_err();
            assert_eq!(e.code(), Code::InvalidArgument, "{name:?}: {e:?}");
            assert!(e.message().contains("mesh name"), "{e:?}");
        }
        let n = c.list_meshes(pb::ListMeshesRequest {}).await.unwrap();
        assert!(n.into_inner().meshes.is_empty());
    });
}
