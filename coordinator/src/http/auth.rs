//! Who may see the dashboard: a bearer token, or a session made from it.

use super::{text, Http};
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const COOKIE: &str = "kestrel_session";
const SESSION_LIFETIME: Duration = Duration::from_secs(7 * 86400);
/// Sessions kept at once (only token holders make them; the oldest goes first).
const MAX_SESSIONS: usize = 4096;

/// Session id -> (its start, its place in the order made); and the next place.
type Table = (HashMap<String, (Instant, u64)>, u64);

/// Live sessions: random ids.
#[derive(Default)]
pub struct Sessions(Mutex<Table>);

impl Sessions {
    fn lock(&self) -> std::sync::MutexGuard<'_, Table> {
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn create(&self) -> String {
        let mut b = [0u8; 32];
        getrandom::fill(&mut b).expect("system randomness");
        let id = hex::encode(b);
        let now = Instant::now();
        let mut guard = self.lock();
        let (s, next) = &mut *guard;
        s.retain(|_, (t, _)| now - *t < SESSION_LIFETIME);
        if s.len() >= MAX_SESSIONS {
            if let Some(oldest) = s.iter().min_by_key(|(_, (_, n))| *n).map(|(k, _)| k.clone()) {
                s.remove(&oldest);
            }
        }
        *next += 1;
        s.insert(id.clone(), (now, *next));
        id
    }

    fn valid(&self, id: &str) -> bool {
        self.lock().0.get(id).is_some_and(|(t, _)| t.elapsed() < SESSION_LIFETIME)
    }
}

/// `%XX` escapes decoded (a token may hold characters a URL escapes).
fn percent_decode(s: &str) -> Option<Vec<u8>> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Some(out)
}

/// `token` escaped for a URL's query.
pub fn percent_encode(token: &str) -> String {
    token
        .bytes()
        .map(|c| match c {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => (c as char).to_string(),
            _ => format!("%{c:02X}"),
        })
        .collect()
}

fn session_of(headers: &HeaderMap) -> Option<&str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .find_map(|kv| kv.trim().strip_prefix(COOKIE).and_then(|r| r.strip_prefix('=')))
}

/// Let the request through if it carries the token or a session; exchange a `?token=`
/// for a session cookie and a redirect that drops it from the address.
pub async fn require(State(http): State<Arc<Http>>, req: Request, next: Next) -> Response {
    if let Some(t) = super::query_token(&req) {
        if !percent_decode(&t).is_some_and(|t| http.token.matches(&t)) {
            return text(StatusCode::UNAUTHORIZED, "wrong token\n");
        }
        let id = http.sessions.create();
        let secure = if http.tls { "; Secure" } else { "" };
        let cookie =
            format!("{COOKIE}={id}; HttpOnly; SameSite=Strict; Path=/; Max-Age={}{secure}", SESSION_LIFETIME.as_secs());
        let to = req.uri().path().to_string();
        return (StatusCode::SEE_OTHER, [(header::LOCATION, to), (header::SET_COOKIE, cookie)]).into_response();
    }
    let headers = req.headers();
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.as_bytes().strip_prefix(b"Bearer "))
        .is_some_and(|t| http.token.matches(t));
    if bearer || session_of(headers).is_some_and(|s| http.sessions.valid(s)) {
        return next.run(req).await;
    }
    text(
        StatusCode::UNAUTHORIZED,
        "not signed in: open the address kestrel-coord printed (it carries ?token=...), \
         or send Authorization: Bearer TOKEN\n",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_round_trip_and_bad_ones_are_refused() {
        let t = "a+b&c=d%e/f~g.h";
        assert_eq!(percent_decode(&percent_encode(t)).unwrap(), t.as_bytes());
        assert_eq!(percent_decode("%4"), None);
        assert_eq!(percent_decode("%zz"), None);
    }

    #[test]
    fn sessions_are_random_bounded_and_checked() {
        let s = Sessions::default();
        let a = s.create();
        assert!(s.valid(&a) && !s.valid("nope") && a != s.create());
        for _ in 0..MAX_SESSIONS + 10 {
            s.create();
        }
        assert!(s.lock().0.len() <= MAX_SESSIONS);
        assert!(!s.valid(&a), "the oldest went first");
    }
}
