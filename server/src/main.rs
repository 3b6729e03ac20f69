//! polycubed: the gRPC daemon that keeps tet meshes resident and serves each
//! pipeline stage as its own RPC (`proto/polycube/v1/polycube.proto`).

mod admission;
mod auth;
mod cancel;
mod checkpoint;
mod error;
mod exec;
mod export;
mod exposure;
mod footprint;
mod health;
mod import;
mod inspect;
mod ledger;
mod limits;
mod listen;
mod logging;
mod meshes;
mod names;
mod outbox;
mod pipeline;
mod plugin_policy;
mod plugins;
mod service;
mod shutdown;
mod status;
mod store;
mod tls;
mod trust;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use polycube_api::pb::polycube_service_server::PolycubeServiceServer;
use tokio_stream::Stream;
use tonic::transport::Server;
use tonic::transport::server::{Connected, Router, TcpIncoming};
use tracing::{error, info, warn};

use crate::admission::Workers;
use crate::exec::Daemon;
use crate::exposure::Exposure;
use crate::ledger::Ledger;
use crate::limits::Limits;
use crate::listen::Listen;
use crate::shutdown::Shutdown;

/// polycubed: keeps tet meshes resident and serves each polycube stage as a gRPC call.
#[derive(Parser, Debug)]
#[command(name = "polycubed", version)]
struct Args {
    /// Address to listen on: HOST:PORT (port 0 picks a free port, printed
    /// on stdout) or unix:PATH, a Unix socket only this user can open.
    #[arg(long, default_value = "127.0.0.1:50051")]
    listen: Listen,
    /// File whose first line is the bearer token every call must carry;
    /// required when listening beyond loopback.
    #[arg(long)]
    token_file: Option<PathBuf>,
    /// Accept a token over plain HTTP beyond loopback (a private network);
    /// without it such a listener needs TLS.
    #[arg(long)]
    insecure_token: bool,
    /// PEM certificate chain for TLS (with --tls-key).
    #[arg(long, requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// PEM private key for TLS (with --tls-cert).
    #[arg(long, requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// Directory for checkpoints: each mesh is saved after every stage and
    /// restored at start.
    #[arg(long)]
    state_dir: Option<PathBuf>,
    /// Resident meshes at most.
    #[arg(long, default_value_t = 64)]
    max_meshes: usize,
    /// Memory the daemon may take, MiB (estimated: its own footprint,
    /// resident states, uploads being read, running stages).
    #[arg(long, default_value_t = 8192)]
    max_memory_mb: u64,
    /// Largest gRPC message accepted or sent, MiB.
    #[arg(long, default_value_t = 16)]
    max_message_mb: usize,
    /// Largest mesh file accepted (upload or path), MiB.
    #[arg(long, default_value_t = 512)]
    max_upload_mb: u64,
    /// Stages that may run at once over all meshes; default: one per core.
    #[arg(long)]
    stage_workers: Option<usize>,
    /// Seconds a stage may run before it is stopped (DEADLINE_EXCEEDED); 0: no limit.
    #[arg(long, default_value_t = 3600)]
    max_stage_s: u64,
    /// Plugins to load at start (shared libraries).
    #[arg(long = "plugin")]
    plugins: Vec<PathBuf>,
    /// Directory whose libraries LoadPlugin may load by file name (with --allow-plugin-rpc).
    #[arg(long)]
    plugin_dir: Option<PathBuf>,
    /// Turn on the LoadPlugin and UnloadPlugin RPCs (needs --plugin-dir):
    /// a plugin runs code in the daemon.
    #[arg(long)]
    allow_plugin_rpc: bool,
    /// Directory LoadMesh may read files from; without it LoadMesh is refused.
    #[arg(long)]
    import_dir: Option<PathBuf>,
    /// Seconds to let running calls finish after SIGTERM before exiting.
    #[arg(long, default_value_t = 10)]
    shutdown_grace_s: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    logging::init();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("polycubed: cannot start the runtime: {e}");
            return ExitCode::from(5);
        }
    };
    match runtime.block_on(serve(args)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            error!("{e:#}");
            eprintln!("polycubed: {e:#}");
            ExitCode::from(2)
        }
    }
}

