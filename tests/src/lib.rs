//! End-to-end tests: the real daemon and the real client on real models.
//!
//! This library is the harness: it builds `polycubed`, `polycube` and the
//! test plugins with the cargo running the tests (in the same target
//! directory and profile, once per test process; the outer `cargo test` has
//! released its build lock by the time tests run), starts daemons on free
//! loopback ports, and talks to them over gRPC or through the CLI.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_api::pb::polycube_service_client::PolycubeServiceClient;
use tonic::metadata::MetadataValue;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;
use tonic::{Request, Status};

/// Where the built programs are.
pub struct Binaries {
    /// The daemon.
    pub polycubed: PathBuf,
    /// The client.
    pub polycube: PathBuf,
    /// The directory holding them and the plugin libraries.
    pub dir: PathBuf,
}

/// Builds the daemon, the client and the plugins once; panics with cargo's
/// output if the build fails.
pub fn binaries() -> &'static Binaries {
    static BINS: OnceLock<Binaries> = OnceLock::new();
    BINS.get_or_init(|| {
        let exe = std::env::current_exe().expect("the test knows its executable");
        // target/<profile>/deps/<this test>
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("tests run from target/<profile>/deps");
        let target_dir = profile_dir.parent().expect("target/<profile> has a parent");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") | None => "dev",
            Some(other) => other,
        };
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
            .args(["build", "--profile", profile])
            .args(polycube_testkit::WORKSPACE_BUILD)
            .arg("--target-dir")
            .arg(target_dir);
        let out = cmd.output().expect("cargo can be started");
        assert!(
            out.status.success(),
            "building the binaries failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let bin = |n: &str| profile_dir.join(format!("{n}{}", std::env::consts::EXE_SUFFIX));
        Binaries {
            polycubed: bin("polycubed"),
            polycube: bin("polycube"),
            dir: profile_dir.to_path_buf(),
        }
    })
}

/// The shared library of plugin package `package`.
pub fn plugin(package: &str) -> PathBuf {
    let path = binaries().dir.join(plugin_file_name(package));
    assert!(path.exists(), "{} was not built", path.display());
    path
}

/// A test model from `shared/models` (or the repository's `models/`), or
/// `None` with a note when neither has it.
pub fn model(name: &str) -> Option<PathBuf> {
    let shared = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/models")).join(name);
    let local = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../models")).join(name);
    let found = [shared, local].into_iter().find(|p| p.exists());
    if found.is_none() {
        eprintln!("skipping: model {name} is in neither shared/models nor models/");
    }
    found
}

/// A directory removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A fresh, empty directory.
    pub fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "polycube-e2e-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }

    /// A path inside.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A running `polycubed`, killed when dropped.
pub struct Daemon {
    child: Child,
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    /// Where its log goes.
    pub log: PathBuf,
    _logs: TempDir,
}

impl Daemon {
    /// Starts the daemon on a free loopback port with extra `args`.
    pub fn start(args: &[&str]) -> Daemon {
        Daemon::try_start(args).unwrap_or_else(|e| panic!("the daemon did not start: {e}"))
    }

    /// Starts the daemon, or returns its exit status and log when it does not come up.
    pub fn try_start(args: &[&str]) -> Result<Daemon, String> {
        Daemon::try_start_on("127.0.0.1:0", args)
    }

