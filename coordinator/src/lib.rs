//! The kestrel render farm coordinator: plans jobs into work units, leases them to
//! workers, merges their partial renders exactly, and serves status and results.
//!
//! Everything but `service` (the thin gRPC layer) is plain Rust.

pub mod client;
pub mod db;
pub mod develop;
pub mod plan;
pub mod service;
pub mod state;
pub mod store;
