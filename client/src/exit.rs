//! Exit codes, so scripts can tell why a command failed:
//!
//! | code | meaning |
//! |---|---|
//! | 0 | success |
//! | 2 | usage: bad arguments (clap's own code too) |
//! | 3 | connection: the daemon cannot be reached, is unavailable, or refuses the token |
//! | 4 | invalid input: a malformed mesh, an unknown mesh or implementation, a stage run out of order, a limit exceeded |
//! | 5 | internal: a stage failed, a stage is not implemented, the call was cancelled, or anything unexpected |
//! | 6 | invalid result: the pipeline ran, but the hex mesh is not valid (the verdict says why), or a stage's result could not give a valid one |

use std::fmt;

use tonic::Code;

/// Usage error.
pub const USAGE: u8 = 2;
/// Connection error.
pub const CONNECTION: u8 = 3;
/// Invalid input.
pub const INVALID_INPUT: u8 = 4;
/// Internal error.
pub const INTERNAL: u8 = 5;
/// The result is not a valid hex mesh.
pub const INVALID_RESULT: u8 = 6;

/// An error that carries its exit code.
#[derive(Debug)]
pub struct Failure {
    /// The exit code.
    pub code: u8,
    /// What went wrong.
    pub message: String,
}

impl Failure {
    /// A failure with `code`.
    pub fn new(code: u8, message: impl Into<String>) -> Self {
        Failure {
            code,
            message: message.into(),
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// The exit code of a gRPC status.
pub fn code_of_status(code: Code) -> u8 {
    match code {
        Code::Unavailable | Code::Unauthenticated | Code::PermissionDenied => CONNECTION,
        Code::InvalidArgument
        | Code::NotFound
        | Code::FailedPrecondition
        | Code::AlreadyExists
        | Code::OutOfRange
        | Code::ResourceExhausted => INVALID_INPUT,
        Code::Aborted => INVALID_RESULT,
        _ => INTERNAL,
    }
}

/// The exit code of any error the client produces.
pub fn code_of(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if let Some(f) = cause.downcast_ref::<Failure>() {
            return f.code;
        }
        if let Some(s) = cause.downcast_ref::<tonic::Status>() {
            return code_of_status(s.code());
        }
        if cause.downcast_ref::<tonic::transport::Error>().is_some() {
            return CONNECTION;
        }
    }
    INTERNAL
}

/// A status as a one-line message: its code and text.
pub fn describe(s: &tonic::Status) -> String {
    format!("{:?}: {}", s.code(), s.message())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_and_failures_map_to_their_codes() {
        let e = anyhow::Error::new(tonic::Status::failed_precondition("run Cut first"));
        assert_eq!(code_of(&e), INVALID_INPUT);
        assert_eq!(
            code_of(&anyhow::Error::new(tonic::Status::unavailable("down"))),
            CONNECTION
        );
        assert_eq!(
            code_of(&anyhow::Error::new(tonic::Status::internal("boom"))),
            INTERNAL
        );
        assert_eq!(
            code_of(&anyhow::Error::new(Failure::new(USAGE, "bad")).context("while parsing")),
            USAGE
        );
        assert_eq!(code_of(&anyhow::anyhow!("other")), INTERNAL);
    }
}
