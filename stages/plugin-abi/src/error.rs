//! Why a plugin file was refused. Every message names the file and what is
//! wrong with it, so a user can act on it without reading the code.

use std::path::PathBuf;

/// A plugin that could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum PluginError {
    /// The file does not exist, is not a shared library, or its dependencies are missing.
    #[error("cannot load plugin {}: {source}", path.display())]
    Open {
        /// The plugin file.
        path: PathBuf,
        /// What the dynamic loader said.
        source: libloading::Error,
    },
    /// The path is not a regular file (a directory, device, FIFO, ...):
    /// handing one to the dynamic loader could block or read without end.
    #[error("cannot load plugin {}: {what}", path.display())]
    NotAFile {
        /// The plugin path.
        path: PathBuf,
        /// What it is instead, or why it could not be examined.
        what: String,
    },
    /// The library does not export the entry symbol.
    #[error(
        "{} is not a polycube plugin: it exports no symbol `{symbol}` ({detail})",
        path.display()
    )]
    MissingEntry {
        /// The plugin file.
        path: PathBuf,
        /// The symbol looked for.
        symbol: &'static str,
        /// What the dynamic loader said.
        detail: String,
    },
    /// The entry returned a null table: the plugin failed to start.
    #[error("plugin {}: its entry point returned no table (the plugin failed to initialise)", path.display())]
    NullTable {
        /// The plugin file.
        path: PathBuf,
    },
    /// The plugin was built for another ABI version.
    #[error(
        "plugin {} was built for plugin ABI version {found}, but this program speaks version {expected}: \
         rebuild the plugin against polycube-plugin-abi with ABI version {expected}",
        path.display()
    )]
    AbiVersion {
        /// The plugin file.
        path: PathBuf,
        /// The version in the plugin's table.
        found: u32,
        /// The version this host speaks.
        expected: u32,
    },
    /// A struct of the table has the wrong size for this ABI version.
    #[error(
        "plugin {}: its {what} is {found} bytes, but ABI version {version} defines it as {expected} bytes \
         (the plugin was built from a different definition of the ABI)",
        path.display()
    )]
    StructSize {
        /// The plugin file.
        path: PathBuf,
        /// Which struct.
        what: &'static str,
        /// Its size in the plugin.
        found: u32,
        /// Its size here.
        expected: usize,
        /// The ABI version both claim.
        version: u32,
    },
    /// A pointer the ABI requires is null.
    #[error("plugin {}: {what} is a null pointer", path.display())]
    NullPointer {
        /// The plugin file.
        path: PathBuf,
        /// Which pointer.
        what: String,
    },
    /// A string is not UTF-8 or is empty.
    #[error("plugin {}: {what} {problem}", path.display())]
    InvalidString {
        /// The plugin file.
        path: PathBuf,
        /// Which string.
        what: String,
        /// What is wrong with it.
        problem: &'static str,
    },
    /// The table lists no stage, or implausibly many.
    #[error("plugin {}: its table lists {count} stages (expected 1 to {max})", path.display())]
    StageCount {
        /// The plugin file.
        path: PathBuf,
        /// The count in the table.
        count: u32,
        /// The most this host accepts.
        max: u32,
    },
    /// A stage names a kind this host does not know.
    #[error(
        "plugin {}: stage {index} ({name:?}) has unknown kind {kind:?} (known kinds: {known})",
        path.display()
    )]
    UnknownKind {
        /// The plugin file.
        path: PathBuf,
        /// Position in the table.
        index: usize,
        /// The stage's name.
        name: String,
        /// The kind it gave.
        kind: String,
        /// The kinds this host knows, comma-separated.
        known: String,
    },
    /// Two stages of one kind share a name.
    #[error("plugin {}: it lists two implementations of stage {kind} named {name:?}", path.display())]
    DuplicateName {
        /// The plugin file.
        path: PathBuf,
        /// The stage kind.
        kind: &'static str,
        /// The shared name.
        name: String,
    },
}