    /// [`Daemon::try_start`] on a chosen address.
    pub fn try_start_on(listen: &str, args: &[&str]) -> Result<Daemon, String> {
        let logs = TempDir::new("log");
        let log = logs.join("polycubed.log");
        let log_file = std::fs::File::create(&log).expect("log file");
        let mut child = Command::new(&binaries().polycubed)
            .args(["--listen", listen])
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log_file)
            .spawn()
            .expect("polycubed starts");
        let mut line = String::new();
        let _ = BufReader::new(child.stdout.take().expect("stdout")).read_line(&mut line);
        match line.trim().rsplit(' ').next() {
            Some(url) if url.starts_with("http") || url.starts_with("unix:") => Ok(Daemon {
                child,
                url: url.to_string(),
                log,
                _logs: logs,
            }),
            _ => {
                let status = child.wait().expect("wait");
                Err(format!(
                    "{status}: {}",
                    std::fs::read_to_string(&log).unwrap_or_default()
                ))
            }
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` ("KILL", "TERM") and waits up to `within` for the exit.
    pub fn signal(&mut self, signal: &str, within: Duration) -> Option<ExitStatus> {
        let _ = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(self.pid().to_string())
            .status();
        let start = Instant::now();
        while start.elapsed() < within {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// The log so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The most stages the daemon has logged running at once
    /// (`stage started busy=N`), 0 before any.
    pub fn peak_busy_stages(&self) -> usize {
        self.log_text()
            .lines()
            .filter(|l| l.contains("stage started"))
            .filter_map(|l| {
                let rest = &l[l.find("busy=")? + 5..];
                rest.split(|c: char| !c.is_ascii_digit())
                    .next()?
                    .parse()
                    .ok()
            })
            .max()
            .unwrap_or(0)
    }

    /// The daemon's peak resident memory so far (Linux `VmHWM`), bytes.
    pub fn peak_rss_bytes(&self) -> Option<u64> {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.pid())).ok()?;
        let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
        let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib << 10)
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Adds the bearer token to calls.
#[derive(Clone)]
pub struct Token(Option<String>);

impl tonic::service::Interceptor for Token {
    fn call(&mut self, mut r: Request<()>) -> Result<Request<()>, Status> {
        if let Some(t) = &self.0 {
            let v: MetadataValue<_> = format!("Bearer {t}")
                .parse()
                .map_err(|_| Status::internal("bad token"))?;
            r.metadata_mut().insert("authorization", v);
        }
        Ok(r)
    }
}

/// The gRPC client the tests use.
pub type Client = PolycubeServiceClient<InterceptedService<Channel, Token>>;

/// Connects to `url` (`http://...` or `unix:PATH`), sending `token` when given.
pub async fn connect(url: &str, token: Option<&str>) -> Client {
    try_connect(url, token)
        .await
        .unwrap_or_else(|e| panic!("cannot connect to {url}: {e}"))
}

/// [`connect`], or why it failed.
pub async fn try_connect(url: &str, token: Option<&str>) -> Result<Client, String> {
    let channel = channel(url).await?;
    Ok(
        PolycubeServiceClient::with_interceptor(channel, Token(token.map(String::from)))
            .max_decoding_message_size(64 << 20),
    )
}

/// A channel to `url` (`http://...` or `unix:PATH`).
pub async fn channel(url: &str) -> Result<Channel, String> {
    match url.strip_prefix("unix:") {
        None => Channel::from_shared(url.to_string())
            .map_err(|e| e.to_string())?
            .connect()
            .await
            .map_err(|e| format!("{e}: {:?}", std::error::Error::source(&e))),
        Some(path) => {
            let path = PathBuf::from(path);
            let connector = tower::service_fn(move |_: tonic::codegen::http::Uri| {
                let path = path.clone();
                async move {
                    let s = tokio::net::UnixStream::connect(path).await?;
                    Ok::<_, std::io::Error>(hyper_util::rt::TokioIo::new(s))
                }
            });
            tonic::transport::Endpoint::from_static("http://localhost")
                .connect_with_connector(connector)
                .await
                .map_err(|e| format!("{e}: {:?}", std::error::Error::source(&e)))
        }
    }
}

/// A plugin directory holding copies of the libraries of `packages`,
/// for daemons started with `--plugin-dir` and `--allow-plugin-rpc`.
pub fn plugin_dir(packages: &[&str]) -> TempDir {
    let dir = TempDir::new("plugins");
    for p in packages {
        let lib = plugin(p);
        std::fs::copy(&lib, dir.join(&plugin_file_name(p))).expect("the plugin copies");
    }
    dir
}

/// The file name of the shared library of plugin package `package`.
pub fn plugin_file_name(package: &str) -> String {
    format!(
        "{}{}{}",
        std::env::consts::DLL_PREFIX,
        package.replace('-', "_"),
        std::env::consts::DLL_SUFFIX
    )
}

/// Uploads a file in chunks of `chunk` bytes.
pub async fn upload_chunks(
    c: &mut Client,
    path: &Path,
    chunk: usize,
) -> Result<pb::MeshInfo, Status> {
    c.upload_mesh(tokio_stream::iter(upload_messages(path, chunk)))
        .await
        .map(|r| r.into_inner())
}

/// The messages of an upload (UploadMesh, Inspect) of the file at `path`:
/// its header, then chunks of `chunk` bytes.
pub fn upload_messages(path: &Path, chunk: usize) -> Vec<pb::UploadMeshRequest> {
    let bytes = std::fs::read(path).expect("model readable");
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let mut msgs = vec![pb::UploadMeshRequest {
        part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
            name,
            format: 0,
            total_bytes: 0,
        })),
    }];
    msgs.extend(bytes.chunks(chunk).map(|c| pb::UploadMeshRequest {
        part: Some(pb::upload_mesh_request::Part::Chunk(c.to_vec())),
    }));
    msgs
}

/// Uploads a file in 64 KiB chunks.
pub async fn upload(c: &mut Client, path: &Path) -> Result<pb::MeshInfo, Status> {
    upload_chunks(c, path, 64 << 10).await
}

/// A stage request.
pub fn stage_request(
    mesh_id: &str,
    implementation: &str,
    params: &[(&str, &str)],
) -> pb::StageRequest {
    pb::StageRequest {
        mesh_id: mesh_id.into(),
        implementation: implementation.into(),
        params: Some(pb::StageParams {
            values: params
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        }),
    }
}

/// The stage names in a mesh's history.
pub fn history(info: &pb::MeshInfo) -> Vec<String> {
    info.history
        .iter()
        .map(|h| pb::Stage::name_of(h.stage).to_string())
        .collect()
}

/// Runs the client with `args` and extra environment.
pub fn cli(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(&binaries().polycube);
    cmd.args(args)
        .stdin(Stdio::null())
        .env_remove("POLYCUBE_SERVER")
        .env_remove("POLYCUBE_TOKEN");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("polycube runs")
}

/// A multi-threaded runtime for one test.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(4)
        .enable_all()
        .build()
        .expect("runtime")
}
