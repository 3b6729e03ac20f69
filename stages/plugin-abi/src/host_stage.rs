//! A plugin's stage as the host sees it: an ordinary [`Stage`] whose `run`
//! encodes the state, calls across the ABI, decodes and checks the answer.
//! The plugin's per-mesh context lives in `RunContext::cache`, inside a guard
//! that destroys it (and keeps the library loaded until then).

use std::ffi::c_void;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use polycube_pipeline::{
    Origin, Params, PipelineState, RunContext, Stage, StageCache, StageError, StageInfo,
};

use crate::codec;
use crate::ffi::{self, Buffer, CreateFn, DestroyFn, Host, RunFn};
use crate::loader::{PluginLibrary, StageDescription};
use crate::validate::check_answer;

/// One stage implementation from a loaded plugin.
pub struct PluginStage {
    info: StageInfo,
    stage_data: *mut c_void,
    create: CreateFn,
    run: RunFn,
    destroy: DestroyFn,
    /// Keeps the code behind the function pointers above mapped.
    library: Arc<PluginLibrary>,
}

// The ABI requires `run` to be callable from any thread, concurrently with
// distinct contexts; `stage_data` is opaque and owned by the plugin.
unsafe impl Send for PluginStage {}
unsafe impl Sync for PluginStage {}

impl PluginStage {
    pub(crate) fn new(library: Arc<PluginLibrary>, d: StageDescription) -> Self {
        let info = StageInfo {
            kind: d.kind,
            name: d.name,
            version: d.version,
            origin: Origin::Plugin(library.path.display().to_string()),
        };
        PluginStage {
            info,
            stage_data: d.stage_data,
            create: d.create,
            run: d.run,
            destroy: d.destroy,
            library,
        }
    }

    /// The library this stage comes from.
    pub fn library(&self) -> &Arc<PluginLibrary> {
        &self.library
    }

    /// The plugin context for this mesh: the one in `cache` if this stage
    /// made it, else a new one replacing whatever the cache held.
    fn context(&self, cache: &mut StageCache) -> Result<*mut c_void, StageError> {
        if let Some(guard) = cache
            .as_ref()
            .and_then(|c| c.downcast_ref::<ContextGuard>())
            && Arc::ptr_eq(&guard.library, &self.library)
            && guard.stage_data == self.stage_data
        {
            return Ok(guard.context);
        }
        *cache = None;
        let mut context = std::ptr::null_mut();
        let mut error = Buffer::empty();
        // SAFETY: the function comes from the checked table of a loaded library.
        let status = unsafe { (self.create)(self.stage_data, &mut context, &mut error) };
        // SAFETY: `error` is empty or filled by this plugin.
        let message = unsafe { self.library.take(&mut error) };
        if status != ffi::STATUS_OK {
            return Err(self.error(status, &message, "creating its context"));
        }
        *cache = Some(Box::new(ContextGuard {
            context,
            stage_data: self.stage_data,
            destroy: self.destroy,
            library: self.library.clone(),
        }));
        Ok(context)
    }

    /// The stage error for a failed call, naming the plugin for failures
    /// that are the plugin's own.
    fn error(&self, status: i32, message: &[u8], during: &str) -> StageError {
        let message = String::from_utf8_lossy(message).into_owned();
        let who = format!(
            "plugin stage {} {:?} ({})",
            self.info.kind.name(),
            self.info.name,
            self.library.path.display()
        );
        match status {
            ffi::STATUS_PRECONDITION => StageError::precondition(message),
            ffi::STATUS_INVALID_PARAMETER => StageError::invalid_parameter(message),
            ffi::STATUS_CANCELLED => StageError::Cancelled,
            ffi::STATUS_UNIMPLEMENTED => StageError::Unimplemented(message),
            ffi::STATUS_FAILED => StageError::Failed(format!("{who} failed {during}: {message}")),
            ffi::STATUS_PANICKED => {
                StageError::Failed(format!("{who} panicked {during}: {message}"))
            }
            other => StageError::Failed(format!(
                "{who} returned unknown status {other} {during}: {message}"
            )),
        }
    }
}

