//! Errors of the library mapped to gRPC status codes, so clients can act on
//! the code alone (the table is in `proto/polycube/v1/polycube.proto`).

use polycube_mesh::MeshError;
use polycube_pipeline::StageError;
use tonic::Status;

/// A stage's error as a status.
pub fn stage_status(e: StageError) -> Status {
    match e {
        StageError::Precondition(m) => Status::failed_precondition(m),
        StageError::InvalidParameter(m) => {
            Status::invalid_argument(format!("invalid parameter: {m}"))
        }
        StageError::Cancelled => {
            Status::cancelled("the stage was cancelled; the mesh's state is unchanged")
        }
        StageError::Unimplemented(m) => Status::unimplemented(m),
        StageError::Failed(m) => Status::internal(m),
        unusable @ StageError::Unusable { .. } => Status::aborted(unusable.to_string()),
    }
}

/// A mesh that cannot be read or is not valid: INVALID_ARGUMENT with the
/// message naming file, line and element.
pub fn mesh_status(e: MeshError) -> Status {
    Status::invalid_argument(e.to_string())
}

/// A blocking task that died (a panic in our code, never a plugin's: those
/// are caught at the ABI).
pub fn join_status(e: tokio::task::JoinError) -> Status {
    Status::internal(format!("the computation failed unexpectedly: {e}"))
}

#[cfg(test)]
mod tests {
    use tonic::Code;

    use super::*;

    #[test]
    fn each_stage_error_has_its_code() {
        assert_eq!(
            stage_status(StageError::Precondition("run Cut".into())).code(),
            Code::FailedPrecondition
        );
        assert_eq!(
            stage_status(StageError::InvalidParameter("x".into())).code(),
            Code::InvalidArgument
        );
        assert_eq!(stage_status(StageError::Cancelled).code(), Code::Cancelled);
        assert_eq!(
            stage_status(StageError::Unimplemented("x".into())).code(),
            Code::Unimplemented
        );
        assert_eq!(
            stage_status(StageError::Failed("x".into())).code(),
            Code::Internal
        );
    }
}
