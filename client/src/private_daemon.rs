//! The daemon a command starts for itself when no `--server` is given. Only
//! this user may use it: it listens on a Unix socket in a fresh directory of
//! mode 0700 and requires a token made for this launch, handed over in a file
//! of mode 0600 in that directory. (Without Unix sockets it listens on a
//! loopback port, where the token alone keeps other local users out.)

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::Context;

use crate::connect::Target;
use crate::exit::{CONNECTION, Failure};

/// A daemon started for one command, stopped when dropped.
pub struct PrivateDaemon {
    child: Child,
    /// How to reach it.
    pub target: Target,
    _dir: PrivateDir,
}

impl PrivateDaemon {
    /// Starts `polycubed` (the binary next to this one, or `POLYCUBED`) with
    /// `plugins` loaded, logging warnings only unless `RUST_LOG` says more.
    pub fn start(plugins: &[PathBuf]) -> anyhow::Result<Self> {
        let dir = PrivateDir::create()?;
        let token = random_token()?;
        let token_file = dir.0.join("token");
        write_private(&token_file, format!("{token}\n").as_bytes())
            .with_context(|| format!("writing {}", token_file.display()))?;
        let exe = daemon_binary()?;
        let mut cmd = Command::new(&exe);
        cmd.arg("--listen")
            .arg(listen_address(&dir.0))
            .arg("--token-file")
            .arg(&token_file)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        for p in plugins {
            cmd.arg("--plugin").arg(p);
        }
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "warn");
        }
        let mut child = cmd.spawn().map_err(|e| {
            Failure::new(
                CONNECTION,
                format!("cannot start the private daemon {}: {e}", exe.display()),
            )
        })?;
        let stdout = child.stdout.take().context("daemon stdout")?;
        let mut line = String::new();
        let read = BufReader::new(stdout).read_line(&mut line);
        let url = line.trim().rsplit(' ').next().unwrap_or("").to_string();
        if read.is_err() || !(url.starts_with("unix:") || url.starts_with("http")) {
            let _ = child.kill();
            let _ = child.wait();
            return Err(Failure::new(
                CONNECTION,
                format!("the private daemon {} did not start", exe.display()),
            )
            .into());
        }
        Ok(PrivateDaemon {
            child,
            target: Target {
                url,
                token: Some(token),
                tls_ca: None,
                insecure_token: false,
            },
            _dir: dir,
        })
    }
}

impl Drop for PrivateDaemon {
    fn drop(&mut self) {
        // It holds nothing worth saving (no state dir), so a hard stop is fine.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[cfg(unix)]
fn listen_address(dir: &Path) -> String {
    format!("unix:{}", dir.join("polycubed.sock").display())
}

#[cfg(not(unix))]
fn listen_address(_: &Path) -> String {
    "127.0.0.1:0".into()
}

/// A directory only this user can enter, removed when dropped.
struct PrivateDir(PathBuf);

impl PrivateDir {
    /// A new directory under the temporary directory. Created, not reused:
    /// a name someone else made first is an error, never a directory we trust.
    fn create() -> anyhow::Result<Self> {
        let base = std::env::temp_dir();
        let name = format!("polycube-{}-{}", std::process::id(), &random_token()?[..12]);
        let dir = base.join(name);
        create_private_dir(&dir)
            .with_context(|| format!("creating the private directory {}", dir.display()))?;
        Ok(PrivateDir(dir))
    }
}

impl Drop for PrivateDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(unix)]
fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    std::fs::DirBuilder::new().mode(0o700).create(dir)
}

#[cfg(not(unix))]
fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir(dir)
}

/// Writes a new file of mode 0600.
fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
    options.open(path)?.write_all(bytes)
}

/// 32 random bytes from the system (`/dev/urandom`: the private daemon
/// listens on a Unix socket, so this is a Unix system), in hex.
fn random_token() -> anyhow::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 32];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| anyhow::anyhow!("no system randomness (/dev/urandom): {e}"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// `polycubed` beside the running `polycube`, else `POLYCUBED`, else `PATH`.
fn daemon_binary() -> anyhow::Result<PathBuf> {
    if let Some(p) = std::env::var_os("POLYCUBED") {
        return Ok(PathBuf::from(p));
    }
    let name = format!("polycubed{}", std::env::consts::EXE_SUFFIX);
    let me = std::env::current_exe().ok();
    if let Some(dir) = me.as_deref().and_then(Path::parent) {
        let candidate = dir.join(&name);
        if candidate.exists() {
            return Ok(candidate);
        }
        // `cargo test` runs binaries from target/debug/deps.
        if let Some(up) = dir.parent().map(|d| d.join(&name)).filter(|c| c.exists()) {
            return Ok(up);
        }
    }
    Ok(PathBuf::from(name))
}

#[cfg(all(test, unix))]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    #[test]
    fn the_directory_and_the_token_file_are_the_owners_alone() {
        let dir = PrivateDir::create().unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&dir.0), 0o700);
        let f = dir.0.join("token");
        write_private(&f, b"t").unwrap();
        assert_eq!(mode(&f), 0o600);
        assert!(
            write_private(&f, b"u").is_err(),
            "an existing file is not reused"
        );
        let path = dir.0.clone();
        drop(dir);
        assert!(!path.exists());
        let (a, b) = (random_token().unwrap(), random_token().unwrap());
        assert_eq!(a.len(), 64);
        assert_ne!(a, b);
    }
}
