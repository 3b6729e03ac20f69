//! The daemon's own errors outside gRPC calls: its set-up from the flags
//! (token, TLS, directories, who may connect, the socket) and its
//! checkpoints. Calls answer with a `tonic::Status` instead; `main` reports
//! these and exits with code 2.

use std::io;
use std::net::SocketAddr;
use std::path::PathBuf;

/// Why the daemon cannot start as asked, or a checkpoint cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// `--token-file` cannot be read.
    #[error("cannot read token file {}: {source}", path.display())]
    TokenFile {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// `--token-file` holds no token.
    #[error("token file {} is empty", .0.display())]
    EmptyToken(PathBuf),
    /// A `--tls-cert` or `--tls-key` file cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    TlsFile {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// A directory named by `flag` cannot be created, found or examined.
    #[error("{flag} {}: {source}", path.display())]
    Dir {
        /// The flag naming it, e.g. `--state-dir`.
        flag: &'static str,
        /// The directory as given.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// A directory flag names something else.
    #[error("{flag} {} is not a directory", path.display())]
    NotADirectory {
        /// The flag.
        flag: &'static str,
        /// The path as given.
        path: PathBuf,
    },
    /// A directory the daemon trusts could be changed by another user.
    #[error("{flag} {} {why}", path.display())]
    Untrusted {
        /// The flag.
        flag: &'static str,
        /// The directory as given.
        path: PathBuf,
        /// Who else could change it.
        why: Untrusted,
    },
    /// Listening beyond loopback without a token.
    #[error(
        "listening on {0} (beyond loopback) requires --token-file: without one anybody \
         on the network could load meshes, run stages and read the results"
    )]
    OpenBeyondLoopback(SocketAddr),
    /// A token in clear text beyond loopback without `--insecure-token`.
    #[error(
        "listening on {0} (beyond loopback) with a token requires TLS (--tls-cert and \
         --tls-key): over plain HTTP the token can be read off the network; give \
         --insecure-token only if the network itself is private"
    )]
    ClearTokenBeyondLoopback(SocketAddr),
    /// `--allow-plugin-rpc` without `--plugin-dir`.
    #[error(
        "--allow-plugin-rpc needs --plugin-dir DIR: the directory whose libraries clients \
         may load by file name"
    )]
    PluginRpcWithoutDir,
    /// `--plugin-dir` without `--allow-plugin-rpc`.
    #[error(
        "--plugin-dir is only used by the plugin RPCs: give --allow-plugin-rpc too, or load \
         plugins at start with --plugin PATH"
    )]
    PluginDirWithoutRpc,
    /// The Unix socket path holds something the daemon will not replace.
    #[error("cannot listen on unix:{}: {why}", path.display())]
    SocketTaken {
        /// The socket path.
        path: PathBuf,
        /// What is there.
        why: &'static str,
    },
    /// A socket file nobody answers on cannot be removed.
    #[error("cannot remove the stale socket {}: {source}", path.display())]
    StaleSocket {
        /// The socket path.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// Binding the Unix socket failed.
    #[error("cannot listen on unix:{}: {source}", path.display())]
    Bind {
        /// The socket path.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// The socket's mode cannot be set to 0600.
    #[error("cannot restrict the socket {} to its owner: {source}", path.display())]
    SocketMode {
        /// The socket path.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// A checkpoint file cannot be opened or read.
    #[error("{0}")]
    CheckpointIo(#[from] io::Error),
    /// A checkpoint path is a directory, a link or a device.
    #[error("not a regular file")]
    CheckpointNotAFile,
    /// A checkpoint larger than the memory limit lets be resident.
    #[error("{bytes} bytes, more than the --max-memory-mb limit of {} MiB lets be resident", .limit >> 20)]
    CheckpointTooBig {
        /// Its size (or what was read of it).
        bytes: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// A file that does not start with the checkpoint header.
    #[error("not a polycube checkpoint (bad header)")]
    NotACheckpoint,
    /// A checkpoint whose message does not decode.
    #[error("corrupt checkpoint: {0}")]
    CorruptCheckpoint(#[from] prost::DecodeError),
    /// A checkpoint whose state is inconsistent.
    #[error("inconsistent checkpoint: {0}")]
    InconsistentCheckpoint(#[from] polycube_convert::ConversionError),
}

/// Who besides the daemon's user could change a file or directory.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Untrusted {
    /// It belongs to another user (not root).
    #[error("belongs to user {owner}, not to this daemon's user ({me}) or root")]
    Owner {
        /// Its owner's uid.
        owner: u32,
        /// The daemon's effective uid.
        me: u32,
    },
    /// Its group or others may write to it.
    #[error("is writable by group or others (mode {mode:o}): chmod go-w it")]
    Writable {
        /// Its permission bits.
        mode: u32,
    },
}
