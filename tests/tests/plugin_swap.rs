//! A second quantization, the plain-rounding plugin, swapped into a live
//! daemon and out again (issue 6, item 5): the same resident mesh gets a
//! different answer from it, and the built-in one answers as before once it
//! is gone.

use polycube_e2e::*;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Runs one CLI command against `url` and returns its JSON answer.
fn stage(url: &str, args: &[&str]) -> serde_json::Value {
    let mut all = vec!["--server", url];
    all.extend_from_slice(args);
    let o = cli(&all, &[]);
    assert!(
        o.status.success(),
        "polycube {args:?} failed: {}",
        text(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "polycube {args:?} printed no JSON ({e}): {}",
            text(&o.stdout)
        )
    })
}

#[test]
fn plain_rounding_swapped_in_and_out_of_a_live_daemon_changes_the_quantization() {
    // The chair's thin legs at a coarse scale: plain rounding collapses
    // parts that the greedy rounding with order constraints keeps.
    let Some(chair) = model("chair.mesh") else {
        return;
    };
    const PLAIN: &str = "polycube-plugin-plain-rounding";
    let plugins = plugin_dir(&[PLAIN]);
    let daemon = Daemon::start(&[
        "--plugin-dir",
        &plugins.0.display().to_string(),
        "--allow-plugin-rpc",
    ]);
    let url = daemon.url.as_str();
    let load = cli(
        &["--server", url, "load", &chair.display().to_string()],
        &[],
    );
    assert!(load.status.success(), "{}", text(&load.stderr));
    let id = text(&load.stdout).trim().to_string();
    for s in ["cut", "quaternion-field", "rounding", "hard-align"] {
        let o = cli(&["--server", url, s, &id], &[]);
        assert!(o.status.success(), "{s}: {}", text(&o.stderr));
    }
    let coarse = ["--param", "scale=0.5"];
    let quantize = |extra: &[&str]| {
        let mut args = vec!["quantize", id.as_str()];
        args.extend_from_slice(&coarse);
        args.extend_from_slice(extra);
        stage(url, &args)
    };

    let greedy = quantize(&[]);
    assert_eq!(greedy["implementation"], "greedy-mip");
    let gq = &greedy["report"]["quantization"];
    assert_eq!(gq["collapsed_patches"], 0, "{gq}");

    let name = plugin_file_name(PLAIN);
    let o = cli(&["--server", url, "plugins", "load", &name], &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let list = text(&cli(&["--server", url, "plugins", "list"], &[]).stdout);
    assert!(list.contains("plain-rounding"), "{list}");

    let plain = quantize(&["--impl", "plain-rounding"]);
    assert_eq!(plain["implementation"], "plain-rounding");
    let pq = &plain["report"]["quantization"];
    assert_eq!(pq["method"], "plain-rounding");
    assert!(
        pq["collapsed_patches"].as_u64().unwrap() > 0,
        "plain rounding at a coarse scale should collapse a thin part: {pq}"
    );
    assert_ne!(pq["hexes_expected"], gq["hexes_expected"], "{pq} vs {gq}");

    let o = cli(&["--server", url, "plugins", "unload", &name], &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let list = text(&cli(&["--server", url, "plugins", "list"], &[]).stdout);
    assert!(!list.contains("plain-rounding"), "{list}");

    // Asking for it now is invalid input naming it; the mesh keeps what it had.
    let mut args = vec!["--server", url, "quantize", id.as_str()];
    args.extend_from_slice(&coarse);
    args.extend_from_slice(&["--impl", "plain-rounding"]);
    let o = cli(&args, &[]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("plain-rounding"),
        "{}",
        text(&o.stderr)
    );

    let again = quantize(&[]);
    assert_eq!(again["implementation"], "greedy-mip");
    let aq = &again["report"]["quantization"];
    assert_eq!(aq["collapsed_patches"], 0, "{aq}");
    assert_eq!(aq["hexes_expected"], gq["hexes_expected"], "{aq} vs {gq}");
}
