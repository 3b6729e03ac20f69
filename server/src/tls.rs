//! Optional TLS (rustls through tonic): a PEM certificate chain and key.

use std::path::Path;

use tonic::transport::{Identity, ServerTlsConfig};

use crate::error::ServerError;

/// The server TLS configuration from PEM files.
pub fn config(cert: &Path, key: &Path) -> Result<ServerTlsConfig, ServerError> {
    let read = |p: &Path| {
        std::fs::read(p).map_err(|source| ServerError::TlsFile {
            path: p.to_path_buf(),
            source,
        })
    };
    Ok(ServerTlsConfig::new().identity(Identity::from_pem(read(cert)?, read(key)?)))
}
