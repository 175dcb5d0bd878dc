//! The kestrel farm protocol (`kestrel.v1`) and the conversions between its messages
//! and kestrel-core types, with validation at that boundary.

// Generated code: a submission's header is sent once, so its size does not matter.
#[allow(clippy::large_enum_variant)]
pub mod v1 {
    tonic::include_proto!("kestrel.v1");
}

use kestrel_core::film::Rect;

mod job;

/// Bumped on any incompatible change; checked when a worker registers.
pub const PROTOCOL_VERSION: u32 = 5;

/// Chunk size for every streamed payload.
pub const CHUNK_BYTES: usize = 1 << 20;

#[derive(Debug, thiserror::Error)]
pub enum ProtoError {
    #[error("missing field {0}")]
    Missing(&'static str),
    #[error("invalid {what}: {why}")]
    Invalid { what: &'static str, why: String },
}

impl From<Rect> for v1::Rect {
    fn from(r: Rect) -> Self {
        v1::Rect { x0: r.x0, y0: r.y0, w: r.w, h: r.h }
    }
}

impl From<v1::Rect> for Rect {
    fn from(r: v1::Rect) -> Self {
        Rect { x0: r.x0, y0: r.y0, w: r.w, h: r.h }
    }
}

/// What a worker caches a job's files and loaded scene under: a hash of everything that
/// decides the render (the whole job spec and every bundle file's path and content
/// hash), never the job id, which a coordinator reset onto a fresh data dir reuses.
pub fn job_content_key(spec: &v1::JobSpec, files: &[v1::BundleFile]) -> String {
    use prost::Message;
    use sha2::Digest;
    let mut h = sha2::Sha256::new();
    h.update(spec.encode_to_vec());
    let mut entries: Vec<(&str, &str)> = files.iter().map(|f| (f.path.as_str(), f.sha256.as_str())).collect();
    entries.sort_unstable();
    for (path, sha) in entries {
        h.update(path.as_bytes());
        h.update([0]);
        h.update(sha.as_bytes());
        h.update([b'\n']);
    }
    hex::encode(h.finalize())
}

/// Lowercase hex sha256 of a file's bytes: the name it travels and is cached under.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex::encode(sha2::Sha256::digest(bytes))
}

/// A valid content hash: 64 lowercase hex digits (so it can never name another path).
pub fn is_hash(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

/// A bundle path must be relative and stay inside the scene's folder: no root, no
/// `..`, no `.`, no backslashes.
pub fn check_bundle_path(p: &str) -> Result<(), ProtoError> {
    let path = std::path::Path::new(p);
    let bad = |why: &str| Err(ProtoError::Invalid { what: "bundle path", why: format!("'{p}' {why}") });
    if p.is_empty() || path.is_absolute() || p.contains('\\') {
        return bad("must be a relative path");
    }
    if !path.components().all(|c| matches!(c, std::path::Component::Normal(_))) {
        return bad("escapes the scene folder");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundle_paths_cannot_escape() {
        for bad in ["/etc/passwd", "../x.obj", "a/../../b", "", "a\\..\\b", "./a"] {
            assert!(check_bundle_path(bad).is_err(), "{bad}");
        }
        assert!(check_bundle_path("meshes/a.obj").is_ok());
        assert!(is_hash(&sha256_hex(b"x")) && !is_hash("../../etc") && !is_hash(&"A".repeat(64)));
    }

    #[test]
    fn job_content_key_follows_the_contents_not_the_id() {
        let f = |p: &str, h: &str| v1::BundleFile { path: p.into(), sha256: h.into(), ..Default::default() };
        let spec = v1::JobSpec { scene_path: "s.xml".into(), resolved_spp: 4, ..Default::default() };
        let files = [f("s.xml", "aa"), f("m.ply", "bb")];
        let key = job_content_key(&spec, &files);
        assert_eq!(key, job_content_key(&spec, &[f("m.ply", "bb"), f("s.xml", "aa")]), "file order does not matter");
        assert_ne!(key, job_content_key(&spec, &[f("s.xml", "ab"), f("m.ply", "bb")]), "a changed file does");
        let more = v1::JobSpec { resolved_spp: 5, ..spec.clone() };
        assert_ne!(key, job_content_key(&more, &files), "so does every field of the job");
        assert!(is_hash(&key), "a key can never name another path");
    }
}

/// Authentication: every RPC carries `authorization: Bearer TOKEN`.
pub mod auth {
    use std::sync::Arc;
    use subtle::ConstantTimeEq;
    use tonic::metadata::MetadataValue;
    use tonic::{Request, Status};

    /// A shared secret, as clients and workers send it.
    #[derive(Clone)]
    pub struct Token(Arc<str>);

    impl Token {
        pub fn new(s: &str) -> Result<Self, String> {
            let s = s.trim();
            if s.len() < 16 {
                return Err("a token must be at least 16 characters".into());
            }
            if !s.bytes().all(|b| b.is_ascii_graphic()) {
                return Err("a token must be printable ASCII without spaces".into());
            }
            Ok(Token(s.into()))
        }
        /// 32 random bytes, hex.
        pub fn random() -> Self {
            let mut b = [0u8; 32];
            getrandom::fill(&mut b).expect("system randomness");
            Token(hex::encode(b).into())
        }
        pub fn as_str(&self) -> &str {
            &self.0
        }
        /// Whether `presented` is this token, compared in constant time so the
        /// comparison leaks nothing about the secret.
        pub fn matches(&self, presented: &[u8]) -> bool {
            let expected = self.0.as_bytes();
            presented.len() == expected.len() && bool::from(presented.ct_eq(expected))
        }
        /// From `--token-file` if given, else the `KESTREL_TOKEN` variable.
        pub fn from_env_or_file(file: Option<&std::path::Path>) -> Result<Option<Self>, String> {
            if let Some(f) = file {
                let s = std::fs::read_to_string(f).map_err(|e| format!("token file {}: {e}", f.display()))?;
                return Token::new(&s).map(Some).map_err(|e| format!("token file {}: {e}", f.display()));
            }
            match std::env::var("KESTREL_TOKEN") {
                Ok(s) => Token::new(&s).map(Some).map_err(|e| format!("KESTREL_TOKEN: {e}")),
                Err(_) => Ok(None),
            }
        }
    }

    impl std::fmt::Debug for Token {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("Token(..)")
        }
    }

    /// Client side: adds the token to every request.
    impl tonic::service::Interceptor for Token {
        fn call(&mut self, mut req: Request<()>) -> Result<Request<()>, Status> {
            let v: MetadataValue<_> =
                format!("Bearer {}", self.0).parse().map_err(|_| Status::internal("token is not valid metadata"))?;
            req.metadata_mut().insert("authorization", v);
            Ok(req)
        }
    }

    /// Server side: refuses any request without the right token, comparing in constant
    /// time so the comparison leaks nothing about the secret.
    #[derive(Clone)]
    pub struct CheckToken(pub Token);

    impl tonic::service::Interceptor for CheckToken {
        fn call(&mut self, req: Request<()>) -> Result<Request<()>, Status> {
            let Some(v) = req.metadata().get("authorization") else {
                return Err(Status::unauthenticated("missing token (set KESTREL_TOKEN or --token-file)"));
            };
            let presented = v.as_bytes().strip_prefix(b"Bearer ").unwrap_or(b"");
            if self.0.matches(presented) {
                Ok(req)
            } else {
                Err(Status::unauthenticated("wrong token"))
            }
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use tonic::service::Interceptor;

        #[test]
        fn tokens_are_checked() {
            let t = Token::new("0123456789abcdef-secret").unwrap();
            let mut check = CheckToken(t.clone());
            let mut add = t.clone();
            assert!(check.call(add.call(Request::new(())).unwrap()).is_ok());
            assert_eq!(check.call(Request::new(())).unwrap_err().code(), tonic::Code::Unauthenticated);
            let mut other = Token::new("0123456789abcdef-secreT").unwrap();
            assert_eq!(
                check.call(other.call(Request::new(())).unwrap()).unwrap_err().code(),
                tonic::Code::Unauthenticated
            );
            assert!(Token::new("short").is_err());
            assert_ne!(Token::random().as_str(), Token::random().as_str());
        }
    }
}

/// A client of the farm service that sends the token with every call.
pub type FarmClient = v1::farm_client::FarmClient<
    tonic::service::interceptor::InterceptedService<tonic::transport::Channel, auth::Token>,
>;

/// A coordinator that cannot be reached, and why.
#[derive(Debug, thiserror::Error)]
#[error("cannot reach the coordinator at {url}: {why}")]
pub struct ConnectError {
    pub url: String,
    pub why: String,
}

/// Connect to a coordinator; `tls_ca` (PEM) verifies an `https://` coordinator.
pub async fn connect(url: &str, token: &auth::Token, tls_ca: Option<&[u8]>) -> Result<FarmClient, ConnectError> {
    let fail = |e: &dyn std::fmt::Display| ConnectError { url: url.into(), why: e.to_string() };
    let mut endpoint = tonic::transport::Channel::from_shared(url.to_string())
        .map_err(|e| fail(&e))?
        .connect_timeout(std::time::Duration::from_secs(5));
    // Partials are hundreds of KiB: windows that take one in a single flight.
    endpoint = endpoint
        .tcp_nodelay(true)
        .initial_stream_window_size(Some(4 << 20))
        .initial_connection_window_size(Some(16 << 20));
    match (tls_ca, url.starts_with("https://")) {
        (Some(ca), true) => {
            let tls =
                tonic::transport::ClientTlsConfig::new().ca_certificate(tonic::transport::Certificate::from_pem(ca));
            endpoint = endpoint.tls_config(tls).map_err(|e| fail(&e))?;
        }
        (Some(_), false) => return Err(fail(&"--tls-ca needs an https:// coordinator URL")),
        (None, true) => {
            return Err(fail(&"an https:// coordinator needs --tls-ca (the CA that signed its certificate)"))
        }
        (None, false) => {}
    }
    let ch = endpoint.connect().await.map_err(|e| {
        // tonic's transport errors hide the cause one level down.
        let cause = std::error::Error::source(&e).map(|s| format!(": {s}")).unwrap_or_default();
        fail(&format!("{e}{cause}"))
    })?;
    Ok(v1::farm_client::FarmClient::with_interceptor(ch, token.clone())
        .max_decoding_message_size(8 << 20)
        .max_encoding_message_size(8 << 20))
}
