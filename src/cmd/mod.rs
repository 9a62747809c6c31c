//! One module per subcommand, plus the pieces they share.

pub mod common;
pub mod rt_check;
pub mod sim;
pub mod sweep;
