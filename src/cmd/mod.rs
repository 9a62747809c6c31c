//! One module per subcommand, plus the pieces they share.

pub mod analyze;
pub mod common;
pub mod monitor;
pub mod process;
pub mod replay;
pub mod rt_check;
pub mod run;
pub mod sim;
pub mod soak;
pub mod sweep;
