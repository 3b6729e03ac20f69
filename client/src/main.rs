//! polycube: the command-line client. A thin layer over the daemon's RPCs
//! (`proto/polycube/v1/polycube.proto`, through `polycube-api`); `run` and
//! `info FILE` start a private daemon when no `--server` is given.
//! Results go to stdout; progress and logs to stderr; exit codes in [`exit`].

mod connect;
mod exit;
mod file_name;
mod inspect;
mod meshes;
mod private_daemon;
mod progress;
mod run;
mod stages;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use polycube_api::pb::{self, Stage};

use crate::connect::Target;
use crate::exit::{Failure, USAGE};

/// Polycube hex meshing: command-line client.
#[derive(Parser)]
#[command(
    name = "polycube",
    version,
    after_help = "Exit codes: 0 success, 2 usage, 3 connection, 4 invalid input, 5 internal, 6 invalid result (the verdict says why)."
)]
struct Cli {
    #[command(flatten)]
    conn: ConnArgs,
    #[command(subcommand)]
    command: Command,
}

/// How to reach the daemon.
#[derive(Args, Clone)]
struct ConnArgs {
    /// The daemon, e.g. http://127.0.0.1:50051, https://host:50051 or unix:/path/to/socket.
    #[arg(long, env = "POLYCUBE_SERVER", global = true)]
    server: Option<String>,
    /// File holding the bearer token (else the token itself from POLYCUBE_TOKEN).
    #[arg(long, env = "POLYCUBE_TOKEN_FILE", global = true)]
    token_file: Option<PathBuf>,
    /// PEM CA certificate to trust for an https:// server.
    #[arg(long, global = true)]
    tls_ca: Option<PathBuf>,
    /// Send the token over plain http:// to a host beyond loopback (a private network only).
    #[arg(long, global = true)]
    insecure_token: bool,
}

/// Which implementation and parameters a stage command uses.
/// The hex size, for `run` and `pipeline`: sugar for the quantize
/// parameters `hexes` and `edge_length`.
#[derive(Args, Clone, Default)]
struct SizeArgs {
    /// Target hex count (quantize.hexes); the pipeline then does not refine.
    #[arg(long, conflicts_with = "size")]
    hexes: Option<u64>,
    /// Target hex edge length in model units (quantize.edge_length).
    #[arg(long)]
    size: Option<f64>,
}

impl SizeArgs {
    /// `params` with the size as `quantize.*` parameters; a size given both
    /// ways, or not positive, is a usage error.
    fn into_params(self, mut params: Vec<String>) -> Result<Vec<String>, Failure> {
        let given = |key: &str| {
            params
                .iter()
                .any(|p| p.starts_with(&format!("quantize.{key}=")))
        };
        let twice = |flag: &str| {
            Failure::new(
                USAGE,
                format!(
                    "--{flag} and --param quantize.hexes/edge_length/scale both give the hex size: give one"
                ),
            )
        };
        let any_size = given("hexes") || given("edge_length") || given("scale");
        if let Some(n) = self.hexes {
            if any_size {
                return Err(twice("hexes"));
            }
            if n == 0 {
                return Err(Failure::new(USAGE, "--hexes must be at least 1"));
            }
            params.push(format!("quantize.hexes={n}"));
        }
        if let Some(h) = self.size {
            if any_size {
                return Err(twice("size"));
            }
            if !(h.is_finite() && h > 0.0) {
                return Err(Failure::new(
                    USAGE,
                    format!("--size {h}: the hex edge length must be a positive number"),
                ));
            }
            params.push(format!("quantize.edge_length={h}"));
        }
        Ok(params)
    }
}

