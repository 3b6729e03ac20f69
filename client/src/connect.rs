//! Reaching a daemon: the `--server` URL (or `POLYCUBE_SERVER`): `http://`,
//! `https://`, or `unix:PATH` for a Unix socket; the bearer token, which is
//! never sent in clear text beyond loopback unless `--insecure-token` says
//! the network is private; and TLS.

use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use polycube_api::pb::polycube_service_client::PolycubeServiceClient;
use tonic::codegen::http::Uri;
use tonic::metadata::MetadataValue;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Request, Status};

use crate::exit::{CONNECTION, Failure, USAGE};

/// The client type every command uses.
pub type Client = PolycubeServiceClient<InterceptedService<Channel, Bearer>>;

/// Largest message the client accepts: exports come in 1 MiB chunks, so this
/// only bounds a huge report or mesh list.
const MAX_MESSAGE: usize = 256 << 20;

/// Adds `authorization: Bearer TOKEN` to every call when there is a token.
#[derive(Clone)]
pub struct Bearer(Option<MetadataValue<tonic::metadata::Ascii>>);

impl tonic::service::Interceptor for Bearer {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(v) = &self.0 {
            request.metadata_mut().insert("authorization", v.clone());
        }
        Ok(request)
    }
}

/// How to reach the daemon.
#[derive(Debug, Clone, Default)]
pub struct Target {
    /// `http://host:port`, `https://host:port` or `unix:PATH`.
    pub url: String,
    /// The bearer token, if any.
    pub token: Option<String>,
    /// A PEM CA certificate to trust for `https`.
    pub tls_ca: Option<PathBuf>,
    /// Send the token over plain `http://` beyond loopback anyway.
    pub insecure_token: bool,
}

/// The token from `--token-file`, else from `POLYCUBE_TOKEN`.
pub fn token(file: Option<&Path>) -> anyhow::Result<Option<String>> {
    if let Some(path) = file {
        let text = std::fs::read_to_string(path).map_err(|e| {
            Failure::new(
                USAGE,
                format!("cannot read token file {}: {e}", path.display()),
            )
        })?;
        let t = text.lines().next().unwrap_or("").trim().to_string();
        if t.is_empty() {
            return Err(
                Failure::new(USAGE, format!("token file {} is empty", path.display())).into(),
            );
        }
        return Ok(Some(t));
    }
    Ok(std::env::var("POLYCUBE_TOKEN")
        .ok()
        .map(|t| t.trim().to_string())
        .filter(|t| !t.is_empty()))
}

/// Connects to `target`.
pub async fn connect(target: &Target) -> anyhow::Result<Client> {
    let channel = match target.url.strip_prefix("unix:") {
        Some(path) => connect_unix(Path::new(path)).await?,
        None => connect_tcp(target).await?,
    };
    let bearer = match &target.token {
        None => Bearer(None),
        Some(t) => Bearer(Some(format!("Bearer {t}").parse().map_err(|_| {
            Failure::new(USAGE, "the token has characters a header cannot carry")
        })?)),
    };
    Ok(PolycubeServiceClient::with_interceptor(channel, bearer)
        .max_decoding_message_size(MAX_MESSAGE)
        .max_encoding_message_size(MAX_MESSAGE))
}

async fn connect_tcp(target: &Target) -> anyhow::Result<Channel> {
    let url = if target.url.contains("://") {
        target.url.clone()
    } else {
        format!("http://{}", target.url)
    };
    let uri: Uri = url
        .parse()
        .map_err(|e| Failure::new(USAGE, format!("--server {url:?} is not a URL: {e}")))?;
    check_token_transport(&uri, target.token.is_some(), target.insecure_token)?;
    let mut endpoint = Endpoint::from(uri).connect_timeout(Duration::from_secs(10));
    if url.starts_with("https://") {
        let mut tls = ClientTlsConfig::new();
        if let Some(ca) = &target.tls_ca {
            let pem = std::fs::read(ca).with_context(|| format!("reading {}", ca.display()))?;
            tls = tls.ca_certificate(Certificate::from_pem(pem));
        }
        endpoint = endpoint
            .tls_config(tls)
            .map_err(|e| Failure::new(USAGE, format!("TLS: {e}")))?;
    }
    endpoint
        .connect()
        .await
        .map_err(|e| Failure::new(CONNECTION, format!("cannot connect to {url}: {e}")).into())
}

#[cfg(unix)]
async fn connect_unix(path: &Path) -> anyhow::Result<Channel> {
    let url = format!("unix:{}", path.display());
    let endpoint = Endpoint::from_shared(url.clone())
        .map_err(|e| Failure::new(USAGE, format!("--server {url:?}: {e}")))?
        .connect_timeout(Duration::from_secs(10));
    endpoint.connect().await.map_err(|e| {
        let why = std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string());
        Failure::new(CONNECTION, format!("cannot connect to {url}: {why}")).into()
    })
}

#[cfg(not(unix))]
async fn connect_unix(path: &Path) -> anyhow::Result<Channel> {
    Err(Failure::new(
        USAGE,
        format!("unix:{}: Unix sockets need a Unix system", path.display()),
    )
    .into())
}

/// Refuses to send a token over plain HTTP to a host beyond loopback,
/// where anyone on the path could read it, unless told the network is private.
fn check_token_transport(uri: &Uri, token: bool, insecure: bool) -> Result<(), Failure> {
    if !token || insecure || uri.scheme_str() != Some("http") {
        return Ok(());
    }
    let host = uri.host().unwrap_or("");
    let bare = host.trim_start_matches('[').trim_end_matches(']');
    let loopback = host.eq_ignore_ascii_case("localhost")
        || bare.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback());
    if loopback {
        return Ok(());
    }
    Err(Failure::new(
        USAGE,
        format!(
            "refusing to send the token to {host} over plain http://, where it can be read off \
             the network: use https:// (with --tls-ca if needed), or --insecure-token if the \
             network is private"
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(url: &str, token: bool, insecure: bool) -> bool {
        check_token_transport(&url.parse().unwrap(), token, insecure).is_ok()
    }

    #[test]
    fn a_token_goes_in_clear_text_only_to_loopback_or_when_told() {
        assert!(check("http://127.0.0.1:50051", true, false));
        assert!(check("http://[::1]:50051", true, false));
        assert!(check("http://localhost:50051", true, false));
        assert!(check("https://mesher.example:50051", true, false));
        assert!(check("http://mesher.example:50051", false, false));
        assert!(!check("http://mesher.example:50051", true, false));
        assert!(!check("http://10.0.0.7:50051", true, false));
        assert!(check("http://10.0.0.7:50051", true, true));
    }
}
