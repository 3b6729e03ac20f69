//! Resource limits: resident meshes, memory held by their states, message
//! and upload sizes. Every refusal is RESOURCE_EXHAUSTED naming the limit and
//! the flag that raises it.

use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Poll};

use polycube_pipeline::PipelineState;
use tonic::Status;
use tonic::codegen::{Service, http};
use tonic::server::NamedService;

/// The limits the daemon enforces.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Resident meshes at most.
    pub max_meshes: usize,
    /// Bytes all resident states may take together (estimated).
    pub max_memory_bytes: u64,
    /// Bytes of one gRPC message at most, either direction.
    pub max_message_bytes: usize,
    /// Bytes of one uploaded file at most.
    pub max_upload_bytes: u64,
}

impl Limits {
    /// Refuses one more mesh when `resident` are already loaded.
    pub fn check_mesh_count(&self, resident: usize) -> Result<(), Status> {
        if resident >= self.max_meshes {
            return Err(Status::resource_exhausted(format!(
                "{resident} meshes are resident, the limit is {} (--max-meshes); delete one first",
                self.max_meshes
            )));
        }
        Ok(())
    }

    /// Refuses a state change that would bring memory from `current` to
    /// `current - old + new` over the limit.
    pub fn check_memory(&self, current: u64, old: u64, new: u64) -> Result<(), Status> {
        let after = current.saturating_sub(old).saturating_add(new);
        if after > self.max_memory_bytes {
            return Err(Status::resource_exhausted(format!(
                "resident states would take {} MiB, the limit is {} MiB (--max-memory-mb)",
                after >> 20,
                self.max_memory_bytes >> 20
            )));
        }
        Ok(())
    }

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

/// An estimate of the heap bytes a state holds, counting each array once by
/// its element size; connectivity and topology of the mesh are included.
pub fn state_bytes(state: &PipelineState) -> u64 {
    let m = state.mesh.mesh();
    let conn = m.conn();
    let (v, t) = (m.vertex_count() as u64, m.tet_count() as u64);
    let (f, e, b) = (
        conn.facets.len() as u64,
        conn.edges.len() as u64,
        conn.boundary.len() as u64,
    );
    // positions 24, tets 32, tet_origin 8, tet_facets/neighbors 64, tet_edges 48,
    // topology 8 per tet; facets 24 + facet_tets 16; edges 16 plus incidence;
    // boundary facets about 80 each.
    let mut bytes = 24 * v + (32 + 8 + 64 + 48 + 8) * t + 40 * f + 32 * e + 96 * b;
    if let Some(s) = &state.surface {
        // positions 24, triangles 24, references and lines 16 per triangle.
        bytes += 24 * s.positions.len() as u64 + 40 * s.triangles.len() as u64;
    }
    if let Some(cut) = &state.cut {
        bytes +=
            8 * (cut.cut_facets.len() * 4 + cut.cut_edges.len() + cut.complex_edges.len()) as u64;
        bytes += 32 * t + 8 * cut.chart.vertex_count() as u64;
    }
    if state.quaternions.is_some() {
        bytes += 32 * t;
    }
    if state.labels.is_some() {
        bytes += 2 * b;
    }
    if let Some(r) = &state.rounding {
        bytes += 4 * r.label_changes.len() as u64;
    }
    if let Some(tr) = &state.transitions {
        bytes += 32 * tr.len() as u64;
    }
    if let Some(map) = &state.map {
        bytes += 24 * map.len() as u64;
    }
    for hex in [&state.hex, &state.raw_hex].into_iter().flatten() {
        bytes += 24 * hex.positions.len() as u64 + 64 * hex.hexes.len() as u64;
    }
    bytes
        + state
            .report
            .values()
            .map(|s| s.to_string().len() as u64)
            .sum::<u64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_resource_exhausted_and_name_the_flag() {
        let l = Limits {
            max_meshes: 2,
            max_memory_bytes: 100 << 20,
            max_message_bytes: 1 << 20,
            max_upload_bytes: 1000,
        };
        assert!(l.check_mesh_count(1).is_ok());
        let e = l.check_mesh_count(2).unwrap_err();
        assert_eq!(e.code(), tonic::Code::ResourceExhausted);
        assert!(e.message().contains("--max-meshes"));
        assert!(l.check_memory(90 << 20, 10 << 20, 20 << 20).is_ok());
        assert_eq!(
            l.check_memory(90 << 20, 0, 20 << 20).unwrap_err().code(),
            tonic::Code::ResourceExhausted
        );
        assert!(l.check_upload(1000).is_ok());
        assert!(
            l.check_upload(1001)
                .unwrap_err()
                .message()
                .contains("--max-upload-mb")
        );
    }
}
