//! What the bridge tests still include with `mod runtime_util;`: the
//! shared test kit, re-exported (the helpers live in `crates/testkit`).
//! Goes once those tests `use testkit::…` themselves.

#![allow(unused_imports)] // each test file uses a subset

pub use testkit::now_ns as mono_ns;
pub use testkit::*;