#[derive(Args)]
struct StageArgs {
    /// The resident mesh.
    mesh_id: String,
    /// The implementation (see `plugins list`); default when omitted.
    #[arg(long = "impl")]
    implementation: Option<String>,
    /// A parameter KEY=VALUE (repeatable).
    #[arg(long = "param")]
    params: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Load a mesh into the daemon (uploaded; --server-path reads it on the daemon's machine). Prints its id.
    Load {
        /// The mesh file (.mesh, .vtk, .vtu, .msh), or a surface (.stl, .obj, .ply, .off).
        file: String,
        /// FILE is a path on the daemon's machine.
        #[arg(long)]
        server_path: bool,
        /// Print the mesh info as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the resident meshes.
    List {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Counts, topology and stages of a mesh: a FILE is inspected by a daemon (--server, else a private one) without keeping it; otherwise MODEL is a mesh id on --server.
    Info {
        /// A mesh file, or a resident mesh id.
        model: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Export an artifact (labels, domain, hex, report, input, state; input-png, domain-png, hex-png, report-html, quality-svg, quality-raw-svg) of a mesh. Prints the path written.
    Export {
        /// The resident mesh.
        mesh_id: String,
        /// labels, domain, hex, report, input, state, input-png, domain-png, hex-png, report-html, quality-svg or quality-raw-svg.
        artifact: String,
        /// medit, vtk or vtu; for hex also msh (Gmsh 4.1), msh-binary or inp (Abaqus).
        #[arg(long, default_value = "medit")]
        format: String,
        /// The file (or directory) to write; default: the daemon's file name here.
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// Delete a resident mesh.
    Delete {
        /// The resident mesh.
        mesh_id: String,
    },
    /// Stage tetrahedralize: fill a surface input with tets (a plugin, e.g. tetgen); a no-op for tet input.
    Tetrahedralize(StageArgs),
    /// Stage cut (Sec. 7.1).
    Cut(StageArgs),
    /// Stage quaternion_field (Sec. 5.1-5.3): SolveQuaternionField.
    QuaternionField(StageArgs),
    /// One iteration of successive rounding: RoundingStep.
    RoundingStep(StageArgs),
    /// Successive rounding to completion, with progress: RunRounding.
    Rounding(StageArgs),
    /// Stage hard_align (Sec. 6, 7.2-7.3).
    HardAlign(StageArgs),
    /// Stage quantize (Sec. 8).
    Quantize(StageArgs),
    /// Stage repair: RepairInjectivity.
    Repair(StageArgs),
    /// Stage extract_hex.
    ExtractHex(StageArgs),
    /// Stage improve_hex (Sec. 10): padding and smoothing; --param enabled=false passes the mesh through.
    ImproveHex(StageArgs),
    /// Run every stage on a resident mesh, with progress; prints the report.
    Pipeline {
        /// The resident mesh.
        mesh_id: String,
        /// STAGE=IMPLEMENTATION (repeatable).
        #[arg(long = "use")]
        uses: Vec<String>,
        /// STAGE.KEY=VALUE (repeatable).
        #[arg(long = "param")]
        params: Vec<String>,
        #[command(flatten)]
        size: SizeArgs,
        /// First stage to run (default cut).
        #[arg(long)]
        first: Option<String>,
        /// Last stage to run (default improve_hex).
        #[arg(long)]
        last: Option<String>,
    },
    /// Stage implementations and plugins.
    Plugins {
        #[command(subcommand)]
        command: PluginCommand,
    },
    /// The whole pipeline on a model file (a tet mesh, or an STL/OBJ/PLY/OFF surface tetrahedralized by a plugin), writing labels, domain and hex (Medit and VTK, or --format), report.json, report.html, PNG renders and quality.svg to DIR; --param improve_hex.enabled=false keeps the extracted hex mesh.
    Run {
        /// The model file.
        model: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// STAGE=IMPLEMENTATION (repeatable), e.g. rounding=extrinsic.
        #[arg(long = "use")]
        uses: Vec<String>,
        /// STAGE.KEY=VALUE (repeatable).
        #[arg(long = "param")]
        params: Vec<String>,
        /// A plugin to load first (repeatable): a library path for the private
        /// daemon; with --server, a file name in that daemon's --plugin-dir.
        #[arg(long = "plugin")]
        plugins: Vec<PathBuf>,
        /// With --server: keep the mesh resident afterwards.
        #[arg(long)]
        keep: bool,
        /// Formats of the hex mesh (repeatable): medit, vtk, vtu, msh, msh-binary, inp; default medit and vtk.
        #[arg(long = "format")]
        formats: Vec<String>,
        #[command(flatten)]
        size: SizeArgs,
    },
}

#[derive(Subcommand)]
enum PluginCommand {
    /// Every implementation of every stage.
    List {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Load a plugin from the daemon's --plugin-dir (needs a daemon started with --allow-plugin-rpc).
    Load {
        /// The library's file name in that directory, e.g. libpolycube_plugin_extrinsic.so.
        file_name: String,
    },
    /// Unload a plugin loaded from the daemon's --plugin-dir.
    Unload {
        /// The file name it was loaded under.
        file_name: String,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { USAGE } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot start the runtime: {e}");
            return ExitCode::from(exit::INTERNAL);
        }
    };
    match runtime.block_on(dispatch(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            match e.downcast_ref::<tonic::Status>() {
                Some(s) => eprintln!("error: {}", exit::describe(s)),
                None => eprintln!("error: {e:#}"),
            }
            ExitCode::from(exit::code_of(&e))
        }
    }
}

impl ConnArgs {
    /// The daemon to use, if one was given.
    fn target(&self) -> anyhow::Result<Option<Target>> {
        let Some(url) = self.server.clone() else {
            return Ok(None);
        };
        Ok(Some(Target {
            url,
            token: connect::token(self.token_file.as_deref())?,
            tls_ca: self.tls_ca.clone(),
            insecure_token: self.insecure_token,
        }))
    }

    /// A client of the daemon; a usage error without --server.
    async fn client(&self) -> anyhow::Result<connect::Client> {
        let t = self.target()?.ok_or_else(|| {
            Failure::new(
                USAGE,
                "this command needs --server URL (or POLYCUBE_SERVER)",
            )
        })?;
        connect::connect(&t).await
    }
}

fn stage_request(a: StageArgs) -> anyhow::Result<pb::StageRequest> {
    Ok(pb::StageRequest {
        mesh_id: a.mesh_id,
        implementation: a.implementation.unwrap_or_default(),
        params: Some(stages::params(&a.params)?),
    })
}

async fn dispatch(cli: Cli) -> anyhow::Result<()> {
    let stage = |kind: Stage, step: bool, a: StageArgs| (kind, step, a);
    let (kind, step, args) = match cli.command {
        Command::Info { ref model, json } if Path::new(model).is_file() => {
            return inspect::run(cli.conn.target()?, Path::new(model), json).await;
        }
        Command::Run {
            ref model,
            ref out,
            ref uses,
            ref params,
            ref plugins,
            keep,
            ref formats,
            ref size,
        } => {
            let args = run::RunArgs {
                model: model.clone(),
                out: out.clone(),
                uses: uses.clone(),
                params: size.clone().into_params(params.clone())?,
                plugins: plugins.clone(),
                keep,
                formats: formats.clone(),
            };
            return run::run(cli.conn.target()?, args).await;
        }
        Command::Tetrahedralize(a) => stage(Stage::Tetrahedralize, false, a),
        Command::Cut(a) => stage(Stage::Cut, false, a),
        Command::QuaternionField(a) => stage(Stage::QuaternionField, false, a),
        Command::RoundingStep(a) => stage(Stage::Rounding, true, a),
        Command::Rounding(a) => stage(Stage::Rounding, false, a),
        Command::HardAlign(a) => stage(Stage::HardAlign, false, a),
        Command::Quantize(a) => stage(Stage::Quantize, false, a),
        Command::Repair(a) => stage(Stage::Repair, false, a),
        Command::ExtractHex(a) => stage(Stage::ExtractHex, false, a),
        Command::ImproveHex(a) => stage(Stage::ImproveHex, false, a),
        other => return mesh_command(&cli.conn, other).await,
    };
    let mut c = cli.conn.client().await?;
    stages::run_one(&mut c, kind, step, stage_request(args)?).await
}

async fn mesh_command(conn: &ConnArgs, command: Command) -> anyhow::Result<()> {
    if let (Command::Info { model, .. }, None) = (&command, &conn.server) {
        let why =
            format!("{model}: no such file (to ask a daemon about a mesh id, give --server URL)");
        return Err(Failure::new(exit::INVALID_INPUT, why).into());
    }
    let mut c = conn.client().await?;
    match command {
        Command::Load {
            file,
            server_path,
            json,
        } => {
            let info = if server_path {
                meshes::load_server_path(&mut c, &file).await?
            } else {
                meshes::upload(&mut c, Path::new(&file)).await?
            };
            if json {
                meshes::print_info(&info, true)
            } else {
                println!("{}", info.mesh_id)
            }
        }
        Command::List { json } => {
            let list = c
                .list_meshes(pb::ListMeshesRequest {})
                .await?
                .into_inner()
                .meshes;
            if json {
                println!(
                    "{:#}",
                    serde_json::Value::Array(list.iter().map(meshes::info_json).collect())
                );
            } else {
                for m in &list {
                    println!(
                        "{}\t{}\t{} tets\t{} stages run",
                        m.mesh_id,
                        m.name,
                        m.tets,
                        m.history.len()
                    );
                }
            }
        }
        Command::Info { model, json } => {
            let info = c
                .get_mesh_info(pb::GetMeshInfoRequest { mesh_id: model })
                .await?
                .into_inner();
            meshes::print_info(&info, json);
        }
        Command::Export {
            mesh_id,
            artifact,
            format,
            out,
        } => {
            let (name, bytes) = meshes::fetch(
                &mut c,
                &mesh_id,
                meshes::artifact(&artifact)?,
                meshes::format(&format)?,
            )
            .await?;
            println!("{}", meshes::save(out.as_deref(), &name, &bytes)?.display());
        }
        Command::Delete { mesh_id } => {
            c.delete_mesh(pb::DeleteMeshRequest { mesh_id }).await?;
        }
        Command::Pipeline {
            mesh_id,
            uses,
            params,
            size,
            first,
            last,
        } => {
            let params = size.into_params(params)?;
            let stage_value = |s: Option<String>| -> anyhow::Result<i32> {
                s.map(|s| stages::stage(&s).map(|k| k as i32))
                    .transpose()
                    .map(|v| v.unwrap_or(0))
            };
            let req = pb::RunPipelineRequest {
                mesh_id,
                choices: stages::choices(&uses, &params)?,
                first: stage_value(first)?,
                last: stage_value(last)?,
                stop_at_unimplemented: false,
            };
            let outcome = stages::run_pipeline(&mut c, req).await?;
            let report: serde_json::Value =
                serde_json::from_str(&outcome.done.report_json).unwrap_or_default();
            println!("{report:#}");
            stages::print_verdict(&outcome.done)?;
        }
        Command::Plugins { command } => plugins(&mut c, command).await?,
        _ => unreachable!("handled in dispatch"),
    }
    Ok(())
}

async fn plugins(c: &mut connect::Client, command: PluginCommand) -> anyhow::Result<()> {
    let row = |i: &pb::Implementation| {
        let stage = Stage::name_of(i.stage);
        let origin = if i.builtin {
            "built-in".to_string()
        } else {
            i.path.clone()
        };
        format!(
            "{stage}\t{}\t{}\t{origin}{}",
            i.name,
            i.version,
            if i.is_default { "\t(default)" } else { "" }
        )
    };
    match command {
        PluginCommand::List { json } => {
            let r = c
                .list_implementations(pb::ListImplementationsRequest { stage: 0 })
                .await?
                .into_inner();
            if json {
                let items: Vec<serde_json::Value> = r
                    .implementations
                    .iter()
                    .map(|i| {
                        serde_json::json!({
                            "stage": Stage::name_of(i.stage),
                            "name": i.name, "version": i.version, "builtin": i.builtin, "path": i.path, "default": i.is_default,
                        })
                    })
                    .collect();
                let missing: Vec<&str> =
                    r.unimplemented.iter().map(|s| Stage::name_of(*s)).collect();
                println!(
                    "{:#}",
                    serde_json::json!({ "implementations": items, "unimplemented": missing })
                );
            } else {
                for i in &r.implementations {
                    println!("{}", row(i));
                }
                for s in &r.unimplemented {
                    println!("{}\t(no implementation)", Stage::name_of(*s));
                }
            }
        }
        PluginCommand::Load { file_name } => {
            let r = c
                .load_plugin(pb::LoadPluginRequest { file_name })
                .await?
                .into_inner();
            for i in &r.implementations {
                println!("{}", row(i));
            }
        }
        PluginCommand::Unload { file_name } => {
            let r = c
                .unload_plugin(pb::UnloadPluginRequest { file_name })
                .await?
                .into_inner();
            for i in &r.removed {
                println!("{}", row(i));
            }
        }
    }
    Ok(())
}
