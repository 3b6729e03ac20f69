//! The shared models (`../shared/models` beside the repository; see its
//! `MODELS.md`). Every helper that finds one missing says so on stderr and
//! returns `None`, so a test without the folder skips instead of failing.

use std::path::PathBuf;
use std::sync::Arc;

use polycube_mesh::{PreparedMesh, RawMesh};

/// The shared models folder.
pub fn models_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models"
    ))
}

/// The benchmark models (`bench/` of the shared folder).
pub fn bench_dir() -> PathBuf {
    models_dir().join("bench")
}

/// The path of model `name` (relative to the shared folder), or `None`
/// (with a note) when it is missing.
pub fn model_path(name: &str) -> Option<PathBuf> {
    let path = models_dir().join(name);
    if path.exists() {
        Some(path)
    } else {
        eprintln!("skipping: {} is missing", path.display());
        None
    }
}

/// Model `name` as read, or `None` (with a note) when it is missing.
///
/// # Panics
/// When the file exists but does not read.
pub fn read_model(name: &str) -> Option<RawMesh> {
    let path = model_path(name)?;
    Some(polycube_mesh::io::read_path(&path).expect("a shared model reads"))
}

/// Model `name` read and prepared (validated, split, with topology), or
/// `None` (with a note) when it is missing.
///
/// # Panics
/// When the file exists but does not read or validate.
pub fn prepared_model(name: &str) -> Option<Arc<PreparedMesh>> {
    let raw = read_model(name)?;
    Some(Arc::new(
        PreparedMesh::prepare(&raw).expect("a shared model validates"),
    ))
}
