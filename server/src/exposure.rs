//! Who can reach the daemon, decided before it listens: an open daemon
//! beyond loopback is refused (it hands out mesh data and CPU to anyone), a
//! token beyond loopback must travel inside TLS unless the operator says the
//! network is trusted, and an open TCP port on loopback is announced with a
//! warning, because every local user and process can connect to it.

use crate::error::ServerError;
use crate::listen::Listen;

/// What protects the listener.
pub struct Exposure<'a> {
    /// Where it listens.
    pub listen: &'a Listen,
    /// A bearer token is required.
    pub token: bool,
    /// TLS is on.
    pub tls: bool,
    /// `--insecure-token`: a token over plain HTTP beyond loopback is accepted.
    pub insecure_token: bool,
}

impl Exposure<'_> {
    /// Refuses an unsafe set-up; otherwise the warning to print at start, if any.
    pub fn check(&self) -> Result<Option<String>, ServerError> {
        let addr = match self.listen {
            Listen::Unix(_) => return Ok(None),
            Listen::Tcp(a) => a,
        };
        let beyond = !addr.ip().is_loopback();
        match (beyond, self.token, self.tls) {
            (true, false, _) => Err(ServerError::OpenBeyondLoopback(*addr)),
            (true, true, false) if !self.insecure_token => {
                Err(ServerError::ClearTokenBeyondLoopback(*addr))
            }
            (true, true, false) => Ok(Some(format!(
                "--insecure-token: the bearer token crosses the network to {addr} in clear text; \
                 anyone who can watch that traffic can use this daemon"
            ))),
            (_, false, _) => Ok(Some(format!(
                "no --token-file: every user and process on this machine can connect to {addr} \
                 and use this daemon (load meshes, run stages, read results); give --token-file, \
                 or listen on a Unix socket (--listen unix:PATH) that only you can open"
            ))),
            _ => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(
        listen: &str,
        token: bool,
        tls: bool,
        insecure: bool,
    ) -> Result<Option<String>, String> {
        Exposure {
            listen: &listen.parse().unwrap(),
            token,
            tls,
            insecure_token: insecure,
        }
        .check()
        .map_err(|e| e.to_string())
    }

    #[test]
    fn beyond_loopback_needs_a_token_and_the_token_needs_tls() {
        assert!(
            check("0.0.0.0:1", false, false, false)
                .unwrap_err()
                .contains("--token-file")
        );
        assert!(check("0.0.0.0:1", false, true, true).is_err());
        assert!(
            check("0.0.0.0:1", true, false, false)
                .unwrap_err()
                .contains("--tls-cert")
        );
        assert!(
            check("0.0.0.0:1", true, false, true)
                .unwrap()
                .unwrap()
                .contains("clear text")
        );
        assert_eq!(check("0.0.0.0:1", true, true, false), Ok(None));
    }

    #[test]
    fn an_open_loopback_port_is_announced_and_a_socket_is_not() {
        let w = check("127.0.0.1:1", false, false, false).unwrap().unwrap();
        assert!(w.contains("every user and process on this machine"), "{w}");
        assert_eq!(check("127.0.0.1:1", true, false, false), Ok(None));
        assert_eq!(check("unix:/tmp/s", false, false, false), Ok(None));
    }
}
