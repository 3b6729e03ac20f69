//! The plugin side: turns ordinary [`Stage`] implementations into the
//! exported table, so a plugin author writes the same code as for a built-in
//! stage. Every entry point catches panics: an unwind never crosses the C
//! boundary, it becomes [`ffi::STATUS_PANICKED`] and a message.

use std::any::Any;
use std::ffi::{CString, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use polycube_mesh::PreparedMesh;
use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, Stage, StageCache, StageError, StageInfo,
    StageKind,
};

use crate::codec;
use crate::ffi::{self, Buffer, Host, PluginTable, StageEntry};

/// Exports the plugin's stages under [`ffi::ENTRY_SYMBOL`].
///
/// The argument is an expression evaluating to a function (or closure
/// without captures) `fn() -> Vec<Box<dyn Stage>>`; it runs once, on the
/// first call of the entry point. Use it once per cdylib crate:
///
/// ```ignore
/// polycube_plugin_abi::export_plugin!(|| vec![Box::new(MyStage) as Box<dyn polycube_pipeline::Stage>]);
/// ```
#[macro_export]
macro_rules! export_plugin {
    ($make:expr) => {
        /// The plugin entry point: returns the stage table (see `polycube_plugin_abi::ffi`).
        #[unsafe(no_mangle)]
        pub extern "C" fn polycube_plugin_entry() -> *const $crate::ffi::PluginTable {
            static PLUGIN: ::std::sync::OnceLock<
                ::core::option::Option<$crate::export::ExportedPlugin>,
            > = ::std::sync::OnceLock::new();
            $crate::export::entry(&PLUGIN, $make)
        }
    };
}

/// A stage made from a plain function, for plugins that keep no context and
/// neither poll cancellation nor report progress.
pub struct FnStage {
    info: StageInfo,
    run: fn(PipelineState, &Params) -> Result<PipelineState, StageError>,
}

impl FnStage {
    /// The stage `name` of `kind`, version `version`, computed by `run`.
    pub fn new(
        kind: StageKind,
        name: &str,
        version: &str,
        run: fn(PipelineState, &Params) -> Result<PipelineState, StageError>,
    ) -> Self {
        let info = StageInfo {
            kind,
            name: name.to_string(),
            version: version.to_string(),
            // The host replaces this with the library's path when it loads it.
            origin: polycube_pipeline::Origin::Plugin(String::new()),
        };
        FnStage { info, run }
    }
}

impl Stage for FnStage {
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
        (self.run)(state.clone(), params)
    }
}

/// The table and everything it points to, built once per loaded library.
#[doc(hidden)]
pub struct ExportedPlugin {
    table: PluginTable,
    _entries: Box<[StageEntry]>,
    _slots: Box<[Slot]>,
}

// The raw pointers point into the boxes owned alongside them, which are never
// mutated after construction; the stages themselves are Send + Sync.
unsafe impl Send for ExportedPlugin {}
unsafe impl Sync for ExportedPlugin {}

/// One exported stage with the C strings its entry points to.
struct Slot {
    stage: Box<dyn Stage>,
    kind: CString,
    name: CString,
    version: CString,
}

impl ExportedPlugin {
    fn new(stages: Vec<Box<dyn Stage>>) -> Option<Self> {
        let mut slots = Vec::with_capacity(stages.len());
        for stage in stages {
            let info = stage.info();
            let (Ok(name), Ok(version)) = (CString::new(info.name), CString::new(info.version))
            else {
                return None;
            };
            let kind = CString::new(info.kind.name()).ok()?;
            slots.push(Slot {
                stage,
                kind,
                name,
                version,
            });
        }
        let slots = slots.into_boxed_slice();
        let entries: Box<[StageEntry]> = slots
            .iter()
            .map(|slot| StageEntry {
                kind: slot.kind.as_ptr(),
                name: slot.name.as_ptr(),
                version: slot.version.as_ptr(),
                stage_data: slot as *const Slot as *mut c_void,
                create: Some(create_entry),
                run: Some(run_entry),
                destroy: Some(destroy_entry),
            })
            .collect();
        let table = PluginTable {
            abi_version: ffi::ABI_VERSION,
            struct_size: size_of::<PluginTable>() as u32,
            stage_struct_size: size_of::<StageEntry>() as u32,
            stage_count: u32::try_from(entries.len()).ok()?,
            stages: entries.as_ptr(),
            free_buffer: Some(free_buffer_entry),
        };
        Some(ExportedPlugin {
            table,
            _entries: entries,
            _slots: slots,
        })
    }
}

