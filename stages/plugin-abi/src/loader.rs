//! The host side of loading: opens the library, finds the one entry symbol,
//! and checks the table it returns before trusting any of it (version and
//! struct sizes first, then every pointer, string and kind).

use std::collections::HashSet;
use std::ffi::{CStr, c_char, c_void};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use libloading::Library;
use polycube_pipeline::{Stage, StageKind};

use crate::error::PluginError;
use crate::ffi::{
    self, CreateFn, DestroyFn, EntryFn, FreeBufferFn, PluginTable, RunFn, StageEntry,
};
use crate::host_stage::PluginStage;

/// More stages than any real plugin has: a larger count means a corrupt table.
pub const MAX_STAGES: u32 = 1024;

/// Loads the plugin at `path` and returns one [`Stage`] per implementation it
/// exports, each reporting `Origin::Plugin(path)`. The library stays loaded
/// while any of them (or a context one of them created) is alive.
///
/// Loading runs the library's initialisers: load only plugins you trust.
pub fn load_plugin(path: &Path) -> Result<Vec<Arc<dyn Stage>>, PluginError> {
    Ok(load_plugin_stages(path)?
        .into_iter()
        .map(|s| s as Arc<dyn Stage>)
        .collect())
}

/// [`load_plugin`] with the concrete stage type.
pub fn load_plugin_stages(path: &Path) -> Result<Vec<Arc<PluginStage>>, PluginError> {
    require_regular_file(path)?;
    // SAFETY: opening a library runs its initialisers; plugins are trusted
    // code by definition (documented above).
    let library = unsafe { Library::new(path) }.map_err(|source| PluginError::Open {
        path: path.into(),
        source,
    })?;
    // SAFETY: the symbol's type is fixed by the ABI; a plugin exporting the
    // name with another type breaks the ABI contract itself.
    let entry: EntryFn =
        match unsafe { library.get::<EntryFn>(ffi::ENTRY_SYMBOL.to_bytes_with_nul()) } {
            Ok(symbol) => *symbol,
            Err(e) => {
                return Err(PluginError::MissingEntry {
                    path: path.into(),
                    symbol: "polycube_plugin_entry",
                    detail: e.to_string(),
                });
            }
        };
    // SAFETY: calling the entry is what the ABI defines; it returns a table
    // valid while the library is loaded, or null.
    let table = unsafe { entry() };
    // SAFETY: the table comes from the library, which the stages keep loaded.
    unsafe { stages_from_table(path, table, Some(library)) }
}

/// Refuses anything but a regular file (after following symbolic links)
/// before the dynamic loader opens it: it would wait for ever on a FIFO.
fn require_regular_file(path: &Path) -> Result<(), PluginError> {
    let what = match std::fs::metadata(path) {
        Ok(m) if m.is_file() => return Ok(()),
        Ok(m) if m.is_dir() => "it is a directory".to_string(),
        Ok(_) => "it is not a regular file (a device, FIFO or socket)".to_string(),
        Err(e) => e.to_string(),
    };
    Err(PluginError::NotAFile {
        path: path.into(),
        what,
    })
}

/// Checks `table` and wraps its stages, sharing `library` among them.
///
/// # Safety
/// As for [`read_table`], and `table` must stay valid while `library` (or,
/// when `None`, this process) is loaded.
pub(crate) unsafe fn stages_from_table(
    path: &Path,
    table: *const PluginTable,
    library: Option<Library>,
) -> Result<Vec<Arc<PluginStage>>, PluginError> {
    // SAFETY: per this function's contract; checked field by field before use.
    let contents = unsafe { read_table(path, table) }?;
    let origin = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let library = Arc::new(PluginLibrary {
        path: origin,
        free_buffer: contents.free_buffer,
        _library: library,
    });
    Ok(contents
        .stages
        .into_iter()
        .map(|d| Arc::new(PluginStage::new(library.clone(), d)))
        .collect())
}

/// A loaded plugin library, shared by its stages and their contexts: the
/// library is unloaded when the last of them is dropped.
pub struct PluginLibrary {
    pub(crate) path: PathBuf,
    pub(crate) free_buffer: FreeBufferFn,
    /// Dropped last (fields drop in order), after nothing can call into it.
    /// `None` for a table compiled into this process (tests of the ABI itself).
    pub(crate) _library: Option<Library>,
}

impl PluginLibrary {
    /// The plugin file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Copies a buffer the plugin returned and frees it through the plugin.
    ///
    /// # Safety
    /// `buffer` must be empty or have been filled by this plugin.
    pub(crate) unsafe fn take(&self, buffer: &mut ffi::Buffer) -> Vec<u8> {
        if buffer.data.is_null() {
            return Vec::new();
        }
        // SAFETY: the plugin filled `buffer` with `len` valid bytes.
        let copy = unsafe { std::slice::from_raw_parts(buffer.data, buffer.len) }.to_vec();
        // SAFETY: handing the plugin's own allocation back, once.
        unsafe { (self.free_buffer)(buffer.data, buffer.len) };
        *buffer = ffi::Buffer::empty();
        copy
    }
}

