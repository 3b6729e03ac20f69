//! Dev-only helpers shared by the tests, benches and examples of the stage
//! crates (never a dependency of a library): where the shared models are
//! ([`models`]), small meshes built in code ([`grids`]) and synthetic maps
//! that exercise a stage without the stages before it ([`synthetic`]), and
//! reproducible pseudo-random numbers ([`random`]).

pub mod grids;
pub mod models;
pub mod random;
pub mod synthetic;

/// The target selection of a test's own `cargo build` of the plugins and
/// binaries it loads: the one `cargo test --workspace` builds, so that build
/// reuses the outer build's units. A selection of a few packages unifies the
/// dependencies' features differently, rebuilds them, and overwrites the
/// plugins' libraries (whose file names carry no hash) under the outer
/// build. On a cold CI run the three test binaries with such a build took
/// 128, 197 and 185 s before and 83, 48 and 48 s with this selection (some
/// units are still built there, not found why); right after `cargo test
/// --workspace --no-run` the two plugin test binaries take 2.1 s and 1.4 s.
/// A run of a few packages' tests (`cargo test -p ...`) still rebuilds what
/// its own selection unifies differently.
pub const WORKSPACE_BUILD: [&str; 5] = ["--workspace", "--lib", "--bins", "--tests", "--examples"];

pub use grids::kuhn_cube;
pub use models::{bench_dir, model_path, models_dir, prepared_model, read_model};
pub use random::uniform;
