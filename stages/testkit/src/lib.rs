//! Dev-only helpers shared by the tests, benches and examples of the stage
//! crates (never a dependency of a library): where the shared models are
//! ([`models`]), small meshes built in code ([`grids`]) and synthetic maps
//! that exercise a stage without the stages before it ([`synthetic`]), and
//! reproducible pseudo-random numbers ([`random`]).

pub mod grids;
pub mod models;
pub mod random;
pub mod synthetic;

pub use grids::kuhn_cube;
pub use models::{bench_dir, model_path, models_dir, prepared_model, read_model};
pub use random::uniform;
