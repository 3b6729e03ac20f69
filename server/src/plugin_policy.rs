//! Which plugins a client may load. Loading a plugin runs its code in the
//! daemon, so clients get no say by default: plugins come from `--plugin`
//! at start. With `--allow-plugin-rpc` the LoadPlugin and UnloadPlugin RPCs
//! take the file name of a library in the operator's `--plugin-dir`, never a
//! path, so a client can only pick among libraries the operator put there.

use std::path::{Path, PathBuf};

use tonic::Status;

use crate::error::ServerError;
use crate::trust;

/// The plugin RPCs' policy.
#[derive(Debug)]
pub struct PluginPolicy {
    /// The canonical plugin directory, when the RPCs are on.
    dir: Option<PathBuf>,
}

impl PluginPolicy {
    /// The policy from the flags: the RPCs need a trusted plugin directory.
    pub fn new(dir: Option<&Path>, allow_rpc: bool) -> Result<Self, ServerError> {
        match (dir, allow_rpc) {
            (None, false) => Ok(PluginPolicy { dir: None }),
            (None, true) => Err(ServerError::PluginRpcWithoutDir),
            (Some(_), false) => Err(ServerError::PluginDirWithoutRpc),
            (Some(d), true) => Ok(PluginPolicy {
                dir: Some(trust::trusted_dir(d, "--plugin-dir")?),
            }),
        }
    }

    /// The plugin directory, when the RPCs are on.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The library `name` in the plugin directory that `rpc` may load (or,
    /// with `must_exist` false, unload), or why not.
    pub fn admit(&self, rpc: &str, name: &str, must_exist: bool) -> Result<PathBuf, Status> {
        let Some(dir) = &self.dir else {
            return Err(Status::permission_denied(format!(
                "{rpc} is off on this daemon: plugins load at start (--plugin PATH); to let \
                 clients load plugins, start polycubed with --allow-plugin-rpc --plugin-dir DIR"
            )));
        };
        if !is_plain_file_name(name) {
            return Err(Status::permission_denied(format!(
                "{rpc} takes the file name of a library in the daemon's --plugin-dir (such as \
                 libmy_plugin.so), not a path: {:?}",
                shorten(name)
            )));
        }
        let path = dir.join(name);
        if !must_exist {
            return Ok(path);
        }
        let meta = std::fs::metadata(&path).map_err(|e| {
            Status::not_found(format!(
                "no plugin {name:?} in the daemon's --plugin-dir: {e}"
            ))
        })?;
        if !meta.is_file() {
            return Err(Status::invalid_argument(format!(
                "{name:?} in the daemon's --plugin-dir is not a regular file"
            )));
        }
        trust::not_writable_by_others(&meta)
            .map_err(|why| Status::permission_denied(format!("plugin {name:?} {why}")))?;
        Ok(path)
    }
}

/// One path component naming a file: not empty, no separator, not `.`/`..`.
fn is_plain_file_name(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains('/')
        && !name.contains('\\')
        && !name.contains('\0')
}

/// A caller's string, cut to a length fit for an error message.
fn shorten(s: &str) -> String {
    match s.char_indices().nth(200) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use tonic::Code;

    use super::*;

    fn dir_with(file: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("polycubed-plugins-{}-{file}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(file), b"not really a library").unwrap();
        dir
    }

    #[test]
    fn the_rpcs_are_off_by_default_and_say_which_flags_turn_them_on() {
        let off = PluginPolicy::new(None, false).unwrap();
        let e = off.admit("LoadPlugin", "libx.so", true).unwrap_err();
        assert_eq!(e.code(), Code::PermissionDenied);
        assert!(
            e.message().contains("--allow-plugin-rpc --plugin-dir"),
            "{e:?}"
        );
        assert!(
            PluginPolicy::new(None, true)
                .unwrap_err()
                .to_string()
                .contains("--plugin-dir")
        );
        let dir = dir_with("liba.so");
        assert!(
            PluginPolicy::new(Some(&dir), false)
                .err()
                .unwrap()
                .to_string()
                .contains("--allow-plugin-rpc")
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn only_plain_file_names_inside_the_directory_are_admitted() {
        let dir = dir_with("libb.so");
        let policy = PluginPolicy::new(Some(&dir), true).unwrap();
        let ok = policy.admit("LoadPlugin", "libb.so", true).unwrap();
        assert_eq!(ok, std::fs::canonicalize(&dir).unwrap().join("libb.so"));
        for bad in ["/etc/libb.so", "../libb.so", "sub/libb.so", "..", ".", ""] {
            let e = policy.admit("LoadPlugin", bad, true).unwrap_err();
            assert_eq!(e.code(), Code::PermissionDenied, "{bad}");
            assert!(e.message().contains("not a path"), "{bad}: {e:?}");
        }
        let e = policy.admit("LoadPlugin", "libnone.so", true).unwrap_err();
        assert_eq!(e.code(), Code::NotFound);
        // Unloading needs no file: it may have been removed since.
        assert!(policy.admit("UnloadPlugin", "libnone.so", false).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[cfg(unix)]
    #[test]
    fn a_library_others_can_write_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let dir = dir_with("libc.so");
        let policy = PluginPolicy::new(Some(&dir), true).unwrap();
        std::fs::set_permissions(dir.join("libc.so"), std::fs::Permissions::from_mode(0o666))
            .unwrap();
        let e = policy.admit("LoadPlugin", "libc.so", true).unwrap_err();
        assert_eq!(e.code(), Code::PermissionDenied);
        assert!(e.message().contains("chmod go-w"), "{e:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
