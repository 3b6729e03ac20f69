//! Why a stage did not produce a new state: [`StageError`], with the
//! parameter and precondition failures as their own typed enums.

/// Why a stage did not produce a new state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StageError {
    /// An earlier stage must run first, or the mesh is unsuitable.
    #[error("{0}")]
    Precondition(Precondition),
    /// A parameter is unknown, malformed or out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(ParamError),
    /// The caller cancelled the run.
    #[error("cancelled")]
    Cancelled,
    /// No implementation exists for this stage yet.
    #[error("not implemented: {0}")]
    Unimplemented(String),
    /// The computation failed (numerical breakdown, plugin error, ...).
    #[error("{0}")]
    Failed(String),
    /// The stage ran, but what it would hand on cannot give a valid mesh
    /// (a map the repair cannot make injective, an orientation-reversing
    /// map): it fails instead of passing it on.
    #[error("stage {stage}: {count} {cause}")]
    Unusable {
        /// The stage's name.
        stage: &'static str,
        /// What is wrong, in words, read after the count ("tets stay
        /// inverted ...").
        cause: String,
        /// How many elements are affected.
        count: usize,
    },
}

impl StageError {
    /// A precondition failure described in words.
    pub fn precondition(message: impl Into<String>) -> Self {
        StageError::Precondition(Precondition::Other(message.into()))
    }

    /// A parameter failure described in words.
    pub fn invalid_parameter(message: impl Into<String>) -> Self {
        StageError::InvalidParameter(ParamError::Other(message.into()))
    }

    /// `name = value` outside what the parameter allows (`requirement`,
    /// read after the value: "must be positive").
    pub fn out_of_range(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        requirement: impl Into<String>,
    ) -> Self {
        StageError::InvalidParameter(ParamError::OutOfRange {
            name: name.into(),
            value: value.to_string(),
            requirement: requirement.into(),
        })
    }
}

/// A parameter the stage cannot take.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParamError {
    /// The stage declares no parameter of this name.
    #[error("stage {stage} has no parameter {name:?}; it takes {}", list(known))]
    Unknown {
        /// The stage and implementation ("hard_align (gregson-poisson)").
        stage: String,
        /// The name given.
        name: String,
        /// The names it takes.
        known: Vec<String>,
    },
    /// The value does not parse as the parameter's type.
    #[error("{name} = {value:?} is not a valid {expected}")]
    Malformed {
        /// The parameter.
        name: String,
        /// The text given.
        value: String,
        /// The type it must parse as.
        expected: &'static str,
    },
    /// The value parses but lies outside what the parameter allows.
    #[error("{name} = {value} {requirement}")]
    OutOfRange {
        /// The parameter.
        name: String,
        /// The value given.
        value: String,
        /// What it must satisfy, in words ("must be positive").
        requirement: String,
    },
    /// Anything else, in words (and every parameter error a plugin
    /// reports across the ABI).
    #[error("{0}")]
    Other(String),
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// What must hold before a stage can run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Precondition {
    /// A stage that must run first has not.
    #[error("stage {stage} needs stage {needs} first: run {run}")]
    StageFirst {
        /// The stage asked to run.
        stage: &'static str,
        /// The stage it needs.
        needs: &'static str,
        /// The RPC (and CLI subcommand) that runs it.
        run: &'static str,
    },
    /// The state lacks a result the stage reads.
    #[error("stage {stage} needs {what}: run {run} first")]
    Missing {
        /// The stage asked to run.
        stage: &'static str,
        /// What is missing ("a cut", "labels").
        what: &'static str,
        /// The RPC that produces what the stage reads next.
        run: &'static str,
    },
    /// No implementation of this name is registered for the stage.
    #[error("stage {stage} has no implementation {name:?} (available: {available:?})")]
    NotFound {
        /// The stage.
        stage: &'static str,
        /// The name asked for.
        name: String,
        /// The names registered.
        available: Vec<String>,
    },
    /// Anything else, in words (and every precondition a plugin reports
    /// across the ABI).
    #[error("{0}")]
    Other(String),
}

impl From<String> for Precondition {
    fn from(message: String) -> Self {
        Precondition::Other(message)
    }
}

impl From<&str> for Precondition {
    fn from(message: &str) -> Self {
        Precondition::Other(message.into())
    }
}

impl From<Precondition> for String {
    fn from(p: Precondition) -> Self {
        p.to_string()
    }
}

impl From<String> for ParamError {
    fn from(message: String) -> Self {
        ParamError::Other(message)
    }
}

impl From<&str> for ParamError {
    fn from(message: &str) -> Self {
        ParamError::Other(message.into())
    }
}

impl From<ParamError> for String {
    fn from(p: ParamError) -> Self {
        p.to_string()
    }
}