impl Stage for PluginStage {
    fn info(&self) -> StageInfo {
        self.info.clone()
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        ctx.check_cancelled()?;
        let context = self.context(ctx.cache)?;
        let state_bytes = codec::encode_state(state);
        let params_bytes = codec::encode_params(params);
        // A local: its storage, which `progress_user` points to, lasts until
        // the end of this function, past the call.
        let sink = ProgressSink {
            ctx: Mutex::new(&*ctx),
        };
        let host = Host {
            struct_size: size_of::<Host>() as u32,
            cancel_flag: ctx.cancel_flag() as *const AtomicBool as *const u8,
            progress: Some(progress_callback),
            progress_user: &sink as *const ProgressSink as *mut c_void,
        };
        let mut out = Buffer::empty();
        // SAFETY: the function comes from the checked table of a loaded
        // library; every pointer passed lives until it returns.
        let status = unsafe {
            (self.run)(
                self.stage_data,
                context,
                &host,
                state_bytes.as_ptr(),
                state_bytes.len(),
                params_bytes.as_ptr(),
                params_bytes.len(),
                &mut out,
            )
        };
        // SAFETY: `out` is empty or filled by this plugin.
        let answer = unsafe { self.library.take(&mut out) };
        if status == ffi::STATUS_PANICKED {
            // The context may be half-updated: the next call starts afresh.
            *ctx.cache = None;
        }
        if status != ffi::STATUS_OK {
            return Err(self.error(status, &answer, "running"));
        }
        let decoded = if self.info.kind == polycube_pipeline::StageKind::Tetrahedralize {
            codec::decode_tetrahedralize_answer(&answer, &state.mesh)
        } else {
            codec::decode_answer(&answer, &state.mesh)
        };
        let next = decoded.map_err(|e| {
            self.error(
                ffi::STATUS_FAILED,
                e.to_string().as_bytes(),
                "with an invalid answer",
            )
        })?;
        check_answer(self.info.kind, state, next).map_err(|e| {
            self.error(
                ffi::STATUS_FAILED,
                e.to_string().as_bytes(),
                "with an invalid answer",
            )
        })
    }
}

/// Owns a plugin context; destroys it when the cache entry is dropped or replaced.
struct ContextGuard {
    context: *mut c_void,
    stage_data: *mut c_void,
    destroy: DestroyFn,
    /// Dropped after `destroy` ran, so the code stays mapped until then.
    library: Arc<PluginLibrary>,
}

// The ABI lets a context move between threads between calls; the host never
// uses one context from two threads at once (the cache is borrowed mutably).
unsafe impl Send for ContextGuard {}

impl Drop for ContextGuard {
    fn drop(&mut self) {
        // SAFETY: made by this library's `create`, destroyed exactly once.
        unsafe { (self.destroy)(self.stage_data, self.context) };
    }
}

/// What the progress callback reaches: the run's context, behind a lock so
/// plugin threads calling at once take turns.
struct ProgressSink<'a, 'b> {
    ctx: Mutex<&'a RunContext<'b>>,
}

unsafe extern "C" fn progress_callback(
    user: *mut c_void,
    fraction: f64,
    message: *const u8,
    len: usize,
) {
    if user.is_null() {
        return;
    }
    // A panic in the host's progress sink must not unwind through the plugin.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `user` is the ProgressSink of the running call (the ABI
        // allows calls only while `run` has not returned).
        let sink = unsafe { &*(user as *const ProgressSink) };
        let text = if message.is_null() || len == 0 {
            String::new()
        } else {
            // SAFETY: the plugin passes `len` valid bytes.
            String::from_utf8_lossy(unsafe { std::slice::from_raw_parts(message, len) })
                .into_owned()
        };
        let fraction = (fraction.is_finite()).then_some(fraction.clamp(0.0, 1.0));
        if let Ok(ctx) = sink.ctx.lock() {
            ctx.progress(fraction, text);
        }
    }));
}
