//! `polycube run MODEL --out DIR`: the whole pipeline in one command. Without
//! `--server` it starts a private daemon (with the plugins loaded) that only
//! this user can reach, and stops it afterwards; with `--server` it loads
//! the plugins by LoadPlugin. It uploads the model, runs every stage that
//! has an implementation, and writes to DIR `labels`, `domain` and `hex` in
//! Medit (`.mesh`) and VTK (`.vtk`) as far as their stages ran,
//! `report.json`, the daemon's pictures and page, and `quality.svg`, the
//! histograms of scaled Jacobian, shape and stretch of the final hex mesh
//! (the paper's Fig. 13; the report's `hex` section), with `quality_raw.svg`
//! for the mesh as extracted (`extraction`; both made by the daemon). Paths written go to stdout; progress to
//! stderr.

use std::path::{Path, PathBuf};

use anyhow::Context;
use polycube_api::pb::{self, Artifact, MeshFormat};
use tonic::Code;

use crate::connect::{self, Target};
use crate::exit::{Failure, USAGE};
use crate::meshes;
use crate::private_daemon::PrivateDaemon;
use crate::stages;

/// Arguments of `run`.
pub struct RunArgs {
    /// The model file.
    pub model: PathBuf,
    /// The output directory.
    pub out: PathBuf,
    /// `STAGE=IMPL` choices.
    pub uses: Vec<String>,
    /// `STAGE.KEY=VALUE` parameters.
    pub params: Vec<String>,
    /// Plugin files to load first.
    pub plugins: Vec<PathBuf>,
    /// Keep the mesh resident on a shared daemon afterwards.
    pub keep: bool,
    /// Formats of the hex mesh; empty for Medit and VTK.
    pub formats: Vec<String>,
}

/// The tetrahedralize plugin `run` loads for a surface when none is given.
pub const TETGEN_PLUGIN: &str = "polycube_plugin_tetgen";

/// The tetrahedralize plugin next to this executable, if built there.
fn plugin_next_to_binaries() -> Option<PathBuf> {
    let dir = std::env::current_exe().ok()?.parent()?.to_path_buf();
    let file = format!(
        "{}{TETGEN_PLUGIN}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let path = dir.join(file);
    path.is_file().then_some(path)
}

/// The extensions of the surface formats the daemon reads.
const SURFACE_EXTENSIONS: [&str; 4] = ["stl", "obj", "ply", "off"];

/// Whether `model` is a surface to tetrahedralize, by its extension (STL,
/// OBJ, PLY, OFF, any case), decided before any daemon starts so a private
/// daemon can be given the tetrahedralize plugin at start. The daemon reads
/// the file by its content; a surface under another name gets an error
/// naming the plugin to give.
fn looks_like_surface(model: &Path) -> bool {
    model
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| SURFACE_EXTENSIONS.iter().any(|s| e.eq_ignore_ascii_case(s)))
}

