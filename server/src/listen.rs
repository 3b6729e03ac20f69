//! Where the daemon listens: a TCP address, or `unix:PATH`, a Unix domain
//! socket. On a socket the file system decides who may connect, so the
//! socket file is created with mode 0600 (owner only) and removed at exit.

use std::fmt;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::str::FromStr;

/// The `--listen` address.
#[derive(Debug, Clone)]
pub enum Listen {
    /// A TCP address; port 0 picks a free port.
    Tcp(SocketAddr),
    /// A Unix domain socket at this path.
    Unix(PathBuf),
}

impl FromStr for Listen {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(path) = s.strip_prefix("unix:") {
            if path.is_empty() {
                return Err(
                    "unix: needs a socket path, e.g. unix:/run/polycube/polycubed.sock".into(),
                );
            }
            return Ok(Listen::Unix(PathBuf::from(path)));
        }
        s.parse().map(Listen::Tcp).map_err(|e| {
            format!("{s:?} is neither HOST:PORT (e.g. 127.0.0.1:50051) nor unix:PATH: {e}")
        })
    }
}

impl fmt::Display for Listen {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Listen::Tcp(a) => write!(f, "{a}"),
            Listen::Unix(p) => write!(f, "unix:{}", p.display()),
        }
    }
}

#[cfg(unix)]
pub use unix::bind_unix;

#[cfg(unix)]
mod unix {
    use std::os::unix::fs::{FileTypeExt, PermissionsExt};
    use std::path::{Path, PathBuf};

    use tokio::net::UnixListener;

    use crate::error::ServerError;

    /// The socket file, removed when dropped (the daemon stops).
    #[derive(Debug)]
    pub struct SocketFile(PathBuf);

    impl Drop for SocketFile {
        fn drop(&mut self) {
            let ours = std::fs::symlink_metadata(&self.0).is_ok_and(|m| m.file_type().is_socket());
            if ours {
                let _ = std::fs::remove_file(&self.0);
            }
        }
    }

    /// Binds a socket at `path` that only this user can connect to. A socket
    /// file nobody answers on (left by a daemon that died) is replaced; any
    /// other file there is refused rather than deleted.
    pub fn bind_unix(path: &Path) -> Result<(UnixListener, SocketFile), ServerError> {
        let taken = |why| ServerError::SocketTaken {
            path: path.to_path_buf(),
            why,
        };
        if let Ok(meta) = std::fs::symlink_metadata(path) {
            if !meta.file_type().is_socket() {
                return Err(taken("the path exists and is not a socket"));
            }
            if std::os::unix::net::UnixStream::connect(path).is_ok() {
                return Err(taken("another daemon is listening there"));
            }
            std::fs::remove_file(path).map_err(|source| ServerError::StaleSocket {
                path: path.to_path_buf(),
                source,
            })?;
        }
        // The socket takes its mode from the umask at bind time; a strict
        // umask leaves no moment in which another user could connect.
        // SAFETY: umask only swaps the process's file mode mask; no file is
        // being created by another thread at start-up.
        let old = unsafe { libc::umask(0o177) };
        let bound = UnixListener::bind(path);
        // SAFETY: as above, restoring the previous mask.
        unsafe { libc::umask(old) };
        let listener = bound.map_err(|source| ServerError::Bind {
            path: path.to_path_buf(),
            source,
        })?;
        let file = SocketFile(path.to_path_buf());
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(
            |source| ServerError::SocketMode {
                path: path.to_path_buf(),
                source,
            },
        )?;
        Ok((listener, file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tcp_and_unix_addresses_parse_and_others_are_refused() {
        assert!(matches!("127.0.0.1:0".parse(), Ok(Listen::Tcp(_))));
        assert!(matches!("[::1]:50051".parse(), Ok(Listen::Tcp(_))));
        match "unix:/tmp/x.sock".parse::<Listen>() {
            Ok(Listen::Unix(p)) => assert_eq!(p, PathBuf::from("/tmp/x.sock")),
            other => panic!("{other:?}"),
        }
        assert!(
            "unix:"
                .parse::<Listen>()
                .unwrap_err()
                .contains("socket path")
        );
        assert!(
            "localhost"
                .parse::<Listen>()
                .unwrap_err()
                .contains("unix:PATH")
        );
    }

    #[cfg(unix)]
    #[test]
    fn the_socket_is_owner_only_and_a_stale_one_is_replaced_but_a_file_is_not() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("polycubed-listen-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.sock");
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let (listener, file) = bind_unix(&path).unwrap();
            let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
            assert!(
                bind_unix(&path)
                    .unwrap_err()
                    .to_string()
                    .contains("another daemon")
            );
            // A socket left behind without a listener (SocketFile not dropped).
            drop(listener);
            std::mem::forget(file);
            let (_l, _f) = bind_unix(&path).expect("a stale socket is replaced");
        });
        let plain = dir.join("plain");
        std::fs::write(&plain, "keep me").unwrap();
        rt.block_on(async {
            assert!(
                bind_unix(&plain)
                    .unwrap_err()
                    .to_string()
                    .contains("not a socket")
            );
        });
        assert_eq!(std::fs::read_to_string(&plain).unwrap(), "keep me");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