async fn serve(args: Args) -> anyhow::Result<()> {
    let token = args
        .token_file
        .as_deref()
        .map(auth::read_token)
        .transpose()?;
    let tls = args.tls_cert.is_some() && args.tls_key.is_some();
    let exposure = Exposure {
        listen: &args.listen,
        token: token.is_some(),
        tls,
        insecure_token: args.insecure_token,
    };
    if let Some(w) = exposure.check()? {
        warn!("{w}");
    }
    if let Some(w) = args
        .token_file
        .as_deref()
        .and_then(auth::token_file_warning)
    {
        warn!("{w}");
    }
    let limits = Limits {
        max_meshes: args.max_meshes,
        max_memory_bytes: args.max_memory_mb << 20,
        max_message_bytes: args.max_message_mb << 20,
        max_upload_bytes: args.max_upload_mb << 20,
    };
    let plugin_policy =
        plugin_policy::PluginPolicy::new(args.plugin_dir.as_deref(), args.allow_plugin_rpc)?;
    let import = args
        .import_dir
        .as_deref()
        .map(import::ImportDir::open)
        .transpose()?;
    let checkpoints = match args.state_dir.as_deref() {
        None => None,
        Some(d) => {
            let (cp, stale) = checkpoint::Checkpoints::open(d)?;
            for f in stale {
                warn!(file = %f.display(), "removed a temporary checkpoint file a crash left behind");
            }
            Some(cp)
        }
    };
    let baseline = footprint::resident_bytes();
    if baseline > limits.max_memory_bytes {
        warn!(
            "the daemon itself takes {} MiB, more than --max-memory-mb {}: every load will be refused",
            baseline >> 20,
            args.max_memory_mb
        );
    }
    let workers = args
        .stage_workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let max_stage = (args.max_stage_s > 0).then(|| Duration::from_secs(args.max_stage_s));
    let daemon = Arc::new(Daemon {
        store: store::MeshStore::new(
            limits,
            Ledger::new(limits, footprint::resident_bytes),
            checkpoints,
        ),
        plugins: plugins::Plugins::new(polycube_engine::builtin_registry()),
        workers: Workers::new(workers, max_stage),
        import,
        plugin_policy,
    });
    let (restored, problems) = daemon.store.restore();
    for p in problems {
        warn!("checkpoint not restored: {p}");
    }
    if args.state_dir.is_some() {
        info!(meshes = restored, "restored checkpoints");
    }
    for p in &args.plugins {
        let loaded = daemon
            .plugins
            .load(p)
            .map_err(|s| anyhow::anyhow!("{}", s.message()))?;
        info!(plugin = %p.display(), implementations = loaded.len(), "plugin loaded");
    }
    info!(
        workers = daemon.workers.size(),
        max_stage_s = args.max_stage_s,
        plugin_rpc = daemon.plugin_policy.dir().is_some(),
        import_dir = daemon.import.is_some(),
        memory_mb = daemon.store.ledger.usage().bytes >> 20,
        max_memory_mb = args.max_memory_mb,
        "admission"
    );

    let svc = PolycubeServiceServer::new(service::Service::new(daemon.clone()))
        .max_decoding_message_size(limits.max_message_bytes)
        .max_encoding_message_size(limits.max_message_bytes);
    let svc = limits::SizeLimitStatus(tonic::service::interceptor::InterceptedService::new(
        svc,
        auth::TokenCheck::new(token),
    ));
    let (reporter, health_svc) = health::health().await;
    // Both versions: grpcio-reflection and older tools still speak v1alpha.
    let reflection_v1 = reflection_builder().build_v1().context("reflection")?;
    let reflection_v1alpha = reflection_builder().build_v1alpha().context("reflection")?;

    let mut builder = Server::builder();
    let scheme = match (&args.tls_cert, &args.tls_key) {
        (Some(cert), Some(key)) => {
            builder = builder.tls_config(tls::config(cert, key)?).context("TLS")?;
            "https"
        }
        _ => "http",
    };
    let router = builder
        .add_service(health_svc)
        .add_service(reflection_v1)
        .add_service(reflection_v1alpha)
        .add_service(svc);
    let grace = Duration::from_secs(args.shutdown_grace_s);
    let shutdown = Shutdown::listen()?;
    match &args.listen {
        Listen::Tcp(addr) => {
            let incoming = TcpIncoming::bind(*addr)
                .map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e}"))?;
            let local = incoming.local_addr()?;
            announce(&format!("{scheme}://{local}"));
            run(router, incoming, &reporter, grace, shutdown).await?;
        }
        #[cfg(unix)]
        Listen::Unix(path) => {
            if tls {
                anyhow::bail!(
                    "--tls-cert is for TCP listeners: on a unix: socket the file \
                     permissions decide who connects"
                );
            }
            let (listener, _socket) = listen::bind_unix(path)?;
            announce(&format!("unix:{}", path.display()));
            let incoming = tokio_stream::wrappers::UnixListenerStream::new(listener);
            run(router, incoming, &reporter, grace, shutdown).await?;
        }
        #[cfg(not(unix))]
        Listen::Unix(_) => anyhow::bail!("unix: sockets need a Unix system"),
    }
    info!(peak = daemon.workers.peak(), "stopped; most stages at once");
    Ok(())
}

/// The one line on stdout: clients starting a private daemon read the address here.
fn announce(url: &str) {
    println!("polycubed listening on {url}");
    info!(address = %url, "serving");
}

/// Serves `router` on `incoming` until SIGTERM or Ctrl-C, then gives
/// running calls `grace` to finish.
async fn run<I, IO, IE>(
    router: Router,
    incoming: I,
    reporter: &tonic_health::server::HealthReporter,
    grace: Duration,
    mut shutdown: Shutdown,
) -> anyhow::Result<()>
where
    I: Stream<Item = Result<IO, IE>>,
    IO: tokio::io::AsyncRead + tokio::io::AsyncWrite + Connected + Unpin + Send + 'static,
    IE: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = router.serve_with_incoming_shutdown(incoming, async {
        let _ = stop_rx.await;
    });
    tokio::pin!(server);
    tokio::select! {
        r = &mut server => return r.context("server"),
        _ = shutdown.wait() => {}
    }
    info!(
        "shutting down: no new calls; running ones get {} s",
        grace.as_secs()
    );
    health::shutting_down(reporter).await;
    let _ = stop_tx.send(());
    match tokio::time::timeout(grace, server).await {
        Ok(r) => r.context("server")?,
        Err(_) => warn!(
            "calls still running after the grace period; exiting (finished stages are checkpointed)"
        ),
    }
    Ok(())
}

fn reflection_builder() -> tonic_reflection::server::Builder<'static> {
    tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(polycube_api::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
}
