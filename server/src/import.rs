//! LoadMesh's reach into the daemon's file system: nothing unless the
//! operator names an `--import-dir`, and then only regular files inside it.
//! A request is checked on its words first (so a path outside is refused
//! without touching it), the file is opened once without blocking (a FIFO
//! cannot hang the call), and the opened handle itself is checked: where it
//! really lives (a symbolic link cannot lead out) and that it is a regular
//! file (not `/dev/zero`). It is then read through the size limit.

use std::fs::File;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

use tonic::Status;

use crate::error::ServerError;
use crate::limits::Limits;

/// The import directory, canonical.
pub struct ImportDir {
    dir: PathBuf,
}

/// LoadMesh without an import directory.
pub fn refused() -> Status {
    Status::permission_denied(
        "LoadMesh reads files on the daemon's machine only inside an --import-dir, and this \
         daemon has none: upload the file instead (polycube load FILE, UploadMesh), or start \
         polycubed with --import-dir DIR",
    )
}

impl ImportDir {
    /// Uses `dir`, which must exist.
    pub fn open(dir: &Path) -> Result<Self, ServerError> {
        let flag = "--import-dir";
        let dir = std::fs::canonicalize(dir).map_err(|source| ServerError::Dir {
            flag,
            path: dir.to_path_buf(),
            source,
        })?;
        if !dir.is_dir() {
            return Err(ServerError::NotADirectory { flag, path: dir });
        }
        Ok(ImportDir { dir })
    }

    /// The bytes of `requested` (absolute, or relative to the import
    /// directory), at most `limits.max_upload_bytes` of them; `reserve` is
    /// told the size before it is read, and again if the file grew.
    pub fn read(
        &self,
        requested: &str,
        limits: &Limits,
        reserve: &mut dyn FnMut(u64) -> Result<(), Status>,
    ) -> Result<Vec<u8>, Status> {
        let outside = || {
            Status::permission_denied(format!(
                "{requested}: outside the daemon's --import-dir; LoadMesh reads only files in it"
            ))
        };
        let path = lexically_inside(&self.dir, requested).ok_or_else(outside)?;
        // Resolving links before opening keeps the open itself inside (a
        // device outside is never opened); the check on the handle below is
        // the one that no rename in between can get past.
        let real = std::fs::canonicalize(&path)
            .map_err(|e| Status::not_found(format!("{requested}: cannot open: {e}")))?;
        if !real.starts_with(&self.dir) {
            return Err(outside());
        }
        let file = open_without_blocking(&real)
            .map_err(|e| Status::invalid_argument(format!("{requested}: cannot open: {e}")))?;
        if opened_path(&file).is_some_and(|p| !p.starts_with(&self.dir)) {
            return Err(outside());
        }
        let meta = file
            .metadata()
            .map_err(|e| Status::invalid_argument(format!("{requested}: cannot examine: {e}")))?;
        if !meta.is_file() {
            return Err(Status::invalid_argument(format!(
                "{requested}: not a regular file (a directory, device, FIFO or socket); LoadMesh \
                 reads regular files only"
            )));
        }
        limits.check_upload(meta.len())?;
        reserve(meta.len())?;
        // The size said is not trusted: the file may grow while it is read.
        let mut bytes = Vec::new();
        file.take(limits.max_upload_bytes + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| Status::invalid_argument(format!("{requested}: cannot read: {e}")))?;
        limits.check_upload(bytes.len() as u64)?;
        reserve(bytes.len() as u64)?;
        Ok(bytes)
    }
}

/// `requested` resolved against `dir` by its words alone (`.` and `..`
/// applied, no file system access), if that stays inside `dir`.
fn lexically_inside(dir: &Path, requested: &str) -> Option<PathBuf> {
    if requested.is_empty() || requested.contains('\0') {
        return None;
    }
    let requested = Path::new(requested);
    let mut path = if requested.is_absolute() {
        PathBuf::new()
    } else {
        dir.to_path_buf()
    };
    for c in requested.components() {
        match c {
            Component::RootDir | Component::Prefix(_) => path.push(c.as_os_str()),
            Component::CurDir => {}
            Component::ParentDir => {
                if !path.pop() {
                    return None;
                }
            }
            Component::Normal(n) => path.push(n),
        }
    }
    (path.starts_with(dir) && path != dir).then_some(path)
}

