//! Helpers shared by the tests that load the workspace's plugin libraries.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, OnceLock};

use polycube_mesh::PreparedMesh;
use polycube_pipeline::PipelineState;

/// Builds the plugin cdylibs this test loads (extrinsic and the three test
/// plugins, with the rest of the workspace: `WORKSPACE_BUILD`) with the cargo
/// running this test, in the same target directory and profile, and returns
/// the directory holding them.
/// The outer `cargo test` has finished building (and released its lock)
/// before tests run, so this inner build cannot deadlock on it; the build
/// runs once per test process.
pub fn plugin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // target/<profile>/deps/<this test>
        let exe = std::env::current_exe().expect("the test knows its executable");
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("the test runs from target/<profile>/deps");
        let target_dir = profile_dir.parent().expect("target/<profile> has a parent");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") | None => "dev",
            Some(other) => other,
        };
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut command = Command::new(cargo);
        command
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
            .args(["build", "--profile", profile])
            .args(polycube_testkit::WORKSPACE_BUILD)
            .arg("--target-dir")
            .arg(target_dir);
        let output = command.output().expect("cargo can be started");
        assert!(
            output.status.success(),
            "building the plugins failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        profile_dir.to_path_buf()
    })
}

/// The shared library of package `package`.
pub fn library(package: &str) -> PathBuf {
    let file = format!(
        "{}{}{}",
        std::env::consts::DLL_PREFIX,
        package.replace('-', "_"),
        std::env::consts::DLL_SUFFIX
    );
    let path = plugin_dir().join(file);
    assert!(path.exists(), "{} was not built", path.display());
    path
}

/// A shared test model, or `None` (with a note) when the folder is missing.
pub fn model(name: &str) -> Option<PipelineState> {
    let path = polycube_testkit::model_path(name)?;
    let raw = polycube_mesh::io::read_path(&path).unwrap_or_else(|e| panic!("{e}"));
    let mesh = PreparedMesh::prepare(&raw).unwrap_or_else(|e| panic!("{e}"));
    Some(PipelineState::new(Arc::new(mesh)))
}
