//! Checkpoints: each mesh's state as `polycube.v1.PipelineState` bytes in
//! `--state-dir`, rewritten after every stage so killing the daemon loses
//! no finished stage. A write goes to a temporary file that is fsynced and
//! then renamed over the old one, so a crash leaves the old or the new
//! checkpoint, never a torn one; temporary files a crash left behind are
//! removed at start. Files are created afresh with mode 0600 and never
//! through a symbolic link, so nobody else reads the meshes and a link
//! planted in the directory redirects no write.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use polycube_pipeline::PipelineState;
use prost::Message;

use crate::error::ServerError;
use crate::trust;

/// Marks our files, so a stray file in the directory is not mistaken for one.
const MAGIC: &[u8] = b"polycube-state-v1\n";
const SUFFIX: &str = ".state.pb";
const TMP_SUFFIX: &str = ".tmp";

/// The checkpoint directory.
#[derive(Debug, Clone)]
pub struct Checkpoints {
    dir: PathBuf,
}

impl Checkpoints {
    /// Uses `dir`, creating it (mode 0700) when missing; refuses a directory
    /// another user could write to. Returns the temporary files removed.
    pub fn open(dir: &Path) -> Result<(Self, Vec<PathBuf>), ServerError> {
        if !dir.exists() {
            create_private_dir(dir).map_err(|source| ServerError::Dir {
                flag: "--state-dir",
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let dir = trust::trusted_dir(dir, "--state-dir")?;
        let cp = Checkpoints { dir };
        let removed = cp.remove_stale_temporaries();
        Ok((cp, removed))
    }

    fn path(&self, id: &str) -> PathBuf {
        self.dir.join(format!("{id}{SUFFIX}"))
    }

    fn remove_stale_temporaries(&self) -> Vec<PathBuf> {
        let Ok(entries) = fs::read_dir(&self.dir) else {
            return Vec::new();
        };
        entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                    n.starts_with('.') && n.ends_with(&format!("{SUFFIX}{TMP_SUFFIX}"))
                })
            })
            .filter(|p| fs::remove_file(p).is_ok())
            .collect()
    }

    /// Writes the checkpoint of mesh `id` atomically and durably.
    pub fn save(&self, id: &str, state: &PipelineState) -> io::Result<()> {
        let bytes = polycube_convert::state_to_proto(state).encode_to_vec();
        let tmp = self.dir.join(format!(".{id}{SUFFIX}{TMP_SUFFIX}"));
        // Whatever is there (a torn write, a planted link) is unlinked, not followed.
        match fs::remove_file(&tmp) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
        {
            let mut f = create_new_private(&tmp)?;
            f.write_all(MAGIC)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
        }
        fs::rename(&tmp, self.path(id))?;
        // The rename itself is durable only once the directory is synced.
        self.sync_dir()
    }

    /// Removes the checkpoint of mesh `id`, if any, durably.
    pub fn remove(&self, id: &str) -> io::Result<()> {
        match fs::remove_file(self.path(id)) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
            _ => self.sync_dir(),
        }
    }

    fn sync_dir(&self) -> io::Result<()> {
        File::open(&self.dir)?.sync_all()
    }

    /// Every readable checkpoint of at most `max_bytes`, by mesh id;
    /// unreadable ones are reported by file and reason and left in place
    /// for inspection.
    pub fn restore_all(&self, max_bytes: u64) -> (Vec<(String, PipelineState)>, Vec<String>) {
        let (mut states, mut problems) = (Vec::new(), Vec::new());
        let entries = match fs::read_dir(&self.dir) {
            Ok(e) => e,
            Err(e) => return (states, vec![format!("{}: {e}", self.dir.display())]),
        };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for path in paths {
            let Some(id) = path
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_suffix(SUFFIX))
            else {
                continue;
            };
            if id.starts_with('.') {
                continue;
            }
            match read_state(&path, max_bytes) {
                Ok(state) => states.push((id.to_string(), state)),
                Err(why) => problems.push(format!("{}: {why}", path.display())),
            }
        }
        (states, problems)
    }
}

#[cfg(unix)]
fn create_private_dir(dir: &Path) -> io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
}

