//! The one clock the coordinator's state reads: the system's in service, a manual one
//! in tests, so that expiry, heartbeats and deadlines are tested without waiting.

use std::sync::Mutex;
use std::time::{Duration, Instant};

pub trait Clock: Send + Sync {
    /// Monotonic time, for leases and elapsed times.
    fn now(&self) -> Instant;
    /// Milliseconds since the Unix epoch, for deadlines that survive a restart.
    fn unix_ms(&self) -> u64;
}

pub struct SystemClock;

impl Clock for SystemClock {
    fn now(&self) -> Instant {
        Instant::now()
    }
    fn unix_ms(&self) -> u64 {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
    }
}

/// A clock that moves only when told to.
pub struct ManualClock {
    start: Instant,
    start_unix_ms: u64,
    offset: Mutex<Duration>,
}

impl Default for ManualClock {
    fn default() -> Self {
        ManualClock { start: Instant::now(), start_unix_ms: SystemClock.unix_ms(), offset: Mutex::new(Duration::ZERO) }
    }
}

impl ManualClock {
    pub fn advance(&self, by: Duration) {
        *self.offset.lock().unwrap() += by;
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Instant {
        self.start + *self.offset.lock().unwrap()
    }
    fn unix_ms(&self) -> u64 {
        self.start_unix_ms + self.offset.lock().unwrap().as_millis() as u64
    }
}