#[cfg(unix)]
fn open_without_blocking(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
}

#[cfg(not(unix))]
fn open_without_blocking(path: &Path) -> std::io::Result<File> {
    File::open(path)
}

/// Where the opened file really is, where the system can say.
#[cfg(target_os = "linux")]
fn opened_path(file: &File) -> Option<PathBuf> {
    use std::os::fd::AsRawFd;
    std::fs::read_link(format!("/proc/self/fd/{}", file.as_raw_fd())).ok()
}

#[cfg(not(target_os = "linux"))]
fn opened_path(_: &File) -> Option<PathBuf> {
    None
}

#[cfg(test)]
mod tests {
    use tonic::Code;

    use super::*;

    fn limits(max_upload_bytes: u64) -> Limits {
        Limits {
            max_meshes: 4,
            max_memory_bytes: 1 << 30,
            max_message_bytes: 1 << 20,
            max_upload_bytes,
        }
    }

    fn read(import: &ImportDir, name: &str, l: &Limits) -> Result<Vec<u8>, Status> {
        import.read(name, l, &mut |_| Ok(()))
    }

    fn import_dir(tag: &str) -> (PathBuf, ImportDir) {
        let dir =
            std::env::temp_dir().join(format!("polycubed-import-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("sub/a.mesh"), b"MeshVersionFormatted 1").unwrap();
        let import = ImportDir::open(&dir).unwrap();
        (dir, import)
    }

    #[test]
    fn words_alone_decide_what_is_outside() {
        let d = Path::new("/srv/in");
        assert_eq!(
            lexically_inside(d, "a.mesh"),
            Some(PathBuf::from("/srv/in/a.mesh"))
        );
        assert_eq!(
            lexically_inside(d, "/srv/in/x/../b.mesh"),
            Some(PathBuf::from("/srv/in/b.mesh"))
        );
        for bad in [
            "../a.mesh",
            "/etc/passwd",
            "/srv/inx/a",
            "/srv/in",
            "",
            "x/../..",
            "/dev/zero",
        ] {
            assert_eq!(lexically_inside(d, bad), None, "{bad}");
        }
    }

    #[test]
    fn files_inside_are_read_and_everything_else_refused() {
        let (dir, import) = import_dir("read");
        let l = limits(1 << 20);
        assert_eq!(
            read(&import, "sub/a.mesh", &l).unwrap(),
            b"MeshVersionFormatted 1"
        );
        let abs = dir.join("sub/a.mesh").display().to_string();
        assert!(read(&import, &abs, &l).is_ok());
        for outside in ["/dev/zero", "../x", "/etc/passwd"] {
            let e = read(&import, outside, &l).unwrap_err();
            assert_eq!(e.code(), Code::PermissionDenied, "{outside}: {e:?}");
            assert!(e.message().contains("--import-dir"), "{e:?}");
        }
        assert_eq!(
            read(&import, "missing.mesh", &l).unwrap_err().code(),
            Code::NotFound
        );
        let e = read(&import, "sub", &l).unwrap_err();
        assert!(e.message().contains("not a regular file"), "{e:?}");
        let e = read(&import, "sub/a.mesh", &limits(4)).unwrap_err();
        assert_eq!(e.code(), Code::ResourceExhausted);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_out_of_the_directory_is_refused() {
        let (dir, import) = import_dir("link");
        std::os::unix::fs::symlink("/dev/zero", dir.join("zero.mesh")).unwrap();
        std::os::unix::fs::symlink("/etc", dir.join("etc")).unwrap();
        let l = limits(1 << 20);
        for name in ["zero.mesh", "etc/passwd"] {
            let e = read(&import, name, &l).unwrap_err();
            assert_eq!(e.code(), Code::PermissionDenied, "{name}: {e:?}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
