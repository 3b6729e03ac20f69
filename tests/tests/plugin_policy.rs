//! Plugins run code in the daemon, so clients cannot load them uninvited:
//! LoadPlugin and UnloadPlugin are off by default, and with
//! `--allow-plugin-rpc` they take only the file name of a library in the
//! operator's `--plugin-dir`. Each refusal is immediate and names the flag.

use std::time::{Duration, Instant};

use polycube_api::pb;
use polycube_e2e::*;
use tonic::Code;

const PANICKING: &str = "polycube-plugin-panicking-test";

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn load_plugin_is_refused_by_default_naming_the_flags() {
    let daemon = Daemon::start(&[]);
    let library = plugin(PANICKING).display().to_string();
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        for file_name in [library.clone(), plugin_file_name(PANICKING)] {
            let started = Instant::now();
            let e = c
                .load_plugin(pb::LoadPluginRequest { file_name })
                .await
                .unwrap_err();
            let took = started.elapsed();
            assert_eq!(e.code(), Code::PermissionDenied, "{e:?}");
            assert!(
                e.message().contains("--allow-plugin-rpc --plugin-dir"),
                "{e:?}"
            );
            assert!(took < Duration::from_secs(1), "refused after {took:?}");
            eprintln!(
                "LoadPlugin refused by default in {:.1} ms",
                took.as_secs_f64() * 1e3
            );
        }
        let e = c
            .unload_plugin(pb::UnloadPluginRequest {
                file_name: plugin_file_name(PANICKING),
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::PermissionDenied, "{e:?}");
        // Nothing was registered.
        let list = c
            .list_implementations(pb::ListImplementationsRequest { stage: 0 })
            .await
            .unwrap()
            .into_inner();
        assert!(list.implementations.iter().all(|i| i.builtin), "{list:?}");
    });
    // The CLI says the same and exits 3 (refused by the daemon).
    let o = cli(&["--server", &daemon.url, "plugins", "load", &library], &[]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("--allow-plugin-rpc"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn with_the_rpc_on_only_file_names_in_the_plugin_dir_load() {
    let plugins = plugin_dir(&[PANICKING]);
    let daemon = Daemon::start(&[
        "--plugin-dir",
        &plugins.0.display().to_string(),
        "--allow-plugin-rpc",
    ]);
    // The same library, but by a path outside the plugin directory.
    let outside = plugin(PANICKING).display().to_string();
    let in_dir_by_path = plugins
        .join(&plugin_file_name(PANICKING))
        .display()
        .to_string();
    runtime().block_on(async {
        let mut c = connect(&daemon.url, None).await;
        for path in [
            outside.as_str(),
            in_dir_by_path.as_str(),
            "../libpolycube_plugin_panicking_test.so",
            "/usr/lib/x86_64-linux-gnu/libc.so.6",
        ] {
            let started = Instant::now();
            let e = c
                .load_plugin(pb::LoadPluginRequest {
                    file_name: path.into(),
                })
                .await
                .unwrap_err();
            assert_eq!(e.code(), Code::PermissionDenied, "{path}: {e:?}");
            assert!(e.message().contains("not a path"), "{path}: {e:?}");
            assert!(started.elapsed() < Duration::from_secs(1));
        }
        let e = c
            .load_plugin(pb::LoadPluginRequest {
                file_name: "libnot_there.so".into(),
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::NotFound, "{e:?}");
        let loaded = c
            .load_plugin(pb::LoadPluginRequest {
                file_name: plugin_file_name(PANICKING),
            })
            .await
            .expect("a library in the plugin dir loads by its file name")
            .into_inner();
        assert_eq!(loaded.implementations.len(), 3);
        let removed = c
            .unload_plugin(pb::UnloadPluginRequest {
                file_name: plugin_file_name(PANICKING),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(removed.removed.len(), 3);
    });
}

#[test]
fn the_daemon_refuses_plugin_flags_that_would_let_others_in() {
    let e = Daemon::try_start(&["--allow-plugin-rpc"])
        .err()
        .expect("refused");
    assert!(e.contains("--allow-plugin-rpc needs --plugin-dir"), "{e}");
    let plugins = plugin_dir(&[PANICKING]);
    let dir = plugins.0.display().to_string();
    let e = Daemon::try_start(&["--plugin-dir", &dir])
        .err()
        .expect("refused");
    assert!(e.contains("--allow-plugin-rpc"), "{e}");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&plugins.0, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = Daemon::try_start(&["--plugin-dir", &dir, "--allow-plugin-rpc"])
            .err()
            .expect("a world-writable plugin dir is refused");
        assert!(e.contains("writable by group or others"), "{e}");
    }
}

#[test]
fn run_with_a_plugin_still_loads_it_into_the_private_daemon() {
    let Some(bent) = model("bent_tube.mesh") else {
        return;
    };
    let out = TempDir::new("run-plugin");
    let extrinsic = plugin("polycube-plugin-extrinsic").display().to_string();
    let o = cli(
        &[
            "run",
            &bent.display().to_string(),
            "--out",
            &out.0.display().to_string(),
            "--plugin",
            &extrinsic,
            "--use",
            "quaternion_field=extrinsic",
            "--use",
            "rounding=extrinsic",
            "--param",
            "improve_hex.enabled=false",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("plugin ") && text(&o.stderr).contains("extrinsic"),
        "{}",
        text(&o.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        report["labeling"]["implementation"], "extrinsic",
        "{report}"
    );
    // With --server, --plugin is a file name in that daemon's plugin directory.
    let daemon = Daemon::start(&[]);
    let o = cli(
        &[
            "--server",
            &daemon.url,
            "run",
            &bent.display().to_string(),
            "--out",
            &out.0.display().to_string(),
            "--plugin",
            &extrinsic,
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("--plugin-dir"),
        "{}",
        text(&o.stderr)
    );
}