/// The body of the entry point [`export_plugin!`] generates: builds the table
/// on the first call, returns null if building it failed or panicked.
#[doc(hidden)]
pub fn entry(
    cell: &'static OnceLock<Option<ExportedPlugin>>,
    make: fn() -> Vec<Box<dyn Stage>>,
) -> *const PluginTable {
    let built = catch_unwind(AssertUnwindSafe(|| {
        cell.get_or_init(|| {
            record_panic_locations();
            catch_unwind(AssertUnwindSafe(|| ExportedPlugin::new(make())))
                .ok()
                .flatten()
        })
    }));
    match built {
        Ok(Some(plugin)) => &plugin.table,
        _ => ptr::null(),
    }
}

/// The per-mesh context behind the opaque pointer `create` returns.
struct Context {
    /// The stage's own cache, exactly what a built-in gets in `RunContext::cache`.
    cache: StageCache,
    /// The last mesh decoded, with its message: consecutive calls on one mesh
    /// (rounding steps) then skip rebuilding connectivity and topology.
    mesh: Option<(polycube_convert::pb::PreparedMesh, Arc<PreparedMesh>)>,
}

unsafe extern "C" fn create_entry(
    _stage_data: *mut c_void,
    context_out: *mut *mut c_void,
    error_out: *mut Buffer,
) -> i32 {
    let made = catch_unwind(|| {
        Box::into_raw(Box::new(Context {
            cache: None,
            mesh: None,
        }))
    });
    match made {
        Ok(context) if !context_out.is_null() => {
            // SAFETY: the host passes a valid place for the pointer (checked non-null).
            unsafe { *context_out = context.cast() };
            ffi::STATUS_OK
        }
        Ok(context) => {
            // SAFETY: just made by Box::into_raw.
            drop(unsafe { Box::from_raw(context) });
            // SAFETY: error_out is null or valid, per the ABI.
            unsafe { write_buffer(error_out, b"create: null context_out".to_vec()) };
            ffi::STATUS_FAILED
        }
        Err(payload) => {
            // SAFETY: as above.
            unsafe { write_buffer(error_out, panic_report(payload.as_ref()).into_bytes()) };
            ffi::STATUS_PANICKED
        }
    }
}

unsafe extern "C" fn destroy_entry(_stage_data: *mut c_void, context: *mut c_void) {
    if context.is_null() {
        return;
    }
    // A panicking Drop of the stage's cache must not unwind into the host.
    // SAFETY: `context` was made by create_entry and is destroyed once.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        drop(unsafe { Box::from_raw(context.cast::<Context>()) })
    }));
}

unsafe extern "C" fn free_buffer_entry(data: *mut u8, len: usize) {
    if !data.is_null() {
        // SAFETY: every buffer handed out is a boxed slice of exactly `len` bytes.
        drop(unsafe { Box::from_raw(ptr::slice_from_raw_parts_mut(data, len)) });
    }
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn run_entry(
    stage_data: *mut c_void,
    context: *mut c_void,
    host: *const Host,
    state: *const u8,
    state_len: usize,
    params: *const u8,
    params_len: usize,
    out: *mut Buffer,
) -> i32 {
    if stage_data.is_null() || context.is_null() || host.is_null() || out.is_null() {
        // SAFETY: out is null (ignored) or valid.
        unsafe {
            write_buffer(
                out,
                b"run: null stage, context, host or output pointer".to_vec(),
            )
        };
        return ffi::STATUS_FAILED;
    }
    // SAFETY: stage_data is the Slot this entry was built with; context was
    // made by create_entry and the host never uses one context concurrently.
    let (slot, context) = unsafe {
        (
            &*(stage_data as *const Slot),
            &mut *(context as *mut Context),
        )
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the host lends these buffers and the host struct for the call.
        let (state, params, host) =
            unsafe { (bytes(state, state_len), bytes(params, params_len), &*host) };
        run_decoded(slot, context, host, state, params)
    }));
    let (status, message) = match outcome {
        Ok(Ok(answer)) => (ffi::STATUS_OK, answer),
        Ok(Err(e)) => (status_of(&e), error_message(e).into_bytes()),
        Err(payload) => {
            // The stage's cache may be half-updated: never let it see it again.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                context.cache = None;
                context.mesh = None;
            }));
            (
                ffi::STATUS_PANICKED,
                panic_report(payload.as_ref()).into_bytes(),
            )
        }
    };
    // SAFETY: out was checked non-null; the host passes a valid Buffer.
    unsafe { write_buffer(out, message) };
    status
}