/// The plugins a private daemon is started with: the user's, and for a
/// surface the tetrahedralize plugin next to the binaries unless the user
/// gave a library of that name (which may be another build of it).
fn private_plugins(args: &RunArgs) -> Result<Vec<PathBuf>, Failure> {
    let mut plugins = args
        .plugins
        .iter()
        .map(|p| {
            std::fs::canonicalize(p)
                .map_err(|e| Failure::new(USAGE, format!("--plugin {}: {e}", p.display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(tetgen) = plugin_next_to_binaries()
        && !plugins.iter().any(|p| p.file_name() == tetgen.file_name())
        && looks_like_surface(&args.model)
    {
        eprintln!("loading the tetrahedralize plugin {}", tetgen.display());
        plugins.push(tetgen);
    }
    Ok(plugins)
}

/// For a surface: makes sure a tetrahedralize implementation is chosen
/// (the one the user named, else the first plugin one the daemon has) and
/// that it is told the hex size asked of quantize, so the tets fit the
/// hexes. `private`: the daemon is this command's own.
async fn choose_tetrahedralizer(
    client: &mut connect::Client,
    choices: &mut Vec<pb::StageChoice>,
    private: bool,
) -> anyhow::Result<()> {
    let stage = pb::Stage::Tetrahedralize as i32;
    let quantize = choices
        .iter()
        .find(|c| c.stage == pb::Stage::Quantize as i32)
        .and_then(|c| c.params.clone())
        .unwrap_or_default();
    if !choices.iter().any(|c| c.stage == stage) {
        choices.push(pb::StageChoice {
            stage,
            implementation: String::new(),
            params: Some(Default::default()),
        });
    }
    let choice = choices
        .iter_mut()
        .find(|c| c.stage == stage)
        .expect("just added");
    let params = choice.params.get_or_insert_with(Default::default);
    let sized = ["edge_length", "hex_edge_length", "hexes"]
        .iter()
        .any(|k| params.values.contains_key(*k));
    if !sized {
        if let Some(e) = quantize.values.get("edge_length") {
            params.values.insert("hex_edge_length".into(), e.clone());
        } else if let Some(h) = quantize.values.get("hexes") {
            params.values.insert("hexes".into(), h.clone());
        }
    }
    if !choice.implementation.is_empty() {
        return Ok(());
    }
    // The built-in one only passes tet meshes through.
    let found: Vec<pb::Implementation> = client
        .list_implementations(pb::ListImplementationsRequest { stage })
        .await?
        .into_inner()
        .implementations
        .into_iter()
        .filter(|i| !i.builtin)
        .collect();
    let Some(first) = found.into_iter().next() else {
        let library = format!(
            "{}{TETGEN_PLUGIN}{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        );
        let how = if private {
            format!(
                "build one with `cargo build --release -p polycube-plugin-tetgen` and give \
                 --plugin target/release/{library} (or keep it next to polycube)"
            )
        } else {
            format!(
                "start that daemon with --plugin PATH (e.g. {library}), or give --plugin \
                 {library} to load it from its --plugin-dir"
            )
        };
        return Err(Failure::new(
            crate::exit::INVALID_INPUT,
            format!("the model is a surface, and no tetrahedralize plugin is loaded: {how}"),
        )
        .into());
    };
    choice.implementation = first.name;
    Ok(())
}

/// Runs the pipeline on `args.model` against `target` (a private daemon when `None`).
pub async fn run(target: Option<Target>, args: RunArgs) -> anyhow::Result<()> {
    if !args.model.is_file() {
        return Err(Failure::new(
            crate::exit::INVALID_INPUT,
            format!("{}: no such file", args.model.display()),
        )
        .into());
    }
    let mut choices = stages::choices(&args.uses, &args.params)?;
    let hex_formats = if args.formats.is_empty() {
        vec![MeshFormat::Medit, MeshFormat::Vtk]
    } else {
        args.formats
            .iter()
            .map(|f| meshes::format(f))
            .collect::<anyhow::Result<Vec<_>>>()?
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (private, target) = match target {
        Some(t) => (None, t),
        None => {
            let plugins = private_plugins(&args)?;
            let d = PrivateDaemon::start(&plugins)?;
            let t = d.target.clone();
            (Some((d, plugins)), t)
        }
    };
    let mut client = connect::connect(&target).await?;
    if let Some((_, plugins)) = &private {
        report_plugins(&mut client, plugins).await?;
    } else {
        load_plugins(&mut client, &args.plugins).await?;
    }
    let info = meshes::upload(&mut client, &args.model).await?;
    if info.surface_triangles > 0 {
        eprintln!(
            "loaded {} as {}: a surface of {} triangles",
            args.model.display(),
            info.mesh_id,
            info.surface_triangles
        );
        if let Err(e) = choose_tetrahedralizer(&mut client, &mut choices, private.is_some()).await {
            if private.is_none() && !args.keep {
                let _ = client
                    .delete_mesh(pb::DeleteMeshRequest {
                        mesh_id: info.mesh_id.clone(),
                    })
                    .await;
            }
            return Err(e);
        }
    } else {
        eprintln!(
            "loaded {} as {}: {} tets after split",
            args.model.display(),
            info.mesh_id,
            info.tets
        );
    }
    // A surface starts at tetrahedralize (the daemon does so too), which
    // the progress bars count.
    let first = if info.surface_triangles > 0 {
        pb::Stage::Tetrahedralize as i32
    } else {
        0
    };
    let req = pb::RunPipelineRequest {
        mesh_id: info.mesh_id.clone(),
        choices,
        first,
        last: 0,
        stop_at_unimplemented: true,
    };
    let outcome = stages::run_pipeline(&mut client, req).await;
    let written = match &outcome {
        Ok(o) => write_outputs(&mut client, &info.mesh_id, &args.out, &o.done, &hex_formats).await,
        Err(_) => Ok(()),
    };
    if private.is_none() && !args.keep {
        let _ = client
            .delete_mesh(pb::DeleteMeshRequest {
                mesh_id: info.mesh_id.clone(),
            })
            .await;
    }
    drop(private);
    let outcome = outcome?;
    written?;
    if !outcome.done.not_implemented.is_empty() {
        let names: Vec<&str> = outcome
            .done
            .not_implemented
            .iter()
            .map(|s| pb::Stage::name_of(*s))
            .collect();
        eprintln!("not run (no implementation yet): {}", names.join(", "));
    }
    stages::print_verdict(&outcome.done)
}

/// Names the implementations the private daemon loaded from `plugins`.
async fn report_plugins(client: &mut connect::Client, plugins: &[PathBuf]) -> anyhow::Result<()> {
    if plugins.is_empty() {
        return Ok(());
    }
    let all = client
        .list_implementations(pb::ListImplementationsRequest { stage: 0 })
        .await?
        .into_inner()
        .implementations;
    for i in all.iter().filter(|i| !i.builtin) {
        print_plugin(Path::new(&i.path), i);
    }
    Ok(())
}

/// Loads each plugin on a shared daemon by LoadPlugin, which takes the file
/// name of a library in that daemon's --plugin-dir.
async fn load_plugins(client: &mut connect::Client, plugins: &[PathBuf]) -> anyhow::Result<()> {
    for p in plugins {
        let name = p.to_string_lossy().into_owned();
        if p.components().count() != 1 {
            return Err(Failure::new(
                USAGE,
                format!(
                    "--plugin {name}: with --server, name a library in the daemon's --plugin-dir \
                     by its file name (the daemon loads no paths from clients)"
                ),
            )
            .into());
        }
        let loaded = match client
            .load_plugin(pb::LoadPluginRequest {
                file_name: name.clone(),
            })
            .await
        {
            Ok(r) => r.into_inner().implementations,
            // A shared daemon may have it already; that is what the user wants.
            Err(s) if s.code() == Code::AlreadyExists => Vec::new(),
            Err(s) => return Err(s.into()),
        };
        for i in loaded {
            print_plugin(p, &i);
        }
    }
    Ok(())
}

fn print_plugin(path: &Path, i: &pb::Implementation) {
    eprintln!(
        "plugin {}: {} {} {}",
        path.display(),
        pb::Stage::name_of(i.stage),
        i.name,
        i.version
    );
}

/// Exports fetched at once: the daemon makes each on a core of its own
/// (exports of one mesh share its state), and more in flight than it has
/// cores would only hold more files in memory at the same time.
const EXPORTS_IN_FLIGHT: usize = 2;

/// One file `polycube run` writes from an export.
struct Output {
    artifact: Artifact,
    format: MeshFormat,
    file: String,
    /// What to say when the daemon has nothing to export yet (its stage has
    /// no implementation), if anything: said once per artifact.
    missing: Option<String>,
}

async fn write_outputs(
    client: &mut connect::Client,
    mesh_id: &str,
    out: &Path,
    done: &pb::PipelineDone,
    hex_formats: &[MeshFormat],
) -> anyhow::Result<()> {
    let report: serde_json::Value =
        serde_json::from_str(&done.report_json).context("the report is not JSON")?;
    let report_path = out.join("report.json");
    std::fs::write(&report_path, format!("{report:#}\n"))
        .with_context(|| format!("writing {}", report_path.display()))?;
    println!("{}", report_path.display());
    let mut outputs = Vec::new();
    let mesh_and_vtk = [MeshFormat::Medit, MeshFormat::Vtk];
    for (artifact, stem) in [
        (Artifact::Labels, "labels"),
        (Artifact::Domain, "domain"),
        (Artifact::Hex, "hex"),
    ] {
        let formats = if artifact == Artifact::Hex {
            hex_formats
        } else {
            &mesh_and_vtk[..]
        };
        for (i, &format) in formats.iter().enumerate() {
            let ext = match format {
                MeshFormat::Vtk => "vtk",
                MeshFormat::Vtu => "vtu",
                MeshFormat::Msh => "msh",
                MeshFormat::MshBinary => "binary.msh",
                MeshFormat::Inp => "inp",
                _ => "mesh",
            };
            outputs.push(Output {
                artifact,
                format,
                file: format!("{stem}.{ext}"),
                missing: (i == 0).then(|| format!("no {stem} output")),
            });
        }
    }
    // Pictures, histograms and the page, made by the daemon so remote
    // clients get them too.
    for (artifact, file) in [
        (Artifact::QualitySvg, "quality.svg"),
        (Artifact::QualityRawSvg, "quality_raw.svg"),
        (Artifact::InputPng, "input.png"),
        (Artifact::DomainPng, "domain.png"),
        (Artifact::HexPng, "hex.png"),
        (Artifact::ReportHtml, "report.html"),
    ] {
        outputs.push(Output {
            artifact,
            format: MeshFormat::Unspecified,
            file: file.into(),
            missing: Some(format!("no {file}")),
        });
    }
    // Fetched a few at a time, written and listed in this order.
    let mut pending = std::collections::VecDeque::new();
    let mut next = outputs.into_iter();
    loop {
        while pending.len() < EXPORTS_IN_FLIGHT {
            let Some(o) = next.next() else { break };
            let (mut c, id) = (client.clone(), mesh_id.to_string());
            let task = tokio::spawn(async move {
                let fetched = meshes::fetch(&mut c, &id, o.artifact, o.format).await;
                (o, fetched)
            });
            pending.push_back(task);
        }
        let Some(task) = pending.pop_front() else {
            break;
        };
        let (o, fetched) = task.await.context("an export task failed")?;
        match fetched {
            Ok((_, bytes)) => {
                let path = out.join(&o.file);
                std::fs::write(&path, &bytes)
                    .with_context(|| format!("writing {}", path.display()))?;
                println!("{}", path.display());
            }
            // Its stage has no implementation yet: nothing to write.
            Err(s) if s.code() == Code::FailedPrecondition => {
                if let Some(what) = o.missing {
                    eprintln!("{what}: {}", s.message());
                }
            }
            Err(s) => return Err(s.into()),
        }
    }
    Ok(())
}
