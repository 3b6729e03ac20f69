//! TLS (rustls): the daemon serves https with a certificate signed by a test
//! CA; the CLI trusts that CA with --tls-ca and refuses the server without it.

use std::process::Command;

use polycube_e2e::*;

/// A CA and a certificate for 127.0.0.1 signed by it, made with openssl.
fn make_certificates(dir: &TempDir) -> bool {
    let run = |args: &[&str]| {
        Command::new("openssl")
            .args(args)
            .current_dir(&dir.0)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !run(&["version"]) {
        eprintln!("skipping: openssl is not installed");
        return false;
    }
    std::fs::write(
        dir.join("leaf.ext"),
        "subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\n",
    )
    .unwrap();
    let steps: [&[&str]; 3] = [
        &[
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            "ca.key",
            "-out",
            "ca.pem",
            "-days",
            "2",
            "-subj",
            "/CN=polycube test CA",
        ],
        &[
            "req",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            "leaf.key",
            "-out",
            "leaf.csr",
            "-subj",
            "/CN=localhost",
        ],
        &[
            "x509",
            "-req",
            "-in",
            "leaf.csr",
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca.key",
            "-CAcreateserial",
            "-out",
            "leaf.pem",
            "-days",
            "2",
            "-extfile",
            "leaf.ext",
        ],
    ];
    for step in steps {
        assert!(run(step), "openssl {step:?} failed");
    }
    true
}

#[test]
fn the_daemon_serves_tls_to_a_client_that_trusts_its_ca() {
    let dir = TempDir::new("tls");
    if !make_certificates(&dir) {
        return;
    }
    let p = |f: &str| dir.join(f).display().to_string();
    let daemon = Daemon::start(&["--tls-cert", &p("leaf.pem"), "--tls-key", &p("leaf.key")]);
    assert!(daemon.url.starts_with("https://"), "{}", daemon.url);
    let ok = cli(
        &[
            "--server",
            &daemon.url,
            "--tls-ca",
            &p("ca.pem"),
            "plugins",
            "list",
        ],
        &[],
    );
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(String::from_utf8_lossy(&ok.stdout).contains("spanning-tree"));
    let untrusted = cli(&["--server", &daemon.url, "plugins", "list"], &[]);
    assert_eq!(
        untrusted.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&untrusted.stderr)
    );
    let plain = cli(
        &[
            "--server",
            &daemon.url.replace("https://", "http://"),
            "plugins",
            "list",
        ],
        &[],
    );
    assert_ne!(
        plain.status.code(),
        Some(0),
        "plain HTTP/2 to a TLS port must fail"
    );
}

#[test]
fn a_token_beyond_loopback_travels_only_inside_tls_unless_told() {
    let dir = TempDir::new("tls-token");
    std::fs::write(dir.join("token"), "tls-token\n").unwrap();
    let token = dir.join("token").display().to_string();
    let e = Daemon::try_start_on("0.0.0.0:0", &["--token-file", &token])
        .err()
        .expect("a clear-text token beyond loopback is refused");
    assert!(
        e.contains("requires TLS") && e.contains("--insecure-token"),
        "{e}"
    );
    let insecure = Daemon::try_start_on("0.0.0.0:0", &["--token-file", &token, "--insecure-token"])
        .expect("--insecure-token accepts it");
    assert!(
        insecure.log_text().contains("clear text"),
        "{}",
        insecure.log_text()
    );
    drop(insecure);
    if !make_certificates(&dir) {
        return;
    }
    let p = |f: &str| dir.join(f).display().to_string();
    let daemon = Daemon::try_start_on(
        "0.0.0.0:0",
        &[
            "--token-file",
            &token,
            "--tls-cert",
            &p("leaf.pem"),
            "--tls-key",
            &p("leaf.key"),
        ],
    )
    .expect("a token inside TLS is fine beyond loopback");
    let url = daemon.url.replace("0.0.0.0", "127.0.0.1");
    let o = cli(
        &[
            "--server",
            &url,
            "--tls-ca",
            &p("ca.pem"),
            "--token-file",
            &token,
            "list",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn an_open_tcp_port_is_announced_and_the_client_keeps_its_token_off_plain_http() {
    let daemon = Daemon::start(&[]);
    assert!(
        daemon
            .log_text()
            .contains("every user and process on this machine can connect"),
        "{}",
        daemon.log_text()
    );
    let dir = TempDir::new("client-token");
    std::fs::write(dir.join("token"), "t\n").unwrap();
    let token = dir.join("token").display().to_string();
    let started = std::time::Instant::now();
    // TEST-NET-1: nothing answers there, so only a refusal before connecting is fast.
    let o = cli(
        &[
            "--server",
            "http://192.0.2.1:50051",
            "--token-file",
            &token,
            "list",
        ],
        &[],
    );
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("refusing to send the token"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(started.elapsed() < std::time::Duration::from_secs(2));
}
