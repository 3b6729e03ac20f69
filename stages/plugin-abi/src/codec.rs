//! The bytes that cross the ABI: `polycube.v1.PipelineState` and
//! `polycube.v1.StageParams`, encoded with prost, converted by
//! `polycube-convert`. Both sides of the boundary use these functions.

use std::sync::Arc;

use prost::Message;

use polycube_convert::pb;
use polycube_mesh::PreparedMesh;
use polycube_pipeline::{Params, PipelineState};

/// Why bytes from the other side of the ABI do not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Not the protobuf message expected ("the parameters are not a
    /// StageParams message: ...").
    #[error("{what}{message}: {error}")]
    NotAMessage {
        /// What was decoded, with its verb and a space ("the state is "),
        /// or nothing where the caller's message names it.
        what: &'static str,
        /// The message expected ("not a PipelineState message").
        message: &'static str,
        /// Prost's error.
        error: prost::DecodeError,
    },
    /// The host's state carries no mesh.
    #[error("the state carries no mesh")]
    NoMesh,
    /// The message decodes but does not convert to a valid state.
    #[error("{0}")]
    Invalid(String),
    /// A plugin's answer carries a mesh other than the one it was given.
    #[error("it changed the mesh (positions or tets), which no stage may do")]
    MeshChanged,
}

fn not_a(
    what: &'static str,
    message: &'static str,
) -> impl FnOnce(prost::DecodeError) -> DecodeError {
    move |error| DecodeError::NotAMessage {
        what,
        message,
        error,
    }
}

fn invalid(e: impl std::fmt::Display) -> DecodeError {
    DecodeError::Invalid(e.to_string())
}

/// Encodes a state, mesh included (what the host sends).
pub fn encode_state(state: &PipelineState) -> Vec<u8> {
    polycube_convert::state_to_proto(state).encode_to_vec()
}

/// Encodes a state without its mesh (what a plugin answers: the host keeps the mesh).
pub fn encode_state_without_mesh(state: &PipelineState) -> Vec<u8> {
    polycube_convert::state_to_proto_parts(state, false).encode_to_vec()
}

/// Encodes parameters.
pub fn encode_params(params: &Params) -> Vec<u8> {
    polycube_convert::params_to_proto(params).encode_to_vec()
}

/// Decodes parameters.
pub fn decode_params(bytes: &[u8]) -> Result<Params, DecodeError> {
    let pb = pb::StageParams::decode(bytes)
        .map_err(not_a("the parameters are ", "not a StageParams message"))?;
    Ok(polycube_convert::params_from_proto(Some(pb)))
}

/// Decodes a state that carries its mesh, reusing `cached` when the mesh is
/// the one decoded last time: rebuilding connectivity and topology is most of
/// the decoding cost, and successive calls on one mesh send the same mesh.
pub fn decode_state_reusing(
    bytes: &[u8],
    cached: &mut Option<(pb::PreparedMesh, Arc<PreparedMesh>)>,
) -> Result<PipelineState, DecodeError> {
    let mut message = pb::PipelineState::decode(bytes)
        .map_err(not_a("the state is ", "not a PipelineState message"))?;
    let mesh_pb = message.mesh.take().ok_or(DecodeError::NoMesh)?;
    let mesh = match cached {
        Some((known, mesh)) if *known == mesh_pb => mesh.clone(),
        _ => {
            let mesh =
                Arc::new(polycube_convert::mesh_from_proto(mesh_pb.clone()).map_err(invalid)?);
            *cached = Some((mesh_pb, mesh.clone()));
            mesh
        }
    };
    polycube_convert::state_from_proto_with_mesh(message, mesh).map_err(invalid)
}

/// Decodes the answer of a `tetrahedralize` plugin: it carries the new mesh
/// (decoded and validated like an upload), or none when the input was a tet
/// mesh it passed through.
pub fn decode_tetrahedralize_answer(
    bytes: &[u8],
    mesh: &Arc<PreparedMesh>,
) -> Result<PipelineState, DecodeError> {
    let message =
        pb::PipelineState::decode(bytes).map_err(not_a("", "not a PipelineState message"))?;
    if message.mesh.is_some() {
        polycube_convert::state_from_proto(message).map_err(invalid)
    } else {
        polycube_convert::state_from_proto_with_mesh(message, mesh.clone()).map_err(invalid)
    }
}

/// Decodes a plugin's answer on the host's `mesh`. A mesh the answer carries
/// anyway must have exactly the positions and tets of `mesh`: no stage but
/// `tetrahedralize` may change the mesh.
pub fn decode_answer(bytes: &[u8], mesh: &Arc<PreparedMesh>) -> Result<PipelineState, DecodeError> {
    let mut message =
        pb::PipelineState::decode(bytes).map_err(not_a("", "not a PipelineState message"))?;
    if let Some(given) = message.mesh.take() {
        let sent = polycube_convert::mesh_to_proto(mesh);
        if given.positions != sent.positions || given.tets != sent.tets {
            return Err(DecodeError::MeshChanged);
        }
    }
    polycube_convert::state_from_proto_with_mesh(message, mesh.clone()).map_err(invalid)
}
