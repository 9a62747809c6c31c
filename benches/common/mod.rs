//! What `bridge_latency` still includes with `mod common;`: the benches'
//! helpers, re-exported (they live in `crates/testkit`, `testkit::bench`).
//! Goes once that bench uses `testkit::bench` itself.

#![allow(unused_imports)]

pub use testkit::bench::*;
