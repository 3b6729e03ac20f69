//! Resource limits: resident meshes, memory, message and upload sizes, and
//! the estimates of what a state and a running stage take, which the
//! [`crate::ledger::Ledger`] books. Every refusal is RESOURCE_EXHAUSTED
//! naming the limit and the flag that raises it.

use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Poll};

use polycube_mesh::SurfaceMesh;
use polycube_pipeline::{Params, PipelineState, StageKind, tetrahedralize};
use tonic::Status;
use tonic::codegen::{Service, http};
use tonic::server::NamedService;

/// The limits the daemon enforces.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Resident meshes at most.
    pub max_meshes: usize,
    /// Bytes the daemon may take (estimated): its footprint, resident
    /// states, uploads and running stages.
    pub max_memory_bytes: u64,
    /// Bytes of one gRPC message at most, either direction.
    pub max_message_bytes: usize,
    /// Bytes of one uploaded file at most.
    pub max_upload_bytes: u64,
}

impl Limits {
    /// Refuses an upload that has reached `bytes`.
    pub fn check_upload(&self, bytes: u64) -> Result<(), Status> {
        if bytes > self.max_upload_bytes {
            return Err(Status::resource_exhausted(format!(
                "the upload is {bytes} bytes, over the limit of {} bytes (--max-upload-mb)",
                self.max_upload_bytes
            )));
        }
        Ok(())
    }
}

/// Wraps a service so a request over the message limit, which tonic answers
/// with OUT_OF_RANGE before any handler runs, is answered RESOURCE_EXHAUSTED
/// like every other limit. The handlers never return OUT_OF_RANGE themselves.
#[derive(Clone)]
pub struct SizeLimitStatus<S>(pub S);

impl<S: NamedService> NamedService for SizeLimitStatus<S> {
    const NAME: &'static str = S::NAME;
}

impl<S, B, R> Service<http::Request<B>> for SizeLimitStatus<S>
where
    S: Service<http::Request<B>, Response = http::Response<R>>,
{
    type Response = S::Response;
    type Error = S::Error;
    type Future = RewriteStatus<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.0.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<B>) -> Self::Future {
        RewriteStatus(Box::pin(self.0.call(request)))
    }
}

/// The response future of [`SizeLimitStatus`].
pub struct RewriteStatus<F>(Pin<Box<F>>);

impl<F, R, E> Future for RewriteStatus<F>
where
    F: Future<Output = Result<http::Response<R>, E>>,
{
    type Output = F::Output;

    fn poll(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        self.0.as_mut().poll(cx).map(|r| {
            r.map(|mut response| {
                let out_of_range = tonic::Code::OutOfRange as i32;
                let headers = response.headers_mut();
                if headers.get("grpc-status").and_then(|v| v.to_str().ok())
                    == Some(&out_of_range.to_string())
                {
                    let code = (tonic::Code::ResourceExhausted as i32).to_string();
                    if let Ok(v) = http::HeaderValue::from_str(&code) {
                        headers.insert("grpc-status", v);
                    }
                }
                response
            })
        })
    }
}

/// An estimate of the memory a stage of `kind` takes while it runs on
/// `state`, beyond the resident state and caches: the parts of the state it
/// rewrites, its own working memory (fields, sparse systems and their
/// factorizations, the hex mesh), and the cache it may build. Per tet after
/// the split, from the peaks measured stage by stage on the 50K-tet bench
/// bent tube (VmHWM reset before each), rounded up. `params` are the
/// stage's: tetrahedralize's tet size says how many tets it will make.
pub fn stage_working_bytes(kind: StageKind, state: &PipelineState, params: &Params) -> u64 {
    let tets = state.mesh.mesh().tet_count() as u64;
    let per_tet: u64 = match kind {
        StageKind::Tetrahedralize => {
            return match &state.surface {
                // A tet input passes through: a copy of the state's handles.
                None => state.memory_bytes() / 2 + WORKING_FLOOR,
                Some(surface) => tetrahedralize_bytes(surface, params) + WORKING_FLOOR,
            };
        }
        StageKind::Cut => 200,
        StageKind::QuaternionField => 1500,
        StageKind::Rounding => 3000,
        StageKind::HardAlign => 3000,
        StageKind::Quantize => 3000,
        StageKind::Repair => 1000,
        StageKind::ExtractHex => 1000,
        StageKind::ImproveHex => 1000,
    };
    state.memory_bytes() / 2 + (per_tet * tets) + cache_bytes(kind, tets) + WORKING_FLOOR
}

/// An estimate of what filling `surface` with tets takes: the tets expected
/// from the size `params` ask for ([`tetrahedralize::tet_size`]: a quality
/// tetrahedralizer's tets average about half the volume bound, and the
/// surface's triangles set a floor of about three tets each), times the
/// bytes per tet of the tetrahedralizer (TetGen's tets, points and faces,
/// and the copies in and out of it, about 1 KB) plus those of validating
/// and splitting its output and building the new state like a loaded file
/// (about 2 KB: [`PARSE_FACTOR`] times the 36 bytes per tet of a Medit
/// file, plus [`PipelineState::memory_bytes`]' 500). A size the stage will refuse counts
/// as the default size; the stage refuses it before allocating.
fn tetrahedralize_bytes(surface: &SurfaceMesh, params: &Params) -> u64 {
    let size = tetrahedralize::tet_size(surface, params)
        .or_else(|_| tetrahedralize::tet_size(surface, &Params::default()));
    let by_volume = size.map_or(0.0, |s| 2.0 * surface.volume() / s.max_volume);
    let tets = by_volume.max(3.0 * surface.triangles.len() as f64) as u64;
    TETRAHEDRALIZE_PER_TET * tets
}

/// Bytes per tet made of [`tetrahedralize_bytes`].
const TETRAHEDRALIZE_PER_TET: u64 = 3000;

/// An estimate of what a stage of `kind` keeps in its cache between calls
/// on a mesh of `tets` tets: the field and rounding stages keep their
/// Poisson workspace (rounding's with the factored matrix), quantization
/// its factored problem; a plugin's cache of another kind is unknown and
/// given a middling figure.
pub fn cache_bytes(kind: StageKind, tets: u64) -> u64 {
    let per_tet: u64 = match kind {
        StageKind::QuaternionField => 600,
        StageKind::Rounding => 3000,
        _ => 1000,
    };
    per_tet * tets
}

/// An estimate of the memory reading and preparing a mesh file of
/// `file_bytes` takes besides the file itself: the raw mesh, the validated
/// mesh, the split with its connectivity rebuilt, and the topology. Measured
/// at about 46 times the size of an ASCII Medit file (50K tets, 1.8 MB).
pub fn parse_working_bytes(file_bytes: u64) -> u64 {
    PARSE_FACTOR * file_bytes + WORKING_FLOOR
}

/// Bytes of parsing and preparation per byte of a mesh file.
const PARSE_FACTOR: u64 = 48;

/// What any stage or load takes however small its mesh: a thread's stack
/// and the allocator's per-thread arena.
const WORKING_FLOOR: u64 = 4 << 20;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_upload_over_the_limit_is_resource_exhausted_and_names_the_flag() {
        let l = Limits {
            max_meshes: 2,
            max_memory_bytes: 100 << 20,
            max_message_bytes: 1 << 20,
            max_upload_bytes: 1000,
        };
        assert!(l.check_upload(1000).is_ok());
        let e = l.check_upload(1001).unwrap_err();
        assert_eq!(e.code(), tonic::Code::ResourceExhausted);
        assert!(e.message().contains("--max-upload-mb"), "{e:?}");
    }
}
