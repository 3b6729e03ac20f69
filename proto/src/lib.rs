//! The `polycube.v1` protobuf API of the daemon `polycubed`: the generated
//! messages (and, with the default `grpc` feature, the tonic client and
//! server), the encoded file descriptor set for gRPC reflection, and the
//! stages' names and order ([`pb::Stage::name`], [`pb::Stage::range`]).
//!
//! This is the crate a Rust client depends on; it depends on nothing of the
//! mesher. Plugins get the messages through `polycube-convert`, which
//! depends on this crate with `default-features = false` (no tonic).

mod stage;

/// The generated `polycube.v1` messages and services.
#[allow(missing_docs, clippy::all)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/polycube.v1.rs"));
}

/// The encoded `FileDescriptorSet` of every `polycube.v1` file, for the
/// reflection service.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/polycube_descriptor.bin"));

/// The full gRPC name of the service, as reflection lists it.
pub const SERVICE_NAME: &str = "polycube.v1.PolycubeService";
