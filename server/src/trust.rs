//! Whether another user could change a directory or file the daemon relies
//! on: a plugin directory anyone can write to lets anyone run code in the
//! daemon, a state directory anyone can write to lets anyone plant meshes.
//! Trusted means owned by the daemon's user or root and writable by no one
//! else.

use std::path::{Path, PathBuf};

use crate::error::{ServerError, Untrusted};

/// The canonical path of directory `dir` (named by `flag` in messages), or
/// why it cannot be trusted.
pub fn trusted_dir(dir: &Path, flag: &'static str) -> Result<PathBuf, ServerError> {
    let path = || dir.to_path_buf();
    let io = |source| ServerError::Dir {
        flag,
        path: path(),
        source,
    };
    let canonical = std::fs::canonicalize(dir).map_err(io)?;
    let meta = std::fs::metadata(&canonical).map_err(io)?;
    if !meta.is_dir() {
        return Err(ServerError::NotADirectory { flag, path: path() });
    }
    not_writable_by_others(&meta).map_err(|why| ServerError::Untrusted {
        flag,
        path: path(),
        why,
    })?;
    Ok(canonical)
}

/// Refuses metadata of a file or directory another user could modify.
#[cfg(unix)]
pub fn not_writable_by_others(meta: &std::fs::Metadata) -> Result<(), Untrusted> {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    if meta.uid() != me && meta.uid() != 0 {
        return Err(Untrusted::Owner {
            owner: meta.uid(),
            me,
        });
    }
    if meta.mode() & 0o022 != 0 {
        return Err(Untrusted::Writable {
            mode: meta.mode() & 0o777,
        });
    }
    Ok(())
}

/// Without Unix permissions there is nothing to check here.
#[cfg(not(unix))]
pub fn not_writable_by_others(_: &std::fs::Metadata) -> Result<(), Untrusted> {
    Ok(())
}

#[cfg(all(test, unix))]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    #[test]
    fn a_directory_others_can_write_is_refused_with_the_fix() {
        let dir = std::env::temp_dir().join(format!("polycubed-trust-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        assert_eq!(
            trusted_dir(&dir, "--x").unwrap(),
            std::fs::canonicalize(&dir).unwrap()
        );
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = trusted_dir(&dir, "--x").unwrap_err().to_string();
        assert!(e.contains("--x") && e.contains("chmod go-w"), "{e}");
        let file = dir.join("f");
        std::fs::write(&file, "").unwrap();
        assert!(
            trusted_dir(&file, "--x")
                .unwrap_err()
                .to_string()
                .contains("not a directory")
        );
        assert!(trusted_dir(&dir.join("missing"), "--x").is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
