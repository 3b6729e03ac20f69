//! The Stage trait every implementation, built-in or plugin, registers through.

use std::any::Any;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use crate::state::PipelineState;

/// The stages of the pipeline, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum StageKind {
    /// A surface input (STL, OBJ, PLY, OFF) filled with tets; a no-op for tet input.
    Tetrahedralize,
    /// Sec. 7.1: cut into one simply-connected chart.
    Cut,
    /// Sec. 5.1-5.3: quaternion field and Poisson map for the current labels.
    QuaternionField,
    /// Sec. 5: successive rounding of axis labels (stage I).
    Rounding,
    /// Sec. 6, 7.2-7.3: clean-up, transitions, hard alignment (stage II).
    HardAlign,
    /// Sec. 8: integer plane coordinates and translations.
    Quantize,
    /// Garanzha et al. 2021: remove inverted tets.
    Repair,
    /// Lyon et al. 2016: the hex mesh and its quality.
    ExtractHex,
    /// Sec. 10: padding and smoothing until every hex is positive.
    ImproveHex,
}

impl StageKind {
    /// All stages in pipeline order.
    pub const ALL: [StageKind; 9] = [
        StageKind::Tetrahedralize,
        StageKind::Cut,
        StageKind::QuaternionField,
        StageKind::Rounding,
        StageKind::HardAlign,
        StageKind::Quantize,
        StageKind::Repair,
        StageKind::ExtractHex,
        StageKind::ImproveHex,
    ];

    /// The name used on the command line, in the protobuf and by plugins.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Tetrahedralize => "tetrahedralize",
            StageKind::Cut => "cut",
            StageKind::QuaternionField => "quaternion_field",
            StageKind::Rounding => "rounding",
            StageKind::HardAlign => "hard_align",
            StageKind::Quantize => "quantize",
            StageKind::Repair => "repair",
            StageKind::ExtractHex => "extract_hex",
            StageKind::ImproveHex => "improve_hex",
        }
    }

    /// Parses [`StageKind::name`].
    pub fn from_name(name: &str) -> Option<StageKind> {
        StageKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The stages from `first` to `last` in pipeline order, as RunPipeline
    /// runs them: `None` means cut for `first` (tetrahedralize runs only
    /// when asked for, or for a surface) and improve_hex for `last`.
    pub fn range(first: Option<StageKind>, last: Option<StageKind>) -> Vec<StageKind> {
        let first = first.unwrap_or(StageKind::Cut);
        let last = last.unwrap_or(StageKind::ImproveHex);
        StageKind::ALL
            .into_iter()
            .filter(|k| *k >= first && *k <= last)
            .collect()
    }

    /// The report sections this stage and the later ones write.
    pub fn report_sections_from(self) -> &'static [&'static str] {
        const SECTIONS: [&str; 10] = [
            "tetrahedralize",
            "cut",
            "labeling",
            "alignment",
            "quantization",
            "repair",
            "extraction",
            "hex",
            "improve_hex",
            "verdict",
        ];
        let first = match self {
            StageKind::Tetrahedralize => 0,
            StageKind::Cut => 1,
            StageKind::QuaternionField | StageKind::Rounding => 2,
            StageKind::HardAlign => 3,
            StageKind::Quantize => 4,
            StageKind::Repair => 5,
            StageKind::ExtractHex => 6,
            // `hex` too: `invalidate_from` puts back the extraction's.
            StageKind::ImproveHex => 8,
        };
        &SECTIONS[first..]
    }
}

/// Where an implementation comes from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum Origin {
    /// Compiled into the daemon.
    Builtin,
    /// Loaded from a shared library at this path.
    Plugin(String),
}

/// What an implementation says about itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct StageInfo {
    /// The stage it implements.
    pub kind: StageKind,
    /// Its name, unique per stage ("spanning-tree", "extrinsic", ...).
    pub name: String,
    /// Its version.
    pub version: String,
    /// Built in, or the plugin file.
    pub origin: Origin,
}

impl StageInfo {
    /// The info of a built-in implementation; `version` is its crate's
    /// (`env!("CARGO_PKG_VERSION")` where it is called).
    pub fn builtin(kind: StageKind, name: &str, version: &str) -> StageInfo {
        StageInfo {
            kind,
            name: name.into(),
            version: version.into(),
            origin: Origin::Builtin,
        }
    }
}

pub use crate::error::{ParamError, Precondition, StageError};

/// Stage parameters as name-value strings: the one form that crosses the
/// protobuf, the command line and the plugin ABI alike.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Params(pub BTreeMap<String, String>);