/// What a valid table holds, copied out of it.
pub(crate) struct TableContents {
    pub(crate) free_buffer: FreeBufferFn,
    pub(crate) stages: Vec<StageDescription>,
}

/// One stage entry, checked.
pub(crate) struct StageDescription {
    pub(crate) kind: StageKind,
    pub(crate) name: String,
    pub(crate) version: String,
    pub(crate) stage_data: *mut c_void,
    pub(crate) create: CreateFn,
    pub(crate) run: RunFn,
    pub(crate) destroy: DestroyFn,
}

/// Checks and copies a plugin table.
///
/// # Safety
/// `table` must be null or point to memory readable as the ABI version and
/// struct size fields; the rest is read only once those match this ABI.
pub(crate) unsafe fn read_table(
    path: &Path,
    table: *const PluginTable,
) -> Result<TableContents, PluginError> {
    let null = |what: &str| PluginError::NullPointer {
        path: path.into(),
        what: what.to_string(),
    };
    if table.is_null() {
        return Err(PluginError::NullTable { path: path.into() });
    }
    if !table.is_aligned() {
        return Err(null("the plugin table (misaligned)"));
    }
    // Only the first two fields are the same in every ABI version: read the
    // version before interpreting anything else.
    // SAFETY: per this function's contract.
    let version = unsafe { (*table).abi_version };
    if version != ffi::ABI_VERSION {
        return Err(PluginError::AbiVersion {
            path: path.into(),
            found: version,
            expected: ffi::ABI_VERSION,
        });
    }
    // SAFETY: as above.
    let struct_size = unsafe { (*table).struct_size };
    let size_error = |what, found, expected| PluginError::StructSize {
        path: path.into(),
        what,
        found,
        expected,
        version,
    };
    if struct_size as usize != size_of::<PluginTable>() {
        return Err(size_error(
            "plugin table",
            struct_size,
            size_of::<PluginTable>(),
        ));
    }
    // SAFETY: the version and size match this ABI's table.
    let t = unsafe { &*table };
    if t.stage_struct_size as usize != size_of::<StageEntry>() {
        return Err(size_error(
            "stage entry",
            t.stage_struct_size,
            size_of::<StageEntry>(),
        ));
    }
    if t.stage_count == 0 || t.stage_count > MAX_STAGES {
        return Err(PluginError::StageCount {
            path: path.into(),
            count: t.stage_count,
            max: MAX_STAGES,
        });
    }
    if t.stages.is_null() || !t.stages.is_aligned() {
        return Err(null("the stage list (null or misaligned)"));
    }
    let free_buffer = t.free_buffer.ok_or_else(|| null("free_buffer"))?;
    // SAFETY: non-null, aligned, and the plugin states its length.
    let entries = unsafe { std::slice::from_raw_parts(t.stages, t.stage_count as usize) };
    let mut seen = HashSet::new();
    let mut stages = Vec::with_capacity(entries.len());
    for (index, e) in entries.iter().enumerate() {
        // SAFETY: the strings are NUL-terminated per the ABI (null is checked).
        let name = unsafe { c_string(path, e.name, || format!("stage {index}: name")) }?;
        let label = format!("stage {index} ({name:?})");
        // SAFETY: as above.
        let kind_text = unsafe { c_string(path, e.kind, || format!("{label}: kind")) }?;
        // SAFETY: as above.
        let version = unsafe { c_string(path, e.version, || format!("{label}: version")) }?;
        let kind = StageKind::from_name(&kind_text).ok_or_else(|| PluginError::UnknownKind {
            path: path.into(),
            index,
            name: name.clone(),
            kind: kind_text.clone(),
            known: StageKind::ALL.map(StageKind::name).join(", "),
        })?;
        let create = e.create.ok_or_else(|| null(&format!("{label}: create")))?;
        let run = e.run.ok_or_else(|| null(&format!("{label}: run")))?;
        let destroy = e
            .destroy
            .ok_or_else(|| null(&format!("{label}: destroy")))?;
        if !seen.insert((kind, name.clone())) {
            return Err(PluginError::DuplicateName {
                path: path.into(),
                kind: kind.name(),
                name,
            });
        }
        stages.push(StageDescription {
            kind,
            name,
            version,
            stage_data: e.stage_data,
            create,
            run,
            destroy,
        });
    }
    Ok(TableContents {
        free_buffer,
        stages,
    })
}

/// A non-empty UTF-8 C string from the table.
///
/// # Safety
/// `p` must be null or point to a NUL-terminated string.
unsafe fn c_string(
    path: &Path,
    p: *const c_char,
    what: impl Fn() -> String,
) -> Result<String, PluginError> {
    if p.is_null() {
        return Err(PluginError::NullPointer {
            path: path.into(),
            what: what(),
        });
    }
    // SAFETY: per this function's contract.
    let text = unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| PluginError::InvalidString {
            path: path.into(),
            what: what(),
            problem: "is not valid UTF-8",
        })?;
    if text.is_empty() {
        return Err(PluginError::InvalidString {
            path: path.into(),
            what: what(),
            problem: "is empty",
        });
    }
    Ok(text.to_string())
}
