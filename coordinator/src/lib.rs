//! The kestrel render farm coordinator: plans jobs into work units, leases them to
//! workers, merges their partial renders exactly, and serves status and results.
//!
//! `state` (the in-memory rooms), `app` (the application layer and its durability
//! orderings), `db`/`store`/`develop` (disk) are plain Rust; `service` is the thin
//! gRPC layer, `convert` its protobuf conversions, `http` the dashboard and `/metrics`
//! (`metrics` holds what they count), `client` the submitting side.

pub mod app;
pub mod bundle;
pub mod client;
pub mod clock;
pub mod convert;
pub mod db;
pub mod develop;
pub mod http;
pub mod metrics;
pub mod model;
pub mod plan;
pub mod preview;
pub mod service;
pub mod state;
pub mod store;