impl Params {
    /// Parameters from pairs.
    pub fn from_pairs<'a>(pairs: impl IntoIterator<Item = (&'a str, &'a str)>) -> Self {
        Params(
            pairs
                .into_iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        )
    }

    /// A float parameter, or `default` when absent.
    pub fn f64(&self, name: &str, default: f64) -> Result<f64, StageError> {
        self.parse(name, default, |v| v.is_finite())
    }

    /// An unsigned integer parameter, or `default` when absent.
    pub fn usize(&self, name: &str, default: usize) -> Result<usize, StageError> {
        self.parse(name, default, |_| true)
    }

    /// A boolean parameter ("true" / "false"), or `default` when absent.
    pub fn bool(&self, name: &str, default: bool) -> Result<bool, StageError> {
        self.parse(name, default, |_| true)
    }

    fn parse<T: std::str::FromStr>(
        &self,
        name: &str,
        default: T,
        ok: impl Fn(&T) -> bool,
    ) -> Result<T, StageError> {
        match self.0.get(name) {
            None => Ok(default),
            Some(text) => match text.parse::<T>() {
                Ok(v) if ok(&v) => Ok(v),
                _ => Err(StageError::InvalidParameter(ParamError::Malformed {
                    name: name.to_string(),
                    value: text.clone(),
                    expected: std::any::type_name::<T>(),
                })),
            },
        }
    }

    /// Refuses any parameter not in `declared`, naming the stage
    /// (`info`) and what it takes.
    pub fn check_known(&self, info: &StageInfo, declared: &[ParamSpec]) -> Result<(), StageError> {
        match self
            .0
            .keys()
            .find(|k| !declared.iter().any(|p| p.name == k.as_str()))
        {
            Some(unknown) => Err(StageError::InvalidParameter(ParamError::Unknown {
                stage: format!("{} ({})", info.kind.name(), info.name),
                name: unknown.clone(),
                known: declared.iter().map(|p| p.name.to_string()).collect(),
            })),
            None => Ok(()),
        }
    }
}

/// What a parameter's value must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    /// `true` or `false`.
    Bool,
    /// A non-negative integer.
    Unsigned,
    /// A finite number.
    Float,
    /// One of these words.
    Choice(&'static [&'static str]),
}

impl ParamType {
    /// The type in words ("true|false", "integer", "number", "a|b|c").
    pub fn describe(self) -> String {
        match self {
            ParamType::Bool => "true|false".into(),
            ParamType::Unsigned => "integer".into(),
            ParamType::Float => "number".into(),
            ParamType::Choice(words) => words.join("|"),
        }
    }
}

/// One parameter a stage implementation takes: what [`Stage::parameters`]
/// lists, so the runner refuses unknown names and a client can show them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamSpec {
    /// The name as given on the command line (`STAGE.NAME=VALUE`).
    pub name: &'static str,
    /// What its value must be.
    pub ty: ParamType,
    /// Its default, in words ("10", "true", "from the mesh").
    pub default: &'static str,
    /// What it does, in one line.
    pub doc: &'static str,
}

impl ParamSpec {
    /// A parameter description.
    pub const fn new(
        name: &'static str,
        ty: ParamType,
        default: &'static str,
        doc: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            ty,
            default,
            doc,
        }
    }
}

/// Refuses parameters `stage` does not declare (nothing when it declares
/// no list, as a plugin across the ABI does: it checks its own).
pub fn check_params(stage: &dyn Stage, params: &Params) -> Result<(), StageError> {
    match stage.parameters() {
        Some(declared) => params.check_known(&stage.info(), declared),
        None => Ok(()),
    }
}

/// A progress report from a running stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Fraction done in [0, 1], when known.
    pub fraction: Option<f64>,
    /// What is happening, for humans.
    pub message: String,
}

/// Data an implementation keeps between calls on the same mesh (a prefactored
/// matrix between rounding steps). Owned by the caller, one per mesh and
/// implementation, dropped when the mesh is deleted or the state it was built
/// for changes.
pub type StageCache = Option<Box<dyn Any + Send>>;

/// What a running stage may consult and report.
pub struct RunContext<'a> {
    cancelled: &'a AtomicBool,
    progress: &'a (dyn Fn(Progress) + Sync),
    /// This implementation's cache for this mesh.
    pub cache: &'a mut StageCache,
}

impl<'a> RunContext<'a> {
    /// A context over a cancellation flag, a progress sink and a cache.
    pub fn new(
        cancelled: &'a AtomicBool,
        progress: &'a (dyn Fn(Progress) + Sync),
        cache: &'a mut StageCache,
    ) -> Self {
        RunContext {
            cancelled,
            progress,
            cache,
        }
    }

    /// `Err(Cancelled)` once the caller has cancelled; call between units of work.
    pub fn check_cancelled(&self) -> Result<(), StageError> {
        if self.cancelled.load(Ordering::Relaxed) {
            Err(StageError::Cancelled)
        } else {
            Ok(())
        }
    }

    /// The raw cancellation flag, for code that polls it itself.
    pub fn cancel_flag(&self) -> &AtomicBool {
        self.cancelled
    }

    /// Reports progress.
    pub fn progress(&self, fraction: Option<f64>, message: impl Into<String>) {
        (self.progress)(Progress {
            fraction,
            message: message.into(),
        });
    }
}

/// One implementation of one stage. Built-in stages and plugins alike
/// implement this; the registry holds them by kind and name.
pub trait Stage: Send + Sync {
    /// Kind, name, version and origin.
    fn info(&self) -> StageInfo;

    /// The parameters it takes; `None` when it checks its own (a plugin
    /// across the ABI). [`crate::run_stage`] refuses any other name.
    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        None
    }

    /// Runs the stage on `state`, returning the next state. Must not modify
    /// anything the caller can see on failure (it only gets `&state`).
    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError>;
}