/// Decodes, runs the stage through an ordinary `RunContext` and encodes the
/// answer without the mesh, which the host keeps (with it, when a
/// tetrahedralize stage made a new one).
fn run_decoded(
    slot: &Slot,
    context: &mut Context,
    host: &Host,
    state: &[u8],
    params: &[u8],
) -> Result<Vec<u8>, StageError> {
    if (host.struct_size as usize) < size_of::<Host>() || host.cancel_flag.is_null() {
        return Err(StageError::Failed(
            "the host passed an incompatible host struct".into(),
        ));
    }
    let params = codec::decode_params(params).map_err(|e| StageError::Failed(e.to_string()))?;
    let state = codec::decode_state_reusing(state, &mut context.mesh)
        .map_err(|e| StageError::Failed(e.to_string()))?;
    // SAFETY: the ABI makes cancel_flag a live AtomicBool for the whole call;
    // AtomicBool has the size and alignment of a byte.
    let cancelled = unsafe { &*(host.cancel_flag as *const AtomicBool) };
    let sink = HostProgress(host);
    let progress = move |p: Progress| sink.send(p);
    let mut ctx = RunContext::new(cancelled, &progress, &mut context.cache);
    let next = slot.stage.run(&state, &params, &mut ctx)?;
    if cancelled.load(Ordering::Relaxed) {
        return Err(StageError::Cancelled);
    }
    // A tetrahedralizer's answer is its new mesh; any other stage's mesh is
    // the host's already.
    if slot.stage.info().kind == StageKind::Tetrahedralize && !Arc::ptr_eq(&next.mesh, &state.mesh)
    {
        Ok(codec::encode_state(&next))
    } else {
        Ok(codec::encode_state_without_mesh(&next))
    }
}

/// The host's progress callback, shareable with the stage's worker threads.
struct HostProgress<'a>(&'a Host);

// The ABI lets the callback be called from any thread during `run`.
unsafe impl Sync for HostProgress<'_> {}
unsafe impl Send for HostProgress<'_> {}

impl HostProgress<'_> {
    fn send(&self, p: Progress) {
        if let Some(callback) = self.0.progress {
            let fraction = p.fraction.unwrap_or(f64::NAN);
            // SAFETY: the host's callback and user pointer are valid during run.
            unsafe {
                callback(
                    self.0.progress_user,
                    fraction,
                    p.message.as_ptr(),
                    p.message.len(),
                )
            };
        }
    }
}

/// The status code of a stage error.
pub fn status_of(e: &StageError) -> i32 {
    match e {
        StageError::Precondition(_) => ffi::STATUS_PRECONDITION,
        StageError::InvalidParameter(_) => ffi::STATUS_INVALID_PARAMETER,
        StageError::Cancelled => ffi::STATUS_CANCELLED,
        StageError::Unimplemented(_) => ffi::STATUS_UNIMPLEMENTED,
        // ABI 1 has no code of its own for an unusable result: it crosses
        // as a failure whose message names stage, cause and count.
        StageError::Failed(_) | StageError::Unusable { .. } => ffi::STATUS_FAILED,
    }
}

/// The message of a stage error without the prefix its Display adds, so the
/// host rebuilds the same error from status and message.
fn error_message(e: StageError) -> String {
    match e {
        StageError::Precondition(p) => p.to_string(),
        StageError::InvalidParameter(p) => p.to_string(),
        StageError::Unimplemented(m) | StageError::Failed(m) => m,
        StageError::Cancelled => String::new(),
        unusable @ StageError::Unusable { .. } => unusable.to_string(),
    }
}

thread_local! {
    /// Where the last panic on this thread happened, for the error message.
    static PANIC_LOCATION: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// Chains a panic hook that remembers each panic's location, so the error
/// the host gets says where the plugin panicked. The hook belongs to the
/// plugin's own copy of std (a cdylib links its own), not to the host's.
fn record_panic_locations() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if let Some(l) = info.location() {
            let at = format!("{}:{}:{}", l.file(), l.line(), l.column());
            let _ = PANIC_LOCATION.try_with(|p| *p.borrow_mut() = Some(at));
        }
        previous(info);
    }));
}

/// The message and location of a caught panic.
fn panic_report(payload: &(dyn Any + Send)) -> String {
    let message = panic_message(payload);
    match PANIC_LOCATION
        .try_with(|p| p.borrow_mut().take())
        .ok()
        .flatten()
    {
        Some(at) => format!("{message} (at {at})"),
        None => message,
    }
}

/// The text of a panic payload (`panic!` with a literal or a format string).
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".to_string()
    }
}

/// A borrowed view of a host buffer (null with length 0 is the empty slice).
///
/// # Safety
/// `data` must be valid for `len` bytes or null with `len == 0`.
unsafe fn bytes<'a>(data: *const u8, len: usize) -> &'a [u8] {
    if data.is_null() || len == 0 {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(data, len) }
    }
}

/// Hands `content` to the host through `out`, to come back via free_buffer.
///
/// # Safety
/// `out` must be null or point to a writable Buffer.
unsafe fn write_buffer(out: *mut Buffer, content: Vec<u8>) {
    if out.is_null() {
        return;
    }
    let len = content.len();
    let data = if len == 0 {
        ptr::null_mut()
    } else {
        Box::into_raw(content.into_boxed_slice()).cast::<u8>()
    };
    // SAFETY: checked non-null; the caller guarantees it is writable.
    unsafe { *out = Buffer { data, len } };
}