#[cfg(not(unix))]
fn create_private_dir(dir: &Path) -> io::Result<()> {
    fs::create_dir_all(dir)
}

/// A new file, mode 0600; fails if anything (a link included) is at `path`.
#[cfg(unix)]
fn create_new_private(path: &Path) -> io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
}

#[cfg(not(unix))]
fn create_new_private(path: &Path) -> io::Result<File> {
    OpenOptions::new().write(true).create_new(true).open(path)
}

/// Opens a checkpoint for reading without following a link at its name.
#[cfg(unix)]
fn open_no_follow(path: &Path) -> io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
}

#[cfg(not(unix))]
fn open_no_follow(path: &Path) -> io::Result<File> {
    File::open(path)
}

fn read_state(path: &Path, max_bytes: u64) -> Result<PipelineState, ServerError> {
    let file = open_no_follow(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(ServerError::CheckpointNotAFile);
    }
    let too_big = |bytes: u64| ServerError::CheckpointTooBig {
        bytes,
        limit: max_bytes,
    };
    if meta.len() > max_bytes {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::new();
    file.take(max_bytes + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(bytes.len() as u64));
    }
    let body = bytes
        .strip_prefix(MAGIC)
        .ok_or(ServerError::NotACheckpoint)?;
    let pb = polycube_api::pb::PipelineState::decode(body)?;
    Ok(polycube_convert::state_from_proto(pb)?)
}

#[cfg(all(test, unix))]
mod tests {
    use std::os::unix::fs::PermissionsExt;
    use std::sync::Arc;

    use super::*;

    fn state() -> PipelineState {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/bent_tube.mesh");
        let raw = polycube_mesh::io::read_path(&path).unwrap();
        PipelineState::new(Arc::new(
            polycube_mesh::PreparedMesh::prepare(&raw).unwrap(),
        ))
    }

    fn fresh_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("polycubed-cp-{}-{tag}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn files_are_private_links_are_not_followed_and_stale_temporaries_go() {
        let dir = fresh_dir("safe");
        let (cp, _) = Checkpoints::open(&dir).unwrap();
        assert_eq!(
            fs::metadata(&dir).unwrap().permissions().mode() & 0o777,
            0o700
        );
        // A link planted where the temporary file goes must not redirect the write.
        let victim = dir.join("victim");
        fs::write(&victim, "untouched").unwrap();
        std::os::unix::fs::symlink(&victim, dir.join(".m-1.state.pb.tmp")).unwrap();
        let s = state();
        cp.save("m-1", &s).unwrap();
        assert_eq!(fs::read_to_string(&victim).unwrap(), "untouched");
        let mode = fs::metadata(dir.join("m-1.state.pb"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
        // A crash mid-write leaves a temporary file; the next start removes it.
        fs::write(dir.join(".m-2.state.pb.tmp"), "torn").unwrap();
        let (cp, removed) = Checkpoints::open(&dir).unwrap();
        assert_eq!(removed, vec![dir.join(".m-2.state.pb.tmp")]);
        let (states, problems) = cp.restore_all(1 << 30);
        assert_eq!(states.len(), 1, "{problems:?}");
        // A checkpoint over the size cap is reported, not read.
        let (states, problems) = cp.restore_all(1000);
        assert!(states.is_empty());
        assert!(problems[0].contains("--max-memory-mb"), "{problems:?}");
        // A link in place of a checkpoint is not followed.
        fs::remove_file(dir.join("m-1.state.pb")).unwrap();
        std::os::unix::fs::symlink(&victim, dir.join("m-3.state.pb")).unwrap();
        let (states, problems) = cp.restore_all(1 << 30);
        assert!(states.is_empty() && problems.len() == 1, "{problems:?}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_state_dir_others_can_write_is_refused() {
        let dir = fresh_dir("open");
        fs::create_dir_all(&dir).unwrap();
        fs::set_permissions(&dir, fs::Permissions::from_mode(0o777)).unwrap();
        let e = Checkpoints::open(&dir).unwrap_err().to_string();
        assert!(e.contains("--state-dir") && e.contains("chmod go-w"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }
}
