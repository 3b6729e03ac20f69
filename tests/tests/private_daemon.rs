//! The private daemon of `polycube run` is its user's alone: it listens on
//! a Unix socket in a fresh directory of mode 0700 and wants a token made
//! for the launch. Another local user cannot reach the socket; another
//! client of the same user cannot call it without the token.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_e2e::*;
use tonic::Code;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The private daemon's directory under `tmp`, once it has a socket.
fn wait_for_socket(tmp: &Path, within: Duration) -> Option<PathBuf> {
    let start = Instant::now();
    while start.elapsed() < within {
        let found = std::fs::read_dir(tmp)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .find(|p| p.join("polycubed.sock").exists());
        if found.is_some() {
            return found;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

#[cfg(unix)]
fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).unwrap().permissions().mode() & 0o777
}

#[cfg(unix)]
#[test]
fn a_second_local_client_cannot_use_the_private_daemon() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let tmp = TempDir::new("private-tmp");
    let out = TempDir::new("private-out");
    let run = Command::new(&binaries().polycube)
        .args(["run", &bent.display().to_string(), "--out"])
        .arg(&out.0)
        .env("TMPDIR", &tmp.0)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("polycube starts");
    let dir =
        wait_for_socket(&tmp.0, Duration::from_secs(20)).expect("the private daemon's socket");
    let socket = dir.join("polycubed.sock");
    assert_eq!(mode(&dir), 0o700, "{}", dir.display());
    assert_eq!(mode(&socket), 0o600);
    assert_eq!(mode(&dir.join("token")), 0o600);
    let url = format!("unix:{}", socket.display());

    // The same user, without the launch's token: refused.
    runtime().block_on(async {
        for token in [None, Some("guessed")] {
            let mut c = connect(&url, token).await;
            let e = c.list_meshes(pb::ListMeshesRequest {}).await.unwrap_err();
            assert_eq!(e.code(), Code::Unauthenticated, "token {token:?}: {e:?}");
        }
    });

    // Another user: cannot even reach the socket, nor read the token.
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let setpriv = Command::new("setpriv").arg("--version").output().is_ok();
    if root && setpriv {
        let bin = TempDir::new("private-bin");
        let client = bin.join("polycube");
        std::fs::copy(&binaries().polycube, &client).unwrap();
        let as_nobody = |args: &[&str]| {
            Command::new("setpriv")
                .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
                .args(args)
                .output()
                .expect("setpriv runs")
        };
        let o = as_nobody(&[&client.display().to_string(), "--server", &url, "list"]);
        assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("Permission denied"),
            "{}",
            text(&o.stderr)
        );
        let o = as_nobody(&["cat", &dir.join("token").display().to_string()]);
        assert!(!o.status.success(), "another user read the token");
    } else {
        eprintln!("note: not root or no setpriv: the other-user half is not exercised");
    }

    let output = run.wait_with_output().expect("polycube finishes");
    assert!(output.status.success(), "{}", text(&output.stderr));
    assert!(out.join("report.json").exists());
    assert!(!dir.exists(), "the private directory outlived the run");
}
